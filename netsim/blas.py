"""Small dense linear algebra on one BLAS thread.

netsim's dense matrices have a few to a few dozen rows (the exact flow's propagators, the
zero-mass balances' LU factors).  A multi-threaded BLAS spends more on waking and syncing its
threads than on such products, and on a loaded machine each 4 x 4 product can cost
milliseconds instead of microseconds; one thread is the fast choice for them.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import TypeVar

from threadpoolctl import threadpool_limits

F = TypeVar("F", bound=Callable)


def one_blas_thread(fn: F) -> F:
    """Run ``fn`` with BLAS limited to one thread (restored afterwards)."""

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        with threadpool_limits(limits=1, user_api="blas"):
            return fn(*args, **kwargs)

    return wrapper  # type: ignore[return-value]
