"""The argument types the ``edgefollow`` subcommands share.

Each rejects a bad value while parsing, with argparse's usage error (exit code 2), so that no command
starts a run it cannot finish or save. They sit below every layer, so that each layer's command module
can use them without importing the command line itself (:mod:`edgefollow.cli`, the top layer).
"""

from __future__ import annotations

import argparse
import os
from collections.abc import Callable
from pathlib import Path

#: Exit code of a command whose run failed (some seeds or runs did not finish; the others are saved).
RUN_FAILED = 1
#: Exit code for invalid arguments, configs or overrides (argparse's convention).
USAGE_ERROR = 2
#: Exit code after Ctrl-C (128 + SIGINT, as shells report it).
INTERRUPTED = 130


def int_at_least(minimum: int, what: str) -> Callable[[str], int]:
    """An argparse type: an integer ``>= minimum``; ``what`` names it in the error (e.g. "seed")."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected an integer {what} >= {minimum}, got {text!r}") from None
        if value < minimum:
            raise argparse.ArgumentTypeError(f"expected an integer {what} >= {minimum}, got {value}")
        return value

    return parse


def _unwritable(path: Path, folder: bool) -> str | None:
    """Why ``path`` cannot be written as a folder (``folder``) or a file, or None if it can."""
    if path.exists() and path.is_dir() != folder:
        return "it is a file" if folder else "it is a folder"
    ancestor = path if folder else path.parent
    while not ancestor.exists() and ancestor != ancestor.parent:
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        return f"{str(ancestor)!r} is not a folder"
    if not os.access(ancestor, os.W_OK | os.X_OK):
        return f"{str(ancestor)!r} is not writable"
    import tempfile  # only when an output path is checked

    try:  # os.access is not enough: /proc, read-only mounts and full disks pass it (for root, always)
        fd, probe = tempfile.mkstemp(prefix=".edgefollow-write-check-", dir=ancestor)
    except OSError as exc:
        return f"cannot create a file in {str(ancestor)!r}: {exc.strerror or exc}"
    os.close(fd)
    os.unlink(probe)
    return None


def output_dir(text: str) -> Path:
    """An argparse type: a folder that exists or can be created, and can be written."""
    path = Path(text)
    problem = _unwritable(path, folder=True)
    if problem:
        raise argparse.ArgumentTypeError(f"expected a folder that can be written, got {text!r} ({problem})")
    return path


def output_file(*suffixes: str) -> Callable[[str], Path]:
    """An argparse type: a file path ending in one of ``suffixes`` whose folder can be written."""

    def parse(text: str) -> Path:
        path = Path(text)
        if path.suffix.lower() not in suffixes:
            raise argparse.ArgumentTypeError(f"expected a {' or '.join(suffixes)} file, got {text!r}")
        problem = _unwritable(path, folder=False)
        if problem:
            raise argparse.ArgumentTypeError(f"expected a file that can be written, got {text!r} ({problem})")
        return path

    return parse
