"""BLAS on one thread for the plant's matrices.

An arm's plant multiplies and decomposes 5n x 5n matrices (n joints) every step: too small for
BLAS threads to pay, and on a busy machine a thread that waits for a core stalls the step.
threadpoolctl sets the limit for the libraries numpy and scipy have loaded.
"""

from threadpoolctl import threadpool_limits  # type: ignore[import-untyped]

__all__ = [
    'one_blas_thread',
]


def one_blas_thread() -> threadpool_limits:
    """The limit, at once; as a context manager it is undone when its block ends."""
    return threadpool_limits(limits=1, user_api='blas')
