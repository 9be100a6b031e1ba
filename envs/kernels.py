"""The compiled contact law and preview window (numba), the one copy every backend calls (docs/design.md §5).

The kernels work on a contour stored as plain arrays (:class:`ContourArrays`):

- ``pieces`` (n, 10) float64, one row per piece: ``[is_arc, x, y, tx, ty, radius, theta0, turn, length,
  sweep]``; a line starts at (x, y) with unit tangent (tx, ty), an arc has its centre at (x, y), radius
  (m), start angle theta0 (rad), turn +1 / -1 and sweep = length / radius (rad); the unused columns are 0.
- ``vertices`` (n + 1, 3): ``[px, py, concave]`` (concave 1.0 / 0.0, :meth:`Contour.is_concave`).
- ``ends`` (n, 8): the start and end point and tangent of each piece, ``[sx, sy, stx, sty, ex, ey, etx, ety]``.
- ``starts`` (n + 1,): the arc length (m) at which each piece starts, then the contour length.

Exactness. The kernels reproduce the Python formulation of :mod:`edgefollow.envs.contact` and
:mod:`edgefollow.envs.contours` bit for bit (``tests/test_kernels.py`` compares with ``==``; the trace
hashes of ``tests/test_kernel_hashes.py`` were recorded before the kernels existed). That needs two
functions that are *not* the C library's: Python's ``math.hypot`` is CPython's own ``vector_norm``
(near correctly rounded, since 3.10), not libm's ``hypot``, so :func:`py_hypot` carries CPython 3.11's
algorithm; and Python's ``x ** 2`` calls libm's ``pow``, which is not always ``x * x`` (about 1 in 1,200
random values differ in the last bit on glibc), so :func:`py_square` calls ``pow`` with an exponent the
compiler cannot see is 2 (a constant 2.0 would be turned into a multiplication). Sums keep the order of
the Python code; no ``fastmath`` (no reassociation, no fused multiply-add). Cheap pre-tests skip work the
exact test would reject (an arc far outside the contact band, a vertex farther than the tool radius), with
a relative margin of 1e-9 far above rounding, so they never change a result.

The loop around the law (G(z), sensor, frame, preview, observation, reward) is :mod:`edgefollow.envs.step_kernel`.

Compilation. Every kernel is ``@numba.njit(cache=True)``: compiled on its first call and cached on disk
(``NUMBA_CACHE_DIR`` or ``__pycache__`` beside this file); see :func:`edgefollow.envs.jit.njit`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np
from edgefollow.envs.contact import FRICTION_REGULARIZATION_M_S, MAX_PENETRATION_M
from edgefollow.envs.contours import SEARCH_WINDOW, TWO_PI, Arc, Contour
from edgefollow.envs.jit import njit
from edgefollow.envs.tasks import COLLINEAR_TOL_SQUARED
from llvmlite import ir
from numba import types
from numba.extending import intrinsic

#: Column indices of the ``pieces`` table.
IS_ARC, PX, PY, TX, TY, RADIUS, THETA0, TURN, LENGTH, SWEEP = range(10)
#: The most features one contact query can return: SEARCH_WINDOW * 2 + 1 faces and one more vertex.
MAX_FEATURES = 4 * SEARCH_WINDOW + 3
#: Rows of a contact query's scratch array (:func:`scratch`): its features.
SCRATCH_ROWS = MAX_FEATURES
#: Relative widening of the squared-distance vertex pre-test (rounding-safe against hypot's < radius).
VERTEX_GUARD = 1.0 + 1e-9
#: Veltkamp's splitting constant 2**27 + 1 (CPython's vector_norm).
_T27 = 134217729.0
_DBL_MIN = 2.2250738585072014e-308


class ContourArrays(NamedTuple):
    """A :class:`Contour` as the kernels' read-only arrays (layouts in the module docstring)."""

    pieces: np.ndarray
    vertices: np.ndarray
    ends: np.ndarray
    starts: np.ndarray

    @classmethod
    def of(cls, contour: Contour) -> ContourArrays:
        """The arrays of ``contour`` (cached on it: a contour is immutable)."""
        cached = contour.__dict__.get("_kernel_arrays")
        if cached is None:
            cached = contour.__dict__["_kernel_arrays"] = cls._build(contour)
        return cached

    @classmethod
    def _build(cls, contour: Contour) -> ContourArrays:
        n = len(contour.pieces)
        rows: list[tuple[float, ...]] = []  # per piece: IS_ARC, PX, PY, TX, TY, RADIUS, THETA0, TURN, LENGTH, SWEEP
        for i, p in enumerate(contour.pieces):
            if isinstance(p, Arc):
                _, cx, cy, radius, theta0, turn, length, sweep, _ = contour.records[i]
                rows.append((1.0, cx, cy, 0.0, 0.0, radius, theta0, turn, length, sweep))
            else:
                rows.append((0.0, *p.start, *p.tangent, 0.0, 0.0, 0.0, p.length, 0.0))
        pieces = np.array(rows, dtype=np.float64).reshape(n, 10)
        vertices = np.array([(*contour.vertices[j], float(contour.concave[j])) for j in range(n + 1)])
        ends = np.array([[*s, *st, *e, *et] for (s, st), (e, et) in contour.ends], dtype=np.float64).reshape(n, 8)
        starts = np.array(contour._starts, dtype=np.float64)
        return cls(pieces, vertices, ends, starts)


def scratch() -> np.ndarray:
    """The work array a contact query writes its features to (SCRATCH_ROWS, 3)."""
    return np.empty((SCRATCH_ROWS, 3))


# ----------------------------------------------------------------- Python's arithmetic
@intrinsic
def _bits(typingctx: Any, value: Any) -> Any:
    """The IEEE 754 bits of a float64 as an int64 (an LLVM bitcast)."""

    def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
        return builder.bitcast(args[0], ir.IntType(64))

    return types.int64(types.float64), codegen


@intrinsic
def _float(typingctx: Any, value: Any) -> Any:
    """The float64 of the given IEEE 754 bits (an int64; an LLVM bitcast)."""

    def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
        return builder.bitcast(args[0], ir.DoubleType())

    return types.float64(types.int64), codegen


@njit
def py_hypot(x: float, y: float) -> float:
    """Python 3.11's ``math.hypot(x, y)``: CPython's ``vector_norm`` (Modules/mathmodule.c), step by step."""
    ax, ay = abs(x), abs(y)
    big = ay if ay > ax else ax
    if math.isinf(ax) or math.isinf(ay):
        return math.inf
    if math.isnan(ax) or math.isnan(ay):
        return math.nan
    if big == 0.0:
        return big
    biased = (_bits(big) >> 52) & 0x7FF  # type: ignore[call-arg]  # the exponent from the bits (frexp is a call)
    if biased != 0 and biased < 2045:  # big = m 2**max_e, 0.5 <= m < 1, and 2**-max_e is a normal float
        max_e = biased - 1022
        scale = _float(np.int64(1023 - max_e) << 52)  # 2**-max_e
    else:  # subnormal or near-overflow: frexp and ldexp, as CPython does
        max_e = math.frexp(big)[1]
        if max_e < -1023:  # CPython rescales by DBL_MIN first
            return _DBL_MIN * py_hypot(ax / _DBL_MIN, ay / _DBL_MIN)
        scale = math.ldexp(1.0, -max_e)
    csum, frac1, frac2, frac3 = 1.0, 0.0, 0.0, 0.0
    for v in (ax, ay):
        v = v * scale
        t = v * _T27
        hi = t - (t - v)
        lo = v - hi
        sq = hi * hi
        old = csum
        csum += sq
        frac1 += (old - csum) + sq
        sq = 2.0 * hi * lo
        old = csum
        csum += sq
        frac2 += (old - csum) + sq
        frac3 += lo * lo
    h = math.sqrt(csum - 1.0 + (frac1 + frac2 + frac3))
    t = h * _T27
    hi = t - (t - h)
    lo = h - hi
    v = -hi * hi
    old = csum
    csum += v
    frac1 += (old - csum) + v
    v = -2.0 * hi * lo
    old = csum
    csum += v
    frac2 += (old - csum) + v
    v = -lo * lo
    old = csum
    csum += v
    frac3 += (old - csum) + v
    v = csum - 1.0 + (frac1 + frac2 + frac3)
    return (h + v / (2.0 * h)) / scale


@njit
def py_square(v: float) -> float:
    """Python's ``v ** 2``: libm's ``pow(v, 2.0)``, the exponent hidden from constant folding.

    ``2.0 + 0.0 * v`` is 2.0 for every finite v; without fastmath the compiler may not drop ``0.0 * v``
    (it is NaN or -0.0 for some v), so it cannot rewrite the call as ``v * v``.
    """
    return math.pow(v, 2.0 + 0.0 * v)


@njit
def py_max(a: float, b: float) -> float:
    """Python's ``max(a, b)`` for floats: ``a`` unless ``b > a`` (signed zeros as Python keeps them)."""
    return b if b > a else a


@njit
def py_min(a: float, b: float) -> float:
    """Python's ``min(a, b)`` for floats: ``a`` unless ``b < a``."""
    return b if b < a else a


# ------------------------------------------------------------------------ geometry
@njit
def foot(pieces: np.ndarray, i: int, x: float, y: float) -> tuple[float, float]:
    """``Line/Arc.foot``: the unclamped arc coordinate u (m) of (x, y) on piece i and its signed distance (m)."""
    if pieces[i, IS_ARC] != 0.0:
        dx, dy = x - pieces[i, PX], y - pieces[i, PY]
        turn, radius, sweep = pieces[i, TURN], pieces[i, RADIUS], pieces[i, SWEEP]
        rel = (turn * (math.atan2(dy, dx) - pieces[i, THETA0])) % TWO_PI
        if rel > sweep:  # outside the arc: the nearer side, negative or beyond the length
            rel = rel - TWO_PI if (TWO_PI - rel) < (rel - sweep) else rel
        return rel * radius, turn * (py_hypot(dx, dy) - radius)
    dx, dy = x - pieces[i, PX], y - pieces[i, PY]
    tx, ty = pieces[i, TX], pieces[i, TY]
    return dx * tx + dy * ty, dx * ty - dy * tx


@njit
def foot_u(pieces: np.ndarray, i: int, x: float, y: float) -> float:
    """The first value of :func:`foot` alone (the same arithmetic)."""
    if pieces[i, IS_ARC] != 0.0:
        turn, sweep = pieces[i, TURN], pieces[i, SWEEP]
        rel = (turn * (math.atan2(y - pieces[i, PY], x - pieces[i, PX]) - pieces[i, THETA0])) % TWO_PI
        if rel > sweep:
            rel = rel - TWO_PI if (TWO_PI - rel) < (rel - sweep) else rel
        return rel * pieces[i, RADIUS]
    return (x - pieces[i, PX]) * pieces[i, TX] + (y - pieces[i, PY]) * pieces[i, TY]


@njit
def signed_distance(pieces: np.ndarray, i: int, x: float, y: float) -> float:
    """The second value of :func:`foot` alone (the same arithmetic)."""
    dx, dy = x - pieces[i, PX], y - pieces[i, PY]
    if pieces[i, IS_ARC] != 0.0:
        return pieces[i, TURN] * (py_hypot(dx, dy) - pieces[i, RADIUS])
    return dx * pieces[i, TY] - dy * pieces[i, TX]


@njit
def outside_band(pieces: np.ndarray, i: int, x: float, y: float, inner: float, outer: float) -> bool:
    """Whether (x, y) is certainly outside ``inner < signed_distance < outer`` of arc i (no hypot needed).

    The signed distance is turn (|c - x| - R); the test compares |c - x|^2 with the band's squared radii,
    widened by :data:`VERTEX_GUARD` (far above the rounding of either side), so it never rejects a point
    the exact test accepts.
    """
    dx, dy = x - pieces[i, PX], y - pieces[i, PY]
    radius, turn = pieces[i, RADIUS], pieces[i, TURN]
    near, far = (radius + inner, radius + outer) if turn > 0.0 else (radius - outer, radius - inner)
    d2 = dx * dx + dy * dy
    if d2 > far * far * VERTEX_GUARD and far >= 0.0:
        return True
    return near > 0.0 and d2 * VERTEX_GUARD < near * near


@njit
def tangent_at(pieces: np.ndarray, i: int, u: float) -> tuple[float, float]:
    """``Line/Arc.tangent_at``: the unit travel tangent of piece i at arc coordinate u (m)."""
    if pieces[i, IS_ARC] != 0.0:
        turn = pieces[i, TURN]
        th = pieces[i, THETA0] + turn * u / pieces[i, RADIUS]
        return -turn * math.sin(th), turn * math.cos(th)
    return pieces[i, TX], pieces[i, TY]


@njit
def index(starts: np.ndarray, s: float) -> int:
    """``Contour.index``: the piece that contains arc length s (m), clamped to the contour."""
    lo, hi = 0, len(starts) - 2
    while lo < hi:
        mid = (lo + hi + 1) // 2
        if starts[mid] <= s:
            lo = mid
        else:
            hi = mid - 1
    return lo


@njit
def edge_normal_at(pieces: np.ndarray, starts: np.ndarray, s: float) -> tuple[float, float]:
    """``Contour.normal``: the unit outward edge normal at arc length s (m)."""
    i = index(starts, s)
    tx, ty = tangent_at(pieces, i, py_min(py_max(s - starts[i], 0.0), pieces[i, LENGTH]))
    return ty, -tx


@njit
def closest_point(pieces: np.ndarray, starts: np.ndarray, x: float, y: float, hint: int) -> tuple:
    """``Contour.closest_point`` for a valid ``hint``: ``(s, piece, px, py)`` of the closest edge point."""
    n = pieces.shape[0]
    best_d, best_s, best_i, best_x, best_y = math.inf, 0.0, hint, x, y
    for i in range(max(hint - SEARCH_WINDOW, 0), min(hint + SEARCH_WINDOW + 1, n)):
        length = pieces[i, LENGTH]
        if pieces[i, IS_ARC] != 0.0:  # Arc.foot, then Arc.point at the clamped coordinate
            cx, cy, radius, turn = pieces[i, PX], pieces[i, PY], pieces[i, RADIUS], pieces[i, TURN]
            theta0, sweep = pieces[i, THETA0], pieces[i, SWEEP]
            rel = (turn * (math.atan2(y - cy, x - cx) - theta0)) % TWO_PI
            if rel > sweep:
                rel = rel - TWO_PI if (TWO_PI - rel) < (rel - sweep) else rel
            u = py_min(py_max(rel * radius, 0.0), length)
            th = theta0 + turn * u / radius
            px, py = cx + radius * math.cos(th), cy + radius * math.sin(th)
        else:
            ax, ay, tx, ty = pieces[i, PX], pieces[i, PY], pieces[i, TX], pieces[i, TY]
            u = py_min(py_max((x - ax) * tx + (y - ay) * ty, 0.0), length)
            px, py = ax + u * tx, ay + u * ty
        d = py_square(x - px) + py_square(y - py)
        if d < best_d:
            best_d, best_s, best_i, best_x, best_y = d, starts[i] + u, i, px, py
    return best_s, best_i, best_x, best_y


@njit
def distance(pieces: np.ndarray, ends: np.ndarray, x: float, y: float, hint: int) -> float:
    """``Contour.distance`` (its first value): the distance (m) from (x, y) to the edge, ends extended straight."""
    n = pieces.shape[0]
    best = math.inf
    for i in range(max(hint - SEARCH_WINDOW, 0), min(hint + SEARCH_WINDOW + 1, n)):
        u, dist = foot(pieces, i, x, y)
        length = pieces[i, LENGTH]
        if 0.0 <= u <= length:
            d = abs(dist)
        else:
            e = 0 if u < 0.0 else 4
            ex, ey, tx, ty = ends[i, e], ends[i, e + 1], ends[i, e + 2], ends[i, e + 3]
            if (i == 0 and u < 0.0) or (i == n - 1 and u > length):
                d = abs((x - ex) * ty - (y - ey) * tx)
            else:
                d = py_hypot(x - ex, y - ey)
        if d < best:
            best = d
    return best


# --------------------------------------------------------------------- contact law
@njit
def contact_features(
    pieces: np.ndarray, vertices: np.ndarray, x: float, y: float, hint: int, radius: float, out: np.ndarray
) -> int:
    """``ContactLaw.contacts``: the penetrating features of a tool of ``radius`` (m) centred at (x, y).

    Writes ``(delta, nx, ny)`` (penetration m, unit outward normal) to the first rows of ``out``
    (a :func:`scratch` array), faces in window order then vertices, and returns their number. The Voronoi
    vertex rule: a concave vertex counts unless both faces touch inside; a convex or smooth one only beyond
    the end of the face before it and before the start of the face after it.
    """
    n = pieces.shape[0]
    lo, hi = max(hint - SEARCH_WINDOW, 0), min(hint + SEARCH_WINDOW + 1, n)
    count, inner = 0, radius - MAX_PENETRATION_M
    for i in range(lo, hi):  # the faces: the signed distance first (on arcs the angle only within the band)
        if pieces[i, IS_ARC] != 0.0 and outside_band(pieces, i, x, y, inner, radius):
            continue  # certainly outside inner < dist < radius: the exact test below would reject it too
        dist = signed_distance(pieces, i, x, y)
        if inner < dist < radius:
            u = foot_u(pieces, i, x, y)
            if 0.0 < u < pieces[i, LENGTH]:
                tx, ty = tangent_at(pieces, i, u)
                out[count, 0], out[count, 1], out[count, 2] = radius - dist, ty, -tx
                count += 1
    near = radius * radius * VERTEX_GUARD  # wider than hypot(...) < radius: never misses a vertex
    for j in range(lo, hi + 1):
        dx, dy = x - vertices[j, 0], y - vertices[j, 1]
        if dx * dx + dy * dy < near:
            return _with_vertices(pieces, vertices, x, y, (lo, hi), radius, out, count)
    return count


@njit
def _foot_flags(pieces: np.ndarray, i: int, x: float, y: float) -> tuple[bool, bool, bool]:
    """Where the foot of (x, y) lies on piece i: (interior 0 < u < length, past u >= length, short u <= 0)."""
    u, length = foot_u(pieces, i, x, y), pieces[i, LENGTH]
    return 0.0 < u < length, u >= length, u <= 0.0


@njit
def _with_vertices(
    pieces: np.ndarray,
    vertices: np.ndarray,
    x: float,
    y: float,
    window: tuple[int, int],
    radius: float,
    out: np.ndarray,
    count: int,
) -> int:
    """The vertex features of :func:`contact_features` after its ``count`` face features (the Voronoi rule).

    The rule needs the feet of the two faces at a vertex (interior, past its end, short of its start); they
    are computed for the vertices the tool touches only, a missing face (before the first vertex, after the
    last) counting as neither interior nor touching. ``window``: the pieces searched, ``(lo, hi)``.
    """
    lo, hi = window
    n = pieces.shape[0]
    near = radius * radius * VERTEX_GUARD
    for j in range(lo, hi + 1):
        px, py = vertices[j, 0], vertices[j, 1]
        if (x - px) * (x - px) + (y - py) * (y - py) >= near:
            continue  # certainly d >= radius (the pre-test of contact_features)
        d = py_hypot(x - px, y - py)
        if not 0.0 < d < radius:
            continue
        inside_b, past_b, _ = _foot_flags(pieces, j - 1, x, y) if j >= 1 else (False, True, True)  # face before j
        inside_a, _, short_a = _foot_flags(pieces, j, x, y) if j < n else (False, True, True)  # face after j
        counts = not (inside_b and inside_a) if vertices[j, 2] != 0.0 else past_b and short_a
        if counts:
            out[count, 0], out[count, 1], out[count, 2] = radius - d, (x - px) / d, (y - py) / d
            count += 1
    return count


@njit
def feature_force(
    features: np.ndarray, count: int, vx: float, vy: float, stiffness: float, friction: float
) -> tuple[float, float, float]:
    """``ContactLaw.force`` of the given features: ``(fx, fy, delta_max)`` (N, N, m), summed in their order.

    Per feature ``F = K_t delta n - mu K_t delta tanh(v . t / v_eps) t`` with t = rot90(n) (contact.py).
    """
    fx = fy = dmax = 0.0
    for j in range(count):
        delta, nx, ny = features[j, 0], features[j, 1], features[j, 2]
        tx, ty = -ny, nx
        normal = stiffness * delta
        slide = math.tanh((vx * tx + vy * ty) / FRICTION_REGULARIZATION_M_S)
        fx, fy = fx + normal * (nx - friction * slide * tx), fy + normal * (ny - friction * slide * ty)
        dmax = py_max(dmax, delta)
    return fx, fy, dmax


@njit
def contact_force(
    contour: ContourArrays,
    x: float,
    y: float,
    vx: float,
    vy: float,
    hint: int,
    law: tuple[float, float, float],
    scratch: np.ndarray,
) -> tuple[float, float, float]:
    """The contact force ``(fx, fy, delta_max)`` on a tool at (x, y) m moving with (vx, vy) m/s.

    ``law``: the tool radius (m), the stiffness K_t (N/m) and the friction coefficient; ``scratch``
    (:func:`scratch`) receives the features.
    """
    radius, stiffness, friction = law
    count = contact_features(contour.pieces, contour.vertices, x, y, hint, radius, scratch)
    return feature_force(scratch, count, vx, vy, stiffness, friction)


@njit
def static_contact(
    pieces: np.ndarray,
    vertices: np.ndarray,
    ends: np.ndarray,
    x: float,
    y: float,
    hint: int,
    radius: float,
    scratch: np.ndarray,
) -> tuple[float, float, float]:
    """``ContactLaw.static_contact``: the engagement (m) and the unit direction of Σ δ_j n_j ((0, 0) if none).

    The engagement is |Σ δ_j n_j| in contact, else minus the gap, ``radius - distance``.
    """
    count = contact_features(pieces, vertices, x, y, hint, radius, scratch)
    return static_of_features(pieces, ends, x, y, hint, radius, scratch, count)


@njit
def static_of_features(
    pieces: np.ndarray,
    ends: np.ndarray,
    x: float,
    y: float,
    hint: int,
    radius: float,
    scratch: np.ndarray,
    count: int,
) -> tuple[float, float, float]:
    """:func:`static_contact` from the ``count`` features :func:`contact_features` wrote to ``scratch``."""
    if count == 0:
        return radius - distance(pieces, ends, x, y, hint), 0.0, 0.0
    sx = sy = 0.0
    for j in range(count):
        sx, sy = sx + scratch[j, 0] * scratch[j, 1], sy + scratch[j, 0] * scratch[j, 2]
    size = py_hypot(sx, sy)
    if size > 0.0:
        return size, sx / size, sy / size
    return size, 0.0, 0.0


# ------------------------------------------------------------------ contour pool
@dataclass(frozen=True)
class ContourPool:
    """Several contours as padded arrays (contour c first; the layouts of :class:`ContourArrays`).

    Attributes:
        contours: the contours.
        count: pieces per contour.
        total: length (m) per contour.
        pieces, vertices, ends, starts: (C, P, 10), (C, P + 1, 3), (C, P, 8), (C, P + 1), zero-padded.
        start_hint, start_point, start_normal: the piece, point and outward normal at arc length ``start``.
    """

    contours: Sequence[Contour]
    count: np.ndarray
    total: np.ndarray
    pieces: np.ndarray
    vertices: np.ndarray
    ends: np.ndarray
    starts: np.ndarray
    start_hint: np.ndarray
    start_point: np.ndarray
    start_normal: np.ndarray

    def pooled(self, cid: np.ndarray) -> PooledContours:
        """The pool's arrays with the envs' contours ``cid`` (int64, one per env), as the batched kernels take them."""
        return PooledContours(self.pieces, self.vertices, self.ends, self.starts, self.count, cid)

    @classmethod
    def of(cls, contours: list[Contour], start: float) -> ContourPool:
        """The pool of ``contours``; ``start``: the arc length (m) every episode starts at."""
        c, p = len(contours), max(len(k.pieces) for k in contours)
        pieces, vertices, ends, starts = (
            np.zeros((c, p, 10)),
            np.zeros((c, p + 1, 3)),
            np.zeros((c, p, 8)),
            np.zeros((c, p + 1)),
        )
        for i, contour in enumerate(contours):
            a, n = ContourArrays.of(contour), len(contour.pieces)
            pieces[i, :n], vertices[i, : n + 1], ends[i, :n], starts[i, : n + 1] = (
                a.pieces,
                a.vertices,
                a.ends,
                a.starts,
            )
        return cls(
            tuple(contours),
            np.array([len(k.pieces) for k in contours], dtype=np.int64),
            np.array([k.length for k in contours]),
            pieces,
            vertices,
            ends,
            starts,
            np.array([k.index(start) for k in contours], dtype=np.int64),
            np.array([k.point(start) for k in contours]),
            np.array([k.normal(start) for k in contours]),
        )


class PooledContours(NamedTuple):
    """The batched backend's contours: a :class:`ContourPool`'s arrays and each env's contour ``cid`` (n,).

    The kernels read them only (the backend writes ``cid`` at its resets); :func:`pooled_contour` cuts out
    one env's :class:`ContourArrays`.
    """

    pieces: np.ndarray
    vertices: np.ndarray
    ends: np.ndarray
    starts: np.ndarray
    piece_counts: np.ndarray
    cid: np.ndarray


@njit
def pooled_contour(contours: PooledContours, i: int) -> ContourArrays:
    """Env i's contour of the pool: its rows of the padded arrays, cut to its pieces."""
    c = contours.cid[i]
    n = contours.piece_counts[c]
    return ContourArrays(
        contours.pieces[c, :n], contours.vertices[c, : n + 1], contours.ends[c, :n], contours.starts[c, : n + 1]
    )


# ------------------------------------------------------------------ contour checks
@njit
def _orientation(ax: float, ay: float, bx: float, by: float, cx: float, cy: float) -> float:
    """``tasks._segments_intersect``'s ``orient``: the sign of (b - a) x (c - a), 0 within rounding of collinear."""
    ux, uy, vx, vy = bx - ax, by - ay, cx - ax, cy - ay
    cross = ux * vy - uy * vx
    if cross * cross <= COLLINEAR_TOL_SQUARED * (ux * ux + uy * uy) * (vx * vx + vy * vy):
        return 0.0
    return 1.0 if cross > 0.0 else (-1.0 if cross < 0.0 else 0.0)


@njit
def _segments_cross(pts: np.ndarray, i: int, j: int, o1: float, o2: float) -> bool:
    """``tasks._segments_intersect`` of segments i and j of the polyline ``pts`` (the same arithmetic).

    ``o1``, ``o2``: the orientations of segment j's ends to segment i (:func:`_orientation`).
    """
    if o1 == o2 and o1 != 0.0:  # r and s strictly on one side of pq: no crossing (o3, o4 cannot change that)
        return False
    px, py, qx, qy = pts[i, 0], pts[i, 1], pts[i + 1, 0], pts[i + 1, 1]
    rx, ry, sx, sy = pts[j, 0], pts[j, 1], pts[j + 1, 0], pts[j + 1, 1]
    o3, o4 = _orientation(rx, ry, sx, sy, px, py), _orientation(rx, ry, sx, sy, qx, qy)
    if o1 == 0.0 and o2 == 0.0 and o3 == 0.0 and o4 == 0.0:  # on one line: do the projections overlap?
        dx, dy = qx - px, qy - py
        along_r, along_s = (rx - px) * dx + (ry - py) * dy, (sx - px) * dx + (sy - py) * dy
        return py_max(py_min(along_r, along_s), 0.0) <= py_min(py_max(along_r, along_s), dx * dx + dy * dy)
    return o1 != o2 and o3 != o4


@njit
def self_intersects(pts: np.ndarray, closed: bool) -> bool:
    """Whether two non-adjacent segments of the polyline ``pts`` (M, 2) cross or touch.

    ``closed``: the first and last segments share the closing point, which is not a crossing.
    Each point's orientation to segment i is computed once (it is an end of two segments j), in a loop
    without branches (:func:`_orientation`'s arithmetic, so that it compiles to vector instructions), and
    only the segments j whose ends are not strictly on one side of segment i are looked at further.
    """
    n = pts.shape[0] - 1
    xs, ys = pts[:, 0].copy(), pts[:, 1].copy()
    side = np.empty(n + 1)
    for i in range(n - 2):
        px, py = xs[i], ys[i]
        ux, uy = xs[i + 1] - px, ys[i + 1] - py
        scale = COLLINEAR_TOL_SQUARED * (ux * ux + uy * uy)
        x, y, o = xs[i + 2 :], ys[i + 2 :], side[i + 2 :]  # views from 0: the loop compiles to vector code
        for k in range(len(o)):  # _orientation(p, q, pts[i + 2 + k]): 0.0 within rounding of collinear, else +-1
            vx, vy = x[k] - px, y[k] - py
            cross = ux * vy - uy * vx
            sign = np.float64(cross > 0.0) - np.float64(cross < 0.0)
            o[k] = np.float64(cross * cross > scale * (vx * vx + vy * vy)) * sign + 0.0  # (+ 0.0: never -0.0)
        for j in range(i + 2, n - 1 if closed and i == 0 else n):  # (closed: not the last segment)
            if side[j] * side[j + 1] > 0.0:  # both ends strictly on one side: no crossing
                continue
            if _segments_cross(pts, i, j, side[j], side[j + 1]):
                return True
    return False
