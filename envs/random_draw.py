"""The Random task's contour draw, compiled: the chain builder, its polyline and its checks in one kernel.

:func:`draw_contour` is :func:`edgefollow.envs.tasks.random_contour`'s draw. The kernel
(:func:`draw_chain`) does what ``ChainBuilder`` driven by the generator did, with the same arithmetic
(``Line.point``, ``Arc.point``, ``Contour.polyline``, ``tasks._polyline_self_intersects`` and
``tasks._leaves``, in their order of operations; no ``fastmath``), on uniform numbers drawn beforehand
in NumPy: every draw of the Python builder was one double of the generator's stream
(``Generator.random()`` is that double u, ``Generator.uniform(low, high)`` is ``low + (high - low) * u``,
and ``random(n)`` draws n of them in the same order). So the wrapper draws a block of doubles, the kernel
uses as many as the builder would have, and the generator is set back and advanced by exactly that many:
it ends where the Python draw left it, bit for bit (``tests/test_random_contour_stream.py``).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator, Sequence
from typing import TYPE_CHECKING, Any, TypeAlias

import numpy as np
from edgefollow.envs.contours import SMOOTH_TURN_RAD, Arc, Contour, Line
from edgefollow.envs.jit import njit
from edgefollow.envs.kernels import (
    LENGTH,
    RADIUS,
    SWEEP,
    THETA0,
    TURN,
    TX,
    TY,
    index,
    py_max,
    py_min,
    self_intersects,
)  # fmt: skip
from edgefollow.envs.noise import HI, INC_HI, INC_LO, LO, next_double, next_raw, skip_row

if TYPE_CHECKING:
    from edgefollow.envs.tasks import RandomContourSpec

#: Doubles drawn for a first try (a default contour uses ~20 per attempt); four times more while short.
BLOCK = 128
#: The kernel's outcomes: a contour, no contour in ``max_attempts`` draws, or the block ran out first.
FOUND, FAILED, SHORT = 0, 1, 2
#: The polyline spacing of the self-intersection and workspace checks (m).
CHECK_SPACING_M = 2e-3

#: :func:`redraw_rows`' outcomes other than a width: every row placed, or no contour in ``max_attempts`` draws.
ALL_PLACED, NO_CONTOUR = -1, -2

#: A batched row's contour: a :class:`Contour`, or a drawn contour's pieces table (built when asked for).
Drawn: TypeAlias = Contour | np.ndarray


def draw_contour(rng: np.random.Generator, spec: RandomContourSpec, values: np.ndarray) -> Contour:
    """The Random contour ``rng`` draws for ``spec`` (``values``: :func:`spec_values` of it)."""
    return contour_of(draw_table(rng, spec, values))


def draw_table(rng: np.random.Generator, spec: RandomContourSpec, values: np.ndarray) -> np.ndarray:
    """:func:`draw_contour` as its pieces' table (:class:`~edgefollow.envs.kernels.ContourArrays` layout)."""
    bits = rng.bit_generator
    saved, size = bits.state, BLOCK
    status, used, table = draw_chain(rng.random(size), values)
    while status == SHORT:
        bits.state, size = saved, 4 * size
        status, used, table = draw_chain(rng.random(size), values)
    bits.state = saved
    rng.random(used)  # the doubles the draw used: the stream goes on where the builder's draws ended
    if status == FAILED:
        raise no_contour(spec)
    return table


def no_contour(spec: RandomContourSpec) -> RuntimeError:
    """The error of a Random draw that found no contour in ``spec.max_attempts`` attempts."""
    return RuntimeError(
        f"random_contour: no contour inside the workspace without self-intersection in {spec.max_attempts} draws"
    )


def contour_of(table: np.ndarray) -> Contour:
    """The :class:`Contour` of a drawn pieces' table."""
    return Contour([_piece(row) for row in table.tolist()], "random")


def _piece(row: list[float]) -> Line | Arc:
    if row[0]:
        return Arc((row[1], row[2]), row[RADIUS], row[THETA0], int(row[TURN]), row[LENGTH])
    return Line((row[1], row[2]), (row[TX], row[TY]), row[LENGTH])


def spec_values(spec: RandomContourSpec, cdf: np.ndarray) -> np.ndarray:
    """``spec`` as the kernel's array (``cdf``: the piece kinds' cumulative weights, ``tasks._choice_cdf``)."""
    workspace: Any = spec.workspace
    return np.array(
        [
            spec.lead_in, spec.exit_length, spec.total_length, *spec.straight_range, *spec.radius_range,
            *spec.arc_sweep_range, *spec.corner_range, *cdf, spec.max_attempts,
            0.0 if workspace is None else 1.0, *(workspace or (0.0, 0.0, 0.0, 0.0)),
        ],
        dtype=np.float64,
    )  # fmt: skip


@njit
def draw_chain(u: np.ndarray, spec: np.ndarray) -> tuple[int, int, np.ndarray]:
    """Draw contours from the doubles ``u`` until one passes the checks: (outcome, doubles used, its pieces).

    The pieces are the rows of the kernels' table (:class:`edgefollow.envs.kernels.ContourArrays`).
    """
    used = 0
    for _ in range(int(spec[14])):
        table, used = _chain(u, used, spec)
        if used < 0:
            return SHORT, 0, table
        points = _polyline(table)
        if not (_leaves(points, spec) or self_intersects(points, _close(points))):  # the cheap check first
            return FOUND, used, table
    return FAILED, used, np.zeros((0, 10))


@njit
def _chain(u: np.ndarray, at: int, spec: np.ndarray) -> tuple[np.ndarray, int]:
    """One attempt of ``tasks._draw_random`` from ``u[at:]``: its pieces and the next unused double (-1: short)."""
    table = np.zeros((16, 10))
    n, x, y, heading = _line(table, 0, 0.0, 0.0, 0.0, spec[0])
    length = spec[0]
    while length < spec[2] - spec[1]:
        if at + 4 > u.shape[0]:  # an iteration draws at most 4 doubles
            return table, -1
        if n + 1 >= table.shape[0]:
            table = np.concatenate((table, np.zeros_like(table)))
        kind = 0
        while kind < 3 and spec[11 + kind] <= u[at]:  # cdf.searchsorted(u[at], side="right")
            kind += 1
        sign = 1.0 if u[at + 1] < 0.5 else -1.0
        if kind == 1:
            radius, sweep = _uniform(spec, 5, u[at + 2]), sign * _uniform(spec, 7, u[at + 3])
            n, x, y, heading = _arc(table, n, x, y, heading, radius, sweep)
            at += 4
        else:
            if kind == 2:
                heading += sign * _uniform(spec, 9, u[at + 2])  # ChainBuilder.corner
                at += 1
            n, x, y, heading = _line(table, n, x, y, heading, _uniform(spec, 3, u[at + 2]))
            at += 3
        length += table[n - 1, LENGTH]
    if n + 1 >= table.shape[0]:
        table = np.concatenate((table, np.zeros_like(table)))
    n, x, y, heading = _line(table, n, x, y, heading, spec[1])
    return table[:n].copy(), at


@njit
def _uniform(spec: np.ndarray, low: int, u: float) -> float:
    """``Generator.uniform(spec[low], spec[low + 1])`` of the double ``u``: ``low + (high - low) * u``."""
    return spec[low] + (spec[low + 1] - spec[low]) * u


@njit
def _line(table: np.ndarray, n: int, x: float, y: float, heading: float, length: float) -> tuple:
    """``ChainBuilder.line``: row n, and the chain's next piece index, end point and heading."""
    tx, ty = math.cos(heading), math.sin(heading)
    table[n, 1], table[n, 2], table[n, TX], table[n, TY], table[n, LENGTH] = x, y, tx, ty, length
    return n + 1, x + length * tx, y + length * ty, heading


@njit
def _arc(table: np.ndarray, n: int, x: float, y: float, heading: float, radius: float, sweep: float) -> tuple:
    """``ChainBuilder.arc``: row n, and the chain's next piece index, end point and heading."""
    turn = 1 if sweep > 0 else -1
    cx = x - turn * radius * math.sin(heading)
    cy = y + turn * radius * math.cos(heading)
    theta0 = math.atan2(y - cy, x - cx)
    length = radius * abs(sweep)
    table[n, 0], table[n, 1], table[n, 2], table[n, RADIUS], table[n, THETA0] = 1.0, cx, cy, radius, theta0
    table[n, TURN], table[n, LENGTH], table[n, SWEEP] = turn, length, length / radius
    th = theta0 + turn * length / radius  # Arc.point(length)
    return n + 1, cx + radius * math.cos(th), cy + radius * math.sin(th), heading + sweep


@njit
def _polyline(table: np.ndarray) -> np.ndarray:
    """``Contour.polyline(CHECK_SPACING_M)`` of the pieces ``table``."""
    count = 1
    for i in range(table.shape[0]):
        count += max(int(math.ceil(table[i, LENGTH] / CHECK_SPACING_M)), 1) if table[i, 0] else 1
    points, m = np.empty((count, 2)), 0
    for i in range(table.shape[0]):
        x, y, length = table[i, 1], table[i, 2], table[i, LENGTH]
        if not table[i, 0]:
            points[m, 0], points[m, 1] = x + 0.0 * table[i, TX], y + 0.0 * table[i, TY]  # Line.point(0.0)
            m += 1
            continue
        r, th0, turn = table[i, RADIUS], table[i, THETA0], int(table[i, TURN])
        n = max(int(math.ceil(length / CHECK_SPACING_M)), 1)
        for k in range(n):
            th = th0 + turn * (length * k / n) / r
            points[m, 0], points[m, 1] = x + r * math.cos(th), y + r * math.sin(th)
            m += 1
    last = table.shape[0] - 1  # the exit line's end
    points[m, 0] = table[last, 1] + table[last, LENGTH] * table[last, TX]
    points[m, 1] = table[last, 2] + table[last, LENGTH] * table[last, TY]
    return points


@njit
def _close(points: np.ndarray) -> bool:
    """``tasks._close`` of the first and last points (``np.allclose``'s default tolerances)."""
    last = points.shape[0] - 1
    for c in range(2):
        u, v = points[0, c], points[last, c]
        if not abs(u - v) <= 1e-8 + 1e-5 * abs(v):
            return False
    return points.shape[0] > 1


@njit
def _leaves(points: np.ndarray, spec: np.ndarray) -> bool:
    """``tasks._leaves``: whether the polyline leaves the workspace annulus (never if the spec has none)."""
    if spec[15] == 0.0:
        return False
    lo, hi = math.inf, -math.inf
    for m in range(points.shape[0]):
        r = np.hypot(points[m, 0] - spec[16], points[m, 1] - spec[17])
        lo, hi = min(lo, r), max(hi, r)
    return lo < spec[18] or hi > spec[19]


# ------------------------------------------------------------ the pool's rows of a drawn contour
@njit
def pool_rows(table: np.ndarray, start: float) -> tuple:
    """What ``ContourPool.of([contour_of(table)], start)`` holds of the contour, computed from its table.

    ``(vertices, ends, starts, hint, point, normal)``: the :class:`~edgefollow.envs.kernels.ContourArrays`
    rows and the piece, point and outward normal at arc length ``start``, with the arithmetic of
    :class:`Contour` (``vertex``, ``vertex_turns``, ``ends``, ``index``, ``point``, ``normal``).
    """
    n = table.shape[0]
    starts, ends, vertices = np.zeros(n + 1), np.empty((n, 8)), np.empty((n + 1, 3))
    for i in range(n):
        starts[i + 1] = starts[i] + table[i, LENGTH]  # np.cumsum's order
        ends[i, 0], ends[i, 1] = _point(table, i, 0.0)
        ends[i, 2], ends[i, 3] = _tangent(table, i, 0.0)
        ends[i, 4], ends[i, 5] = _point(table, i, table[i, LENGTH])
        ends[i, 6], ends[i, 7] = _tangent(table, i, table[i, LENGTH])
        vertices[i, 0], vertices[i, 1] = ends[i, 0], ends[i, 1]
    vertices[n, 0], vertices[n, 1] = ends[n - 1, 4], ends[n - 1, 5]
    vertices[0, 2], vertices[n, 2] = 0.0, 0.0  # free ends: convex (+pi)
    for j in range(1, n):
        ax, ay, bx, by = ends[j - 1, 6], ends[j - 1, 7], ends[j, 2], ends[j, 3]
        turn = math.atan2(ax * by - ay * bx, ax * bx + ay * by)
        vertices[j, 2] = 1.0 if turn < -SMOOTH_TURN_RAD else 0.0
    hint = index(starts, start)
    u, length = start - starts[hint], table[hint, LENGTH]
    if 0.0 <= u <= length:
        px, py = _point(table, hint, u)
    else:
        end_u = 0.0 if u < 0.0 else length
        (ex, ey), (tx, ty) = _point(table, hint, end_u), _tangent(table, hint, end_u)
        px, py = ex + (u - end_u) * tx, ey + (u - end_u) * ty
    tx, ty = _tangent(table, hint, py_min(py_max(start - starts[hint], 0.0), length))
    return vertices, ends, starts, hint, np.array([px, py]), np.array([ty, -tx])


@njit
def _point(table: np.ndarray, i: int, u: float) -> tuple[float, float]:
    """``Line.point`` / ``Arc.point`` of piece i at ``u``."""
    if table[i, 0]:
        r = table[i, RADIUS]
        th = table[i, THETA0] + int(table[i, TURN]) * u / r
        return table[i, 1] + r * math.cos(th), table[i, 2] + r * math.sin(th)
    return table[i, 1] + u * table[i, TX], table[i, 2] + u * table[i, TY]


@njit
def _tangent(table: np.ndarray, i: int, u: float) -> tuple[float, float]:
    """``Line.tangent_at`` / ``Arc.tangent_at`` of piece i at ``u``."""
    if table[i, 0]:
        turn = int(table[i, TURN])
        th = table[i, THETA0] + turn * u / table[i, RADIUS]
        return -turn * math.sin(th), turn * math.cos(th)
    return table[i, TX], table[i, TY]


@njit
def place_drawn(pool: tuple, slot: int, table: np.ndarray, start: float) -> None:
    """Write a drawn contour (its pieces ``table``) into slot ``slot`` of a pool's arrays, zero-padded.

    ``pool``: the :class:`~edgefollow.envs.kernels.ContourPool` arrays ``(count, total, pieces, vertices,
    ends, starts, start_hint, start_point, start_normal)``, the slot at least ``len(table)`` pieces wide;
    the rows are :func:`pool_rows`, as ``ContourPool.of`` would hold them.
    """
    count, total, pieces, vertices, ends, starts, hints, points, normals = pool
    vertex_rows, end_rows, start_rows, hint, point, normal = pool_rows(table, start)
    n = table.shape[0]
    pieces[slot], vertices[slot], ends[slot], starts[slot] = 0.0, 0.0, 0.0, 0.0
    pieces[slot, :n], vertices[slot, : n + 1], ends[slot, :n], starts[slot, : n + 1] = (
        table,
        vertex_rows,
        end_rows,
        start_rows,
    )
    count[slot], total[slot], hints[slot] = n, start_rows[n], hint
    points[slot], normals[slot] = point, normal


@njit
def redraw_rows(
    words: np.ndarray, left: np.ndarray, rows: np.ndarray, cid: np.ndarray, spec: np.ndarray, pool: tuple, start: float
) -> tuple[int, int]:
    """The auto-reset of drawn rows whose generators live in their noise streams, in one call.

    For each row i of ``rows``, in order: its noise stream's end (the rest of its block skipped,
    :func:`~edgefollow.envs.noise.skip_row`), the Random contour its generator draws next (as
    :func:`draw_table`, on the doubles of the PCG64 state ``words[i]``), written into its slot ``cid[i]`` of the
    pool's arrays (:func:`place_drawn`), and its next stream's start (``left[i] = 0``). Returns (rows done, what
    stopped the next one): :data:`ALL_PLACED`; :data:`NO_CONTOUR`; or a width, when the next row's contour has
    more pieces than the pool's slots: its state is then where its contour's draw starts (its block already
    skipped), so widen the pool and call again from that row.
    """
    width = pool[2].shape[1]
    for r in range(len(rows)):
        i = rows[r]
        w = words[i]
        skip_row(w, left[i])
        left[i] = 0
        status, used, table = _draw_state(w[HI], w[LO], w[INC_HI], w[INC_LO], spec)
        if status == FAILED:
            return r, NO_CONTOUR
        if table.shape[0] > width:
            return r, table.shape[0]
        hi, lo = w[HI], w[LO]
        for _ in range(used):  # the doubles the draw used
            hi, lo, _raw = next_raw(hi, lo, w[INC_HI], w[INC_LO])
        w[HI], w[LO] = hi, lo
        place_drawn(pool, cid[i], table, start)
    return len(rows), ALL_PLACED


@njit
def _draw_state(hi: Any, lo: Any, inc_hi: Any, inc_lo: Any, spec: np.ndarray) -> tuple[int, int, np.ndarray]:
    """:func:`draw_chain` on the doubles of the PCG64 state (hi, lo), a block at first, four times more while short."""
    size = BLOCK
    while True:
        u, h, l_ = np.empty(size), hi, lo
        for k in range(size):
            h, l_, u[k] = next_double(h, l_, inc_hi, inc_lo)
        status, used, table = draw_chain(u, spec)
        if status != SHORT:
            return status, used, table
        size *= 4


class DrawnContours(Sequence[Contour]):
    """The pool's contours where drawn rows hold their pieces' tables: each is built at its first access.

    ``entries[k]``: a :class:`Contour`, a pieces' table, or None: the table is then ``table(k)``, the pool's
    slot k (a row reset by :func:`redraw_rows` has its contour in the pool only).
    """

    def __init__(self, entries: list[Drawn | None], table: Callable[[int], np.ndarray]) -> None:
        self._entries, self._table = entries, table

    def __len__(self) -> int:
        return len(self._entries)

    def __getitem__(self, k: Any) -> Any:
        if isinstance(k, slice):
            return tuple(self[j] for j in range(*k.indices(len(self))))
        entry = self._entries[k]
        if entry is None:
            entry = self._table(k)
        if isinstance(entry, np.ndarray):
            entry = self._entries[k] = contour_of(entry)
        return entry

    def __iter__(self) -> Iterator[Contour]:
        return (self[j] for j in range(len(self)))
