"""``edgefollow robustness``: the robustness suite (``evaluation/robustness.py``) into ``results/``.

Writes ``robustness.csv`` (one row per perturbation, controller and task; merged by key with earlier
runs), ``robustness_seeds.csv`` (the training seeds of the agents aggregated there, one row per seed and
perturbation, as ``leaderboard_seeds.csv`` is for the leaderboard), ``robustness.md`` ("where each
controller breaks", "against the standard controller", then the full table), ``robustness_config.json``
and ``figures/robustness.png``. An interrupted run keeps its finished jobs (``.robustness_jobs.jsonl``)
and the same command resumes from them.

Examples::

    edgefollow robustness                                  # every controller, Curved and Step, model backend
    edgefollow robustness --controllers standard fdp ppo --axes stiffness measurement_delay
    edgefollow robustness --quick                          # 2 controllers, 2 axes, into results/quick/
"""

from __future__ import annotations

import argparse
import json
import pathlib
import sys
import time
from typing import TYPE_CHECKING, Any

from edgefollow.envs.config import BACKENDS
from edgefollow.envs.tasks import TASK_NAMES
from edgefollow.evaluation.commands import (
    INTERRUPTED,
    USAGE_ERROR,
    Execution,
    add_execution_options,
    add_output_options,
)

from edgefollow.arguments import output_dir

if TYPE_CHECKING:
    from edgefollow.evaluation.robustness import RobustnessConfig

DEFAULT_OUT = pathlib.Path("results")
QUICK_OUT = DEFAULT_OUT / "quick"
JOBS_FILE = ".robustness_jobs.jsonl"
MARKDOWN_FILE = "robustness.md"
CONFIG_FILE = "robustness_config.json"


def register(subparsers: Any) -> None:
    """Add the ``robustness`` subcommand."""
    from edgefollow.evaluation.robustness import AXIS_NAMES

    p = subparsers.add_parser(
        "robustness",
        help="robustness suite: every controller under one perturbation at a time",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument(
        "--controllers",
        nargs="+",
        metavar="SPEC",
        help="as for evaluate (default: every classical and zoo one)",
    )
    p.add_argument(
        "--tasks", nargs="+", metavar="TASK", help=f"tasks from {', '.join(TASK_NAMES)} (default: curved step)"
    )
    p.add_argument("--axes", nargs="+", metavar="AXIS", help=f"perturbed arguments from {', '.join(AXIS_NAMES)}")
    p.add_argument("--backend", choices=BACKENDS, help="env backend (default: model)")
    p.add_argument("--seeds", help="evaluation seeds, e.g. 0-2 (default 0-2)")
    p.add_argument("--training-seeds", help="training seeds of the zoo agents, e.g. 0-4 (default 0-4)")
    p.add_argument("--quick", action="store_true", help="standard, fdp, two axes, seed 0, Curved, into results/quick/")
    add_execution_options(p)
    p.add_argument("--out", type=output_dir, help="output directory (default results/, with --quick results/quick/)")
    p.add_argument("--resume", action=argparse.BooleanOptionalAction, default=True, help="resume an interrupted run")
    add_output_options(p)
    p.set_defaults(func=run)


def default_config(quick: bool = False, **changes: Any) -> RobustnessConfig:
    """The suite without options (the full protocol's), or ``--quick``'s: standard, fdp, two axes, seed 0, Curved.

    ``changes`` replace fields; given ``controllers``, the default ones (and their warning about agents
    absent from the zoo) are never made.
    """
    from edgefollow.evaluation.robustness import RobustnessConfig

    quick_fields: dict[str, Any] = {}
    if quick:
        quick_fields = {"controllers": ("standard", "fdp"), "tasks": ("curved",),
                        "axes": ("stiffness", "measurement_delay"), "seeds": (0,)}  # fmt: skip
    return RobustnessConfig(**{**quick_fields, **changes})


def build_config(args: argparse.Namespace) -> RobustnessConfig:
    """The suite's config from the defaults (or ``--quick``) and the given options (:func:`run_config` checks it)."""
    from edgefollow.evaluation.commands import _names, parse_seeds

    changes: dict[str, Any] = {
        "controllers": _names("--controllers", args.controllers),
        "tasks": _names("--tasks", args.tasks),
        "axes": _names("--axes", args.axes),
        "backend": args.backend,
        "seeds": _seeds("--seeds", args.seeds, parse_seeds),
        "training_seeds": _seeds("--training-seeds", args.training_seeds, parse_seeds),
    }
    return default_config(args.quick, **{k: v for k, v in changes.items() if v is not None})


def _seeds(option: str, text: str | None, parse: Any) -> tuple[int, ...] | None:
    if text is None:
        return None
    try:
        return tuple(parse(text))
    except ValueError as exc:
        raise ValueError(str(exc).replace("--seeds", option, 1)) from None


def run(args: argparse.Namespace) -> int:
    """Run the suite described by ``args``; return the exit code."""
    try:
        config = build_config(args)
    except (ValueError, TypeError) as exc:
        print(f"edgefollow robustness: {exc}", file=sys.stderr)
        return USAGE_ERROR
    return run_config(config, args.out or (QUICK_OUT if args.quick else DEFAULT_OUT), Execution.from_args(args))


def run_config(config: RobustnessConfig, out: pathlib.Path, execution: Execution) -> int:
    """Run the suite of ``config`` into ``out``; return the exit code (130 when interrupted)."""
    try:
        config.validate()
    except (ValueError, TypeError) as exc:
        print(f"edgefollow robustness: {exc}", file=sys.stderr)
        return USAGE_ERROR
    try:
        return write(config, out, execution)
    except KeyboardInterrupt:
        print(f"edgefollow robustness: interrupted; finished jobs are kept in {out / JOBS_FILE}", file=sys.stderr)
        return INTERRUPTED
    except ImportError as exc:
        print(f"edgefollow robustness: {exc}", file=sys.stderr)
        return USAGE_ERROR


def write(config: RobustnessConfig, out: pathlib.Path, execution: Execution) -> int:
    """Run the suite and write its files under ``out``."""
    from edgefollow.evaluation import executors, robustness, robustness_summary
    from edgefollow.evaluation.leaderboard import upsert
    from edgefollow.evaluation.provenance import provenance

    from edgefollow import atomic

    digest = robustness.config_sha256(config)
    store = executors.JobStore(out / JOBS_FILE, digest, resume=execution.resume)
    if store.resumed:
        print(f"resuming: {store.resumed} finished jobs from {store.path}", file=sys.stderr)
    start = time.perf_counter()
    with executors.make_executor(
        execution.executor, execution.workers, execution.progress, execution.ray_address, store, execution.batch
    ) as ex:
        results = robustness.run_suite(config, ex)
    elapsed = time.perf_counter() - start
    stamp = provenance(digest)
    rows = robustness.suite_rows(results, config, stamp)
    merged = upsert(out / robustness.ROBUSTNESS.name, robustness.ROBUSTNESS, rows)
    seeds = robustness.suite_seed_rows(results, config, stamp)
    if seeds:
        upsert(out / robustness.ROBUSTNESS_SEEDS.name, robustness.ROBUSTNESS_SEEDS, seeds)
    atomic.write_text(out / CONFIG_FILE, json.dumps(config.to_dict(), indent=2, sort_keys=True, default=repr) + "\n")
    text = markdown(merged)
    atomic.write_text(out / MARKDOWN_FILE, text)
    if execution.figures:
        robustness_summary.robustness_figure(merged, out / "figures")
    store.remove()
    episodes = sum(len(job.seeds) for job in results.jobs)
    print(text)
    print(
        f"{episodes} episodes ({results.env_steps} env steps): {elapsed:.1f} s; "
        f"wrote {out}/{robustness.ROBUSTNESS.name}"
    )
    return 0


def markdown(rows: list[dict[str, str]]) -> str:
    """``robustness.md``: where each controller breaks, against the standard controller, then every row."""
    from edgefollow.evaluation import robustness, robustness_summary
    from edgefollow.evaluation.leaderboard import markdown_table

    columns = (
        ("perturbation", "perturbation"), ("value", "value"), ("unit", "unit"), ("controller", "controller"),
        ("task", "task"), ("speed", "tolerable speed (mm/s)"), ("ratio_to_nominal", "× nominal"),
        ("failure_reason", "failure"), ("rms_force_error_n", "rms @20 mm/s (N)"),
    )  # fmt: skip
    ratio = robustness.BREAK_RATIO
    return (
        "# Robustness: where each controller breaks\n\n"
        f'Per axis: the harshest perturbation\'s tolerable speed as a fraction of the nominal one; "breaks" '
        f"below {ratio} or on a low-speed failure.\n\n"
        + robustness_summary.breaks_markdown(rows)
        + "\n## Against the standard controller\n\n"
        f"A controller holds at a perturbation if it keeps {ratio}× its own nominal tolerable speed and passes "
        f'the low speeds. "Holds wherever the standard holds": at every perturbation where the standard '
        f'controller holds (the first one where not, with its ratio); "beyond": where it holds and the '
        f"standard controller does not.\n\n"
        + robustness_summary.against_markdown(rows)
        + "\n## Every perturbation\n\n"
        + markdown_table(rows, columns)
    )
