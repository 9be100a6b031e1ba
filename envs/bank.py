"""Vectorized contour geometry and contact law for the batched model backend.

A :class:`ContourBank` holds a set of contours as padded NumPy arrays (contour c, piece p). Every
function here computes, for many (contour, tool) rows at once, exactly what the scalar code of
:mod:`edgefollow.envs.contours` and :mod:`edgefollow.envs.contact` computes for one; the tests check
the two against each other.

Speed. Each query gathers its window (the pieces ``hint ± SEARCH_WINDOW`` and their vertices) with one
index lookup, and arc formulas are evaluated on the arcs only. The preview's N_p + 1 probes per tool
take a fast path: :meth:`ContourBank.near_faces` finds, from the window of the tool's own contact
query, the one or two faces (and a concave corner between them) that any point within the probes'
reach can touch, and :meth:`ContourBank.probe_engagement` evaluates only those, bit for bit what
:meth:`ContourBank.engagement` gives (``tests/test_vector.py`` compares with ``==``). Probes near
other features, searched around another piece, or out of contact go through :meth:`engagement`.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, NamedTuple

import numpy as np
from edgefollow.envs.contact import FRICTION_REGULARIZATION_M_S, MAX_PENETRATION_M, ContactLaw
from edgefollow.envs.contours import SEARCH_WINDOW, TWO_PI, Arc, Contour, Line

#: Widening of :meth:`ContourBank.near_faces`'s reach: relative, and absolute (m), far above rounding.
REACH_GUARD, REACH_SLACK_M = 1.0 + 1e-9, 1e-9
#: Columns of ``ContourBank.table``.
FIELDS = (
    "ax",
    "ay",
    "tx",
    "ty",
    "radius",
    "theta0",
    "turn",
    "length",
    "is_arc",
    "x0",
    "y0",
    "tx0",
    "ty0",
    "x1",
    "y1",
    "tx1",
    "ty1",
)


class ContourBank:
    """Padded piece arrays of ``contours`` (shape (C, P)); arcs and lines share the arrays by ``is_arc``."""

    def __init__(self, contours: Sequence[Contour]) -> None:
        self.contours = tuple(contours)
        c, p = len(contours), max(len(k.pieces) for k in contours)
        self.count = np.array([len(k.pieces) for k in contours])
        self.total = np.array([k.length for k in contours])
        f = {name: np.zeros((c, p)) for name in FIELDS if name not in ("radius", "is_arc")}
        f["radius"] = np.ones((c, p))
        self.is_arc = np.zeros((c, p), dtype=bool)
        self.s0 = np.full((c, p + 1), np.inf)
        self.vx, self.vy = np.zeros((c, p + 1)), np.zeros((c, p + 1))
        self.v_convex = np.zeros((c, p + 1), dtype=bool)
        for i, k in enumerate(contours):
            self.s0[i, : len(k.pieces) + 1] = k.starts
            for j, piece in enumerate(k.pieces):
                self._fill(f, i, j, piece)
            for j in range(len(k.pieces) + 1):
                self.vx[i, j], self.vy[i, j] = k.vertex(j)
                self.v_convex[i, j] = not k.is_concave(j)
        f["is_arc"] = self.is_arc.astype(float)
        self.length = f["length"]
        self.width = p
        # One (C*P, F) table so that a window of pieces is fetched with a single gather.
        self.table = np.stack([f[name].reshape(-1) for name in FIELDS[:9]], axis=1)
        self.end_table = np.stack([f[name].reshape(-1) for name in FIELDS[9:]], axis=1)  # only for distances
        self.vertex_table = np.stack([self.vx.reshape(-1), self.vy.reshape(-1), self.v_convex.reshape(-1)], axis=1)
        self.has_arcs = bool(self.is_arc.any())
        # Piece offsets around the hint: the scalar SEARCH_WINDOW, narrowed where contours have fewer pieces
        # (offsets beyond every contour are invalid anyway); feet one wider for the vertex checks.
        w = min(SEARCH_WINDOW, p - 1)
        self.foot_offsets, self.vertex_offsets = np.arange(-w - 1, w + 2), np.arange(-w, w + 2)
        self.face_offsets = self.foot_offsets[1:-1]
        # The window of every (contour, hint piece), by key cid * width + hint: flat piece rows of its feet
        # (clipped), which are real pieces, which is the first / last piece, and its vertices' flat rows
        # and validity. A query gathers its window in one step.
        count = self.count[:, None, None]
        raw = np.arange(p)[:, None] + self.foot_offsets
        idx = np.clip(raw, 0, p - 1)
        vraw = np.arange(p)[:, None] + self.vertex_offsets
        keys, inner = (c * p,), slice(1, -1)
        self._win_rows = (np.arange(c)[:, None, None] * p + idx).reshape(*keys, -1)
        self._win_valid = ((raw >= 0) & (raw < count)).reshape(*keys, -1)
        self._win_first = np.broadcast_to(raw[:, inner] == 0, (c, p, len(self.face_offsets))).reshape(*keys, -1)
        self._win_last = (raw[:, inner] == count - 1).reshape(*keys, -1)
        self._win_vrows = (np.arange(c)[:, None, None] * (p + 1) + np.clip(vraw, 0, p)).reshape(*keys, -1)
        self._win_vvalid = ((vraw >= 0) & (vraw <= count)).reshape(*keys, -1)
        # Sorted search keys for locate(): piece starts offset per contour so one searchsorted serves all rows.
        self._offset = 2.0 * float(self.total.max()) + 1.0
        starts = np.where(np.isfinite(self.s0[:, :-1]), self.s0[:, :-1], self.total[:, None])
        self._keys = (starts + self._offset * np.arange(c)[:, None]).reshape(-1)
        self._keys_ext = np.append(self._keys, np.inf)  # keys[j + 1] for the last j too

    def _fill(self, f: dict[str, np.ndarray], i: int, j: int, piece: Line | Arc) -> None:
        f["length"][i, j] = piece.length
        for side, (point, tangent) in enumerate(
            ((piece.point(0.0), piece.tangent_at(0.0)), (piece.point(piece.length), piece.tangent_at(piece.length)))
        ):
            f[f"x{side}"][i, j], f[f"y{side}"][i, j] = point
            f[f"tx{side}"][i, j], f[f"ty{side}"][i, j] = tangent
        if isinstance(piece, Line):
            (f["ax"][i, j], f["ay"][i, j]), (f["tx"][i, j], f["ty"][i, j]) = piece.start, piece.tangent
        else:
            self.is_arc[i, j] = True
            f["ax"][i, j], f["ay"][i, j] = piece.center
            f["radius"][i, j], f["theta0"][i, j], f["turn"][i, j] = piece.radius, piece.theta0, piece.turn

    # ------------------------------------------------------------- geometry
    def _gather(self, cid: np.ndarray, idx: np.ndarray) -> list[np.ndarray]:
        """The first nine FIELDS (the piece geometry) of pieces ``idx`` of contours ``cid``, one gather."""
        return _columns(self.table[cid * self.width + idx])

    def _foot(self, table: np.ndarray, x: np.ndarray, y: np.ndarray, points: bool) -> tuple[np.ndarray, ...]:
        """Foot of (x, y) on each piece: arc coordinate, signed distance, outward normal (and foot point).

        ``table`` holds the pieces' first nine FIELDS on its last axis (as gathered from ``self.table``).
        Every entry gets the line formulas; the arcs among them are then overwritten with the arc
        formulas, evaluated on the arcs only (elementwise the same numbers as choosing per entry).
        """
        ax, ay, tx, ty = (table[..., k] for k in range(4))
        dx, dy = x - ax, y - ay
        u = dx * tx + dy * ty
        dist = dx * ty - dy * tx
        shape = u.shape
        nx, ny = np.broadcast_to(ty, shape), np.negative(np.broadcast_to(tx, shape))
        px_py: tuple[np.ndarray, ...] = (ax + u * tx, ay + u * ty) if points else ()
        if not self.has_arcs:
            return (u, dist, nx, ny, *px_py)
        arc = np.nonzero(np.broadcast_to(table[..., 8] > 0.5, shape))
        if len(arc[0]) == 0:
            return (u, dist, nx, ny, *px_py)
        nx = nx.copy()
        rec = np.broadcast_to(table, (*shape, table.shape[-1]))[arc]
        cx0, cy0, r, th0, turn, length = rec[:, 0], rec[:, 1], rec[:, 4], rec[:, 5], rec[:, 6], rec[:, 7]
        adx, ady = dx[arc], dy[arc]
        h = np.hypot(adx, ady)
        rel = turn * (np.arctan2(ady, adx) - th0)
        rel -= TWO_PI * np.floor(rel / TWO_PI)  # mod 2 pi
        sweep = length / r
        rel = np.where((rel > sweep) & (TWO_PI - rel < rel - sweep), rel - TWO_PI, rel)
        hsafe = np.where(h > 0.0, h, 1.0)
        cx, cy = adx / hsafe, ady / hsafe
        u[arc], dist[arc], nx[arc], ny[arc] = rel * r, turn * (h - r), turn * cx, turn * cy
        if points:
            px_py[0][arc], px_py[1][arc] = cx0 + r * cx, cy0 + r * cy
        return (u, dist, nx, ny, *px_py)

    def piece_point(self, cid: np.ndarray, idx: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, ...]:
        """Point and unit tangent at ``u`` on pieces ``idx``; arcs are extended straight beyond their ends."""
        return self._piece_point(self._gather(cid, idx), u)

    def _piece_point(self, p: list[np.ndarray], u: np.ndarray) -> tuple[np.ndarray, ...]:
        ax, ay, tx, ty, r, th0, turn, length, is_arc = p[:9]
        if not self.has_arcs:
            return ax + u * tx, ay + u * ty, tx, ty
        arc = is_arc > 0.5
        uc = np.where(arc, np.clip(u, 0.0, length), u)
        th = th0 + turn * uc / r
        atx, aty = -turn * np.sin(th), turn * np.cos(th)
        extra = u - uc
        px = np.where(arc, ax + r * np.cos(th) + extra * atx, ax + u * tx)
        py = np.where(arc, ay + r * np.sin(th) + extra * aty, ay + u * ty)
        return px, py, np.where(arc, atx, tx), np.where(arc, aty, ty)

    def locate(self, cid: np.ndarray, s: np.ndarray, guess: np.ndarray | None = None) -> np.ndarray:
        """Piece index containing arc length ``s`` (shape (M, K), ``cid`` shape (M,)), clamped to the contour.

        ``guess`` (piece indices broadcasting to ``s``) is checked first: where its key interval holds
        ``s``, the binary search is skipped (the result is the same).
        """
        base = cid[:, None] * self._offset
        key = base + np.clip(s, 0.0, self.total[cid][:, None])
        if guess is None:
            flat = np.searchsorted(self._keys, key, side="right") - 1
        else:
            flat = np.broadcast_to(cid[:, None] * self.width + guess, key.shape).copy()
            miss = ~((self._keys_ext[flat] <= key) & (key < self._keys_ext[flat + 1]))
            flat[miss] = np.searchsorted(self._keys, key[miss], side="right") - 1
        return np.clip(flat - cid[:, None] * self.width, 0, self.count[cid][:, None] - 1)

    def point(self, cid: np.ndarray, s: np.ndarray, idx: np.ndarray | None = None) -> tuple[np.ndarray, ...]:
        """Point and tangent at arc length ``s`` (shape (M, K) with ``cid`` shape (M,)), ends extended.

        ``idx``: the pieces of ``s`` if known (``locate(cid, s)``).
        """
        idx = self.locate(cid, s) if idx is None else idx
        cc = cid[:, None]
        return self.piece_point(cc, idx, s - self.s0[cc, idx])

    def distance(self, cid: np.ndarray, hint: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Distance (m) from points (M, K) to the edge, pieces ``hint ± SEARCH_WINDOW`` (cf. ``Contour.distance``)."""
        m, k = x.shape
        w = self._window(np.repeat(cid, k), hint.reshape(-1), x.reshape(-1, 1), y.reshape(-1, 1))
        return self._distance(w, x.reshape(-1, 1), y.reshape(-1, 1), slice(None)).reshape(m, k)

    def engagement(
        self, law: ContactLaw, cid: np.ndarray, hint: np.ndarray, x: np.ndarray, y: np.ndarray
    ) -> np.ndarray:
        """Static engagement (m) of tools at points (M, K) (cf. ``ContactLaw.engagement``)."""
        m, k = x.shape
        xs, ys = x.reshape(-1, 1), y.reshape(-1, 1)
        w = self._window(np.repeat(cid, k), hint.reshape(-1), xs, ys)
        face, vertex = self._penetrations(w, law.tool_radius)
        fx = (face * w["nx"]).sum(1) + (vertex * w["vnx"]).sum(1)
        fy = (face * w["ny"]).sum(1) + (vertex * w["vny"]).sum(1)
        pressed = np.hypot(fx, fy)
        free = np.flatnonzero(pressed <= 0.0)  # out of contact: minus the gap, computed for these rows only
        if len(free):
            pressed[free] = law.tool_radius - self._distance(w, xs[free], ys[free], free)
        return pressed.reshape(m, k)

    # --------------------------------------------------------------- contact
    def _window(
        self, cid: np.ndarray, hint: np.ndarray, x: np.ndarray, y: np.ndarray, with_points: bool = False
    ) -> dict[str, Any]:
        """Feet and vertex geometry of tools at (x, y) ((M, 1) each) over the pieces around ``hint``.

        The window keeps its point and ``hint`` (for :meth:`near_faces` and its users); the foot points
        ``px``, ``py`` only ``with_points`` (the closest-point search needs them).
        """
        key = cid * self.width + hint
        rows, valid = self._win_rows[key], self._win_valid[key]
        table = self.table[rows]
        params = _columns(table)
        u, dist, nx, ny, *points = self._foot(table, x, y, with_points)
        vrows = self.vertex_table[self._win_vrows[key]]
        d, vnx, vny = _radial(x - vrows[..., 0], y - vrows[..., 1])
        inner, missing = slice(1, -1), ~valid  # the face window inside the foot window; no piece there
        out = {
            "x": x,
            "y": y,
            "hint": hint,
            "key": key,
            "valid": valid[:, inner],
            "u": u[:, inner],
            "dist": dist[:, inner],
            "nx": nx[:, inner],
            "ny": ny[:, inner],
            "rows": rows[:, inner],
            "params": [q[:, inner] for q in params],
            "interior": valid & (u > 0.0) & (u < params[7]),
            "past": missing | (u >= params[7]),  # beyond the piece's end (or no piece)
            "short": missing | (u <= 0.0),  # before the piece's start (or no piece)
            "vvalid": self._win_vvalid[key],
            "vrows": vrows,
            "d": d,
            "vnx": vnx,
            "vny": vny,
        }
        if with_points:
            out["px"], out["py"] = points[0][:, inner], points[1][:, inner]
        return out

    @staticmethod
    def _penetrations(w: dict[str, np.ndarray], r: float) -> tuple[np.ndarray, np.ndarray]:
        """Penetration (m, 0 where none) of every face and vertex feature (the rules of ContactLaw.contacts)."""
        interior = w["interior"]
        face = _touch_face(interior[:, 1:-1], w["dist"], r)[1]
        before, after = interior[:, :-1], interior[:, 1:]  # the faces ending / starting at each vertex
        own = np.where(w["vrows"][..., 2] > 0.5, w["past"][:, :-1] & w["short"][:, 1:], ~(before & after))
        return face, _touch_vertex(w["vvalid"] & own, w["d"], r)[1]

    def _distance(self, w: dict[str, Any], x: np.ndarray, y: np.ndarray, sel: np.ndarray | slice) -> np.ndarray:
        """Distance (m) to the edge over the face window of rows ``sel`` (cf. ``Contour.piece_distance``)."""
        u, dist, key, length = w["u"][sel], w["dist"][sel], w["key"][sel], w["params"][7][sel]
        ends = self.end_table[w["rows"][sel]]  # x0 y0 tx0 ty0 x1 y1 tx1 ty1 of each piece
        start = u < 0.0
        ex, ey, etx, ety = (np.where(start, ends[..., k], ends[..., 4 + k]) for k in range(4))
        beyond = (self._win_first[key] & start) | (self._win_last[key] & (u > length))
        outside = np.where(beyond, np.abs((x - ex) * ety - (y - ey) * etx), np.hypot(x - ex, y - ey))
        d = np.where((u >= 0.0) & (u <= length), np.abs(dist), outside)
        return np.min(np.where(w["valid"][sel], d, np.inf), axis=-1)

    def contact(
        self, law: ContactLaw, cid: np.ndarray, hint: np.ndarray, pos: np.ndarray, vel: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Contact force (M, 2), closest arc length (M,) and its piece index (M,) (cf. ``ContactLaw.force``).

        The closest point is searched over the face window, as ``Contour.closest`` does.
        """
        return self.contact_window(law, cid, hint, pos, vel)[:3]

    def contact_window(
        self, law: ContactLaw, cid: np.ndarray, hint: np.ndarray, pos: np.ndarray, vel: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """:meth:`contact` and the window it searched (for :meth:`near_faces` and :meth:`probe_engagement`)."""
        x, y, vx, vy = pos[:, :1], pos[:, 1:], vel[:, :1], vel[:, 1:]
        w = self._window(cid, hint, x, y, with_points=True)
        face, vertex = self._penetrations(w, law.tool_radius)
        fx, fy = _features(law, face, w["nx"], w["ny"], vx, vy)
        gx, gy = _features(law, vertex, w["vnx"], w["vny"], vx, vy)
        force = np.stack([fx.sum(1) + gx.sum(1), fy.sum(1) + gy.sum(1)], axis=1)
        # Closest point: the foot where interior, else the nearer end (a vertex).
        length, vrows = w["params"][7], w["vrows"]
        uc = np.clip(w["u"], 0.0, length)
        at_end, inside = uc >= length, w["interior"][:, 1:-1]
        qx = np.where(inside, w["px"], np.where(at_end, vrows[:, 1:, 0], vrows[:, :-1, 0]))
        qy = np.where(inside, w["py"], np.where(at_end, vrows[:, 1:, 1], vrows[:, :-1, 1]))
        d2 = np.where(w["valid"], (x - qx) ** 2 + (y - qy) ** 2, np.inf)
        k = np.argmin(d2, axis=1)
        rows = np.arange(len(k))
        best = w["rows"][rows, k] - cid * self.width  # the piece of the nearest face
        return force, self.s0[cid, best] + uc[rows, k], best, w

    def near_faces(self, law: ContactLaw, w: dict[str, Any], reach: np.ndarray) -> NearFaces:
        """Per row of window ``w``: the one or two faces that can touch a tool within ``reach`` of its point.

        A face can touch a tool centred within ``reach`` (m, per row) of the window's point (x, y) only
        if its contact band ``r - MAX_PENETRATION_M < dist < r`` and its interior ``0 < u < length`` come
        within reach: the signed distance and a line's foot coordinate change by at most the
        displacement, an arc's foot angle by at most ``asin(reach / h)`` (h: distance from its centre).
        A vertex can count only within the tool radius; a convex vertex only while neither face at it
        has the foot inside (necessary under the vertex rule of :meth:`ContactLaw.contacts`, which also
        asks the foot to be past the face before and short of the face after). Rows qualify when at most
        two faces can touch and every vertex that can come within the radius is a convex end of one of
        them, or the concave vertex joining them (``corner``: its column, which :meth:`probe_engagement`
        evaluates). ``need_first``/``need_second`` mark rows with a convex vertex at that face only,
        whose interior a point must then touch. (A touched face has its foot inside, so a convex vertex
        joining the two faces, or at the only one, never counts.) Other rows get ``first = -1``.
        """
        r = law.tool_radius
        reach = reach[:, None] * REACH_GUARD + REACH_SLACK_M
        u, dist, p = w["u"], w["dist"], w["params"]
        du = reach
        arc = np.nonzero(p[8] > 0.5) if self.has_arcs else ()
        if len(arc) and len(arc[0]):  # arcs: the reach of the foot angle, times the radius
            rows, within = arc[0], reach[arc[0], 0]
            h = np.hypot(w["x"][rows, 0] - p[0][arc], w["y"][rows, 0] - p[1][arc])
            turn = np.arcsin(np.minimum(within / np.where(h > within, h, 1.0), 1.0))
            du = np.broadcast_to(reach, u.shape).copy()
            du[arc] = np.where(h > within, p[4][arc] * turn * REACH_GUARD + REACH_SLACK_M, np.inf)
        band = w["valid"] & (dist > r - MAX_PENETRATION_M - reach) & (dist < r + reach) & (u > -du) & (u < p[7] + du)
        count, width = np.count_nonzero(band, axis=1), band.shape[1]
        first = np.argmax(band, axis=1)[:, None]
        last = width - 1 - np.argmax(band[:, ::-1], axis=1)[:, None]
        ends = np.arange(width + 1)  # vertex j joins faces j - 1 and j
        at_first, at_last = (ends == first) | (ends == first + 1), (ends == last) | (ends == last + 1)
        near = w["vvalid"] & (w["d"] < r + reach)
        convex = near & (w["vrows"][..., 2] > 0.5)
        joint = near & ~convex & (ends == last) & (last == first + 1)  # a concave corner between the two
        ok = (count >= 1) & (count <= 2) & ~(near & ~(convex & (at_first | at_last)) & ~joint).any(axis=1)
        second = np.where(count == 2, last[:, 0], -1)
        return NearFaces(
            np.where(ok, first[:, 0], -1),
            np.where(ok, second, -1),
            (convex & at_first & ~at_last).any(axis=1),
            (convex & at_last & ~at_first).any(axis=1),
            np.where(ok & joint.any(axis=1), last[:, 0], -1),
        )

    def probe_engagement(
        self,
        law: ContactLaw,
        cid: np.ndarray,
        hint: np.ndarray,
        x: np.ndarray,
        y: np.ndarray,
        w: dict[str, Any],
        faces: NearFaces,
        usable: np.ndarray,
    ) -> np.ndarray:
        """:meth:`engagement` of points (M, K), evaluating only the faces of :meth:`near_faces` where it can.

        ``w`` is the window of each row's tool with its ``faces`` (reach covering the points); ``usable``
        (M, K) marks the points searched around the window's own hint. Such a point of a qualifying row,
        pressed into one of the faces and touching the interiors the flags ask for, gets the resultant
        of those faces' features (the same numbers as :meth:`engagement`, whose other features are zero);
        every other point goes through :meth:`engagement`.
        """
        m = len(cid)
        ok = faces.first >= 0
        fx, fy, inside, touched = self._face_resultant(law, w, np.arange(m), np.where(ok, faces.first, 0), x, y)
        inside2 = inside.copy()  # the second face's interior (the first's in rows of one face)
        two = np.flatnonzero(faces.second >= 0)
        if len(two):
            gx, gy, inside2[two], touched2 = self._face_resultant(law, w, two, faces.second[two], x[two], y[two])
            fx[two] += gx
            fy[two] += gy
            touched[two] |= touched2
        corner = np.flatnonzero(faces.corner >= 0)
        if len(corner):  # the concave vertex between the two faces counts unless both interiors are touched
            vertex = w["vrows"][corner, faces.corner[corner]]  # x, y, convex
            d, vnx, vny = _radial(x[corner] - vertex[:, :1], y[corner] - vertex[:, 1:2])
            own, delta = _touch_vertex(~(inside[corner] & inside2[corner]), d, law.tool_radius)
            fx[corner] += delta * vnx
            fy[corner] += delta * vny
            touched[corner] |= own
        pressed = np.hypot(fx, fy)
        fast = usable & ok[:, None] & touched & (pressed > 0.0)
        fast &= (~faces.need_first[:, None] | inside) & (~faces.need_second[:, None] | inside2)
        slow = np.flatnonzero(~fast)
        if len(slow):
            k = x.shape[1]
            pressed.reshape(-1)[slow] = self.engagement(
                law, cid[slow // k], hint.reshape(-1)[slow, None], x.reshape(-1)[slow, None], y.reshape(-1)[slow, None]
            )[:, 0]
        return pressed

    def _face_resultant(
        self, law: ContactLaw, w: dict[str, Any], rows: np.ndarray, col: np.ndarray, x: np.ndarray, y: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Static feature ``delta n`` (zero where none) of face column ``col`` of window rows ``rows`` at (x, y).

        Also the face's interior flags and where it is touched (the arithmetic of ``_window`` and
        ``_penetrations``).
        """
        table = self.table[w["rows"][rows, col][:, None]]
        u, dist, nx, ny = self._foot(table, x, y, False)
        inside = (u > 0.0) & (u < table[..., 7])
        touched, delta = _touch_face(inside, dist, law.tool_radius)
        return delta * nx, delta * ny, inside, touched


class NearFaces(NamedTuple):
    """:meth:`ContourBank.near_faces`: face columns (-1: none) and the interiors a point must touch."""

    first: np.ndarray
    second: np.ndarray
    need_first: np.ndarray
    need_second: np.ndarray
    corner: np.ndarray


def _columns(table: np.ndarray) -> list[np.ndarray]:
    """The columns (last axis) of a gathered piece table, one array per field."""
    return [table[..., k] for k in range(table.shape[-1])]


def _radial(dx: np.ndarray, dy: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Distance from a vertex and the unit direction away from it (0 where the distance is 0)."""
    d = np.hypot(dx, dy)
    dsafe = np.where(d > 0.0, d, 1.0)
    return d, dx / dsafe, dy / dsafe


def _touch_face(inside: np.ndarray, dist: np.ndarray, r: float) -> tuple[np.ndarray, np.ndarray]:
    """Where a face is touched (foot inside, ``r - MAX_PENETRATION_M < dist < r``) and its penetration (m)."""
    touched = inside & (dist > r - MAX_PENETRATION_M) & (dist < r)
    return touched, np.where(touched, r - dist, 0.0)


def _touch_vertex(own: np.ndarray, d: np.ndarray, r: float) -> tuple[np.ndarray, np.ndarray]:
    """Where a vertex the rule gives the contact (``own``) is touched (``0 < d < r``) and its penetration."""
    touched = own & (d > 0.0) & (d < r)
    return touched, np.where(touched, r - d, 0.0)


def _features(
    law: ContactLaw, delta: np.ndarray, nx: np.ndarray, ny: np.ndarray, vx: np.ndarray, vy: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Spring + regularized Coulomb force of each feature (zero where ``delta`` is 0); see ContactLaw."""
    tx, ty = -ny, nx
    normal = law.stiffness * delta
    slide = law.friction * np.tanh((vx * tx + vy * ty) / FRICTION_REGULARIZATION_M_S)
    return normal * (nx - slide * tx), normal * (ny - slide * ty)
