"""The committed agents (``agents/zoo/<name>/``) and their registration as benchmark controllers.

``register_learned_controllers()`` adds the agents of :data:`ZOO_NAMES` ("ppo", "ppo_np10", ...) to
:func:`edgefollow.baselines.registry.make_controller`. A factory ``factory(env)`` returns a
:class:`~edgefollow.agents.policies.LearnedController` after checking that the env produces the
observation the agent was trained on: same preview length N_p, history h and (for N_p > 0) preview
window ``preview_model`` ("ppo_path" is the PPO of the path window), same control period
and actuator limit. A mismatch raises ``ValueError`` naming the agent, both layouts and the fix
(an agent cannot use a window of another length; make the env with the agent's ``preview_steps``,
or pick the agent trained for that N_p, e.g. "ppo_np10" for N_p = 10).
"""

from __future__ import annotations

import pathlib
from typing import Any

from edgefollow.agents.policies import CONFIG_FILE, MODEL_FILE, LearnedController, inference_env_config
from edgefollow.envs.tasks import suggest

from edgefollow import atomic
from edgefollow.atomic import atomic_path

#: Directory of the committed agents.
ZOO_DIR = pathlib.Path(__file__).resolve().parent / "zoo"
#: Agents registered as controllers (each a directory under :data:`ZOO_DIR`).
ZOO_NAMES = ("ppo", "ppo_np10", "ppo_nopreview", "ppo_residual", "sac", "ppo_stiffness", "ppo_path")
#: Relative tolerance when comparing the env's period and actuator limit with the agent's.
MATCH_RTOL = 1e-9


def zoo_agents() -> tuple[str, ...]:
    """Names of the agents present in :data:`ZOO_DIR` (directories with model.zip and config.yaml)."""
    if not ZOO_DIR.is_dir():
        return ()
    return tuple(
        sorted(d.name for d in ZOO_DIR.iterdir() if (d / MODEL_FILE).is_file() and (d / CONFIG_FILE).is_file())
    )


def agent_dir(name_or_path: str | pathlib.Path) -> pathlib.Path:
    """A zoo name ("ppo") or a path to a model directory (or its model.zip) -> the directory."""
    path = pathlib.Path(name_or_path)
    if path.suffix == ".zip" and path.is_file():
        return path.parent
    if path.is_dir():
        return path
    if (ZOO_DIR / str(name_or_path)).is_dir():
        return ZOO_DIR / str(name_or_path)
    names = zoo_agents()
    raise FileNotFoundError(
        f"agent: expected a zoo name {names} or a model directory, got {str(name_or_path)!r}."
        f"{suggest(str(name_or_path), names)}"
    )


def load_agent(name_or_path: str | pathlib.Path, env: Any = None) -> LearnedController:
    """Load a saved agent; with ``env``, check that its observation layout matches (see module docstring)."""
    directory = agent_dir(name_or_path)
    if env is None:
        return LearnedController(directory)
    from edgefollow.baselines.policies import env_config

    config = env_config(env)
    controller = LearnedController(directory, env_config=config)
    check_compatible(controller, config, str(name_or_path))
    return controller


def check_compatible(controller: LearnedController, config: Any, name: str) -> None:
    """Raise ``ValueError`` if the env's observation layout, period or actuator limit differ from training."""
    if (config.preview_steps, config.history) != (controller.preview_steps, controller.history):
        raise ValueError(
            f"agent {name!r} was trained with preview_steps={controller.preview_steps}, "
            f"history={controller.history}; the env has preview_steps={config.preview_steps}, "
            f"history={config.history}. Make the env with preview_steps={controller.preview_steps}, "
            f"history={controller.history} (or use the agent trained for N_p={config.preview_steps})"
        )
    trained = inference_env_config(controller.config)
    if controller.preview_steps > 0 and config.preview_model != controller.preview_model:  # N_p = 0: no window
        raise ValueError(
            f"agent {name!r} was trained with preview_model={controller.preview_model!r}; the env has "
            f"preview_model={config.preview_model!r}. Make the env with preview_model={controller.preview_model!r} "
            f"(or use an agent trained on that window: 'ppo' for 'geometry', 'ppo_path' for 'path')"
        )
    for key, unit in (("period", "s"), ("max_normal_speed", "m/s")):
        expected, found = getattr(trained, key), getattr(config, key)
        if abs(expected - found) > MATCH_RTOL * abs(expected):
            raise ValueError(f"agent {name!r}: expected the env's {key} = {expected} {unit} (training), got {found}")


def controller_factory(name: str) -> Any:
    """``factory(env) -> LearnedController`` for the zoo agent ``name``."""

    def factory(env: Any) -> LearnedController:
        return load_agent(name, env)

    factory.__name__ = f"load_{name}"
    factory.__doc__ = f"The zoo agent {name!r} for ``env`` (observation layout checked)."
    return factory


def register_learned_controllers(names: tuple[str, ...] = ZOO_NAMES) -> tuple[str, ...]:
    """Register the zoo agents with ``edgefollow.baselines`` (idempotent); returns the names registered.

    Agents whose directory is missing are skipped (they have not been trained/committed).
    """
    from edgefollow.baselines.registry import register_controller

    available = set(zoo_agents())
    registered = tuple(name for name in names if name in available)
    for name in registered:
        register_controller(name, controller_factory(name), overwrite=True)
    return registered


#: Files copied from a run directory into the zoo (checkpoints, logs and evaluations stay behind).
ZOO_FILES = ("model.zip", "vecnormalize.pkl", "config.yaml", "meta.json", "summary.json")
#: Paper tasks and speeds (m/s) of the zoo summary's sweep (rms at 20 mm/s, success at higher speeds).
SWEEP_ENV_IDS = ("EdgeFollow/Straight-v0", "EdgeFollow/Step-v0", "EdgeFollow/Curved-v0")
SWEEP_SPEEDS_M_S = (0.020, 0.030, 0.050, 0.070, 0.100)
#: Seeds per sweep point.
SWEEP_EPISODES = 3


def export_to_zoo(run_dir: str | pathlib.Path, name: str, sweep: bool = True, overwrite: bool = False) -> pathlib.Path:
    """Copy a trained agent into ``agents/zoo/<name>/``; add the paper-task sweep to its summary.json.

    Args:
        run_dir: A run directory of ``edgefollow train`` (with model.zip and config.yaml).
        name: The zoo name (a folder under :data:`ZOO_DIR`).
        sweep: Evaluate the paper tasks at :data:`SWEEP_SPEEDS_M_S` into summary.json.
        overwrite: Replace an agent already in the zoo under ``name`` (the committed agents are
            what the leaderboard was made with; without it an existing agent raises).

    Returns:
        The zoo folder of the agent.

    Raises:
        FileNotFoundError: ``run_dir`` has no model.zip or config.yaml.
        FileExistsError: ``name`` is already in the zoo and ``overwrite`` is False.
    """
    import json
    import shutil

    from edgefollow.agents.rollouts import speed_sweep

    source, target = pathlib.Path(run_dir), ZOO_DIR / name
    missing = [file for file in (MODEL_FILE, CONFIG_FILE) if not (source / file).is_file()]
    if missing:
        raise FileNotFoundError(
            f"run_dir: expected a run directory of edgefollow train with {' and '.join(missing)}, got {str(source)!r}"
        )
    existing = [file for file in ZOO_FILES if (target / file).exists()]
    if existing and not overwrite:
        raise FileExistsError(
            f"export_to_zoo(name={name!r}): expected a name not in the zoo, found the agent {str(target)!r} "
            f"({', '.join(existing)}); pass overwrite=True to replace it, or choose another name"
        )
    target.mkdir(parents=True, exist_ok=True)
    for file in ZOO_FILES:
        (target / file).unlink(missing_ok=True)  # no stale file of the replaced agent stays behind
        if (source / file).is_file():
            with atomic_path(target / file) as temp:
                shutil.copy2(source / file, temp)
    if sweep:
        controller = LearnedController(target)
        kwargs = {
            "backend": "model",
            "preview_steps": controller.preview_steps,
            "history": controller.history,
            "preview_model": inference_env_config(controller.config).preview_model,
        }
        summary = json.loads((target / "summary.json").read_text())
        summary["paper_tasks_model_backend"] = speed_sweep(
            controller, SWEEP_ENV_IDS, SWEEP_SPEEDS_M_S, kwargs, SWEEP_EPISODES
        )
        summary["paper_tasks_seeds"] = list(range(SWEEP_EPISODES))
        atomic.write_text(target / "summary.json", json.dumps(summary, indent=2) + "\n")
    return target
