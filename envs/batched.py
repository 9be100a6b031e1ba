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
from edgefollow.envs import episode
from edgefollow.envs import step_layout as lay
from edgefollow.envs.config import EnvConfig
from edgefollow.envs.contours import Contour
from edgefollow.envs.episode import START_OFFSET_M
from edgefollow.envs.observation import ObservationLayout
from edgefollow.envs.step_layout import Period, Work
from edgefollow.envs.tasks import make_contour, user_contour

#: Seed of the Random pool when none is given (the evaluation's Random contours come from reset seeds).
RANDOM_POOL_SEED = 20260101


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
        self.n, self.task, self.config = num_envs, task, config
        self.num_threads = most if num_threads is None else num_threads
        self._numba, self._step = numba, step_kernel
        self.layout = ObservationLayout(config.preview_steps, config.history)
        self.rng = np.random.default_rng(seed)
        self.pool_seed = RANDOM_POOL_SEED if seed is None else seed
        self.pool = kernels.ContourPool.of(self._contours(task, contour, random_pool_size), START_OFFSET_M)
        n = num_envs
        self.cid = np.zeros(n, dtype=np.int64)
        self._contours_of_envs = self.pool.pooled(self.cid)  # the kernels' view of the pool and cid
        self.state = np.zeros(n, dtype=lay.STATE)  # per env: the state record of step_kernel
        self.params = lay.params_of(config, n)  # per env: the episode's constants
        self.buffers = np.zeros((n, lay.buffer_layout(config.preview_steps, config.history, 0)[-1]))
        self.obs = np.zeros((n, self.layout.size), dtype=np.float32)
        self._out = np.zeros(n, dtype=lay.PERIOD)
        self._quiet = np.zeros((n, 2))  # the noise draws when there is no sensor noise
        self._all = np.arange(n)
        self._scratch = np.empty((n, kernels.SCRATCH_ROWS, 3))  # per env: its contact queries' work rows

    def _contours(self, task: str, contour: Any, pool: int) -> list[Contour]:
        if contour is not None:
            return [user_contour(contour, self.config.tool_radius, self.config.max_speed * self.config.period)]
        if task != "random":
            return [make_contour(task, None, self.config.contour_options)]
        pool_rng = np.random.default_rng(self.pool_seed)
        return [make_contour("random", pool_rng, self.config.contour_options) for _ in range(pool)]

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
        cfg, index = self.config, self._all[rows]
        m = len(index)
        if m == 0:
            return
        cid = self.cid[index] = self.rng.integers(len(self.pool.contours), size=m)
        lo, hi = cfg.tangential_speed_range or (cfg.tangential_speed, cfg.tangential_speed)
        speed = self.rng.uniform(lo, hi, size=m) if cfg.tangential_speed_range else np.full(m, lo)
        stiffness = cfg.draw_stiffness(self.rng, m)
        pool = self.pool
        start = episode.Start(pool.start_point[cid], pool.start_normal[cid], pool.start_hint[cid], pool.total[cid])
        state, params = np.zeros(m, dtype=lay.STATE), self.params[index]
        episode.place(cfg, state, params, start, speed, stiffness)
        self.state[index], self.params[index] = state, params
        self._rows(self._step.ROWS_READ, index)
        if cfg.start == "approach":
            episode.approach(cfg, self.state, index, self._approach_period, self._settle)
        self._rows(self._step.ROWS_START, index, noisy=False)

    def _approach_period(self, rows: np.ndarray, velocity: np.ndarray) -> None:
        """One approach period (:func:`episode.approach`) of the envs ``rows`` under ``velocity`` (m/s, per env)."""
        self._rows(self._step.ROWS_APPROACH, rows, velocity=velocity)

    def _settle(self, rows: np.ndarray) -> None:
        """The approach's end (:func:`episode.approach`) for the envs ``rows``: the frame from the reading."""
        self._rows(self._step.ROWS_FRAME, rows, noisy=False)

    def _rows(self, what: int, rows: np.ndarray, velocity: np.ndarray | None = None, noisy: bool = True) -> None:
        """:func:`step_kernel.batched_rows` for ``rows``, with their sensor-noise draws (if ``noisy``)."""
        m = len(rows)
        noise = self._draws(m) if noisy else self._quiet[:m]
        self._numba.set_num_threads(self.num_threads)
        self._step.batched_rows(
            what,
            self._contours_of_envs,
            rows,
            self.state,
            self.params,
            Work(self.buffers, noise, self._scratch),
            self._quiet[:m] if velocity is None else np.ascontiguousarray(velocity),
            self.obs,
        )

    def _draws(self, m: int) -> np.ndarray:
        """(m, 2) standard normal draws for m sensor readings (zeros without sensor noise)."""
        if self.config.force_noise_std > 0.0:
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
        work = Work(self.buffers, self._draws(self.n), self._scratch)
        self._step.batched_step(
            self._contours_of_envs, self.state, self.params, work, a, self.obs, out
        )  # the whole period of every env (step_kernel.model_step)
        p = Period._make(out[name].copy() for name in Period._fields)
        speed, stiffness, tool = self.state["speed"].copy(), self.state["stiffness"].copy(), np.stack((p.x, p.y), -1)
        bias, rewards = self.config.bias_force, (p.reward_force, p.reward_effort)
        info = episode.info(p.force, p.v_n, p.arc, tool, p.code, speed, stiffness, bias, *rewards)
        return self.obs.copy(), p.reward_force + p.reward_effort, p.code > 0, p.truncated, info

    # ---------------------------------------------------------- observation
    def observe(self, rows: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Observations (N, size) float32 and the current contact points (N, 2); of ``rows`` only if given."""
        sel = slice(None) if rows is None else rows
        return self.obs[sel].copy(), self.state["point"][sel].copy()

    @property
    def stiffness(self) -> np.ndarray:
        """Every env's total contact stiffness K_t (N/m) of its episode."""
        return self.state["stiffness"].copy()
