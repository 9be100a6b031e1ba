"""Typed, validated keyword arguments of the edge-following environment (SI units)."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any, NamedTuple

import numpy as np
from edgefollow.envs.constants import CONTROL_PERIOD_S, DEFAULT_FRICTION, TOTAL_STIFFNESS_N_PER_M

from edgefollow.validation import is_number as _is_number
from edgefollow.validation import suggest

#: Highest commanded tangential speed the benchmark accepts (m/s), the speed search's cap: at 500 mm/s the
#: paper's shortest contour (Straight/Step, 140 mm between the start offset and the end margin) takes 10
#: control periods (T = 28 ms), so the episode length, not the arm, is the limit (PyBullet's PUMA 560 still
#: follows a commanded 500 mm/s; a controller passing there is reported as ">= 500").
MAX_TANGENTIAL_SPEED_M_S = 0.5
#: Most extra samples of sensor delay the env accepts (``measurement_delay``): a wrist sensor's filter and
#: bus add one or two periods; ten (280 ms at T = 28 ms) is far beyond any force loop that still works.
MAX_MEASUREMENT_DELAY = 10
#: Longest preview window N_p (periods): 50 periods at 100 mm/s (T = 28 ms) look 140 mm ahead, about a whole
#: paper contour; the LQ preview design's state grows with N_p (Yong eq. (8)), and the paper uses 0-10.
MAX_PREVIEW_STEPS = 50
#: Lowest tangential speed (m/s): at 0.1 mm/s the episode limit on a 150 mm edge is already 3,000 s (10^5 periods).
MIN_TANGENTIAL_SPEED_M_S = 1.0e-4

# Plausible ranges (low, high) of the physical arguments, inclusive, in SI units. They keep every argument
# within what a force-controlled arm with a wrist sensor can be (and every number of the loop finite: a
# stiffness of 1e300 N/m filled the observation with inf); the defaults and the stiffness study
# (evaluation/stiffness.py, 1,000-200,000 N/m) lie well inside.
#: N/m, total contact stiffness K_t (sensor, tool and workpiece in series; Yong §4.1: 13,850): from soft
#: rubber (100) to a stiff sensor on steel (1e7, where one period's 0.1 mm/s command moves the force 28 N).
STIFFNESS_RANGE_N_M = (100.0, 1.0e7)
#: N, bias, contact-threshold and termination forces: a wrist sensor resolves about 0.01 N and reads a few
#: hundred N (Yong §5.1 regulates 9.5-14 N).
FORCE_RANGE_N = (0.01, 500.0)
#: N, per-axis saturation of the force sensor (small sensors read ~10 N, large ones ~10 kN).
SENSOR_RANGE_N = (1.0, 1.0e4)
#: Coulomb friction coefficient mu (dimensionless): at mu = 1 the measured force is already tilted 45°
#: off the edge normal (atan mu), so the force-estimated frame no longer finds the edge.
FRICTION_RANGE = (0.0, 1.0)
#: N, standard deviation of the sensor noise per axis: above 10 N the noise alone is of the bias force's size.
FORCE_NOISE_RANGE_N = (0.0, 10.0)
#: m, radius of the spherical tool tip: from a 0.1 mm stylus to a 100 mm ball.
TOOL_RADIUS_RANGE_M = (1.0e-4, 0.1)
#: m, stand-off at the start of the approach (Yong §2.1, default 5 mm): up to 100 mm.
APPROACH_DISTANCE_RANGE_M = (1.0e-4, 0.1)
#: m, how far the tool may leave the edge before the episode ends: up to half the PUMA 560's reach.
WORKSPACE_MARGIN_RANGE_M = (1.0e-4, 0.5)
#: m/s, normal speeds (approach speed, actuator limit on |v_n|): the PUMA 560's tool moves at most ~1 m/s.
NORMAL_SPEED_RANGE_M_S = (1.0e-4, 1.0)
#: s, control period T: from a 10 kHz force loop to 10 Hz (Yong: 28 ms).
PERIOD_RANGE_S = (1.0e-4, 0.1)
#: How ``tangential_speed_range`` is drawn: "uniform" in m/s, or "log-uniform" (uniform in log v_d, so that
#: 2 mm/s and 500 mm/s are both seen: a uniform draw on [2, 500] mm/s falls below 20 mm/s 3.6 % of the time).
SPEED_DRAWS = ("uniform", "log-uniform")
BACKENDS = ("model", "pybullet")
STARTS = ("contact", "approach")
#: What fills the preview window (docs/design.md §2): "geometry" (the paper's: the contour ahead along the true
#: edge tangent at the contact) or "path" (along the force-estimated tangent: the tool's own commanded path).
PREVIEW_MODELS = ("geometry", "path")


#: (argument, plausible range, what it is, unit) of the scalar physical arguments checked by EnvConfig.validate.
PHYSICAL_ARGUMENTS: tuple[tuple[str, tuple[float, float], str, str], ...] = (
    ("bias_force", FORCE_RANGE_N, "a force", "N"),
    ("stiffness", STIFFNESS_RANGE_N_M, "a stiffness", "N/m"),
    ("friction", FRICTION_RANGE, "a Coulomb friction coefficient", "(dimensionless)"),
    ("force_noise_std", FORCE_NOISE_RANGE_N, "a noise standard deviation", "N"),
    ("tool_radius", TOOL_RADIUS_RANGE_M, "a tool radius", "m"),
    ("approach_distance", APPROACH_DISTANCE_RANGE_M, "a distance", "m"),
    ("approach_speed", NORMAL_SPEED_RANGE_M_S, "a speed", "m/s"),
    ("approach_force", FORCE_RANGE_N, "a force", "N"),
    ("min_force", FORCE_RANGE_N, "a force", "N"),
    ("max_normal_speed", NORMAL_SPEED_RANGE_M_S, "a speed", "m/s"),
    ("workspace_margin", WORKSPACE_MARGIN_RANGE_M, "a distance", "m"),
    ("sensor_range", SENSOR_RANGE_N, "a force", "N"),
    ("period", PERIOD_RANGE_S, "a control period", "s"),
)


class EpisodeDraw(NamedTuple):
    """What an episode draws from its seed (:meth:`EnvConfig.draw`): floats of one env, or arrays of a batch.

    Without its ``*_range`` argument a field is the fixed argument (``tangential_speed``, ``stiffness``, ...).
    """

    tangential_speed: Any  # m/s, v_d
    stiffness: Any  # N/m, the true K_t
    friction: Any  # Coulomb mu
    force_noise_std: Any  # N, per axis
    bias_force: Any  # N, f_d
    measurement_delay: Any  # periods (int)


#: (range argument, fixed argument) of the per-episode draws after the speed and stiffness, in draw order.
EPISODE_RANGES = (
    ("friction_range", "friction"),
    ("force_noise_std_range", "force_noise_std"),
    ("bias_force_range", "bias_force"),
    ("measurement_delay_range", "measurement_delay"),
)


@dataclass(frozen=True)
class EnvConfig:
    """Every environment argument, with its unit. See :class:`~edgefollow.envs.edge_env.EdgeFollowEnv`.

    The physical arguments must lie in their plausible ranges (:data:`PHYSICAL_ARGUMENTS`, the ``*_RANGE``
    constants above), and the bias force must not press the softest contact deeper than
    ``2 tool_radius + workspace_margin`` (the episode would end at once); :meth:`validate` says which.
    """

    backend: str = "pybullet"  # "pybullet" (PUMA 560) or "model" (the planar model of docs/design.md §1, compiled)
    tangential_speed: float = 0.020  # m/s, v_d (Yong §5: 15-93 mm/s)
    tangential_speed_range: tuple[float, float] | None = None  # m/s, per-episode draw of v_d (replaces the fixed one)
    tangential_speed_draw: str = "uniform"  # how the range is drawn: "uniform" or "log-uniform" (SPEED_DRAWS)
    preview_steps: int = 5  # N_p, Yong §3 (5 was best on the robot); 0 = no preview
    preview_model: str = "geometry"  # "geometry" (Yong eq. 2, the default) or "path" (see PREVIEW_MODELS)
    bias_force: float = 12.0  # N, f_d (Yong §5.1: 9.5-14 N)
    stiffness: float = TOTAL_STIFFNESS_N_PER_M  # N/m, K_t (Yong §4.1)
    stiffness_range: tuple[float, float] | None = None  # N/m, per-episode log-uniform draw of the true K_t
    preview_stiffness: float | None = None  # N/m, K_t that scales the preview (default: ``stiffness``)
    friction: float = DEFAULT_FRICTION  # Coulomb mu, calibrated on the standard controller's straight-edge speed
    force_noise_std: float = 0.1  # N, Gaussian wrist-sensor noise per axis
    measurement_delay: int = 0  # extra control periods between the force reading and what the controller sees
    # Per-episode uniform draws (each replaces its fixed argument above; drawn from the episode's seed after
    # the speed and stiffness, in this order; reported in info): the robustness axes as training ranges.
    friction_range: tuple[float, float] | None = None  # Coulomb mu
    force_noise_std_range: tuple[float, float] | None = None  # N
    bias_force_range: tuple[float, float] | None = None  # N, f_d (the default max_force follows: 2 f_d - min_force)
    measurement_delay_range: tuple[int, int] | None = None  # periods, integers, both ends included
    history: int = 4  # past force errors and normal velocity commands kept in the observation
    tool_radius: float = 0.005  # m, spherical tool tip
    start: str = "contact"  # "contact" (at the bias force) or "approach" (Yong §2.1)
    approach_distance: float = 0.005  # m, stand-off at the start of the approach
    approach_speed: float = 0.005  # m/s, approach velocity along the edge normal
    approach_force: float = 2.0  # N, contact-detection threshold that ends the approach
    min_force: float = 1.0  # N, contact is lost below this force ...
    contact_loss_steps: int = 3  # ... for this many consecutive samples
    max_force: float | None = None  # N, excessive force; default 2 f_d - min_force (a band symmetric about f_d)
    max_normal_speed: float = 0.1  # m/s, actuator limit on |v_n|; the action is scaled to it
    saturation_steps: int = 3  # consecutive samples at the actuator limit that end the episode
    workspace_margin: float = 0.02  # m, leaving the edge by more than this ends the episode
    sensor_range: float = 200.0  # N, the force sensor saturates at this magnitude per axis
    period: float = CONTROL_PERIOD_S  # s, control period T (Yong: 28 ms)
    max_episode_steps: int | None = None  # default: twice the nominal time to finish, plus 2 s
    contour_options: dict[str, Any] = field(default_factory=dict)

    @classmethod
    def from_kwargs(cls, kwargs: dict[str, Any]) -> EnvConfig:
        """Build from keyword arguments; unknown names raise ``TypeError`` with a suggestion."""
        names = [f.name for f in dataclasses.fields(cls)]
        for key in kwargs:
            if key not in names:
                raise TypeError(
                    f"EdgeFollowEnv got an unexpected keyword argument {key!r}.{suggest(key, names)}"
                    f" Valid arguments: {', '.join(names)}"
                )
        config = cls(**kwargs)
        config.validate()
        return config

    def validate(self) -> None:
        """Raise ``ValueError`` naming the first invalid argument."""
        if self.backend not in BACKENDS:
            raise ValueError(
                f"backend: expected one of {BACKENDS}, got {self.backend!r}.{suggest(str(self.backend), BACKENDS)}"
            )
        if self.start not in STARTS:
            raise ValueError(f"start: expected one of {STARTS}, got {self.start!r}.{suggest(str(self.start), STARTS)}")
        if self.preview_model not in PREVIEW_MODELS:
            raise ValueError(
                f"preview_model: expected one of {PREVIEW_MODELS}, got {self.preview_model!r}."
                f"{suggest(str(self.preview_model), PREVIEW_MODELS)}"
            )
        _speed("tangential_speed", self.tangential_speed)
        if self.tangential_speed_range is not None:
            lo, hi = _pair("tangential_speed_range", self.tangential_speed_range, "m/s")
            _speed("tangential_speed_range[0]", lo)
            _speed("tangential_speed_range[1]", hi)
            if lo > hi:
                raise ValueError(f"tangential_speed_range: expected low <= high, got {self.tangential_speed_range!r}")
        if self.tangential_speed_draw not in SPEED_DRAWS:
            raise ValueError(
                f"tangential_speed_draw: expected one of {SPEED_DRAWS}, got {self.tangential_speed_draw!r}."
                f"{suggest(str(self.tangential_speed_draw), SPEED_DRAWS)}"
            )
        if self.tangential_speed_draw != "uniform" and self.tangential_speed_range is None:
            raise ValueError(
                f"tangential_speed_draw: {self.tangential_speed_draw!r} draws from tangential_speed_range, which is "
                "None; give tangential_speed_range=(low, high) m/s or leave tangential_speed_draw at 'uniform'"
            )
        for name, bounds, what, unit in PHYSICAL_ARGUMENTS:
            _in_range(name, getattr(self, name), bounds, what, unit)
        ranges = {a[0]: a for a in PHYSICAL_ARGUMENTS}
        for range_name, fixed in EPISODE_RANGES[:3]:
            _, bounds, what, unit = ranges[fixed]
            _range(range_name, getattr(self, range_name), bounds, what, unit)
        if self.measurement_delay_range is not None:
            lo, hi = _pair("measurement_delay_range", self.measurement_delay_range, "periods")
            for end, value in (("[0]", lo), ("[1]", hi)):
                _count(f"measurement_delay_range{end}", value, minimum=0)
                if value > MAX_MEASUREMENT_DELAY:
                    raise ValueError(
                        f"measurement_delay_range{end}: expected at most {MAX_MEASUREMENT_DELAY} control periods, "
                        f"got {value}"
                    )
            if lo > hi:
                raise ValueError(f"measurement_delay_range: expected low <= high, got {self.measurement_delay_range!r}")
        _range("stiffness_range", self.stiffness_range, STIFFNESS_RANGE_N_M, "a stiffness", "N/m")
        if self.preview_stiffness is not None:
            _in_range("preview_stiffness", self.preview_stiffness, STIFFNESS_RANGE_N_M, "a stiffness", "N/m")
        for name in ("preview_steps", "history", "measurement_delay"):
            _count(name, getattr(self, name), minimum=0)
        if self.preview_steps > MAX_PREVIEW_STEPS:
            raise ValueError(
                f"preview_steps: expected at most {MAX_PREVIEW_STEPS} periods (N_p = {MAX_PREVIEW_STEPS} looks "
                f"{MAX_PREVIEW_STEPS * self.period * 0.1 * 1e3:.0f} mm ahead at 100 mm/s), got {self.preview_steps}"
            )
        if self.measurement_delay > MAX_MEASUREMENT_DELAY:
            raise ValueError(
                f"measurement_delay: expected at most {MAX_MEASUREMENT_DELAY} control periods (a sensor pipeline "
                f"of {MAX_MEASUREMENT_DELAY * self.period * 1e3:.0f} ms), got {self.measurement_delay}"
            )
        for name in ("contact_loss_steps", "saturation_steps"):
            _count(name, getattr(self, name), minimum=1)
        if self.max_episode_steps is not None:
            _count("max_episode_steps", self.max_episode_steps, minimum=1)
        if self.max_force is not None:
            _in_range("max_force", self.max_force, FORCE_RANGE_N, "a force", "N")
        if not self.min_force < self.bias_force < self.force_ceiling:
            raise ValueError(
                f"bias_force: expected min_force < bias_force < max_force, got {self.min_force} < "
                f"{self.bias_force} < {self.force_ceiling} N"
            )
        if self.bias_force_range is not None:
            lo, hi = self.bias_force_range
            if not self.min_force < lo or not hi < self.ceiling_of(hi):
                raise ValueError(
                    f"bias_force_range: expected min_force < low <= high < max_force, got {self.min_force} < {lo} "
                    f"<= {hi} < {self.ceiling_of(hi)} N"
                )
        self._check_start_deflection()
        if not isinstance(self.contour_options, dict):
            raise ValueError(f"contour_options: expected a dict, got {type(self.contour_options).__name__}")

    def _check_start_deflection(self) -> None:
        """Refuse a contact so soft that the bias force alone ends the episode at its first step.

        The tool starts pressed ``bias_force / K_t`` into the edge; beyond ``2 tool_radius + workspace_margin``
        its centre is farther than ``tool_radius + workspace_margin`` from the edge on the far side, which is
        the "workspace" termination (a stiffness of 1e-3 N/m ended every episode at step 1 that way).
        """
        name, softest = "stiffness", self.stiffness
        if self.stiffness_range is not None:
            name, softest = "stiffness_range[0]", self.stiffness_range[0]
        bias = self.bias_force if self.bias_force_range is None else self.bias_force_range[1]
        limit = 2.0 * self.tool_radius + self.workspace_margin
        depth = bias / softest
        if depth > limit:
            raise ValueError(
                f"{name}: the bias force {bias:g} N presses a {softest:g} N/m contact "
                f"{depth * 1e3:.1f} mm deep, more than 2 tool_radius + workspace_margin = {limit * 1e3:.1f} mm, "
                "so every episode would end at its first step ('workspace'); expected a stiffness of at least "
                f"{bias / limit:.0f} N/m for this bias_force (or a smaller bias_force or a larger "
                "workspace_margin)"
            )

    @property
    def force_ceiling(self) -> float:
        """The excessive-force threshold (N): ``max_force``, by default ``2 f_d - min_force``.

        "Keeping the desired force level" (Yong §5) is read as a band symmetric about the bias force:
        |e| <= f_d - min_force on either side.
        """
        return self.ceiling_of(self.bias_force)

    def ceiling_of(self, bias_force: Any) -> Any:
        """The excessive-force threshold (N) of an episode whose bias force is ``bias_force`` (N)."""
        return self.max_force if self.max_force is not None else 2.0 * bias_force - self.min_force

    @property
    def preview_gain(self) -> float:
        """K_t (N/m) that turns the preview geometry into force, Yong eq. (2).

        The stiffness the controllers assume; with ``stiffness_range`` the true stiffness varies but the
        preview does not reveal it.
        """
        return self.preview_stiffness if self.preview_stiffness is not None else self.stiffness

    def draw_stiffness(self, rng: Any, size: int | None = None) -> Any:
        """The true stiffness K_t (N/m) of an episode: log-uniform in ``stiffness_range``, else ``stiffness``."""
        if self.stiffness_range is None:
            return self.stiffness if size is None else np.full(size, self.stiffness)
        lo, hi = self.stiffness_range
        return np.exp(rng.uniform(math.log(lo), math.log(hi), size=size))

    def draw(self, rng: np.random.Generator) -> EpisodeDraw:
        """One episode's draws from ``rng`` (after the Random task's contour), in this order.

        The speed (uniform or log-uniform in ``tangential_speed_range``), the stiffness (log-uniform in
        ``stiffness_range``), then uniformly ``friction_range``, ``force_noise_std_range``,
        ``bias_force_range`` and the integers of ``measurement_delay_range`` (both ends included). An
        argument without its range draws nothing, so the episodes of configs without ranges are unchanged.
        """
        speed = self.tangential_speed
        if self.tangential_speed_range is not None:
            lo, hi = self.tangential_speed_range
            if self.tangential_speed_draw == "log-uniform":
                speed = math.exp(float(rng.uniform(math.log(lo), math.log(hi))))
            else:
                speed = float(rng.uniform(lo, hi))
        values: list[Any] = [speed, float(self.draw_stiffness(rng))]
        for range_name, fixed in EPISODE_RANGES:
            bounds = getattr(self, range_name)
            if bounds is None:
                values.append(getattr(self, fixed))
            elif range_name == "measurement_delay_range":
                values.append(int(rng.integers(bounds[0], bounds[1] + 1)))
            else:
                values.append(float(rng.uniform(*bounds)))
        return EpisodeDraw(*values)

    @property
    def draws_randomly(self) -> bool:
        """Whether :meth:`draw` draws from its generator (a range is set); else its draws are the fixed values."""
        ranges = (self.tangential_speed_range, self.stiffness_range, *(getattr(self, r) for r, _ in EPISODE_RANGES))
        return any(bounds is not None for bounds in ranges)

    @property
    def max_speed(self) -> float:
        """Largest tangential speed an episode can draw (m/s)."""
        return self.tangential_speed_range[1] if self.tangential_speed_range else self.tangential_speed

    @property
    def max_delay(self) -> int:
        """Largest sensor delay an episode can draw (periods): the size of the delay ring."""
        return self.measurement_delay_range[1] if self.measurement_delay_range else self.measurement_delay

    @property
    def noisy(self) -> bool:
        """Whether an episode can have sensor noise (the env then draws noise blocks from its generator)."""
        high = self.force_noise_std_range[1] if self.force_noise_std_range else self.force_noise_std
        return high > 0.0


def _in_range(name: str, value: Any, bounds: tuple[float, float], what: str, unit: str) -> None:
    lo, hi = bounds
    _number(name, value, unit)
    if not lo <= value <= hi:
        raise ValueError(
            f"{name}: expected {what} in [{lo:g}, {hi:g}] {unit}, got {value!r} (SI units; the plausible ranges "
            "are the *_RANGE constants of edgefollow.envs.config)"
        )


def _range(name: str, value: Any, bounds: tuple[float, float], what: str, unit: str) -> None:
    """Validate an optional (low, high) range argument whose ends must lie in ``bounds``."""
    if value is None:
        return
    lo, hi = _pair(name, value, unit)
    _in_range(f"{name}[0]", lo, bounds, what, unit)
    _in_range(f"{name}[1]", hi, bounds, what, unit)
    if lo > hi:
        raise ValueError(f"{name}: expected low <= high, got {value!r}")


def _number(name: str, value: Any, unit: str) -> None:
    """Raise ``ValueError`` unless ``value`` is a finite number; a string is named as one (with the fix)."""
    if isinstance(value, str):
        raise ValueError(f"{name}: expected a number in {unit}, got the string {value!r}; write it without quotes")
    if not _is_number(value):
        raise ValueError(f"{name}: expected a finite number in {unit}, got {type(value).__name__} {value!r}")


def _speed(name: str, value: Any) -> None:
    _number(name, value, "m/s")
    if not MIN_TANGENTIAL_SPEED_M_S <= value <= MAX_TANGENTIAL_SPEED_M_S:
        raise ValueError(
            f"{name}: expected a tangential speed in [{MIN_TANGENTIAL_SPEED_M_S:g}, {MAX_TANGENTIAL_SPEED_M_S:g}] m/s,"
            f" got {value!r}"
            " (note: SI units, 20 mm/s is 0.020)"
        )


def _count(name: str, value: Any, minimum: int) -> None:
    if not (isinstance(value, int) and not isinstance(value, bool) and value >= minimum):
        raise ValueError(f"{name}: expected an integer >= {minimum}, got {value!r}")


def _pair(name: str, value: Any, unit: str) -> tuple[float, float]:
    try:
        lo, hi = value
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name}: expected a (low, high) pair in {unit}, got {value!r}") from exc
    return lo, hi


def check_no_reset_options(options: dict[str, Any] | None) -> None:
    """Raise ``ValueError`` for reset options: the envs take none (their arguments set the episode)."""
    if options:
        raise ValueError(
            f"options: expected none (the episode is set by the env's arguments at gym.make), got {options!r}"
        )
