"""``edgefollow evaluate``: leaderboard, rms-vs-speed sweeps, tolerable speeds, preview study, figures.

Examples::

    edgefollow evaluate                       # the full default grid into results/
    edgefollow evaluate --quick               # reduced grid into results/quick/ (< 1 min)
    edgefollow evaluate --controllers standard fdp agents/zoo/ppo.zip --tasks step curved
    edgefollow evaluate --executor ray --no-preview-study
"""

from __future__ import annotations

import argparse
import dataclasses
import pathlib
import sys
import time
from typing import Any

from edgefollow.envs.config import BACKENDS
from edgefollow.envs.tasks import TASK_NAMES
from edgefollow.evaluation.config import (
    EXECUTORS,
    MIN_SEEDS_FOR_TOLERABLE_SPEED,
    EvaluateConfig,
    load_config,
    quick_config,
)

from edgefollow.cli import int_at_least, output_dir

DEFAULT_OUT = pathlib.Path("results")
QUICK_OUT = DEFAULT_OUT / "quick"
#: Exit code for invalid arguments (argparse's convention).
USAGE_ERROR = 2


def register(subparsers: Any) -> None:
    """Add the ``evaluate`` subcommand."""
    p = subparsers.add_parser(
        "evaluate",
        help="evaluate controllers: leaderboard, sweeps, figures",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--config", type=pathlib.Path, help="experiment YAML (e.g. configs/experiments/evaluate.yaml)")
    p.add_argument(
        "--controllers",
        nargs="+",
        metavar="SPEC",
        help="registry names, SB3 .zip paths or module:factory (comma or space separated)",
    )
    p.add_argument("--tasks", nargs="+", metavar="TASK", help=f"tasks from {', '.join(TASK_NAMES)}")
    p.add_argument("--backend", choices=BACKENDS, help="env backend (default: model)")
    p.add_argument("--seeds", help="evaluation seeds, e.g. 0-4 or 0,1,2 (default 0-4)")
    p.add_argument("--preview-steps", type=int, help="N_p of the leaderboard runs (default 5)")
    p.add_argument("--quick", action="store_true", help="reduced grid in under a minute (default out: results/quick)")
    p.add_argument(
        "--preview-study",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="run the preview-length study (default: on)",
    )
    p.add_argument("--executor", choices=EXECUTORS, default="local", help="local processes or Ray")
    p.add_argument("--ray-address", help="address of a running Ray cluster (default: start one locally)")
    p.add_argument(
        "--workers",
        type=int_at_least(1, "number of worker processes"),
        help="local worker processes (default: os.cpu_count())",
    )
    p.add_argument("--out", type=output_dir, help="output directory (default results/)")
    p.add_argument("--skip-figures", action="store_true", help="write the tables only")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def parse_seeds(text: str) -> tuple[int, ...]:
    """``"0-4"`` -> (0, 1, 2, 3, 4); ``"0,2,5"`` -> (0, 2, 5); ranges and lists combine."""
    seeds: list[int] = []
    for part in filter(None, text.replace(" ", "").split(",")):
        lo, dash, hi = part.partition("-")
        if not (lo.isdecimal() and (hi.isdecimal() if dash else True)):
            raise ValueError(f"--seeds: expected non-negative seeds or ranges, e.g. 0-4 or 0,1,2, got {text!r}")
        first, last = int(lo), int(hi or lo)
        if last < first:
            raise ValueError(f"--seeds: expected ranges low-high with low <= high, got {part!r} in {text!r}")
        seeds.extend(range(first, last + 1))
    if not seeds:
        raise ValueError(f"--seeds: expected at least one seed, e.g. 0-4 or 0,1,2, got {text!r}")
    return tuple(seeds)


def _names(values: list[str] | None) -> tuple[str, ...] | None:
    return None if values is None else tuple(n for v in values for n in v.split(",") if n)


def build_config(args: argparse.Namespace) -> EvaluateConfig:
    """The experiment configuration: defaults (or ``--quick``, or ``--config``) plus the given options."""
    config = load_config(args.config) if args.config else (quick_config() if args.quick else EvaluateConfig())
    changes: dict[str, Any] = {
        "controllers": _names(args.controllers),
        "tasks": _names(args.tasks),
        "backend": args.backend,
        "seeds": parse_seeds(args.seeds) if args.seeds else None,
        "preview_steps": args.preview_steps,
    }
    changes = {k: v for k, v in changes.items() if v is not None}
    if "seeds" in changes and config.trace_seed not in changes["seeds"]:
        changes["trace_seed"] = changes["seeds"][0]
    if args.preview_study is not None:
        changes["preview_study"] = dataclasses.replace(config.preview_study, enabled=args.preview_study)
    config = dataclasses.replace(config, **changes)
    config.validate()
    return config


def run(args: argparse.Namespace) -> int:
    """Run the evaluation described by ``args``; return the exit code."""
    try:
        config = build_config(args)
    except (ValueError, TypeError, OSError) as exc:
        print(f"edgefollow evaluate: {exc}", file=sys.stderr)
        return USAGE_ERROR
    if len(config.seeds) < MIN_SEEDS_FOR_TOLERABLE_SPEED:
        print(
            f"note: {len(config.seeds)} seeds; the benchmark's tolerable speed uses at least "
            f"{MIN_SEEDS_FOR_TOLERABLE_SPEED}",
            file=sys.stderr,
        )
    from edgefollow.evaluation.executors import make_executor
    from edgefollow.evaluation.outputs import write_results
    from edgefollow.evaluation.sweep import run_evaluation

    out = args.out or (QUICK_OUT if args.quick else DEFAULT_OUT)
    execution = {"executor": args.executor, "workers": args.workers, "ray_address": args.ray_address}
    start = time.perf_counter()
    try:
        with make_executor(args.executor, args.workers, not args.no_progress, args.ray_address) as executor:
            results = run_evaluation(config, executor)
    except ImportError as exc:
        print(f"edgefollow evaluate: {exc}", file=sys.stderr)
        return USAGE_ERROR
    elapsed = time.perf_counter() - start
    written = write_results(results, out, execution, draw_figures=not args.skip_figures)
    episodes = sum(len(job.seeds) for job in results.jobs)
    print((out / "leaderboard.md").read_text())
    print(
        f"{episodes} episodes ({results.env_steps} env steps) in {len(results.jobs)} jobs: {elapsed:.1f} s; "
        f"{time.perf_counter() - start:.1f} s with output; wrote {len(written)} files to {out}/"
    )
    return 0
