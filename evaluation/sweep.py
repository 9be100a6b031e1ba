"""The evaluation grid: rms-vs-speed sweeps, tolerable-speed searches and the preview study, run as waves.

Wave 0 runs, for every leaderboard setting, the low speeds (2 and 5 mm/s, which a controller must pass),
the sweep speeds (10-100 mm/s, which are also coarse-scan points of the speed search) and the trace speed
(20 mm/s), and, for every preview-study setting, the trace speed. The speed searches then continue from
those known results, one wave per search round (:func:`edgefollow.evaluation.speed.search_speeds`), so
that every wave keeps all workers busy.
A job is never run twice: results are cached by job.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass, field

from edgefollow.evaluation.config import EvaluateConfig, seeded_agents
from edgefollow.evaluation.controllers import with_agent_options
from edgefollow.evaluation.executors import Executor
from edgefollow.evaluation.metrics import all_completed
from edgefollow.evaluation.runner import EpisodeJob, JobResult, Setting
from edgefollow.evaluation.speed import SPEED_DECIMALS, SpeedGrid, SpeedResult, search_speeds


@dataclass(frozen=True, order=True)
class Study:
    """A setting evaluated on a seed set (the unit of a leaderboard or preview-study row)."""

    setting: Setting
    seeds: tuple[int, ...]


@dataclass(frozen=True)
class EvaluationResults:
    """Everything an evaluation produced.

    Attributes:
        config: The configuration that produced it.
        main: Leaderboard studies (controller x task at the configured N_p and preview model, then the
            ``path_controllers`` with the path window), in config order.
        preview: Preview-study studies (controller x task x N_p).
        jobs: Result of every job run.
        speeds: Tolerable-speed search result of every study.
        seeded: Zoo agents run over training seeds: name -> the specs of its seeds ("ppo@0", ...); their
            studies are in ``main`` under those specs and aggregate into one row per setting.
    """

    config: EvaluateConfig
    main: tuple[Study, ...]
    preview: tuple[Study, ...]
    jobs: dict[EpisodeJob, JobResult]
    speeds: dict[Study, SpeedResult]
    seeded: dict[str, tuple[str, ...]] = field(default_factory=dict)

    @property
    def env_steps(self) -> int:
        """Control periods simulated in total."""
        return sum(e.steps for result in self.jobs.values() for e in result.episodes)

    def result(self, study: Study, speed: float) -> JobResult:
        """The job result of ``study`` at ``speed`` (m/s)."""
        return self.jobs[job_of(study, speed, self.config.trace_speed_m_s)]


class JobCache:
    """Runs jobs through an executor at most once each."""

    def __init__(self, executor: Executor) -> None:
        self.executor = executor
        self.results: dict[EpisodeJob, JobResult] = {}

    def run(self, jobs: Sequence[EpisodeJob]) -> list[JobResult]:
        """Results of ``jobs`` (in order), running the ones not yet known as one batch."""
        missing = [job for job in dict.fromkeys(jobs) if job not in self.results]
        self.results.update(zip(missing, self.executor.map(missing), strict=True))
        return [self.results[job] for job in jobs]


def job_of(study: Study, speed: float, trace_speed: float) -> EpisodeJob:
    """The job of ``study`` at ``speed`` (m/s); traces are kept at the trace speed only."""
    speed = round(speed, SPEED_DECIMALS)
    return EpisodeJob(study.setting, speed, study.seeds, keep_trace=speed == round(trace_speed, SPEED_DECIMALS))


def studies(
    config: EvaluateConfig, seeded: dict[str, tuple[str, ...]] | None = None
) -> tuple[tuple[Study, ...], tuple[Study, ...]]:
    """(leaderboard studies, preview-study studies) of ``config``, in config order.

    ``seeded`` (default: :func:`~edgefollow.evaluation.config.seeded_agents`): zoo agents whose leaderboard
    studies run once per training seed, under the specs ``"name@k"``.
    """
    options = tuple(sorted(config.env_options.items()))
    if seeded is None:
        seeded = seeded_agents(config, (*config.controllers, *config.path_controllers))

    def study(controller: str, task: str, preview_steps: int, seeds: tuple[int, ...], model: str) -> Study:
        own = with_agent_options(controller, options)  # an agent's history
        return Study(Setting(controller, task, config.backend, preview_steps, own, model), seeds)

    models = [(c, config.preview_model) for c in config.controllers] + [(c, "path") for c in config.path_controllers]
    main = tuple(
        study(spec, t, config.preview_steps, config.seeds, m)
        for c, m in models
        for t in config.tasks
        for spec in seeded.get(c, (c,))
    )
    ps = config.preview_study
    preview = (
        tuple(
            study(c, t, n, ps.seeds, config.preview_model)
            for c in ps.controllers
            for t in ps.tasks
            for n in ps.preview_steps
        )
        if ps.enabled
        else ()
    )
    return main, preview


def run_evaluation(config: EvaluateConfig, executor: Executor) -> EvaluationResults:
    """Run the whole grid of ``config`` on ``executor``."""
    seeded = seeded_agents(config, (*config.controllers, *config.path_controllers))
    main, preview = studies(config, seeded)
    return run_studies(config, main, preview, seeded, executor)


def run_studies(
    config: EvaluateConfig,
    main: tuple[Study, ...],
    preview: tuple[Study, ...],
    seeded: dict[str, tuple[str, ...]],
    executor: Executor,
) -> EvaluationResults:
    """Run ``main`` (low speeds, sweep speeds, trace speed, then the full search) and ``preview`` studies.

    ``config`` gives the speeds (search grid, sweep, trace); the studies may be any settings (the
    robustness suite passes its perturbed ones).
    """
    grid = SpeedGrid.from_config(config.search)
    cache = JobCache(executor)
    trace = config.trace_speed_m_s
    # The low speeds' long episodes first: the first wave is then balanced over the workers.
    speeds = sorted({*config.search.low_speeds_m_s, *config.sweep_speeds_m_s, trace})
    first = [job_of(s, v, trace) for s in main for v in speeds]
    cache.run(first + [job_of(s, trace, trace) for s in preview])
    keys = list(dict.fromkeys(main + preview))

    def evaluate(wave: list[tuple[Study, float]]) -> list[bool]:
        results = cache.run([job_of(study, speed, trace) for study, speed in wave])
        return [all_completed(r.episodes) for r in results]

    # The preview study's searches start at the coarse scan: the low speeds are a leaderboard check
    # (84 more N_p settings at 2 and 5 mm/s would double the default run's time).
    study_grid = dataclasses.replace(grid, low=())
    in_main = set(main)
    grid_of = {key: grid if key in in_main else study_grid for key in keys}
    speeds = search_speeds(keys, grid, evaluate, _known(cache.results, grid), grid_of=grid_of)
    return EvaluationResults(config, main, preview, dict(cache.results), speeds, seeded)


def _known(results: dict[EpisodeJob, JobResult], grid: SpeedGrid) -> dict[Study, dict[int, bool]]:
    """Grid speeds already evaluated, per study."""
    known: dict[Study, dict[int, bool]] = {}
    for job, result in results.items():
        index = grid.index(job.tangential_speed)
        if index is not None:
            known.setdefault(Study(job.setting, job.seeds), {})[index] = all_completed(result.episodes)
    return known
