"""Export a trained run into the zoo (``agents/zoo/<name>/seed<k>/``) with a paper-task summary.

Name resolution and registration of the zoo's agents live in :mod:`edgefollow.agents.catalogue`; this module
only writes into the zoo folder (:data:`edgefollow.agents.catalogue.ZOO_DIR`, read at call time).
"""

from __future__ import annotations

import pathlib

from edgefollow.agents import catalogue
from edgefollow.agents.config import TrainConfig, load_config
from edgefollow.agents.policies import (
    CONFIG_FILE,
    META_FILE,
    MODEL_FILE,
    SUMMARY_FILE,
    LearnedController,
    inference_env_config,
)

from edgefollow import atomic
from edgefollow.atomic import atomic_path

#: Files copied from a run directory into the zoo (checkpoints, logs and evaluations stay behind).
ZOO_FILES = ("model.zip", "vecnormalize.pkl", "config.yaml", "meta.json", "summary.json", "curriculum.csv")
#: Paper tasks and speeds (m/s) of the export summary (``paper_tasks_model_backend`` in summary.json): rms at
#: 20 mm/s and success at higher speeds, a quick record of the agent beside it. Five of the evaluation's
#: ten sweep speeds (``edgefollow.evaluation.config.SUMMARY_SPEEDS_M_S``), which measures the leaderboard.
SUMMARY_ENV_IDS = ("EdgeFollow/Straight-v0", "EdgeFollow/Step-v0", "EdgeFollow/Curved-v0")
SUMMARY_SPEEDS_M_S = (0.020, 0.030, 0.050, 0.070, 0.100)
#: Seeds per summary point.
SUMMARY_EPISODES = 3


def export_to_zoo(
    run_dir: str | pathlib.Path,
    name: str,
    seed: int | None = None,
    sweep: bool = True,
    overwrite: bool = False,
    command: str | None = None,
) -> pathlib.Path:
    """Copy a trained agent into ``agents/zoo/<name>/seed<k>/``; add the paper-task sweep to its summary.json.

    Args:
        run_dir: A run directory of ``edgefollow train`` (with model.zip and config.yaml).
        name: The zoo name (a folder under :data:`~edgefollow.agents.catalogue.ZOO_DIR`).
        seed: The training seed k (default: the run's ``seed``); it must be the run's ``seed``.
        sweep: Evaluate the paper tasks at :data:`SUMMARY_SPEEDS_M_S` into summary.json.
        overwrite: Replace an agent already in the zoo under ``name`` and ``seed`` (the committed agents are
            what the leaderboard was made with; without it an existing agent raises).
        command: The command line that trained the run, recorded in meta.json if the run did not record it
            (runs of ``edgefollow train`` before it did).

    Returns:
        The zoo folder of the agent.

    Raises:
        FileNotFoundError: ``run_dir`` has no model.zip or config.yaml.
        FileExistsError: ``name`` with ``seed`` is already in the zoo and ``overwrite`` is False.
        ValueError: ``seed`` is not the seed the run was trained with, or ``name`` contains ``@`` or ``/``
            or is a classical controller's name.
    """
    import shutil

    _check_name(name)
    source = pathlib.Path(run_dir)
    missing = [file for file in (MODEL_FILE, CONFIG_FILE) if not (source / file).is_file()]
    if missing:
        raise FileNotFoundError(
            f"run_dir: expected a run directory of edgefollow train with {' and '.join(missing)}, got {str(source)!r}"
        )
    seed = _export_seed(source, name, seed)
    target = catalogue.seed_dir(catalogue.ZOO_DIR / name, seed)
    existing = [file for file in ZOO_FILES if (target / file).exists()]
    if existing and not overwrite:
        raise FileExistsError(
            f"export_to_zoo(name={name!r}, seed={seed}): expected a seed not in the catalogue, found the agent "
            f"{str(target)!r} ({', '.join(existing)}); pass overwrite=True to replace it, or choose another name"
        )
    target.mkdir(parents=True, exist_ok=True)
    for file in ZOO_FILES:
        (target / file).unlink(missing_ok=True)  # no stale file of the replaced agent stays behind
        if (source / file).is_file():
            with atomic_path(target / file) as temp:
                shutil.copy2(source / file, temp)
    _complete_meta(target, name, seed, command)
    if sweep:
        _write_sweep(target)
    return target


def _check_name(name: str) -> None:
    """Raise ``ValueError`` unless ``name`` can be a zoo folder and a controller name of its own."""
    from edgefollow.baselines.registry import CONTROLLER_NAMES

    if not isinstance(name, str) or not name or catalogue.SEED_SEPARATOR in name or "/" in name:
        raise ValueError(f"export_to_zoo: expected a folder name without '@' or '/' (e.g. 'ppo'), got {name!r}")
    if name in CONTROLLER_NAMES:
        raise ValueError(
            f"export_to_zoo: expected a name that is not a classical controller {CONTROLLER_NAMES}, got {name!r} "
            "(make_controller would never reach the agent); choose another name"
        )


def _export_seed(source: pathlib.Path, name: str, seed: int | None) -> int:
    """The seed folder of an export: the run's training seed (``seed``, if given, must equal it)."""
    trained = _train_config(source).seed
    if seed is not None and seed != trained:
        raise ValueError(
            f"export_to_zoo(seed={seed}): expected the run's training seed {trained} ({source / CONFIG_FILE}); "
            f"the zoo's seed<k> folder is the seed that trained the agent"
        )
    return trained


def _train_config(directory: pathlib.Path) -> TrainConfig:
    """The resolved config saved in a run or zoo folder."""
    return load_config(directory / CONFIG_FILE)


def _complete_meta(target: pathlib.Path, name: str, seed: int, command: str | None) -> None:
    """Add to meta.json what reproduces the agent and an older run did not record (never overwrites)."""
    import json

    path = target / META_FILE
    meta = json.loads(path.read_text()) if path.is_file() else {}
    meta.setdefault("torch_threads", _train_config(target).torch_threads)
    if command is not None:
        meta.setdefault("command", command)
    relative = catalogue.seed_dir(pathlib.Path("agents", "zoo", name), seed) / CONFIG_FILE
    meta["reproduce"] = f"edgefollow train --config {relative} --out DIR"
    atomic.write_text(path, json.dumps(meta, indent=2) + "\n")


def _write_sweep(target: pathlib.Path) -> None:
    """The paper tasks at :data:`SUMMARY_SPEEDS_M_S` (model backend) into the agent's summary.json."""
    import json

    from edgefollow.agents.rollouts import speed_sweep

    controller = LearnedController(target)
    kwargs = {
        "backend": "model",
        "preview_steps": controller.preview_steps,
        "history": controller.history,
        "preview_model": inference_env_config(controller.config).preview_model,
    }
    summary_path = target / SUMMARY_FILE
    summary = json.loads(summary_path.read_text()) if summary_path.is_file() else {}
    summary["paper_tasks_model_backend"] = speed_sweep(
        controller, SUMMARY_ENV_IDS, SUMMARY_SPEEDS_M_S, kwargs, SUMMARY_EPISODES
    )
    summary["paper_tasks_seeds"] = list(range(SUMMARY_EPISODES))
    atomic.write_text(summary_path, json.dumps(summary, indent=2) + "\n")
