"""BLAS on one thread for the plant's matrices.

An arm's plant multiplies and decomposes 5n x 5n matrices (n joints) every step: too small for
BLAS threads to pay, and on a busy machine a thread that waits for a core costs milliseconds (a
12-joint step took 19 ms with OpenBLAS's threads beside a test run, 5 ms with one). threadpoolctl
sets the limit for the libraries numpy and scipy have loaded.
"""

from threadpoolctl import threadpool_limits


def one_blas_thread() -> threadpool_limits:
    """The limit, at once; as a context manager it is undone when its block ends."""
    return threadpool_limits(limits=1, user_api='blas')
