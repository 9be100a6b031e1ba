"""Provenance of result rows: git commit, package versions and date (docs/design.md; style rule 9)."""

from __future__ import annotations

import datetime
import importlib.metadata
import pathlib
import subprocess

from edgefollow import gitinfo

#: Distributions whose versions are recorded with every result row.
TRACKED_PACKAGES = (
    "edgefollow",
    "gymnasium",
    "numpy",
    "scipy",
    "control",
    "stable-baselines3",
    "torch",
    "pybullet",
)
#: Columns that legitimately differ between two runs of the same configuration.
PROVENANCE_COLUMNS = ("config_sha256", "git_commit", "package_versions", "date_utc")


def git_commit(repo: pathlib.Path | None = None) -> str:
    """HEAD's commit hash, with ``-dirty`` if tracked source changed (``results/`` aside: edgefollow/gitinfo.py).

    "unknown" outside a checkout.
    """
    cwd = repo or pathlib.Path(__file__).resolve().parent
    try:
        commit, dirty = gitinfo.head(cwd), gitinfo.source_dirty(cwd)
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return f"{commit}-dirty" if dirty else commit


def package_versions(packages: tuple[str, ...] = TRACKED_PACKAGES) -> str:
    """``name=version`` pairs joined by ``;`` (``name=absent`` when not installed)."""
    pairs = []
    for name in packages:
        try:
            pairs.append(f"{name}={importlib.metadata.version(name)}")
        except importlib.metadata.PackageNotFoundError:
            pairs.append(f"{name}=absent")
    return ";".join(pairs)


def date_utc() -> str:
    """The current UTC time, ISO 8601 to the second."""
    return datetime.datetime.now(datetime.timezone.utc).replace(microsecond=0).isoformat()


def provenance(config_hash: str) -> dict[str, str]:
    """The provenance columns of rows produced now under the configuration with hash ``config_hash``."""
    return {
        "config_sha256": config_hash,
        "git_commit": git_commit(),
        "package_versions": package_versions(),
        "date_utc": date_utc(),
    }
