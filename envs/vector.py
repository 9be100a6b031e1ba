"""Vector environments over the batched model backend: a Gymnasium ``VectorEnv`` and an SB3 ``VecEnv``.

``gym.make_vec("EdgeFollow/Curved-v0", num_envs=1024, backend="model")`` returns
:class:`EdgeFollowVectorEnv` through the ids' ``vector_entry_point``.

Backends: the vector envs run the batched *model* backend only (``backend="pybullet"`` is an error that
points to ``vectorization_mode="sync"`` or ``"async"``), whereas ``gym.make(id)`` defaults to
``backend="pybullet"``. So that ``gym.make_vec(id, n)`` does not silently simulate another system than
``gym.make(id)``, ``gym.make_vec`` without a ``backend`` argument warns (``UserWarning``, once per call site)
and runs the model backend; ``backend="model"`` chooses it silently. The classes constructed directly
(:class:`EdgeFollowVectorEnv`, :class:`EdgeFollowSB3VecEnv`) default to the model backend without a warning.

Both adapters auto-reset a
finished environment in the same step (Gymnasium's ``AutoresetMode.SAME_STEP``): the returned
observation is the first of the new episode and the last one is in ``info["final_obs"]`` (Gymnasium)
or ``infos[i]["terminal_observation"]`` (stable-baselines3).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np
from edgefollow.envs.batched import BatchedEdgeModel
from edgefollow.envs.config import EnvConfig, EpisodeDraw, check_no_reset_options
from edgefollow.envs.tasks import TASK_NAMES
from gymnasium import spaces
from gymnasium.vector import VectorEnv
from gymnasium.vector.utils import batch_space
from gymnasium.vector.vector_env import AutoresetMode
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvStepReturn

from edgefollow.validation import suggest


def _make_model(num_envs: int, task: str, contour: Any, kwargs: dict[str, Any]) -> BatchedEdgeModel:
    if task not in TASK_NAMES:
        raise ValueError(f"task: expected one of {TASK_NAMES}, got {task!r}.{suggest(str(task), TASK_NAMES)}")
    pool = kwargs.pop("random_pool_size", None)
    threads = kwargs.pop("num_threads", None)
    kwargs.setdefault("backend", "model")
    return BatchedEdgeModel(num_envs, task, EnvConfig.from_kwargs(kwargs), contour, pool, num_threads=threads)


def _spaces(model: BatchedEdgeModel) -> tuple[spaces.Box, spaces.Box]:
    cfg = model.config
    obs = model.layout.space(cfg.preview_gain, cfg.max_speed, cfg.period, cfg.max_normal_speed)
    return obs, spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)


class EdgeFollowVectorEnv(VectorEnv):
    """Gymnasium ``VectorEnv`` of ``num_envs`` edge-following loops (batched model backend).

    Accepts the single env's arguments (``task``, ``contour``, every ``EnvConfig`` field) plus
    ``random_pool_size`` (Random task only: contours from a seeded pool of that size instead of each env's
    generator; fast resets for training, but then not the single env's episodes) and ``num_threads``
    (the kernels' threads; default all).

    Seeding is Gymnasium's: ``reset(seed=s)`` gives env i the episode of the single env's
    ``reset(seed=s + i)``, ``reset(seed=[s_0, ..., s_{n-1}])`` gives env i seed s_i, and the auto-reset
    continues each env's own generator (:mod:`edgefollow.envs.batched`).
    """

    metadata = {"autoreset_mode": AutoresetMode.SAME_STEP, "render_modes": []}

    def __init__(
        self,
        num_envs: int = 1,
        task: str = "straight",
        contour: Any = None,
        render_mode: str | None = None,
        **kwargs: Any,
    ) -> None:
        if render_mode is not None:
            raise ValueError(f"render_mode: the batched model backend does not render, got {render_mode!r}")
        self.model = _make_model(num_envs, task, contour, kwargs)
        self.num_envs = num_envs
        self.single_observation_space, self.single_action_space = _spaces(self.model)
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)

    def reset(
        self, *, seed: int | list[int] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict]:
        """Reset every environment; ``seed``: None, s (env i gets s + i) or one seed per env."""
        check_no_reset_options(options)
        self.model.reset(slice(None), seed=seed)
        obs, _ = self.model.observe()
        return obs, {}

    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict]:
        """Step all environments; finished ones are reset in the same step."""
        obs, reward, terminated, truncated, info = self.model.step(actions)
        done = np.flatnonzero(terminated | truncated)
        if len(done):
            final = np.empty(self.num_envs, dtype=object)
            for i in done:
                final[i] = obs[i].copy()
            info["final_obs"], info["_final_obs"] = final, terminated | truncated
            self.model.reset(done)
            obs[done] = self.model.observe(done)[0]
        return obs, reward, terminated, truncated, info


#: The training adapter's Random pool (drawing a Random contour is too slow for every training reset).
SB3_RANDOM_POOL_SIZE = 512


class EdgeFollowSB3VecEnv(VecEnv):
    """stable-baselines3 ``VecEnv`` over the batched model backend (``infos`` is a list of dicts).

    The training adapter: env i of ``seed`` s is seeded s + i, but the Random task draws its contours from
    a seeded pool of ``random_pool_size`` (default :data:`SB3_RANDOM_POOL_SIZE`; None: each env's own
    contour, the single env's episodes, at the cost of a contour draw per reset).
    """

    def __init__(
        self,
        num_envs: int,
        env_id_or_task: str = "straight",
        contour: Any = None,
        seed: int | None = None,
        **kwargs: Any,
    ) -> None:
        task = _task_of(env_id_or_task)
        kwargs.setdefault("random_pool_size", SB3_RANDOM_POOL_SIZE)
        self.model = _make_model(num_envs, task, contour, kwargs)
        obs_space, act_space = _spaces(self.model)
        super().__init__(num_envs, obs_space, act_space)
        self._seed, self._actions = seed, np.zeros((num_envs, 1))
        #: Called with the rows about to reset, before they draw their episodes (a curriculum sets their configs).
        self.before_reset: Callable[[np.ndarray], None] | None = None

    def reset(self) -> np.ndarray:
        """Reset every environment (with the seed given to ``seed()``, once)."""
        if self.before_reset is not None:
            self.before_reset(np.arange(self.num_envs))
        self.model.reset(slice(None), seed=self._seed)
        self._seed = None
        return self.model.observe()[0]

    def step_async(self, actions: np.ndarray) -> None:
        """Store the actions."""
        self._actions = actions

    def step_wait(self) -> VecEnvStepReturn:
        """Step, auto-reset finished environments, return SB3's tuple."""
        obs, reward, terminated, truncated, info = self.model.step(self._actions)
        done = terminated | truncated
        infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        draws = self.model.draws if done.any() else None
        for i in np.flatnonzero(done):
            infos[i] = {
                "terminal_observation": obs[i].copy(),
                "TimeLimit.truncated": bool(truncated[i]),
                "is_success": bool(info["is_success"][i]),
                "termination_reason": info["termination_reason"][i],
                "episode_draw": EpisodeDraw(*(values[i].item() for values in draws)),  # type: ignore[union-attr]
            }
        if done.any():
            rows = np.flatnonzero(done)
            if self.before_reset is not None:
                self.before_reset(rows)
            self.model.reset(rows)
            obs[rows] = self.model.observe(rows)[0]
        return obs, reward.astype(np.float32), done, infos

    def seed(self, seed: int | None = None) -> list[int | None]:
        """Seed the next reset: env i gets ``seed + i`` (SB3's and Gymnasium's convention)."""
        self._seed = seed
        return [None if seed is None else seed + i for i in range(self.num_envs)]

    def close(self) -> None:
        """Nothing to release."""

    def get_attr(self, attr_name: str, indices: Any = None) -> list[Any]:
        """Attributes of the shared configuration (the same for every env)."""
        value = getattr(self.model.config, attr_name, None) if attr_name != "render_mode" else None
        return [value] * len(list(self._get_indices(indices)))

    def set_attr(self, attr_name: str, value: Any, indices: Any = None) -> None:
        """Not supported: the configuration is shared and frozen."""
        raise AttributeError(f"set_attr: the batched backend's configuration is frozen (tried {attr_name!r})")

    def env_method(self, method_name: str, *method_args: Any, indices: Any = None, **method_kwargs: Any) -> list[Any]:
        """Not supported on the batched backend."""
        raise AttributeError(f"env_method: the batched backend has no per-env method {method_name!r}")

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper], indices: Any = None) -> list[bool]:
        """No env is wrapped."""
        return [False] * len(list(self._get_indices(indices)))


def _task_of(env_id_or_task: str) -> str:
    from edgefollow.envs import TASK_IDS

    name = env_id_or_task.split(":")[-1]
    return TASK_IDS.get(name, name)
