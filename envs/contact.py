"""Analytic contact law between a spherical tool tip and the workpiece edge (design.md §1, step 5).

The tool tip is a disc of radius ``r`` in the plane of the edge. Every contact feature (the interior of
a piece, or a convex vertex) that the disc penetrates by ``delta > 0`` pushes back with

    F_i = K_t * delta_i * n_i - mu * K_t * delta_i * sat(v . t_i / v_eps) * t_i

where ``n_i`` is the feature's outward normal at the contact, ``t_i = rot90(n_i)`` its tangent and
``sat = tanh`` a Coulomb friction law regularized below ``v_eps`` (so a tool at rest has no friction).
``K_t`` is the *total* stiffness of arm and workpiece (Yong §4.1: 13,850 N/m), lumped into the contact.
A sphere in a concave corner touches both faces and gets both forces, as a real tool does; approaching
the corner, the next face first touches at its end point (the vertex), so the force grows continuously.

Speed. :meth:`ContactLaw.contacts` is the reference formulation. The hot paths compute exactly the same
numbers (the same operations in the same order; ``tests/test_contact_fast.py`` compares with ``==``):
:meth:`~ContactLaw.force` and :meth:`~ContactLaw.engagement` read plain piece records
(``Line.record``/``Arc.record``) instead of calling methods, and skip the vertex rule when no vertex of the
window is within the tool radius (otherwise they compute only the foot coordinates of the pieces next to
the vertices that are); :meth:`~ContactLaw.local_force` finds once per control period the few features that can
touch the tool within the period's reach, for the PyBullet backend's per-substep evaluations.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from edgefollow.envs.contours import SEARCH_WINDOW, TWO_PI, Contour

#: Sliding speed (m/s) below which Coulomb friction is smoothly regularized (tanh).
FRICTION_REGULARIZATION_M_S = 1e-4
#: Deepest penetration (m) a face contact is counted to (K_t lumps the arm's compliance, so with a soft
#: K_t = 1,000 N/m the bias force alone is 12 mm "deep"); deeper, the centre is taken to be behind the face.
MAX_PENETRATION_M = 0.03
#: Relative widening of the squared-distance vertex test of the fast paths (rounding-safe against hypot).
VERTEX_GUARD = 1.0 + 1e-9
#: Absolute widening (m) of the foot-coordinate test of :meth:`ContactLaw.local` on arcs (rounding-safe).
ARC_REACH_GUARD_M = 1e-12


@dataclass(frozen=True)
class ContactLaw:
    """Contact parameters.

    Attributes:
        stiffness: total stiffness K_t (N/m), Yong §4.1.
        friction: Coulomb friction coefficient mu (-).
        tool_radius: radius of the spherical tool tip (m).
    """

    stiffness: float = 13850.0
    friction: float = 0.1
    tool_radius: float = 0.005

    def contacts(
        self, contour: Contour, x: float, y: float, hint: int, with_distance: bool = False
    ) -> tuple[list[tuple[float, float, float]], float]:
        """The penetrating features of a tool centred at (x, y) and (if asked) its distance to the edge.

        Returns:
            ``(features, distance)``: ``(delta, nx, ny)`` per feature (penetration m, unit outward normal),
            and the distance (m) from the centre to the edge (as :meth:`Contour.distance`; inf if not asked).
        """
        r, pieces = self.tool_radius, contour.pieces
        lo, hi = max(hint - SEARCH_WINDOW, 0), min(hint + SEARCH_WINDOW + 1, len(pieces))
        found: list[tuple[float, float, float]] = []
        first = max(lo - 1, 0)  # feet one wider than the faces: the vertex rule needs them
        size = min(hi + 1, len(pieces)) - first + 2  # index i - first + 1; the ends stand for "no piece"
        interior = [False] * size  # 0 < u < length
        past, short = [True] * size, [True] * size  # u >= length (beyond the end), u <= 0 (before the start)
        distance = math.inf
        for i in range(first, min(hi + 1, len(pieces))):
            piece = pieces[i]
            u, dist = piece.foot(x, y)
            k = i - first + 1
            interior[k] = inside = 0.0 < u < piece.length
            past[k], short[k] = u >= piece.length, u <= 0.0
            if lo <= i < hi:
                if inside and r - MAX_PENETRATION_M < dist < r:
                    tx, ty = piece.tangent_at(u)
                    found.append((r - dist, ty, -tx))
                if with_distance:
                    distance = min(distance, contour.piece_distance(i, x, y, u, dist))
        vertices = contour.vertices
        for j in range(lo, hi + 1):
            px, py = vertices[j]
            d = math.hypot(x - px, y - py)
            if not 0.0 < d < r:
                continue
            b, a = j - first, j - first + 1  # the faces ending / starting at vertex j
            # Concave vertex: the closest point of the face whose foot lies beyond it (unless both faces
            # touch inside), handing over continuously to that face. Convex/smooth: its Voronoi region only,
            # beyond the end of the face before it and before the start of the face after it (with pieces
            # shorter than the tool radius, a vertex that is not theirs can be within reach of a foot).
            if (not (interior[b] and interior[a])) if contour.concave[j] else (past[b] and short[a]):
                found.append((r - d, (x - px) / d, (y - py) / d))
        return found, distance

    def force(
        self, contour: Contour, x: float, y: float, vx: float, vy: float, hint: int
    ) -> tuple[float, float, float]:
        """Contact force (N, plane coords) on a tool centred at (x, y) moving with (vx, vy) m/s.

        Returns:
            ``(fx, fy, delta_max)``: the force of the workpiece on the tool and the largest penetration (m).
        """
        fx, fy, dmax, _ = self.force_features(contour, x, y, vx, vy, hint)
        return fx, fy, dmax

    def force_features(
        self, contour: Contour, x: float, y: float, vx: float, vy: float, hint: int
    ) -> tuple[float, float, float, list[tuple[float, float, float]]]:
        """:meth:`force` and the features it summed (for :meth:`engagement` at the same point and hint)."""
        features = self._scan(contour, x, y, hint)
        if features is None:
            features = self.contacts(contour, x, y, hint)[0]
        fx = fy = dmax = 0.0
        for delta, nx, ny in features:
            gx, gy = self._feature(delta, nx, ny, vx, vy)
            fx, fy, dmax = fx + gx, fy + gy, max(dmax, delta)
        return fx, fy, dmax, features

    def engagement(
        self, contour: Contour, x: float, y: float, hint: int, found: list[tuple[float, float, float]] | None = None
    ) -> float:
        """How far the tool centred at (x, y) is pressed into the edge (m).

        |F| / K_t of the static (frictionless) contact while in contact, else minus the gap
        (r - distance < 0): continuous at touch-down. ``found``: the features at this point and hint if
        already known (from :meth:`force_features`).
        """
        return self.static_contact(contour, x, y, hint, found)[0]

    def static_contact(
        self, contour: Contour, x: float, y: float, hint: int, found: list[tuple[float, float, float]] | None = None
    ) -> tuple[float, float, float]:
        """:meth:`engagement` (m) and the unit direction of the static (frictionless) resultant Σ δ_j n_j.

        The direction is the true contact normal: a face's or arc's normal, at a convex vertex the direction
        the tip rolls about, with two faces (a concave corner) their penetration-weighted blend, which turns
        continuously from one face to the other. Out of contact it is (0, 0).
        """
        if found is None:
            found = self._scan(contour, x, y, hint)
            if found is None:
                found = self.contacts(contour, x, y, hint)[0]
        if not found:  # the distance is only needed out of contact (the window's, as contacts() gives it)
            return self.tool_radius - contour.distance(x, y, hint)[0], 0.0, 0.0
        sx = sy = 0.0  # the sums of the resultant, in contacts() order
        for d, nx, ny in found:
            sx, sy = sx + d * nx, sy + d * ny
        size = math.hypot(sx, sy)
        return (size, sx / size, sy / size) if size > 0.0 else (size, 0.0, 0.0)

    def local(self, contour: Contour, x: float, y: float, hint: int, reach: float) -> LocalFeatures | None:
        """The features that can touch a tool centred within ``reach`` (m) of (x, y) (None: bad ``hint``).

        Returns ``(records, corners)``: ``records`` are the piece records of the window's faces whose
        contact band ``r - MAX_PENETRATION_M < dist < r`` is within reach and whose foot can come inside
        the piece (the signed distance and, for lines, the foot coordinate change by at most the
        displacement; for arcs see :func:`_arc_within_reach`), in window order. ``corners`` are
        ``(px, py, concave, before, after)`` for the window's vertices within ``tool_radius + reach``, with
        the indices of the pieces before and after the vertex (-1: no piece), whose foot coordinates decide
        the vertex rule. :meth:`_local_features` on them equals :meth:`contacts` everywhere within reach.
        """
        if not 0 <= hint < len(contour.pieces):
            return None
        records = contour.windows[hint][0]
        r = self.tool_radius
        near = (r + reach) ** 2 * VERTEX_GUARD
        band_lo, band_hi = r - MAX_PENETRATION_M - reach, r + reach
        kept = []
        for rec in records:  # the arithmetic of Line/Arc.foot, inlined
            if rec[0]:
                _, cx, cy, radius, _, turn, _, _, _ = rec
                rho = math.hypot(x - cx, y - cy)
                if band_lo < turn * (rho - radius) < band_hi and _arc_within_reach(rec, x, y, rho, reach):
                    kept.append(rec)
            else:  # lines: the foot coordinate must also come within reach of the piece
                _, ax, ay, tx, ty, length, _ = rec
                dx, dy = x - ax, y - ay
                if band_lo < dx * ty - dy * tx < band_hi and -reach < dx * tx + dy * ty < length + reach:
                    kept.append(rec)
        corners = []  # a loop, not a generator: x and y stay fast locals
        for corner in contour.window_corners[hint]:
            if (x - corner[0]) ** 2 + (y - corner[1]) ** 2 < near:
                corners.append(corner)
        return tuple(kept), tuple(corners)

    def local_force(
        self, contour: Contour, x0: float, y0: float, hint: int, reach: float
    ) -> Callable[[float, float, float, float], tuple[float, float]]:
        """``(x, y, vx, vy) -> (fx, fy)``: :meth:`force` (same ``hint``), fast within ``reach`` of (x0, y0).

        Bit for bit the same as :meth:`force` everywhere: within ``reach`` it evaluates only the features
        of :meth:`local` (one straight face or one arc, the common cases, with the arithmetic of
        :meth:`_faces` and :meth:`_feature` inlined), beyond it the full law. The PyBullet backend calls
        it at every substep of a period.
        """
        features, reach2 = self.local(contour, x0, y0, hint, reach), reach * reach
        r, k, mu, eps = self.tool_radius, self.stiffness, self.friction, FRICTION_REGULARIZATION_M_S
        inner = r - MAX_PENETRATION_M

        def full(x: float, y: float, vx: float, vy: float) -> tuple[float, float]:
            fx, fy, _ = self.force(contour, x, y, vx, vy, hint)
            return fx, fy

        if features is None:
            return full
        records, corners = features
        if corners or len(records) != 1:

            def several(x: float, y: float, vx: float, vy: float) -> tuple[float, float]:
                if (x - x0) * (x - x0) + (y - y0) * (y - y0) >= reach2:
                    return full(x, y, vx, vy)
                fx = fy = 0.0
                for delta, nx, ny in self._local_features(contour, records, corners, x, y):
                    normal = k * delta  # _feature, inlined (tangent (-ny, nx))
                    slide = math.tanh((vx * -ny + vy * nx) / eps)
                    fx, fy = fx + normal * (nx - mu * slide * -ny), fy + normal * (ny - mu * slide * nx)
                return fx, fy

            return several
        rec = records[0]
        if rec[0]:
            _, cx, cy, radius, theta0, turn, length, sweep, _ = rec

            def one_arc(x: float, y: float, vx: float, vy: float) -> tuple[float, float]:
                if (x - x0) * (x - x0) + (y - y0) * (y - y0) >= reach2:
                    return full(x, y, vx, vy)
                dx, dy = x - cx, y - cy
                dist = turn * (math.hypot(dx, dy) - radius)
                if inner < dist < r:
                    rel = (turn * (math.atan2(dy, dx) - theta0)) % TWO_PI
                    if rel > sweep:
                        rel = rel - TWO_PI if (TWO_PI - rel) < (rel - sweep) else rel
                    u = rel * radius
                    if 0.0 < u < length:
                        th = theta0 + turn * u / radius
                        nx, ny = turn * math.cos(th), -(-turn * math.sin(th))
                        tx, ty = -ny, nx
                        normal = k * (r - dist)
                        slide = math.tanh((vx * tx + vy * ty) / eps)
                        return 0.0 + normal * (nx - mu * slide * tx), 0.0 + normal * (ny - mu * slide * ty)
                return 0.0, 0.0

            return one_arc
        _, ax, ay, tx, ty, length, _ = rec
        ny = -tx  # the feature's normal is (ty, -tx), its tangent rot90(n) = (tx, ty)

        def one_line(x: float, y: float, vx: float, vy: float) -> tuple[float, float]:
            if (x - x0) * (x - x0) + (y - y0) * (y - y0) >= reach2:
                return full(x, y, vx, vy)
            dx, dy = x - ax, y - ay
            u = dx * tx + dy * ty
            if 0.0 < u < length:
                dist = dx * ty - dy * tx
                if inner < dist < r:
                    normal = k * (r - dist)
                    slide = math.tanh((vx * tx + vy * ty) / eps)
                    return 0.0 + normal * (ty - mu * slide * tx), 0.0 + normal * (ny - mu * slide * ty)
            return 0.0, 0.0

        return one_line

    def _local_features(
        self, contour: Contour, records: Sequence[tuple], corners: Sequence[tuple], x: float, y: float
    ) -> list[tuple[float, float, float]]:
        """:meth:`contacts` restricted to the features of :meth:`local` (the same arithmetic and order)."""
        found = self._faces(records, x, y)
        r, table = self.tool_radius, contour.records
        for px, py, concave, before, after in corners:
            d = math.hypot(x - px, y - py)
            if not 0.0 < d < r:
                continue
            if concave:  # the rules of contacts()
                counts = not (
                    before >= 0 and _interior(table[before], x, y) and after >= 0 and _interior(table[after], x, y)
                )
            else:
                counts = (before < 0 or _past_end(table[before], x, y)) and (
                    after < 0 or _foot_u(table[after], x, y) <= 0.0
                )
            if counts:
                found.append((r - d, (x - px) / d, (y - py) / d))
        return found

    def _scan(self, contour: Contour, x: float, y: float, hint: int) -> list[tuple[float, float, float]] | None:
        """The features of :meth:`contacts` (None for a ``hint`` outside the contour).

        Without a vertex closer than ``tool_radius`` only faces count (:meth:`_faces`); the squared-distance
        test is slightly wider than ``hypot(...) < r`` (VERTEX_GUARD) so that it never misses one. Otherwise
        :meth:`_with_vertices`.
        """
        if not 0 <= hint < len(contour.pieces):
            return None
        records, vertices = contour.windows[hint]
        near = self.tool_radius * self.tool_radius * VERTEX_GUARD
        for px, py in vertices:
            dx, dy = x - px, y - py
            if dx * dx + dy * dy < near:
                return self._with_vertices(contour, x, y, hint)
        return self._faces(records, x, y)

    def _with_vertices(self, contour: Contour, x: float, y: float, hint: int) -> list[tuple[float, float, float]]:
        """:meth:`contacts` (features only) as :meth:`_local_features` of the window's faces and vertices."""
        return self._local_features(contour, contour.windows[hint][0], contour.window_corners[hint], x, y)

    def _faces(self, records: Sequence[tuple], x: float, y: float) -> list[tuple[float, float, float]]:
        """Face features ``(delta, nx, ny)`` of :meth:`contacts` for piece records (the hot loop).

        The same order and the same arithmetic as ``Line``/``Arc.foot`` and ``tangent_at``, inlined.
        """
        r = self.tool_radius
        inner, found = r - MAX_PENETRATION_M, []
        for rec in records:
            if rec[0]:
                _, cx, cy, radius, theta0, turn, length, sweep, _ = rec
                dx, dy = x - cx, y - cy
                dist = turn * (math.hypot(dx, dy) - radius)
                if not inner < dist < r:
                    continue
                rel = (turn * (math.atan2(dy, dx) - theta0)) % TWO_PI
                if rel > sweep:
                    rel = rel - TWO_PI if (TWO_PI - rel) < (rel - sweep) else rel
                u = rel * radius
                if 0.0 < u < length:
                    th = theta0 + turn * u / radius
                    found.append((r - dist, turn * math.cos(th), -(-turn * math.sin(th))))
            else:
                _, ax, ay, tx, ty, length, _ = rec
                dx, dy = x - ax, y - ay
                u = dx * tx + dy * ty
                if 0.0 < u < length:
                    dist = dx * ty - dy * tx
                    if inner < dist < r:
                        found.append((r - dist, ty, -tx))
        return found

    def _feature(self, delta: float, nx: float, ny: float, vx: float, vy: float) -> tuple[float, float]:
        tx, ty = -ny, nx
        normal = self.stiffness * delta
        slide = math.tanh((vx * tx + vy * ty) / FRICTION_REGULARIZATION_M_S)
        return normal * (nx - self.friction * slide * tx), normal * (ny - self.friction * slide * ty)


def _arc_within_reach(rec: tuple, x: float, y: float, rho: float, reach: float) -> bool:
    """Whether a point within ``reach`` (m) of (x, y) can have its foot inside the arc (False only if not).

    ``rho`` is the distance (m) of (x, y) from the arc's centre. Along a path of length ``reach`` that stays
    at least ``rho - reach`` from the centre, the angle about the centre changes by at most
    ``reach / (rho - reach)``; the foot coordinate u (the angle times the radius, measured from the arc's
    nearer end by the split rule of ``Arc.foot``) therefore changes by at most that times the radius, as
    long as the angle stays within half the arc's gap of its range.
    """
    radius, length, sweep = rec[3], rec[6], rec[7]
    if rho <= 2.0 * reach:
        return True
    angle = reach / (rho - reach) * VERTEX_GUARD
    if angle >= 0.5 * (TWO_PI - sweep):  # the path could pass the split of the foot coordinate
        return True
    margin = angle * radius + ARC_REACH_GUARD_M
    return -margin < _foot_u(rec, x, y) < length + margin


def _foot_u(rec: tuple, x: float, y: float) -> float:
    """The foot coordinate u (m, unclamped) of (x, y) on the piece of record ``rec`` (the arithmetic of ``foot``)."""
    if rec[0]:
        _, cx, cy, radius, theta0, turn, _, sweep, _ = rec
        rel = (turn * (math.atan2(y - cy, x - cx) - theta0)) % TWO_PI
        if rel > sweep:
            rel = rel - TWO_PI if (TWO_PI - rel) < (rel - sweep) else rel
        return rel * radius
    return (x - rec[1]) * rec[3] + (y - rec[2]) * rec[4]


def _interior(rec: tuple, x: float, y: float) -> bool:
    """``0 < u < length`` for the foot u of (x, y) on the piece of record ``rec``."""
    return 0.0 < _foot_u(rec, x, y) < rec[6 if rec[0] else 5]


def _past_end(rec: tuple, x: float, y: float) -> bool:
    """``u >= length`` for the foot u of (x, y) on the piece of record ``rec``."""
    return _foot_u(rec, x, y) >= rec[6 if rec[0] else 5]


#: ``(face records, corner vertices)`` of :meth:`ContactLaw.local`.
LocalFeatures = tuple[tuple[tuple, ...], tuple[tuple, ...]]
