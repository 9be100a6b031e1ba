"""The ``edgefollow tune`` subcommand: search a config's hyperparameters with Optuna (``pip install -e ".[optuna]"``).

Usage::

    edgefollow tune --config configs/agents/ppo.yaml --trials N --timesteps T --out DIR [--seed S] [--space FILE]

(see :mod:`edgefollow.evaluation.studies.tune`; the same command continues an interrupted study in DIR).
"""

from __future__ import annotations

import argparse
import logging
import pathlib
import sys
from typing import Any

from edgefollow.arguments import INTERRUPTED, USAGE_ERROR, int_at_least, output_dir

TUNE_DESCRIPTION = """Tune a training config's hyperparameters with Optuna (TPE, seeded by --seed).

Each trial trains the config with one draw of the space (--space, default configs/tuning/ppo_space.yaml)
for --timesteps env steps on the batched model backend and scores the agent: the fraction of episodes it
completes over the space's objective grid (tasks x speeds x seeds, nominal and perturbed envs). The study
lives in OUT/study.db: the same command continues it until it has --trials finished trials. After every
trial OUT/trials.csv (the trial table) and OUT/best.yaml (the best parameters as config keys) are written;
each trial's agent is kept in OUT/trials/<number>/. Needs Optuna: pip install -e ".[optuna]".
"""


def register(subparsers: Any) -> None:
    """Add the ``tune`` subcommand."""
    parser = subparsers.add_parser(
        "tune",
        help="tune a training config's hyperparameters with Optuna",
        description=TUNE_DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--config", required=True, type=pathlib.Path, help="YAML config (configs/agents/*.yaml)")
    parser.add_argument("--trials", required=True, type=int_at_least(1, "trial count"), help="finished trials wanted")
    parser.add_argument(
        "--timesteps", required=True, type=int_at_least(1, "env step count"), help="env steps trained per trial"
    )
    parser.add_argument("--out", required=True, type=output_dir, help="study folder (study.db, trials.csv, best.yaml)")
    parser.add_argument("--seed", type=int_at_least(0, "seed"), default=0, help="the sampler's seed (default 0)")
    parser.add_argument("--space", type=pathlib.Path, help="search space YAML (default configs/tuning/ppo_space.yaml)")
    parser.set_defaults(func=run_tune)


def run_tune(args: argparse.Namespace) -> int:
    """Check the input, run (or continue) the study, print the best parameters; returns the exit code."""
    from edgefollow.agents.config import load_config
    from edgefollow.evaluation.studies.tune import BEST_FILE, TRIALS_FILE, UsageError, best_yaml, tune
    from edgefollow.evaluation.studies.tune_space import DEFAULT_SPACE, load_space

    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    try:
        config = load_config(args.config)
        space = load_space(args.space or DEFAULT_SPACE, config)
        study = tune(config, space, args.trials, args.timesteps, args.out, args.seed, str(args.config))
    except FileNotFoundError as exc:
        print(f"edgefollow tune: --config: {exc}", file=sys.stderr)
        return USAGE_ERROR
    except (ValueError, UsageError) as exc:
        print(f"edgefollow tune: {exc}", file=sys.stderr)
        return USAGE_ERROR
    except KeyboardInterrupt:
        print(f"interrupted; finished trials are in {args.out / TRIALS_FILE} (the same command continues the study)",
              file=sys.stderr)  # fmt: skip
        return INTERRUPTED
    best = best_yaml(study, space)
    print(best if best is not None else "no trial finished")
    print(f"trials in {args.out / TRIALS_FILE}, best in {args.out / BEST_FILE}")
    return 0
