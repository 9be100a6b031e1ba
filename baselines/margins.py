"""Stability margins of the edge-following loop for any linear controller C(z) (docs/design.md §1, §4).

The loop. A controller maps the force error it sees, e (N, e = f - f_d), to the normal velocity command
v_n (m/s, v_n > 0 pushes in): v_n = C(z) e. The env's plant from v_n to the force is
P(z) = K_t (T/2)(z+1)/(z-1) G(z) (accommodation integrator, Tustin, Yong §2.2; arm G(z), Yong eq. 15;
total stiffness K_t), and ``measurement_delay`` d adds z^-d between the reading and the controller. With
v_n = C e and e = z^-d P v_n the characteristic equation is 1 - C P z^-d = 0, so the loop gain (negative
feedback convention of python-control) is

    L(z) = -C(z) · K_t · (T/2)(z+1)/(z-1) · G(z) · z^-d.

Since L ∝ K_t, the gain margin is a stiffness margin: the loop stays stable up to K_crit = GM · K_t when
the Nyquist plot crosses the negative real axis once; :func:`critical_stiffness` follows the closed-loop
poles themselves (:func:`~edgefollow.baselines.stability.stiffness_limit`), which is exact for any
number of crossings. The delay margin is the phase margin over the crossover frequency, in control
periods; :func:`tolerable_delay` is its whole-period version, checked on the poles of 1 + L z^-d.
The disk margin (balanced, skew 0) is python-control's ``disk_margins``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from edgefollow.baselines.commands import arm_tf, feedback_controller, integrator_tf
from edgefollow.baselines.plants import CONTROL_PERIOD_S, TOTAL_STIFFNESS_N_PER_M
from edgefollow.baselines.stability import stiffness_limit

#: Largest extra sensor delay (control periods) :func:`tolerable_delay` tries.
MAX_DELAY_PERIODS = 20
#: Frequencies of the disk margin: this many log-spaced points up to Nyquist.
DISK_MARGIN_POINTS = 2000
#: Lowest frequency of the disk-margin grid, as a fraction of Nyquist (the integrator's infinite gain at 0).
DISK_MARGIN_LOW_FRACTION = 1.0e-4
#: Controllers whose linear model is their design (:func:`~edgefollow.baselines.commands.feedback_controller`).
LINEAR_CONTROLLERS: tuple[str, ...] = ("standard", "fep", "fdp", "fep_nopreview", "fdp_nopreview")


@dataclass(frozen=True)
class LoopMargins:
    """Margins of the loop -C P at the design stiffness K_t with no extra delay.

    Attributes:
        gain_margin: python-control's gain margin of L (dimensionless; inf if the phase never crosses -180°).
        critical_stiffness_n_m: the lowest K_t at which the closed-loop poles leave the unit circle (N/m).
        phase_margin_deg: phase margin (degrees).
        crossover_rad_s: gain crossover frequency (rad/s; nan without crossover).
        delay_margin_periods: phase margin / (crossover · T), in control periods, at the crossover
            python-control reports (the smallest phase margin; with several crossovers not necessarily
            the smallest delay margin: ``tolerable_delay_periods`` is the exact whole-period count).
        tolerable_delay_periods: the largest whole extra delay d with 1 + L z^-d stable (-1 if d = 0 is not).
        disk_margin: balanced disk margin α (python-control ``disk_margins``, skew 0).
        disk_gain_margin: the disk's gain margin (dimensionless).
    """

    gain_margin: float
    critical_stiffness_n_m: float
    phase_margin_deg: float
    crossover_rad_s: float
    delay_margin_periods: float
    tolerable_delay_periods: int
    disk_margin: float
    disk_gain_margin: float

    @property
    def breaking_delay_periods(self) -> int:
        """The first whole extra delay (periods) at which the loop is unstable."""
        return self.tolerable_delay_periods + 1


def plant_tf(stiffness: float = TOTAL_STIFFNESS_N_PER_M) -> Any:
    """P(z) = K_t (T/2)(z+1)/(z-1) G(z): normal velocity command (m/s) -> normal force (N)."""
    return integrator_tf() * arm_tf() * stiffness


def delay_tf(periods: int) -> Any:
    """z^-d, ``periods`` = d >= 0 whole control periods."""
    import control

    if not (isinstance(periods, int | np.integer) and periods >= 0):
        raise ValueError(f"periods: expected a whole number of control periods >= 0, got {periods!r}")
    return control.tf([1.0], [1.0, *([0.0] * int(periods))], CONTROL_PERIOD_S)


def loop_tf(controller: Any, stiffness: float = TOTAL_STIFFNESS_N_PER_M, delay: int = 0) -> Any:
    """L(z) = -C(z) P(z) z^-d of a controller C (e in N -> v_n in m/s), negative-feedback convention."""
    loop = -controller * plant_tf(stiffness)
    return loop * delay_tf(delay) if delay else loop


def pole_radius(controller: Any, stiffness: float = TOTAL_STIFFNESS_N_PER_M, delay: int = 0) -> float:
    """Largest closed-loop pole magnitude max |p| of 1 + L(z) = 0 (< 1: stable)."""
    import control

    closed = control.feedback(control.ss(loop_tf(controller, stiffness, delay)), 1)
    return float(np.max(np.abs(closed.poles()))) if closed.nstates else 0.0


def critical_stiffness(controller: Any, stable_stiffness: float = TOTAL_STIFFNESS_N_PER_M) -> float:
    """The lowest stiffness (N/m) >= ``stable_stiffness`` at which the loop of C goes unstable (inf: none)."""
    return stiffness_limit(lambda e: pole_radius(controller, e), stable_stiffness)


def tolerable_delay(controller: Any, stiffness: float = TOTAL_STIFFNESS_N_PER_M) -> int:
    """The largest whole extra delay d <= ``MAX_DELAY_PERIODS`` keeping 1 + L z^-d stable (-1: not even d = 0).

    Stability in d is not monotone in general; the first unstable d ends the count.
    """
    for d in range(MAX_DELAY_PERIODS + 1):
        if pole_radius(controller, stiffness, d) >= 1.0:
            return d - 1
    return MAX_DELAY_PERIODS


def disk_margin(loop: Any) -> tuple[float, float]:
    """Balanced disk margin α and its gain margin of a discrete SISO loop (python-control ``disk_margins``)."""
    import control

    nyquist = math.pi / CONTROL_PERIOD_S
    omega = np.geomspace(DISK_MARGIN_LOW_FRACTION * nyquist, nyquist * (1.0 - 1.0e-9), DISK_MARGIN_POINTS)
    alpha, gain, _ = control.disk_margins(loop, omega, skew=0.0)
    return float(alpha), float(gain)


def loop_margins(controller: Any, stiffness: float = TOTAL_STIFFNESS_N_PER_M) -> LoopMargins:
    """Every margin of the loop of ``controller`` (e in N -> v_n in m/s) at ``stiffness`` (N/m)."""
    import control

    loop = loop_tf(controller, stiffness)
    gm, pm, _, _, wc, _ = control.stability_margins(loop, returnall=False)  # gm, pm, sm, w_pc, w_gc, w_sm
    gm = math.inf if gm is None else float(gm)
    wc = float(wc) if wc is not None and np.isfinite(wc) and wc > 0 else math.nan
    pm = float(pm) if pm is not None else math.nan
    delay = math.radians(pm) / (wc * CONTROL_PERIOD_S) if np.isfinite(wc) else math.inf
    alpha, disk_gain = disk_margin(loop)
    return LoopMargins(
        gain_margin=gm,
        critical_stiffness_n_m=critical_stiffness(controller, stiffness),
        phase_margin_deg=pm,
        crossover_rad_s=wc,
        delay_margin_periods=delay,
        tolerable_delay_periods=tolerable_delay(controller, stiffness),
        disk_margin=alpha,
        disk_gain_margin=disk_gain,
    )


def classical_controller(name: str) -> Any:
    """The linear model C(z) (e in N -> v_n in m/s) of a classical controller, from its design.

    Preview and the rebasing of the estimator act on the known contour only (feedforward), so the
    feedback part is the whole loop's controller; see
    :func:`~edgefollow.baselines.commands.feedback_controller`.
    """
    if name not in LINEAR_CONTROLLERS:
        raise ValueError(f"controller: expected one of {LINEAR_CONTROLLERS} (a linear design), got {name!r}")
    return feedback_controller(name)


def controller_from_taps(
    error_taps: np.ndarray, command_taps: np.ndarray, max_normal_speed: float, period: float = CONTROL_PERIOD_S
) -> Any:
    """C(z) of a linear map a(k) = Σ_i b_i e(k-i) + Σ_{i>=1} c_i v_n(k-i), v_n = a · ``max_normal_speed``.

    The observation's history (docs: envs/observation.py) makes a stateless policy's local model an IIR
    filter: C(z) = v_max Σ b_i z^-i / (1 - v_max Σ c_i z^-i).

    Args:
        error_taps: b_0 .. b_h, ∂a/∂e(k-i) in 1/N (e(k) first).
        command_taps: c_1 .. c_h, ∂a/∂v_n(k-i) in s/m.
        max_normal_speed: the actuator limit v_max in m/s (the action's scale).
        period: the control period T in s.
    """
    import control

    b = max_normal_speed * np.asarray(error_taps, dtype=float)
    c = max_normal_speed * np.asarray(command_taps, dtype=float)
    order = max(b.size - 1, c.size)
    num = np.concatenate([b, np.zeros(order + 1 - b.size)])
    den = np.concatenate([[1.0], -c, np.zeros(order - c.size)])
    return control.tf(num, den, period)  # Σ x_i z^-i times z^order: the same coefficients in powers of z
