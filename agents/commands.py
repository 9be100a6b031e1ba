"""The ``edgefollow train`` subcommand.

Usage::

    edgefollow train --config configs/agents/ppo.yaml [key=value ...] [--resume PATH] [--out DIR]

Overrides are ``key=value`` with dotted keys into mappings (``hyperparams.learning_rate=1.0e-4``,
``env_kwargs.preview_steps=10``, ``policy_kwargs.net_arch=[64,64]``), values parsed as YAML.
``--resume`` takes a checkpoint ``.zip`` or a run directory, which continues from its newest
checkpoint (periodic, Ctrl-C or the final model.zip, whichever has trained the most steps); without
``--out`` the resumed run goes on in that run directory.
"""

from __future__ import annotations

import argparse
import json
import logging
import pathlib
import sys
from typing import Any

from edgefollow.cli import output_dir

#: Exit code after Ctrl-C (128 + SIGINT), as shells report it.
EXIT_INTERRUPTED = 130
#: Exit code for an invalid config or override.
EXIT_CONFIG_ERROR = 2
#: Default parent of run directories: runs/<config name>_seed<seed>.
RUNS_DIR = pathlib.Path("runs")


def register(subparsers: Any) -> None:
    """Add the ``train`` subcommand."""
    parser = subparsers.add_parser(
        "train",
        help="train a PPO/SAC agent from a YAML config",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--config", required=True, type=pathlib.Path, help="YAML config (configs/agents/*.yaml)")
    parser.add_argument("overrides", nargs="*", metavar="key=value", help="config overrides (YAML values)")
    parser.add_argument(
        "--resume", type=pathlib.Path, help="checkpoint .zip or run directory (its newest checkpoint) to continue from"
    )
    parser.add_argument(
        "--out", type=output_dir, help="run directory (default: that of --resume, else runs/<config>_seed<seed>)"
    )
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Load the config, train, print the summary; returns the exit code."""
    from edgefollow.agents.config import load_config

    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    try:
        config = load_config(args.config, args.overrides)
        if args.resume is not None:  # checked before training starts
            _check_resume(args.resume)
    except (ValueError, FileNotFoundError) as exc:
        print(f"edgefollow train: {exc}", file=sys.stderr)
        return EXIT_CONFIG_ERROR
    from edgefollow.agents.train import train

    out = args.out or _run_dir(args.resume) or RUNS_DIR / f"{pathlib.Path(args.config).stem}_seed{config.seed}"
    result = train(config, out, resume=args.resume)
    if result.interrupted:
        print(
            f"interrupted after {result.timesteps} steps; checkpoint in {out}/checkpoints "
            f"(continue with --resume {out})",
            file=sys.stderr,
        )
        return EXIT_INTERRUPTED
    print(json.dumps(result.summary, indent=2))
    print(f"saved agent to {out}")
    return 0


def _run_dir(resume: pathlib.Path | None) -> pathlib.Path | None:
    """The run directory that ``--resume`` points into (a run directory, its checkpoints folder or a file there)."""
    from edgefollow.agents.artifacts import CHECKPOINT_DIR

    if resume is None:
        return None
    folder = resume if resume.is_dir() else resume.parent
    return folder.parent if folder.name == CHECKPOINT_DIR else folder


def _check_resume(path: pathlib.Path) -> None:
    """Raise ``FileNotFoundError`` unless ``--resume`` names a checkpoint whose model file exists."""
    from edgefollow.agents.artifacts import CHECKPOINT_DIR, checkpoint_files

    model = checkpoint_files(path).model
    if not model.is_file():
        raise FileNotFoundError(
            f"resume: no model {str(model)!r} and no checkpoint (*_<N>_steps.zip) in {str(path / CHECKPOINT_DIR)!r}; "
            "expected a run directory of edgefollow train or a checkpoint .zip"
        )
