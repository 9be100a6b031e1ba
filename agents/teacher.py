"""A teacher (``privileged_actor: true``) run on known physics: its training summary and its measurement.

A teacher's actor reads the env's observation *and* the episode's true physics (:data:`PRIVILEGED_FEATURES`,
agents/privileged.py), so it is no benchmark agent: :class:`~edgefollow.agents.policies.LearnedController`
refuses it, and only a student distilled from it (agents/distill.py) goes on the leaderboard. On a task
whose physics is fixed (the paper's tasks: no ``*_range`` argument), the episode's physics is the env
config's, and :class:`TeacherController` appends it to every observation, which is how a teacher is
measured against its student (:func:`teacher_speed_table`).
"""

from __future__ import annotations

import pathlib
import pickle
from typing import Any

import gymnasium as gym
import numpy as np
from edgefollow.agents.config import load_config
from edgefollow.agents.envs import eval_env_kwargs, single_env_kwargs
from edgefollow.agents.policies import CONFIG_FILE, LearnedController, frozen_normalization
from edgefollow.agents.privileged import privileged_features
from edgefollow.agents.rollouts import MM_PER_M, evaluate

#: Env arguments that make a physics axis vary per episode (the teacher then cannot be told it).
RANGE_ARGUMENTS = (
    "tangential_speed_range",
    "stiffness_range",
    "friction_range",
    "force_noise_std_range",
    "bias_force_range",
    "measurement_delay_range",
)


def known_physics(env_config: Any) -> np.ndarray:
    """(1, 6) privileged features of an env whose physics is fixed (an ``EnvConfig`` without ``*_range``)."""
    from edgefollow.envs.config import EpisodeDraw

    drawn = [name for name in RANGE_ARGUMENTS if getattr(env_config, name, None) is not None]
    if drawn:
        raise ValueError(
            f"env_config: expected fixed physics (a teacher is told the episode's physics), got the per-episode "
            f"draws {drawn}; run a teacher on the batched training env (agents/distill.py) instead"
        )
    c = env_config
    draw = EpisodeDraw(c.tangential_speed, c.stiffness, c.friction, c.force_noise_std, c.bias_force,
                       c.measurement_delay)  # fmt: skip
    return privileged_features(draw)


class TeacherController(LearnedController):
    """A teacher on an env of fixed physics: the env's observation plus that physics, through the teacher's statistics.

    Args:
        model_dir: A run folder of ``privileged_actor: true``.
        env_config: The :class:`~edgefollow.envs.config.EnvConfig` of the env it acts in (its physics and,
            for a residual teacher, what the base controller reads).
    """

    reads_privileged_columns = True

    def __init__(self, model_dir: str | pathlib.Path, env_config: Any) -> None:
        super().__init__(model_dir, env_config)
        if not self.config.privileged_actor:
            raise ValueError(
                f"model_dir {str(model_dir)!r}: expected a teacher (privileged_actor: true), got an agent without "
                "privileged inputs; load it with LearnedController"
            )
        self.privileged = known_physics(env_config)
        self._normalize = frozen_normalization(self.normalizer)  # every column: the teacher's actor reads them all

    def learned_actions(self, batch: np.ndarray, deterministic: bool = True) -> np.ndarray:
        """The teacher's actions for raw observations (n, obs_dim), with the known physics appended."""
        known = np.broadcast_to(self.privileged, (len(batch), self.privileged.shape[1]))
        return super().learned_actions(np.concatenate([batch, known], axis=1), deterministic)

    def batch_identity(self) -> bytes:
        """Equal for the same teacher told the same physics."""
        return pickle.dumps((super().batch_identity(), self.privileged.tobytes()))


def fixed_physics(kwargs: dict[str, Any]) -> dict[str, Any]:
    """Single-env arguments ``kwargs`` on the model backend without any per-episode draw (nominal physics)."""
    return {**kwargs, **{name: None for name in RANGE_ARGUMENTS}, "backend": "model"}


def task_kwargs(config: Any, tangential_speed: float) -> dict[str, Any]:
    """Single-env arguments of a paper task at ``tangential_speed`` (m/s) in the teacher's observation layout."""
    return {**fixed_physics(single_env_kwargs(eval_env_kwargs(config))), "tangential_speed": tangential_speed}


def teacher_speed_table(
    teacher_dir: str | pathlib.Path,
    env_ids: tuple[str, ...],
    speeds_m_s: tuple[float, ...],
    episodes: int = 3,
    seed: int = 0,
) -> dict[str, dict[str, dict[str, float]]]:
    """Success rate and rms force error (N) of a teacher per task and speed, ``{env_id: {"<mm/s>": {...}}}``.

    Model backend; the physics of each task is its nominal one, which the teacher is told.
    """
    config = load_config(pathlib.Path(teacher_dir) / CONFIG_FILE)
    table: dict[str, dict[str, dict[str, float]]] = {}
    for env_id in env_ids:
        table[env_id] = {}
        for speed in speeds_m_s:
            kwargs = task_kwargs(config, speed)
            env = gym.make(env_id, disable_env_checker=True, **kwargs)
            controller = TeacherController(teacher_dir, env.unwrapped.config)  # type: ignore[attr-defined]
            env.close()
            result = evaluate(controller, env_id, kwargs, episodes, seed)
            table[env_id][f"{speed * MM_PER_M:g}"] = {
                "success_rate": result.success_rate,
                "rms_force_error_n": round(result.rms_force_error, 4),
            }
    return table
