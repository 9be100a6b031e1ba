"""Turn a controller spec (a string) into a policy with SB3's ``predict`` for one env.

A spec is one of:

* a registry name (``"standard"``, ``"fep"``, ``"fdp"``, ``"fep_nopreview"``, ``"fdp_nopreview"``,
  learned ones such as ``"ppo"``): ``edgefollow.baselines.make_controller(name, env)``; names the
  registry does not know yet trigger ``edgefollow.agents.catalogue.register_learned_controllers()`` first;
* a directory written by ``edgefollow train`` (or its ``model.zip``, or a checkpoint
  ``checkpoints/<prefix>_<N>_steps.zip`` of it; the run folder holds ``config.yaml``): loaded by
  :func:`edgefollow.agents.catalogue.load_agent`, which checks the observation layout and normalizes with the
  model's own statistics (a checkpoint's ``<prefix>_vecnormalize_<N>_steps.pkl``), refusing a model whose
  statistics are missing;
* any other saved stable-baselines3 model, ``path/to/model.zip``. The algorithm comes from a sidecar
  (``model.json`` / ``model.yaml`` with key ``algorithm``), else from the saved policy class, else
  every known algorithm is tried. A ``vecnormalize.pkl`` beside the model (for a checkpoint, its
  ``<prefix>_vecnormalize_<N>_steps.pkl``) normalizes observations; without one, a warning says so;
* ``package.module:factory``, a callable ``factory(env) -> policy`` (your own controller); the module is
  looked up in the working directory first, then on ``sys.path`` (:func:`import_module`).

Specs are strings so that jobs stay picklable; each worker builds its own policy.
"""

from __future__ import annotations

import importlib
import json
import os
import pathlib
import sys
import warnings
import zipfile
from typing import Any

import numpy as np
import yaml
from edgefollow.agents.policies import CONFIG_FILE as AGENT_CONFIG_FILE  # marks an ``edgefollow train`` dir
from edgefollow.agents.policies import load_normalizer, normalizer_file
from edgefollow.baselines.policies import Policy

#: stable-baselines3 algorithms tried when loading a ``.zip``, in order.
SB3_ALGORITHMS = ("PPO", "SAC", "TD3", "A2C", "DDPG")


class SB3Policy:
    """A saved SB3 model with optional observation normalization.

    Attributes:
        model: The loaded algorithm.
        normalizer: The unpickled ``VecNormalize`` (its statistics only) or None.
        training_budget: "<timesteps> env steps" trained, from the saved model.
    """

    def __init__(self, model: Any, normalizer: Any = None) -> None:
        self.model, self.normalizer = model, normalizer
        self.training_budget = f"{int(getattr(model, 'num_timesteps', 0))} env steps"

    def predict(
        self,
        observation: np.ndarray,
        state: tuple[np.ndarray, ...] | None = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, tuple[np.ndarray, ...] | None]:
        """Normalize the observation as in training, then ask the model."""
        if self.normalizer is not None:
            observation = self.normalizer.normalize_obs(observation)
        return self.model.predict(observation, state=state, episode_start=episode_start, deterministic=deterministic)


#: Env arguments a saved agent brings with it (its observation layout), added to its settings' env_options.
AGENT_OPTIONS = ("history",)


def agent_env_options(spec: str) -> tuple[tuple[str, Any], ...]:
    """A saved agent's own env arguments beyond N_p and the window, for a ``Setting``'s ``env_options``.

    Its ``history`` if not the env's default, as sorted (name, value) pairs; () for the other controllers.
    Read from the agent's ``config.yaml`` only: loading the network (torch) before the executor starts its
    worker processes would leave them a copy of torch's OpenMP pool.
    """
    from edgefollow.agents.catalogue import ZOO_DIR, agent_dir
    from edgefollow.agents.config import TrainConfig
    from edgefollow.agents.policies import CONFIG_FILE, observation_layout
    from edgefollow.envs.config import EnvConfig

    base = spec.partition("@")[0]
    if not ((ZOO_DIR / base).is_dir() or pathlib.Path(spec).exists()):
        return ()
    try:
        path = agent_dir(spec) / CONFIG_FILE
    except (FileNotFoundError, ValueError):  # not an agent: the controller's own loading names the problem
        return ()
    if not path.is_file():  # a bare SB3 .zip, or not a model at all
        return ()
    config = TrainConfig.from_dict(yaml.safe_load(path.read_text()), CONFIG_FILE)
    history = observation_layout(config)[1]
    return () if history == EnvConfig.history else (("history", history),)


def with_agent_options(spec: str, options: tuple[tuple[str, Any], ...]) -> tuple[tuple[str, Any], ...]:
    """``options`` with the agent's own env arguments (:func:`agent_env_options`) added, sorted."""
    extra = agent_env_options(spec)
    return tuple(sorted({**dict(options), **dict(extra)}.items())) if extra else options


def without_agent_options(options: tuple[tuple[str, Any], ...]) -> tuple[tuple[str, Any], ...]:
    """``options`` without the agents' own env arguments (:data:`AGENT_OPTIONS`): the condition they ran under."""
    return tuple((k, v) for k, v in options if k not in AGENT_OPTIONS)


def is_model_path(spec: str) -> bool:
    """True if ``spec`` names a saved model: a ``.zip`` or a path (with a separator) that exists."""
    return spec.endswith(".zip") or ("/" in spec and pathlib.Path(spec).exists())


def load_controller(spec: str, env: Any) -> Policy:
    """Build the policy of ``spec`` for ``env`` (see the module docstring).

    Raises:
        ValueError: unknown spec (the registry's error, with its suggestion).
        FileNotFoundError: a model path that does not exist.
    """
    if is_model_path(spec):
        path = pathlib.Path(spec)
        if _is_agent_dir(path):
            from edgefollow.agents.catalogue import load_agent  # the agents' own format (also residual agents)

            return load_agent(path, env)
        return load_sb3(path)
    if ":" in spec:
        module, _, attr = spec.partition(":")
        factory = getattr(import_module(module), attr)
        return factory(env)
    return _registry_controller(spec, env)


def import_module(name: str) -> Any:
    """Import ``name`` for a ``module:factory`` spec, looking in the working directory first.

    A console script does not put the working directory on ``sys.path`` (``python -m`` does), so
    ``--controllers mymodule:factory`` run beside ``mymodule.py`` would not find it; as uvicorn's
    ``--app-dir .``, the working directory is searched first, for this import only.
    """
    cwd = os.getcwd()
    sys.path.insert(0, cwd)
    try:
        return importlib.import_module(name)
    finally:
        sys.path.remove(cwd)


def check_controller_spec(spec: str) -> None:
    """Raise ``ValueError`` (naming ``spec``) unless it can name a controller, before any env is built.

    A saved model must exist, a ``module:factory`` must import and have that attribute, and a name must
    be in the registry (learned agents included).
    """
    if not isinstance(spec, str) or not spec:
        raise ValueError(f"controller: expected a registry name, a saved model path or 'module:factory', got {spec!r}")
    if is_model_path(spec):
        path = pathlib.Path(spec)
        if not path.exists():
            raise ValueError(f"controller {spec!r}: no saved model at that path")
        if path.is_dir() and not _is_agent_dir(path):
            raise ValueError(f"controller {spec!r}: {_not_an_agent(path)}")
        return
    if ":" in spec:
        module, _, attr = spec.partition(":")
        try:
            found = hasattr(import_module(module), attr)
        except ImportError as exc:
            raise ValueError(f"controller {spec!r}: cannot import module {module!r} ({exc})") from None
        except SyntaxError as exc:
            where = f"{exc.filename}:{exc.lineno}" if exc.filename else f"line {exc.lineno}"
            raise ValueError(f"controller {spec!r}: module {module!r} does not compile: {exc.msg} at {where}") from None
        except Exception as exc:  # noqa: BLE001 - the user's module raised while it was imported
            raise ValueError(
                f"controller {spec!r}: importing module {module!r} raised {type(exc).__name__}: {exc}"
            ) from None
        if not found:
            raise ValueError(f"controller {spec!r}: module {module!r} has no attribute {attr!r}")
        return
    check_registered_name(spec, "a saved model path or 'module:factory'")


def _not_an_agent(folder: pathlib.Path) -> str:
    """Why ``folder`` is no saved agent, and what to pass instead."""
    expected = "expected a run folder of 'edgefollow train' (with model.zip) or a saved SB3 .zip"
    if not (folder / AGENT_CONFIG_FILE).is_file():
        return f"a folder without {AGENT_CONFIG_FILE}; {expected}"
    found = f"a run folder with {AGENT_CONFIG_FILE} but no model.zip (training stopped before its end)"
    from edgefollow.agents.artifacts import latest_checkpoint

    newest = latest_checkpoint(folder).model
    resume = f"or finish the training with 'edgefollow train --config {folder / AGENT_CONFIG_FILE} --resume {folder}'"
    if newest.is_file():
        return f"{found}; evaluate its newest checkpoint, --controllers {newest}, {resume}"
    return f"{found} and no checkpoint; {resume}"


def _is_agent_dir(path: pathlib.Path) -> bool:
    """A run folder of ``edgefollow train`` or a zoo name folder (``agents/zoo/ppo``: its seed 0)."""
    from edgefollow.agents.catalogue import is_agent_dir

    return is_agent_dir(path)


def check_registered_name(name: str, alternatives: str = "") -> None:
    """Raise ``ValueError`` (with a "did you mean") unless ``name`` is in the registry (learned agents included).

    ``alternatives``: the other accepted forms, named in the message (e.g. "a saved model path").
    """
    from edgefollow.baselines.registry import check_learned_seed, unknown_controller

    if name not in _registered(name):
        check_learned_seed(name)  # "<agent>@<k>" of a saved agent without seed k: the seeds it has
        raise ValueError(unknown_controller(name, alternatives))


def _registry_controller(name: str, env: Any) -> Policy:
    from edgefollow.baselines import make_controller

    return make_controller(name, env)  # it registers the saved learned agents when ``name`` needs them


def _registered(name: str) -> tuple[str, ...]:
    """The registry's names, after registering the saved learned agents if ``name`` is not among them yet."""
    from edgefollow.baselines import controller_names, discover_learned_controllers

    if name not in controller_names():
        discover_learned_controllers()  # learned controllers ("ppo", ...) join through their entry point
    return controller_names()


def training_budget(policy: Any) -> str:
    """The policy's training budget ("" for classical controllers)."""
    budget = getattr(policy, "training_budget", "")
    return "" if budget is None else str(budget)


def load_sb3(path: pathlib.Path) -> SB3Policy:
    """Load a saved SB3 model and its observation statistics beside it (a warning if there are none).

    The statistics are ``vecnormalize.pkl``, or ``<prefix>_vecnormalize_<N>_steps.pkl`` for a checkpoint
    ``<prefix>_<N>_steps.zip``.
    """
    if not path.is_file():
        raise FileNotFoundError(f"controller: no saved model at {path}; expected an SB3 .zip file")
    if not zipfile.is_zipfile(path):
        raise ValueError(f"controller {path}: not a zip archive; expected a stable-baselines3 model (.zip)")
    model = _load_algorithm(path, _algorithm_candidates(path))
    stats = normalizer_file(path)
    if not stats.is_file():  # an SB3 file does not say whether it was trained on normalized observations
        warnings.warn(
            f"controller {str(path)!r}: no observation statistics {stats.name!r} beside it; evaluating it on raw "
            "observations (put the VecNormalize file of its training there if it used one)",
            stacklevel=2,
        )
        return SB3Policy(model, None)
    return SB3Policy(model, load_normalizer(stats))


def _load_algorithm(path: pathlib.Path, names: tuple[str, ...]) -> Any:
    import stable_baselines3

    errors = []
    for name in names:
        try:
            return getattr(stable_baselines3, name).load(str(path), device="cpu")
        except Exception as exc:  # noqa: BLE001 - a wrong algorithm fails in many ways; try the next
            errors.append(f"{name}: {type(exc).__name__}: {exc}")
    raise ValueError(f"controller {path}: could not load with any of {names}: " + "; ".join(errors))


def _algorithm_candidates(path: pathlib.Path) -> tuple[str, ...]:
    """Sidecar algorithm first, then the one the saved policy class belongs to, then all."""
    first = _sidecar_algorithm(path) or _policy_algorithm(path)
    rest = tuple(name for name in SB3_ALGORITHMS if name != first)
    return (first, *rest) if first else rest


def _sidecar_algorithm(path: pathlib.Path) -> str | None:
    for suffix, parse in ((".json", json.loads), (".yaml", yaml.safe_load), (".yml", yaml.safe_load)):
        sidecar = path.with_suffix(suffix)
        if sidecar.is_file():
            data = parse(sidecar.read_text())
            name = (data.get("algorithm") or data.get("algo")) if isinstance(data, dict) else None
            if name:
                return _canonical(str(name), sidecar)
    return None


def _canonical(name: str, where: pathlib.Path) -> str:
    for known in SB3_ALGORITHMS:
        if known.lower() == name.lower():
            return known
    raise ValueError(f"{where}: algorithm expected one of {SB3_ALGORITHMS}, got {name!r}")


def _policy_algorithm(path: pathlib.Path) -> str | None:
    """E.g. ``stable_baselines3.sac.policies`` -> "SAC" (actor-critic policies live in ``common``)."""
    from edgefollow.agents.artifacts import saved_algorithm

    name = (saved_algorithm(path) or "").upper()
    return name if name in SB3_ALGORITHMS else None
