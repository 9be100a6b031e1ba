"""Plant models of Yong's edge-following loop, derived from the published transfer functions.

Conventions: a transfer function "in z^-1" is a pair ``(num, den)`` of coefficient arrays in
ascending powers of z^-1 starting at z^0, ``den[0] != 0``; the arm model G(z) of Yong eq. (15) is
``num = 0.003343 * [0, 1, 20.6890, 157.1410]``, ``den = [1, -0.2810, -0.0349, -0.0863]``.

The only numbers typed here are the paper's inputs: G(z) (eq. 15), H(z) (eq. 17), the total
stiffness K_t (§4.1) and the control period T (§2.2). Everything else, in particular the
state-space matrices of Appendix A, is derived.

Known deviation: Γ of (A.1)/(A.3) equals the derived Γ up to one common factor 0.99991. The gain of
G printed in eq. (15), 0.003343, has four significant digits; the Γ printed in Appendix A implies
0.0033427, inside that rounding interval. Φ is reproduced to every printed digit.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, TypeAlias

import numpy as np
from edgefollow.envs.constants import (
    ARM_FEEDBACK_COEFFICIENTS,
    ARM_GAIN,
    ARM_NUMERATOR_COEFFICIENTS,
    CONTROL_PERIOD_S,
    LEAD_GAIN_M_PER_S_PER_N,
    LEAD_POLE,
    LEAD_ZERO,
    TOTAL_STIFFNESS_N_PER_M,
)
from numpy.typing import ArrayLike, NDArray

if TYPE_CHECKING:  # python-control is slow to import: the functions that need it import it
    import control

FloatArray = NDArray[np.float64]

__all__ = [  # the printed loop, defined in the envs layer and used by every design here
    "ARM_GAIN",
    "CONTROL_PERIOD_S",
    "LEAD_GAIN_M_PER_S_PER_N",
    "LEAD_POLE",
    "LEAD_ZERO",
    "TOTAL_STIFFNESS_N_PER_M",
]

ARM_GAIN_ROUNDING: float = 0.5e-6
"""Half a unit of the last printed digit of ``ARM_GAIN``: eq. (15) only fixes it to ±this."""

ARM_NUMERATOR: FloatArray = ARM_GAIN * np.array([0.0, *ARM_NUMERATOR_COEFFICIENTS])
"""Numerator of G(z) in ascending powers of z^-1 (Yong eq. 15); position command -> position."""

ARM_DENOMINATOR: FloatArray = np.array([1.0, *(-a for a in ARM_FEEDBACK_COEFFICIENTS)])
"""Denominator of G(z) in ascending powers of z^-1 (Yong eq. 15)."""

LEAD_GAIN_ROUNDING: float = 0.5e-6
"""Half a unit in the last printed digit of the lead gain 2.058e-3 of eq. (17)."""

CANCELLATION_TOLERANCE: float = 1e-3
"""A pole and a zero closer than this in the z-plane are cancelled (dimensionless)."""

STABILITY_MARGIN: float = 1e-9
"""Poles of an identified G must satisfy |p| < 1 - STABILITY_MARGIN."""


ArmModel: TypeAlias = "control.TransferFunction | tuple[ArrayLike, ArrayLike]"
"""An identified G(z): a discrete python-control ``TransferFunction`` or ``(num, den)`` in z^-1."""


@dataclass(frozen=True)
class PlantModel:
    """Discrete SISO plant x(k+1) = Φ x(k) + Γ u(k), y(k) = H x(k) (Yong eq. 1).

    Attributes:
        Phi: (n, n) system matrix, observable canonical form (Appendix A layout).
        Gamma: (n, 1) input vector.
        H: (1, n) output row ``[1, 0, ..., 0]``.
        period: Sample period in s.
        ss: The same model as a python-control ``StateSpace`` with ``dt = period``.
    """

    Phi: FloatArray
    Gamma: FloatArray
    H: FloatArray
    period: float
    ss: control.StateSpace

    @property
    def order(self) -> int:
        """Number of states n."""
        return int(self.Phi.shape[0])


def observable_canonical_form(num: ArrayLike, den: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Realize a strictly proper b(z^-1)/a(z^-1) in the observable canonical form of Appendix A.

    Φ has -a_1..-a_n in its first column and ones on the super-diagonal, Γ = [b_1 .. b_n]^T,
    H = [1 0 ... 0]; then y(k) = -Σ a_i y(k-i) + Σ b_i u(k-i).

    Args:
        num: b_0..b_m in ascending powers of z^-1, with b_0 = 0 (one-sample delay), m <= n.
        den: a_0..a_n in ascending powers of z^-1, a_0 != 0 (normalized to 1 here).

    Returns:
        ``(Phi, Gamma, H)`` with shapes (n, n), (n, 1), (1, n).

    Raises:
        ValueError: If the coefficients are malformed or the transfer function is not strictly proper.
    """
    b, a = _check_coefficients("num", num), _check_coefficients("den", den)
    if a[0] == 0.0:
        raise ValueError(f"den: expected a nonzero leading coefficient a_0, got den[0] = {a[0]}")
    b, a = b / a[0], a / a[0]
    n = a.size - 1
    if n < 1 or b.size > n + 1:
        raise ValueError(f"num/den: expected len(num) <= len(den) and len(den) >= 2, got {b.size}, {a.size}")
    if b[0] != 0.0:
        raise ValueError(f"num: expected b_0 = 0 (strictly proper, one-sample delay), got {b[0]}")
    gamma = np.zeros(n)
    gamma[: b.size - 1] = b[1:]
    phi = np.zeros((n, n))
    phi[:, 0] = -a[1:]
    phi[:-1, 1:] = np.eye(n - 1)
    h = np.zeros((1, n))
    h[0, 0] = 1.0
    return phi, gamma.reshape(n, 1), h


def arm_model(
    G: ArmModel | None = None,
) -> tuple[FloatArray, FloatArray]:
    """Validate an identified arm model G(z) and return it as ``(num, den)`` in z^-1.

    Args:
        G: ``None`` for Yong eq. (15); a discrete SISO python-control ``TransferFunction`` with
            ``dt == CONTROL_PERIOD_S``; or ``(num, den)`` in ascending powers of z^-1.

    Returns:
        ``(num, den)`` in ascending powers of z^-1 with ``den[0] == 1``.

    Raises:
        ValueError: If G is not discrete with the right dt, not SISO, not strictly proper,
            has non-finite coefficients or a pole on or outside the unit circle.
    """
    if G is None:
        return ARM_NUMERATOR.copy(), ARM_DENOMINATOR.copy()
    import control

    if isinstance(G, control.TransferFunction):
        num, den = _tf_to_inverse_powers(G)
    elif isinstance(G, tuple) and len(G) == 2:
        num, den = _check_coefficients("G num", G[0]), _check_coefficients("G den", G[1])
    else:
        raise ValueError(f"G: expected a control.TransferFunction or a (num, den) tuple, got {type(G).__name__}")
    if den[0] == 0.0:
        raise ValueError(f"G: expected den[0] != 0 (coefficient of z^0), got {den[0]}")
    num, den = num / den[0], den / den[0]
    if num.size > den.size or num[0] != 0.0:
        raise ValueError(f"G: expected a strictly proper model (num[0] = 0, len(num) <= len(den)), got num={num}")
    poles = np.roots(den)
    if poles.size and np.max(np.abs(poles)) >= 1.0 - STABILITY_MARGIN:
        raise ValueError(f"G: expected a stable model (all |poles| < 1), got |poles| = {np.abs(poles)}")
    return num, den


def fep_plant(
    G: ArmModel | None = None,
    H: tuple[float, float, float] = (LEAD_GAIN_M_PER_S_PER_N, LEAD_ZERO, LEAD_POLE),
    stiffness: float = TOTAL_STIFFNESS_N_PER_M,
    period: float = CONTROL_PERIOD_S,
) -> PlantModel:
    """FEP plant: Tustin integrator · K_t · H(z) · G(z), the forward path of Fig. 2 (Yong §4.2).

    Units: u is a force-error correction in N fed into H(z); y is the normal contact force in N.
    H's zero cancels G's pole at 0.589 (|difference| < ``CANCELLATION_TOLERANCE``), leaving the four
    states of (A.1).

    Args:
        G: Arm model, see :func:`arm_model`.
        H: Lead compensator ``(gain in (m/s)/N, zero, pole)`` of Yong eq. (17).
        stiffness: Total stiffness K_t in N/m.
        period: Control period T in s.

    Returns:
        The plant of (A.1).
    """
    gain, zero, pole = _check_lead(H)
    num, den = arm_model(G)
    _check_positive("stiffness", stiffness)
    # Yong Fig. 2: force error -> H(z) -> (T/2)(z+1)/(z-1) -> G(z) -> K_t.
    num = np.convolve(np.convolve(num, [1.0, 1.0]), [1.0, -zero]) * (0.5 * period * stiffness * gain)
    den = np.convolve(np.convolve(den, [1.0, -1.0]), [1.0, -pole])
    return _plant_from_tf(*cancel_pole_zero(num, den), period=period)


def fdp_plant(
    G: ArmModel | None = None,
    period: float = CONTROL_PERIOD_S,
) -> PlantModel:
    """FDP plant: Tustin integrator · G(z), robot and workpiece only (Yong §4.2, (A.3)).

    Units: (A.3)'s Γ carries no K_t, and the cost e = y - x_p needs y in the units of the preview
    x_p, which eq. (2) makes a force (K_t times a position). So u = K_t·v_n is a force rate in N/s
    and y = K_t·(tool position) is a force in N; the normal velocity command is v_n = u / K_t in m/s.
    (Scaling u and y by the same K_t leaves ρ_c = Q/R and the gains unchanged, so reading u in m/s
    and y, x_p in m gives the same K, K_p.)

    Args:
        G: Arm model, see :func:`arm_model`.
        period: Control period T in s.

    Returns:
        The plant of (A.3).
    """
    num, den = arm_model(G)
    # Yong eq. (15) and §2.2: (T/2)(1 + z^-1)/(1 - z^-1) · G(z^-1).
    num = np.convolve(num, [1.0, 1.0]) * (0.5 * period)
    den = np.convolve(den, [1.0, -1.0])
    return _plant_from_tf(*cancel_pole_zero(num, den), period=period)


def cancel_pole_zero(
    num: ArrayLike, den: ArrayLike, tolerance: float = CANCELLATION_TOLERANCE
) -> tuple[FloatArray, FloatArray]:
    """Cancel pole/zero pairs closer than ``tolerance`` in b(z^-1)/a(z^-1), keeping the leading gain.

    Args:
        num: Numerator, ascending powers of z^-1, ``num[0] = 0`` allowed.
        den: Denominator, ascending powers of z^-1, ``den[0] = 1``.
        tolerance: Largest z-plane distance of a cancelled pair (dimensionless).

    Returns:
        ``(num, den)`` of the reduced model; unchanged arrays if nothing cancels.
    """
    b, a = np.asarray(num, float), np.asarray(den, float)
    delay = int(np.argmax(b != 0.0))
    zeros, poles = list(np.roots(b[delay:])), list(np.roots(a))
    cancelled = False
    for z in list(zeros):
        dist = [abs(z - p) for p in poles]
        if dist and min(dist) < tolerance:
            zeros.remove(z)
            poles.pop(int(np.argmin(dist)))
            cancelled = True
    if not cancelled:
        return b, a
    b_new = np.concatenate([np.zeros(delay), b[delay] * np.real(np.poly(zeros))])
    return b_new, np.real(np.poly(poles)) * a[0]


def _plant_from_tf(num: FloatArray, den: FloatArray, period: float) -> PlantModel:
    import control

    phi, gamma, h = observable_canonical_form(num, den)
    ss = control.ss(phi, gamma, h, np.zeros((1, 1)), period)
    return PlantModel(Phi=phi, Gamma=gamma, H=h, period=period, ss=ss)


def _tf_to_inverse_powers(G: control.TransferFunction) -> tuple[FloatArray, FloatArray]:
    if not G.isdtime(strict=True):
        raise ValueError(f"G: expected a discrete-time TransferFunction (dt = {CONTROL_PERIOD_S} s), got dt={G.dt}")
    if not np.isclose(float(G.dt), CONTROL_PERIOD_S, rtol=1e-9, atol=0.0):
        raise ValueError(f"G: expected dt = {CONTROL_PERIOD_S} s (Yong's T), got dt = {G.dt}")
    if G.ninputs != 1 or G.noutputs != 1:
        raise ValueError(f"G: expected a SISO TransferFunction, got {G.noutputs}x{G.ninputs}")
    num_z = _check_coefficients("G num", G.num_array[0, 0] if hasattr(G, "num_array") else G.num[0][0])
    den_z = _check_coefficients("G den", G.den_array[0, 0] if hasattr(G, "den_array") else G.den[0][0])
    if num_z.size > den_z.size:
        raise ValueError(f"G: expected a proper model (deg num <= deg den), got {num_z.size - 1} > {den_z.size - 1}")
    # Descending powers of z -> ascending powers of z^-1: pad the numerator to the denominator degree.
    return np.concatenate([np.zeros(den_z.size - num_z.size), num_z]), den_z


def _check_coefficients(name: str, coefficients: ArrayLike) -> FloatArray:
    arr = np.asarray(coefficients, dtype=float)
    if arr.ndim != 1 or arr.size == 0:
        raise ValueError(f"{name}: expected a non-empty 1-D coefficient array, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name}: expected finite coefficients, got {arr}")
    return arr


def _check_positive(name: str, value: float) -> None:
    if not (np.isfinite(value) and value > 0.0):
        raise ValueError(f"{name}: expected a finite positive number, got {value}")


def _check_lead(H: tuple[float, float, float]) -> tuple[float, float, float]:
    if not (isinstance(H, tuple) and len(H) == 3):
        raise ValueError(f"H: expected a (gain, zero, pole) tuple as in Yong eq. (17), got {H!r}")
    gain, zero, pole = (float(v) for v in H)
    _check_positive("H gain", gain)
    if not (np.isfinite(zero) and np.isfinite(pole) and abs(pole) < 1.0):
        raise ValueError(f"H: expected a finite zero and a stable pole (|pole| < 1), got zero={zero}, pole={pole}")
    return gain, zero, pole
