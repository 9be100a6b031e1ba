"""The batched model backend: many edge-following loops stepped at once.

It simulates exactly the loop of :class:`~edgefollow.envs.edge_env.EdgeFollowEnv` on the model backend
(same contours, contact law, G(z), frame, observation, reward and termination; the tests compare both
step by step): the per-env work (arm, contact, closest point, preview window) is the compiled kernels of
:mod:`edgefollow.envs.kernels`, run for every env in a ``numba.prange`` loop on ``num_threads`` threads
(default: all of numba's); sensing, frame, histories, reward and termination are a few NumPy calls on
the whole batch. Every env's numbers are those of the single env (the same kernels), whatever the
thread count. Finished environments are reset in the same step
(the final observation is kept). The Random task draws contours from a seeded pool of
``random_pool_size`` contours (generating a contour costs about a millisecond, too slow per reset).
"""

from __future__ import annotations

import numbers
from typing import Any

import numpy as np
from edgefollow.envs.config import EnvConfig
from edgefollow.envs.contours import Contour
from edgefollow.envs.edge_env import (
    END_MARGIN_M,
    EXTRA_TIME_S,
    REWARD_EFFORT_WEIGHT,
    REWARD_FORCE_SCALE_N,
    REWARD_FORCE_WEIGHT,
    START_OFFSET_M,
)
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
        num_threads: int | None = None,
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
        import numba  # imported with the first batched env, not with edgefollow
        from edgefollow.envs import kernels

        most = int(numba.config.NUMBA_NUM_THREADS)  # type: ignore[attr-defined]
        if num_threads is not None and not (isinstance(num_threads, int) and 1 <= num_threads <= most):
            raise ValueError(f"num_threads: expected None (all) or an integer in 1..{most}, got {num_threads!r}")
        self.n, self.task, self.cfg = num_envs, task, config
        self.num_threads = most if num_threads is None else num_threads
        self._numba, self._kernels = numba, kernels
        self.layout = ObservationLayout(config.preview_steps, config.history)
        self.rng = np.random.default_rng(seed)
        self.pool_seed = RANDOM_POOL_SEED if seed is None else seed
        self.bank = kernels.ContourPool.of(self._contours(task, contour, random_pool_size), START_OFFSET_M)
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
        self.point, self.gap = np.zeros((n, 2)), np.zeros(n)  # the closest contour point and the tool's distance
        self._all = np.arange(n)
        self._scratch = np.empty((n, kernels.SCRATCH_ROWS, 3))  # per env: its contact queries' work rows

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
        self.hint[rows] = self.bank.start_hint[cid]  # the piece of the start point
        normal, self.point[rows] = self.bank.start_normal[cid], self.bank.start_point[cid]
        self.k[rows] = cfg.draw_stiffness(self.rng, m)
        gap = (-cfg.bias_force / self.k[rows] if cfg.start == "contact" else np.full(m, cfg.approach_distance))[:, None]
        self.origin[rows] = self.point[rows] + normal * (cfg.tool_radius + gap)
        self.tool[rows], self.frame[rows], self.s[rows] = self.origin[rows], normal, START_OFFSET_M
        index = self._all[rows]
        force = np.empty((m, 2))
        self._numba.set_num_threads(self.num_threads)
        self._kernels.batched_force(
            self.bank.pieces,
            self.bank.vertices,
            self.bank.count,
            self.cid,
            index,
            self.hint,
            self.origin,
            self.k,
            cfg.tool_radius,
            cfg.friction,
            force,
            self._scratch,
        )
        self._sense(rows, force)
        if cfg.start == "approach":
            self._approach(index)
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
        obs, _ = self.observe()
        code = self._termination(a)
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
        cfg, bank, index = self.cfg, self.bank, self._all[rows]
        force = np.empty((len(index), 2))
        self._numba.set_num_threads(self.num_threads)
        self._kernels.batched_advance(
            bank.pieces,
            bank.vertices,
            bank.starts,
            bank.count,
            self.cid,
            index,
            np.ascontiguousarray(velocity),
            self.origin,
            self.pc,
            self.pa,
            self.v_prev,
            self.tool,
            self.hint,
            self.s,
            self.point,
            self.gap,
            self.k,
            cfg.period,
            cfg.tool_radius,
            cfg.friction,
            force,
            self._scratch,
        )
        self._sense(rows, force)

    def _sense(self, rows: np.ndarray | slice, force: np.ndarray) -> None:
        cfg = self.cfg
        if cfg.force_noise_std > 0.0:
            force = force + cfg.force_noise_std * self.rng.standard_normal(force.shape)
        self.measured[rows] = np.clip(force, -cfg.sensor_range, cfg.sensor_range)
        self.force[rows] = self._kernels.python_norms(self.measured[rows])  # math.hypot, as the single env's

    def _update_frame(self, rows: np.ndarray | slice) -> None:
        """N = F / |F| where |F| >= min_force (Yong §2.2); kept elsewhere."""
        f, meas = self.force[rows], self.measured[rows]
        keep = f < self.cfg.min_force
        self.frame[rows] = np.where(keep[:, None], self.frame[rows], meas / np.where(keep, 1.0, f)[:, None])

    def _error(self, force: np.ndarray) -> np.ndarray:
        return np.clip(force - self.cfg.bias_force, -FORCE_BOUND_N, FORCE_BOUND_N)

    def _termination(self, a: np.ndarray) -> np.ndarray:
        cfg = self.cfg
        self.low = np.where(self.force < cfg.min_force, self.low + 1, 0)
        self.sat = np.where(np.abs(a) >= 1.0, self.sat + 1, 0)
        away = self.gap > cfg.tool_radius + cfg.workspace_margin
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
        """Observations (N, size) float32 and the current contact points (N, 2); of ``rows`` only if given."""
        cfg, bank = self.cfg, self.bank
        sel = slice(None) if rows is None else rows
        index = self._all[sel]
        preview = np.empty((len(index), cfg.preview_steps))
        self._numba.set_num_threads(self.num_threads)
        self._kernels.batched_preview(
            bank.pieces,
            bank.vertices,
            bank.ends,
            bank.starts,
            bank.count,
            self.cid,
            index,
            self.tool,
            self.hint,
            self.s,
            self.speed,
            cfg.period,
            cfg.preview_gain,
            cfg.tool_radius,
            cfg.preview_model == "path",
            self.frame,
            self.point,
            preview,
            self._scratch,
        )  # see EdgeFollowEnv.preview
        errors = self.errors[sel]
        obs = np.concatenate([errors[:, :1], preview, errors[:, 1:], self.commands[sel], self.speed[sel, None]], axis=1)
        return obs.astype(np.float32), self.point[sel].copy()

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
