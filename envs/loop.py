"""The edge-following loop of Yong §2.2 (Fig. 2): Tustin integrator, arm dynamics G(z), constraint frame.

Per control period k (docs/design.md §1): the normal velocity command v_n(k) and the commanded tangential
speed v_d form the Cartesian velocity command ``v = -v_n n + v_d t`` in the force-estimated constraint
frame ``R = [n t]``; the Tustin integrator (T/2)(z+1)/(z-1) turns it into a position command p_c(k);
the closed-loop arm dynamics G(z) of Yong eq. (15), identical on x and y, move the arm to p_a(k+1).
G(z) carries the loop's only delay (one sample), so the force returned at the end of period k is
f(k+1) and the transfer from v_n(k) to it is K_t * (T/2)(z+1)/(z-1) * z G(z).
"""

from __future__ import annotations

import math

from edgefollow.envs.constants import (
    ARM_FEEDBACK_COEFFICIENTS,
    ARM_GAIN,
    ARM_NUMERATOR_COEFFICIENTS,
    CONTROL_PERIOD_S,
    TOTAL_STIFFNESS_N_PER_M,
)

__all__ = [
    "ARM_FEEDBACK_COEFFICIENTS",
    "ARM_GAIN",
    "ARM_NUMERATOR_COEFFICIENTS",
    "CONTROL_PERIOD_S",
    "TOTAL_STIFFNESS_N_PER_M",
    "ArmChannel",
]


class ArmChannel:
    """Tustin integrator followed by G(z) on one Cartesian axis (positions relative to a fixed origin, m).

    The paper's printed coefficients give a DC gain of 1.00005 rather than exactly 1; positions are kept
    relative to the episode's start point so the mismatch only scales displacements (< 1e-4 relative).
    """

    __slots__ = ("pc0", "pc1", "pc2", "pa0", "pa1", "pa2", "v_prev", "half_period")

    def __init__(self, period: float = CONTROL_PERIOD_S) -> None:
        self.half_period = 0.5 * period
        self.reset()

    def reset(self) -> None:
        """At rest at the origin."""
        self.pc0 = self.pc1 = self.pc2 = 0.0  # p_c(k-1), p_c(k-2), p_c(k-3)
        self.pa0 = self.pa1 = self.pa2 = 0.0  # p_a(k), p_a(k-1), p_a(k-2)
        self.v_prev = 0.0

    def step(self, v: float) -> float:
        """Apply velocity command v(k) (m/s); return the arm position p_a(k+1) (m)."""
        pc = self.pc0 + self.half_period * (v + self.v_prev)  # Tustin: p_c(k)
        a, b = ARM_FEEDBACK_COEFFICIENTS, ARM_NUMERATOR_COEFFICIENTS  # A1..A3 and (1, B2, B3) of eq. (15)
        pa = (
            a[0] * self.pa0
            + a[1] * self.pa1
            + a[2] * self.pa2
            + ARM_GAIN * (b[0] * pc + b[1] * self.pc0 + b[2] * self.pc1)
        )  # Yong eq. (15), one-sample delay
        self.pc2, self.pc1, self.pc0 = self.pc1, self.pc0, pc
        self.pa2, self.pa1, self.pa0 = self.pa1, self.pa0, pa
        self.v_prev = v
        return pa


def constraint_frame(fx: float, fy: float, previous: tuple[float, float], min_force: float) -> tuple[float, float]:
    """The constraint-frame normal n = F / |F| (Yong §2.2); kept from ``previous`` when |F| < ``min_force``.

    The tangent is t = rot90(n) = (-n_y, n_x) (Yong §2.2).
    """
    f = math.hypot(fx, fy)
    if f < min_force:
        return previous
    return fx / f, fy / f
