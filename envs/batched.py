"""The batched model backend: many edge-following loops stepped at once.

It simulates exactly the loop of :class:`~edgefollow.envs.edge_env.EdgeFollowEnv` on the model backend
(same contours, contact law, G(z), frame, observation, reward and termination; the tests compare both
step by step): each env's whole period is the single env's compiled step
(:func:`edgefollow.envs.step_kernel.model_step`), run for every env in one ``numba.prange`` loop on
``num_threads`` threads (default: all of numba's). Every env's numbers are those of the single env (the
same kernel), whatever the thread count.

Seeding (Gymnasium's vector convention): every env (row) has its own generator, seeded as the single
env's (``gymnasium.utils.seeding.np_random``), and draws from it what the single env draws from its
``np_random`` in the same order: the Random task's contour, the episode's speed and stiffness, then the
sensor noise in blocks of ``NOISE_BLOCK``. So row i after ``reset(seed=s)`` is ``gym.make(id,
backend="model").reset(seed=s + i)`` bit for bit, a list gives every row its seed, and a reset without a
seed (the auto-reset) continues the row's own stream as the single env's next ``reset()`` would.
Finished environments are reset in the same step (the final observation is kept).

The Random task draws each row's contour from its generator (about 20 ms a contour; the contour of a
given reset seed is cached). ``random_pool_size=N`` instead draws contours from a seeded pool of N
(fast resets for training, the default of the SB3 adapter; the episodes are then not the single env's).

Per-row episode options: ``row_configs`` gives every row its own :class:`EnvConfig` (tangential speed,
physics, sensor noise, ...) on the shared observation layout and contour (the batched evaluation runs
many settings of one controller in one batch); :meth:`BatchedEdgeModel.keep` drops finished rows.
"""

from __future__ import annotations

import math
import numbers
from collections import OrderedDict
from collections.abc import Sequence
from typing import Any

import numpy as np
from edgefollow.envs import step_layout as lay
from edgefollow.envs.config import EnvConfig
from edgefollow.envs.contours import Contour
from edgefollow.envs.edge_env import (
    END_MARGIN_M,
    EXTRA_TIME_S,
    NOISE_BLOCK,
    START_OFFSET_M,
)
from edgefollow.envs.observation import ObservationLayout
from edgefollow.envs.tasks import make_contour, user_contour
from gymnasium.utils import seeding

#: Seed of the Random pool (``random_pool_size``) when none is given.
RANDOM_POOL_SEED = 20260101
REASONS = np.array(lay.REASONS, dtype=object)
#: The config fields every row shares (the observation layout, the contour, the loop's period).
SHARED_FIELDS = ("backend", "preview_steps", "history", "measurement_delay", "period", "tool_radius", "contour_options")
#: Random contours of seeded resets kept (seed and options -> contour and the generator after it).
CONTOUR_CACHE_SIZE = 256
_CONTOURS: OrderedDict[tuple[int, str], tuple[Contour, Any]] = OrderedDict()


class BatchedEdgeModel:
    """``num_envs`` model-backend loops in lock-step (state arrays have a leading env axis).

    Args:
        num_envs: Rows.
        task: A task of ``TASK_NAMES``.
        config: The shared configuration (spaces, contour).
        contour: A fixed contour (as the single env's ``contour``).
        random_pool_size: None (each row's Random contour from its generator) or a pool size.
        seed: Seed of the Random pool (``random_pool_size`` only).
        num_threads: The kernels' threads (default all).
        row_configs: Every row's configuration (default ``config``); :data:`SHARED_FIELDS` must be ``config``'s.
    """

    #: Attributes with a leading row axis (what :meth:`keep` subsets).
    ROW_ARRAYS = ("cid", "state", "params", "buffers", "obs", "_out", "_quiet", "_scratch", "_blocks", "_at")
    ROW_LISTS = ("rngs", "cfgs")

    def __init__(
        self,
        num_envs: int,
        task: str,
        config: EnvConfig,
        contour: Any = None,
        random_pool_size: int | None = None,
        seed: int | None = None,
        num_threads: int | None = None,
        row_configs: Sequence[EnvConfig] | None = None,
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
        if random_pool_size is not None and not (isinstance(random_pool_size, int) and random_pool_size >= 1):
            raise ValueError(f"random_pool_size: expected None or a positive integer, got {random_pool_size!r}")
        import numba  # imported with the first batched env, not with edgefollow
        from edgefollow.envs import kernels, step_kernel

        most = int(numba.config.NUMBA_NUM_THREADS)  # type: ignore[attr-defined]
        if num_threads is not None and not (isinstance(num_threads, int) and 1 <= num_threads <= most):
            raise ValueError(f"num_threads: expected None (all) or an integer in 1..{most}, got {num_threads!r}")
        self.n, self.task, self.cfg = num_envs, task, config
        self.cfgs = _row_configs(num_envs, config, row_configs)
        self.num_threads = most if num_threads is None else num_threads
        self._numba, self._step, self._kernels = numba, step_kernel, kernels
        self.layout = ObservationLayout(config.preview_steps, config.history)
        self.rngs: list[np.random.Generator | None] = [None] * num_envs
        self.per_row_contours = contour is None and task == "random" and random_pool_size is None
        n = num_envs
        self.cid = np.arange(n, dtype=np.int64) if self.per_row_contours else np.zeros(n, dtype=np.int64)
        pool_seed = RANDOM_POOL_SEED if seed is None else seed
        self._row_contours: list[Contour] = []
        self.bank = kernels.ContourPool.of(self._contours(task, contour, random_pool_size, pool_seed), START_OFFSET_M)
        self.state = np.zeros((n, lay.STATE_SIZE))  # per env: the state of step_kernel (S_ layout)
        self.params = np.array([lay.params_of(c) for c in self.cfgs])  # per env: the episode's constants (P_)
        self.buffers = np.zeros((n, lay.buffer_layout(config.preview_steps, config.history, 0)[-1]))
        self.obs = np.zeros((n, self.layout.size), dtype=np.float32)
        self._out = np.zeros((n, step_kernel.OUT_SIZE))
        self._quiet = np.zeros((n, 2))  # the noise draws when there is no sensor noise
        self._all = np.arange(n)
        self._scratch = np.empty((n, kernels.SCRATCH_ROWS, 3))  # per env: its contact queries' work rows
        self._noisy = any(c.force_noise_std > 0.0 for c in self.cfgs)
        self._blocks = np.zeros((n, NOISE_BLOCK if self._noisy else 0))  # per env: its block of noise draws
        self._at = np.full(n, NOISE_BLOCK, dtype=np.int64)  # the next draw in the block (NOISE_BLOCK: none left)

    def _contours(self, task: str, contour: Any, pool: int | None, pool_seed: int) -> list[Contour]:
        if contour is not None:
            return [user_contour(contour, self.cfg.tool_radius, max(c.max_speed for c in self.cfgs) * self.cfg.period)]
        if task != "random":
            return [make_contour(task, None, self.cfg.contour_options)]
        if pool is None:  # placeholders until each row's first reset draws its own
            self._row_contours = [make_contour("straight", None, {})] * self.n
            return self._row_contours
        pool_rng = np.random.default_rng(pool_seed)
        return [make_contour("random", pool_rng, self.cfg.contour_options) for _ in range(pool)]

    # ---------------------------------------------------------------- reset
    def reset(self, rows: np.ndarray | slice, seed: int | Sequence[int] | None = None) -> None:
        """Reset the environments ``rows`` (index array or ``slice(None)``).

        ``seed``: None (every row continues its own generator; a row that has none gets a random seed),
        an integer s >= 0 (the r-th reset row gets s + r) or one integer >= 0 per reset row.
        """
        index = self._all[rows]
        m = len(index)
        seeds = _seeds(seed, m)
        if m == 0:
            return
        speeds, stiffness = np.empty(m), np.empty(m)
        max_steps = np.empty(m)
        contours: list[Contour] = []
        for r, i in enumerate(index):
            row_seed = None if seeds is None else seeds[r]
            if row_seed is not None or self.rngs[i] is None:
                self.rngs[i] = seeding.np_random(row_seed)[0]
            speeds[r], stiffness[r], max_steps[r], new = self._draw_episode(i, row_seed)
            if new is not None:
                contours.append(new)
        if self.per_row_contours:
            self._place_contours(index, contours)
        self._at[index] = NOISE_BLOCK  # the first reading draws a new block, as the single env's
        self._start(index, speeds, stiffness, max_steps)

    def _draw_episode(self, i: int, seed: int | None) -> tuple[float, float, float, Contour | None]:
        """Row i's episode draws, in the single env's order: (speed m/s, K_t N/m, period limit, new contour)."""
        cfg, rng = self.cfgs[i], self.rngs[i]
        assert rng is not None  # set by reset
        contour = None
        if self.per_row_contours:
            contour = _random_contour(rng, seed, cfg.contour_options)
            length = contour.length
        else:
            if len(self.bank.contours) > 1:
                self.cid[i] = rng.integers(len(self.bank.contours))
            length = float(self.bank.total[self.cid[i]])
        speed = float(rng.uniform(*cfg.tangential_speed_range)) if cfg.tangential_speed_range else cfg.tangential_speed
        limit = cfg.max_episode_steps or int(math.ceil((2.0 * length / speed + EXTRA_TIME_S) / cfg.period))
        return speed, float(cfg.draw_stiffness(rng)), limit, contour

    def _place_contours(self, index: np.ndarray, contours: list[Contour]) -> None:
        """Put the new contours of rows ``index`` into their slots of the pool (slot ``cid[i]`` is row i's)."""
        for i, contour in zip(index, contours, strict=True):
            self._row_contours[self.cid[i]] = contour
        bank, new = self.bank, self._kernels.ContourPool.of(contours, START_OFFSET_M)
        if new.pieces.shape[1] > bank.pieces.shape[1]:  # wider than the pool: rebuild it
            self.bank = self._kernels.ContourPool.of(self._row_contours, START_OFFSET_M)
            return
        slots, width = self.cid[index], new.pieces.shape[1]
        for name, extra in (("pieces", 0), ("vertices", 1), ("ends", 0), ("starts", 1)):
            getattr(bank, name)[slots, : width + extra] = getattr(new, name)
        for name in ("count", "total", "start_hint", "start_point", "start_normal"):
            getattr(bank, name)[slots] = getattr(new, name)

    def _start(self, index: np.ndarray, speed: np.ndarray, stiffness: np.ndarray, max_steps: np.ndarray) -> None:
        """Place rows ``index`` at the start of their episodes (at rest, or approaching) and observe."""
        cfgs = [self.cfgs[i] for i in index]
        cid = self.cid[index]
        bias = np.array([c.bias_force for c in cfgs])
        contact = np.array([c.start == "contact" for c in cfgs])
        distance = np.array([c.approach_distance for c in cfgs])
        gap = np.where(contact, -bias / stiffness, distance)[:, None]
        normal, point = self.bank.start_normal[cid], self.bank.start_point[cid]
        origin = point + normal * (self.cfg.tool_radius + gap)
        state = np.zeros((len(index), lay.STATE_SIZE))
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
        self.params[index, lay.P_SUCCESS_ARC] = self.bank.total[cid] - END_MARGIN_M
        self.params[index, lay.P_MAX_STEPS] = max_steps
        self._rows(self._step.ROWS_READ, index)
        if not contact.all():
            self._approach(index[~contact])
        self._rows(self._step.ROWS_START, index, noisy=False)

    def _approach(self, rows: np.ndarray) -> None:
        """Yong §2.1 for the envs ``rows``: along the edge normal until the contact-force threshold."""
        cfgs = [self.cfgs[i] for i in rows]
        speed = np.array([c.approach_speed for c in cfgs])
        force = np.array([c.approach_force for c in cfgs])
        velocity = -speed[:, None] * self.state[rows, lay.S_FRAME_X : lay.S_FRAME_X + 2]
        limit = max(int(math.ceil(3.0 * c.approach_distance / c.approach_speed / c.period)) for c in cfgs)
        for _ in range(limit):
            self._rows(self._step.ROWS_APPROACH, rows, velocity=velocity)
            done = self.state[rows, lay.S_FORCE] >= force
            self._rows(self._step.ROWS_FRAME, rows[done], noisy=False)
            rows, velocity, force = rows[~done], velocity[~done], force[~done]
            if len(rows) == 0:
                return
        raise RuntimeError(f"approach: no contact within {limit} periods; check approach_distance/approach_speed")

    def _rows(self, what: int, rows: np.ndarray, velocity: np.ndarray | None = None, noisy: bool = True) -> None:
        """:func:`step_kernel.batched_rows` for ``rows``, with their sensor-noise draws (if ``noisy``)."""
        m = len(rows)
        noise = self._draws(rows) if noisy else self._quiet[:m]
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

    def _draws(self, rows: np.ndarray) -> np.ndarray:
        """(m, 2): the next two draws of every row's noise stream for one sensor reading (zeros if noiseless).

        Each row reads its block of ``NOISE_BLOCK`` standard normals drawn from its own generator and draws
        the next block when it is used up, as the single env does (NumPy's stream does not depend on how
        it is cut into blocks, but the single env's next episode starts after a whole block).
        """
        if not self._noisy:
            return self._quiet[: len(rows)]
        at = self._at[rows]
        for r in np.flatnonzero(at >= NOISE_BLOCK):
            i = rows[r]
            if self.cfgs[i].force_noise_std > 0.0:  # a noiseless row draws nothing (as the single env)
                self._blocks[i] = self.rngs[i].standard_normal(NOISE_BLOCK)
            at[r] = 0
        self._at[rows] = at + 2
        return np.stack((self._blocks[rows, at], self._blocks[rows, at + 1]), axis=1)

    def keep(self, rows: np.ndarray) -> None:
        """Keep only the envs ``rows`` (in that order): the batch shrinks to ``len(rows)`` envs."""
        rows = np.asarray(rows, dtype=np.int64)
        if len(rows) == 0:
            raise ValueError("rows: expected at least one env to keep, got none")
        for name in self.ROW_ARRAYS:
            setattr(self, name, np.ascontiguousarray(getattr(self, name)[rows]))
        for name in self.ROW_LISTS:
            setattr(self, name, [getattr(self, name)[i] for i in rows])
        self.n, self._all = len(rows), np.arange(len(rows))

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
        noise = self._draws(self._all)
        self._numba.set_num_threads(self.num_threads)
        self._step.batched_step(
            *self._pool_arrays(),
            self.state,
            self.params,
            self.buffers,
            noise,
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

    @property
    def contour_length(self) -> np.ndarray:
        """Every env's contour length (m)."""
        return self.bank.total[self.cid].copy()

    def info(self, v_n: np.ndarray, code: np.ndarray) -> dict[str, Any]:
        """Per-env info arrays (the same keys as the single env's ``info``)."""
        state = self.state
        force = state[:, lay.S_FORCE].copy()
        return {
            "contact_force": force,
            "force_error": force - self.params[:, lay.P_BIAS],
            "normal_velocity_command": v_n,
            "arc_length": state[:, lay.S_ARC].copy(),
            "tangential_speed": state[:, lay.S_SPEED].copy(),
            "stiffness": state[:, lay.S_STIFFNESS].copy(),
            "is_success": code == 1,
            "termination_reason": REASONS[code],
        }


def _row_configs(n: int, config: EnvConfig, row_configs: Sequence[EnvConfig] | None) -> list[EnvConfig]:
    """Every row's config; the :data:`SHARED_FIELDS` must be ``config``'s."""
    if row_configs is None:
        return [config] * n
    if len(row_configs) != n:
        raise ValueError(f"row_configs: expected {n} configs (one per env), got {len(row_configs)}")
    for r, c in enumerate(row_configs):
        for name in SHARED_FIELDS:
            if getattr(c, name) != getattr(config, name):
                raise ValueError(
                    f"row_configs[{r}].{name}: every row shares the batch's {name} = {getattr(config, name)!r}, "
                    f"got {getattr(c, name)!r}; run another batch for it"
                )
    return list(row_configs)


def _seeds(seed: Any, m: int) -> list[int] | None:
    """The reset rows' seeds (None: continue their generators); see :meth:`BatchedEdgeModel.reset`."""
    if seed is None:
        return None
    if _is_seed(seed):
        return [int(seed) + r for r in range(m)]
    values = list(seed) if isinstance(seed, list | tuple | np.ndarray) else None
    if values is None or not all(_is_seed(s) for s in values):
        raise ValueError(
            f"seed: expected None, an integer >= 0 (env i gets seed + i) or a list of {m} integers >= 0, got {seed!r}"
        )
    if len(values) != m:
        raise ValueError(f"seed: expected one seed per reset env ({m}), got {len(values)}")
    return [int(s) for s in values]


def _is_seed(value: Any) -> bool:
    return isinstance(value, numbers.Integral) and not isinstance(value, bool) and int(value) >= 0


def _random_contour(rng: np.random.Generator, seed: int | None, options: dict[str, Any]) -> Contour:
    """The Random contour ``rng`` draws (the single env's); a fresh seed's is cached with the generator after it."""
    if seed is None:
        return make_contour("random", rng, options)
    key = (seed, repr(sorted(options.items())))
    if key in _CONTOURS:
        _CONTOURS.move_to_end(key)
        contour, after = _CONTOURS[key]
        rng.bit_generator.state = after
        return contour
    contour = make_contour("random", rng, options)
    _CONTOURS[key] = (contour, rng.bit_generator.state)
    while len(_CONTOURS) > CONTOUR_CACHE_SIZE:
        _CONTOURS.popitem(last=False)
    return contour
