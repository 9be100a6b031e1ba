"""``edgefollow reproduce NAME``: retrain a zoo agent's seeds from their saved configs and check them.

Usage::

    edgefollow reproduce ppo_robust --seeds 0-4 --workers 2
    edgefollow reproduce ppo --seeds 0,1 --timesteps 100000 --tasks step curved

Each seed k is retrained from ``agents/zoo/NAME/seed<k>/config.yaml`` (its resolved training config) with
the multi-seed training of ``edgefollow train --seeds`` (:mod:`edgefollow.agents.seeds`), into
``OUT/retrained/seed<k>/`` (default ``OUT``: ``runs/reproduce/NAME``). Then the shipped seeds
(``NAME@k``) and the retrained ones are evaluated side by side with the leaderboard's tolerable-speed
search on the model backend (evaluation seeds 0-4, the agent's own N_p and preview window), and for
every task the report says:

* whether the retrained seeds' IQM lies inside the shipped seeds' 95 % bootstrap interval
  (:mod:`edgefollow.evaluation.statistics`);
* whether each seed's speed agrees with its shipped twin: within :data:`SEED_TOLERANCE_MM_S` or
  :data:`SEED_TOLERANCE_FRACTION` of the shipped speed, whichever is larger, and on the same side of
  a low-speed failure (0 on one side only never agrees).

A retrain reproduces an agent bit for bit only on a machine whose CPU runs torch's kernels as the
training machine's did; elsewhere the agent differs in its last digits and training drifts from there,
so the interval check is the claim, and the per-seed check says how far each seed drifted. The report is
``OUT/reproduce.csv`` (one row per task and seed) and ``OUT/reproduce.md``; the exit code is 1 if some
task's IQM falls outside the interval. ``--timesteps`` overrides the budget (a small one is a smoke
test, which does not reproduce the agent).
"""

from __future__ import annotations

import argparse
import dataclasses
import pathlib
import sys
import time
from collections.abc import Sequence
from typing import Any

from edgefollow.evaluation.statistics import Interval, iqm_interval

from edgefollow.arguments import USAGE_ERROR, int_at_least, output_dir

#: Default output folder of ``reproduce NAME``: ``runs/reproduce/NAME`` (git-ignored).
RUNS_DIR = pathlib.Path("runs") / "reproduce"
#: Retrained seed k goes to ``OUT/retrained/seed<k>``.
RETRAINED_DIR = "retrained"
#: Per-seed agreement: |retrained - shipped| <= max(this, SEED_TOLERANCE_FRACTION x shipped) (mm/s). 10 mm/s
#: is one coarse step of the speed search, the resolution at which the scan brackets a failure.
SEED_TOLERANCE_MM_S = 10.0
#: Relative part of the per-seed tolerance: learned agents' speeds on the smooth edges span a factor ~2
#: over training seeds (ppo_robust on Straight on PyBullet: 112-269 mm/s), so a retrain that lands 20 % away is the
#: same kind of agent.
SEED_TOLERANCE_FRACTION = 0.20
REPORT_CSV = "reproduce.csv"
REPORT_MD = "reproduce.md"
#: Exit code when some task did not reproduce.
NOT_REPRODUCED = 1
HELP = "retrain a zoo agent's seeds and check them against the shipped ones"


def seed_agrees(shipped_mm_s: float, retrained_mm_s: float) -> bool:
    """True if a retrained seed's speed is within the per-seed tolerance of its shipped twin (mm/s)."""
    if (shipped_mm_s == 0) != (retrained_mm_s == 0):  # a low-speed failure on one side only
        return False
    return abs(retrained_mm_s - shipped_mm_s) <= max(SEED_TOLERANCE_MM_S, SEED_TOLERANCE_FRACTION * shipped_mm_s)


@dataclasses.dataclass(frozen=True)
class TaskComparison:
    """The shipped and retrained seeds' tolerable speeds on one task (mm/s, in seed order)."""

    task: str
    seeds: tuple[int, ...]
    shipped: tuple[float, ...]
    retrained: tuple[float, ...]

    def __post_init__(self) -> None:
        if not (len(self.seeds) == len(self.shipped) == len(self.retrained) > 0):
            raise ValueError(
                f"TaskComparison {self.task}: expected one shipped and one retrained speed per seed, got "
                f"{len(self.seeds)} seeds, {len(self.shipped)} shipped, {len(self.retrained)} retrained"
            )

    @property
    def shipped_iqm(self) -> Interval:
        """IQM of the shipped seeds with its 95 % bootstrap interval."""
        return iqm_interval(self.shipped)

    @property
    def retrained_iqm(self) -> Interval:
        """IQM of the retrained seeds with its 95 % bootstrap interval."""
        return iqm_interval(self.retrained)

    @property
    def inside(self) -> bool:
        """The retrained IQM lies inside the shipped seeds' interval (the reproduction claim)."""
        shipped = self.shipped_iqm
        return shipped.low <= self.retrained_iqm.value <= shipped.high

    @property
    def agreeing(self) -> tuple[bool, ...]:
        """Per seed: :func:`seed_agrees`."""
        return tuple(seed_agrees(a, b) for a, b in zip(self.shipped, self.retrained, strict=True))


def register(subparsers: Any) -> None:
    """Add the ``reproduce`` subcommand."""
    from edgefollow.envs.tasks import TASK_NAMES

    p = subparsers.add_parser(
        "reproduce", help=HELP, description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument("name", metavar="NAME", help="a zoo agent (agents/zoo/NAME), e.g. ppo_robust")
    p.add_argument("--seeds", default="0-4", help="training seeds to retrain, e.g. 0-4 or 0,2 (default 0-4)")
    p.add_argument("--workers", type=int_at_least(1, "number of worker processes"), help="default: CPUs")
    p.add_argument("--timesteps", type=int_at_least(1, "env step count"), help="override the training budget")
    p.add_argument("--tasks", nargs="+", choices=TASK_NAMES, default=list(TASK_NAMES), help="default: all four")
    p.add_argument("--out", type=output_dir, help="output folder (default runs/reproduce/NAME)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar in the evaluation")
    p.set_defaults(func=run)


def check_name_and_seeds(name: str, text: str) -> tuple[int, ...]:
    """The seeds of ``--seeds`` (each present in the zoo for ``name``).

    Raises:
        ValueError: ``name`` is not a zoo agent (with a "did you mean"), or ``text`` is not a seed list or
            names seeds the zoo does not have.
    """
    from edgefollow.agents.catalogue import zoo_agents, zoo_seeds
    from edgefollow.agents.seeds import parse_seeds

    from edgefollow.validation import suggest

    names = zoo_agents()
    if name not in names:
        raise ValueError(f"NAME: expected an agent of the zoo {names}, got {name!r}.{suggest(name, names)}")
    present = zoo_seeds(name)
    seeds = parse_seeds(text)
    missing = [seed for seed in seeds if seed not in present]
    if missing:
        raise ValueError(f"--seeds: expected seeds of the zoo's {name!r} {list(present)}, got {missing} not there")
    return seeds


def retrain(name: str, seeds: Sequence[int], out: pathlib.Path, timesteps: int | None, workers: int | None) -> None:
    """Train every seed from its zoo config into ``out/retrained/seed<k>``.

    Raises:
        RuntimeError: some seed failed (its error and log named).
    """
    from edgefollow.agents import seeds as training
    from edgefollow.agents.catalogue import ZOO_DIR

    overrides = ["progress_bar=false", *([f"n_timesteps={timesteps}"] if timesteps is not None else [])]
    jobs = [
        job
        for seed in seeds
        for job in training.seed_jobs(
            ZOO_DIR / name / f"seed{seed}" / "config.yaml", overrides, [seed], out_of=lambda k: retrained_dir(out, k)
        )
    ]
    start = time.perf_counter()
    outcomes = training.train_seeds(jobs, "local", workers)
    failed = [o for o in outcomes if not o.ok]
    if failed:
        details = "; ".join(f"seed {o.job.seed}: {o.error.splitlines()[0]} ({o.job.out_dir})" for o in failed)
        raise RuntimeError(f"retraining failed: {details}")
    print(f"retrained seeds {list(seeds)} of {name} in {time.perf_counter() - start:.0f} s", file=sys.stderr)


def retrained_dir(out: pathlib.Path, seed: int) -> pathlib.Path:
    """Where seed ``seed`` is retrained."""
    return out / RETRAINED_DIR / f"seed{seed}"


def evaluation_config(name: str, seeds: Sequence[int], out: pathlib.Path, tasks: Sequence[str]) -> Any:
    """The leaderboard's model-backend grid for the shipped (``NAME@k``) and retrained seeds, one agent each."""
    from edgefollow.agents.catalogue import ZOO_DIR
    from edgefollow.agents.config import load_config
    from edgefollow.envs.config import EnvConfig
    from edgefollow.evaluation.config import EvaluateConfig, PreviewStudy

    env = EnvConfig.from_kwargs(load_config(ZOO_DIR / name / f"seed{seeds[0]}" / "config.yaml").env_kwargs)
    specs = (*(f"{name}@{k}" for k in seeds), *(str(retrained_dir(out, k)) for k in seeds))
    config = EvaluateConfig(
        controllers=specs,
        tasks=tuple(tasks),
        backend="model",
        preview_steps=env.preview_steps,
        preview_model=env.preview_model,
        path_controllers=(),
        preview_study=PreviewStudy(enabled=False),
        training_seeds=(),
    )
    config.validate()
    return config


def compare(
    name: str, seeds: Sequence[int], out: pathlib.Path, tasks: Sequence[str], args: Any
) -> list[TaskComparison]:
    """Evaluate the shipped and the retrained seeds; one comparison per task."""
    from edgefollow.evaluation import executors
    from edgefollow.evaluation.sweep import run_evaluation

    config = evaluation_config(name, seeds, out, tasks)
    with executors.make_executor("local", args.workers, not args.no_progress, batch=True) as executor:
        results = run_evaluation(config, executor)
    speed = {(s.setting.controller, s.setting.task): 1000.0 * r.top_speed for s, r in results.speeds.items()}
    return [
        TaskComparison(
            task,
            tuple(seeds),
            tuple(round(speed[f"{name}@{k}", task], 1) for k in seeds),
            tuple(round(speed[str(retrained_dir(out, k)), task], 1) for k in seeds),
        )
        for task in tasks
    ]


def report_csv(comparisons: Sequence[TaskComparison]) -> str:
    """One row per task and seed: both speeds, the seed's agreement and the task's IQMs and verdict."""
    header = ("task,training_seed,shipped_mm_s,retrained_mm_s,difference_mm_s,seed_agrees,shipped_iqm_mm_s,"
              "shipped_ci_low_mm_s,shipped_ci_high_mm_s,retrained_iqm_mm_s,iqm_inside_interval")  # fmt: skip
    lines = [header]
    for c in comparisons:
        shipped, retrained = c.shipped_iqm, c.retrained_iqm
        task = (f"{shipped.value:.1f},{shipped.low:.1f},{shipped.high:.1f},{retrained.value:.1f},"
                f"{_yes(c.inside)}")  # fmt: skip
        for seed, a, b, ok in zip(c.seeds, c.shipped, c.retrained, c.agreeing, strict=True):
            lines.append(f"{c.task},{seed},{a:.1f},{b:.1f},{b - a:+.1f},{_yes(ok)},{task}")
    return "\n".join(lines) + "\n"


def report_markdown(name: str, comparisons: Sequence[TaskComparison], timesteps: int | None) -> str:
    """The per-task table: shipped IQM [interval], retrained IQM, inside, per-seed speeds and agreement."""
    budget = f"{timesteps:,} env steps (--timesteps)" if timesteps is not None else "the zoo's budget"
    lines = [
        f"# Reproduction of `{name}`: seeds {', '.join(map(str, comparisons[0].seeds))}, {budget}",
        "",
        "Tolerable speed (mm/s) on the model backend, evaluation seeds 0-4. Seeds agree within "
        f"max({SEED_TOLERANCE_MM_S:g} mm/s, {SEED_TOLERANCE_FRACTION:.0%} of the shipped speed).",
        "",
        "| task | shipped IQM [95 % interval] | retrained IQM | inside | shipped per seed | retrained per seed "
        "| seeds agreeing |",
        "|---|---|---|---|---|---|---|",
    ]
    for c in comparisons:
        s, r = c.shipped_iqm, c.retrained_iqm
        per = " / ".join
        lines.append(
            f"| {c.task} | {s.value:.1f} [{s.low:.1f}, {s.high:.1f}] | {r.value:.1f} | {_yes(c.inside)} | "
            f"{per(f'{v:g}' for v in c.shipped)} | {per(f'{v:g}' for v in c.retrained)} | "
            f"{sum(c.agreeing)}/{len(c.seeds)} |"
        )
    verdict = "reproduces" if all(c.inside for c in comparisons) else "does NOT reproduce"
    lines += ["", f"`{name}` {verdict} inside the shipped seeds' intervals on every task."]
    return "\n".join(lines) + "\n"


def _yes(value: bool) -> str:
    return "yes" if value else "no"


def run(args: argparse.Namespace) -> int:
    """Check the arguments, retrain, evaluate, write and print the report; returns the exit code."""
    from edgefollow import atomic

    try:
        seeds = check_name_and_seeds(args.name, args.seeds)
    except ValueError as exc:
        print(f"edgefollow reproduce: {exc}", file=sys.stderr)
        return USAGE_ERROR
    out = args.out or RUNS_DIR / args.name
    start = time.perf_counter()
    try:
        retrain(args.name, seeds, out, args.timesteps, args.workers)
    except RuntimeError as exc:
        print(f"edgefollow reproduce: {exc}", file=sys.stderr)
        return NOT_REPRODUCED
    comparisons = compare(args.name, seeds, out, args.tasks, args)
    atomic.write_text(out / REPORT_CSV, report_csv(comparisons))
    markdown = report_markdown(args.name, comparisons, args.timesteps)
    atomic.write_text(out / REPORT_MD, markdown)
    print(markdown)
    print(f"{time.perf_counter() - start:.0f} s; wrote {out / REPORT_CSV} and {out / REPORT_MD}")
    return 0 if all(c.inside for c in comparisons) else NOT_REPRODUCED
