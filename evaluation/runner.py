"""Episode jobs: picklable specs that a worker turns into an env, a controller and metrics.

A job is one (controller, task, backend, preview length and model, tangential speed) configuration run on a
tuple of seeds. The worker builds one env and one controller per job and runs the seeds in order,
each from ``env.reset(seed=seed)`` with ``episode_start=True`` on its first ``predict``; the result
depends only on the job, so it is the same on any worker, process or Ray node.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np
from edgefollow.envs import ENV_ID_OF_TASK
from edgefollow.envs.edge_env import END_MARGIN_M, START_OFFSET_M
from edgefollow.evaluation.controllers import Policy, load_controller, training_budget
from edgefollow.evaluation.metrics import EpisodeMetrics, episode_metrics
from edgefollow.evaluation.protocol import checked_actions

import edgefollow  # noqa: F401  (registers the env ids)


@dataclass(frozen=True, order=True)
class Setting:
    """One configuration without its speed: what a leaderboard row (or a search) is about.

    Attributes:
        controller: Controller spec (see :mod:`edgefollow.evaluation.controllers`).
        task: Task name.
        backend: Env backend.
        preview_steps: N_p of env and controller.
        env_options: Extra env kwargs as sorted (name, value) pairs (hashable).
        preview_model: The env's preview window, "geometry" (default) or "path" (docs/design.md §2).
    """

    controller: str
    task: str
    backend: str
    preview_steps: int
    env_options: tuple[tuple[str, Any], ...] = ()
    preview_model: str = "geometry"


@dataclass(frozen=True, order=True)
class EpisodeJob:
    """A setting at one tangential speed (m/s) on some seeds; ``keep_trace`` keeps force-error traces."""

    setting: Setting
    tangential_speed: float
    seeds: tuple[int, ...]
    keep_trace: bool = False


@dataclass(frozen=True)
class JobResult:
    """Per-seed metrics of a job and the controller's training budget ("" if classical)."""

    job: EpisodeJob
    episodes: tuple[EpisodeMetrics, ...]
    training_budget: str = ""


def env_of_task(task: str) -> tuple[str, dict[str, Any]]:
    """(env id, extra env kwargs) of an evaluation task: a catalogue task, or "test:<name>" of the test split."""
    kind, _, name = task.partition(":")
    return ENV_ID_OF_TASK[kind], ({"contour_options": {"name": name}} if name else {})


def make_env(setting: Setting, tangential_speed: float) -> gym.Env:
    """The env of ``setting`` at ``tangential_speed`` (m/s)."""
    env_id, extra = env_of_task(setting.task)
    return gym.make(
        env_id,
        **extra,
        backend=setting.backend,
        tangential_speed=tangential_speed,
        preview_steps=setting.preview_steps,
        preview_model=setting.preview_model,
        disable_env_checker=True,
        **dict(setting.env_options),
    )


def run_job(job: EpisodeJob) -> JobResult:
    """Run every seed of ``job`` (the worker entry point; module-level so that it pickles).

    In a local worker process a learned agent's network is loaded once and shared by its later jobs
    (:func:`edgefollow.agents.policies.share_loaded_models`); run in the caller's process, nothing is shared.
    """
    _share_models()
    env = make_env(job.setting, job.tangential_speed)
    try:
        policy = load_controller(job.setting.controller, env)
        name = job.setting.controller
        episodes = tuple(run_episode(env, policy, seed, job.keep_trace, name) for seed in job.seeds)
        return JobResult(job, episodes, training_budget(policy))
    finally:
        env.close()


def _share_models() -> None:
    """Turn on model sharing in a local worker process only (never in the caller's own process)."""
    import multiprocessing

    if multiprocessing.parent_process() is None:  # in-process execution: leave the caller's state alone
        return
    from edgefollow.agents.policies import share_loaded_models

    share_loaded_models(True)


def run_episode(
    env: gym.Env, policy: Policy, seed: int, keep_trace: bool = False, name: str = "controller"
) -> EpisodeMetrics:
    """Roll out one deterministic episode from ``reset(seed=seed)`` and measure it.

    ``name`` (the controller's spec) is named if the controller breaks the protocol (:mod:`protocol`).
    """
    observation, _ = env.reset(seed=seed)
    state: Any = None
    start = True
    errors: list[float] = []
    commands: list[float] = []
    info: dict[str, Any] = {}
    terminated = truncated = False
    while not (terminated or truncated):
        returned = policy.predict(observation, state=state, episode_start=np.array([start]), deterministic=True)
        action, state = checked_actions(name, returned, None), returned[1]
        start = False
        observation, _, terminated, truncated, info = env.step(action)
        errors.append(float(info["force_error"]))
        commands.append(float(info["normal_velocity_command"]))
    return episode_metrics(errors, commands, info["termination_reason"], completion(env, info), keep_trace)


def completion(env: gym.Env, info: dict[str, Any]) -> float:
    """Fraction of the followable arc length (start offset to end margin) covered."""
    length = env.unwrapped.contour.length  # type: ignore[attr-defined]
    span = length - END_MARGIN_M - START_OFFSET_M
    return (float(info["arc_length"]) - START_OFFSET_M) / span
