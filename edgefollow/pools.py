"""Process pools shared by the layers: local processes or Ray tasks, results in the order of the jobs.

The evaluation's executors (:mod:`edgefollow.evaluation.executors`) and the multi-seed training
(:mod:`edgefollow.agents.seeds`) both run jobs here, so that a seed's training and an episode's
evaluation take the same code path on one machine or on a Ray cluster. This module sits below every
layer: it knows nothing of envs, controllers or agents.
"""

from __future__ import annotations

import multiprocessing
import signal
import sys
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from typing import Any, TypeVar

Job = TypeVar("Job")
Result = TypeVar("Result")


def ignore_interrupts() -> None:
    """Worker initializer: Ctrl-C is the parent's to handle (no traceback from every worker)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def start_context(preload: Sequence[str] = ()) -> Any:
    """Fork (fast), unless torch is loaded: a fork after torch's OpenMP pool ran deadlocks the child.

    With torch in the parent, workers come from a fresh fork server that has imported only ``preload``.
    """
    methods = multiprocessing.get_all_start_methods()
    if "torch" in sys.modules and "forkserver" in methods:
        context = multiprocessing.get_context("forkserver")
        context.set_forkserver_preload(list(preload))
        return context
    return multiprocessing.get_context("fork" if "fork" in methods else "spawn")


def local_pool(workers: int, preload: Sequence[str] = ()) -> ProcessPoolExecutor:
    """A ``ProcessPoolExecutor`` of ``workers`` processes that leave Ctrl-C to the parent."""
    return ProcessPoolExecutor(workers, mp_context=start_context(preload), initializer=ignore_interrupts)


def stop_pool(pool: ProcessPoolExecutor, interrupted: bool) -> None:
    """Shut ``pool`` down; when ``interrupted`` (or failed), terminate the running jobs instead of waiting."""
    if interrupted:
        for process in list((getattr(pool, "_processes", None) or {}).values()):
            process.terminate()
    pool.shutdown(wait=True, cancel_futures=True)


def stream_local(
    pool: ProcessPoolExecutor | None, function: Callable[[Job], Result], jobs: Sequence[Job]
) -> Iterator[Result]:
    """``function`` of every job, as each finishes (in-process, in order, without a pool)."""
    if pool is None:
        yield from map(function, jobs)
        return
    pending: set[Future[Result]] = {pool.submit(function, job) for job in jobs}
    while pending:
        finished, pending = wait(pending, return_when=FIRST_COMPLETED)
        for future in finished:
            yield future.result()


def stream_ray(ray: Any, remote: Any, jobs: Sequence[Any], *bound: Any) -> Iterator[Any]:
    """The results of the Ray ``remote`` function on every job (after the ``bound`` arguments), as each finishes."""
    pending = [remote.remote(*bound, job) for job in jobs]
    while pending:
        ready, pending = ray.wait(pending, num_returns=1)
        yield ray.get(ready[0])


def map_jobs(
    function: Callable[[Job], Result],
    jobs: Sequence[Job],
    executor: str = "local",
    workers: int = 1,
    address: str | None = None,
) -> list[Result]:
    """``[function(job) for job in jobs]`` on ``workers`` local processes or (``executor="ray"``) on Ray.

    ``function`` must be picklable (a module-level function). Results come back in job order.
    """
    indexed = list(enumerate(jobs))
    call = _Indexed(function)
    results: dict[int, Result] = {}
    if executor == "ray":
        import ray  # the optional extra, imported only when asked for

        started = not ray.is_initialized()
        if started:
            ray.init(address=address, include_dashboard=False, log_to_driver=False)
        try:
            results.update(stream_ray(ray, ray.remote(_call_indexed), indexed, call))
        finally:
            if started:
                ray.shutdown()
        return [results[index] for index, _ in indexed]
    pool = local_pool(workers, (function.__module__,)) if workers > 1 else None
    interrupted = True
    try:
        results.update(stream_local(pool, call, indexed))
        interrupted = False
    finally:
        if pool is not None:
            stop_pool(pool, interrupted)
    return [results[index] for index, _ in indexed]


def _call_indexed(call: _Indexed, item: tuple[int, Any]) -> tuple[int, Any]:
    return call(item)


class _Indexed:
    """``function`` applied to an ``(index, job)`` pair, keeping the index (picklable, unlike a lambda)."""

    def __init__(self, function: Callable[[Any], Any]) -> None:
        self.function = function

    def __call__(self, item: tuple[int, Any]) -> tuple[int, Any]:
        return item[0], self.function(item[1])
