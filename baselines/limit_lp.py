"""The clairvoyant speed limit of a contour: a linear feasibility problem on the paper's linear loop.

The loop (docs/design.md §1 and §6) in FDP's units (:func:`~edgefollow.baselines.plants.fdp_plant`): the
state x(k) of the Tustin integrator · G(z) (Yong (A.3)) is driven by u(k) - u_d, u = K_t v_n in N/s and
u_d = K_t v_d μ/√(1+μ²) the friction drift (the force-estimated frame is tilted by atan μ, so travelling
along its tangent leaks v_d sin(atan μ) away from the edge); the force error is

    e(k) = H x(k) - X(k),    X(k) = Σ_{j<k} x_p(j+1 | j),                           (Yong eqs. 1, 2)

X the workpiece along the whole contour in the fixed origin of the start: the sum of the one-step geometry
previews met by a tool that holds the bias force exactly (:func:`geometry_disturbance`). A command sequence
u(0..N-1) is admissible when the contour is finished in N periods with

    min_force/c - f_d <= e(k) <= max_force/c - f_d,  k = 1..N-1,     |u(k)| <= K_t v_max,  k = 0..N-1

with c = √(1+μ²): the sensor reads the friction force too, |F| = c (f_d + e)

(the last period's force is not checked: the env reports success first). The LP maximizes the margin m by
which every e(k) clears the band (a Chebyshev centre, so that the certificate replays with room to spare);
the speed is admissible iff m >= 0. :func:`clairvoyant_limit` bisects the speed to the grid's resolution.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from edgefollow.baselines.plants import FloatArray, PlantModel, fdp_plant
from edgefollow.envs.config import EnvConfig
from edgefollow.envs.contours import Contour
from edgefollow.envs.episode import END_MARGIN_M, START_OFFSET_M

MAX_PERIODS: int = 20000
"""Most periods a contour may take (a 0.3 m Random contour at 1 mm/s takes ~10,700)."""


@dataclass(frozen=True)
class LimitProblem:
    """One contour at one speed: the disturbance and the bounds of the LP (SI units, FDP's u in N/s)."""

    speed: float  # m/s, v_d
    workpiece: FloatArray  # (N,) X(k), k = 0..N-1, N
    drift: float  # u_d, N/s
    band: tuple[float, float]  # (lower, upper) bound on e, N
    u_max: float  # N/s

    @property
    def periods(self) -> int:
        """N, the periods to finish the contour."""
        return int(self.workpiece.size)


@dataclass(frozen=True)
class LimitSolution:
    """The LP's answer: the margin m (N, >= 0 iff admissible), the commands and the predicted force errors."""

    margin: float
    u: FloatArray  # (N,) N/s
    force_error: FloatArray  # (N,) e(1..N), N

    @property
    def feasible(self) -> bool:
        """Whether the speed is admissible (m >= 0)."""
        return self.margin >= 0.0


def geometry_disturbance(contour: Contour, config: EnvConfig, speed: float) -> FloatArray:
    """X(k), k = 0..N-1 (N): the workpiece met by a tool that holds f_d while it follows ``contour``.

    Per period the engagement change the tangential command alone causes, x_p(k+1|k) = K_t (p(c_k) - p(c_k +
    Δ_k)) (the geometry preview of Yong eq. 2 one step ahead): Δ_k is the arm's displacement in period k under
    the commands v_d t_j, j <= k, t_j the true edge tangent at the tool centre c_j, through the Tustin
    integrator and G(z) on each axis. The arm lags: it starts at rest, and after a turn of the edge it still
    moves along the old tangents, into a concave corner's new face. The next centre is that probe moved
    along the edge normal back to the bias engagement f_d / K_t. N is the first period whose contact point
    is ``END_MARGIN_M`` from the contour's end (the env's success).
    """
    from edgefollow.envs import kernels as k

    arrays, scratch = k.ContourArrays.of(contour), k.scratch()
    radius, depth = config.tool_radius, config.bias_force / config.stiffness
    arm = fdp_plant()  # the tangential travel lags the command through the same integrator and G(z)
    travel, moved = np.zeros((arm.order, 2)), np.zeros(2)  # per axis x, y: the arm is the same on both
    arc, hint = START_OFFSET_M, contour.index(START_OFFSET_M)
    centre = np.asarray(contour.point(arc)) + np.asarray(contour.normal(arc)) * (radius - depth)
    increments: list[float] = []
    while arc < contour.length - END_MARGIN_M:
        if len(increments) >= MAX_PERIODS:
            raise ValueError(f"speed: {speed} m/s takes more than {MAX_PERIODS} periods on {contour.name!r}")
        now, nx, ny = _engagement(k, arrays, contour, centre, hint, radius, scratch, arc)
        travel = arm.Phi @ travel + arm.Gamma @ (speed * np.array([[-ny, nx]]))  # command v_d t, t = rot90(n)
        position = arm.H[0] @ travel
        probe, moved = centre + (position - moved), position
        ahead, px, py = _engagement(k, arrays, contour, probe, hint, radius, scratch, arc + speed * config.period)
        increments.append(config.stiffness * (now - ahead))
        centre = probe + (ahead - depth) * np.array([px, py])
        arc, hint = contour.closest(float(centre[0]), float(centre[1]), hint)
    return np.concatenate([[0.0], np.cumsum(increments)[:-1]])


def _engagement(
    k: Any, arrays: Any, contour: Contour, at: FloatArray, hint: int, radius: float, scratch: FloatArray, arc: float
) -> tuple[float, float, float]:
    """Static engagement (m) at ``at`` and the edge normal there (the contour's normal at ``arc`` if none)."""
    x, y = float(at[0]), float(at[1])
    depth, nx, ny = k.static_contact(arrays.pieces, arrays.vertices, arrays.ends, x, y, hint, radius, scratch)
    if nx == 0.0 and ny == 0.0:
        nx, ny = contour.normal(min(arc, contour.length))
    return float(depth), float(nx), float(ny)


def limit_problem(contour: Contour, config: EnvConfig, speed: float) -> LimitProblem:
    """The LP data of ``contour`` at ``speed`` (m/s) under ``config``'s band, actuator limit and friction."""
    drift = config.stiffness * speed * config.friction / np.hypot(1.0, config.friction)
    # The sensor reads |F| = √(1+μ²) K_t δ (normal force and friction together): the band on the normal force.
    tilt, bias = float(np.hypot(1.0, config.friction)), config.bias_force
    band = (config.min_force / tilt - bias, config.force_ceiling / tilt - bias)
    workpiece = geometry_disturbance(contour, config, speed)
    return LimitProblem(speed, workpiece, float(drift), band, config.stiffness * config.max_normal_speed)


def solve_limit_lp(problem: LimitProblem, plant: PlantModel | None = None) -> LimitSolution:
    """Maximize the band margin m over u(0..N-1) (HiGHS through scipy.optimize.linprog).

    Variables [x(1..N), u(0..N-1), m]; x(k+1) = Φ x(k) + Γ (u(k) - u_d), x(0) = 0 (at rest at f_d).
    """
    import scipy.sparse as sp

    plant = fdp_plant() if plant is None else plant
    phi, gamma, h, n, big_n = plant.Phi, plant.Gamma, plant.H, plant.order, problem.periods
    states, width = n * big_n, n * big_n + big_n + 1
    dynamics = sp.hstack([sp.eye(states) - sp.kron(sp.eye(big_n, k=-1), phi), sp.kron(sp.eye(big_n), -gamma)])
    b_eq = np.tile(-gamma[:, 0] * problem.drift, big_n)
    b_eq[:n] = 0.0  # the first period runs in the true frame (the env starts with it): no drift yet
    checked = big_n - 1  # e(1..N-1): the env reports success before it checks the last period's force
    outputs = sp.hstack([sp.kron(sp.eye(checked, big_n), h), sp.csr_matrix((checked, big_n))])
    ones, x_p = sp.csr_matrix(np.ones((checked, 1))), problem.workpiece[1:]
    a_ub = sp.vstack([sp.hstack([outputs, ones]), sp.hstack([-outputs, ones])])
    b_ub = np.concatenate([problem.band[1] + x_p, -(problem.band[0] + x_p)])  # e + m <= hi, -e + m <= -lo
    a_eq = sp.hstack([dynamics, sp.csr_matrix((states, 1))])
    span = problem.band[1] - problem.band[0]
    bounds = [(None, None)] * states + [(-problem.u_max, problem.u_max)] * big_n + [(None, span)]
    cost = np.zeros(width)
    cost[states + big_n] = -1.0
    result = _linprog(cost, a_ub, b_ub, a_eq, b_eq, bounds)
    margin = float(-result.fun)
    x = result.x
    force_error = x[:states].reshape(big_n, n) @ h[0] - np.append(problem.workpiece[1:], problem.workpiece[-1])
    return LimitSolution(margin, x[states : states + big_n], force_error)


def _linprog(cost: FloatArray, a_ub: Any, b_ub: FloatArray, a_eq: Any, b_eq: FloatArray, bounds: list) -> Any:
    from scipy.optimize import linprog

    result = linprog(cost, A_ub=a_ub.tocsr(), b_ub=b_ub, A_eq=a_eq.tocsr(), b_eq=b_eq, bounds=bounds, method="highs")
    if result.status != 0:
        raise RuntimeError(f"limit LP: HiGHS did not solve it ({result.message})")
    return result


def clairvoyant_limit(
    contour: Contour, config: EnvConfig, resolution: float, maximum: float
) -> tuple[float, dict[float, float]]:
    """The highest admissible speed on the grid ``k * resolution`` up to ``maximum`` (m/s), by bisection.

    Assumes admissibility is monotone in speed (a faster pass meets the same geometry in fewer periods
    with the same input bound); ``maximum`` admissible returns ``maximum`` (censored, as the speed search).

    Returns:
        The limit (m/s; 0 if even ``resolution`` is inadmissible) and every solved speed's margin (N).
    """
    margins: dict[float, float] = {}

    def admissible(index: int) -> bool:
        speed = round(index * resolution, 9)
        margins[speed] = solve_limit_lp(limit_problem(contour, config, speed)).margin
        return margins[speed] >= 0.0

    top = round(maximum / resolution)
    if admissible(top):
        return round(top * resolution, 9), margins
    lo, hi = 0, top
    while hi - lo > 1:
        mid = (lo + hi) // 2
        lo, hi = (mid, hi) if admissible(mid) else (lo, mid)
    return round(lo * resolution, 9), margins
