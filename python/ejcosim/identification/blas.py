"""One BLAS thread for the identification's entry points (:func:`one_blas_thread`).

A multi-threaded BLAS reduction (an SVD, a matrix product) differs in its last bits with the
thread count, and the excitation design's 100 SLSQP iterations or step 4's Levenberg–Marquardt
turn those bits into other figures: the identification runs its numerics on one thread so that
they do not depend on the machine. Step 4's worker processes set their own limit.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import TypeVar

from threadpoolctl import threadpool_limits

__all__ = ["one_blas_thread"]

F = TypeVar("F", bound=Callable)


def one_blas_thread(f: F) -> F:
    """Decorate ``f`` to run with BLAS (and OpenMP) limited to one thread, the previous limits
    restored on return; the limits are set at each call, for the libraries loaded by then."""

    @functools.wraps(f)
    def wrapper(*args, **kwargs):
        with threadpool_limits(1):
            return f(*args, **kwargs)

    return wrapper  # type: ignore[return-value]
