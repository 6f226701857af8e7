"""Serial or threaded dispatch of the Delta simulation kernels, and their array arguments.

:func:`_run_maybe_parallel` calls a kernel's multi-threaded twin for batches of at least
:data:`PARALLEL_MIN_ROWS` rows (when compiled with more than one numba thread), falling back
to one thread while another Python thread is inside a parallel kernel; :func:`_arg` passes
every kernel argument as a writable C-contiguous float64 array (one numba signature per
kernel). Used by :mod:`pidgym.systems.delta.simulate`, :mod:`pidgym.systems.delta.run`,
:mod:`pidgym.systems.delta.batch` and :mod:`pidgym.systems.delta.segment`.
"""

from __future__ import annotations

import threading

import numpy as np

from pidgym.jit import is_compiled

PARALLEL_MIN_ROWS = 2
"""Batches of at least this many rows use :func:`~pidgym.systems.delta.block.run_blocks_parallel_k`
(all numba threads) when ``simulate_delta(parallel=None)``. A row costs milliseconds, the
thread hand-off microseconds, so two rows already pay (docs/performance.md). numba splits the
rows into one contiguous block per thread; rows that diverge early finish early, so a batch
whose diverging rows are clustered is less balanced (optimiser populations are not sorted, so
this is rare)."""

_PARALLEL_LOCK = threading.Lock()


def _parallel_available() -> bool:
    if not is_compiled():
        return False
    import numba

    return int(numba.get_num_threads()) > 1


def _arg(x) -> np.ndarray:
    """``x`` as a writable, C-contiguous float64 array (copied only when it is not one).

    Keeps one numba type signature per kernel: read-only or broadcast inputs would otherwise
    compile (and cache) a second specialisation.
    """
    a = np.asarray(x, dtype=np.float64)
    if a.flags.c_contiguous and a.flags.writeable:
        return a
    return np.array(a, dtype=np.float64, order="C", copy=True)


def _run_maybe_parallel(serial, parallel_fn, args: tuple, rows: int, parallel: bool | None):
    """Call ``parallel_fn(*args)`` (threads) or ``serial(*args)``; ``parallel=None`` chooses
    threads for ``rows >= PARALLEL_MIN_ROWS``. Falls back to one thread when another Python
    thread is inside a parallel kernel (numba's default pool is not re-entrant)."""
    if parallel is None:
        parallel = rows >= PARALLEL_MIN_ROWS and _parallel_available()
    if parallel and _PARALLEL_LOCK.acquire(blocking=False):
        try:
            return parallel_fn(*args)
        finally:
            _PARALLEL_LOCK.release()
    return serial(*args)
