"""The batched model backend: many edge-following loops stepped at once.

It simulates exactly the loop of :class:`~edgefollow.envs.edge_env.EdgeFollowEnv` on the model backend
(same contours, contact law, G(z), frame, observation, reward and termination; the tests compare both
step by step): each env's whole period is the single env's compiled step
(:func:`edgefollow.envs.step_kernel.model_step`), run for every env in one ``numba.prange`` loop on
``num_threads`` threads (default: all of numba's). Every env's numbers are those of the single env (the
same kernel), whatever the thread count. The episode's time limit, start, approach and ``info`` are the
single env's functions (:mod:`edgefollow.envs.episode`).

Seeding (Gymnasium's vector convention): every env (row) has its own generator, seeded as the single
env's (``gymnasium.utils.seeding.np_random``), and draws from it what the single env draws from its
``np_random`` in the same order: the Random task's contour, the episode's draws (:meth:`EnvConfig.draw`:
speed, stiffness, then friction, sensor noise, bias force and sensor delay where their ranges are set),
then the sensor noise in blocks of ``NOISE_BLOCK``. So row i after ``reset(seed=s)`` is ``gym.make(id,
backend="model").reset(seed=s + i)`` bit for bit, a list gives every row its seed, and a reset without a
seed (the auto-reset) continues the row's own stream as the single env's next ``reset()`` would.
Finished environments are reset in the same step (the final observation is kept).

The Random task draws each row's contour from its generator (a draw costs far more than a period; the
contour of a given reset seed is cached). The auto-reset of Random rows on a config without per-episode
ranges runs in one compiled call (:mod:`edgefollow.envs.quick_reset`; the same numbers).
``random_pool_size=N`` instead draws contours from a seeded pool of N (fast resets for training, the default
of the SB3 adapter; the episodes are then not the single env's).

Per-row episode options: ``row_configs`` gives every row its own :class:`EnvConfig` (tangential speed,
physics, sensor noise, sensor delay, ...; the delay rings are sized for the longest) on the shared
observation layout, and ``row_contours`` its own contour (a fixed one, or Random's drawn per reset): the
batched evaluation runs one controller's settings of every task in one batch. :meth:`BatchedEdgeModel.keep`
drops finished rows; :meth:`BatchedEdgeModel.advance` steps without building ``info``.
"""

from __future__ import annotations

import dataclasses
import numbers
from collections import OrderedDict
from collections.abc import Callable, Hashable, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
from edgefollow.envs import episode
from edgefollow.envs import step_layout as lay
from edgefollow.envs.config import EnvConfig, EpisodeDraw
from edgefollow.envs.contours import Contour
from edgefollow.envs.edge_env import NOISE_BLOCK
from edgefollow.envs.episode import START_OFFSET_M
from edgefollow.envs.observation import ObservationLayout
from edgefollow.envs.step_layout import StepResult, Work
from edgefollow.envs.tasks import RandomContourSpec, _spec_values, make_contour, user_contour
from gymnasium.utils import seeding

if TYPE_CHECKING:
    from edgefollow.envs.random_draw import Drawn

#: Seed of the Random pool (``random_pool_size``) when none is given.
RANDOM_POOL_SEED = 20260101
#: The config fields every row shares (the observation layout, the contour, the loop's period).
SHARED_FIELDS = ("backend", "preview_steps", "history", "period", "tool_radius", "contour_options")
#: Batches (and reset rows) of fewer envs, or on one thread, step in turn, not in a parallel loop (its launch
#: costs as much as many periods of one env, and a time slice when the cores are busy:
#: docs/performance.md#design-measurements-behind-the-code).
SERIAL_BELOW = 128
#: Random contours of seeded resets kept (seed and options -> contour and the generator after it).
CONTOUR_CACHE_SIZE = 256
_CONTOURS: OrderedDict[tuple[int, str], tuple[Drawn, Any]] = OrderedDict()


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
        row_contours: Every row's contour, instead of ``task`` and ``contour``: a :class:`Contour` (fixed, as
            the single env's ``contour=``) or ``"random"`` (drawn at each reset from the row's generator, as
            the Random task); rows on different contours then step in one batch.
    """

    #: Attributes with a leading row axis (what :meth:`keep` subsets).
    ROW_ARRAYS = (
        "cid", "_redraws", "_quick", "state", "params", "buffers", "obs", "_out", "_quiet", "_scratch", "_row_noisy"
    )  # fmt: skip
    ROW_LISTS = ("rngs", "configs")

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
        row_contours: Sequence[Contour | str] | None = None,
    ) -> None:
        if not (isinstance(num_envs, int) and num_envs >= 1):
            raise ValueError(f"num_envs: expected a positive integer, got {num_envs!r}")
        if config.backend != "model":
            raise ValueError(
                f"backend: the batched simulator runs the 'model' backend only, got {config.backend!r}; for "
                "PyBullet envs use gym.make_vec(..., vectorization_mode='sync') or 'async'"
            )
        if random_pool_size is not None and not (isinstance(random_pool_size, int) and random_pool_size >= 1):
            raise ValueError(f"random_pool_size: expected None or a positive integer, got {random_pool_size!r}")
        import numba  # imported with the first batched env, not with edgefollow
        from edgefollow.envs import kernels, noise, quick_reset, random_draw, step_kernel

        most = int(numba.config.NUMBA_NUM_THREADS)  # type: ignore[attr-defined]
        if num_threads is not None and not (isinstance(num_threads, int) and 1 <= num_threads <= most):
            raise ValueError(f"num_threads: expected None (all) or an integer in 1..{most}, got {num_threads!r}")
        self.n, self.task, self.config = num_envs, task, config
        self.configs = _row_configs(num_envs, config, row_configs)
        self.num_threads = most if num_threads is None else num_threads
        self._numba, self._step, self._kernels, self._draw = numba, step_kernel, kernels, random_draw
        self._quick_reset = quick_reset
        self.layout = ObservationLayout(config.preview_steps, config.history)
        self.rngs: list[np.random.Generator | None] = [None] * num_envs
        n = num_envs
        fixed = _fixed_contours(n, row_contours, contour, random_pool_size)
        # per row: whether it draws its contour at each reset from its generator (the Random task's)
        drawn = contour is None and task == "random" and random_pool_size is None
        self._redraws = np.full(n, drawn) if fixed is None else np.array([c is None for c in fixed])
        self.per_row_contours = fixed is not None or drawn
        self.cid = np.arange(n, dtype=np.int64) if self.per_row_contours else np.zeros(n, dtype=np.int64)
        pool_seed = RANDOM_POOL_SEED if seed is None else seed
        self._row_contours: list[Drawn | None] = []
        if fixed is None:
            self.pool = kernels.ContourPool.of(
                self._contours(task, contour, random_pool_size, pool_seed), START_OFFSET_M
            )
        else:
            self.pool = self._row_pool(fixed)
        if self._redraws.any():  # drawn rows keep their pieces' tables: a Contour is built when asked for
            drawn_contours = random_draw.DrawnContours(self._row_contours, self._pool_table)
            self.pool = dataclasses.replace(self.pool, contours=drawn_contours)
        self._contours_of_envs = self.pool.pooled(self.cid)  # the kernels' view of the pool and cid
        self.state = np.zeros(n, dtype=lay.STATE)  # per env: the state record of step_kernel
        self.params = _params_of(self.configs)  # per env: the episode's constants
        self.max_delay = delay = max(c.max_delay for c in self.configs)  # every row's delay ring fits the longest
        self.buffers = np.zeros((n, lay.buffer_layout(config.preview_steps, config.history, delay)[-1]))
        self.obs = np.zeros((n, self.layout.size), dtype=np.float32)
        self._out = np.zeros(n, dtype=lay.STEP_RESULT)
        self._quiet = np.zeros((n, 2))  # the noise draws when there is no sensor noise
        self._all = np.arange(n)
        self._scratch = np.empty((n, kernels.SCRATCH_ROWS, 3))  # per env: its contact queries' work rows
        self._row_noisy = np.array([c.noisy for c in self.configs])  # per env: whether its episode has sensor noise
        self._streams = noise.NoiseStreams(n, NOISE_BLOCK)  # per env: its noise stream
        self._quick = np.zeros(n, dtype=bool)  # per env: whether its auto-reset runs in one kernel (_redraw)
        # the episode values of quick rows (a config without ranges draws nothing from its generator)
        quick = not config.draws_randomly and not config.contour_options and config.start == "contact" and config.noisy
        self._quick_values = quick_reset.fixed_values(config, config.draw(np.random.default_rng())) if quick else None
        self._set_quick(self._all)

    def set_row_configs(self, rows: np.ndarray, configs: Sequence[EnvConfig]) -> None:
        """Give rows ``rows`` new configurations from their next reset on (their episode draws' ranges).

        What a training curriculum changes between episodes: the ranges of the per-episode draws. The rows'
        delay rings were sized for the configs the batch was built with, so a new config may not reach a
        longer delay; its :data:`SHARED_FIELDS` must be the batch's.
        """
        rows = np.asarray(rows, dtype=np.int64).reshape(-1)
        if len(rows) != len(configs):
            raise ValueError(f"configs: expected one config per row ({len(rows)}), got {len(configs)}")
        longest = self.max_delay
        for i, c in zip(rows, configs, strict=True):
            for name in SHARED_FIELDS:
                if getattr(c, name) != getattr(self.config, name):
                    raise ValueError(
                        f"configs[{i}].{name}: every row shares the batch's {name} = {getattr(self.config, name)!r}, "
                        f"got {getattr(c, name)!r}"
                    )
            if c.max_delay > longest:
                raise ValueError(
                    f"configs[{i}].measurement_delay_range: expected delays of at most {longest} periods (the batch's "
                    f"delay rings), got up to {c.max_delay}; build the batch with the widest range"
                )
            self.configs[i] = c
        self._set_quick(rows)

    def _set_quick(self, rows: np.ndarray) -> None:
        """Mark which of ``rows`` reset in one kernel call (:meth:`_redraw`).

        Those are the drawn Random rows of the batch's own config, if it has the default contour options,
        sensor noise and no other draws, and starts in contact.
        """
        plain = self._quick_values is not None
        for i in rows.tolist():
            self._quick[i] = plain and self._redraws[i] and self.configs[i] is self.config

    def _row_pool(self, fixed: list[Contour | None]) -> Any:
        """The pool of ``row_contours`` (slot i is row i's; a drawn row holds a placeholder until its reset)."""
        unique: dict[int, Contour] = {}
        travel: dict[int, float] = {}
        for c, config in zip(fixed, self.configs, strict=True):
            if c is not None:
                unique.setdefault(id(c), c)
                travel[id(c)] = max(travel.get(id(c), 0.0), config.max_speed * config.period)
        checked = {key: user_contour(c, self.config.tool_radius, travel[key]) for key, c in unique.items()}
        placeholder = make_contour("straight", None, {})
        rows = [placeholder if c is None else checked[id(c)] for c in fixed]
        self._row_contours = list(rows)
        distinct = {id(c): c for c in rows}  # each contour once, in row order
        pool = self._kernels.ContourPool.of(list(distinct.values()), START_OFFSET_M)
        slot = {key: k for k, key in enumerate(distinct)}
        at = np.array([slot[id(c)] for c in rows], dtype=np.int64)
        arrays = {name: getattr(pool, name)[at] for name in _POOL_ARRAYS}
        return dataclasses.replace(pool, contours=tuple(rows), **arrays)

    def _contours(self, task: str, contour: Any, pool: int | None, pool_seed: int) -> list[Contour]:
        config = self.config
        if contour is not None:
            step = max(c.max_speed for c in self.configs) * config.period
            return [user_contour(contour, config.tool_radius, step)]
        if task != "random":
            return [make_contour(task, None, config.contour_options)]
        if pool is None:  # placeholders until each row's first reset draws its own
            self._row_contours = [make_contour("straight", None, {})] * self.n
            return [self._row_contours[0]] * self.n
        pool_rng = np.random.default_rng(pool_seed)
        return [make_contour("random", pool_rng, config.contour_options) for _ in range(pool)]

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
        if seeds is None and self._quick[index].all() and self._streams.live[index].all():
            self._redraw(index)
            return
        # the generators catch up with their streams (or are reseeded)
        self._streams.end(index, self.rngs, continued=seeds is None, parallel=self._parallel(m))
        episode_draws: list[EpisodeDraw] = []
        contours: list[Drawn] = []
        for r, i in enumerate(index):
            row_seed = None if seeds is None else seeds[r]
            if row_seed is not None or self.rngs[i] is None:
                self.rngs[i] = seeding.np_random(row_seed)[0]
            draw, new = self._draw_episode(i, row_seed)
            episode_draws.append(draw)
            if new is not None:
                contours.append(new)
        if contours:
            self._place_contours(index[self._redraws[index]], contours)
        noisy = np.array([self.configs[i].noisy for i in index], dtype=bool)
        self._row_noisy[index] = noisy
        self._streams.start(index[noisy], self.rngs)  # the noisy rows' streams go on from their generators' draws
        self._start(index, EpisodeDraw(*(np.array(values) for values in zip(*episode_draws, strict=True))))

    def _redraw(self, index: np.ndarray) -> None:
        """The auto-reset of the quick rows ``index`` (:meth:`_set_quick`): what :meth:`reset` does for them.

        Their generators stay in their noise streams (a row's generator object catches up at its next
        :meth:`reset` that is not quick): one kernel call (:func:`quick_reset.restart_rows`) ends the streams,
        draws the contours from them, places them and starts the episodes with the config's fixed draws.
        """
        streams, done, work = self._streams, 0, Work(self.buffers, self._quiet, self._scratch)
        state, state_bytes = self.state, self.state.view(np.uint8)
        while True:
            arrays = tuple(getattr(self.pool, name) for name in _POOL_ARRAYS)
            done, stop = self._quick_reset.restart_rows(
                done, index, streams.words, streams.left, streams.block, _DEFAULT_VALUES, arrays, START_OFFSET_M,
                self._contours_of_envs, state, state_bytes, self.params, work, self.obs, self._quick_values,
            )  # fmt: skip
            if stop == self._draw.ALL_PLACED:
                break
            if stop == self._draw.NO_CONTOUR:
                raise self._draw.no_contour(_DEFAULT_SPEC)
            self._widen(stop)  # a contour wider than the pool's slots
        for slot in self.cid[index].tolist():
            self._row_contours[slot] = None  # in the pool (_pool_table)

    def _pool_table(self, slot: int) -> np.ndarray:
        """The pieces' table of the contour in slot ``slot`` of the pool."""
        return self.pool.pieces[slot, : self.pool.count[slot]].copy()

    def _draw_episode(self, i: int, seed: int | None) -> tuple[EpisodeDraw, Drawn | None]:
        """Row i's episode draws, in the single env's order: the new contour, then :meth:`EnvConfig.draw`."""
        config, rng = self.configs[i], self.rngs[i]
        assert rng is not None  # set by reset
        contour = None
        if self._redraws[i]:
            contour = _random_contour(rng, seed, config.contour_options)
        elif not self.per_row_contours and len(self.pool.contours) > 1:  # random_pool_size
            self.cid[i] = rng.integers(len(self.pool.contours))
        return config.draw(rng), contour

    def _place_contours(self, index: np.ndarray, contours: list[Drawn]) -> None:
        """Put the new contours of rows ``index`` into their slots of the pool (slot ``cid[i]`` is row i's)."""
        for i, contour in zip(index, contours, strict=True):
            slot = self.cid[i]
            self._row_contours[slot] = contour
            table = contour if isinstance(contour, np.ndarray) else self._kernels.ContourArrays.of(contour).pieces
            if len(table) > self.pool.pieces.shape[1]:  # wider than the pool: widen it (zero-padded)
                self._widen(len(table))
            pool = self.pool
            arrays = tuple(getattr(pool, name) for name in _POOL_ARRAYS)
            self._draw.place_drawn(arrays, slot, table, START_OFFSET_M)

    def _widen(self, width: int) -> None:
        """Pad the pool's piece axis to ``width`` pieces (the kernels read a contour's own pieces only)."""
        pool = self.pool
        grown = {}
        for name in ("pieces", "vertices", "ends", "starts"):
            array = getattr(pool, name)
            extra = width + (name in ("vertices", "starts")) - array.shape[1]
            grown[name] = np.pad(array, [(0, 0), (0, extra)] + [(0, 0)] * (array.ndim - 2))
        self._set_pool(dataclasses.replace(pool, **grown))

    def _set_pool(self, pool: Any) -> None:
        """Use ``pool`` (a ``ContourPool``) and refresh the kernels' view of it."""
        self.pool = pool
        self._contours_of_envs = pool.pooled(self.cid)

    def _start(self, index: np.ndarray, draw: EpisodeDraw) -> None:
        """Place rows ``index`` at the start of their episodes (:func:`episode.place`, per row config) and observe."""
        pool, cid = self.pool, self.cid[index]
        start = episode.Start(pool.start_point[cid], pool.start_normal[cid], pool.start_hint[cid], pool.total[cid])
        state, params = np.zeros(len(index), dtype=lay.STATE), self.params[index]
        groups = self._groups(index, _place_key)
        if len(groups) == 1:  # one config for all: place them at once
            episode.place(groups[0][0], state, params, start, draw)
        else:
            for config, at in groups:
                part = episode.Start(*(values[at] for values in start))
                placed, row_params = state[at], params[at]
                episode.place(config, placed, row_params, part, EpisodeDraw(*(values[at] for values in draw)))
                state[at], params[at] = placed, row_params
        self.state[index], self.params[index] = state, params
        approaching = [(config, at) for config, at in self._groups(index, _approach_key) if config.start == "approach"]
        if not approaching:  # the reading at rest and the start in one call
            self._rows(self._step.ROWS_READ_START, index)
            return
        self._rows(self._step.ROWS_READ, index)
        for config, at in approaching:
            episode.approach(config, self.state, index[at], self._approach_period, self._settle)
        self._rows(self._step.ROWS_START, index, noisy=False)

    def _groups(self, index: np.ndarray, key: Callable[[EnvConfig], Hashable]) -> list[tuple[EnvConfig, np.ndarray]]:
        """The rows ``index`` grouped by ``key`` of their configs: (a config of the group, positions in ``index``)."""
        if all(self.configs[i] is self.config for i in index):
            return [(self.config, np.arange(len(index)))]
        groups: dict[Hashable, tuple[EnvConfig, list[int]]] = {}
        for r, i in enumerate(index):
            config = self.configs[i]
            groups.setdefault(key(config), (config, []))[1].append(r)
        return [(config, np.array(at, dtype=np.int64)) for config, at in groups.values()]

    def _approach_period(self, rows: np.ndarray, velocity: np.ndarray) -> None:
        """One approach period (:func:`episode.approach`) of the envs ``rows`` under ``velocity`` (m/s, per env)."""
        self._rows(self._step.ROWS_APPROACH, rows, velocity=velocity)

    def _settle(self, rows: np.ndarray) -> None:
        """The approach's end (:func:`episode.approach`) for the envs ``rows``: the frame from the reading."""
        self._rows(self._step.ROWS_FRAME, rows, noisy=False)

    def _rows(self, what: int, rows: np.ndarray, velocity: np.ndarray | None = None, noisy: bool = True) -> None:
        """:func:`step_kernel.batched_rows` for ``rows``, with their sensor-noise draws (if ``noisy``)."""
        m = len(rows)
        noise = self._noise_draws(rows) if noisy else self._quiet[:m]
        run = self._step.batched_rows if self._parallel(m) else self._step.batched_rows_serial
        run(
            what,
            self._contours_of_envs,
            rows,
            self.state,
            self.params,
            Work(self.buffers, noise, self._scratch),
            self._quiet[:m] if velocity is None else np.ascontiguousarray(velocity),
            self.obs,
        )

    def _noise_draws(self, rows: np.ndarray) -> np.ndarray:
        """(m, 2): the next two draws of every row's noise stream for one sensor reading (zeros if noiseless).

        Each row reads the standard normals of its own generator in blocks of ``NOISE_BLOCK``, as the
        single env does (:class:`edgefollow.envs.noise.NoiseStreams`: the same values, without the blocks).
        """
        m = len(rows)
        noisy = self._row_noisy if rows is self._all else self._row_noisy[rows]
        if noisy.all():
            draws = np.empty((m, 2))
            self._streams.read(rows, draws)
            return draws
        if not noisy.any():
            return self._quiet[:m]
        draws, some = np.zeros((m, 2)), np.empty((int(noisy.sum()), 2))
        self._streams.read(rows[noisy], some)  # a noiseless row draws nothing
        draws[noisy] = some
        return draws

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
        self._streams.keep(rows)
        self._set_pool(self.pool)  # the kernels' view of the new cid

    # ----------------------------------------------------------------- step
    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """Step every environment; returns obs, reward, terminated, truncated, info (before auto-reset)."""
        # one copy of the records, as bytes (NumPy copies records field by field); the arrays are its fields
        results = self.advance(actions).view(np.uint8).copy().view(lay.STEP_RESULT)
        p = StepResult._make(results[name] for name in StepResult._fields)
        rewards = (p.reward_force, p.reward_effort)
        info = episode.info(p.force, p.v_n, p.arc, np.stack((p.x, p.y), -1), p.code, self.draws, *rewards)
        return self.obs.copy(), p.reward_force + p.reward_effort, p.code > 0, p.truncated, info

    def advance(self, actions: np.ndarray) -> np.ndarray:
        """Step every environment and return its period's results only: the :data:`~step_layout.STEP_RESULT` records.

        What :meth:`step` computes, without the copies and the ``info`` dict (the batched evaluation's
        step; :attr:`obs` holds the new observations). The records are overwritten by the next step.
        """
        a = np.asarray(actions, dtype=np.float64)
        if a.size != self.n:
            raise ValueError(f"actions: expected shape ({self.n}, 1), got {np.shape(actions)}")
        a = a.reshape(self.n)
        if not np.isfinite(a).all():
            raise ValueError("actions: expected finite numbers, found NaN or infinity")
        work = Work(self.buffers, self._noise_draws(self._all), self._scratch)
        args = (self._contours_of_envs, self.state, self.params, work, a, self.obs, self._out)
        # the whole period of every env (step_kernel.model_step)
        (self._step.batched_step if self._parallel(self.n) else self._step.batched_step_serial)(*args)
        return self._out

    def _parallel(self, m: int) -> bool:
        """Whether ``m`` rows run in the kernels' parallel loops (then on :attr:`num_threads` threads).

        An auto-reset's few rows (under :data:`SERIAL_BELOW`), or one thread, run the serial loops: no launch.
        """
        if self.num_threads == 1 or m < SERIAL_BELOW:
            return False
        self._numba.set_num_threads(self.num_threads)
        return True

    # ---------------------------------------------------------- observation
    def observe(self, rows: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Observations (N, size) float32 and the current contact points (N, 2); of ``rows`` only if given."""
        sel = slice(None) if rows is None else rows
        return self.obs[sel].copy(), self.state["point"][sel].copy()

    @property
    def draws(self) -> EpisodeDraw:
        """Every env's episode draws (:meth:`EnvConfig.draw`), an array per field (copies)."""
        state, params = self.state, self.params
        return EpisodeDraw(
            state["speed"].copy(),
            state["stiffness"].copy(),
            params["friction"].copy(),
            params["force_noise_std"].copy(),
            params["bias_force"].copy(),
            params["measurement_delay"].copy(),
        )

    @property
    def stiffness(self) -> np.ndarray:
        """Every env's total contact stiffness K_t (N/m) of its episode."""
        return self.state["stiffness"].copy()

    @property
    def contour_length(self) -> np.ndarray:
        """Every env's contour length (m)."""
        return self.pool.total[self.cid].copy()


#: The :class:`~edgefollow.envs.kernels.ContourPool` arrays with a leading contour axis.
_POOL_ARRAYS = ("count", "total", "pieces", "vertices", "ends", "starts", "start_hint", "start_point", "start_normal")


def _fixed_contours(
    n: int, row_contours: Sequence[Contour | str] | None, contour: Any, pool: int | None
) -> list[Contour | None] | None:
    """``row_contours`` checked: per row its fixed contour or None (drawn); None if not given."""
    if row_contours is None:
        return None
    if contour is not None or pool is not None:
        raise ValueError("row_contours: give either row_contours or contour / random_pool_size, not both")
    if isinstance(row_contours, str | Contour) or len(row_contours) != n:
        raise ValueError(f"row_contours: expected a sequence of {n} contours (one per env), got {row_contours!r}")
    out: list[Contour | None] = []
    for r, c in enumerate(row_contours):
        if isinstance(c, str) and c == "random":
            out.append(None)
        elif isinstance(c, Contour):
            out.append(c)
        else:
            raise ValueError(f"row_contours[{r}]: expected a Contour or 'random', got {c!r}")
    return out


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


def _params_of(configs: list[EnvConfig]) -> np.ndarray:
    """The :data:`~edgefollow.envs.step_layout.PARAMS` records of the rows' configs (one per row)."""
    first = configs[0]
    if all(c is first for c in configs):
        return lay.params_of(first, len(configs))
    return np.concatenate([lay.params_of(c) for c in configs])


def _place_key(config: EnvConfig) -> Hashable:
    """What :func:`episode.place` reads of a row's config (rows with equal keys are placed together)."""
    return (config.start, config.approach_distance, config.max_episode_steps, config.max_force, config.min_force)


def _approach_key(config: EnvConfig) -> Hashable:
    """What :func:`episode.approach` reads of a row's config (rows with equal keys approach together)."""
    return (config.start, config.approach_speed, config.approach_force, config.approach_distance)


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


def _random_contour(rng: np.random.Generator, seed: int | None, options: dict[str, Any]) -> Drawn:
    """The Random contour ``rng`` draws (the single env's); a fresh seed's is cached with the generator after it.

    With the default options, its pieces' table (:func:`random_draw.draw_table`), else the checked contour.
    """
    if seed is None:
        return _draw(rng, options)
    key = (seed, repr(sorted(options.items())))
    if key in _CONTOURS:
        _CONTOURS.move_to_end(key)
        contour, after = _CONTOURS[key]
        rng.bit_generator.state = after
        return contour
    contour = _draw(rng, options)
    _CONTOURS[key] = (contour, rng.bit_generator.state)
    while len(_CONTOURS) > CONTOUR_CACHE_SIZE:
        _CONTOURS.popitem(last=False)
    return contour


def _draw(rng: np.random.Generator, options: dict[str, Any]) -> Drawn:
    """``make_contour("random", rng, options)``; with the default options as its table (the same draws)."""
    from edgefollow.envs import random_draw  # (imported with the batched env, as numba)

    if options:  # checked as make_contour checks them (names, reach)
        return make_contour("random", rng, options)
    return random_draw.draw_table(rng, _DEFAULT_SPEC, _DEFAULT_VALUES)


_DEFAULT_SPEC = RandomContourSpec()
_DEFAULT_VALUES = _spec_values(_DEFAULT_SPEC)  # the compiled draw's array of it
