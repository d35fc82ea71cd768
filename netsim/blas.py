"""Small dense linear algebra on one BLAS thread.

netsim's dense matrices have a few to a few dozen rows (the exact flow's propagators, the
zero-mass balances' LU factors).  A multi-threaded BLAS spends more on waking and syncing its
threads than on such products, and on a loaded machine each 4 x 4 product can cost
milliseconds instead of microseconds; one thread is the fast choice for them.
"""

from __future__ import annotations

import functools
import threading
from collections.abc import Callable
from typing import TypeVar

from threadpoolctl import ThreadpoolController

F = TypeVar("F", bound=Callable)

_state = threading.local()  # how deep this thread is inside one_blas_thread


@functools.cache
def _controller() -> ThreadpoolController:
    # finding the loaded BLAS libraries costs about a millisecond: once per process, not per run
    return ThreadpoolController()


def one_blas_thread(fn: F) -> F:
    """Run ``fn`` with BLAS limited to one thread (restored afterwards; nested calls, a fit's
    thousands of runs inside one limit, pay nothing more)."""

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        depth = getattr(_state, "depth", 0)
        if depth:
            return fn(*args, **kwargs)
        _state.depth = 1
        try:
            with _controller().limit(limits=1, user_api="blas"):
                return fn(*args, **kwargs)
        finally:
            _state.depth = 0

    return wrapper  # type: ignore[return-value]
