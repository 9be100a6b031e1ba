"""The checkout's commit and whether its *source* changed: the provenance of results and agents.

``results/`` is left out of the dirty check: it holds what the commands write (tables, figures), so a
run that regenerates it, or ``edgefollow evaluate --protocol full``, whose later stages find the earlier
ones' results in it, still records the plain commit the code came from. A change to any other tracked
file (code, configs, the zoo) makes the commit ``-dirty``.
"""

from __future__ import annotations

import pathlib
import subprocess

#: Seconds allowed for each read-only git query.
GIT_TIMEOUT_S = 10.0
#: Tracked folders of outputs, not inputs: their changes do not make the source dirty.
OUTPUT_FOLDERS = ("results",)


def _git(args: list[str], cwd: pathlib.Path) -> str:
    done = subprocess.run(["git", *args], cwd=cwd, capture_output=True, text=True, check=True, timeout=GIT_TIMEOUT_S)
    return done.stdout.strip()


def head(cwd: pathlib.Path) -> str:
    """HEAD's commit hash (raises ``OSError``/``SubprocessError`` outside a checkout)."""
    return _git(["rev-parse", "HEAD"], cwd)


def source_dirty(cwd: pathlib.Path) -> bool:
    """True if a tracked file outside :data:`OUTPUT_FOLDERS` has uncommitted changes."""
    top = pathlib.Path(_git(["rev-parse", "--show-toplevel"], cwd))
    excludes = [f":(exclude){folder}" for folder in OUTPUT_FOLDERS]
    return bool(_git(["status", "--porcelain", "--untracked-files=no", "--", ".", *excludes], top))
