"""Files written beside every trained model: resolved config, provenance, checkpoints.

Layout of a run directory ``OUT``::

    OUT/model.zip, OUT/vecnormalize.pkl      the final agent (what LearnedController loads)
    OUT/config.yaml                          the resolved TrainConfig
    OUT/meta.json                            versions, git commit, date, config hash, seed, torch threads,
                                             the command line, timesteps, wall time
    OUT/summary.json                         final evaluation (training budget and metrics)
    OUT/checkpoints/<prefix>_<N>_steps.zip   periodic / Ctrl-C checkpoints with their
    OUT/checkpoints/<prefix>_vecnormalize_<N>_steps.pkl and (SAC) <prefix>_replay_buffer_<N>_steps.pkl
                                             (prefix "rl_model" every checkpoint_freq steps, "interrupted" on Ctrl-C)
    OUT/eval/evaluations.npz                 EvalCallback history
    OUT/tb/                                  TensorBoard logs (with ``tensorboard: true``, if it is installed)
"""

from __future__ import annotations

import datetime
import hashlib
import importlib.metadata
import json
import pathlib
import platform
import subprocess
import zipfile
from dataclasses import dataclass
from typing import Any

from edgefollow.agents.config import TrainConfig
from edgefollow.agents.policies import (
    CHECKPOINT_RE,
    CONFIG_FILE,
    META_FILE,
    MODEL_FILE,
    VECNORMALIZE_FILE,
    normalizer_file,
)

from edgefollow import atomic
from edgefollow.atomic import atomic_path

CHECKPOINT_DIR = "checkpoints"
CHECKPOINT_PREFIX = "rl_model"
INTERRUPT_PREFIX = "interrupted"
REPLAY_BUFFER_FILE = "replay_buffer.pkl"
#: Distributions whose versions are recorded in meta.json.
PACKAGES = ("edgefollow", "stable-baselines3", "torch", "gymnasium", "numpy", "PyYAML")


@dataclass(frozen=True)
class CheckpointFiles:
    """The files of one checkpoint (``vecnormalize`` / ``replay_buffer`` may not exist)."""

    model: pathlib.Path
    vecnormalize: pathlib.Path
    replay_buffer: pathlib.Path


def checkpoint_files(path: str | pathlib.Path) -> CheckpointFiles:
    """Resolve ``--resume PATH``: a checkpoint ``.zip`` (SB3 CheckpointCallback names) or a run directory.

    A run directory (or its ``checkpoints`` folder) resolves to its newest checkpoint, see
    :func:`latest_checkpoint`.
    """
    path = pathlib.Path(path)
    if path.is_dir():
        return latest_checkpoint(path)
    match = CHECKPOINT_RE.match(path.name)
    if not path.is_file():
        raise FileNotFoundError(f"resume: no checkpoint at {str(path)!r}; expected a .zip or a run directory")
    if match is None:
        return CheckpointFiles(path, normalizer_file(path), path.parent / REPLAY_BUFFER_FILE)
    replay_buffer = path.parent / f"{match['prefix']}_replay_buffer_{match['steps']}_steps.pkl"
    return CheckpointFiles(path, normalizer_file(path), replay_buffer)


def latest_checkpoint(run_dir: pathlib.Path) -> CheckpointFiles:
    """The newest checkpoint of a run directory: the most env steps trained.

    The candidates are ``<prefix>_<N>_steps.zip`` in ``run_dir/checkpoints`` and in ``run_dir`` itself
    (periodic and Ctrl-C checkpoints), and the final ``run_dir/model.zip`` (its steps read from the
    file). A checkpoint wins a tie with model.zip (it also holds the replay buffer), the later file a
    tie between checkpoints. With no candidate, the (missing) ``run_dir/model.zip``.
    """
    final = CheckpointFiles(run_dir / MODEL_FILE, run_dir / VECNORMALIZE_FILE, run_dir / REPLAY_BUFFER_FILE)
    candidates: list[tuple[int, bool, float, CheckpointFiles]] = []
    for folder in (run_dir / CHECKPOINT_DIR, run_dir):
        for zip_path in folder.glob("*_steps.zip"):
            match = CHECKPOINT_RE.match(zip_path.name)
            if match is not None and zip_path.is_file():
                files = checkpoint_files(zip_path)
                candidates.append((int(match["steps"]), True, zip_path.stat().st_mtime, files))
    if final.model.is_file():
        candidates.append((saved_timesteps(final.model), False, final.model.stat().st_mtime, final))
    if not candidates:
        return final
    return max(candidates, key=lambda candidate: candidate[:3])[3]


def run_of_model(model_zip: pathlib.Path) -> pathlib.Path | None:
    """The run folder (with config.yaml) of a model file: its folder or a ``checkpoints/`` folder's run; else None."""
    for folder in (model_zip.parent, model_zip.parent.parent if model_zip.parent.name == CHECKPOINT_DIR else None):
        if folder is not None and (folder / CONFIG_FILE).is_file():
            return folder
    return None


def saved_data(model_zip: pathlib.Path) -> dict[str, Any] | None:
    """The ``data`` record of an SB3 model file (its class names and counters), or None if it cannot be read."""
    try:
        with zipfile.ZipFile(model_zip) as archive:
            data = json.loads(archive.read("data"))
    except (OSError, KeyError, ValueError, zipfile.BadZipFile):
        return None
    return data if isinstance(data, dict) else None


def saved_timesteps(model_zip: pathlib.Path) -> int:
    """``num_timesteps`` stored in an SB3 model file, or -1 if it cannot be read."""
    try:
        return int((saved_data(model_zip) or {})["num_timesteps"])
    except (KeyError, ValueError, TypeError):
        return -1


def saved_algorithm(model_zip: pathlib.Path) -> str | None:
    """The algorithm of an SB3 model file from its policy class, lower case ("ppo", "sac"), or None.

    E.g. ``stable_baselines3.sac.policies`` -> "sac"; PPO's actor-critic policies live in
    ``stable_baselines3.common.policies`` (-> None).
    """
    policy_class = (saved_data(model_zip) or {}).get("policy_class", {})
    parts = str(policy_class.get("__module__", "") if isinstance(policy_class, dict) else "").split(".")
    return parts[1] if len(parts) >= 3 and parts[0] == "stable_baselines3" and parts[1] != "common" else None


def save_model(model: Any, model_path: pathlib.Path, vecnormalize_path: pathlib.Path) -> None:
    """The SB3 algorithm and (if any) its ``VecNormalize`` statistics, each written atomically."""
    with atomic_path(model_path) as temp:
        model.save(str(temp))
    normalizer = model.get_vec_normalize_env()
    if normalizer is not None:
        with atomic_path(vecnormalize_path) as temp:
            normalizer.save(str(temp))


def save_checkpoint(model: Any, directory: pathlib.Path, prefix: str) -> CheckpointFiles:
    """Save model, normalization statistics and (off-policy) replay buffer under CheckpointCallback names."""
    directory.mkdir(parents=True, exist_ok=True)
    files = checkpoint_files_for(directory, prefix, int(model.num_timesteps))
    save_model(model, files.model, files.vecnormalize)
    if getattr(model, "replay_buffer", None) is not None:
        with atomic_path(files.replay_buffer) as temp:
            model.save_replay_buffer(str(temp))
    return files


def checkpoint_files_for(directory: pathlib.Path, prefix: str, steps: int) -> CheckpointFiles:
    """The names SB3's CheckpointCallback uses for step ``steps``."""
    return CheckpointFiles(
        directory / f"{prefix}_{steps}_steps.zip",
        directory / f"{prefix}_vecnormalize_{steps}_steps.pkl",
        directory / f"{prefix}_replay_buffer_{steps}_steps.pkl",
    )


def git_commit(cwd: pathlib.Path | None = None) -> str:
    """``git rev-parse HEAD`` of the source tree, or "unknown"."""
    from edgefollow import gitinfo

    try:
        return gitinfo.head(cwd or pathlib.Path(__file__).resolve().parent) or "unknown"
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def git_dirty(cwd: pathlib.Path | None = None) -> bool | None:
    """True if the source has uncommitted changes (``results/`` aside: edgefollow/gitinfo.py), None if unknown."""
    from edgefollow import gitinfo

    try:
        return gitinfo.source_dirty(cwd or pathlib.Path(__file__).resolve().parent)
    except (OSError, subprocess.SubprocessError):
        return None


def package_versions() -> dict[str, str]:
    """Installed versions of :data:`PACKAGES` (and Python)."""
    versions = {"python": platform.python_version()}
    for name in PACKAGES:
        try:
            versions[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            versions[name] = "not installed"
    return versions


def config_sha256(config: TrainConfig) -> str:
    """SHA-256 of the resolved YAML."""
    return hashlib.sha256(config.to_yaml().encode()).hexdigest()


def write_config(directory: pathlib.Path, config: TrainConfig, **extra: Any) -> None:
    """Write config.yaml and meta.json (provenance plus ``extra``) into ``directory``."""
    directory.mkdir(parents=True, exist_ok=True)
    atomic.write_text(directory / CONFIG_FILE, config.to_yaml())
    meta = {
        "algorithm": config.algo_class_name,
        "config_sha256": config_sha256(config),
        "git_commit": git_commit(),
        "git_dirty": git_dirty(),
        "versions": package_versions(),
        "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "seed": config.seed,
        "torch_threads": config.torch_threads,
        **extra,
    }
    atomic.write_text(directory / META_FILE, json.dumps(meta, indent=2) + "\n")


def write_json(path: pathlib.Path, data: dict[str, Any]) -> None:
    """Pretty JSON with a trailing newline."""
    atomic.write_text(path, json.dumps(data, indent=2) + "\n")


def write_csv(path: pathlib.Path, rows: list[dict[str, Any]]) -> None:
    """A CSV with the keys of the first row as its header (nothing if there are no rows)."""
    if not rows:
        return
    import csv
    import io

    text = io.StringIO()
    writer = csv.DictWriter(text, fieldnames=list(rows[0]), lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    atomic.write_text(path, text.getvalue())


def saved_arrays(directory: pathlib.Path) -> dict[str, Any]:
    """Every tensor an agent folder saves, as NumPy arrays by name (to compare two trainings exactly).

    ``<file>.pth/<key>`` for each tensor of each ``.pth`` in model.zip (policy parameters, optimizer state,
    SAC's entropy coefficient) and ``vecnormalize/<obs_rms|ret_rms>.<mean|var|count>`` for the statistics.
    """
    import io
    import pickle

    import numpy as np
    import torch

    arrays: dict[str, Any] = {}
    with zipfile.ZipFile(directory / MODEL_FILE) as archive:
        for member in sorted(name for name in archive.namelist() if name.endswith(".pth")):
            state = torch.load(io.BytesIO(archive.read(member)), map_location="cpu", weights_only=False)
            _flatten(state, member, arrays)
    if (directory / VECNORMALIZE_FILE).is_file():
        with (directory / VECNORMALIZE_FILE).open("rb") as handle:
            normalizer = pickle.load(handle)
        for stats in ("obs_rms", "ret_rms"):
            for field in ("mean", "var", "count"):
                arrays[f"vecnormalize/{stats}.{field}"] = np.asarray(getattr(getattr(normalizer, stats), field))
    return arrays


def _flatten(value: Any, prefix: str, into: dict[str, Any]) -> None:
    """Tensors and numbers of a (nested) state dict into ``into``, keyed by their path."""
    import numpy as np
    import torch

    if isinstance(value, torch.Tensor):
        into[prefix] = value.detach().cpu().numpy()
    elif isinstance(value, dict):
        for key, item in value.items():
            _flatten(item, f"{prefix}/{key}", into)
    elif isinstance(value, list | tuple):
        for index, item in enumerate(value):
            _flatten(item, f"{prefix}/{index}", into)
    elif isinstance(value, int | float | bool):
        into[prefix] = np.asarray(value)
