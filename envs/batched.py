"""The batched model backend: many edge-following loops stepped at once.

It simulates exactly the loop of :class:`~edgefollow.envs.edge_env.EdgeFollowEnv` on the model backend
(same contours, contact law, G(z), frame, observation, reward and termination; the tests compare both
step by step): each env's whole period is the single env's compiled step
(:func:`edgefollow.envs.step_kernel.model_step`), run for every env in one ``numba.prange`` loop on
``num_threads`` threads (default: all of numba's); the sensor noise is drawn for the batch from one
generator. Every env's numbers are those of the single env (the same kernel), whatever the thread count.
Finished environments are reset in the same step (the final observation is kept). The Random task draws
contours from a seeded pool of ``random_pool_size`` contours (generating a contour costs about a
millisecond, too slow per reset).
"""

from __future__ import annotations

import numbers
from typing import Any

import numpy as np
from edgefollow.envs import step_layout as lay
from edgefollow.envs.config import EnvConfig
from edgefollow.envs.contours import Contour
from edgefollow.envs.edge_env import (
    END_MARGIN_M,
    EXTRA_TIME_S,
    START_OFFSET_M,
)
from edgefollow.envs.observation import ObservationLayout
from edgefollow.envs.tasks import make_contour, user_contour

#: Seed of the Random pool when none is given (the evaluation's Random contours come from reset seeds).
RANDOM_POOL_SEED = 20260101
REASONS = np.array(lay.REASONS, dtype=object)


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
        from edgefollow.envs import kernels, step_kernel

        most = int(numba.config.NUMBA_NUM_THREADS)  # type: ignore[attr-defined]
        if num_threads is not None and not (isinstance(num_threads, int) and 1 <= num_threads <= most):
            raise ValueError(f"num_threads: expected None (all) or an integer in 1..{most}, got {num_threads!r}")
        self.n, self.task, self.cfg = num_envs, task, config
        self.num_threads = most if num_threads is None else num_threads
        self._numba, self._step = numba, step_kernel
        self.layout = ObservationLayout(config.preview_steps, config.history)
        self.rng = np.random.default_rng(seed)
        self.pool_seed = RANDOM_POOL_SEED if seed is None else seed
        self.bank = kernels.ContourPool.of(self._contours(task, contour, random_pool_size), START_OFFSET_M)
        n = num_envs
        self.cid = np.zeros(n, dtype=np.int64)
        self.state = np.zeros((n, lay.STATE_SIZE))  # per env: the state of step_kernel (S_ layout)
        self.params = np.zeros((n, lay.PARAMS_SIZE))  # per env: the episode's constants (P_ layout)
        self.params[:] = lay.params_of(config)
        self.buffers = np.zeros((n, lay.buffer_layout(config.preview_steps, config.history, 0)[-1]))
        self.obs = np.zeros((n, self.layout.size), dtype=np.float32)
        self._out = np.zeros((n, step_kernel.OUT_SIZE))
        self._quiet = np.zeros((n, 2))  # the noise draws when there is no sensor noise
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
        cfg, index = self.cfg, self._all[rows]
        m = len(index)
        if m == 0:
            return
        cid = self.cid[index] = self.rng.integers(len(self.bank.contours), size=m)
        lo, hi = cfg.tangential_speed_range or (cfg.tangential_speed, cfg.tangential_speed)
        speed = self.rng.uniform(lo, hi, size=m) if cfg.tangential_speed_range else np.full(m, lo)
        total = self.bank.total[cid]
        max_steps = cfg.max_episode_steps or np.ceil((2.0 * total / speed + EXTRA_TIME_S) / cfg.period)
        stiffness = cfg.draw_stiffness(self.rng, m)
        gap = (-cfg.bias_force / stiffness if cfg.start == "contact" else np.full(m, cfg.approach_distance))[:, None]
        normal, point = self.bank.start_normal[cid], self.bank.start_point[cid]
        origin = point + normal * (cfg.tool_radius + gap)
        state = np.zeros((m, lay.STATE_SIZE))
        for column, values in (
            (lay.S_ORIGIN_X, origin),
            (lay.S_TOOL_X, origin),
            (lay.S_FRAME_X, normal),
            (lay.S_POINT_X, point),
        ):
            state[:, column : column + 2] = values
        state[:, lay.S_ARC], state[:, lay.S_HINT] = START_OFFSET_M, self.bank.start_hint[cid]  # the start piece
        state[:, lay.S_SPEED], state[:, lay.S_STIFFNESS] = speed, stiffness
        self.state[index] = state
        self.params[index, lay.P_SUCCESS_ARC] = total - END_MARGIN_M
        self.params[index, lay.P_MAX_STEPS] = max_steps
        self._rows(self._step.ROWS_READ, index)
        if cfg.start == "approach":
            self._approach(index)
        self._rows(self._step.ROWS_START, index, noisy=False)

    def _approach(self, rows: np.ndarray) -> None:
        """Yong §2.1 for the envs ``rows``: along the edge normal until the contact-force threshold."""
        cfg = self.cfg
        velocity = -cfg.approach_speed * self.state[rows, lay.S_FRAME_X : lay.S_FRAME_X + 2]
        limit = int(np.ceil(3.0 * cfg.approach_distance / cfg.approach_speed / cfg.period))
        for _ in range(limit):
            self._rows(self._step.ROWS_APPROACH, rows, velocity=velocity)
            done = self.state[rows, lay.S_FORCE] >= cfg.approach_force
            self._rows(self._step.ROWS_FRAME, rows[done], noisy=False)
            rows, velocity = rows[~done], velocity[~done]
            if len(rows) == 0:
                return
        raise RuntimeError(f"approach: no contact within {limit} periods; check approach_distance/approach_speed")

    def _rows(self, what: int, rows: np.ndarray, velocity: np.ndarray | None = None, noisy: bool = True) -> None:
        """:func:`step_kernel.batched_rows` for ``rows``, with their sensor-noise draws (if ``noisy``)."""
        m = len(rows)
        noise = self._draws(m) if noisy else self._quiet[:m]
        self._numba.set_num_threads(self.num_threads)
        self._step.batched_rows(
            what,
            *self._pool_arrays(),
            rows,
            self.state,
            self.params,
            self.buffers,
            noise,
            self._quiet[:m] if velocity is None else np.ascontiguousarray(velocity),
            self._scratch,
            self.obs,
        )

    def _pool_arrays(self) -> tuple[np.ndarray, ...]:
        """The contour pool's arrays and every env's contour, the kernels' first arguments."""
        bank = self.bank
        return bank.pieces, bank.vertices, bank.ends, bank.starts, bank.count, self.cid

    def _draws(self, m: int) -> np.ndarray:
        """(m, 2) standard normal draws for m sensor readings (zeros without sensor noise)."""
        if self.cfg.force_noise_std > 0.0:
            return self.rng.standard_normal((m, 2))
        return self._quiet[:m]

    # ----------------------------------------------------------------- step
    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """Step every environment; returns obs, reward, terminated, truncated, info (before auto-reset)."""
        a = np.asarray(actions, dtype=np.float64)
        if a.size != self.n:
            raise ValueError(f"actions: expected shape ({self.n}, 1), got {np.shape(actions)}")
        a = a.reshape(self.n)
        if not np.isfinite(a).all():
            raise ValueError("actions: expected finite numbers, found NaN or infinity")
        out = self._out
        self._numba.set_num_threads(self.num_threads)
        self._step.batched_step(
            *self._pool_arrays(),
            self.state,
            self.params,
            self.buffers,
            self._draws(self.n),
            a,
            self._scratch,
            self.obs,
            out,
        )  # the whole period of every env (step_kernel.model_step)
        code = out[:, self._step.OUT_CODE].astype(np.int64)
        info = self.info(out[:, self._step.OUT_V_N].copy(), code)
        info["reward_force"], info["reward_effort"] = out[:, 0].copy(), out[:, 1].copy()
        reward = out[:, self._step.OUT_REWARD_FORCE] + out[:, self._step.OUT_REWARD_EFFORT]
        return self.obs.copy(), reward, code > 0, out[:, self._step.OUT_TRUNCATED] != 0.0, info

    # ---------------------------------------------------------- observation
    def observe(self, rows: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Observations (N, size) float32 and the current contact points (N, 2); of ``rows`` only if given."""
        sel = slice(None) if rows is None else rows
        point = lay.S_POINT_X
        return self.obs[sel].copy(), self.state[sel, point : point + 2].copy()

    @property
    def k(self) -> np.ndarray:
        """Every env's total contact stiffness K_t (N/m) of its episode."""
        return self.state[:, lay.S_STIFFNESS].copy()

    def info(self, v_n: np.ndarray, code: np.ndarray) -> dict[str, Any]:
        """Per-env info arrays (the same keys as the single env's ``info``)."""
        state = self.state
        force = state[:, lay.S_FORCE].copy()
        return {
            "contact_force": force,
            "force_error": force - self.cfg.bias_force,
            "normal_velocity_command": v_n,
            "arc_length": state[:, lay.S_ARC].copy(),
            "tangential_speed": state[:, lay.S_SPEED].copy(),
            "stiffness": state[:, lay.S_STIFFNESS].copy(),
            "is_success": code == 1,
            "termination_reason": REASONS[code],
        }
