"""Constrained linear MPC on FDP's model, with FDP's Kalman filter and preview window (docs/design.md §6).

Per step k the controller estimates x̂(k) exactly as FDP does (Yong eqs. 13-14, rebased into the moving
contact-point origin, :class:`~edgefollow.baselines.policies.PreviewController`) and solves, over a horizon
of N steps, with the preview x̃_p(k) = [0, x_p(k+1) .. x_p(k+N_p)] extrapolated by Φ̃ (Yong eq. 4) beyond
the window, w_i = (Φ̃^i x̃_p(k))_0::

    min   Σ_{i=1}^{N-1} Q (H x_i - w_i)^2 + Σ_{i=0}^{N-1} R u_i^2 + x_N' S11 x_N + 2 x_N' S12 Φ̃^N x̃_p(k) + λ Σ s_i
    s.t.  x_0 = x̂(k),  x_{i+1} = Φ x_i + Γ u_i                       (FDP plant, Yong (A.3))
          |u_i| <= b K_t v_max                                       (actuator, hard)
          min_force - f_d - s_i <= H x_i - w_i <= max_force - f_d + s_i,  s_i >= 0   (band, soft)

and applies u_0 (v_n = u_0 / K_t). S11, S12 are the blocks of the preview Riccati solution of FDP's cost
(:func:`~edgefollow.baselines.design.preview_gains`), so the terminal cost is the unconstrained
infinite-horizon value: with no constraint active, u_0 is FDP's u = -K x̂ - K_p x̄_p (Bellman's
principle; ``tests/test_mpc.py``). The L1 slack is an exact penalty: for λ above the band's multipliers
the soft band is met whenever it can be, and the QP is feasible for every state. b < 1 by
``SATURATION_MARGIN`` because the env counts |a| >= 1 as a saturated sample.

The QP is sparse (states, inputs and slacks as variables), built once per env row and solved by OSQP,
warm-started from the previous step's solution; each step changes only q, l and u.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from edgefollow.baselines.design import CONTROL_WEIGHT, PreviewDesign, preview_shift_matrix
from edgefollow.baselines.plants import TOTAL_STIFFNESS_N_PER_M, FloatArray
from edgefollow.baselines.policies import PreviewController

SATURATION_MARGIN: float = 1e-3
"""The hard bound is |a| <= 1 - this: the env counts a sample with |a| >= 1 as saturated (dimensionless)."""

SLACK_PENALTY: float = 1e3
"""λ / (2 Q (f_d - min_force)): the L1 penalty per N of band violation, relative to the cost's slope at the
lower band edge (dimensionless)."""

OSQP_SETTINGS: dict[str, Any] = {
    "eps_abs": 1e-6,
    "eps_rel": 1e-6,
    "polishing": True,
    "max_iter": 4000,
    "verbose": False,
    "warm_starting": True,
}
"""OSQP's settings: tolerances plus polishing (the active-set KKT solve), so that an unconstrained step is exact."""

USABLE_STATUS: frozenset[str] = frozenset({"solved", "solved inaccurate", "maximum iterations reached"})
"""OSQP statuses whose iterate is applied: solved, solved inaccurate, iteration limit (a band-active step
may need more than ``max_iter``; its iterate meets the input bound after the clip and the band nearly)."""


class MPCController(PreviewController):
    """Constrained MPC with FDP's model, estimator and preview (see the module docstring).

    Attributes:
        horizon: N, steps of the prediction.
        u_max: Bound on |u| in N/s (u = K_t v_n).
        band: (lower, upper) bound on the predicted force error e in N, from the env's termination band.
        last_slack: (n_envs,) the largest band slack of the last solve (N); 0 when the band was met.
        last_solve_s: (n_envs,) OSQP's own solve time of the last QP (s), for benchmarks/bench_mpc.py.
    """

    def __init__(
        self,
        env: Any,
        design: PreviewDesign,
        horizon: int,
        stiffness: float = TOTAL_STIFFNESS_N_PER_M,
        slack_penalty: float = SLACK_PENALTY,
    ) -> None:
        """Build the QP's constant parts.

        Args:
            env: The env (or vector env, or ``EnvConfig``); its band, actuator limit and N_p are read.
            design: FDP's design (:func:`~edgefollow.baselines.design.design_fdp`) for N_p <= the env's.
            horizon: N >= 1 prediction steps (may exceed N_p: the preview is extrapolated, Yong eq. 4).
            stiffness: The controller's model of K_t in N/m (v_n = u / K_t).
            slack_penalty: λ relative to 2 Q e_band, > 0 (see ``SLACK_PENALTY``).

        Raises:
            ValueError: A horizon that is not a positive integer, or a non-positive penalty.
        """
        super().__init__(env, design, "fdp", rebase=True, stiffness=stiffness)
        if isinstance(horizon, bool) or not isinstance(horizon, int) or horizon < 1:
            raise ValueError(f"horizon: expected an integer number of steps N >= 1, got {horizon!r}")
        if not (isinstance(slack_penalty, int | float) and np.isfinite(slack_penalty) and slack_penalty > 0.0):
            raise ValueError(f"slack_penalty: expected a finite number > 0, got {slack_penalty!r}")
        cfg = self.config
        self.horizon = horizon
        self.u_max = self.stiffness * self.max_normal_speed * (1.0 - SATURATION_MARGIN)
        self.band = (cfg.min_force - cfg.bias_force, cfg.force_ceiling - cfg.bias_force)
        q = design.rho
        self.penalty = float(slack_penalty) * 2.0 * q * (cfg.bias_force - cfg.min_force)
        powers = [np.linalg.matrix_power(preview_shift_matrix(design.preview_steps), i) for i in range(horizon + 1)]
        self.w_of = np.array([p[0] for p in powers[1:]])  # (N, N_p+1): w_i = (Φ̃^i x̃_p)_0, i = 1..N
        self.tail = 2.0 * design.S12 @ powers[horizon]  # (n, N_p+1): q of x_N = tail x̃_p
        self.solvers: list[Any] = []

    def __getstate__(self) -> dict[str, Any]:
        """Picklable state: the OSQP workspaces are rebuilt on the next batch allocation."""
        state = dict(vars(self))
        state["solvers"] = []
        return state

    def _allocate(self, num_envs: int) -> None:
        super()._allocate(num_envs)
        self.solvers = [self._setup() for _ in range(num_envs)]
        self.last_slack, self.last_solve_s = np.zeros(num_envs), np.zeros(num_envs)
        lower, upper, linear = self._templates()
        self._lower, self._upper = np.tile(lower, (num_envs, 1)), np.tile(upper, (num_envs, 1))
        self._linear = np.tile(linear, (num_envs, 1))

    def _law(self, x_hat: FloatArray, window: FloatArray) -> FloatArray:
        """u_0 of every row's QP; the data of all rows in one pass, then one OSQP update and solve per row."""
        d, (n, big_n) = self.design, self._sizes()
        preview = np.hstack([np.zeros((x_hat.shape[0], 1)), window])  # x_p(k|k) = 0 in the contact-point origin
        w = preview @ self.w_of.T
        start = x_hat @ d.Phi.T  # x_1 - Γ u_0 = Φ x̂(k)
        self._lower[:, :n], self._upper[:, :n] = start, start
        band = n * big_n + big_n  # the rows H x_i ± s_i, after dynamics and input bounds
        self._lower[:, band : band + big_n] = self.band[0] + w
        self._upper[:, band + big_n : band + 2 * big_n] = self.band[1] + w
        q_x = -2.0 * w[:, :, None] * d.H[0]  # Q (H x_i - w_i)^2 / Q: linear term -2 w_i H
        q_x[:, -1] = preview @ self.tail.T / d.rho  # x_N: 2 S12 Φ̃^N x̃_p / Q
        self._linear[:, : n * big_n] = q_x.reshape(x_hat.shape[0], -1)
        u = np.empty(x_hat.shape[0])
        for row, solver in enumerate(self.solvers):
            solver.update(q=self._linear[row], l=self._lower[row], u=self._upper[row])
            u[row], self.last_slack[row], self.last_solve_s[row] = self._solve(solver)
        return u

    def _sizes(self) -> tuple[int, int]:
        return self.design.Phi.shape[0], self.horizon

    def _setup(self) -> Any:
        """The QP in scaled variables: ν_i = u_i / u_max in [-1, 1], and the cost divided by Q."""
        import osqp
        import scipy.sparse as sp

        d, (n, big_n) = self.design, self._sizes()
        gamma = d.Gamma * self.u_max
        q_e = d.H.T @ d.H
        state_cost = sp.block_diag([*(q_e,) * (big_n - 1), d.S11 / d.rho])
        input_cost = sp.eye(big_n) * (CONTROL_WEIGHT * self.u_max**2 / d.rho)
        p = 2.0 * sp.block_diag([state_cost, input_cost, sp.csc_matrix((big_n, big_n))])
        shift = sp.kron(sp.eye(big_n, k=-1), -d.Phi)
        no_slack = sp.csc_matrix((n * big_n, big_n))
        dynamics = sp.hstack([sp.eye(n * big_n) + shift, sp.kron(sp.eye(big_n), -gamma), no_slack])
        outputs, zeros = sp.kron(sp.eye(big_n), d.H), sp.csc_matrix((big_n, big_n))
        rows = [
            dynamics,
            sp.hstack([sp.csc_matrix((big_n, n * big_n)), sp.eye(big_n), zeros]),  # |ν_i| <= 1
            sp.hstack([outputs, zeros, sp.eye(big_n)]),  # H x_i + s_i >= lower + w_i
            sp.hstack([outputs, zeros, -sp.eye(big_n)]),  # H x_i - s_i <= upper + w_i
            sp.hstack([sp.csc_matrix((big_n, (n + 1) * big_n)), sp.eye(big_n)]),  # s_i >= 0
        ]
        lower, upper, q = self._templates()
        solver = osqp.OSQP()
        solver.setup(sp.triu(p, format="csc"), q, sp.vstack(rows, format="csc"), lower, upper, **OSQP_SETTINGS)
        return solver

    def _templates(self) -> tuple[FloatArray, FloatArray, FloatArray]:
        """l, u and q of the QP at x̂ = 0 with a zero preview; a step overwrites their varying parts."""
        d, (n, big_n) = self.design, self._sizes()
        inf, one, zero = np.full(big_n, np.inf), np.ones(big_n), np.zeros(big_n)
        dynamics = np.zeros(n * big_n)
        lower = np.concatenate([dynamics, -one, self.band[0] + zero, -inf, zero])
        upper = np.concatenate([dynamics, one, inf, self.band[1] + zero, inf])
        linear = np.concatenate([np.zeros(n * big_n), zero, np.full(big_n, self.penalty / d.rho)])
        return lower, upper, linear

    def _solve(self, solver: Any) -> tuple[float, float, float]:
        """Solve the updated QP: (u_0 in N/s, the largest slack in N, OSQP's solve time in s)."""
        result = solver.solve(raise_error=False)
        if result.info.status not in USABLE_STATUS:
            raise RuntimeError(f"mpc: OSQP did not solve the QP (status {result.info.status!r})")
        n, big_n = self._sizes()
        nu0 = min(max(float(result.x[n * big_n]), -1.0), 1.0)  # OSQP meets bounds to its tolerance
        return nu0 * self.u_max, float(np.max(result.x[(n + 1) * big_n :])), float(result.info.solve_time)
