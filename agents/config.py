"""Typed training configurations (rl-baselines3-zoo style YAML -> a frozen :class:`TrainConfig`).

A config file is a YAML mapping of :class:`TrainConfig` fields. ``hyperparams`` are the keyword
arguments of the stable-baselines3 algorithm (``PPO`` / ``SAC``) and are checked against its
``__init__`` signature. Floats must be written with a decimal point and a signed exponent,
``3.0e-4``, ``2.0e+6``: PyYAML reads ``3e-4`` and ``2.0e6`` as *strings*, which are rejected with a
message saying how to write them. Integer fields accept integral floats (``n_timesteps: 2.0e+6``). Overrides
``key=value`` (dotted keys reach into mappings, ``hyperparams.learning_rate=1.0e-4``) are parsed
with ``yaml.safe_load``, never ``eval``.
"""

from __future__ import annotations

import dataclasses
import inspect
import pathlib
from dataclasses import dataclass, field
from typing import Any

import yaml
from edgefollow.envs.config import BACKENDS

from edgefollow.validation import suggest

#: Supported algorithms: config name -> stable-baselines3 class name.
ALGORITHMS = {"ppo": "PPO", "sac": "SAC"}
#: Vector-env kinds: "auto" = the batched (compiled) backend for backend "model" (another backend names its kind).
VEC_ENV_KINDS = ("auto", "batched", "subproc", "dummy")
#: Training's env backend when ``env_kwargs`` names none: the batched model backend the zoo is trained on
#: (orders of magnitude faster than PyBullet in subprocesses: docs/performance.md#design-measurements-behind-the-code).
DEFAULT_BACKEND = "model"
#: The eval env's seed is the training seed plus this (a stream disjoint from training).
EVAL_SEED_OFFSET = 1000
#: Resident memory of one PyBullet env worker of ``SubprocVecEnv`` (MB): the env alone peaks at ~200 MB
#: (``ru_maxrss`` after 200 steps), and the worker also imports torch and SB3 (it unpickles agents/envs.py).
SUBPROC_MEMORY_MB = 390
#: Largest seed NumPy's legacy generators (used by SB3 and gymnasium's spaces) accept.
MAX_SEED = 2**32 - 1
#: Algorithm arguments a config may not set through ``hyperparams`` (they have their own keys).
RESERVED_HYPERPARAMS = ("policy", "env", "seed", "verbose", "tensorboard_log", "policy_kwargs", "device")
#: ``policy_kwargs.activation_fn`` names (the torch modules are in ``train.ACTIVATIONS``).
ACTIVATION_NAMES = ("tanh", "relu", "elu", "leaky_relu")
#: Prefix of a linear learning-rate / clip-range schedule string, as in rl-baselines3-zoo ("lin_3.0e-4").
LINEAR_SCHEDULE_PREFIX = "lin_"
#: Schedulable hyperparameters (accept ``lin_<float>``).
SCHEDULABLE = ("learning_rate", "clip_range")

_INT = (int,)
_NUMBER = (int, float)


@dataclass(frozen=True)
class TrainConfig:
    """Every training argument (a CleanRL-style dataclass; units in the comments).

    Attributes:
        algo: "ppo" or "sac".
        env_id: Training env id, e.g. "EdgeFollow/Random-v0".
        env_kwargs: Env arguments (:class:`~edgefollow.envs.config.EnvConfig` fields, SI units); ``backend``
            defaults to "model" (:data:`DEFAULT_BACKEND`), not the env's PyBullet.
        n_envs: Number of parallel environments.
        n_timesteps: Total training budget in env steps (summed over envs).
        seed: Seed of the networks, the training envs (``seed``) and the eval env (``seed + 1000``).
        policy: SB3 policy name ("MlpPolicy").
        policy_kwargs: SB3 policy kwargs; ``activation_fn`` may be a name ("tanh", "relu", "elu").
        hyperparams: Keyword arguments of the SB3 algorithm, checked against its signature.
        normalize: Wrap the training env in ``VecNormalize`` (observations; saved as vecnormalize.pkl).
        norm_reward: Also normalize rewards (training only).
        clip_obs: Normalized observations are clipped to +- this (dimensionless).
        eval_env_id: Env id of the evaluation callback and the final summary (held-out task).
        eval_env_kwargs: Overrides of ``env_kwargs`` for evaluation (e.g. ``tangential_speed: 0.020``).
        eval_freq: Evaluate every this many env steps (summed over envs); 0 disables.
        n_eval_episodes: Episodes per evaluation.
        checkpoint_freq: Save a checkpoint every this many env steps (summed over envs); 0 disables.
        action_rate_penalty: Training-only reward shaping weight on (a_k - a_{k-1})^2 (0 = off); the
            logged returns and every evaluation use the env's reward.
        residual: Learn a correction added to the base controller's action (see ``wrappers``).
        residual_scale: The learned action is multiplied by this before it is added (dimensionless).
        base_controller: The classical controller under a residual agent ("standard", "fdp", ...).
        privileged_critic: Train with an asymmetric critic that also reads the episode's true physics
            (``agents/privileged.py``; batched model backend); the actor and the saved agent never do.
        privileged_actor: Train a *teacher*: a plain ``MlpPolicy`` whose actor also reads the privileged
            columns (batched model backend; exclusive with ``privileged_critic``). A teacher is not a benchmark
            agent (``LearnedController`` refuses it); ``edgefollow distill`` makes a deployable student of it.
        curriculum: A widening curriculum over the per-episode draws (``agents/curriculum.py``,
            :class:`~edgefollow.agents.curriculum.CurriculumConfig` fields); empty: off (every range at once).
        vec_env: "auto", "batched" (model backend only), "subproc" or "dummy". "auto" is "batched" on the
            model backend; another backend with ``n_envs > 1`` must say "subproc" (one process per env)
            or "dummy" (all in this process).
        torch_threads: ``torch.set_num_threads`` (the env processes share the CPUs; keep it small).
        progress_bar: Show SB3's progress bar (tqdm).
        tensorboard: Write TensorBoard logs to ``OUT/tb`` (off by default; needs ``pip install tensorboard``).
        verbose: SB3 verbosity.
    """

    algo: str = "ppo"
    env_id: str = "EdgeFollow/Random-v0"
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    n_envs: int = 64
    n_timesteps: int = 1_000_000
    seed: int = 0
    policy: str = "MlpPolicy"
    policy_kwargs: dict[str, Any] = field(default_factory=dict)
    hyperparams: dict[str, Any] = field(default_factory=dict)
    normalize: bool = True
    norm_reward: bool = False
    clip_obs: float = 10.0
    eval_env_id: str = "EdgeFollow/Curved-v0"
    eval_env_kwargs: dict[str, Any] = field(default_factory=dict)
    eval_freq: int = 100_000
    n_eval_episodes: int = 4
    checkpoint_freq: int = 200_000
    action_rate_penalty: float = 0.0
    residual: bool = False
    residual_scale: float = 1.0
    base_controller: str = "standard"
    privileged_critic: bool = False
    privileged_actor: bool = False
    curriculum: dict[str, Any] = field(default_factory=dict)
    vec_env: str = "auto"
    torch_threads: int = 1
    progress_bar: bool = True
    tensorboard: bool = False
    verbose: int = 0

    def __post_init__(self) -> None:
        _check_types(self)
        if "backend" not in self.env_kwargs:  # the zoo's backend, not the env's default (PyBullet)
            object.__setattr__(self, "env_kwargs", {"backend": DEFAULT_BACKEND, **self.env_kwargs})
        _check_values(self)

    @classmethod
    def from_dict(cls, data: Any, where: str = "config") -> TrainConfig:
        """Build from a mapping; unknown keys raise ``ValueError`` with a "did you mean"."""
        if not isinstance(data, dict):
            raise ValueError(f"{where}: expected a mapping of TrainConfig fields, got {type(data).__name__}")
        names = [f.name for f in dataclasses.fields(cls)]
        for key in data:
            if key not in names:
                raise ValueError(f"{where}: unknown key {key!r}.{suggest(str(key), names)}")
        return cls(**data)

    def to_dict(self) -> dict[str, Any]:
        """Plain-data form (YAML-safe: tuples become lists)."""
        return _plain(dataclasses.asdict(self))

    def to_yaml(self) -> str:
        """The resolved config as YAML (what is saved beside every model)."""
        return yaml.safe_dump(self.to_dict(), sort_keys=False)

    @property
    def algo_class_name(self) -> str:
        """The stable-baselines3 class name ("PPO", "SAC")."""
        return ALGORITHMS[self.algo]


def load_config(path: str | pathlib.Path, overrides: list[str] | tuple[str, ...] = ()) -> TrainConfig:
    """Read a YAML config with ``yaml.safe_load`` and apply ``key=value`` overrides."""
    path = pathlib.Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"config: no such file {str(path)!r}")
    try:
        data = yaml.safe_load(path.read_text())
    except (yaml.YAMLError, UnicodeDecodeError) as exc:
        raise ValueError(f"--config {path}: expected a YAML file, got one that does not parse ({exc})") from None
    if not isinstance(data, dict):
        found = "an empty file" if data is None else f"a {type(data).__name__}"
        raise ValueError(
            f"--config {path}: expected a mapping of TrainConfig fields (e.g. configs/agents/ppo.yaml), got {found}"
        )
    return TrainConfig.from_dict(apply_overrides(data, overrides), where=str(path))


def apply_overrides(data: dict[str, Any], overrides: list[str] | tuple[str, ...]) -> dict[str, Any]:
    """Return a copy of ``data`` with each ``key=value`` (dotted key, YAML value) applied."""
    result = yaml.safe_load(yaml.safe_dump(data))  # deep copy of plain data
    for item in overrides:
        key, value = parse_override(item)
        parts = key.split(".")
        node = result
        for part in parts[:-1]:
            child = node.setdefault(part, {})
            if not isinstance(child, dict):
                raise ValueError(f"override {item!r}: {part!r} is not a mapping (got {child!r})")
            node = child
        node[parts[-1]] = value
    return result


def parse_override(item: str) -> tuple[str, Any]:
    """``"hyperparams.learning_rate=1.0e-4"`` -> ``("hyperparams.learning_rate", 0.0001)``."""
    key, sep, text = item.partition("=")
    key = key.strip()
    if not sep or not key or any(not part for part in key.split(".")):
        raise ValueError(f"override: expected key=value (dotted keys allowed, e.g. n_envs=128), got {item!r}")
    try:
        value = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ValueError(f"override {item!r}: the value is not valid YAML ({exc})") from exc
    return key, value


# ------------------------------------------------------------------ validation
_FIELD_TYPES: dict[str, tuple[type, ...]] = {
    "algo": (str,),
    "env_id": (str,),
    "env_kwargs": (dict,),
    "n_envs": _INT,
    "n_timesteps": _INT,
    "seed": _INT,
    "policy": (str,),
    "policy_kwargs": (dict,),
    "hyperparams": (dict,),
    "normalize": (bool,),
    "norm_reward": (bool,),
    "clip_obs": _NUMBER,
    "eval_env_id": (str,),
    "eval_env_kwargs": (dict,),
    "eval_freq": _INT,
    "n_eval_episodes": _INT,
    "checkpoint_freq": _INT,
    "action_rate_penalty": _NUMBER,
    "residual": (bool,),
    "residual_scale": _NUMBER,
    "base_controller": (str,),
    "privileged_critic": (bool,),
    "privileged_actor": (bool,),
    "curriculum": (dict,),
    "vec_env": (str,),
    "torch_threads": _INT,
    "progress_bar": (bool,),
    "tensorboard": (bool,),
    "verbose": _INT,
}


def _check_types(config: TrainConfig) -> None:
    for name, types in _FIELD_TYPES.items():
        value = getattr(config, name)
        if types == _INT and _is_integral_float(value):  # "n_timesteps: 2.0e+6" is meant as an int
            value = int(value)
            object.__setattr__(config, name, value)
        bool_mismatch = isinstance(value, bool) and bool not in types
        if bool_mismatch or not isinstance(value, types):
            raise ValueError(f"{name}: expected {_type_names(types)}, got {describe_value(value)}")


def _check_values(config: TrainConfig) -> None:
    if config.algo not in ALGORITHMS:
        hint = suggest(config.algo, tuple(ALGORITHMS))
        raise ValueError(f"algo: expected one of {tuple(ALGORITHMS)}, got {config.algo!r}.{hint}")
    if config.vec_env not in VEC_ENV_KINDS:
        raise ValueError(f"vec_env: expected one of {VEC_ENV_KINDS}, got {config.vec_env!r}")
    backend = config.env_kwargs["backend"]
    if backend not in BACKENDS:
        hint = suggest(str(backend), BACKENDS)
        raise ValueError(f"env_kwargs.backend: unknown backend {backend!r}; expected one of {BACKENDS}.{hint}")
    if config.vec_env == "auto" and backend != "model" and isinstance(config.n_envs, int) and config.n_envs > 1:
        raise ValueError(
            f"vec_env: expected 'subproc' or 'dummy' for backend={backend!r} with n_envs={config.n_envs}, got "
            f"'auto'. 'subproc' runs {config.n_envs} processes (~{SUBPROC_MEMORY_MB} MB each, "
            f"~{config.n_envs * SUBPROC_MEMORY_MB / 1000:.1f} GB); 'dummy' runs them in this process; or train on "
            "the batched model backend (env_kwargs.backend=model, what the zoo is trained on)"
        )
    for name in ("n_envs", "n_timesteps", "n_eval_episodes", "torch_threads"):
        if getattr(config, name) < 1:
            raise ValueError(f"{name}: expected an integer >= 1, got {getattr(config, name)}")
    for name in ("eval_freq", "checkpoint_freq"):
        if getattr(config, name) < 0:
            raise ValueError(f"{name}: expected an integer >= 0 (0 disables), got {getattr(config, name)}")
    # SB3 seeds env k with seed + k and the eval env with seed + EVAL_SEED_OFFSET; NumPy takes 32-bit seeds.
    highest = MAX_SEED - EVAL_SEED_OFFSET - config.n_envs
    if not 0 <= config.seed <= highest:
        raise ValueError(f"seed: expected an integer in [0, {highest}], got {config.seed}")
    if config.action_rate_penalty < 0:
        raise ValueError(f"action_rate_penalty: expected a number >= 0, got {config.action_rate_penalty}")
    for name in ("clip_obs", "residual_scale"):
        if getattr(config, name) <= 0:
            raise ValueError(f"{name}: expected a positive number, got {getattr(config, name)}")
    _check_hyperparams(config.algo, config.hyperparams)
    _check_policy(config.algo, config.policy, config.policy_kwargs)
    _check_env_ids(config)
    _check_env_kwargs(config)
    _check_training_aids(config)


def _check_training_aids(config: TrainConfig) -> None:
    """The privileged critic or actor and the curriculum: PPO on the batched model backend; the curriculum's fields."""
    for name in ("privileged_critic", "privileged_actor", "curriculum"):
        batched = config.vec_env in ("auto", "batched") and config.env_kwargs["backend"] == "model"
        if getattr(config, name) and (config.algo != "ppo" or not batched):
            raise ValueError(
                f"{name}: expected algo 'ppo' on the batched model backend (vec_env auto or batched), got algo "
                f"{config.algo!r}, backend {config.env_kwargs['backend']!r}, vec_env {config.vec_env!r}"
            )
    for name in ("privileged_critic", "privileged_actor"):
        if getattr(config, name) and config.policy != "MlpPolicy":
            raise ValueError(f"{name}: expected policy 'MlpPolicy', got {config.policy!r}")
    if config.privileged_critic and config.privileged_actor:
        raise ValueError(
            "privileged_actor: expected privileged_critic false (a teacher's actor and critic both read the "
            "privileged columns already), got both true"
        )
    if config.curriculum:
        from edgefollow.agents.curriculum import CurriculumConfig

        CurriculumConfig.from_dict(config.curriculum, config.env_kwargs)


def _check_env_ids(config: TrainConfig) -> None:
    """``env_id`` and ``eval_env_id`` are registered EdgeFollow ids (a typo fails here, not in the env factory)."""
    from edgefollow.envs import ENV_IDS

    for name in ("env_id", "eval_env_id"):
        value = getattr(config, name)
        if value not in ENV_IDS:
            raise ValueError(f"{name}: expected one of {ENV_IDS}, got {value!r}.{suggest(str(value), ENV_IDS)}")


def _check_env_kwargs(config: TrainConfig) -> None:
    """The env arguments (and the evaluation's overrides) as the env itself checks them."""
    from edgefollow.agents.policies import config_of_env_kwargs

    for name, kwargs in (("env_kwargs", config.env_kwargs), ("eval_env_kwargs", config.eval_env_kwargs)):
        try:
            config_of_env_kwargs({**config.env_kwargs, **kwargs})
        except (TypeError, ValueError) as exc:
            raise ValueError(f"{name}: {exc}") from None


def _check_hyperparams(algo: str, hyperparams: dict[str, Any]) -> None:
    import stable_baselines3

    signature = inspect.signature(getattr(stable_baselines3, ALGORITHMS[algo]).__init__)
    allowed = [n for n in signature.parameters if n not in ("self", "_init_setup_model", *RESERVED_HYPERPARAMS)]
    for key, value in hyperparams.items():
        if key not in allowed:
            raise ValueError(
                f"hyperparams.{key}: not an argument of {ALGORITHMS[algo]} (or set by its own config key)."
                f"{suggest(str(key), allowed)}"
            )
        default = signature.parameters[key].default
        if isinstance(default, int) and not isinstance(default, bool) and _is_integral_float(value):
            hyperparams[key] = value = int(value)
        if _is_number(default) and not _is_number(value) and not _is_schedule(key, value):
            raise ValueError(f"hyperparams.{key}: expected a number, got {describe_value(value)}")


def _check_policy(algo: str, policy: str, kwargs: dict[str, Any]) -> None:
    """``policy`` is an SB3 policy name of ``algo``, ``policy_kwargs`` arguments of it (before SB3 sees them)."""
    import stable_baselines3

    aliases = getattr(stable_baselines3, ALGORITHMS[algo]).policy_aliases
    if policy not in aliases:
        raise ValueError(f"policy: expected one of {tuple(aliases)}, got {policy!r}.{suggest(str(policy), aliases)}")
    built = ("self", "observation_space", "action_space", "lr_schedule")
    allowed = [name for name in inspect.signature(aliases[policy].__init__).parameters if name not in built]
    for key in kwargs:
        if key not in allowed:
            raise ValueError(f"policy_kwargs.{key}: not an argument of {policy} ({algo}).{suggest(str(key), allowed)}")
    if "net_arch" in kwargs:
        _check_net_arch(algo, kwargs["net_arch"])
    activation = kwargs.get("activation_fn", ACTIVATION_NAMES[0])
    if activation not in ACTIVATION_NAMES:
        hint = suggest(str(activation), ACTIVATION_NAMES)
        raise ValueError(f"policy_kwargs.activation_fn: expected one of {ACTIVATION_NAMES}, got {activation!r}.{hint}")
    if "log_std_init" in kwargs and not _is_number(kwargs["log_std_init"]):
        raise ValueError(f"policy_kwargs.log_std_init: expected a number, got {describe_value(kwargs['log_std_init'])}")


def _check_net_arch(algo: str, net_arch: Any) -> None:
    """A list of layer widths (``[64, 64]``) or, per network, a mapping (PPO ``pi``/``vf``, SAC ``pi``/``qf``)."""
    heads = ("pi", "vf") if algo == "ppo" else ("pi", "qf")
    example = f"[64, 64] or {{{heads[0]}: [64, 64], {heads[1]}: [64, 64]}}"
    if isinstance(net_arch, dict):
        for key, widths in net_arch.items():
            if key not in heads:
                raise ValueError(f"policy_kwargs.net_arch: expected the keys {heads} ({algo}), got {key!r}")
            _check_net_arch(algo, widths)
        return
    if not isinstance(net_arch, list) or not all(_is_number(n) and n == int(n) and n >= 1 for n in net_arch):
        raise ValueError(f"policy_kwargs.net_arch: expected layer widths such as {example}, got {net_arch!r}")


def _is_schedule(key: str, value: Any) -> bool:
    if key not in SCHEDULABLE or not isinstance(value, str) or not value.startswith(LINEAR_SCHEDULE_PREFIX):
        return False
    try:
        float(value[len(LINEAR_SCHEDULE_PREFIX) :])
    except ValueError:
        return False
    return True


def _is_integral_float(value: Any) -> bool:
    return isinstance(value, float) and value.is_integer()


def _is_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def _type_names(types: tuple[type, ...]) -> str:
    return "a number" if types == _NUMBER else " or ".join(t.__name__ for t in types)


def describe_value(value: Any) -> str:
    """The value and its type, with the PyYAML float trap spelled out."""
    text = f"{type(value).__name__} {value!r}"
    if isinstance(value, str) and "e" in value.lower():
        try:
            number = float(value)
        except ValueError:
            return text
        return f"{text} (PyYAML reads 3e-4 and 2.0e6 as strings; write {_yaml_float(value)} for {number})"
    return text


def _yaml_float(text: str) -> str:
    """``"3e-4"`` -> ``"3.0e-4"``, ``"2e6"`` -> ``"2.0e+6"``: spellings PyYAML (YAML 1.1) reads as floats."""
    mantissa, sep, exponent = text.strip().lower().partition("e")
    if "." not in mantissa:
        mantissa += ".0"
    if sep and exponent[:1] not in "+-":
        exponent = "+" + exponent
    return f"{mantissa}{sep}{exponent}"


def _plain(value: Any) -> Any:
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_plain(v) for v in value]
    return value
