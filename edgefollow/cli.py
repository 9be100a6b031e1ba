"""The ``edgefollow`` command line: one subcommand per part of the project.

Each subcommand lives beside the code it drives, in a module with a ``register(subparsers)`` function
that adds its parser and sets ``func`` (the function run with the parsed arguments, returning an
exit code). :data:`COMMANDS` lists every subcommand with its one-line help, so that ``edgefollow --help``
imports none of them, and a run imports only the module of the command it names: ``--help`` and usage
errors stay fast (torch, stable-baselines3, PyBullet and matplotlib are imported by the commands that use them).
The argument types the subcommands share are in :mod:`edgefollow.arguments`.
"""

from __future__ import annotations

import argparse
import importlib
import importlib.util
import sys
from collections.abc import Iterable, Sequence

#: Subcommand -> (module whose ``register`` adds it, the one-line help shown by ``edgefollow --help``), in
#: the order of ``--help``. The help must equal the module's own (a test checks it).
COMMANDS: dict[str, tuple[str, str]] = {
    "sysid": ("edgefollow.envs.commands", "identify the arm dynamics G(z) (PRBS in free space)"),
    "design": (
        "edgefollow.baselines.commands",
        "print a controller's design (gains vs Yong's Appendix A) and save its root locus",
    ),
    "stability": (
        "edgefollow.baselines.commands",
        "stability margins and Kazerooni bounds of a controller's loop at a stiffness",
    ),
    "evaluate": ("edgefollow.evaluation.commands", "evaluate controllers: leaderboard, sweeps, figures"),
    "stiffness-study": ("edgefollow.evaluation.stiffness_report", "environment-stiffness robustness study (Kazerooni)"),
    "robustness": (
        "edgefollow.evaluation.robustness_report",
        "robustness suite: every controller under one perturbation at a time",
    ),
    "margins": (
        "edgefollow.evaluation.margins_report",
        "predicted against measured stability margins of every controller",
    ),
    "limit": (
        "edgefollow.evaluation.limit",
        "each task's clairvoyant speed limit (LP bound) and its replayed certificate",
    ),
    "frontier": (
        "edgefollow.evaluation.frontier_report",
        "the speed-robustness frontier: one point per controller and agent's training seed",
    ),
    "identify": (
        "edgefollow.evaluation.identifiability_report",
        "which history length tells the sensor delay and 5x stiffness apart (probes)",
    ),
    "reproduce": (
        "edgefollow.evaluation.reproduce",
        "retrain a zoo agent's seeds and check them against the shipped ones",
    ),
    "render": ("edgefollow.evaluation.render", "render an episode of a controller to a GIF"),
    "train": ("edgefollow.agents.commands", "train a PPO/SAC agent from a YAML config"),
    "distill": ("edgefollow.agents.commands", "distil a deployable student from a privileged teacher"),
    "tune": ("edgefollow.evaluation.studies.commands", "tune a training config's hyperparameters with Optuna"),
    "ablation": (
        "edgefollow.evaluation.studies.ablation",
        "train a recipe's variants over seeds and tabulate what each ingredient buys",
    ),
}
#: Subcommand modules, in the order shown by ``--help``.
COMMAND_MODULES = tuple(dict.fromkeys(module for module, _ in COMMANDS.values()))


def build_parser(commands: Iterable[str] | None = None) -> argparse.ArgumentParser:
    """The top-level parser; the full parsers of ``commands`` (default: all), placeholders for the others.

    A placeholder shows its command in ``--help`` without importing the command's module; only
    :func:`main` builds parsers with placeholders, for the one command it runs.
    """
    parser = argparse.ArgumentParser(
        prog="edgefollow",
        description="Force-controlled edge-following benchmark (Yong; Kazerooni): envs, baselines, agents, evaluation.",
    )
    from edgefollow import __version__

    parser.add_argument("--version", action="version", version=f"edgefollow {__version__}")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    # A module registers all of its commands ("design" and "stability"), so it is imported for any of them.
    wanted = {COMMANDS[name][0] for name in (COMMANDS if commands is None else commands) if name in COMMANDS}
    for name, (module, help_text) in COMMANDS.items():
        if name in subparsers.choices:  # registered with another command of its module
            continue
        if module in wanted and importlib.util.find_spec(module) is not None:
            importlib.import_module(module).register(subparsers)
        else:
            subparsers.add_parser(name, help=help_text)
    return parser


def requested_command(argv: Sequence[str]) -> str | None:
    """The subcommand named in ``argv`` (the first argument that is not an option), or None."""
    # The top-level options (--help, --version) take no value, so the first other argument is the command.
    name = next((arg for arg in argv if not arg.startswith("-")), None)
    return name if name in COMMANDS else None


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the console script."""
    arguments = list(sys.argv[1:] if argv is None else argv)
    command = requested_command(arguments)
    parser = build_parser(() if command is None else (command,))
    args = parser.parse_args(arguments)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    return int(args.func(args) or 0)


if __name__ == "__main__":
    sys.exit(main())
