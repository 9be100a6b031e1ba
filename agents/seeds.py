"""Train one config over several training seeds, in parallel on local processes or Ray tasks.

``edgefollow train --config C --seeds 0-4`` builds one :class:`SeedJob` per seed (the config with its
``seed`` overridden) and runs :func:`train_seed` on each through the shared process pools
(:mod:`edgefollow.pools`: a ``ProcessPoolExecutor``, or Ray tasks with ``ray.init()``
locally or ``ray.init(address=...)`` on a cluster). Each run writes what a single-seed run writes into
its own folder, ``runs/<config>_seed<k>/`` (or ``<out-root>/<config>/seed<k>/``), plus its console output
in ``train.log`` there. A seed that raises is reported with its error and the others go on; training is
reproducible (same config and seed, same parameters), so the executor and the number of workers never
change an agent.
"""

from __future__ import annotations

import contextlib
import dataclasses
import importlib.util
import os
import pathlib
import shlex
import time
import traceback
from collections.abc import Callable, Sequence
from typing import Any

from edgefollow import pools

#: Where the seeds run (:func:`edgefollow.pools.map_jobs`).
EXECUTORS = ("local", "ray")
#: Each seed's console output (SB3 log, progress bar, warnings), in its run folder.
LOG_FILE = "train.log"
#: Lines of a failed seed's traceback kept in its outcome.
TRACEBACK_LINES = 12
RAY_MISSING = (
    "executor 'ray': Ray is not installed; install it with pip install -e \".[ray]\" (from a clone; "
    'pip install "edgefollow[ray]" otherwise) or use --executor local'
)


def parse_seeds(text: str) -> tuple[int, ...]:
    """``"0-4"`` -> (0, 1, 2, 3, 4); ``"0,2,7"``, ``"3"`` and ``"0-2,7"`` too (ascending, no repeats).

    Raises:
        ValueError: not a list of non-negative integers and ``a-b`` ranges with a <= b, or a repeat.
    """
    seeds: list[int] = []
    for part in text.split(","):
        low, dash, high = part.strip().partition("-")
        if not low.isdigit() or (dash and not high.isdigit()):
            raise ValueError(f"seeds: expected seeds like 0-4, 0,2,7 or 0-2,7 (non-negative integers), got {text!r}")
        first, last = int(low), int(high) if dash else int(low)
        if last < first:
            raise ValueError(f"seeds: expected a range low-high with low <= high, got {part.strip()!r} in {text!r}")
        seeds += range(first, last + 1)
    repeated = sorted({seed for seed in seeds if seeds.count(seed) > 1})
    if repeated:
        raise ValueError(f"seeds: expected each seed once, got {repeated} more than once in {text!r}")
    return tuple(sorted(seeds))


@dataclasses.dataclass(frozen=True)
class SeedJob:
    """One training run: the resolved config (YAML, its ``seed`` set), its run folder and command line."""

    config_yaml: str
    out_dir: str
    command: str
    seed: int

    @property
    def seeds(self) -> tuple[int, ...]:
        """The job's seed, as the executors count jobs (by their seeds)."""
        return (self.seed,)


@dataclasses.dataclass(frozen=True)
class SeedOutcome:
    """What one seed's run gave: ``error`` is empty on success (then ``summary`` is the run's summary.json)."""

    job: SeedJob
    timesteps: int
    wall_time_s: float
    error: str = ""
    summary: dict[str, Any] = dataclasses.field(default_factory=dict, hash=False, compare=False)

    @property
    def ok(self) -> bool:
        """True if the seed trained to the end and saved its agent."""
        return not self.error


def run_dir(config_path: pathlib.Path, seed: int, out_root: pathlib.Path | None) -> pathlib.Path:
    """``runs/<config>_seed<k>`` (single-seed default), or ``<out_root>/<config>/seed<k>``."""
    from edgefollow.agents.commands import RUNS_DIR

    if out_root is None:
        return RUNS_DIR / f"{config_path.stem}_seed{seed}"
    return out_root / config_path.stem / f"seed{seed}"


def seed_jobs(
    config_path: pathlib.Path,
    overrides: Sequence[str],
    seeds: Sequence[int],
    out_root: pathlib.Path | None = None,
    out_of: Callable[[int], pathlib.Path] | None = None,
) -> list[SeedJob]:
    """One job per seed; each config is loaded (and checked) here, before any training starts.

    ``out_of(seed)``: the run folder of a seed, if not :func:`run_dir`'s (the ablation's ``DIR/<variant>/seed<k>``).

    Raises:
        ValueError: an override sets ``seed`` (the seeds come from ``seeds``), or the config is invalid.
    """
    from edgefollow.agents.config import load_config, parse_override

    if any(parse_override(item)[0] == "seed" for item in overrides):
        raise ValueError("seed: set by --seeds; drop the seed=... override (or train one seed without --seeds)")
    jobs = []
    for seed in seeds:
        config = load_config(config_path, [*overrides, f"seed={seed}"])
        out = out_of(seed) if out_of is not None else run_dir(config_path, seed, out_root)
        argv = ["edgefollow", "train", "--config", str(config_path), *overrides, f"seed={seed}", "--out", str(out)]
        jobs.append(SeedJob(config.to_yaml(), str(out), shlex.join(argv), seed))
    return jobs


def train_seed(job: SeedJob) -> SeedOutcome:
    """Train one job (in a worker); its output goes to ``train.log`` in its run folder, errors into the outcome.

    The log is written through :func:`edgefollow.atomic.atomic_path`: while the seed trains it is the
    temporary ``.train.log.*.tmp.log`` beside it. A Ctrl-C of an in-process run (one worker) stops the
    whole set: it is raised again after train saved its checkpoint.
    """
    from edgefollow.atomic import atomic_path

    out = pathlib.Path(job.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    with atomic_path(out / LOG_FILE) as temp, temp.open("w") as log:
        with contextlib.redirect_stdout(log), contextlib.redirect_stderr(log):
            outcome = _train_or_report(job)
    return outcome


def _train_or_report(job: SeedJob) -> SeedOutcome:
    """Run :func:`~edgefollow.agents.train.train`; an exception becomes the outcome's error (with its traceback)."""
    import yaml
    from edgefollow.agents.config import TrainConfig
    from edgefollow.agents.train import train

    start = time.perf_counter()
    try:
        config = TrainConfig.from_dict(yaml.safe_load(job.config_yaml))
        result = train(config, job.out_dir, command=job.command)
    except Exception as exc:  # noqa: BLE001 - one seed's failure is reported, the others go on
        lines = traceback.format_exc().strip().splitlines()[-TRACEBACK_LINES:]
        print("\n".join(lines))  # into the seed's log as well
        return SeedOutcome(job, 0, time.perf_counter() - start, f"{type(exc).__name__}: {exc}\n" + "\n".join(lines))
    if result.interrupted:
        raise KeyboardInterrupt
    return SeedOutcome(job, result.timesteps, result.wall_time_s, summary=result.summary)


def check_executor(name: str) -> None:
    """Raise ``ValueError`` for an unknown executor and ``ImportError`` (how to install it) if Ray is missing."""
    from edgefollow.validation import suggest

    if name not in EXECUTORS:
        raise ValueError(f"executor: expected one of {EXECUTORS}, got {name!r}.{suggest(name, EXECUTORS)}")
    if name == "ray" and importlib.util.find_spec("ray") is None:
        raise ImportError(RAY_MISSING)


def train_seeds(
    jobs: Sequence[SeedJob], executor: str = "local", workers: int | None = None, address: str | None = None
) -> list[SeedOutcome]:
    """Run ``jobs`` on local processes (``workers``, default: one per CPU, at most one per job) or on Ray.

    Returns:
        One outcome per job, in job order (failed seeds included, with their error).
    """
    check_executor(executor)
    count = max(min(workers or os.cpu_count() or 1, len(jobs)), 1)
    return pools.map_jobs(train_seed, list(jobs), executor, count, address)
