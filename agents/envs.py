"""Vector environments for training and evaluation, built from a :class:`TrainConfig`.

The model backend uses the NumPy-batched ``EdgeFollowSB3VecEnv`` (hundreds of thousands of steps
per second); other backends (PyBullet) use SB3's ``make_vec_env`` with subprocesses (``vec_env: subproc``,
a warning with the memory estimate if they outnumber the CPUs) or in this process (``dummy``). Order of
wrappers: raw env (with ``VecMonitor`` / ``Monitor``) -> the curriculum (training) -> the action-rate penalty ->
:class:`ResidualVecEnv` (residual agents) -> the privileged columns (critic or teacher) -> ``VecNormalize``.
"""

from __future__ import annotations

import functools
import logging
import os
import signal
import time
from typing import Any

import gymnasium as gym
from edgefollow.agents.config import EVAL_SEED_OFFSET, SUBPROC_MEMORY_MB, TrainConfig
from edgefollow.agents.policies import BATCHED_ONLY_KWARGS
from edgefollow.agents.wrappers import ActionRatePenalty, ResidualVecEnv
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import (
    DummyVecEnv,
    SubprocVecEnv,
    VecEnv,
    VecEnvWrapper,
    VecMonitor,
    VecNormalize,
)

import edgefollow  # noqa: F401  (registers the env ids)

LOG = logging.getLogger(__name__)
#: Seconds a worker process has to exit after "close" (then it is terminated; as long again, then killed).
CLOSE_TIMEOUT_S = 2.0
#: Training-only env arguments not carried over to evaluation on a fixed-speed paper task.
TRAINING_ONLY_KWARGS = (
    "tangential_speed_range",
    "tangential_speed_draw",
    "friction_range",
    "force_noise_std_range",
    "bias_force_range",
    "measurement_delay_range",
    "contour_options",
    *BATCHED_ONLY_KWARGS,
)


def single_env_kwargs(env_kwargs: dict[str, Any]) -> dict[str, Any]:
    """``env_kwargs`` without the batched-only keys (valid for ``gym.make`` and ``EnvConfig``)."""
    return {k: v for k, v in env_kwargs.items() if k not in BATCHED_ONLY_KWARGS}


def eval_env_kwargs(config: TrainConfig) -> dict[str, Any]:
    """The evaluation env's arguments: the training layout (N_p, h, ...) plus ``eval_env_kwargs``."""
    kwargs = {k: v for k, v in config.env_kwargs.items() if k not in TRAINING_ONLY_KWARGS}
    kwargs.update(config.eval_env_kwargs)
    return kwargs


def use_batched(config: TrainConfig, env_kwargs: dict[str, Any]) -> bool:
    """True for the batched (compiled) backend ("auto" picks it for backend "model")."""
    from edgefollow.envs.config import EnvConfig

    model_backend = env_kwargs.get("backend", EnvConfig.backend) == "model"
    if config.vec_env == "batched" and not model_backend:
        raise ValueError(f"vec_env: 'batched' runs the model backend only, got backend={env_kwargs['backend']!r}")
    return config.vec_env == "batched" or (config.vec_env == "auto" and model_backend)


def raw_vec_env(config: TrainConfig, env_id: str, env_kwargs: dict[str, Any], n_envs: int, seed: int) -> VecEnv:
    """The unwrapped vector env (physical-unit observations), seeded."""
    if use_batched(config, env_kwargs):
        from edgefollow.envs.vector import EdgeFollowSB3VecEnv

        return VecMonitor(EdgeFollowSB3VecEnv(n_envs, env_id, seed=seed, **env_kwargs))  # episode statistics
    kwargs = dict(single_env_kwargs(env_kwargs), disable_env_checker=True)
    subproc = config.vec_env == "subproc" and n_envs > 1
    if subproc:
        warn_of_subprocesses(n_envs)
    vec_cls = SubprocVecEnv if subproc else DummyVecEnv
    factory = functools.partial(make_worker_env if subproc else make_single_env, env_id)
    return make_vec_env(factory, n_envs=n_envs, seed=seed, env_kwargs=kwargs, vec_env_cls=vec_cls)


def warn_of_subprocesses(n_envs: int) -> None:
    """Log a warning with the memory estimate if ``n_envs`` worker processes are more than the CPUs."""
    cpus = os.cpu_count() or 1
    if n_envs > cpus:
        LOG.warning(
            "vec_env=subproc: %d env processes on %d CPUs (~%d MB each, ~%.1f GB in all); they share the CPUs, "
            "so more processes than CPUs add memory, not speed (n_envs=%d, or the model backend, fits better)",
            n_envs, cpus, SUBPROC_MEMORY_MB, n_envs * SUBPROC_MEMORY_MB / 1000, cpus,
        )  # fmt: skip


def make_single_env(env_id: str, **kwargs: Any) -> gym.Env:
    """``gym.make`` in a worker process.

    Module level, so it pickles; unpickling it imports this module, which registers the env ids.
    """
    return gym.make(env_id, **kwargs)


def make_worker_env(env_id: str, **kwargs: Any) -> gym.Env:
    """:func:`make_single_env` in a ``SubprocVecEnv`` worker that ignores SIGINT.

    A terminal's Ctrl-C reaches every process of the group; the trainer alone handles it (it saves a
    checkpoint and closes the workers with :func:`close_env`), so a worker must not die of it mid-reply.
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    return make_single_env(env_id, **kwargs)


def close_env(venv: VecEnv, timeout_s: float = CLOSE_TIMEOUT_S) -> None:
    """Close ``venv``; a ``SubprocVecEnv`` under it even after Ctrl-C stopped it mid-step.

    SB3's ``SubprocVecEnv.close`` waits for the reply of every worker while a step is pending, which
    never comes for a worker whose reply was already read before the interrupt (a hang), and raises
    ``BrokenPipeError`` for a worker that died. Here each worker is asked to close, given ``timeout_s``
    to exit, then terminated (and killed).
    """
    base = venv.unwrapped if isinstance(venv, VecEnvWrapper) else venv
    if not isinstance(base, SubprocVecEnv):
        venv.close()
        return
    if base.closed:
        return
    for remote in base.remotes:
        try:
            remote.send(("close", None))
        except OSError:  # BrokenPipeError: the worker is gone
            pass
    deadline = time.monotonic() + timeout_s
    for process in base.processes:
        process.join(max(deadline - time.monotonic(), 0.0))
        if process.is_alive():
            process.terminate()
            process.join(timeout_s)
        if process.is_alive():
            process.kill()
            process.join()
    for remote in base.remotes:
        remote.close()
    base.waiting, base.closed = False, True


def wrap(config: TrainConfig, venv: VecEnv, env_kwargs: dict[str, Any], training: bool) -> VecEnv:
    """Apply the curriculum and penalty (training only), the residual, the privileged columns and ``VecNormalize``.

    ``VecNormalize`` statistics are frozen unless ``training``.
    """
    if config.curriculum:  # inactive at evaluation: the same wrapper chain for VecNormalize syncing
        from edgefollow.agents.curriculum import CurriculumConfig, CurriculumVecEnv

        rule = CurriculumConfig.from_dict(config.curriculum, config.env_kwargs)
        venv = CurriculumVecEnv(venv, rule, config.seed, active=training)
    if config.action_rate_penalty > 0.0:  # weight 0 at evaluation: same wrapper chain for VecNormalize syncing
        venv = ActionRatePenalty(venv, config.action_rate_penalty if training else 0.0)
    if config.residual:
        from edgefollow.envs.config import EnvConfig

        env_config = EnvConfig.from_kwargs(single_env_kwargs(env_kwargs))
        venv = ResidualVecEnv(venv, config.base_controller, config.residual_scale, env_config)
    if config.privileged_critic or config.privileged_actor:
        from edgefollow.agents.privileged import PrivilegedObservation

        venv = PrivilegedObservation(venv)
    if config.normalize:
        venv = VecNormalize(
            venv,
            training=training,
            norm_obs=True,
            norm_reward=config.norm_reward and training,
            clip_obs=config.clip_obs,
            gamma=float(config.hyperparams.get("gamma", 0.99)),
        )
    return venv


def train_env(config: TrainConfig) -> VecEnv:
    """The wrapped training env."""
    raw = raw_vec_env(config, config.env_id, config.env_kwargs, config.n_envs, config.seed)
    return wrap(config, raw, config.env_kwargs, training=True)


def eval_env(config: TrainConfig) -> VecEnv:
    """The wrapped evaluation env (the held-out task; one env per evaluation episode on the model backend)."""
    kwargs = eval_env_kwargs(config)
    n_envs = config.n_eval_episodes if use_batched(config, kwargs) else 1
    raw = raw_vec_env(config, config.eval_env_id, kwargs, n_envs, config.seed + EVAL_SEED_OFFSET)
    return wrap(config, raw, kwargs, training=False)
