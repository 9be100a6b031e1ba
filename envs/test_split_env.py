"""``EdgeFollow/Test-v0``: the edge-following env on the public test split (envs/test_split.py)."""

from __future__ import annotations

from typing import Any

import numpy as np
from edgefollow.envs.contours import Contour
from edgefollow.envs.edge_env import EdgeFollowEnv
from edgefollow.envs.tasks import make_contour, user_contour
from edgefollow.envs.test_split import TEST_SPLIT_NAMES, TEST_TASK, split_contour, split_index


class TestSplitEnv(EdgeFollowEnv):
    """:class:`~edgefollow.envs.edge_env.EdgeFollowEnv` on the test split (``task="test"``).

    ``contour_options={"name": ...}`` fixes one contour of :data:`~edgefollow.envs.test_split.TEST_SPLIT_NAMES`;
    without a name, ``reset(seed=s)`` runs contour ``s % N`` and ``reset()`` the one after the last (contour 0
    if no seed was ever given). ``env.contour.name`` names the current one. Every other argument is
    :class:`EdgeFollowEnv`'s, except ``contour`` (the split is fixed: pass a contour to another id).
    """

    __test__ = False  # not a pytest test class

    def __init__(self, task: str = TEST_TASK, contour: Any = None, **kwargs: Any) -> None:
        if task != TEST_TASK:
            raise ValueError(f"task: the test-split env runs task {TEST_TASK!r}, got {task!r}")
        if contour is not None:
            raise ValueError(
                "contour: EdgeFollow/Test-v0 runs the fixed test split; choose one of its contours with "
                f"contour_options={{'name': ...}} (one of {TEST_SPLIT_NAMES}), or pass your contour to "
                "another id, e.g. gym.make('EdgeFollow/Straight-v0', contour=...)"
            )
        options = dict(kwargs.get("contour_options") or {})
        self._cycle = "name" not in options
        names = TEST_SPLIT_NAMES if self._cycle else (options["name"],)
        first = make_contour(TEST_TASK, None, {**options, "name": names[0]})  # checks the options
        # EdgeFollowEnv's task argument takes TASK_NAMES only: the split reaches it as a fixed contour, checked
        # there for the env's tool as a user's contour is (and here the other contours of the cycle).
        super().__init__(task="straight", contour=first, **kwargs)
        self.task = TEST_TASK
        cfg = self.config
        self._split: list[Contour] = [first] + [
            user_contour(split_contour(name), cfg.tool_radius, cfg.max_speed * cfg.period) for name in names[1:]
        ]
        self._split_index: int | None = None

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict]:
        """Start an episode on the named contour, or (unnamed) on contour ``seed % N`` / the next one."""
        if self._cycle:
            index = split_index(seed, self._split_index)
            self.contour = self._split[index]
            self._split_index = index
        return super().reset(seed=seed, options=options)
