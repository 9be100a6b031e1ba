"""Yong's loop as printed: the control period T, the total stiffness K_t, G(z) (eq. 15) and H(z) (eq. 17).

Each is defined here once; the env's loop (:mod:`edgefollow.envs.loop`), its backends and the
controllers' designs (:mod:`edgefollow.baselines.plants`) import them. SI units.
"""

from __future__ import annotations

#: Control period T (s), Yong §2.2: 28 ms (35 Hz, the VAL-II real-time path).
CONTROL_PERIOD_S: float = 0.028
#: Total stiffness K_t of arm and workpiece (N/m), Yong §4.1, eq. (16).
TOTAL_STIFFNESS_N_PER_M: float = 13850.0

#: Yong eq. (15): G(z) = ARM_GAIN (z^-1 + B2 z^-2 + B3 z^-3) / (1 - A1 z^-1 - A2 z^-2 - A3 z^-3),
#: position command -> arm position (m/m), the same on x and y.
ARM_GAIN: float = 0.003343
#: Eq. (15)'s numerator coefficients of z^-1, z^-2, z^-3, before ``ARM_GAIN``: (1, B2, B3).
ARM_NUMERATOR_COEFFICIENTS: tuple[float, float, float] = (1.0, 20.6890, 157.1410)
#: Eq. (15)'s feedback coefficients A1, A2, A3 of z^-1, z^-2, z^-3 (the denominator is 1 - A1 z^-1 - ...).
ARM_FEEDBACK_COEFFICIENTS: tuple[float, float, float] = (0.2810, 0.0349, 0.0863)

#: Yong eq. (17): the lead compensator H(z) = LEAD_GAIN (z - LEAD_ZERO) / (z - LEAD_POLE), force error (N)
#: -> normal velocity (m/s). Its gain in (m/s)/N:
LEAD_GAIN_M_PER_S_PER_N: float = 2.058e-3
#: Zero of H(z), placed on a pole of G(z) to cancel it.
LEAD_ZERO: float = 0.5890
#: Pole of H(z).
LEAD_POLE: float = -0.5650

#: Coulomb friction coefficient mu of the contact (dimensionless). Not printed by Yong: the one number
#: calibrated, on the standard controller's straight-edge speed (docs/design.md §1).
DEFAULT_FRICTION: float = 0.07
