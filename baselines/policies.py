"""Classical edge-following controllers as stable-baselines3-style policies.

Every controller implements ``predict(observation, state=None, episode_start=None, deterministic=True)``
(SB3's ``PolicyPredictor``) and reads nothing but the observation of :mod:`edgefollow.envs.observation`
plus the env's static configuration at construction. Filter and estimator states are arrays with a
leading env axis, (re)allocated when the batch size changes and reset where ``episode_start`` is True.

Sign conventions (stated once): the observation's force error is e = f - f_d (N, e > 0 = pressing too
hard); Yong's f_e = f_d - f = -e. A normal velocity command v_n > 0 (m/s) pushes into the workpiece and
raises f. The action is a = v_n / ``max_normal_speed``, clipped to [-1, 1]; the clipped command is fed
back into every filter state (anti-windup), so the estimators always see the command actually applied.
"""

from __future__ import annotations

import pickle
from typing import Any, Literal, Protocol

import numpy as np
from edgefollow.baselines.design import PreviewDesign
from edgefollow.baselines.plants import (
    CONTROL_PERIOD_S,
    LEAD_GAIN_M_PER_S_PER_N,
    LEAD_POLE,
    LEAD_ZERO,
    TOTAL_STIFFNESS_N_PER_M,
    FloatArray,
)
from edgefollow.envs.config import EnvConfig
from edgefollow.envs.observation import ObservationLayout

PERIOD_RTOL: float = 1e-9
"""Relative tolerance when checking the env's period against the designs' T (dimensionless)."""

INTEGRATOR_EIGENVALUE_TOL: float = 1e-6
"""Distance from 1 within which an eigenvalue of Φ counts as the integrator (dimensionless)."""


class Policy(Protocol):
    """The one policy interface of the benchmark (stable-baselines3's ``PolicyPredictor``)."""

    def predict(
        self,
        observation: np.ndarray,
        state: tuple[np.ndarray, ...] | None = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, tuple[np.ndarray, ...] | None]:
        """Actions for one observation (obs_dim,) -> (1,) or a batch (n_envs, obs_dim) -> (n_envs, 1)."""
        ...


class BatchPolicy(Policy, Protocol):
    """A policy that acts on a batch of episodes at once: the batched model backend runs it in one loop.

    The evaluation asks a controller only these three attributes (a controller without them runs on
    single envs, as before):

    - ``acts_on_batches`` (bool): ``predict`` takes observations (n_envs, obs_dim) with ``episode_start``
      (n_envs,) bools, keeps any state per row (a True row starts that row's episode afresh) and
      returns actions (n_envs, 1); the rows are independent episodes.
    - ``batch_identity()`` (optional): bytes equal for controllers that act alike, so that one
      object drives the episodes of every such controller. Without it, each controller object drives
      only its own episodes.
    - ``stateless`` (optional, default False): the action is a function of each row's observation
      alone, so only the running episodes need to be passed.
    """

    acts_on_batches: bool


def batch_identity(policy: Any) -> bytes | None:
    """The bytes that group ``policy`` with controllers acting alike, or None if it does not act on batches."""
    if not getattr(policy, "acts_on_batches", False):
        return None
    identity = getattr(policy, "batch_identity", None)
    if identity is None:
        return pickle.dumps(("object", id(policy)))
    value = identity()
    if not isinstance(value, bytes):
        raise TypeError(
            f"{type(policy).__name__}.batch_identity(): expected bytes (equal for controllers that act alike), "
            f"got {type(value).__name__}"
        )
    return value


def is_stateless(policy: Any) -> bool:
    """Whether a batch policy's action depends on each row's observation alone (its ``stateless`` flag)."""
    return bool(getattr(policy, "stateless", False))


def env_config(env: Any) -> EnvConfig:
    """The static :class:`EnvConfig` of an env, a Gymnasium/SB3 vector env, or an ``EnvConfig`` itself."""
    if isinstance(env, EnvConfig):
        return env
    base = getattr(env, "unwrapped", env)
    holder = base if hasattr(base, "config") else getattr(base, "model", None)  # vector envs: the BatchedEdgeModel
    config = getattr(holder, "config", None)
    if isinstance(config, EnvConfig):
        return config
    raise ValueError(
        "env: expected an EdgeFollow env (or vector env) with a static EnvConfig at "
        f"env.unwrapped.config or env.unwrapped.model.config, got {type(env).__name__}"
    )


def lead_output(u: Any, u_prev: Any, v_prev: Any) -> Any:
    """Yong eq. (17): v(k) = p v(k-1) + g (u(k) - z0 u(k-1)), elementwise (arrays or floats alike)."""
    return LEAD_POLE * v_prev + LEAD_GAIN_M_PER_S_PER_N * (u - LEAD_ZERO * u_prev)


class LeadFilter:
    """Yong eq. (17), H(z) = g (z - z0)/(z - p): v(k) = p v(k-1) + g (u(k) - z0 u(k-1)), per env.

    u is a force-like signal in N, v a normal velocity in m/s; g, z0, p come from
    :mod:`edgefollow.baselines.plants`.
    """

    def __init__(self, num_envs: int) -> None:
        self.u_prev = np.zeros(num_envs)  # u(k-1), N
        self.v_prev = np.zeros(num_envs)  # v(k-1), m/s (the clipped, applied command)

    def reset(self, rows: np.ndarray) -> None:
        """At rest (the env starts at rest at the bias force)."""
        self.u_prev[rows] = 0.0
        self.v_prev[rows] = 0.0

    def output(self, u: FloatArray) -> FloatArray:
        """v(k) for input u(k), without committing the state."""
        return lead_output(u, self.u_prev, self.v_prev)

    def inverse(self, v: FloatArray) -> FloatArray:
        """The input u(k) that makes H(z) output v(k) from the current state (eq. 17 solved for u)."""
        return (v - LEAD_POLE * self.v_prev) / LEAD_GAIN_M_PER_S_PER_N + LEAD_ZERO * self.u_prev

    def commit(self, u: FloatArray, v: FloatArray) -> None:
        """Advance one step with input u(k) and (applied) output v(k)."""
        self.u_prev, self.v_prev = np.array(u, dtype=float), np.array(v, dtype=float)


class BatchedController:
    """Shared ``predict`` machinery: shape handling, per-env state (re)allocation, resets, clipping.

    Subclasses implement ``_allocate(num_envs)``, ``_reset_rows(rows)`` and ``_command(parts)``, which
    returns the unclipped v_n (m/s) and ``_apply(parts, v_n)`` which commits the states with the clipped
    (applied) v_n.
    """

    acts_on_batches = True
    stateless = False

    def batch_identity(self) -> bytes:
        """Equal for controllers of one class with equal state and parameters (the config is read once)."""
        state = {k: v for k, v in vars(self).items() if k != "config"}
        return pickle.dumps((type(self).__module__, type(self).__qualname__, state))

    def __init__(self, env: Any) -> None:
        self.config = config = env_config(env)
        if not np.isclose(config.period, CONTROL_PERIOD_S, rtol=PERIOD_RTOL, atol=0.0):
            raise ValueError(
                f"env period: expected T = {CONTROL_PERIOD_S} s (G(z) of Yong eq. (15) and H(z) of eq. (17) "
                f"are discrete at this T), got {config.period} s"
            )
        self.layout = ObservationLayout(config.preview_steps, config.history)
        self._parts = tuple(self.layout.slices.items())
        self.max_normal_speed = float(config.max_normal_speed)  # m/s, actuator limit
        self.num_envs = 0

    def predict(
        self,
        observation: np.ndarray,
        state: tuple[np.ndarray, ...] | None = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, tuple[np.ndarray, ...] | None]:
        """Actions a = v_n / max_normal_speed in [-1, 1], float32, shape (1,) or (n_envs, 1).

        Args:
            observation: (obs_dim,) or (n_envs, obs_dim), layout of :mod:`edgefollow.envs.observation`.
            state: Ignored (the controller keeps its state internally); returned unchanged.
            episode_start: (n_envs,) bools; True resets that env's filters. Everything is reset on the
                first call and whenever the batch size changes.
            deterministic: Ignored (the controllers are deterministic).

        Returns:
            ``(actions, state)``.
        """
        obs = np.asarray(observation, dtype=np.float64)
        single = obs.ndim == 1
        batch = obs[None, :] if single else obs
        if batch.ndim != 2 or batch.shape[1] != self.layout.size:
            raise ValueError(
                f"observation: expected shape ({self.layout.size},) or (n_envs, {self.layout.size}) "
                f"(preview_steps={self.layout.preview_steps}, history={self.layout.history}), got {obs.shape}"
            )
        self._start(batch.shape[0], episode_start)
        parts = {name: batch[:, part] for name, part in self._parts}  # the layout's split, shape checked above
        v_raw = self._command(parts)
        v_n = np.minimum(np.maximum(v_raw, -self.max_normal_speed), self.max_normal_speed)  # actuator limit (clip)
        self._apply(parts, v_n)
        actions = (v_n / self.max_normal_speed).astype(np.float32)[:, None]
        return (actions[0] if single else actions), state

    def reset(self) -> None:
        """Forget every env's state; the next ``predict`` starts fresh."""
        self.num_envs = 0

    def _start(self, num_envs: int, episode_start: np.ndarray | None) -> None:
        if num_envs != self.num_envs:
            self.num_envs = num_envs
            self._allocate(num_envs)
            return
        if episode_start is None:
            return
        starts = np.asarray(episode_start, dtype=bool).reshape(-1)
        if starts.shape != (num_envs,):
            raise ValueError(f"episode_start: expected {num_envs} flags, got shape {np.shape(episode_start)}")
        if starts.any():
            self._reset_rows(np.flatnonzero(starts))

    def _allocate(self, num_envs: int) -> None:
        raise NotImplementedError

    def _reset_rows(self, rows: np.ndarray) -> None:
        raise NotImplementedError

    def _command(self, parts: dict[str, np.ndarray]) -> FloatArray:
        raise NotImplementedError

    def _apply(self, parts: dict[str, np.ndarray], v_n: FloatArray) -> None:
        raise NotImplementedError


class StandardController(BatchedController):
    """Yong §4.1: the lead compensator of eq. (17) on f_e = -e.

    v_n(k) = -0.5650 v_n(k-1) + 2.058e-3 (f_e(k) - 0.5890 f_e(k-1)), v_n in m/s, f_e in N; the clipped
    v_n(k) is what the filter remembers as v_n(k-1) (anti-windup).
    """

    def predict(
        self,
        observation: np.ndarray,
        state: tuple[np.ndarray, ...] | None = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, tuple[np.ndarray, ...] | None]:
        """:meth:`BatchedController.predict`; one env's observation after the first in Python floats.

        The same arithmetic in the same order (eq. 17, the clip, the float32 action), so the actions are
        bit for bit the batched path's (``tests/test_policies.py``), in a fraction of the batched path's time
        (docs/performance.md#design-measurements-behind-the-code).
        """
        if self.num_envs != 1 or episode_start is not None or type(observation) is not np.ndarray:
            return super().predict(observation, state, episode_start, deterministic)
        if observation.shape != (self.layout.size,):
            return super().predict(observation, state, episode_start, deterministic)
        lead, limit = self.lead, self.max_normal_speed
        u = -float(observation[0])  # f_e = -e
        v_n = min(max(lead_output(u, float(lead.u_prev[0]), float(lead.v_prev[0])), -limit), limit)
        lead.u_prev[0], lead.v_prev[0] = u, v_n
        return np.array([v_n / limit], dtype=np.float32), state

    def _allocate(self, num_envs: int) -> None:
        self.lead = LeadFilter(num_envs)

    def _reset_rows(self, rows: np.ndarray) -> None:
        self.lead.reset(rows)

    def _command(self, parts: dict[str, np.ndarray]) -> FloatArray:
        return self.lead.output(-parts["force_error"][:, 0])  # f_e = -e

    def _apply(self, parts: dict[str, np.ndarray], v_n: FloatArray) -> None:
        self.lead.commit(-parts["force_error"][:, 0], v_n)


def integrator_direction(design: PreviewDesign) -> FloatArray:
    """The state direction v with Φ v = v and H v = 1: a constant output of 1 N with zero input.

    Both of Yong's plants contain the accommodation integrator, so Φ has the eigenvalue 1.
    """
    eigenvalues, vectors = np.linalg.eig(design.Phi)
    index = int(np.argmin(np.abs(eigenvalues - 1.0)))
    if abs(eigenvalues[index] - 1.0) > INTEGRATOR_EIGENVALUE_TOL:
        raise ValueError(
            f"design: expected a plant with an integrator (eigenvalue 1 of Φ) for rebasing, "
            f"got eigenvalues {np.round(eigenvalues, 6).tolist()}; pass rebase=False"
        )
    direction = np.real(vectors[:, index])
    return direction / float((design.H @ direction)[0])


class PreviewController(BatchedController):
    """LQ preview control with a steady-state Kalman filter (Yong eqs. 7, 13, 14), FEP or FDP.

    Per step k, with e(k) and the window x̄_p(k) = [x_p(k+1|k) .. x_p(k+N_p|k)] from the observation::

        x̄(k)  = Φ x̂(k-1) + Γ u(k-1) - x_p(k|k-1) v     (eq. 14, then the rebase below)
        x̂(k)  = x̄(k) + L (e(k) - H x̄(k))               (eq. 13, x_p(k|k) = 0 by construction)
        u(k)  = -K x̂(k) - K_p x̄_p(k)                    (eq. 7)
        FEP: v_n(k) = H(z) u(k) (eq. 17);   FDP: v_n(k) = u(k) / K_t

    Frames (docs/design.md §2): the window is relative to the current contact point in the current frame,
    so the estimator's origin is the contact point too. Between k-1 and k that origin moves by the
    workpiece displacement step k-1 predicted, x_p(k|k-1), so the predicted state is shifted by
    -x_p(k|k-1) along v (Φ v = v, H v = 1). Because K v = -Σ K_p (an optimal law ignores a constant
    offset of workpiece and state together), this is the LQ law in a fixed origin re-expressed in
    the moving one. ``rebase=False`` omits the shift; designs with N_p = 0 use no preview at all and
    therefore never rebase.

    Anti-windup: after clipping, the input consistent with the applied v_n (FEP: H(z) inverted; FDP:
    K_t v_n) is what enters eq. (14) and the lead filter.
    """

    def __init__(
        self,
        env: Any,
        design: PreviewDesign,
        kind: Literal["fep", "fdp"],
        rebase: bool = True,
        stiffness: float = TOTAL_STIFFNESS_N_PER_M,
    ) -> None:
        """Build the controller.

        Args:
            env: The env (or vector env, or its ``EnvConfig``); only its static configuration is read.
            design: An LQ preview design (:func:`~edgefollow.baselines.design.design_fep` / ``design_fdp``);
                its N_p must not exceed the env's ``preview_steps``.
            kind: "fep" (u enters the lead compensator H(z)) or "fdp" (u = K_t v_n).
            rebase: Shift the estimator into the moving contact-point origin (see class docstring).
            stiffness: The controller's model of K_t in N/m (FDP's v_n = u / K_t); Yong's value by default.
        """
        super().__init__(env)
        if kind not in ("fep", "fdp"):
            raise ValueError(f"kind: expected 'fep' or 'fdp', got {kind!r}")
        if design.preview_steps > self.layout.preview_steps:
            raise ValueError(
                f"design: expected N_p <= the env's preview_steps = {self.layout.preview_steps}, "
                f"got N_p = {design.preview_steps}; design for the env's N_p"
            )
        if not (np.isfinite(stiffness) and stiffness > 0.0):
            raise ValueError(f"stiffness: expected a positive K_t in N/m, got {stiffness!r}")
        self.design, self.kind, self.stiffness = design, kind, float(stiffness)
        self.rebase = bool(rebase) and design.preview_steps > 0
        self.direction = integrator_direction(design) if self.rebase else np.zeros(design.Phi.shape[0])

    def _allocate(self, num_envs: int) -> None:
        n = self.design.Phi.shape[0]
        self.x_bar = np.zeros((num_envs, n))  # x̄(k), a-priori state in the current origin
        self.x_hat = np.zeros((num_envs, n))  # x̂(k), eq. (13)
        self.u_prev = np.zeros(num_envs)  # u(k-1) consistent with the applied v_n(k-1)
        self.shift = np.zeros(num_envs)  # x_p(k|k-1) in N, the predicted move of the origin
        self.started = np.zeros(num_envs, dtype=bool)  # has x̄(k) been predicted from a step k-1?
        self.lead = LeadFilter(num_envs)

    def _reset_rows(self, rows: np.ndarray) -> None:
        for arr in (self.x_bar, self.x_hat, self.u_prev, self.shift):
            arr[rows] = 0.0
        self.started[rows] = False
        self.lead.reset(rows)

    def _command(self, parts: dict[str, np.ndarray]) -> FloatArray:
        self._estimate(parts["force_error"][:, 0])
        self._u = self._law(self.x_hat, parts["preview"][:, : self.design.preview_steps])
        if self.kind == "fep":
            return self.lead.output(self._u)
        return self._u / self.stiffness

    def _estimate(self, e: FloatArray) -> None:
        """x̂(k) from the force error e(k) (N): Yong eqs. (14) and (13), in the current contact-point origin."""
        d = self.design
        # Yong eq. (14): x̄(k) = Φ x̂(k-1) + Γ u(k-1), then rebase into the new contact-point origin.
        predicted = self.x_hat @ d.Phi.T + self.u_prev[:, None] * d.Gamma[:, 0] - self.shift[:, None] * self.direction
        self.x_bar = np.where(self.started[:, None], predicted, self.x_bar)
        self.x_hat = self.x_bar + (e - self.x_bar @ d.H[0])[:, None] * d.L  # eq. (13)

    def _law(self, x_hat: FloatArray, window: FloatArray) -> FloatArray:
        """u(k) = -K x̂(k) - K_p x̄_p(k), Yong eq. (7); (n_envs, n) and (n_envs, N_p) -> (n_envs,)."""
        return -(x_hat @ self.design.K) - window @ self.design.Kp

    def _apply(self, parts: dict[str, np.ndarray], v_n: FloatArray) -> None:
        if self.kind == "fep":
            u_applied = self.lead.inverse(v_n)
            self.lead.commit(u_applied, v_n)
        else:
            u_applied = self.stiffness * v_n
        self.u_prev = u_applied
        preview = parts["preview"]
        self.shift = preview[:, 0].copy() if self.rebase else np.zeros(self.num_envs)
        self.started = np.ones(self.num_envs, dtype=bool)
