"""The batched model backend: many edge-following loops stepped at once with NumPy.

It simulates exactly the loop of :class:`~edgefollow.envs.edge_env.EdgeFollowEnv` on the model backend
(same contours, contact law, G(z), frame, observation, reward and termination; the tests compare both
step by step), vectorized across environments. Finished environments are reset in the same step
(the final observation is kept). The Random task draws contours from a seeded pool of
``random_pool_size`` contours (generating a contour costs about a millisecond, too slow per reset).
"""

from __future__ import annotations

import numbers
from typing import Any

import numpy as np
from edgefollow.envs.bank import ContourBank
from edgefollow.envs.config import EnvConfig
from edgefollow.envs.contact import ContactLaw
from edgefollow.envs.contours import Contour
from edgefollow.envs.edge_env import (
    END_MARGIN_M,
    EXTRA_TIME_S,
    REWARD_EFFORT_WEIGHT,
    REWARD_FORCE_SCALE_N,
    REWARD_FORCE_WEIGHT,
    START_OFFSET_M,
)
from edgefollow.envs.loop import G_DEN, G_GAIN, G_NUM
from edgefollow.envs.observation import FORCE_BOUND_N, ObservationLayout
from edgefollow.envs.tasks import make_contour, user_contour

#: Seed of the Random pool when none is given (the evaluation's Random contours come from reset seeds).
RANDOM_POOL_SEED = 20260101
REASONS = np.array(["", "success", "excessive_force", "contact_loss", "saturation", "workspace"], dtype=object)


class BatchedEdgeModel:
    """``num_envs`` model-backend loops in lock-step (state arrays have a leading env axis)."""

    def __init__(
        self,
        num_envs: int,
        task: str,
        config: EnvConfig,
        contour: Any = None,
        random_pool_size: int = 512,
        seed: int | None = None,
    ) -> None:
        if not (isinstance(num_envs, int) and num_envs >= 1):
            raise ValueError(f"num_envs: expected a positive integer, got {num_envs!r}")
        if config.backend != "model":
            raise ValueError(
                f"backend: the batched simulator runs the 'model' backend only, got {config.backend!r}; for "
                "PyBullet envs use gym.make_vec(..., vectorization_mode='sync') or 'async'"
            )
        if config.measurement_delay:
            raise ValueError(
                f"measurement_delay: the batched simulator has no sensor delay yet, expected 0, got "
                f"{config.measurement_delay}; use gym.make_vec(..., vectorization_mode='sync') for delayed envs"
            )
        self.n, self.task, self.cfg = num_envs, task, config
        self.layout = ObservationLayout(config.preview_steps, config.history)
        # Unit stiffness: forces are scaled per env by its (possibly drawn) stiffness self.k.
        self.law = ContactLaw(1.0, config.friction, config.tool_radius)
        self.rng = np.random.default_rng(seed)
        self.pool_seed = RANDOM_POOL_SEED if seed is None else seed
        self.bank = ContourBank(self._contours(task, contour, random_pool_size))
        n, h = num_envs, config.history
        self.cid = np.zeros(n, dtype=np.int64)
        self.pc = np.zeros((n, 2, 2))  # p_c(k-1), p_c(k-2) per axis
        self.pa = np.zeros((n, 3, 2))  # p_a(k), p_a(k-1), p_a(k-2)
        self.v_prev, self.origin, self.tool = np.zeros((n, 2)), np.zeros((n, 2)), np.zeros((n, 2))
        self.frame, self.measured = np.zeros((n, 2)), np.zeros((n, 2))
        self.speed, self.s, self.force, self.k = np.zeros(n), np.zeros(n), np.zeros(n), np.zeros(n)
        self.hint = np.zeros(n, dtype=np.int64)
        self.steps, self.max_steps = np.zeros(n, dtype=np.int64), np.zeros(n, dtype=np.int64)
        self.low, self.sat = np.zeros(n, dtype=np.int64), np.zeros(n, dtype=np.int64)
        self.errors, self.commands = np.zeros((n, h + 1)), np.zeros((n, h))
        # The contact window of every tool at its current position (see observe); stale rows are not _fresh.
        self._window: dict[str, Any] = {}
        self._fresh = np.zeros(n, dtype=bool)

    def _contours(self, task: str, contour: Any, pool: int) -> list[Contour]:
        if contour is not None:
            return [user_contour(contour, self.cfg.tool_radius, self.cfg.max_speed * self.cfg.period)]
        if task != "random":
            return [make_contour(task, None, self.cfg.contour_options)]
        pool_rng = np.random.default_rng(self.pool_seed)
        return [make_contour("random", pool_rng, self.cfg.contour_options) for _ in range(pool)]

    # ---------------------------------------------------------------- reset
    def reset(self, rows: np.ndarray | slice, seed: int | None = None) -> None:
        """Reset the environments ``rows`` (index array or ``slice(None)``); ``seed``: an integer >= 0."""
        if seed is not None:
            if not (isinstance(seed, numbers.Integral) and not isinstance(seed, bool) and seed >= 0):
                raise ValueError(
                    f"seed: expected None or an integer >= 0 (the batch draws from one generator, so there are "
                    f"no per-env seeds), got {seed!r}"
                )
            self.rng = np.random.default_rng(seed)
        cfg, m = self.cfg, len(self.cid[rows])
        if m == 0:
            return
        self._fresh[rows] = False
        self.cid[rows] = self.rng.integers(len(self.bank.contours), size=m)
        lo, hi = cfg.tangential_speed_range or (cfg.tangential_speed, cfg.tangential_speed)
        self.speed[rows] = self.rng.uniform(lo, hi, size=m) if cfg.tangential_speed_range else lo
        total = self.bank.total[self.cid[rows]]
        self.max_steps[rows] = cfg.max_episode_steps or np.ceil(
            (2.0 * total / self.speed[rows] + EXTRA_TIME_S) / cfg.period
        )
        for arr in (self.pc, self.pa, self.v_prev, self.steps, self.low, self.sat, self.commands):
            arr[rows] = 0
        cid = self.cid[rows]
        start = self.bank.locate(cid, np.full((m, 1), START_OFFSET_M))  # the piece of the start point
        self.hint[rows] = start[:, 0]
        px, py, tx, ty = self.bank.point(cid, np.full((m, 1), START_OFFSET_M), start)
        normal = np.concatenate([ty, -tx], axis=1)
        self.k[rows] = cfg.draw_stiffness(self.rng, m)
        gap = (-cfg.bias_force / self.k[rows] if cfg.start == "contact" else np.full(m, cfg.approach_distance))[:, None]
        self.origin[rows] = np.concatenate([px, py], axis=1) + normal * (cfg.tool_radius + gap)
        self.tool[rows], self.frame[rows], self.s[rows] = self.origin[rows], normal, START_OFFSET_M
        force, _, _ = self.bank.contact(self.law, cid, self.hint[rows], self.origin[rows], np.zeros((m, 2)))
        self._sense(rows, force * self.k[rows, None])
        if cfg.start == "approach":
            self._approach(np.arange(self.n)[rows])
        self.errors[rows] = self._error(self.force[rows])[:, None]

    def _approach(self, rows: np.ndarray) -> None:
        cfg = self.cfg
        velocity = -cfg.approach_speed * self.frame[rows]
        limit = int(np.ceil(3.0 * cfg.approach_distance / cfg.approach_speed / cfg.period))
        for _ in range(limit):
            self._advance(rows, velocity)
            done = self.force[rows] >= cfg.approach_force
            self._update_frame(rows[done])
            rows, velocity = rows[~done], velocity[~done]
            if len(rows) == 0:
                return
        raise RuntimeError(f"approach: no contact within {limit} periods; check approach_distance/approach_speed")

    # ----------------------------------------------------------------- step
    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """Step every environment; returns obs, reward, terminated, truncated, info (before auto-reset)."""
        cfg, rows = self.cfg, slice(None)
        a = np.asarray(actions, dtype=np.float64)
        if a.size != self.n:
            raise ValueError(f"actions: expected shape ({self.n}, 1), got {np.shape(actions)}")
        a = a.reshape(self.n, 1)
        if not np.all(np.isfinite(a)):
            raise ValueError("actions: expected finite numbers, found NaN or infinity")
        a = np.clip(a[:, 0], -1.0, 1.0)
        v_n = a * cfg.max_normal_speed
        n = self.frame
        t = np.stack([-n[:, 1], n[:, 0]], axis=1)  # t = rot90(n), Yong §2.2
        self._advance(rows, -v_n[:, None] * n + self.speed[:, None] * t)
        self._update_frame(rows)
        self.errors[:, 1:] = self.errors[:, :-1]
        self.errors[:, 0] = self._error(self.force)
        if cfg.history:
            self.commands[:, 1:] = self.commands[:, :-1]
            self.commands[:, 0] = v_n
        self.steps += 1
        obs, point = self.observe()
        code = self._termination(a, point)
        terms = {
            "reward_force": REWARD_FORCE_WEIGHT
            * np.exp(-(((self.force - cfg.bias_force) / REWARD_FORCE_SCALE_N) ** 2)),
            "reward_effort": REWARD_EFFORT_WEIGHT * (1.0 - a * a),
        }
        info = self.info(v_n, code)
        info.update(terms)
        terminated = code > 0
        truncated = ~terminated & (self.steps >= self.max_steps)
        return obs, terms["reward_force"] + terms["reward_effort"], terminated, truncated, info

    def _advance(self, rows: np.ndarray | slice, velocity: np.ndarray) -> None:
        """Tustin integrator + G(z) (Yong eq. 15) per axis, then contact and sensing, for ``rows``."""
        cfg = self.cfg
        pc, pa = self.pc[rows], self.pa[rows]
        pcn = pc[:, 0] + 0.5 * cfg.period * (velocity + self.v_prev[rows])
        pan = (
            G_DEN[0] * pa[:, 0]
            + G_DEN[1] * pa[:, 1]
            + G_DEN[2] * pa[:, 2]
            + G_GAIN * (G_NUM[0] * pcn + G_NUM[1] * pc[:, 0] + G_NUM[2] * pc[:, 1])
        )
        self.pc[rows] = np.stack([pcn, pc[:, 0]], axis=1)
        self.pa[rows] = np.stack([pan, pa[:, 0], pa[:, 1]], axis=1)
        self.v_prev[rows] = velocity
        target = self.origin[rows] + pan
        vel = (target - self.tool[rows]) / cfg.period
        self.tool[rows] = target
        force, s, hint, window = self.bank.contact_window(self.law, self.cid[rows], self.hint[rows], target, vel)
        if isinstance(rows, slice):  # the window of every tool, for observe()'s preview
            self._window, self._fresh[:] = window, True
        else:
            self._fresh[rows] = False
        self.s[rows], self.hint[rows] = s, hint
        self._sense(rows, force * self.k[rows, None])

    def _sense(self, rows: np.ndarray | slice, force: np.ndarray) -> None:
        cfg = self.cfg
        if cfg.force_noise_std > 0.0:
            force = force + cfg.force_noise_std * self.rng.standard_normal(force.shape)
        self.measured[rows] = np.clip(force, -cfg.sensor_range, cfg.sensor_range)
        self.force[rows] = np.hypot(self.measured[rows, 0], self.measured[rows, 1])

    def _update_frame(self, rows: np.ndarray | slice) -> None:
        """N = F / |F| where |F| >= min_force (Yong §2.2); kept elsewhere."""
        f, meas = self.force[rows], self.measured[rows]
        keep = f < self.cfg.min_force
        self.frame[rows] = np.where(keep[:, None], self.frame[rows], meas / np.where(keep, 1.0, f)[:, None])

    def _error(self, force: np.ndarray) -> np.ndarray:
        return np.clip(force - self.cfg.bias_force, -FORCE_BOUND_N, FORCE_BOUND_N)

    def _termination(self, a: np.ndarray, point: np.ndarray) -> np.ndarray:
        cfg = self.cfg
        self.low = np.where(self.force < cfg.min_force, self.low + 1, 0)
        self.sat = np.where(np.abs(a) >= 1.0, self.sat + 1, 0)
        away = np.hypot(*(self.tool - point).T) > cfg.tool_radius + cfg.workspace_margin
        conditions = [
            self.s >= self.bank.total[self.cid] - END_MARGIN_M,
            self.force > cfg.force_ceiling,
            self.low >= cfg.contact_loss_steps,
            self.sat >= cfg.saturation_steps,
            away,
        ]
        code = np.zeros(self.n, dtype=np.int64)
        for reason in range(len(conditions), 0, -1):  # the first condition that holds names the reason
            code[conditions[reason - 1]] = reason
        return code

    # ---------------------------------------------------------- observation
    def observe(self, rows: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Observations (N, size) float32 and the current contact points (N, 2); of ``rows`` only if given.

        Every row's preview goes through :meth:`ContourBank.probe_engagement` (the faces near each tool
        found in the window of its last contact query), rows given explicitly (just reset) through the
        general :meth:`ContourBank.engagement`.
        """
        cfg, bank = self.cfg, self.bank
        sel = slice(None) if rows is None else rows
        cid, s, tool, speed = self.cid[sel], self.s[sel], self.tool[sel], self.speed[sel]
        ahead = speed[:, None] * (np.arange(cfg.preview_steps + 1) * cfg.period)  # (N, N_p + 1), m
        hints = bank.locate(cid, s[:, None] + ahead, self.hint[sel, None])  # ahead[:, 0] = 0: the contact point
        px, py, tx, ty = bank.point(cid, s[:, None], hints[:, :1].copy())
        hints[:, 0] = self.hint[sel]
        n = self.frame[sel]  # probes along t = rot90(n): c + i v_d T t (see EdgeFollowEnv.preview)
        if cfg.preview_model != "path":  # the static (frictionless, zero-velocity) resultant at each tool
            static, _, _ = bank.contact(self.law, cid, self.hint[sel], tool, np.zeros_like(tool))
            n = edge_normals(static, tool, px[:, 0], py[:, 0], tx[:, 0], ty[:, 0], n)
        x, y = tool[:, :1] - ahead * n[:, 1:], tool[:, 1:] + ahead * n[:, :1]
        if rows is None and self._fresh.any():  # the one or two faces of each tool that the probes can touch
            faces = bank.near_faces(self.law, self._window, ahead[:, -1])
            usable = self._fresh[:, None] & (hints == self._window["hint"][:, None])
            pressed = bank.probe_engagement(self.law, cid, hints, x, y, self._window, faces, usable)
        else:
            pressed = bank.engagement(self.law, cid, hints, x, y)
        preview = cfg.preview_gain * (pressed[:, :1] - pressed[:, 1:])  # see EdgeFollowEnv.preview
        errors = self.errors[sel]
        obs = np.concatenate([errors[:, :1], preview, errors[:, 1:], self.commands[sel], speed[:, None]], axis=1)
        return obs.astype(np.float32), np.concatenate([px[:, :1], py[:, :1]], axis=1)

    def info(self, v_n: np.ndarray, code: np.ndarray) -> dict[str, Any]:
        """Per-env info arrays (the same keys as the single env's ``info``)."""
        return {
            "contact_force": self.force.copy(),
            "force_error": self.force - self.cfg.bias_force,
            "normal_velocity_command": v_n,
            "arc_length": self.s.copy(),
            "tangential_speed": self.speed.copy(),
            "stiffness": self.k.copy(),
            "is_success": code == 1,
            "termination_reason": REASONS[code],
        }


def edge_normals(
    static: np.ndarray,
    tool: np.ndarray,
    px: np.ndarray,
    py: np.ndarray,
    tx: np.ndarray,
    ty: np.ndarray,
    frame: np.ndarray,
) -> np.ndarray:
    """:meth:`EdgeFollowEnv.edge_normal` per row: (N, 2) unit true edge normals.

    ``static``: the frictionless contact resultant at each tool (N, 2); where it is 0 (out of contact),
    the direction from the contact point (px, py) to the tool, and where the centre is on the edge or past
    it (opposite the force ``frame``), the contour normal (ty, -tx) at the contact point.
    """
    size = np.hypot(static[:, 0], static[:, 1])
    dx, dy = tool[:, 0] - px, tool[:, 1] - py
    d = np.hypot(dx, dy)
    ok = (d > 0.0) & (dx * frame[:, 0] + dy * frame[:, 1] > 0.0)
    safe = np.where(ok, d, 1.0)
    fallback = np.stack([np.where(ok, dx / safe, ty), np.where(ok, dy / safe, -tx)], axis=1)
    touching = size > 0.0
    return np.where(touching[:, None], static / np.where(touching, size, 1.0)[:, None], fallback)
