"""Batched episodes: many model-backend episodes of one controller stepped as one batched vector env.

:func:`run_rows` runs a list of :class:`EpisodeRow` (task, tangential speed, env overrides, evaluation
seed; the reset seed also draws the Random contour, the noise and the per-episode draws) for one controller
and returns, per row, the :class:`~edgefollow.evaluation.metrics.EpisodeMetrics` that
:func:`~edgefollow.evaluation.runner.run_episode` returns for the single env ``reset(seed=seed)``, bit for
bit: the rows run in :class:`~edgefollow.envs.batched.BatchedEdgeModel`, whose env i is the single env of
its seed (``tests/test_vector_seeding.py``), each with its own :class:`~edgefollow.envs.config.EnvConfig`
(speed and physics); an episode that ends leaves the batch, the others go on.

The controller's ``predict`` runs once per step for all rows that share it, so it must be batched: the
classical controllers of :mod:`edgefollow.baselines.policies` (``BatchedController``) and the zoo agents
whose actor runs in NumPy (:mod:`edgefollow.agents.inference`) are; for any other controller :func:`run_rows`
returns None and the caller runs single envs. A controller is built per (controller key, env) as the
single-env path builds it, and rows whose controllers are equal (the same state and parameters, the env's
config aside, which these controllers read only when they are built) share one ``predict``. A batched
matrix product sums in another order than one row's, so an agent's or a preview controller's action can
differ from the single-env path's in the last bits; the tests compare the evaluation's results.

:func:`run_batch` is the executor's unit: the :class:`~edgefollow.evaluation.runner.EpisodeJob` of one
controller (any tasks, test-split contours, speeds, seeds and env options: each row has its own contour
and config) in batches; jobs the batched backend cannot run (PyBullet, an unbatched controller) run on
single envs (:func:`~runner.run_job`).
"""

from __future__ import annotations

import contextlib
import dataclasses
from collections.abc import Callable, Hashable, Iterator, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from edgefollow.baselines.policies import batch_identity, is_stateless
from edgefollow.envs.config import EnvConfig
from edgefollow.envs.episode import END_MARGIN_M, REASON_NAMES, START_OFFSET_M
from edgefollow.evaluation.controllers import Policy, is_model_path, load_controller, training_budget
from edgefollow.evaluation.metrics import EpisodeMetrics, episode_metrics
from edgefollow.evaluation.protocol import checked_actions
from edgefollow.evaluation.runner import (
    EpisodeJob,
    JobResult,
    Setting,
    _share_models,
    env_of_task,
    run_job,
)

#: Episodes per batch at most (the traces of a batch are kept until it ends; ~24 bytes per episode step).
MAX_BATCH_EPISODES = 1024
#: A batch drops its finished envs once this fraction of them has finished.
COMPACT_FRACTION = 0.25

PolicyFactory = Callable[[Hashable, Any], Policy]
#: Controllers of the jobs' settings kept for later batches in this process (a preview design or a zoo agent
#: is costly to rebuild, docs/performance.md#design-measurements-behind-the-code; the robustness suite has
#: ~1,300 controller x configuration pairs, each used every round).
POLICY_CACHE_SIZE = 4096
_JOB_POLICIES: dict[tuple[Hashable, tuple], tuple[Policy, bytes | None]] = {}
#: The fixed contours of the tasks (catalogue tasks and test-split contours), by (task, options).
_TASK_CONTOURS: dict[tuple[str, str], Any] = {}


@dataclass(frozen=True)
class EpisodeRow:
    """One episode: ``reset(seed=seed)`` of the env ``env_kwargs`` (gym.make's, without the id) of ``task``.

    ``policy``: the key the batch's policy factory builds this row's controller from.
    """

    task: str
    env_kwargs: tuple[tuple[str, Any], ...]
    seed: int
    policy: Hashable = None
    keep_trace: bool = False


def batchable(task: str, env_kwargs: dict[str, Any]) -> bool:
    """Whether the batched backend runs this env: the model backend (sensor delays included)."""
    return env_kwargs.get("backend") == "model"


def job_kwargs(setting: Setting, speed: float) -> dict[str, Any]:
    """The env kwargs of :func:`~edgefollow.evaluation.runner.make_env` (without the id's own)."""
    return {
        "backend": setting.backend,
        "tangential_speed": speed,
        "preview_steps": setting.preview_steps,
        "preview_model": setting.preview_model,
        **dict(setting.env_options),
    }


# ------------------------------------------------------------------ the executor's unit
def run_batch(jobs: Sequence[EpisodeJob]) -> list[JobResult]:
    """Run ``jobs`` (results in their order): batched where the backend allows, else on single envs."""
    _share_models()
    results: dict[EpisodeJob, JobResult] = {}
    groups: dict[str, list[EpisodeJob]] = {}
    for job in dict.fromkeys(jobs):
        if batchable(job.setting.task, job_kwargs(job.setting, job.tangential_speed)):
            groups.setdefault(job.setting.controller, []).append(job)
        else:
            results[job] = run_job(job)
    for group in groups.values():  # even a few episodes: batched, a speed search of 5 seeds is cheaper
        results.update(_run_jobs(group))
    return [results[job] for job in jobs]


def _run_jobs(jobs: list[EpisodeJob]) -> dict[EpisodeJob, JobResult]:
    """One controller's jobs (any tasks) as batched rows (single envs if its controller is not batched)."""
    rows = [
        EpisodeRow(job.setting.task, _items(job_kwargs(job.setting, job.tangential_speed)), seed, job, job.keep_trace)
        for job in jobs
        for seed in job.seeds
    ]
    static = reads_config_only(jobs[0].setting.controller)

    def factory(job: Hashable, env: Any) -> Policy:
        assert isinstance(job, EpisodeJob)
        return load_controller(job.setting.controller, env)

    def key_of(job: Hashable) -> Hashable:  # a controller of the static config serves every task
        assert isinstance(job, EpisodeJob)
        return dataclasses.replace(job.setting, task="") if static else job.setting

    with _shared_models():
        metrics = run_rows(rows, factory, key_of, _JOB_POLICIES, static)
    budget = training_budget(_JOB_POLICIES[(key_of(jobs[0]), _without_speed(rows[0]))][0])
    while len(_JOB_POLICIES) > POLICY_CACHE_SIZE:
        _JOB_POLICIES.pop(next(iter(_JOB_POLICIES)))
    if metrics is None:
        return {job: run_job(job) for job in jobs}
    out: dict[EpisodeJob, list[EpisodeMetrics]] = {}
    for row, episode in zip(rows, metrics, strict=True):
        out.setdefault(row.policy, []).append(episode)
    return {job: JobResult(job, tuple(out[job]), budget) for job in jobs}


def reads_config_only(spec: str) -> bool:
    """Whether the controller ``spec`` is built from the env's static :class:`EnvConfig` alone.

    Registry names (the classical controllers and the zoo's agents: ``make_controller`` takes an
    ``EnvConfig``), run folders and saved SB3 models are; a ``module:factory`` gets a real env, which it
    may read as it likes. Such a controller is built once per env configuration and serves every task and
    contour (the benchmark's controllers never see the contour but through the observation).
    """
    return is_model_path(spec) or ":" not in spec


# ------------------------------------------------------------------ batched rows
def run_rows(
    rows: Sequence[EpisodeRow],
    factory: PolicyFactory,
    key_of: Callable[[Hashable], Hashable] = lambda key: key,
    cache: dict[tuple[Hashable, tuple], tuple[Policy, bytes | None]] | None = None,
    static: bool = False,
) -> list[EpisodeMetrics] | None:
    """The metrics of every row (in order), or None if a controller has no batched ``predict``.

    Args:
        rows: Episodes; every one must be :func:`batchable`.
        factory: ``factory(row.policy, env)``, the controller for a single env of the row's kwargs.
        key_of: Rows whose ``key_of(row.policy)`` and env kwargs (the speed aside) are equal get one controller.
        cache: (controller, its ``batch_identity`` when built) by that key, reused and filled (a batch
            starts every env's episode, which resets a reused controller's state for it).
        static: ``factory`` gets the row's :class:`EnvConfig` instead of a single env (controllers that
            read only the static configuration, :func:`reads_config_only`: no env is built for them).
    """
    policies = {} if cache is None else cache
    for row in rows:
        key = (key_of(row.policy), _without_speed(row))
        if key not in policies:
            if static:
                policy = factory(row.policy, _config(row))
            else:
                env = _single_env(row)
                try:
                    policy = factory(row.policy, env)
                finally:
                    env.close()
            policies[key] = (policy, batch_identity(policy))
    used = {(key_of(row.policy), _without_speed(row)) for row in rows}
    if any(policies[key][1] is None for key in used):
        return None
    shared: dict[bytes | None, Policy] = {}
    policy_of = {key: shared.setdefault(policies[key][1], policies[key][0]) for key in used}
    batches: dict[tuple, list[int]] = {}
    configs = [_config(row) for row in rows]
    for r, config in enumerate(configs):  # rows of every task and contour share a batch
        batches.setdefault(_shared_fields(config), []).append(r)
    out: list[EpisodeMetrics | None] = [None] * len(rows)
    for members in batches.values():
        for start in range(0, len(members), MAX_BATCH_EPISODES):
            part = members[start : start + MAX_BATCH_EPISODES]
            groups = _policy_groups([policy_of[(key_of(rows[r].policy), _without_speed(rows[r]))] for r in part])
            episodes = _run([rows[r] for r in part], [configs[r] for r in part], groups)
            for r, episode in zip(part, episodes, strict=True):
                out[r] = episode
    return out


def _policy_groups(policies: list[Policy]) -> list[tuple[Policy, np.ndarray]]:
    """(policy, the batch rows it drives) for every distinct policy object."""
    rows: dict[int, list[int]] = {}
    by_id: dict[int, Policy] = {}
    for r, policy in enumerate(policies):
        rows.setdefault(id(policy), []).append(r)
        by_id[id(policy)] = policy
    return [(by_id[key], np.array(members)) for key, members in rows.items()]


def _run(
    rows: list[EpisodeRow], configs: list[EnvConfig], groups: list[tuple[Policy, np.ndarray]]
) -> list[EpisodeMetrics]:
    """Step the rows (any tasks) in one :class:`BatchedEdgeModel` until every episode ended; their metrics."""
    from edgefollow.envs.batched import BatchedEdgeModel

    n = len(rows)
    contours = [_row_contour(row.task, config) for row, config in zip(rows, configs, strict=True)]
    model = BatchedEdgeModel(
        n, "straight", configs[0], num_threads=_threads(), row_configs=configs, row_contours=contours
    )
    model.reset(slice(None), seed=[row.seed for row in rows])
    obs = model.observe()[0]  # obs[e]: episode e's latest observation (finished ones keep their last)
    length = model.contour_length
    ids = np.arange(n)  # the episode of each model row
    live = np.ones(n, dtype=bool)  # per model row: its episode is still running
    reason = np.empty(n, dtype=object)
    arc = np.zeros(n)
    trace: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
    actions = np.zeros((n, 1), dtype=np.float32)
    start = True
    stateless = [is_stateless(policy) for policy, _ in groups]
    names = [_spec(rows[members[0]].policy) for _, members in groups]  # named if a controller breaks the protocol
    alive = np.ones(n, dtype=bool)  # per episode: still running
    starts, running_on = np.ones(n, dtype=bool), np.zeros(n, dtype=bool)  # episode_start flags
    while True:
        flags = starts if start else running_on
        for (policy, members), pure, name in zip(groups, stateless, names, strict=True):
            if pure:  # a function of the observation alone: only the running episodes
                members = members[alive[members]]  # noqa: PLW2901
                if not members.size:  # every episode of this policy has ended
                    continue
            # else each policy sees its whole group (its per-env state stays aligned)
            returned = policy.predict(obs[members], episode_start=flags[members], deterministic=True)
            actions[members] = checked_actions(name, returned, len(members))
        start = False
        out = model.advance(actions[ids])  # the period's records (model.step without its info dict)
        running = ids[live]
        bias = model.params["bias_force"][live]  # f_d: info["force_error"] is the sensed |F| - f_d
        trace.append((running, out["force"][live] - bias, out["v_n"][live]))
        obs[running] = model.obs[live]
        ended = live & ((out["code"] > 0) | out["truncated"])
        if ended.any():
            reason[ids[ended]], arc[ids[ended]] = REASON_NAMES[out["code"][ended]], out["arc"][ended]
            live &= ~ended
            alive[ids[ended]] = False
            if not live.any():
                break
            if (~live).sum() >= COMPACT_FRACTION * len(live):
                keep = np.flatnonzero(live)
                model.keep(keep)
                ids, live = ids[keep], live[keep]
        actions[ids[~live]] = 0.0  # finished envs still in the batch: stepped, not recorded
    return _metrics(rows, trace, reason, arc, length)


def _metrics(
    rows: list[EpisodeRow],
    trace: list[tuple[np.ndarray, np.ndarray, np.ndarray]],
    reason: np.ndarray,
    arc: np.ndarray,
    length: np.ndarray,
) -> list[EpisodeMetrics]:
    """:func:`episode_metrics` of every episode from the per-step records (episode, e, v_n)."""
    ids = np.concatenate([t[0] for t in trace])
    order = np.argsort(ids, kind="stable")  # per episode, its steps in order
    errors, commands = np.concatenate([t[1] for t in trace])[order], np.concatenate([t[2] for t in trace])[order]
    bounds = np.concatenate(([0], np.cumsum(np.bincount(ids, minlength=len(rows)))))
    out = []
    for e, row in enumerate(rows):
        lo, hi = bounds[e], bounds[e + 1]
        span = length[e] - END_MARGIN_M - START_OFFSET_M
        completion = (float(arc[e]) - START_OFFSET_M) / span  # as runner.completion
        out.append(episode_metrics(errors[lo:hi], commands[lo:hi], reason[e], completion, row.keep_trace))
    return out


# ------------------------------------------------------------------ helpers
def _spec(key: Hashable) -> str:
    """The controller spec of a row's policy key (a job's controller, or the key itself)."""
    return key.setting.controller if isinstance(key, EpisodeJob) else str(key)


def _threads() -> int | None:
    """The kernels' threads: one in a worker process (the workers share the cores), else all."""
    import multiprocessing

    return None if multiprocessing.parent_process() is None else 1


def _row_contour(task: str, config: EnvConfig) -> Any:
    """A row's contour for ``row_contours``: "random" (drawn per episode) or the task's fixed contour."""
    if task == "random":
        return "random"
    kind, _, name = task.partition(":")
    options = {"name": name} if name else config.contour_options
    key = (kind, repr(sorted(options.items())))
    if key not in _TASK_CONTOURS:  # built once per process
        from edgefollow.envs.tasks import make_contour

        _TASK_CONTOURS[key] = make_contour(kind, None, options)
    return _TASK_CONTOURS[key]


def _config(row: EpisodeRow) -> EnvConfig:
    """The row's env config (the test split's contour name is the batch's contour, not an option)."""
    return EnvConfig.from_kwargs(dict(row.env_kwargs))


def _shared_fields(config: EnvConfig) -> tuple[str, ...]:
    from edgefollow.envs.batched import SHARED_FIELDS

    return tuple(repr(getattr(config, name)) for name in SHARED_FIELDS)


def _items(kwargs: dict[str, Any]) -> tuple[tuple[str, Any], ...]:
    return tuple(kwargs.items())


def _without_speed(row: EpisodeRow) -> tuple:
    return tuple((k, repr(v)) for k, v in row.env_kwargs if k != "tangential_speed")


def _single_env(row: EpisodeRow) -> Any:
    """The single env of ``row`` (a controller is built for it as the single-env path builds it)."""
    import gymnasium as gym

    env_id, extra = env_of_task(row.task)
    return gym.make(env_id, **extra, **dict(row.env_kwargs), disable_env_checker=True)


@contextlib.contextmanager
def _shared_models() -> Iterator[None]:
    """Load a zoo agent's network once for all the controllers of a batch (restored afterwards)."""
    from edgefollow.agents import policies

    was = bool(getattr(policies, "_SHARING", False))
    policies.share_loaded_models(True)
    try:
        yield
    finally:
        if not was:
            policies.share_loaded_models(False)
