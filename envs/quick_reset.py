"""The batched auto-reset of Random rows in one compiled call: end the noise stream, draw, place, start.

A batched row that draws its Random contour at each reset, on the batch's config without per-episode ranges
and with sensor noise, draws nothing from its generator at a reset but the rest of its noise block and the
contour's doubles; the episode's other draws are the config's fixed values. So such a row's auto-reset
needs no generator object at all: its generator lives in its noise stream (:mod:`edgefollow.envs.noise`),
and :func:`restart_rows` does, in compiled code and in the order of
:meth:`~edgefollow.envs.batched.BatchedEdgeModel.reset`, what the reset does for those rows:

1. every row's stream ends and its contour is drawn and placed in its slot of the pool
   (:func:`edgefollow.envs.random_draw.redraw_rows`);
2. every row is placed at the start of its episode, as :func:`edgefollow.envs.episode.place` places it
   (the same formulas: :func:`~edgefollow.envs.episode.contact_gap`, ``start_origin``, ``traversal_limit``);
3. every row reads its sensor at rest and starts (``ROWS_READ_START`` of
   :func:`edgefollow.envs.step_kernel.row_part`), its noise from its new stream.

The numbers are the general reset's bit for bit (``tests/test_vector_seeding.py`` steps rows through
these resets beside single envs). What it saves is the general reset's Python work per row and per call,
which an auto-reset of a few rows pays after every step (docs/performance.md).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from edgefollow.envs import episode
from edgefollow.envs.episode import END_MARGIN_M
from edgefollow.envs.jit import njit
from edgefollow.envs.kernels import PooledContours
from edgefollow.envs.noise import normal_pairs
from edgefollow.envs.random_draw import ALL_PLACED, redraw_rows
from edgefollow.envs.step_kernel import ROWS_READ_START, row_part
from edgefollow.envs.step_layout import Work

if TYPE_CHECKING:
    from edgefollow.envs.config import EnvConfig, EpisodeDraw

#: The fixed episode values of quick rows, in :func:`fixed_values`' order.
SPEED, STIFFNESS, FRICTION, NOISE_STD, BIAS, DELAY, CEILING, OFFSET, PERIOD, MAX_STEPS = range(10)

_traversal_limit = njit(episode.traversal_limit)
_start_origin = njit(episode.start_origin)


def fixed_values(config: EnvConfig, draw: EpisodeDraw) -> np.ndarray:
    """The episode values :func:`restart_rows` gives every row: ``config``'s fixed ``draw`` and what follows.

    ``config`` an :class:`~edgefollow.envs.config.EnvConfig` that starts in contact, ``draw`` its
    :meth:`~edgefollow.envs.config.EnvConfig.draw` (which draws nothing). The tool's offset from the
    contour is ``tool_radius`` plus the contact gap, as :func:`episode.place` adds them.
    """
    speed, stiffness, friction, noise_std, bias, delay = draw
    offset = config.tool_radius + episode.contact_gap(bias, stiffness)
    limit = config.max_episode_steps or 0
    values = (speed, stiffness, friction, noise_std, bias, delay, config.ceiling_of(bias), offset, config.period, limit)
    return np.array(values, dtype=np.float64)


@njit
def restart_rows(
    first: int,
    rows: np.ndarray,
    words: np.ndarray,
    left: np.ndarray,
    block: int,
    spec: np.ndarray,
    pool: tuple,
    start_at: float,
    contours: PooledContours,
    state: np.ndarray,
    state_bytes: np.ndarray,
    params: np.ndarray,
    work: Work,
    obs: np.ndarray,
    fixed: np.ndarray,
) -> tuple[int, int]:
    """The auto-reset of the quick rows ``rows``, whose contours from ``rows[first]`` on are still to draw.

    ``words``, ``left``, ``block``: the rows' noise streams (:class:`~edgefollow.envs.noise.NoiseStreams`);
    ``spec``: the Random spec's values; ``pool``: the pool's arrays (:func:`random_draw.place_drawn`) and
    ``contours`` the kernels' view of them; ``start_at``: the start's arc length; ``state_bytes``: ``state``
    as bytes (a row's record is zeroed through it); ``work``: the batch's work arrays (``work.noise`` unused);
    ``fixed``: :func:`fixed_values`. Returns what :func:`random_draw.redraw_rows` returns for the rows from
    ``first`` on, the done count counted from ``rows[0]``; the episodes start only once every contour is placed.
    """
    done, stop = redraw_rows(words, left, rows[first:], contours.cid, spec, pool, start_at)
    if stop != ALL_PLACED:
        return first + done, stop
    totals, points, normals, hints = pool[1], pool[7], pool[8], pool[6]
    size = state_bytes.shape[0] // state.shape[0]
    speed, stiffness, limit = fixed[SPEED], fixed[STIFFNESS], int(fixed[MAX_STEPS])
    for r in range(len(rows)):  # episode.place
        i = rows[r]
        slot = contours.cid[i]
        state_bytes[i * size : (i + 1) * size] = 0
        env, p = state[i], params[i]
        for c in range(2):
            origin = _start_origin(points[slot, c], normals[slot, c], fixed[OFFSET])
            env.origin[c], env.tool[c], env.frame[c], env.point[c] = origin, origin, normals[slot, c], points[slot, c]
        env.arc, env.hint, env.speed, env.stiffness = start_at, hints[slot], speed, stiffness
        p.friction, p.force_noise_std, p.measurement_delay = fixed[FRICTION], fixed[NOISE_STD], int(fixed[DELAY])
        p.bias_force, p.force_ceiling = fixed[BIAS], fixed[CEILING]
        p.success_arc = totals[slot] - END_MARGIN_M
        p.max_steps = limit if limit else int(_traversal_limit(totals[slot], speed, fixed[PERIOD]))
    noise = np.empty((len(rows), 2))
    normal_pairs(words, left, block, rows, noise)  # the reading at rest: the first draws of the new streams
    reading, rest = Work(work.buffers, noise, work.scratch), np.zeros((len(rows), 2))
    for r in range(len(rows)):
        row_part(ROWS_READ_START, contours, rows, state, params, reading, rest, obs, r)
    return len(rows), ALL_PLACED
