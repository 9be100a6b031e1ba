"""Analytic contact law between a spherical tool tip and the workpiece edge (docs/design.md §1, step 5).

The tool tip is a disc of radius ``r`` in the plane of the edge. Every contact feature (the interior of
a piece, or a convex vertex) that the disc penetrates by ``delta > 0`` pushes back with

    F_i = K_t * delta_i * n_i - mu * K_t * delta_i * sat(v . t_i / v_eps) * t_i

where ``n_i`` is the feature's outward normal at the contact, ``t_i = rot90(n_i)`` its tangent and
``sat = tanh`` a Coulomb friction law regularized below ``v_eps`` (so a tool at rest has no friction).
``K_t`` is the *total* stiffness of arm and workpiece (Yong §4.1: 13,850 N/m), lumped into the contact.
A sphere in a concave corner touches both faces and gets both forces, as a real tool does; approaching
the corner, the next face first touches at its end point (the vertex), so the force grows continuously.

One law, compiled. :meth:`ContactLaw.contacts` is the reference formulation in Python (the test oracle);
every backend evaluates the law through the numba kernels of :mod:`edgefollow.envs.kernels`, which compute
exactly the same numbers (the same operations in the same order; ``tests/test_kernels.py`` compares with
``==``). :meth:`~ContactLaw.force` and :meth:`~ContactLaw.static_contact` call them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from types import ModuleType

from edgefollow.envs.constants import DEFAULT_FRICTION, TOTAL_STIFFNESS_N_PER_M
from edgefollow.envs.contours import SEARCH_WINDOW, Contour

#: Sliding speed (m/s) below which Coulomb friction is smoothly regularized (tanh).
FRICTION_REGULARIZATION_M_S = 1e-4
#: Deepest penetration (m) a face contact is counted to (K_t lumps the arm's compliance, so with a soft
#: K_t = 1,000 N/m the bias force alone is 12 mm "deep"); deeper, the centre is taken to be behind the face.
MAX_PENETRATION_M = 0.03


@dataclass(frozen=True)
class ContactLaw:
    """Contact parameters.

    Attributes:
        stiffness: total stiffness K_t (N/m), Yong §4.1.
        friction: Coulomb friction coefficient mu (-).
        tool_radius: radius of the spherical tool tip (m).
    """

    stiffness: float = TOTAL_STIFFNESS_N_PER_M
    friction: float = DEFAULT_FRICTION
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
        k = _kernels()
        arrays = k.ContourArrays.of(contour)
        scratch = k.scratch()
        law = (self.tool_radius, self.stiffness, self.friction)
        return k.contact_force(arrays, x, y, vx, vy, hint, law, scratch)

    def engagement(self, contour: Contour, x: float, y: float, hint: int) -> float:
        """How far the tool centred at (x, y) is pressed into the edge (m).

        |F| / K_t of the static (frictionless) contact while in contact, else minus the gap
        (r - distance < 0): continuous at touch-down.
        """
        return self.static_contact(contour, x, y, hint)[0]

    def static_contact(self, contour: Contour, x: float, y: float, hint: int) -> tuple[float, float, float]:
        """:meth:`engagement` (m) and the unit direction of the static (frictionless) resultant Σ δ_j n_j.

        The direction is the true contact normal: a face's or arc's normal, at a convex vertex the direction
        the tip rolls about, with two faces (a concave corner) their penetration-weighted blend, which turns
        continuously from one face to the other. Out of contact it is (0, 0).
        """
        k = _kernels()
        arrays = k.ContourArrays.of(contour)
        scratch = k.scratch()
        return k.static_contact(arrays.pieces, arrays.vertices, arrays.ends, x, y, hint, self.tool_radius, scratch)


def _kernels() -> ModuleType:
    """:mod:`edgefollow.envs.kernels`, imported at the first contact (numba stays out of ``import edgefollow``)."""
    from edgefollow.envs import kernels

    return kernels
