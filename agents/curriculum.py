"""A widening curriculum over the per-episode draws (automatic domain randomization, OpenAI et al. 2019).

Wide randomization from the first update is known to give conservative policies. Here every axis of the
draws (tangential speed, K_t, mu, sensor noise, bias force, sensor delay) starts at its nominal value (or at
a given start range) and each end of its range moves, one step at a time, towards the training config's
range (its ``env_kwargs`` ``*_range``, the target), only while the agent holds the task at that end:

- at each reset a share ``boundary_share`` of the episodes is pinned to one open boundary, chosen
  uniformly: that axis takes the boundary's value, every other axis draws from its current range;
- a boundary's pinned episodes are counted; after ``window`` of them, if the share that succeeded (the
  env's ``is_success``: the tool reached the contour's end in contact, without excessive force) is more
  than 0 and at least ``threshold`` times the share of the unpinned episodes that succeeded (the last
  :data:`CENTER_EPISODES` of them: the task at the current ranges), the boundary moves one step out (its
  counts restart either way). It never moves in. The rule is relative because the speeds are drawn too:
  at the top of the speed range no policy holds every contour, and an edge is held when the agent does
  there about as well as it does across the ranges it already has.

Steps are uniform in log v_d and log K_t (their draws are log-uniform), uniform in the others, whole
periods for the delay. The ranges' history is in :attr:`CurriculumVecEnv.events` (written to
``curriculum.csv`` by training). Its random choices come from its own generator, seeded from the run's
seed, so a run is reproducible.
"""

from __future__ import annotations

import collections
import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from edgefollow.envs.config import EnvConfig
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper
from stable_baselines3.common.vec_env.base_vec_env import VecEnvStepReturn

from edgefollow.validation import suggest


@dataclass(frozen=True)
class Axis:
    """An axis of the draws: its range argument, its fixed (nominal) argument, how its steps are spaced."""

    range_arg: str
    nominal_arg: str
    log: bool = False
    integer: bool = False


#: The axes a curriculum can widen, by name.
AXES = {
    "tangential_speed": Axis("tangential_speed_range", "tangential_speed", log=True),
    "stiffness": Axis("stiffness_range", "stiffness", log=True),
    "friction": Axis("friction_range", "friction"),
    "force_noise_std": Axis("force_noise_std_range", "force_noise_std"),
    "bias_force": Axis("bias_force_range", "bias_force"),
    "measurement_delay": Axis("measurement_delay_range", "measurement_delay", integer=True),
}
#: The boundaries' sides.
SIDES = ("low", "high")
#: Unpinned episodes whose success share is the reference of the rule.
CENTER_EPISODES = 512


@dataclass(frozen=True)
class CurriculumConfig:
    """The curriculum's rule (the ``curriculum`` mapping of a training config).

    Attributes:
        axes: The axes that widen (names of :data:`AXES`); each needs its ``*_range`` in ``env_kwargs``.
        start: Start ranges by axis name (default: the nominal value, a range of one point).
        steps: Steps from the start to the target range, per boundary (an integer axis: at most its span).
        boundary_share: Share of the resets pinned to a boundary, in (0, 1].
        window: Pinned episodes per decision.
        threshold: Success share at a boundary that widens it, as a fraction of the unpinned episodes', in (0, 1].
    """

    axes: tuple[str, ...]
    start: dict[str, tuple[float, float]] = field(default_factory=dict)
    steps: int = 8
    boundary_share: float = 0.25
    window: int = 64
    threshold: float = 0.8

    @classmethod
    def from_dict(cls, data: dict[str, Any], env_kwargs: dict[str, Any]) -> CurriculumConfig:
        """Build and check against the env arguments (every widened axis has a target range)."""
        names = [f.name for f in dataclasses.fields(cls)]
        for key in data:
            if key not in names:
                raise ValueError(f"curriculum: unknown key {key!r}.{suggest(str(key), names)}")
        if "axes" not in data or not isinstance(data["axes"], list | tuple) or not data["axes"]:
            raise ValueError(f"curriculum.axes: expected a list of axes from {tuple(AXES)}, got {data.get('axes')!r}")
        start = data.get("start", {})
        if not isinstance(start, dict):
            raise ValueError(f"curriculum.start: expected a mapping of axis -> [low, high], got {start!r}")
        config = cls(**{**data, "axes": tuple(data["axes"]), "start": {k: tuple(v) for k, v in start.items()}})
        config.check(env_kwargs)
        return config

    def check(self, env_kwargs: dict[str, Any]) -> None:
        """Raise ``ValueError`` naming the field for an unknown axis, a missing target or a bad number."""
        for name in (*self.axes, *self.start):
            if name not in AXES:
                hint = suggest(name, tuple(AXES))
                raise ValueError(f"curriculum.axes: unknown axis {name!r}; expected one of {tuple(AXES)}.{hint}")
            if name in self.start and name not in self.axes:
                raise ValueError(f"curriculum.start.{name}: the axis is not in curriculum.axes {self.axes}")
            if env_kwargs.get(AXES[name].range_arg) is None:
                raise ValueError(
                    f"curriculum.axes: {name!r} widens towards env_kwargs.{AXES[name].range_arg}, which is not set"
                )
        if not (isinstance(self.steps, int) and self.steps >= 1):
            raise ValueError(f"curriculum.steps: expected an integer >= 1, got {self.steps!r}")
        if not (isinstance(self.window, int) and self.window >= 1):
            raise ValueError(f"curriculum.window: expected an integer >= 1, got {self.window!r}")
        for name in ("boundary_share", "threshold"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and not isinstance(value, bool) and 0.0 < value <= 1.0):
                raise ValueError(f"curriculum.{name}: expected a number in (0, 1], got {value!r}")
        for name, (lo, hi) in self.start.items():
            target = env_kwargs[AXES[name].range_arg]
            if not target[0] <= lo <= hi <= target[1]:
                raise ValueError(
                    f"curriculum.start.{name}: expected a range inside the target {list(target)}, got {[lo, hi]}"
                )


class Boundaries:
    """The state of the curriculum: each boundary's position (0 = start .. its steps = the target) and counts."""

    def __init__(self, rule: CurriculumConfig, base: EnvConfig) -> None:
        self.rule, self.base = rule, base
        self.ends: dict[tuple[str, str], tuple[float, float]] = {}  # (axis, side) -> (start end, target end)
        self.steps: dict[tuple[str, str], int] = {}
        for name in rule.axes:
            axis = AXES[name]
            nominal = float(getattr(base, axis.nominal_arg))
            start = rule.start.get(name, (nominal, nominal))
            target = getattr(base, axis.range_arg)
            for k, side in enumerate(SIDES):
                self.ends[name, side] = (float(start[k]), float(target[k]))
                span = abs(target[k] - start[k])
                self.steps[name, side] = (
                    0 if span == 0 else (min(rule.steps, int(span)) if axis.integer else rule.steps)
                )
        self.position = dict.fromkeys(self.ends, 0)
        self.counts = {key: [0, 0] for key in self.ends}  # pinned episodes, successes
        self.center: collections.deque[bool] = collections.deque(maxlen=CENTER_EPISODES)  # unpinned successes
        self._configs: dict[tuple, EnvConfig] = {}

    def value(self, key: tuple[str, str], position: int | None = None) -> float:
        """The boundary's value at ``position`` (default: its current one)."""
        k = self.position[key] if position is None else position
        (begin, end), n = self.ends[key], self.steps[key]
        fraction = 1.0 if n == 0 else k / n
        axis = AXES[key[0]]
        if axis.log:
            return math.exp(math.log(begin) + fraction * (math.log(end) - math.log(begin)))
        value = begin + fraction * (end - begin)
        return float(round(value)) if axis.integer else value

    def open(self) -> list[tuple[str, str]]:
        """The boundaries that have not reached the target."""
        return [key for key in self.ends if self.position[key] < self.steps[key]]

    def ranges(self) -> dict[str, tuple[float, float]]:
        """The current range of every widened axis."""
        return {name: (self.value((name, "low")), self.value((name, "high"))) for name in self.rule.axes}

    def config(self, pinned: tuple[str, str] | None) -> EnvConfig:
        """The env config of an episode: the current ranges, one axis at its boundary if ``pinned``."""
        ranges = self.ranges()
        if pinned is not None:
            at = self.value(pinned)
            ranges[pinned[0]] = (at, at)
        key = tuple(sorted(ranges.items()))
        if key not in self._configs:
            changes = {AXES[name].range_arg: self._typed(name, r) for name, r in ranges.items()}
            self._configs[key] = dataclasses.replace(self.base, **changes)
        return self._configs[key]

    @staticmethod
    def _typed(name: str, bounds: tuple[float, float]) -> tuple[Any, Any]:
        return (int(bounds[0]), int(bounds[1])) if AXES[name].integer else (float(bounds[0]), float(bounds[1]))

    def reference(self) -> float:
        """The success share of the last unpinned episodes (1 before there are any)."""
        return sum(self.center) / len(self.center) if self.center else 1.0

    def record(self, key: tuple[str, str] | None, position: int, success: bool) -> tuple[float, float] | None:
        """Count an episode; returns (success share, new value) when its boundary widens, else None.

        ``key`` None: an unpinned episode (the reference). An episode pinned at an earlier position of the
        boundary (it started before the last move) is not counted.
        """
        if key is None:
            self.center.append(bool(success))
            return None
        if position != self.position[key] or self.position[key] >= self.steps[key]:
            return None
        counts = self.counts[key]
        counts[0] += 1
        counts[1] += int(success)
        if counts[0] < self.rule.window:
            return None
        share = counts[1] / counts[0]
        self.counts[key] = [0, 0]
        if share == 0.0 or share < self.rule.threshold * self.reference():
            return None
        self.position[key] += 1
        return share, self.value(key)


class CurriculumVecEnv(VecEnvWrapper):
    """Sets the configs of the batched model's episodes by the curriculum; counts the pinned episodes' outcomes.

    Wraps the raw batched env (its ``before_reset`` hook sets the rows' configs before they draw). The
    batch is built with the target ranges (its delay rings and noise blocks fit the widest episodes).

    Attributes:
        events: One dict per widening: env_steps, axis, side, before, after, success_share, window.
    """

    def __init__(self, venv: VecEnv, rule: CurriculumConfig, seed: int, active: bool = True) -> None:
        super().__init__(venv)
        raw = venv.unwrapped if isinstance(venv, VecEnvWrapper) else venv
        if not hasattr(raw, "before_reset"):
            raise ValueError(f"curriculum: expected the batched model backend, got {type(raw).__name__}")
        self.active = active  # off: a pass-through (an evaluation env keeps the training env's wrapper chain)
        self.model: Any = raw.model  # type: ignore[attr-defined]
        self.rule = rule
        self._boundaries = Boundaries(rule, self.model.config) if active else None
        self.rng = np.random.default_rng([int(seed), 0x5EED])
        self.pinned: list[tuple[tuple[str, str], int] | None] = [None] * self.num_envs
        self.finished: list[tuple[tuple[str, str], int] | None] = [None] * self.num_envs
        self.env_steps = 0
        self.events: list[dict[str, Any]] = []
        if active:
            raw.before_reset = self._before_reset

    @property
    def boundaries(self) -> Boundaries:
        """The curriculum's state (an active curriculum only)."""
        if self._boundaries is None:
            raise ValueError("curriculum: an inactive curriculum (an evaluation env's) has no boundaries")
        return self._boundaries

    def _before_reset(self, rows: np.ndarray) -> None:
        share = self.boundaries.rule.boundary_share
        configs = []
        for i in rows:
            self.finished[i] = self.pinned[i]
            candidates = self.boundaries.open()
            key = None
            if candidates and self.rng.random() < share:
                key = candidates[int(self.rng.integers(len(candidates)))]
            self.pinned[i] = None if key is None else (key, self.boundaries.position[key])
            configs.append(self.boundaries.config(key))
        self.model.set_row_configs(rows, configs)

    def reset(self) -> Any:
        """Reset every env (each draws its episode by the curriculum)."""
        return self.venv.reset()

    def step_wait(self) -> VecEnvStepReturn:
        """Step; count the outcome of every finished pinned episode, widen a boundary that held."""
        obs, rewards, dones, infos = self.venv.step_wait()
        if not self.active:
            return obs, rewards, dones, infos
        self.env_steps += self.num_envs
        for i in np.flatnonzero(dones):
            done = self.finished[i]
            self.finished[i] = None
            key, position = (None, 0) if done is None else done
            before = None if key is None else self.boundaries.value(key)
            moved = self.boundaries.record(key, position, bool(infos[i].get("is_success", False)))
            if moved is not None and key is not None:
                event = {"env_steps": self.env_steps, "axis": key[0], "side": key[1], "before": before}
                self.events.append(
                    {**event, "after": moved[1], "success_share": moved[0], "window": self.boundaries.rule.window}
                )
        return obs, rewards, dones, infos
