"""The ``edgefollow train`` and ``edgefollow distill`` subcommands.

Usage::

    edgefollow train --config configs/agents/ppo.yaml [key=value ...] [--resume PATH] [--out DIR]
    edgefollow train --config configs/agents/ppo.yaml --seeds 0-4 [--executor local|ray] [--workers N]
                     [--ray-address ADDRESS] [--out-root DIR] [key=value ...]

Overrides are ``key=value`` with dotted keys into mappings (``hyperparams.learning_rate=1.0e-4``,
``env_kwargs.preview_steps=10``, ``policy_kwargs.net_arch=[64,64]``), values parsed as YAML.
``--resume`` takes a checkpoint ``.zip`` or a run directory, which continues from its newest
checkpoint (periodic, Ctrl-C or the final model.zip, whichever has trained the most steps); without
``--out`` the resumed run goes on in that run directory.

``--seeds`` trains one run per training seed (``0-4``, ``0,2,7``), each into ``runs/<config>_seed<k>``
(or ``--out-root/<config>/seed<k>``) with its output in ``train.log`` there, in parallel: on ``--workers``
local processes (default: one per CPU) or as Ray tasks (``--executor ray``: a local Ray, or the cluster at
``--ray-address``; ``pip install -e ".[ray]"``). A seed that fails is reported and the others go on (exit
code 1 if any failed). The same config and seed give the same agent whatever the executor.

``edgefollow distill --teacher DIR --out DIR [--iterations N] [--steps-per-iteration M] [--seed S]`` distils a
deployable student from a teacher (``privileged_actor: true``) by DAgger on the student's own rollouts
(agents/distill.py); the student is a normal run folder (``edgefollow evaluate --controllers DIR``).
"""

from __future__ import annotations

import argparse
import json
import logging
import pathlib
import shlex
import sys
import time
from typing import Any

from edgefollow.arguments import INTERRUPTED, RUN_FAILED, USAGE_ERROR, int_at_least, output_dir

#: Default parent of run directories: runs/<config name>_seed<seed>.
RUNS_DIR = pathlib.Path("runs")
#: Options that only apply with ``--seeds``.
SEEDS_ONLY = ("executor", "workers", "ray_address")
#: ``edgefollow distill``'s one-line help (also in edgefollow/cli.py's COMMANDS).
DISTILL_HELP = "distil a deployable student from a privileged teacher"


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
    parser.add_argument("--seeds", type=_seeds, help="train these seeds in parallel (0-4, 0,2,7); see below")
    parser.add_argument("--executor", choices=("local", "ray"), help="with --seeds: local processes (default) or Ray")
    parser.add_argument(
        "--workers", type=int_at_least(1, "worker count"), help="with --seeds: local processes (default: CPUs)"
    )
    parser.add_argument("--ray-address", help="with --executor ray: the cluster's address (default: a local Ray)")
    parser.add_argument(
        "--out-root", type=output_dir, help="run folders OUT_ROOT/<config>/seed<k> (default: runs/<config>_seed<k>)"
    )
    parser.set_defaults(func=run)
    register_distill(subparsers)


def register_distill(subparsers: Any) -> None:
    """Add the ``distill`` subcommand."""
    parser = subparsers.add_parser(
        "distill",
        help=DISTILL_HELP,
        description=DISTILL_HELP + " (DAgger on the student's own rollouts, RMA phase 2; agents/distill.py)",
    )
    parser.add_argument("--teacher", required=True, type=pathlib.Path, help="run folder of a privileged_actor teacher")
    parser.add_argument("--out", required=True, type=output_dir, help="the student's run folder")
    parser.add_argument("--iterations", type=int_at_least(1, "iteration count"), default=8, help="DAgger iterations")
    parser.add_argument(
        "--steps-per-iteration", type=int_at_least(1, "step count"), default=65536,
        help="env steps per iteration, summed over the envs (default 65536)",
    )  # fmt: skip
    parser.add_argument("--seed", type=int_at_least(0, "seed"), default=0, help="the student's seed (default 0)")
    parser.add_argument("--n-envs", type=int_at_least(1, "env count"), default=128, help="rollout envs (default 128)")
    parser.add_argument(
        "--teacher-share", type=float, default=1.0,
        help="share of the first iteration's steps that take the teacher's action (0..1, default 1)",
    )  # fmt: skip
    parser.set_defaults(func=run_distill)


def run_distill(args: argparse.Namespace) -> int:
    """Distil the student; print its summary; returns the exit code."""
    from edgefollow.agents.distill import DistillConfig, distill, load_teacher

    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    try:
        config = DistillConfig(args.iterations, args.steps_per_iteration, args.seed, args.n_envs,
                               teacher_share=args.teacher_share)  # fmt: skip
        load_teacher(args.teacher)  # checked before any rollout
    except ValueError as exc:
        print(f"edgefollow distill: {exc}", file=sys.stderr)
        return USAGE_ERROR
    argv = ["edgefollow", "distill", "--teacher", str(args.teacher), "--out", str(args.out), "--iterations",
            str(args.iterations), "--steps-per-iteration", str(args.steps_per_iteration), "--seed", str(args.seed),
            "--n-envs", str(args.n_envs), "--teacher-share", str(args.teacher_share)]  # fmt: skip
    summary = distill(args.teacher, args.out, config, command=shlex.join(argv))
    print(json.dumps(summary, indent=2))
    print(f"saved the student to {args.out}")
    return 0


def _seeds(text: str) -> tuple[int, ...]:
    from edgefollow.agents.seeds import parse_seeds

    try:
        return parse_seeds(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def run(args: argparse.Namespace) -> int:
    """Load the config, train, print the summary; returns the exit code."""
    from edgefollow.agents.config import load_config

    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    try:
        _check_options(args)
    except ValueError as exc:
        print(f"edgefollow train: {exc}", file=sys.stderr)
        return USAGE_ERROR
    if args.seeds is not None:
        return run_seeds(args)
    try:
        config = load_config(args.config, args.overrides)
        if args.resume is not None:  # checked before training starts
            _check_resume(args.resume, config)
    except (ValueError, FileNotFoundError) as exc:
        print(f"edgefollow train: {exc}", file=sys.stderr)
        return USAGE_ERROR
    from edgefollow.agents.train import train

    out = args.out or _run_dir(args.resume) or _default_out(args.config, config.seed, args.out_root)
    result = train(config, out, resume=args.resume, command=_command(args, out))
    if result.interrupted:
        print(
            f"interrupted after {result.timesteps} steps; checkpoint in {out}/checkpoints "
            f"(continue with --resume {out})",
            file=sys.stderr,
        )
        return INTERRUPTED
    print(json.dumps(result.summary, indent=2))
    print(f"saved agent to {out}")
    return 0


def run_seeds(args: argparse.Namespace) -> int:
    """``--seeds``: one run per seed on the executor; prints one line per seed; returns the exit code."""
    from edgefollow.agents import seeds

    try:
        jobs = seeds.seed_jobs(args.config, args.overrides, args.seeds, args.out_root)
        seeds.check_executor(args.executor or "local")
    except (ValueError, FileNotFoundError, ImportError) as exc:
        print(f"edgefollow train: {exc}", file=sys.stderr)
        return USAGE_ERROR
    where = f"Ray ({args.ray_address or 'local'})" if args.executor == "ray" else "local processes"
    print(f"training seeds {list(args.seeds)} of {args.config} on {where}; logs in each run's {seeds.LOG_FILE}")
    start = time.perf_counter()
    try:
        outcomes = seeds.train_seeds(jobs, args.executor or "local", args.workers, args.ray_address)
    except KeyboardInterrupt:
        print("interrupted; finished seeds are saved, the others have their periodic checkpoints", file=sys.stderr)
        return INTERRUPTED
    except Exception as exc:  # noqa: BLE001 - a worker died (killed, out of memory) or Ray failed
        print(f"edgefollow train: the executor failed ({type(exc).__name__}: {exc}); seeds that finished are "
              f"saved in their folders, retrain the others", file=sys.stderr)  # fmt: skip
        return RUN_FAILED
    for outcome in outcomes:
        status = "ok" if outcome.ok else "FAILED"
        print(f"seed {outcome.job.seed}: {status}, {outcome.timesteps} steps, {outcome.wall_time_s:.0f} s, "
              f"{outcome.job.out_dir}")  # fmt: skip
        if not outcome.ok:
            print(f"  {outcome.error}".replace("\n", "\n  "), file=sys.stderr)
    failed = [outcome.job.seed for outcome in outcomes if not outcome.ok]
    print(f"{len(outcomes) - len(failed)} of {len(outcomes)} seeds trained in {time.perf_counter() - start:.0f} s")
    if failed:
        print(f"edgefollow train: seeds {failed} failed (see above and their {seeds.LOG_FILE})", file=sys.stderr)
        return RUN_FAILED
    return 0


def _check_options(args: argparse.Namespace) -> None:
    """Raise ``ValueError`` for options that do not go together."""
    if args.seeds is None:
        given = [f"--{name.replace('_', '-')}" for name in SEEDS_ONLY if getattr(args, name) is not None]
        if given:
            raise ValueError(f"{', '.join(given)}: expected with --seeds (e.g. --seeds 0-4), got no --seeds")
        return
    for option, value in (("--resume", args.resume), ("--out", args.out)):
        if value is not None:
            hint = "; use --out-root DIR (runs go to DIR/<config>/seed<k>)" if option == "--out" else ""
            raise ValueError(f"{option}: expected a single-seed run, got --seeds{hint}")
    if args.ray_address is not None and args.executor != "ray":
        raise ValueError(f"--ray-address: expected with --executor ray, got --executor {args.executor or 'local'}")
    if args.workers is not None and args.executor == "ray":
        raise ValueError("--workers: expected with --executor local (Ray places its tasks itself), got --executor ray")


def _default_out(config_path: pathlib.Path, seed: int, out_root: pathlib.Path | None) -> pathlib.Path:
    from edgefollow.agents.seeds import run_dir

    return run_dir(pathlib.Path(config_path), seed, out_root)


def _command(args: argparse.Namespace, out: pathlib.Path) -> str:
    """The command line of this run (recorded in meta.json), with its run folder."""
    argv = ["edgefollow", "train", "--config", str(args.config), *args.overrides, "--out", str(out)]
    if args.resume is not None:
        argv += ["--resume", str(args.resume)]
    return shlex.join(argv)


def _run_dir(resume: pathlib.Path | None) -> pathlib.Path | None:
    """The run directory that ``--resume`` points into (a run directory, its checkpoints folder or a file there)."""
    from edgefollow.agents.artifacts import CHECKPOINT_DIR

    if resume is None:
        return None
    folder = resume if resume.is_dir() else resume.parent
    return folder.parent if folder.name == CHECKPOINT_DIR else folder


def _check_resume(path: pathlib.Path, config: Any) -> None:
    """Raise ``ValueError`` unless ``--resume`` names a readable checkpoint that ``config`` can continue.

    The model file must exist and be an SB3 file, trained by the config's algorithm (the run's
    config.yaml says which; a foreign file, its policy class), with its observation statistics if the
    config normalizes.
    """
    from edgefollow.agents import artifacts
    from edgefollow.agents.config import load_config

    files = artifacts.checkpoint_files(path)
    model = files.model
    if not model.is_file():
        raise ValueError(
            f"--resume: no model {str(model)!r} and no checkpoint (*_<N>_steps.zip) in "
            f"{str(path / artifacts.CHECKPOINT_DIR)!r}; expected a run directory of edgefollow train or a "
            "checkpoint .zip"
        )
    if artifacts.saved_timesteps(model) < 0:
        raise ValueError(
            f"--resume {path}: expected a stable-baselines3 model file, got {str(model)!r}, which is not one "
            "(not a zip with SB3's 'data', or truncated); pass another checkpoint of the run"
        )
    run = artifacts.run_of_model(model)
    trained = load_config(run / artifacts.CONFIG_FILE).algo if run is not None else artifacts.saved_algorithm(model)
    if trained is not None and trained != config.algo:
        where = f"its run's {run / artifacts.CONFIG_FILE}" if run is not None else "its policy class"
        raise ValueError(
            f"--resume {path}: expected a checkpoint of algo {config.algo!r} (--config), got a {trained!r} model "
            f"({where}); resume with the run's own config, --config {run / artifacts.CONFIG_FILE if run else '...'}"
        )
    if config.normalize and not files.vecnormalize.is_file():
        raise ValueError(
            f"--resume {path}: the config normalizes observations (normalize: true), but the checkpoint's "
            f"statistics {str(files.vecnormalize)!r} are missing; pass a checkpoint that has them"
        )
