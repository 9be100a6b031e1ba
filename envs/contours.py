"""Workpiece contours: arc-length parametrized chains of line segments and circular arcs.

Conventions (used by every module of the project):

* Plane coordinates in metres; the contour starts at the origin heading along +x.
* The workpiece lies on the LEFT of the direction of travel, the tool on the right. The outward
  edge normal (from the workpiece towards the tool) is the travel tangent rotated by -90 deg:
  ``n = (t_y, -t_x)``; equivalently ``t = rot90(n)``, as in Yong §2.2 (``t = [-f_y, f_x] / |f|``).
* A left turn of the edge turns it away from the tool (convex corner / convex arc); a right turn
  turns it into the tool's path (concave).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property

import numpy as np

#: Tolerance (m) below which two points or a segment length count as equal / zero.
LENGTH_TOL_M = 1e-9
#: Turn angle (rad) below which a vertex counts as smooth (a tangent junction, e.g. line to arc).
SMOOTH_TURN_RAD = 1e-9
#: Piece search window: closest-point, distance and contact queries check pieces ``hint ± SEARCH_WINDOW``.
SEARCH_WINDOW = 2
TWO_PI = 2.0 * math.pi  # (rad), the arcs' angular period


@dataclass(frozen=True)
class Line:
    """A straight edge piece from ``start`` along the unit ``tangent`` for ``length`` metres."""

    start: tuple[float, float]
    tangent: tuple[float, float]
    length: float

    def point(self, u: float) -> tuple[float, float]:
        """Point at distance ``u`` (m) from the start."""
        return self.start[0] + u * self.tangent[0], self.start[1] + u * self.tangent[1]

    def tangent_at(self, u: float) -> tuple[float, float]:
        """Unit travel tangent at ``u``."""
        return self.tangent

    def foot(self, x: float, y: float) -> tuple[float, float]:
        """Unclamped arc coordinate of the foot of (x, y) and its signed outward distance (m)."""
        dx, dy = x - self.start[0], y - self.start[1]
        tx, ty = self.tangent
        return dx * tx + dy * ty, dx * ty - dy * tx

    def record(self, index: int) -> tuple:
        """``(False, ax, ay, tx, ty, length, index)``: the plain tuple the hot loops of contact.py read."""
        return (False, self.start[0], self.start[1], self.tangent[0], self.tangent[1], self.length, index)


@dataclass(frozen=True)
class Arc:
    """A circular edge piece: centre, radius (m), start angle (rad), turn +1 (left/CCW) or -1."""

    center: tuple[float, float]
    radius: float
    theta0: float
    turn: int
    length: float

    def point(self, u: float) -> tuple[float, float]:
        """Point at distance ``u`` (m) from the start."""
        th = self.theta0 + self.turn * u / self.radius
        return self.center[0] + self.radius * math.cos(th), self.center[1] + self.radius * math.sin(th)

    def tangent_at(self, u: float) -> tuple[float, float]:
        """Unit travel tangent at ``u``."""
        th = self.theta0 + self.turn * u / self.radius
        return -self.turn * math.sin(th), self.turn * math.cos(th)

    def foot(self, x: float, y: float) -> tuple[float, float]:
        """Arc coordinate of the radial foot of (x, y) (may lie outside [0, length]) and signed distance."""
        dx, dy = x - self.center[0], y - self.center[1]
        rel = (self.turn * (math.atan2(dy, dx) - self.theta0)) % TWO_PI
        sweep = self.length / self.radius
        if rel > sweep:  # outside the arc: report the nearer side as negative / beyond length
            rel = rel - TWO_PI if (TWO_PI - rel) < (rel - sweep) else rel
        return rel * self.radius, self.turn * (math.hypot(dx, dy) - self.radius)

    def record(self, index: int) -> tuple:
        """``(True, cx, cy, radius, theta0, turn, length, sweep, index)`` for the hot loops of contact.py."""
        cx, cy = self.center
        return (True, cx, cy, self.radius, self.theta0, self.turn, self.length, self.length / self.radius, index)


Piece = Line | Arc


class Contour:
    """A workpiece edge: a chain of :class:`Line` and :class:`Arc` pieces parametrized by arc length.

    Args:
        pieces: the pieces in travel order; each must start where the previous one ends.
        name: a label used in results and plots.
    """

    def __init__(self, pieces: Sequence[Piece], name: str = "custom") -> None:
        if not pieces:
            raise ValueError("contour: expected at least one piece, got none")
        self.pieces: tuple[Piece, ...] = tuple(pieces)
        self.name = name
        self.starts = np.concatenate([[0.0], np.cumsum([p.length for p in self.pieces])])
        self._starts = [float(s) for s in self.starts]
        self.length = self._starts[-1]
        self.vertex_turns = self._vertex_turns()
        self.vertices = tuple(self.vertex(j) for j in range(len(self.pieces) + 1))
        self.concave = tuple(self.is_concave(j) for j in range(len(self.pieces) + 1))
        # End points and end tangents of every piece, (start, end) each: used on hot paths.
        self.ends = tuple(
            ((p.point(0.0), p.tangent_at(0.0)), (p.point(p.length), p.tangent_at(p.length))) for p in self.pieces
        )
        self.records = tuple(p.record(i) for i, p in enumerate(self.pieces))

    @cached_property
    def window_corners(self) -> tuple[tuple[tuple[float, float, bool, int, int], ...], ...]:
        """Per hint piece: the vertices bounding pieces hint ± SEARCH_WINDOW (px, py, concave, before, after).

        Before / after: the pieces either side (-1: none). Built at the first search: a drawn contour that is
        only checked, or only stepped by the compiled kernels, never builds it.
        """
        n = len(self.pieces)
        return tuple(
            tuple(
                (*self.vertices[j], self.concave[j], j - 1, j if j < n else -1)
                for j in range(max(h - SEARCH_WINDOW, 0), min(h + SEARCH_WINDOW + 1, n) + 1)
            )
            for h in range(n)
        )

    @cached_property
    def windows(self) -> tuple[tuple[tuple[tuple, ...], tuple[tuple[float, float], ...]], ...]:
        """Per hint piece: the records of pieces hint ± SEARCH_WINDOW and the points of :attr:`window_corners`."""
        records = self.records
        return tuple(
            (tuple(records[max(h - SEARCH_WINDOW, 0) : h + SEARCH_WINDOW + 1]), tuple(c[:2] for c in corners))
            for h, corners in enumerate(self.window_corners)
        )

    def _vertex_turns(self) -> tuple[float, ...]:
        """Signed turn angle (rad) at every vertex; free ends count as convex (+pi)."""
        turns = [math.pi]
        for a, b in zip(self.pieces[:-1], self.pieces[1:], strict=True):
            ta, tb = a.tangent_at(a.length), b.tangent_at(0.0)
            turns.append(math.atan2(ta[0] * tb[1] - ta[1] * tb[0], ta[0] * tb[0] + ta[1] * tb[1]))
        turns.append(math.pi)
        return tuple(turns)

    def is_concave(self, j: int) -> bool:
        """Whether vertex j is a concave corner (the edge turns into the tool's path); smooth ones are not."""
        return self.vertex_turns[j] < -SMOOTH_TURN_RAD

    def index(self, s: float) -> int:
        """Index of the piece that contains arc length ``s`` (clamped to the contour)."""
        lo, hi = 0, len(self.pieces) - 1
        while lo < hi:
            mid = (lo + hi + 1) // 2
            if self._starts[mid] <= s:
                lo = mid
            else:
                hi = mid - 1
        return lo

    def indices_ahead(self, s0: float, step: float, count: int, start: int) -> list[int]:
        """``[index(s0 + i * step) for i in 1..count]``, walking on from piece ``start`` (at or before s0)."""
        starts = self._starts
        if not (step >= 0.0 and 0 <= start < len(self.pieces) and starts[start] <= s0):
            return [self.index(s0 + i * step) for i in range(1, count + 1)]
        last, out = len(self.pieces) - 1, []
        for i in range(1, count + 1):
            s = s0 + i * step
            while start < last and starts[start + 1] <= s:
                start += 1
            out.append(start)
        return out

    def point(self, s: float) -> tuple[float, float]:
        """Point (m) at arc length ``s``; beyond the ends the end pieces are extended straight."""
        i = self.index(s)
        piece, u = self.pieces[i], s - self._starts[i]
        if 0.0 <= u <= piece.length:
            return piece.point(u)
        end_u = 0.0 if u < 0.0 else piece.length
        (px, py), (tx, ty) = piece.point(end_u), piece.tangent_at(end_u)
        return px + (u - end_u) * tx, py + (u - end_u) * ty

    def tangent(self, s: float) -> tuple[float, float]:
        """Unit travel tangent at arc length ``s``."""
        i = self.index(s)
        piece = self.pieces[i]
        return piece.tangent_at(min(max(s - self._starts[i], 0.0), piece.length))

    def normal(self, s: float) -> tuple[float, float]:
        """Unit outward edge normal (workpiece -> tool) at arc length ``s``."""
        tx, ty = self.tangent(s)
        return ty, -tx

    def vertex(self, j: int) -> tuple[float, float]:
        """Vertex ``j`` (0 = contour start, len(pieces) = contour end)."""
        if j == len(self.pieces):
            return self.pieces[-1].point(self.pieces[-1].length)
        return self.pieces[j].point(0.0)

    def closest(self, x: float, y: float, hint: int, window: int = SEARCH_WINDOW) -> tuple[float, int]:
        """Arc length of the closest contour point to (x, y) and its piece, searching pieces ``hint ± window``."""
        s, i, _, _ = self.closest_point(x, y, hint, window)
        return s, i

    def closest_point(
        self, x: float, y: float, hint: int, window: int = SEARCH_WINDOW
    ) -> tuple[float, int, float, float]:
        """:meth:`closest` and the closest point itself (m): ``(s, piece, px, py)``.

        The point is the one the search compared (equal to ``point(s)`` up to rounding).
        """
        best_d, best_s, best_i, best_x, best_y = math.inf, 0.0, hint, x, y
        if window == SEARCH_WINDOW and 0 <= hint < len(self.pieces):  # hot path: the arithmetic inlined
            for rec in self.windows[hint][0]:
                if rec[0]:  # arc (Arc.foot, then Arc.point at the clamped coordinate)
                    _, cx, cy, radius, theta0, turn, length, sweep, i = rec
                    dx, dy = x - cx, y - cy
                    rel = (turn * (math.atan2(dy, dx) - theta0)) % TWO_PI
                    if rel > sweep:
                        rel = rel - TWO_PI if (TWO_PI - rel) < (rel - sweep) else rel
                    u = min(max(rel * radius, 0.0), length)
                    th = theta0 + turn * u / radius
                    px, py = cx + radius * math.cos(th), cy + radius * math.sin(th)
                else:
                    _, ax, ay, tx, ty, length, i = rec
                    u = min(max((x - ax) * tx + (y - ay) * ty, 0.0), length)
                    px, py = ax + u * tx, ay + u * ty
                d = (x - px) ** 2 + (y - py) ** 2
                if d < best_d:
                    best_d, best_s, best_i, best_x, best_y = d, self._starts[i] + u, i, px, py
            return best_s, best_i, best_x, best_y
        best_s, best_i = self.closest_by_pieces(x, y, hint, window)
        return (best_s, best_i, *self.point(best_s))

    def closest_by_pieces(self, x: float, y: float, hint: int, window: int = SEARCH_WINDOW) -> tuple[float, int]:
        """:meth:`closest` through the pieces' own ``foot`` and ``point`` (the reference formulation)."""
        best_d, best_s, best_i = math.inf, 0.0, hint
        for i in range(max(hint - window, 0), min(hint + window + 1, len(self.pieces))):
            piece = self.pieces[i]
            u = min(max(piece.foot(x, y)[0], 0.0), piece.length)
            px, py = piece.point(u)
            d = (x - px) ** 2 + (y - py) ** 2
            if d < best_d:
                best_d, best_s, best_i = d, self._starts[i] + u, i
        return best_s, best_i

    def distance(self, x: float, y: float, hint: int, window: int = SEARCH_WINDOW) -> tuple[float, int]:
        """Distance (m) from (x, y) to the edge and the nearest piece, searching pieces ``hint ± window``.

        The end pieces are extended straight beyond the contour's ends (as :meth:`point` is).
        """
        best_d, best_i = math.inf, hint
        for i in range(max(hint - window, 0), min(hint + window + 1, len(self.pieces))):
            d = self.piece_distance(i, x, y, *self.pieces[i].foot(x, y))
            if d < best_d:
                best_d, best_i = d, i
        return best_d, best_i

    def piece_distance(self, i: int, x: float, y: float, u: float, dist: float) -> float:
        """Distance to piece ``i`` given the foot (u, signed dist) of (x, y); the ends extend straight."""
        piece = self.pieces[i]
        if 0.0 <= u <= piece.length:
            return abs(dist)
        (ex, ey), (tx, ty) = self.ends[i][0 if u < 0.0 else 1]
        if (i == 0 and u < 0.0) or (i == len(self.pieces) - 1 and u > piece.length):
            return abs((x - ex) * ty - (y - ey) * tx)
        return math.hypot(x - ex, y - ey)

    def polyline(self, spacing: float = 1e-3) -> np.ndarray:
        """Points along the contour (shape (M, 2), m) no further than ``spacing`` apart, vertices included."""
        pts: list[tuple[float, float]] = []
        cos, sin = math.cos, math.sin
        for piece in self.pieces:
            if isinstance(piece, Line):
                pts.append(piece.point(0.0))
                continue
            n = max(int(math.ceil(piece.length / spacing)), 1)
            (cx, cy), r, th0, turn, length = piece.center, piece.radius, piece.theta0, piece.turn, piece.length
            # Arc.point(length * k / n), its arithmetic inlined
            angles = (th0 + turn * (length * k / n) / r for k in range(n))
            pts.extend((cx + r * cos(th), cy + r * sin(th)) for th in angles)
        pts.append(self.vertex(len(self.pieces)))
        return np.asarray(pts, dtype=float)

    def __repr__(self) -> str:
        return f"Contour(name={self.name!r}, pieces={len(self.pieces)}, length={self.length:.4f} m)"


class ChainBuilder:
    """Builds a contour piece by piece from the origin heading along +x."""

    def __init__(self) -> None:
        self.pos = (0.0, 0.0)
        self.heading = 0.0  # rad
        self.pieces: list[Piece] = []

    def line(self, length: float) -> ChainBuilder:
        """Append a straight run of ``length`` m."""
        t = (math.cos(self.heading), math.sin(self.heading))
        self.pieces.append(Line(self.pos, t, length))
        self.pos = self.pieces[-1].point(length)
        return self

    def arc(self, radius: float, sweep: float) -> ChainBuilder:
        """Append an arc of ``radius`` m turning by ``sweep`` rad (> 0 left/convex, < 0 right/concave)."""
        turn = 1 if sweep > 0 else -1
        # The centre lies on the side the edge turns to.
        cx = self.pos[0] - turn * radius * math.sin(self.heading)
        cy = self.pos[1] + turn * radius * math.cos(self.heading)
        theta0 = math.atan2(self.pos[1] - cy, self.pos[0] - cx)
        self.pieces.append(Arc((cx, cy), radius, theta0, turn, radius * abs(sweep)))
        self.pos = self.pieces[-1].point(self.pieces[-1].length)
        self.heading += sweep
        return self

    def corner(self, angle: float) -> ChainBuilder:
        """Turn sharply by ``angle`` rad (> 0 left/convex, < 0 right/concave) at the current point."""
        self.heading += angle
        return self

    def build(self, name: str) -> Contour:
        """The finished :class:`Contour`."""
        return Contour(self.pieces, name)


def _check_positive(name: str, value: float) -> float:
    if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
        raise ValueError(f"{name}: expected a positive finite number (m), got {value!r}")
    return float(value)


def straight_contour(length: float = 0.15) -> Contour:
    """The paper's straight edge (Yong §5.2), ``length`` m long."""
    return ChainBuilder().line(_check_positive("length", length)).build("straight")


def step_contour(
    lead_in: float = 0.06, after: float = 0.09, angle_deg: float = 30.0, corner: str = "concave"
) -> Contour:
    """A straight lead-in, then a sharp corner of ``angle_deg`` (Yong §5.3, Fig. 9).

    ``corner="concave"`` turns the edge into the tool's path (the paper's step); ``"convex"`` away.
    """
    if corner not in ("concave", "convex"):
        raise ValueError(f"corner: expected 'concave' or 'convex', got {corner!r}")
    if not 0.0 < angle_deg < 90.0:
        raise ValueError(f"angle_deg: expected a corner angle in (0, 90) degrees, got {angle_deg!r}")
    sign = -1.0 if corner == "concave" else 1.0
    builder = ChainBuilder().line(_check_positive("lead_in", lead_in))
    return builder.corner(sign * math.radians(angle_deg)).line(_check_positive("after", after)).build("step")


def curved_contour(
    lead_in: float = 0.05, radius: float = 0.04, sweep_deg: float = 90.0, exit_length: float = 0.05
) -> Contour:
    """A straight lead-in, then a convex arc of ``radius`` m (Yong §5.4, 40 mm), then a straight exit."""
    if not 0.0 < sweep_deg <= 180.0:
        raise ValueError(f"sweep_deg: expected an arc sweep in (0, 180] degrees, got {sweep_deg!r}")
    builder = ChainBuilder().line(_check_positive("lead_in", lead_in))
    builder.arc(_check_positive("radius", radius), math.radians(sweep_deg))
    return builder.line(_check_positive("exit_length", exit_length)).build("curved")


#: m, the farthest a contour point may lie from the contour's start: the PUMA 560 reaches less than 1 m from
#: its base axis, so no edge it can follow spans more than about 2 m (a contour typed in millimetres does).
MAX_CONTOUR_EXTENT_M = 2.0
#: Spacing of the extent check's points on arcs (m); lines are checked at their vertices.
EXTENT_SPACING_M = 0.01


def extent(contour: Contour) -> float:
    """The largest distance (m) of a point of ``contour`` from its start (arcs sampled at EXTENT_SPACING_M)."""
    points = contour.polyline(EXTENT_SPACING_M)
    return float(np.max(np.hypot(points[:, 0] - points[0, 0], points[:, 1] - points[0, 1])))


def check_extent(contour: Contour, argument: str) -> None:
    """Raise ``ValueError`` (naming ``argument``) for a contour far beyond the arm's reach."""
    check_reach(extent(contour), argument)


def check_reach(far: float, argument: str) -> None:
    """Raise ``ValueError`` (naming ``argument``) if a contour reaching ``far`` (m) from its start is beyond reach."""
    if far > MAX_CONTOUR_EXTENT_M:
        raise ValueError(
            f"{argument}: the contour reaches {far:.4g} m from its start, expected at most {MAX_CONTOUR_EXTENT_M:g} m"
            " (the PUMA 560 reaches less than 1 m); contour coordinates are in metres (SI); did you type millimetres?"
        )


#: Tool-contact samples per tool radius along the contour in :func:`tool_pocket`.
POCKET_SAMPLES_PER_RADIUS = 4
#: Relative depth (of the tool radius) below which a second contact counts as touching, not pressing.
POCKET_DEPTH_TOL = 1e-6
#: (sample, piece) pairs evaluated at a time by :func:`tool_pocket` (bounded memory for long polylines).
POCKET_BLOCK = 1 << 18


def tool_pocket(contour: Contour, tool_radius: float) -> tuple[float, int, float, int] | None:
    """A place the spherical tool cannot reach: ``(s, piece, s_other, other_piece)``, or None if there is none.

    The tool (radius r, m) touching the edge at arc length s from the tool side has its centre at
    ``point(s) + r normal(s)``. If the edge then passes closer than r to that centre at an arc length
    ``s_other`` more than 2 r away along the contour, the tool would have to press into another part of
    the edge to get there: a hairpin or slot narrower than the tool's diameter, or a concave corner whose
    interior angle is below 90° (at 90° the two contacts of a tool in the corner are exactly 2 r apart
    along the contour; at the Step's 150°, 2.7 mm for r = 5 mm). Convex features and concave arcs of
    radius >= r never qualify. The contact points are sampled POCKET_SAMPLES_PER_RADIUS times per radius.
    """
    s, px, py, nx, ny = _contact_samples(contour, tool_radius / POCKET_SAMPLES_PER_RADIUS)
    cx, cy = px + tool_radius * nx, py + tool_radius * ny
    rows = max(1, POCKET_BLOCK // len(contour.pieces))
    for start in range(0, len(s), rows):
        block = slice(start, start + rows)
        dist, s_near, piece = _nearest_on_pieces(contour, cx[block], cy[block])
        bad = (dist < tool_radius * (1.0 - POCKET_DEPTH_TOL)) & (np.abs(s_near - s[block, None]) > 2.0 * tool_radius)
        if bad.any():
            k, j = np.argwhere(bad)[0]
            at = float(s[start + k])
            return at, contour.index(at), float(s_near[k, j]), int(piece[j])
    return None


def _contact_samples(contour: Contour, spacing: float) -> tuple[np.ndarray, ...]:
    """Arc lengths, points and outward normals at both ends of every piece and at most ``spacing`` apart."""
    rows = []
    for start, piece in zip(contour.starts[:-1], contour.pieces, strict=True):
        n = max(int(math.ceil(piece.length / spacing)), 1)
        for k in range(n + 1):
            u = piece.length * k / n
            (x, y), (tx, ty) = piece.point(u), piece.tangent_at(u)
            rows.append((start + u, x, y, ty, -tx))
    s, px, py, nx, ny = np.asarray(rows, dtype=float).T
    return s, px, py, nx, ny


def _nearest_on_pieces(contour: Contour, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Distance from points (x, y) (shape (K,)) to every piece, and the arc length of the nearest point.

    Returns ``(dist, s, piece)``: arrays of shape (K, P) and the piece index of each column.
    """
    dist, s_near, index = [], [], []
    lines = [(i, p) for i, p in enumerate(contour.pieces) if isinstance(p, Line)]
    arcs = [(i, p) for i, p in enumerate(contour.pieces) if isinstance(p, Arc)]
    x, y = x[:, None], y[:, None]
    if lines:
        idx = np.array([i for i, _ in lines])
        ax, ay, tx, ty, length = (
            np.array(v, dtype=float) for v in zip(*[(*p.start, *p.tangent, p.length) for _, p in lines], strict=True)
        )
        u = np.clip((x - ax) * tx + (y - ay) * ty, 0.0, length)
        dist.append(np.hypot(x - ax - u * tx, y - ay - u * ty))
        s_near.append(contour.starts[idx] + u)
        index.append(idx)
    if arcs:
        idx = np.array([i for i, _ in arcs])
        cx, cy, radius, theta0, turn, length = (
            np.array(v, dtype=float)
            for v in zip(*[(*p.center, p.radius, p.theta0, p.turn, p.length) for _, p in arcs], strict=True)
        )
        rel = (turn * (np.arctan2(y - cy, x - cx) - theta0)) % TWO_PI
        candidates = []
        for u in (
            np.where(rel * radius <= length, rel * radius, 0.0),
            np.zeros_like(rel),
            np.broadcast_to(length, rel.shape),
        ):
            th = theta0 + turn * u / radius
            candidates.append((np.hypot(x - cx - radius * np.cos(th), y - cy - radius * np.sin(th)), u))
        d = np.stack([c[0] for c in candidates])
        u_all = np.stack([c[1] for c in candidates])
        best = np.argmin(d, axis=0)
        dist.append(np.take_along_axis(d, best[None], 0)[0])
        s_near.append(contour.starts[idx] + np.take_along_axis(u_all, best[None], 0)[0])
        index.append(idx)
    return np.concatenate(dist, axis=1), np.concatenate(s_near, axis=1), np.concatenate(index)
