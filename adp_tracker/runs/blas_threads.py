"""Single-threaded BLAS for the runs: the thread counts OpenBLAS, OpenMP and MKL read at load.

A run's matrices are tiny (4×4 Riccati solves, a 10×10 Cholesky a step), and threaded BLAS
only costs there: OpenBLAS threads spin on the core another process needs (measured: one
vineyard batch process under a load of ~2 on 2 cores, 1.34–1.50 s with the default threads,
1.13–1.17 s with one; results bit-identical). The sweep's pool workers and the batch command
line's own process load their BLAS under :func:`single_thread_env`.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
import os

__all__ = ['SINGLE_THREAD_ENV', 'single_thread_env']

#: thread counts a run's BLAS gets unless the user set them
SINGLE_THREAD_ENV = ('OPENBLAS_NUM_THREADS', 'OMP_NUM_THREADS', 'MKL_NUM_THREADS')


@contextmanager
def single_thread_env() -> Iterator[list[str]]:
    """The variables of :data:`SINGLE_THREAD_ENV` the user has not set are ``1`` inside.

    Yields the names set, and removes them again on exit. Only a library loaded inside (numpy
    and scipy on their first import, a process started) reads them.
    """
    added = [name for name in SINGLE_THREAD_ENV if name not in os.environ]
    os.environ.update(dict.fromkeys(added, '1'))
    try:
        yield added
    finally:
        for name in added:
            os.environ.pop(name, None)
