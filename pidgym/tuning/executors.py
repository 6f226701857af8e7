"""Executors: where the independent runs of a campaign are computed.

Every executor maps a picklable function over a list of tasks and yields ``(index, result)``
pairs as they finish (in any order). The function never raises for a failing run (the
campaign wraps it so a failure becomes an error record), and results do not depend on the
executor or the worker count, because every run is seeded from its own seed only.

``inprocess``
    A plain loop in the calling process (debugging, tests, one core).
``process`` (default)
    A local :class:`concurrent.futures.ProcessPoolExecutor` with ``workers`` processes
    (default: all cores) and the ``spawn`` start method (no state is inherited from the
    parent; the same on Linux and macOS).
``ray``
    Ray tasks (``pip install "pidgym[ray]"``): ``address=None`` starts a local instance with
    ``workers`` CPUs, ``address="auto"`` or ``"ray://host:10001"`` joins a cluster. Each
    task asks for one CPU. On a cluster the campaign folder must be on a file system every
    node can write (checkpoints and run folders); the records are written by the driver.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterator, Sequence
from typing import Any

from pidgym.errors import ConfigError

EXECUTORS = ("inprocess", "process", "ray")


def default_workers() -> int:
    """All cores available to this process."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


def _worker_init(n_workers: int) -> None:
    """Share the cores between worker processes instead of oversubscribing them.

    Each worker would otherwise start numba's thread pool on every core; with ``n_workers``
    processes, each gets ``max(1, cores // n_workers)`` threads (results do not depend on it:
    the threaded and serial simulation kernels are bit-identical).
    """
    try:
        import numba

        numba.set_num_threads(
            max(1, min(numba.config.NUMBA_NUM_THREADS, default_workers() // n_workers))
        )
    except Exception:  # pragma: no cover - numba missing or already fixed: keep defaults
        pass


def run_inprocess(fn: Callable[[Any], Any], tasks: Sequence[Any]) -> Iterator[tuple[int, Any]]:
    """Run the tasks one after the other in this process."""
    for i, t in enumerate(tasks):
        yield i, fn(t)


def run_process_pool(
    fn: Callable[[Any], Any], tasks: Sequence[Any], workers: int | None = None
) -> Iterator[tuple[int, Any]]:
    """Run the tasks on a local process pool (``spawn``), yielding results as they finish."""
    import multiprocessing as mp
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait

    n = workers or default_workers()
    if not tasks:
        return
    n = min(n, len(tasks))
    pool = ProcessPoolExecutor(
        max_workers=n, mp_context=mp.get_context("spawn"), initializer=_worker_init, initargs=(n,)
    )
    clean = False
    try:
        futures = {pool.submit(fn, t): i for i, t in enumerate(tasks)}
        pending = set(futures)
        while pending:
            done, pending = wait(pending, return_when=FIRST_COMPLETED)
            for fut in done:
                yield futures[fut], fut.result()
        clean = True
    finally:
        # on an interruption do not wait for the running runs: they resume from their
        # checkpoints next time
        pool.shutdown(wait=clean, cancel_futures=True)


def ray_available() -> bool:
    """Whether Ray can be imported."""
    try:
        import ray  # noqa: F401
    except ImportError:
        return False
    return True


def run_ray(
    fn: Callable[[Any], Any],
    tasks: Sequence[Any],
    workers: int | None = None,
    address: str | None = None,
) -> Iterator[tuple[int, Any]]:
    """Run the tasks as Ray tasks (one CPU each), yielding results as they finish."""
    try:
        import ray
    except ImportError as exc:
        raise ConfigError(
            'the Ray executor needs Ray: pip install "pidgym[ray]" (or "ray[default]")'
        ) from exc
    started = False
    if not ray.is_initialized():
        kwargs: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False}
        if address:
            kwargs["address"] = address
        else:
            kwargs["num_cpus"] = workers or default_workers()
        ray.init(**kwargs)
        started = True
    try:
        remote = ray.remote(num_cpus=1)(fn)
        refs = {remote.remote(t): i for i, t in enumerate(tasks)}
        pending = list(refs)
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            for ref in done:
                yield refs[ref], ray.get(ref)
    finally:
        if started:
            ray.shutdown()


def execute(
    fn: Callable[[Any], Any],
    tasks: Sequence[Any],
    executor: str = "process",
    workers: int | None = None,
    address: str | None = None,
) -> Iterator[tuple[int, Any]]:
    """Dispatch to the named executor (module docstring)."""
    if workers is not None and workers < 1:
        raise ConfigError(f"workers must be >= 1, got {workers}")
    if address and executor != "ray":
        raise ConfigError("--address is only used by the ray executor")
    if executor == "inprocess":
        return run_inprocess(fn, tasks)
    if executor == "process":
        return run_process_pool(fn, tasks, workers)
    if executor == "ray":
        return run_ray(fn, tasks, workers, address)
    raise ConfigError(f"unknown executor {executor!r}; valid: {list(EXECUTORS)}")
