"""Bulk work on big models: Python's cyclic garbage collector paused while it runs.

Reading, validating, building and assembling a model of 100,000 elements allocates millions
of containers (dicts, lists, tuples, pydantic models, element instances) that all stay alive
and form no reference cycles.  Each generational collection walks the survivors again, which
made those stages about twice as slow at 100,000 elements and their cost grow faster than the
model.  :func:`paused_gc` switches the collector off for such a stage and back on after it (as
it was: a caller that paused it keeps it paused); reference counting still frees everything
at once, and a cycle made meanwhile is collected at the next collection after the stage.
"""

from __future__ import annotations

import contextlib
import gc
from collections.abc import Iterator


@contextlib.contextmanager
def paused_gc() -> Iterator[None]:
    """Run the ``with`` block with the cyclic garbage collector off."""
    enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if enabled:
            gc.enable()
