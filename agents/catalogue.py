"""The committed agents (``agents/zoo/<name>/seed<k>/``) and their registration as benchmark controllers.

Layout: one folder per training config, one subfolder per training seed::

    agents/zoo/ppo/seed0/  model.zip  vecnormalize.pkl  config.yaml  meta.json  summary.json
    agents/zoo/ppo/seed1/  ...

An agent is named ``"<name>@<k>"`` (``"ppo@3"``: seed 3); the bare name ``"ppo"`` is seed 0
(:data:`DEFAULT_SEED`), and so is the path ``agents/zoo/ppo``. :func:`zoo_seeds` lists the seeds present
for a name (what an evaluation over training seeds iterates over).

``register_learned_controllers()`` adds the agents found in the zoo folder ("ppo", "ppo_np10", ...) to
:func:`edgefollow.baselines.registry.make_controller`, as ``"ppo"`` and ``"ppo@<k>"`` for every seed
present. A factory ``factory(env)`` returns a
:class:`~edgefollow.agents.policies.LearnedController` after checking that the env produces the
observation the agent was trained on: same preview length N_p, history h and (for N_p > 0) preview
window ``preview_model`` ("ppo_path" is the PPO of the path window), same control period
and actuator limit. A mismatch raises ``ValueError`` naming the agent, both layouts and the fix
(an agent cannot use a window of another length; make the env with the agent's ``preview_steps``,
or pick the agent trained for that N_p, e.g. "ppo_np10" for N_p = 10).
"""

from __future__ import annotations

import importlib.resources
import pathlib
import re
from typing import Any

from edgefollow.agents.policies import (
    CONFIG_FILE,
    MODEL_FILE,
    LearnedController,
    inference_env_config,
)

from edgefollow.validation import suggest

#: Directory of the committed agents.
ZOO_DIR = pathlib.Path(str(importlib.resources.files("edgefollow.agents") / "zoo"))
#: The training seed a bare name ("ppo") and a name folder (``agents/zoo/ppo``) stand for.
DEFAULT_SEED = 0
#: ``"<name>@<seed>"`` picks a training seed.
SEED_SEPARATOR = "@"
#: Folder of training seed k inside a name folder: ``seed<k>``.
SEED_DIR_PREFIX = "seed"
#: Relative tolerance when comparing the env's period and actuator limit with the agent's.
MATCH_RTOL = 1e-9
_SEED_DIR_RE = re.compile(rf"^{SEED_DIR_PREFIX}(0|[1-9][0-9]*)$")


def is_agent_dir(path: str | pathlib.Path) -> bool:
    """True if ``path`` is a saved agent: a run folder (model.zip and config.yaml), a zoo name folder or a run's model.

    A run's model is ``RUN/model.zip`` or a checkpoint ``RUN/checkpoints/<prefix>_<N>_steps.zip``.

    A name folder (``agents/zoo/ppo``, seed subfolders) counts if its seed-0 agent does; loaders resolve
    it with :func:`agent_dir`.
    """
    path = pathlib.Path(path)
    if path.suffix == ".zip" and path.is_file():
        from edgefollow.agents.artifacts import run_of_model

        return run_of_model(path) is not None
    if _has_agent(path):
        return True
    return path.is_dir() and _has_agent(seed_dir(path, DEFAULT_SEED))


def _has_agent(directory: pathlib.Path) -> bool:
    return (directory / MODEL_FILE).is_file() and (directory / CONFIG_FILE).is_file()


def seed_dir(name_dir: pathlib.Path, seed: int) -> pathlib.Path:
    """The folder of training seed ``seed`` inside a name folder: ``name_dir/seed<k>``."""
    return name_dir / f"{SEED_DIR_PREFIX}{seed}"


def folder_seeds(name_dir: pathlib.Path) -> tuple[int, ...]:
    """Training seeds saved in a name folder (its ``seed<k>`` subfolders holding an agent), ascending."""
    if not name_dir.is_dir():
        return ()
    found = (_SEED_DIR_RE.match(child.name) for child in name_dir.iterdir() if _has_agent(child))
    return tuple(sorted(int(match[1]) for match in found if match is not None))


def zoo_agents() -> tuple[str, ...]:
    """Names of the agents present in :data:`ZOO_DIR` (a folder with at least one seed), sorted."""
    if not ZOO_DIR.is_dir():
        return ()
    return tuple(sorted(d.name for d in ZOO_DIR.iterdir() if folder_seeds(d)))


def zoo_seeds(name: str) -> tuple[int, ...]:
    """Training seeds in the zoo for the agent ``name`` ("ppo" -> (0, 1, 2, 3, 4)), ascending.

    Raises:
        ValueError: ``name`` is not in the zoo (with a "did you mean").
    """
    seeds = folder_seeds(ZOO_DIR / name) if name and SEED_SEPARATOR not in name else ()
    if not seeds:
        names = zoo_agents()
        raise ValueError(f"zoo_seeds: expected an agent of the zoo {names}, got {name!r}.{suggest(str(name), names)}")
    return seeds


def parse_agent_name(name: str) -> tuple[str, int]:
    """``"ppo@3"`` -> ``("ppo", 3)``; ``"ppo"`` -> ``("ppo", 0)`` (:data:`DEFAULT_SEED`).

    Raises:
        ValueError: the part after ``@`` is not a seed (a non-negative integer).
    """
    base, separator, seed = name.partition(SEED_SEPARATOR)
    if not separator:
        return name, DEFAULT_SEED
    if not base or not seed.isdigit():
        raise ValueError(f"agent: expected '<name>' or '<name>@<seed>' (e.g. 'ppo@3'), got {name!r}")
    return base, int(seed)


def zoo_agent_dir(name: str) -> pathlib.Path:
    """The folder of the zoo agent ``name`` ("ppo" = seed 0, "ppo@3" = seed 3).

    Raises:
        FileNotFoundError: no such agent or seed; the message names the agents or seeds that exist.
        ValueError: a malformed ``@`` suffix.
    """
    base, seed = parse_agent_name(name)
    seeds = folder_seeds(ZOO_DIR / base)
    if not seeds:
        names = zoo_agents()
        raise FileNotFoundError(
            f"agent: expected a zoo name {names} (optionally '@<seed>') or a model directory, got {name!r}."
            f"{suggest(base, names)}"
        )
    if seed not in seeds:
        raise FileNotFoundError(
            f"agent {name!r}: the zoo has seeds {seeds} of {base!r} ({ZOO_DIR / base}), not seed {seed}; "
            f"use one of {', '.join(repr(f'{base}{SEED_SEPARATOR}{k}') for k in seeds)}"
        )
    return seed_dir(ZOO_DIR / base, seed)


def agent_dir(name_or_path: str | pathlib.Path) -> pathlib.Path:
    """A zoo name ("ppo", "ppo@3") or a path to a model directory (or a model file of it) -> the directory.

    A checkpoint ``RUN/checkpoints/<prefix>_<N>_steps.zip`` resolves to its run folder ``RUN``.

    A name folder with seed subfolders (``agents/zoo/ppo``) resolves to its seed 0.
    """
    path = pathlib.Path(name_or_path)
    if path.suffix == ".zip" and path.is_file():
        from edgefollow.agents.artifacts import run_of_model

        return run_of_model(path) or path.parent
    if path.is_dir():
        if not _has_agent(path) and folder_seeds(path):
            if DEFAULT_SEED not in folder_seeds(path):
                raise FileNotFoundError(
                    f"agent: {str(path)!r} holds seeds {folder_seeds(path)} but no seed {DEFAULT_SEED}; "
                    f"pass one of them, e.g. {str(seed_dir(path, folder_seeds(path)[0]))!r}"
                )
            return seed_dir(path, DEFAULT_SEED)
        return path
    return zoo_agent_dir(str(name_or_path))


def load_agent(name_or_path: str | pathlib.Path, env: Any = None) -> LearnedController:
    """Load a saved agent; with ``env``, check that its observation layout matches (see module docstring)."""
    directory = agent_dir(name_or_path)
    model_file = _model_file(name_or_path)
    if env is None:
        return LearnedController(directory, model_file=model_file)
    from edgefollow.baselines.policies import env_config

    config = env_config(env)
    controller = LearnedController(directory, env_config=config, model_file=model_file)
    check_compatible(controller, config, str(name_or_path))
    return controller


def _model_file(name_or_path: str | pathlib.Path) -> pathlib.Path | None:
    """The model file a path names (a checkpoint or model.zip), None for a name or a folder (its model.zip)."""
    path = pathlib.Path(name_or_path)
    return path if path.suffix == ".zip" and path.is_file() else None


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


def register_learned_controllers(names: tuple[str, ...] | None = None) -> tuple[str, ...]:
    """Register the zoo agents with ``edgefollow.baselines`` (idempotent); returns the names registered.

    ``names`` defaults to every agent in the zoo folder (:func:`zoo_agents`, so an agent exported with
    :func:`~edgefollow.agents.export.export_to_zoo` is a controller name at once). Each agent ``name`` is registered as
    ``"<name>@<k>"`` for every seed k present and, if seed 0 is present, as ``name`` (seed 0). Agents
    whose folder is missing are skipped.
    """
    from edgefollow.baselines.registry import register_controller, register_name_check

    register_name_check(check_agent_seed)
    registered: list[str] = []
    for name in zoo_agents() if names is None else names:
        seeds = folder_seeds(ZOO_DIR / name)
        registered += [name] if DEFAULT_SEED in seeds else []
        registered += [f"{name}{SEED_SEPARATOR}{seed}" for seed in seeds]
    for name in registered:
        register_controller(name, controller_factory(name), overwrite=True)
    return tuple(registered)


def check_agent_seed(name: str) -> None:
    """Raise ``ValueError`` naming the seeds present if ``"<name>@<k>"`` is a zoo agent without seed k.

    Names of no zoo agent pass (the registry's own error, with its "did you mean", applies to them).
    """
    base, _, _ = name.partition(SEED_SEPARATOR)
    if SEED_SEPARATOR not in name or not folder_seeds(ZOO_DIR / base):
        return
    try:
        zoo_agent_dir(name)
    except FileNotFoundError as exc:
        raise ValueError(str(exc)) from None
