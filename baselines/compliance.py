"""A compliance controller after Kazerooni: e = r - H f around the position-controlled arm.

Kazerooni's architecture (docs/design.md §4): the arm is a positioning system y = G(e) + S(-f) in contact
with an environment f = E(y - x0); the compliance H (m/N) turns the measured force into a position
offset, e = r - H f. In the benchmark's loop the arm is driven through the accommodation integrator, so
the controller realizes the position command e with an inner law on the integrator:

    v_n(k) = alpha (p_des(k) - p_c(k-1)) / T,      p_c(k) = p_c(k-1) + (T/2)(v_n(k) + v_n(k-1)),

whose transfer from p_des to the commanded position p_c is
T_in(z) = (alpha/2)(1 + z^-1) / (1 - (1 - alpha/2) z^-1 + (alpha/2) z^-2) (DC gain 1). The positioning
system seen by Kazerooni's bounds is therefore G'(z) = T_in(z) G(z), with S = 0 (the arm's compliance is
part of the total stiffness K_t = E) .

The reference r is the known contour, as for the preview controllers: in the frame of the current
contact, the edge at the tool's next position is x_p(k+1)/K_t inward (the preview's first entry), and
r = x0 + f_d (1/E + h) makes the steady force f_d (f = E (r - x0) / (1 + E h), Kazerooni eq. (13)).
Positions are kept relative to the moving contact (re-based each step by the predicted edge motion).

The constant compliance h is chosen from the bounds for the design stiffness: a fraction
``bound_fraction`` of the small-gain bound (27), |h G'| < |S + 1/E| for all frequencies (sufficient).
A constant H gives a type-0 force loop, which cannot reject ramps (the friction leak, the arm's lag on
curves) nor an unknown initial command; ``integral_time`` adds a slow integral compliance,
H(z) = h (1 + (T / T_i) z / (z - 1)) (Kazerooni's H may be dynamic). Bound (27) certifies only the
constant part, so the closed-loop poles of the full H are checked at construction (root locus).
"""

from __future__ import annotations

from typing import Any

import control as ct
import numpy as np
from edgefollow.baselines.plants import (
    ARM_DENOMINATOR,
    ARM_NUMERATOR,
    CONTROL_PERIOD_S,
    TOTAL_STIFFNESS_N_PER_M,
    FloatArray,
)
from edgefollow.baselines.policies import BatchedController, env_config
from edgefollow.baselines.stability import closed_loop_poles, max_stable_gain, small_gain_bound

#: Inner position-tracking gain alpha (dimensionless, 0 < alpha <= 1): poles of T_in at |z| = sqrt(alpha/2).
TRACKING_GAIN = 1.0
#: Fraction of the small-gain bound (27) used for h (dimensionless, < 1 keeps a margin).
BOUND_FRACTION = 0.8
#: Integral time T_i (s) of the compliance's slow integral part (None: a constant compliance).
INTEGRAL_TIME_S = 0.2


def tracking_filter(alpha: float = TRACKING_GAIN, period: float = CONTROL_PERIOD_S) -> ct.TransferFunction:
    """T_in(z) from p_des to the integrator's position command (see module docstring)."""
    if not 0.0 < alpha <= 1.0:
        raise ValueError(f"alpha: expected a tracking gain in (0, 1], got {alpha!r}")
    return ct.tf([alpha / 2, alpha / 2, 0.0], [1.0, -(1.0 - alpha / 2), alpha / 2], period)


def positioning_system(alpha: float = TRACKING_GAIN) -> ct.TransferFunction:
    """G'(z) = T_in(z) G(z): commanded position -> arm position, Yong eq. (15) behind the inner law."""
    arm = ct.tf(ARM_NUMERATOR[1:], ARM_DENOMINATOR, CONTROL_PERIOD_S)  # eq. (15) in positive powers of z
    return tracking_filter(alpha) * arm


def compliance_compensator(h: float, integral_time: float | None) -> ct.TransferFunction:
    """H(z) = h (1 + (T / T_i) z / (z - 1)), or the constant h (m/N)."""
    if integral_time is None:
        return ct.tf([h], [1.0], CONTROL_PERIOD_S)
    if not integral_time > 0:
        raise ValueError(f"integral_time: expected a positive time in s (or None), got {integral_time!r}")
    ratio = CONTROL_PERIOD_S / integral_time
    return ct.tf([h * (1.0 + ratio), -h], [1.0, -1.0], CONTROL_PERIOD_S)


def compliance_bounds(stiffness: float, alpha: float = TRACKING_GAIN) -> tuple[float, float]:
    """(small-gain bound (27), exact root-locus bound) on h in m/N for environment stiffness E (N/m)."""
    if not (np.isfinite(stiffness) and stiffness > 0):
        raise ValueError(f"stiffness: expected a positive stiffness in N/m, got {stiffness!r}")
    g = positioning_system(alpha)
    s = ct.tf([0.0], [1.0], CONTROL_PERIOD_S)
    return small_gain_bound(g, s, stiffness), max_stable_gain(g, s, stiffness)


class ComplianceController(BatchedController):
    """e = r - h f with r from the contour (the preview's first entry); see the module docstring.

    Args:
        env: the env (its config gives f_d, T, N_p and the actuator limit).
        design_stiffness: E (N/m) the compliance is designed for (default: Yong's K_t = 13,850 N/m).
        compliance: h (m/N); default ``bound_fraction`` times the small-gain bound for ``design_stiffness``.
        bound_fraction: fraction of the bound (27) used when ``compliance`` is not given.
        alpha: inner tracking gain.
        integral_time: T_i (s) of the slow integral part, or None for a constant compliance.
        check_stability: refuse a design whose closed loop at ``design_stiffness`` is unstable (the
            stability study turns this off to simulate beyond the bound).
    """

    def __init__(
        self,
        env: Any,
        design_stiffness: float | None = None,
        compliance: float | None = None,
        bound_fraction: float = BOUND_FRACTION,
        alpha: float = TRACKING_GAIN,
        integral_time: float | None = INTEGRAL_TIME_S,
        check_stability: bool = True,
    ) -> None:
        super().__init__(env)
        config = env_config(env)
        if config.bias_force_range is not None:
            raise ValueError(
                f"bias_force_range: the compliance controller regulates the env's fixed bias_force (its reference "
                f"r, Kazerooni eq. (13)), got a range {config.bias_force_range!r} drawn per episode; give the env "
                "a fixed bias_force"
            )
        self.stiffness = float(design_stiffness if design_stiffness is not None else TOTAL_STIFFNESS_N_PER_M)
        self.bounds = compliance_bounds(self.stiffness, alpha)
        if not 0.0 < bound_fraction:
            raise ValueError(f"bound_fraction: expected a positive fraction of the bound, got {bound_fraction!r}")
        self.h = float(compliance) if compliance is not None else bound_fraction * self.bounds[0]
        if not (np.isfinite(self.h) and self.h > 0):
            raise ValueError(f"compliance: expected a positive compliance in m/N, got {compliance!r}")
        self.alpha, self.bias, self.period = alpha, config.bias_force, config.period
        self.integral_gain = 0.0 if integral_time is None else self.h / integral_time  # m/(N s)
        zero = ct.tf([0.0], [1.0], CONTROL_PERIOD_S)
        compensator = compliance_compensator(self.h, integral_time)
        self.poles = closed_loop_poles(positioning_system(alpha), zero, self.stiffness, compensator)
        if check_stability and np.max(np.abs(self.poles)) >= 1.0:
            raise ValueError(
                f"compliance: h = {self.h:.3e} m/N with integral_time = {integral_time} s is unstable at "
                f"E = {self.stiffness} N/m (closed-loop poles up to |z| = {np.max(np.abs(self.poles)):.3f})"
            )

    def _allocate(self, num_envs: int) -> None:
        self.pc = np.zeros(num_envs)  # commanded normal position relative to the current contact, m (inward)
        self.v_prev = np.zeros(num_envs)  # m/s
        self.edge_step = np.zeros(num_envs)  # predicted inward edge motion over the last step, m
        self.integral = np.zeros(num_envs)  # sum of T (f_d - f), N s
        self.fresh = np.ones(num_envs, dtype=bool)

    def _reset_rows(self, rows: np.ndarray) -> None:
        self.v_prev[rows] = self.edge_step[rows] = self.integral[rows] = 0.0
        self.fresh[rows] = True

    def _command(self, parts: dict[str, np.ndarray]) -> FloatArray:
        force = parts["force_error"][:, 0] + self.bias  # f(k), N
        # At rest the command equals the arm position: penetration f / E.
        self.pc = np.where(self.fresh, force / self.stiffness, self.pc - self.edge_step)
        self.fresh[:] = False
        ahead = parts["preview"][:, 0] / self.stiffness if parts["preview"].shape[1] else np.zeros_like(force)
        self.integral = self.integral + self.period * (self.bias - force)
        # e = r - H f with r = x0 + f_d (1/E + h); the integral part of H acts on f - f_d.
        r = ahead + self.bias * (1.0 / self.stiffness + self.h)
        target = r - self.h * force + self.integral_gain * self.integral
        self._ahead = ahead
        return self.alpha * (target - self.pc) / self.period

    def _apply(self, parts: dict[str, np.ndarray], v_n: FloatArray) -> None:
        self.pc = self.pc + 0.5 * self.period * (v_n + self.v_prev)  # the integrator (Tustin)
        self.v_prev = np.array(v_n, dtype=float)
        self.edge_step = self._ahead
