"""Where jobs run: in-process, on local processes (default) or on Ray, behind one ``map`` interface.

Every executor returns results in the order of its jobs, and a job's result depends only on the job,
so the choice of executor and the number of workers never change a number in the results.

Resuming. An executor given a :class:`JobStore` appends every finished job to the store's file (one
JSON line each, fsync-ed) and takes the jobs already in it from there instead of running them again,
so that an interrupted ``edgefollow evaluate`` continues where it stopped. A job's store key is the
SHA-256 of the job, the configuration hash (experiment and resolved env) and the code (git commit and
package versions), so that a changed configuration or code never reuses a stale result.

Batches. With ``batch=True`` the model backend's jobs of one controller (every task and contour, every
env option) run together in the batched vector env (:func:`edgefollow.evaluation.batch.run_batch`, a
batch per worker task, at most ``MAX_BATCH_EPISODES`` episodes); PyBullet jobs run one per task as before. The
results are the single envs' (``tests/test_evaluation_batch.py``).

Progress. The evaluation calls ``map`` once per stage: the sweeps and traces first, then one round of
the speed searches after another (how many depends on the results). Each stage gets its own bar with
a fixed total, so that its rate and ETA are honest; jobs taken from the store count as done.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import pathlib
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from types import TracebackType
from typing import Any, Protocol

from edgefollow.evaluation.batch import MAX_BATCH_EPISODES, batchable, job_kwargs, run_batch
from edgefollow.evaluation.config import EXECUTORS
from edgefollow.evaluation.metrics import EpisodeMetrics
from edgefollow.evaluation.provenance import git_commit, package_versions
from edgefollow.evaluation.runner import EpisodeJob, JobResult, run_job
from tqdm import tqdm

from edgefollow import atomic, pools
from edgefollow.validation import suggest

JobFunction = Callable[[EpisodeJob], JobResult]
#: Name of the jobs file of an unfinished run, in its output folder (removed once the results are written).
JOBS_FILE = ".evaluate_jobs.jsonl"
#: Progress-bar labels: the first ``map`` call, then every later one (``{round}`` from 1).
FIRST_STAGE, LATER_STAGE = "sweeps and traces", "speed search, round {round}"
#: Ray tasks a batched ``map`` aims at (at least one per worker of a small cluster).
RAY_UNITS = 8


class Executor(Protocol):
    """Runs batches of jobs; a context manager that owns its workers."""

    def map(self, jobs: Sequence[EpisodeJob]) -> list[JobResult]:
        """Run ``jobs``; results in the same order."""

    def __enter__(self) -> Executor: ...

    def __exit__(
        self, kind: type[BaseException] | None, value: BaseException | None, trace: TracebackType | None
    ) -> None: ...


class JobStore:
    """Finished jobs of one run, kept in a JSON-lines file (see the module docstring).

    Args:
        path: The jobs file (created on the first finished job).
        config_hash: ``config_sha256`` of the run's configuration.
        resume: Read the jobs already in ``path``; False starts afresh (the file is replaced).
    """

    def __init__(self, path: pathlib.Path, config_hash: str, resume: bool = True) -> None:
        self.path = path
        self.salt = f"{config_hash}\n{git_commit()}\n{package_versions()}\n"
        self.saved: dict[str, dict[str, Any]] = self._read() if resume else {}
        if not resume:
            path.unlink(missing_ok=True)
        self.resumed = len(self.saved)

    def key(self, job: EpisodeJob) -> str:
        """The job's key: SHA-256 of the job, the configuration hash and the code."""
        return hashlib.sha256((self.salt + repr(job)).encode()).hexdigest()

    def get(self, job: EpisodeJob) -> JobResult | None:
        """The stored result of ``job``, or None."""
        record = self.saved.get(self.key(job))
        if record is None:
            return None
        episodes = tuple(
            EpisodeMetrics(**{**e, "force_error_trace": tuple(e["force_error_trace"])}) for e in record["episodes"]
        )
        return JobResult(job, episodes, record["training_budget"])

    def add(self, result: JobResult) -> None:
        """Append ``result`` to the file (fsync-ed: it survives an interrupt right after)."""
        record = {
            "key": self.key(result.job),
            "job": repr(result.job),
            "episodes": [dataclasses.asdict(e) for e in result.episodes],
            "training_budget": result.training_budget,
        }
        atomic.append_line(self.path, json.dumps(record))
        self.saved[record["key"]] = record

    def remove(self) -> None:
        """Delete the file (the run finished and its results are written)."""
        self.path.unlink(missing_ok=True)

    def _read(self) -> dict[str, dict[str, Any]]:
        if not self.path.is_file():
            return {}
        saved = {}
        for line in self.path.read_text(encoding="utf-8").splitlines():
            try:
                record = json.loads(line)
                saved[record["key"]] = record
            except (ValueError, KeyError, TypeError):
                continue  # a line cut by a crash (the last one): that job runs again
        return saved


class _Progress:
    """One tqdm bar per ``map`` call (stage), with a fixed total; see the module docstring."""

    def __init__(self, enabled: bool) -> None:
        self.enabled, self.stages = enabled, 0

    def stage(self, episodes: int, done: int) -> tqdm:
        label = FIRST_STAGE if self.stages == 0 else LATER_STAGE.format(round=self.stages)
        self.stages += 1
        return tqdm(
            total=episodes,
            initial=done,
            unit="episode",
            desc=f"evaluate: {label}",
            disable=not self.enabled,
            dynamic_ncols=True,
            leave=self.stages == 1,
        )


class _BaseExecutor:
    """The shared ``map``: take stored jobs, run the rest (any order), store and count each as it finishes."""

    def __init__(self, progress: bool, store: JobStore | None, batch: bool = False, workers: int = 1) -> None:
        self.progress, self.store, self.batch = _Progress(progress), store, batch
        self.parallel = workers

    def _units(self, jobs: list[EpisodeJob]) -> list[tuple[EpisodeJob, ...]]:
        """The worker tasks: one job each, or (``batch``) the batches of :func:`batch_units`."""
        return batch_units(jobs, self.parallel) if self.batch else [(job,) for job in jobs]

    def _stream(self, jobs: list[EpisodeJob]) -> Iterator[JobResult]:
        raise NotImplementedError

    def map(self, jobs: Sequence[EpisodeJob]) -> list[JobResult]:
        """Run ``jobs`` (results in job order)."""
        results: dict[EpisodeJob, JobResult] = {}
        for job in dict.fromkeys(jobs):
            stored = self.store.get(job) if self.store is not None else None
            if stored is not None:
                results[job] = stored
        todo = [job for job in dict.fromkeys(jobs) if job not in results]
        done = sum(len(job.seeds) for job in results)
        with self.progress.stage(done + sum(len(job.seeds) for job in todo), done) as bar:
            for result in self._stream(todo):
                results[result.job] = result
                if self.store is not None:
                    self.store.add(result)
                bar.update(len(result.job.seeds))
        return [results[job] for job in jobs]


class LocalExecutor(_BaseExecutor):
    """Jobs on ``workers`` local processes (``ProcessPoolExecutor``); ``workers=1`` runs in-process."""

    def __init__(
        self,
        workers: int | None = None,
        progress: bool = True,
        function: JobFunction = run_job,
        store: JobStore | None = None,
        batch: bool = False,
    ) -> None:
        self.workers = workers or os.cpu_count() or 1
        super().__init__(progress, store, batch, self.workers)
        self.function = function
        self.pool: ProcessPoolExecutor | None = None

    def __enter__(self) -> LocalExecutor:
        if self.workers > 1:
            self.pool = pools.local_pool(self.workers, (run_job.__module__,))
        return self

    def __exit__(
        self, kind: type[BaseException] | None, value: BaseException | None, trace: TracebackType | None
    ) -> None:
        if self.pool is None:
            return
        pools.stop_pool(self.pool, interrupted=kind is not None)  # interrupted or failed: do not wait

    def _stream(self, jobs: list[EpisodeJob]) -> Iterator[JobResult]:
        if not self.batch:
            yield from self._stream_jobs(jobs)
            return
        units = self._units(jobs)
        if self.pool is None:
            for unit in units:
                yield from run_batch(unit)
            return
        pending: set[Future[list[JobResult]]] = {self.pool.submit(run_batch, unit) for unit in units}
        while pending:
            finished, pending = wait(pending, return_when=FIRST_COMPLETED)
            for future in finished:
                yield from future.result()

    def _stream_jobs(self, jobs: list[EpisodeJob]) -> Iterator[JobResult]:
        yield from pools.stream_local(self.pool, self.function, jobs)


class RayExecutor(_BaseExecutor):
    """Jobs as Ray tasks (``pip install 'edgefollow[ray]'``); connects to ``address`` or starts Ray locally."""

    def __init__(
        self,
        address: str | None = None,
        progress: bool = True,
        function: JobFunction = run_job,
        store: JobStore | None = None,
        batch: bool = False,
    ) -> None:
        try:
            import ray
        except ImportError as exc:
            raise ImportError(
                "executor 'ray': Ray is not installed; install it with pip install 'edgefollow[ray]' "
                "or use --executor local"
            ) from exc
        super().__init__(progress, store, batch, RAY_UNITS)
        self.ray, self.address = ray, address
        self.remote: Any = ray.remote(function)
        self.started = False
        self.batch_remote: Any = None

    def __enter__(self) -> RayExecutor:
        if not self.ray.is_initialized():
            self.ray.init(address=self.address, include_dashboard=False, log_to_driver=False)
            self.started = True
        return self

    def __exit__(
        self, kind: type[BaseException] | None, value: BaseException | None, trace: TracebackType | None
    ) -> None:
        if self.started:
            self.ray.shutdown()

    def _stream(self, jobs: list[EpisodeJob]) -> Iterator[JobResult]:
        if self.batch:
            self.batch_remote = self.batch_remote or self.ray.remote(run_batch)
            pending = [self.batch_remote.remote(unit) for unit in self._units(jobs)]
            while pending:
                ready, pending = self.ray.wait(pending, num_returns=1)
                yield from self.ray.get(ready[0])
            return
        yield from pools.stream_ray(self.ray, self.remote, jobs)


def batch_units(jobs: Sequence[EpisodeJob], workers: int = 1) -> list[tuple[EpisodeJob, ...]]:
    """Worker tasks for ``jobs``: the model backend's jobs of one controller together (any task).

    A batch holds at most ``MAX_BATCH_EPISODES`` episodes; the largest are halved until every worker has
    one (a batch's wall time is about its longest episode's, so fewer, larger batches waste workers).
    Jobs the batched backend does not run (PyBullet) are one task each.
    """
    groups: dict[str, list[EpisodeJob]] = {}
    units: list[list[EpisodeJob]] = []
    for job in jobs:
        if batchable(job.setting.task, job_kwargs(job.setting, job.tangential_speed)):
            groups.setdefault(job.setting.controller, []).append(job)
        else:
            units.append([job])
    for group in groups.values():
        unit: list[EpisodeJob] = []
        for job in group:
            if unit and sum(len(j.seeds) for j in unit) + len(job.seeds) > MAX_BATCH_EPISODES:
                units.append(unit)
                unit = []
            unit.append(job)
        units.append(unit)
    while len(units) < workers:
        largest = max(units, key=len)
        if len(largest) < 2:
            break
        units.remove(largest)
        units += [largest[: len(largest) // 2], largest[len(largest) // 2 :]]
    return [tuple(unit) for unit in units]


def make_executor(
    name: str,
    workers: int | None = None,
    progress: bool = True,
    address: str | None = None,
    store: JobStore | None = None,
    batch: bool = False,
) -> Executor:
    """``"local"`` (processes) or ``"ray"``; ``store`` keeps finished jobs for a resumed run.

    ``batch``: run the model backend's jobs as batched vector envs (:func:`batch_units`).
    """
    if name == "local":
        return LocalExecutor(workers, progress, run_job, store, batch)
    if name == "ray":
        return RayExecutor(address, progress, run_job, store, batch)
    raise ValueError(f"executor: expected one of {EXECUTORS}, got {name!r}.{suggest(name, EXECUTORS)}")
