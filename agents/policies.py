"""Saved learned agents as benchmark policies (SB3's ``predict``), self-contained for inference.

A model directory (written by :func:`edgefollow.agents.train.train`) holds::

    model.zip          the SB3 algorithm (policy weights, optimizer state)
    vecnormalize.pkl   observation statistics (absent if the config had ``normalize: false``)
    config.yaml        the resolved :class:`~edgefollow.agents.config.TrainConfig`
    meta.json          package versions, git commit, date, timesteps, wall time
    summary.json       the final evaluation (optional)

:class:`LearnedController` normalizes raw observations with the saved statistics (frozen, never
updated), runs the network deterministically and, for residual agents, adds the base controller's
action exactly as the training wrapper (:class:`~edgefollow.agents.wrappers.ResidualVecEnv`) did.
"""

from __future__ import annotations

import copy
import pathlib
import pickle
import re
from collections.abc import Callable
from typing import Any

import numpy as np
import yaml
from edgefollow.agents.config import TrainConfig

MODEL_FILE = "model.zip"
VECNORMALIZE_FILE = "vecnormalize.pkl"
CONFIG_FILE = "config.yaml"
META_FILE = "meta.json"
SUMMARY_FILE = "summary.json"
#: A checkpoint's model file, ``<prefix>_<N>_steps.zip`` (SB3's CheckpointCallback names).
CHECKPOINT_RE = re.compile(r"^(?P<prefix>.+)_(?P<steps>\d+)_steps\.zip$")
#: Env defaults of the observation layout (used when a config does not set them).
DEFAULT_PREVIEW_STEPS = 5
DEFAULT_HISTORY = 4
#: Env arguments understood only by the batched backend (not ``EnvConfig`` fields).
BATCHED_ONLY_KWARGS = ("random_pool_size",)


def make_base_controller(name: str, env_config: Any) -> Any:
    """The classical controller under a residual agent (imported lazily from ``edgefollow.baselines``).

    Args:
        name: A controller name of the baselines registry ("standard").
        env_config: The :class:`~edgefollow.envs.config.EnvConfig` (or env) the controller reads.
    """
    if name == "standard":
        from edgefollow.baselines.policies import StandardController

        return StandardController(env_config)
    from edgefollow.baselines.registry import make_controller

    return make_controller(name, env_config)


def residual_action(base: np.ndarray, learned: np.ndarray, scale: float) -> np.ndarray:
    """The applied action clip(a_base + scale * a_learned, -1, 1) (dimensionless, a = v_n / max_normal_speed)."""
    return np.clip(np.asarray(base) + scale * np.asarray(learned), -1.0, 1.0).astype(np.float32)


def observation_layout(config: TrainConfig) -> tuple[int, int]:
    """(preview_steps, history) the agent was trained with."""
    kwargs = config.env_kwargs
    return int(kwargs.get("preview_steps", DEFAULT_PREVIEW_STEPS)), int(kwargs.get("history", DEFAULT_HISTORY))


def inference_env_config(config: TrainConfig) -> Any:
    """The training env's :class:`EnvConfig` (its static parameters; for the base controller)."""
    return config_of_env_kwargs(config.env_kwargs)


def config_of_env_kwargs(env_kwargs: dict[str, Any]) -> Any:
    """:class:`EnvConfig` of a training config's env arguments (without the batched-only ones)."""
    from edgefollow.envs.config import EnvConfig

    return EnvConfig.from_kwargs({k: v for k, v in env_kwargs.items() if k not in BATCHED_ONLY_KWARGS})


def normalizer_file(model_zip: pathlib.Path) -> pathlib.Path:
    """The observation statistics saved with a model file (beside it).

    ``<prefix>_vecnormalize_<N>_steps.pkl`` for a checkpoint ``<prefix>_<N>_steps.zip`` (SB3's
    CheckpointCallback names), else ``vecnormalize.pkl``.
    """
    match = CHECKPOINT_RE.match(model_zip.name)
    if match is None:
        return model_zip.parent / VECNORMALIZE_FILE
    return model_zip.parent / f"{match['prefix']}_vecnormalize_{match['steps']}_steps.pkl"


def load_normalizer(path: pathlib.Path) -> Any:
    """The pickled ``VecNormalize`` (statistics only; its venv is not pickled), frozen."""
    with path.open("rb") as handle:
        normalizer = pickle.load(handle)
    normalizer.training = False
    normalizer.norm_reward = False
    return normalizer


def frozen_normalization(normalizer: Any, columns: int | None = None) -> Callable[[np.ndarray], np.ndarray]:
    """``normalizer.normalize_obs`` (SB3's ``VecNormalize``, frozen) for an array of observations, bit for bit.

    SB3's own copies the observation (``deepcopy``) and recomputes the scale at every call, a large part
    of a batched agent's action (docs/performance.md#design-measurements-behind-the-code); here
    ``sqrt(var + epsilon)`` is computed once (the same operation, so the same bits) and the observation is
    not modified, so needs no copy. ``columns``: normalize only the first ``columns`` entries of the
    statistics (an agent with a privileged critic: its actor's observation, agents/privileged.py).
    """
    if normalizer is None:
        return lambda obs: obs
    if not normalizer.norm_obs:
        return lambda obs: copy.deepcopy(obs)
    rms = normalizer.obs_rms
    if isinstance(rms, dict):  # dict observations: SB3's own
        return normalizer.normalize_obs
    mean, scale, bound = rms.mean, np.sqrt(rms.var + normalizer.epsilon), normalizer.clip_obs
    if columns is not None:
        mean, scale = mean[:columns], scale[:columns]

    def normalize(obs: np.ndarray) -> np.ndarray:
        return np.clip((obs - mean) / scale, -bound, bound).astype(np.float32)

    return normalize


#: Networks loaded in this process, by their files (path, size, modification time), when sharing is on.
_SHARED: dict[tuple, tuple[Any, Any]] = {}
_SHARING = False


def share_loaded_models(enabled: bool = True) -> None:
    """Reuse an agent's loaded network and statistics for every later :class:`LearnedController` of it.

    The evaluation's workers turn this on (``evaluation/runner.py``): a job loads its agent, and a robustness
    or test-split run has thousands of jobs of the same few agents, where loading an agent (``algo.load``)
    costs more than its episodes. Inference is deterministic and stateless, so sharing changes no action; a caller
    that modifies ``controller.model`` must not turn it on. Off clears the cache.
    """
    global _SHARING
    _SHARING = enabled
    if not enabled:
        _SHARED.clear()


#: Parsed run configs by their file (path, size, modification time): a TrainConfig is frozen, and an
#: evaluation builds thousands of controllers of the same few agents (a YAML parse each would add up).
_CONFIGS: dict[tuple, TrainConfig] = {}


def _train_config(path: pathlib.Path) -> TrainConfig:
    """The run's ``config.yaml`` as a :class:`TrainConfig` (parsed once per file version)."""
    key = _files_key(path)
    if key not in _CONFIGS:
        _CONFIGS[key] = TrainConfig.from_dict(yaml.safe_load(path.read_text()), CONFIG_FILE)
    return _CONFIGS[key]


def _files_key(*paths: pathlib.Path) -> tuple:
    stats = [(str(p.resolve()), *((p.stat().st_size, p.stat().st_mtime_ns) if p.is_file() else ())) for p in paths]
    return tuple(stats)


class LearnedController:
    """A trained agent from ``model_dir`` with SB3's ``predict`` (single or batched observations).

    Attributes:
        config: The resolved training config.
        model: The SB3 algorithm (on CPU).
        normalizer: The frozen ``VecNormalize`` statistics, or None.
        base: The base controller of a residual agent, or None.
        preview_steps: N_p of the observations the agent expects.
        history: h of the observations the agent expects.
        preview_model: The preview window it was trained on ("geometry" or "path", docs/design.md §2).
        training_budget: "<timesteps> env steps" (read by the evaluation's leaderboard).
    """

    #: A teacher (``privileged_actor``) is refused; :class:`~edgefollow.agents.teacher.TeacherController` accepts it.
    reads_privileged_columns = False

    def __init__(
        self, model_dir: str | pathlib.Path, env_config: Any = None, model_file: str | pathlib.Path | None = None
    ) -> None:
        """Load the agent.

        Args:
            model_dir: A directory with config.yaml, model.zip and (if the config normalizes) vecnormalize.pkl.
            env_config: The env (or ``EnvConfig``) the base controller of a residual agent reads;
                default: the training env's configuration.
            model_file: Another model of the run instead of model.zip: a checkpoint
                ``checkpoints/<prefix>_<N>_steps.zip``, normalized with its own
                ``<prefix>_vecnormalize_<N>_steps.pkl``.

        Raises:
            FileNotFoundError: config.yaml or the model is missing, or the config normalizes observations
                and the model's statistics are missing (never a silent unnormalized agent).
        """
        import stable_baselines3

        self.model_dir = directory = pathlib.Path(model_dir)
        model_path = pathlib.Path(model_file) if model_file is not None else directory / MODEL_FILE
        for path in (directory / CONFIG_FILE, model_path):
            if not path.is_file():
                raise FileNotFoundError(f"model_dir: expected {path} (a run folder written by edgefollow train)")
        self.config = _train_config(directory / CONFIG_FILE)
        if self.config.privileged_actor and not self.reads_privileged_columns:
            raise ValueError(
                f"model_dir {str(directory)!r}: expected a benchmark agent, got a teacher (privileged_actor: true): "
                "its actor reads the episode's true physics, which no benchmark controller has, so it is not "
                "deployable. Distill a student from it (edgefollow distill --teacher DIR --out STUDENT) and "
                "evaluate the student; agents/teacher.py runs a teacher on known physics"
            )
        algo = getattr(stable_baselines3, self.config.algo_class_name)
        stats = normalizer_file(model_path)
        if self.config.normalize and not stats.is_file():
            raise FileNotFoundError(
                f"model {str(model_path)!r}: expected its observation statistics {str(stats)!r} (the run's config "
                "has normalize: true, and the network is meaningless on raw observations); copy that file back"
            )
        key = _files_key(model_path, stats)
        if key in _SHARED:  # an evaluation worker's earlier job of the same agent (share_loaded_models)
            self.model, self.normalizer = _SHARED[key]
        else:
            self.model = algo.load(str(model_path), device="cpu")
            self.normalizer = load_normalizer(stats) if self.config.normalize else None
            if _SHARING:
                _SHARED[key] = (self.model, self.normalizer)
        self.preview_steps, self.history = observation_layout(self.config)
        self.preview_model: str = inference_env_config(self.config).preview_model  # the window it was trained on
        self.size = 2 + self.preview_steps + 2 * self.history
        # A privileged critic's extra columns (agents/privileged.py) are never read: the actor sees these only.
        self._normalize = frozen_normalization(self.normalizer, self.size if self.config.privileged_critic else None)
        from edgefollow.agents.privileged import PRIVILEGED_FEATURES  # torch: not imported by the CLI's parsing

        self._padding = len(PRIVILEGED_FEATURES) if self.config.privileged_critic else 0
        self.training_budget = f"{int(self.model.num_timesteps)} env steps"
        from edgefollow.agents.inference import numpy_actor

        self._forward = numpy_actor(self.model)  # None: SB3's predict for every action
        self.base = None
        if self.config.residual:
            base_env = env_config or inference_env_config(self.config)
            self.base = make_base_controller(self.config.base_controller, base_env)

    def predict(
        self,
        observation: np.ndarray,
        state: tuple[np.ndarray, ...] | None = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, tuple[np.ndarray, ...] | None]:
        """Actions in [-1, 1] for (obs_dim,) -> (1,) or (n_envs, obs_dim) -> (n_envs, 1).

        Args:
            observation: Raw (unnormalized) observation(s) in the env's physical units.
            state: Returned unchanged (the networks are not recurrent).
            episode_start: (n_envs,) bools; resets the base controller's filters of a residual agent.
            deterministic: Use the mean action (default) or sample.
        """
        obs = np.asarray(observation, dtype=np.float32)
        single = obs.ndim == 1
        batch = obs[None, :] if single else obs
        if batch.ndim != 2 or batch.shape[1] != self.size:
            raise ValueError(
                f"observation: expected shape ({self.size},) or (n_envs, {self.size}) (the agent was trained "
                f"with preview_steps={self.preview_steps}, history={self.history}), got {obs.shape}"
            )
        actions = self.learned_actions(batch, deterministic)
        if self.base is not None:
            base, _ = self.base.predict(batch, episode_start=episode_start)
            actions = residual_action(np.reshape(base, actions.shape), actions, self.config.residual_scale)
        return (actions[0] if single else actions), state

    def learned_actions(self, batch: np.ndarray, deterministic: bool = True) -> np.ndarray:
        """The network's actions in [-1, 1] (n, 1) for raw observations (n, obs_dim), before any base controller."""
        normalized = self._normalize(batch)
        if deterministic and self._forward is not None:  # the actor in NumPy (agents/inference.py)
            actions = self._forward(normalized)
        else:  # SB3's predict: the privileged columns (which the actor does not read) as zeros
            padded = np.pad(normalized, ((0, 0), (0, self._padding))) if self._padding else normalized
            actions, _ = self.model.predict(padded, deterministic=deterministic)
        return np.clip(np.asarray(actions, dtype=np.float32).reshape(len(batch), -1), -1.0, 1.0)

    @property
    def acts_on_batches(self) -> bool:
        """Batched evaluation needs the NumPy actor (and a base controller, if any, that acts on batches)."""
        return self._forward is not None and (self.base is None or bool(getattr(self.base, "acts_on_batches", False)))

    @property
    def stateless(self) -> bool:
        """Without a base controller the action is the network's of each row's observation alone."""
        return self.base is None

    def batch_identity(self) -> bytes:
        """Equal for controllers of the same saved agent (and equal base controllers)."""
        base = b"" if self.base is None else self.base.batch_identity()
        return pickle.dumps(("learned", str(self.model_dir.resolve()), base))

    def reset(self) -> None:
        """Forget the base controller's state (residual agents); the next ``predict`` starts fresh."""
        if self.base is not None:
            self.base.reset()
