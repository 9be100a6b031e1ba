"""The search space of ``edgefollow tune``: a YAML file, validated against the training config it tunes.

A space file (``configs/tuning/ppo_space.yaml``) has three keys::

    params:                  # name -> range; a name is a key of the config
      learning_rate: {low: 1.0e-5, high: 1.0e-3, log: true}   # float (log-uniform)
      n_epochs: {low: 3, high: 20}                             # int (both ends integers)
      net_arch_width: {choices: [64, 128]}                     # categorical
    objective:               # the objective's grid (defaults: ObjectiveGrid)
      tasks: [straight, step, curved, random]
      seeds: [0, 1, 2]
      speeds_m_s: [0.002, 0.005, 0.020, 0.050, 0.100, 0.200]
    objective_conditions:    # perturbed envs scored beside the nominal one (env overrides)
      - {stiffness: 60000.0, preview_stiffness: 13850.0}

A parameter name is an argument of the config's SB3 algorithm (``hyperparams.<name>``), of its policy
(``policy_kwargs.<name>``), one of :data:`CONFIG_FIELDS` (the config's own key), or ``net_arch_width``:
every layer of ``policy_kwargs.net_arch`` gets that width (the config's depth is kept).
"""

from __future__ import annotations

import dataclasses
import importlib.resources
import inspect
import json
import pathlib
from dataclasses import dataclass
from typing import Any

import yaml
from edgefollow.agents.config import RESERVED_HYPERPARAMS, TrainConfig

from edgefollow.validation import suggest

#: Numeric TrainConfig fields a space may tune.
CONFIG_FIELDS = ("action_rate_penalty", "residual_scale", "clip_obs")
NET_ARCH_WIDTH = "net_arch_width"
#: Depth of the net when the config gives no ``net_arch`` (SB3's default for PPO/SAC MLPs).
DEFAULT_DEPTH = 2
SPACE_KEYS = ("params", "objective", "objective_conditions")
PARAM_KEYS = ("low", "high", "log", "choices")
#: The space file shipped with the configs.
DEFAULT_SPACE = pathlib.Path(str(importlib.resources.files("edgefollow.configs") / "tuning" / "ppo_space.yaml"))


@dataclass(frozen=True)
class Param:
    """One dimension: a float or int range (``log``: log-uniform) or categorical ``choices``."""

    name: str
    kind: str  # "float", "int" or "categorical"
    low: float = 0.0
    high: float = 0.0
    log: bool = False
    choices: tuple[Any, ...] = ()

    def suggest(self, trial: Any) -> Any:
        """The value Optuna's ``trial`` draws."""
        if self.kind == "categorical":
            return trial.suggest_categorical(self.name, list(self.choices))
        if self.kind == "int":
            return trial.suggest_int(self.name, int(self.low), int(self.high), log=self.log)
        return trial.suggest_float(self.name, self.low, self.high, log=self.log)

    def corners(self) -> list[Any]:
        """The values checked against the config when the space is loaded."""
        if self.kind == "categorical":
            return list(self.choices)
        return [int(self.low), int(self.high)] if self.kind == "int" else [self.low, self.high]


@dataclass(frozen=True)
class ObjectiveGrid:
    """Episodes of the objective: every condition x task x speed (m/s) x evaluation seed (model backend)."""

    tasks: tuple[str, ...] = ("straight", "step", "curved", "random")
    seeds: tuple[int, ...] = (0, 1, 2)
    speeds_m_s: tuple[float, ...] = (0.002, 0.005, 0.020, 0.050, 0.100, 0.200)
    conditions: tuple[dict[str, Any], ...] = ()


@dataclass(frozen=True)
class Space:
    """A validated space for one config: its parameters, where each goes, and the objective grid."""

    params: tuple[Param, ...]
    objective: ObjectiveGrid
    where: dict[str, str]  # name -> "hyperparams", "policy_kwargs" or "" (a config key)
    net_arch: Any = None  # the config's policy_kwargs.net_arch

    def suggest(self, trial: Any) -> dict[str, Any]:
        """One draw of every parameter (name -> value)."""
        return {param.name: param.suggest(trial) for param in self.params}

    def config_overrides(self, values: dict[str, Any]) -> dict[str, Any]:
        """The config keys of ``values``: ``{hyperparams: {...}, policy_kwargs: {...}, <field>: x}``."""
        out: dict[str, Any] = {}
        for name, value in values.items():
            if name == NET_ARCH_WIDTH:
                out.setdefault("policy_kwargs", {})["net_arch"] = _widened(self.net_arch, int(value))
            elif self.where[name]:
                out.setdefault(self.where[name], {})[name] = value
            else:
                out[name] = value
        return out

    def to_yaml(self) -> str:
        """The validated space (what a study records as its identity)."""
        data = {"params": [dataclasses.asdict(p) for p in self.params], "objective": dataclasses.asdict(self.objective)}
        return yaml.safe_dump(json.loads(json.dumps(data)), sort_keys=True)  # tuples as lists


def merged(config: TrainConfig, overrides: dict[str, Any], **fields: Any) -> dict[str, Any]:
    """``config``'s data with ``overrides`` merged into its mappings and ``fields`` set."""
    data = config.to_dict()
    for key, value in overrides.items():
        data[key] = {**data[key], **value} if isinstance(value, dict) else value
    return {**data, **fields}


def load_space(path: str | pathlib.Path, config: TrainConfig) -> Space:
    """Read and validate a space file for ``config``; ``ValueError`` names the file and the key."""
    path = pathlib.Path(path)
    if not path.is_file():
        raise ValueError(f"--space: expected a YAML space file (e.g. {DEFAULT_SPACE.name}), got {str(path)!r}, "
                         "which does not exist")  # fmt: skip
    try:
        data = yaml.safe_load(path.read_text())
    except (yaml.YAMLError, UnicodeDecodeError) as exc:
        raise ValueError(f"--space {path}: expected a YAML file, got one that does not parse ({exc})") from None
    try:
        return parse_space(data, config)
    except ValueError as exc:
        raise ValueError(f"--space {path}: {exc}") from None


def parse_space(data: Any, config: TrainConfig) -> Space:
    """Validate the plain data of a space file for ``config`` (see the module docstring)."""
    _check_keys(data, SPACE_KEYS, "the space", "a mapping with 'params'")
    where = known_names(config)
    params_data = data.get("params")
    if not isinstance(params_data, dict) or not params_data:
        raise ValueError(f"params: expected a mapping of parameter name -> range, got {params_data!r}")
    params = tuple(_param(str(name), spec, where, config.algo_class_name) for name, spec in params_data.items())
    space = Space(params, _grid(data), where, config.policy_kwargs.get("net_arch"))
    for param in params:  # every end of every range must make a valid config
        for value in param.corners():
            try:
                TrainConfig.from_dict(merged(config, space.config_overrides({param.name: value})))
            except ValueError as exc:
                raise ValueError(
                    f"params.{param.name}: the value {value!r} does not make a valid config ({exc})"
                ) from None
    _check_conditions(space.objective, config)
    return space


def known_names(config: TrainConfig) -> dict[str, str]:
    """Every tunable name of ``config`` -> where it goes ("hyperparams", "policy_kwargs", "" = a config key)."""
    import stable_baselines3

    algo = getattr(stable_baselines3, config.algo_class_name)
    skipped = ("self", "observation_space", "action_space", "lr_schedule", "net_arch")
    policy = [n for n in inspect.signature(algo.policy_aliases[config.policy].__init__).parameters if n not in skipped]
    reserved = ("self", "_init_setup_model", *RESERVED_HYPERPARAMS)
    hyper = [n for n in inspect.signature(algo.__init__).parameters if n not in reserved]
    where = {name: "policy_kwargs" for name in policy}
    where.update({name: "hyperparams" for name in hyper})
    where.update({name: "" for name in CONFIG_FIELDS})
    return {**where, NET_ARCH_WIDTH: "policy_kwargs"}


def _param(name: str, spec: Any, where: dict[str, str], algo: str) -> Param:
    if name not in where:
        raise ValueError(f"params.{name}: not a key of this {algo} config (an argument of {algo} or its policy, "
                         f"{', '.join(CONFIG_FIELDS)} or {NET_ARCH_WIDTH}).{suggest(name, list(where))}")  # fmt: skip
    _check_keys(spec, PARAM_KEYS, f"params.{name}", "{low: L, high: H[, log: true]} or {choices: [...]}")
    if "choices" in spec:
        choices = spec["choices"]
        if set(spec) != {"choices"} or not isinstance(choices, list) or not choices:
            raise ValueError(f"params.{name}: expected only a non-empty list 'choices', got {spec!r}")
        if name == NET_ARCH_WIDTH and not all(_is_number(c) and c == int(c) and c >= 1 for c in choices):
            raise ValueError(f"params.{name}.choices: expected layer widths (integers >= 1), got {choices!r}")
        return Param(name, "categorical", choices=tuple(choices))
    low, high, log = spec.get("low"), spec.get("high"), spec.get("log", False)
    for key, value in (("low", low), ("high", high)):
        if not _is_number(value):
            raise ValueError(f"params.{name}.{key}: expected a number, got {value!r} (write floats as 1.0e-5)")
    if not isinstance(log, bool):
        raise ValueError(f"params.{name}.log: expected true or false, got {log!r}")
    if not low < high:
        raise ValueError(f"params.{name}: expected low < high, got low={low}, high={high}")
    if log and low <= 0:
        raise ValueError(f"params.{name}: a log range needs low > 0, got low={low} (for 0, use a small floor "
                         "such as 1.0e-8, or choices)")  # fmt: skip
    kind = "int" if isinstance(low, int) and isinstance(high, int) else "float"
    return Param(name, kind, float(low), float(high), log)


def _grid(data: dict[str, Any]) -> ObjectiveGrid:
    grid = data.get("objective") or {}
    _check_keys(grid, ("tasks", "seeds", "speeds_m_s"), "objective", "a mapping")
    defaults = ObjectiveGrid()
    tasks = tuple(grid.get("tasks", defaults.tasks))
    seeds = tuple(grid.get("seeds", defaults.seeds))
    speeds = tuple(grid.get("speeds_m_s", defaults.speeds_m_s))
    from edgefollow.envs import ENV_ID_OF_TASK

    for task in tasks:
        if task not in ENV_ID_OF_TASK:
            raise ValueError(f"objective.tasks: expected tasks of {tuple(ENV_ID_OF_TASK)}, got {task!r}."
                             f"{suggest(str(task), list(ENV_ID_OF_TASK))}")  # fmt: skip
    if not tasks or not seeds or not speeds:
        raise ValueError("objective: expected non-empty tasks, seeds and speeds_m_s")
    if not all(isinstance(s, int) and not isinstance(s, bool) and s >= 0 for s in seeds):
        raise ValueError(f"objective.seeds: expected integers >= 0, got {list(seeds)!r}")
    if not all(_is_number(v) and v > 0 for v in speeds):
        raise ValueError(f"objective.speeds_m_s: expected speeds > 0 (m/s, e.g. 0.020), got {list(speeds)!r}")
    conditions = data.get("objective_conditions") or []
    if not isinstance(conditions, list) or not all(isinstance(c, dict) and c for c in conditions):
        raise ValueError(
            f"objective_conditions: expected a list of env overrides ({{friction: 0.2}}), got {conditions!r}"
        )
    return ObjectiveGrid(tasks, seeds, tuple(float(v) for v in speeds), tuple(dict(c) for c in conditions))


def _check_conditions(grid: ObjectiveGrid, config: TrainConfig) -> None:
    """Every speed and condition makes an env the config's agent can run (EnvConfig's own checks)."""
    from edgefollow.envs.config import EnvConfig
    from edgefollow.evaluation.studies.tune import evaluation_env_kwargs

    base = evaluation_env_kwargs(config)
    for k, condition in enumerate(({}, *grid.conditions)):
        for speed in grid.speeds_m_s:
            try:
                EnvConfig.from_kwargs({**base, **condition, "tangential_speed": speed})
            except (TypeError, ValueError) as exc:
                where = f"objective_conditions[{k - 1}]" if k else "objective.speeds_m_s"
                raise ValueError(f"{where}: {exc}") from None


def _check_keys(data: Any, allowed: tuple[str, ...], where: str, expected: str) -> None:
    if not isinstance(data, dict):
        raise ValueError(f"{where}: expected {expected}, got {data!r}")
    for key in data:
        if key not in allowed:
            raise ValueError(
                f"{where}: unknown key {key!r} (expected {', '.join(allowed)}).{suggest(str(key), allowed)}"
            )


def _widened(net_arch: Any, width: int) -> Any:
    if isinstance(net_arch, dict):
        return {head: _widened(layers, width) for head, layers in net_arch.items()}
    return [width] * (len(net_arch) if isinstance(net_arch, list) and net_arch else DEFAULT_DEPTH)


def _is_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)
