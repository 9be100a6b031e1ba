"""LQ preview control and steady-state Kalman filter design of Yong §3 (eqs. 4-14).

Model and sign convention (Yong eqs. 1, 5-7)::

    x(k+1) = Φ x(k) + Γ u(k),   e(k) = H x(k) - x_p(k),
    u(k)   = -K x(k) - K_p x̄_p(k),   x̄_p(k) = [x_p(k+1) ... x_p(k+N_p)]^T,
    J      = Σ_k Q e(k)^2 + R u(k)^2,   ρ_c = Q / R,   R = 1 here (gains depend on ρ_c only).

e and x_p are forces in N (eq. 2); the units of u are those of the plant (see
:mod:`edgefollow.baselines.plants`). The estimator is the filter form of eqs. (13)-(14):
x̂(k) = x̄(k) + L (e(k) - H x̄(k)), x̄(k+1) = Φ x̂(k) + Γ u(k).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from numbers import Integral

import numpy as np
from edgefollow.baselines.plants import ArmModel, FloatArray, PlantModel, fdp_plant, fep_plant
from numpy.typing import ArrayLike

# python-control and SciPy are slow to import (docs/performance.md#design-measurements-behind-the-code), so the
# functions that compute a design import them, and importing the controllers (and the CLI's usage errors)
# stays fast.

FEP_WEIGHT_RATIO: float = 45.7
"""ρ_c = Q/R of the FEP design (Yong §4.2)."""

FDP_WEIGHT_RATIO: float = 17370.0
"""ρ_c = Q/R of the FDP design (Yong §4.2)."""

DEFAULT_PREVIEW_STEPS: int = 5
"""N_p that worked best on the robot (Yong §4.2)."""

CONTROL_WEIGHT: float = 1.0
"""R of the cost; Q = ρ_c · R. Scales S only, not K or K_p."""

MEASUREMENT_NOISE_VARIANCE_N2: float = 1.0
"""r, the variance of the force measurement noise in N^2 (only q/r matters for L)."""

FEP_NOISE_RATIO: float = 8.0
"""q/r of the FEP Kalman filter: process noise Γ w, var(w) = q, enters at the plant input u.

Covariance choice, not a gain: ``fit_noise_ratio(fep_plant(), L of (A.2))`` gives 8.0017, and
q/r = 8.0 reproduces (A.2)'s L to within 4e-4.
"""

FDP_NOISE_RATIO: float = 947.5
"""q/r of the FDP Kalman filter, same structure (noise at u, units (N/s)^2 / N^2).

``fit_noise_ratio(fdp_plant(), L of (A.4))`` gives 947.53; L then matches (A.4) to within 7e-4.
"""

NOISE_RATIO_SEARCH_LOG10: tuple[float, float] = (-6.0, 8.0)
"""Bracket of log10(q/r) searched by :func:`fit_noise_ratio`."""

NOISE_RATIO_XTOL_LOG10: float = 1e-10
"""Tolerance on log10(q/r) of the 1-D search."""

STEIN_SOLVABILITY_MARGIN: float = 1e-9
"""S12's Stein equation needs |λ_i(Φ-ΓK) λ_j(Φ̃)| < 1 - margin (Yong §3, ref. 13)."""


@dataclass(frozen=True)
class PreviewDesign:
    """Result of an LQ preview design (Yong eqs. 7-14).

    Attributes:
        K: (n,) state-feedback gain, eq. (8).
        Kp: (N_p,) preview gains on x̄_p(k) = [x_p(k+1) .. x_p(k+N_p)], eq. (9) without its leading 0.
        L: (n,) filter-form Kalman gain, eq. (13).
        Phi, Gamma, H: Plant matrices (n, n), (n, 1), (1, n) of eq. (1).
        rho: ρ_c = Q/R.
        preview_steps: N_p.
        noise_ratio: q/r of the Kalman filter (process noise enters through Γ).
        S11: (n, n) plant block of the Riccati solution of eq. (10), for R = 1.
        S12: (n, N_p+1) plant-preview block of eq. (10)-(11).
        P: (n, n) a-priori error covariance of x̄, for r = 1.
        regulator_poles: Eigenvalues of Φ - ΓK.
        estimator_poles: Eigenvalues of Φ - ΦLH (error dynamics of x̄).
        closed_loop_poles: Both sets (separation principle).
    """

    K: FloatArray
    Kp: FloatArray
    L: FloatArray
    Phi: FloatArray
    Gamma: FloatArray
    H: FloatArray
    rho: float
    preview_steps: int
    noise_ratio: float
    S11: FloatArray
    S12: FloatArray
    P: FloatArray
    regulator_poles: np.ndarray
    estimator_poles: np.ndarray
    closed_loop_poles: np.ndarray


def preview_shift_matrix(preview_steps: int) -> FloatArray:
    """Φ̃ of Yong eq. (4): shift register on [x_p(k) .. x_p(k+N_p)], last row extrapolates linearly.

    For N_p = 0 the window holds x_p(k) only and Φ̃ = [1] (hold); it does not enter any gain.
    """
    size = _check_steps(preview_steps) + 1
    phi_t = np.zeros((size, size))
    phi_t[:-1, 1:] = np.eye(size - 1)
    if size == 1:
        phi_t[0, 0] = 1.0
    else:
        # x_p(k+N_p+1) = 2 x_p(k+N_p) - x_p(k+N_p-1), Yong eq. (4).
        phi_t[-1, -2:] = [-1.0, 2.0]
    return phi_t


def preview_gains(
    plant: PlantModel, rho: float, preview_steps: int
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """K, K_p, S11, S12 of Yong eqs. (8)-(11).

    (A, B) of eq. (5) is not stabilizable (Φ̃ has the eigenvalue 1 twice), so eq. (10) is solved
    by blocks: S11 from the plant DARE, S12 from the Stein equation of block (1, 2) of eq. (10),
    S12 = (Φ - ΓK)^T S12 Φ̃ - Q H^T H̃. S22 is not needed (and is unbounded for a ramp preview).
    """
    import control

    rho = _check_rho(rho)
    phi, gamma, h = plant.Phi, plant.Gamma, plant.H
    q = rho * CONTROL_WEIGHT
    s11, _, _ = control.dare(phi, gamma, q * h.T @ h, CONTROL_WEIGHT)
    s11 = 0.5 * (s11 + s11.T)
    denom = gamma.T @ s11 @ gamma + CONTROL_WEIGHT
    k = np.linalg.solve(denom, gamma.T @ s11 @ phi)  # Yong eq. (8)
    phi_t = preview_shift_matrix(preview_steps)
    s12 = _solve_stein(phi - gamma @ k, phi_t, -q * h.T @ np.eye(1, phi_t.shape[0]))
    kp_full = np.linalg.solve(denom, gamma.T @ s12 @ phi_t)  # Yong eq. (9), = [0 K_p]
    return k.ravel(), kp_full.ravel()[1:], s11, s12


def kalman_gain(plant: PlantModel, noise_ratio: float) -> tuple[FloatArray, FloatArray]:
    """Filter-form steady-state Kalman gain L of Yong eqs. (13)-(14) and its a-priori covariance P.

    Noise model: x(k+1) = Φ x + Γ (u + w), measurement e + v, var(w) = q, var(v) = r, q/r = noise_ratio.
    P solves P = Φ P Φ^T - Φ P H^T (H P H^T + r)^-1 H P Φ^T + q Γ Γ^T; L = P H^T (H P H^T + r)^-1.
    """
    import scipy.linalg

    if not (np.isfinite(noise_ratio) and noise_ratio > 0.0):
        raise ValueError(f"noise_ratio: expected a finite q/r > 0, got {noise_ratio}")
    r = MEASUREMENT_NOISE_VARIANCE_N2
    w = noise_ratio * r * (plant.Gamma @ plant.Gamma.T)
    p = scipy.linalg.solve_discrete_are(plant.Phi.T, plant.H.T, 0.5 * (w + w.T), r)
    gain = p @ plant.H.T / (plant.H @ p @ plant.H.T + r)
    return gain.ravel(), p


def fit_noise_ratio(plant: PlantModel, target_gain: ArrayLike) -> float:
    """q/r whose :func:`kalman_gain` is closest (least squares) to ``target_gain``; 1-D search in log10."""
    from scipy.optimize import minimize_scalar

    target = np.asarray(target_gain, dtype=float).ravel()
    if target.shape != (plant.order,):
        raise ValueError(f"target_gain: expected shape ({plant.order},), got {target.shape}")

    def misfit(log_ratio: float) -> float:
        return float(np.sum((kalman_gain(plant, 10.0**log_ratio)[0] - target) ** 2))

    res = minimize_scalar(
        misfit, bounds=NOISE_RATIO_SEARCH_LOG10, method="bounded", options={"xatol": NOISE_RATIO_XTOL_LOG10}
    )
    return float(10.0**res.x)


def design_preview(plant: PlantModel, rho: float, preview_steps: int, noise_ratio: float) -> PreviewDesign:
    """Full LQ preview + Kalman design for an arbitrary plant (Yong eqs. 4-14)."""
    k, kp, s11, s12 = preview_gains(plant, rho, preview_steps)
    gain, p = kalman_gain(plant, noise_ratio)
    reg = np.linalg.eigvals(plant.Phi - plant.Gamma @ k[None, :])
    est = np.linalg.eigvals(plant.Phi - plant.Phi @ gain[:, None] @ plant.H)
    return PreviewDesign(
        K=k,
        Kp=kp,
        L=gain,
        Phi=plant.Phi,
        Gamma=plant.Gamma,
        H=plant.H,
        rho=float(rho),
        preview_steps=int(preview_steps),
        noise_ratio=float(noise_ratio),
        S11=s11,
        S12=s12,
        P=p,
        regulator_poles=reg,
        estimator_poles=est,
        closed_loop_poles=np.concatenate([reg, est]),
    )


def design_fep(
    preview_steps: int = DEFAULT_PREVIEW_STEPS,
    rho: float = FEP_WEIGHT_RATIO,
    plant: PlantModel | ArmModel | None = None,
    noise_ratio: float = FEP_NOISE_RATIO,
) -> PreviewDesign:
    """FEP design (Yong §4.2, (A.1)-(A.2)).

    Args:
        preview_steps: N_p >= 0.
        rho: ρ_c = Q/R > 0.
        plant: A ``PlantModel``, an identified G(z) passed to :func:`fep_plant`, or None for eq. (15).
        noise_ratio: Kalman q/r, see ``FEP_NOISE_RATIO``.

    Returns:
        The design; K, K_p, L reproduce (A.2) to ±0.001 for the defaults.
    """
    return design_preview(_check_plant(plant, fep_plant), rho, preview_steps, noise_ratio)


def design_fdp(
    preview_steps: int = DEFAULT_PREVIEW_STEPS,
    rho: float = FDP_WEIGHT_RATIO,
    plant: PlantModel | ArmModel | None = None,
    noise_ratio: float = FDP_NOISE_RATIO,
) -> PreviewDesign:
    """FDP design (Yong §4.2, (A.3)-(A.4)).

    Args:
        preview_steps: N_p >= 0.
        rho: ρ_c = Q/R > 0, in (s^-1)^2 for u in N/s and e in N.
        plant: A ``PlantModel``, an identified G(z) passed to :func:`fdp_plant`, or None for eq. (15).
        noise_ratio: Kalman q/r, see ``FDP_NOISE_RATIO``.

    Returns:
        The design. From eq. (15) K is ~4e-3 (5e-5 relative) below (A.4): the gain of G is printed
        to 4 digits (see :mod:`edgefollow.baselines.plants`); from (A.3) as printed it matches to ±0.001.
    """
    return design_preview(_check_plant(plant, fdp_plant), rho, preview_steps, noise_ratio)


def _solve_stein(a: FloatArray, b: FloatArray, c: FloatArray) -> FloatArray:
    """X = a^T X b + c by vectorization: (I - b^T ⊗ a^T) vec X = vec c."""
    products = np.abs(np.outer(np.linalg.eigvals(a), np.linalg.eigvals(b)))
    if products.max() >= 1.0 - STEIN_SOLVABILITY_MARGIN:
        raise ValueError(f"plant: closed loop too slow for preview, max |λ(Φ-ΓK) λ(Φ̃)| = {products.max():.6g} >= 1")
    n, m = c.shape
    lhs = np.eye(n * m) - np.kron(b.T, a.T)
    return np.linalg.solve(lhs, c.reshape(-1, order="F")).reshape(n, m, order="F")


def _check_steps(preview_steps: int) -> int:
    if isinstance(preview_steps, bool) or not isinstance(preview_steps, Integral) or preview_steps < 0:
        raise ValueError(f"preview_steps: expected an integer N_p >= 0, got {preview_steps!r}")
    return int(preview_steps)


def _check_rho(rho: float) -> float:
    if isinstance(rho, bool) or not isinstance(rho, int | float) or not (np.isfinite(rho) and rho > 0.0):
        raise ValueError(f"rho: expected a finite weight ratio Q/R > 0, got {rho!r}")
    return float(rho)


def _check_plant(plant: PlantModel | ArmModel | None, build: Callable[..., PlantModel]) -> PlantModel:
    import control

    if plant is None or isinstance(plant, control.TransferFunction | tuple):
        plant = build(G=plant)  # an identified G(z), validated by plants.arm_model
    if not isinstance(plant, PlantModel):
        raise ValueError(
            "plant: expected a PlantModel, an identified G(z) (TransferFunction or (num, den)) or None, "
            f"got {type(plant).__name__}"
        )
    _check_controllable(plant)
    return plant


def _check_controllable(plant: PlantModel) -> None:
    import control

    ctrb = control.ctrb(plant.Phi, plant.Gamma)
    if np.linalg.matrix_rank(ctrb) < plant.order:
        raise ValueError(f"plant: expected (Φ, Γ) controllable (Yong §3), got rank {np.linalg.matrix_rank(ctrb)}")
