"""The environment catalogue: registered ids, contours, loop model and backends.

``ENV_IDS`` is the tuple of registered ids that tests and the leaderboard iterate over.

``EdgeFollow/Test-v0`` (task ``"test"``) is the public test split (:mod:`edgefollow.envs.test_split`,
``TEST_SPLIT_NAMES``, version ``TEST_SPLIT_VERSION``): ``contour_options={"name": ...}`` fixes one contour;
without a name ``reset(seed=s)`` runs contour ``s % N``. Its ``gym.make_vec`` (batched) runs one named contour.

Each id fixes its task: ``gym.make("EdgeFollow/Straight-v0", task="curved")`` is a ``ValueError`` that names
the id for that task (``EdgeFollow/Curved-v0``) rather than silently running another contour.

``gym.make(id)`` defaults to ``backend="pybullet"`` (the PUMA 560, as :class:`~edgefollow.envs.config.EnvConfig`);
``gym.make_vec(id, n)`` goes through the ids' ``vector_entry_point`` to the batched *model* backend
(compiled with numba, thousands of envs per core), which cannot run PyBullet. Without an explicit ``backend`` it
warns once (``UserWarning``) naming both; pass ``backend="model"`` to choose it, or
``gym.make_vec(id, n, vectorization_mode="async", backend="pybullet")`` for PyBullet envs.

``spec.max_episode_steps`` is None on purpose: the env truncates itself after twice the nominal traversal
time plus 2 s, ``ceil((2 L / v_d + 2 s) / T)`` periods, which depends on the contour's length L (a new one
every Random reset, or the user's ``contour``) and the tangential speed v_d drawn per episode. No single
number fits every episode, and a registered one would do harm: ``gym.make`` would wrap the env in a
``TimeLimit`` that truncates long episodes early, and ``gym.make_vec`` forwards it to the batched env as a
fixed ``max_episode_steps``. The limit of the current episode is ``env.unwrapped.max_steps`` (after
``reset``); ``max_episode_steps=N`` fixes it (through ``gym.make`` as Gymnasium's ``TimeLimit``).
"""

from __future__ import annotations

import warnings
from typing import Any

import gymnasium as gym
from edgefollow.envs.contours import Contour
from edgefollow.envs.observation import ObservationLayout, split_observation
from edgefollow.envs.tasks import (
    ALL_TASK_NAMES,
    TASK_NAMES,
    make_contour,
    polyline_contour,
    random_contour,
    suggest,
)
from edgefollow.envs.test_split import TEST_SPLIT, TEST_SPLIT_NAMES, TEST_SPLIT_VERSION, TEST_TASK, split_contour

#: Registered id -> task name.
TASK_IDS = {
    "EdgeFollow/Straight-v0": "straight",
    "EdgeFollow/Step-v0": "step",
    "EdgeFollow/Curved-v0": "curved",
    "EdgeFollow/Random-v0": "random",
    "EdgeFollow/Test-v0": "test",
}
ENV_IDS = tuple(TASK_IDS)
#: Task name -> registered id.
ENV_ID_OF_TASK = {task: env_id for env_id, task in TASK_IDS.items()}
#: The paper's three tasks (Yong §5), in the paper's order.
PAPER_TASKS = ("straight", "step", "curved")
#: The id of the public test split (contours outside Random's support; envs/test_split.py).
TEST_ENV_ID = ENV_ID_OF_TASK[TEST_TASK]


class TaskEntryPoint:
    """The entry point of one registered id: its env (or vector env) with the id's task, and no other.

    Gymnasium merges the id's ``kwargs={"task": ...}`` with the caller's, so the env alone cannot tell a
    ``task=`` that conflicts with the id; this creator can.

    Args:
        env_id: the registered id.
        vector: the ``vector_entry_point`` (batched model backend) instead of the single env.
    """

    def __init__(self, env_id: str, vector: bool = False) -> None:
        self.env_id, self.task, self.vector = env_id, TASK_IDS[env_id], vector

    @property
    def target(self) -> Any:
        """The class this creator builds (imported on first use)."""
        if self.vector:
            from edgefollow.envs.vector import EdgeFollowVectorEnv

            return EdgeFollowVectorEnv
        if self.task == TEST_TASK:
            from edgefollow.envs.test_split_env import TestSplitEnv

            return TestSplitEnv
        from edgefollow.envs.edge_env import EdgeFollowEnv

        return EdgeFollowEnv

    @property
    def metadata(self) -> dict[str, Any]:
        """The target's metadata (``gym.make`` reads the render modes from the creator)."""
        return self.target.metadata

    def __call__(self, **kwargs: Any) -> Any:
        """Build the env from the merged keyword arguments; refuse a ``task`` other than the id's."""
        task = kwargs.get("task", self.task)
        if task != self.task:
            hint = (
                f"use gym.make({ENV_ID_OF_TASK[task]!r}) for the {task!r} task"
                if task in ENV_ID_OF_TASK
                else f"the tasks are {ALL_TASK_NAMES}.{suggest(str(task), ALL_TASK_NAMES)}"
            )
            raise ValueError(
                f"task: {self.env_id} is the {self.task!r} task, got task={task!r}; leave task out, or {hint}"
            )
        if self.vector and "backend" not in kwargs:
            warnings.warn(
                f"gym.make_vec({self.env_id!r}) runs the batched 'model' backend (the planar loop model, compiled), "
                "while gym.make defaults to backend='pybullet' (the PUMA 560); pass backend='model' to choose it "
                "(and silence this warning), or vectorization_mode='async' with backend='pybullet' for PyBullet envs",
                UserWarning,
                stacklevel=3,  # the caller of gym.make_vec
            )
        if self.vector and self.task == TEST_TASK:
            return self.target(**_split_vector_kwargs(self.env_id, kwargs))
        return self.target(**kwargs)


def _split_vector_kwargs(env_id: str, kwargs: dict[str, Any]) -> dict[str, Any]:
    """The batched env's arguments for one named contour of the test split (the batch runs one contour)."""
    options = dict(kwargs.get("contour_options") or {})
    if "name" not in options or kwargs.get("contour") is not None:
        raise ValueError(
            f"contour_options: gym.make_vec({env_id!r}) runs one contour of the test split, expected "
            f"contour_options={{'name': ...}} (one of {TEST_SPLIT_NAMES}) and no contour, got "
            f"contour_options={kwargs.get('contour_options')!r}; for the whole split use gym.make({env_id!r}), "
            "whose reset(seed=s) runs contour s % N, or gym.make_vec(..., vectorization_mode='async')"
        )
    contour = make_contour(TEST_TASK, None, options)
    rest = {k: v for k, v in kwargs.items() if k not in ("task", "contour", "contour_options")}
    return {**rest, "task": "straight", "contour": contour}


#: Entry-point name in this module -> creator (``entry_point="edgefollow.envs:<name>"``).
ENTRY_POINTS = {
    f"{TASK_IDS[env_id]}{suffix}": TaskEntryPoint(env_id, vector)
    for env_id in TASK_IDS
    for suffix, vector in (("_env", False), ("_vector_env", True))
}
globals().update(ENTRY_POINTS)  # load_env_creator looks the names up as attributes of this module


def register_envs() -> None:
    """Register every id (idempotent).

    ``max_episode_steps`` stays None: the env truncates itself per episode (see the module docstring).
    """
    for env_id, task in TASK_IDS.items():
        if env_id in gym.registry:
            continue
        gym.register(
            id=env_id,
            entry_point=f"edgefollow.envs:{task}_env",
            vector_entry_point=f"edgefollow.envs:{task}_vector_env",
            max_episode_steps=None,
            kwargs={"task": task},
        )


register_envs()

__all__ = [
    "ENV_IDS",
    "PAPER_TASKS",
    "TASK_IDS",
    "ENV_ID_OF_TASK",
    "TASK_NAMES",
    "ALL_TASK_NAMES",
    "TEST_ENV_ID",
    "TEST_SPLIT",
    "TEST_SPLIT_NAMES",
    "TEST_SPLIT_VERSION",
    "Contour",
    "TaskEntryPoint",
    "ObservationLayout",
    "make_contour",
    "polyline_contour",
    "random_contour",
    "register_envs",
    "split_contour",
    "split_observation",
]
