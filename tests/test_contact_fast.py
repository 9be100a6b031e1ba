"""The fast paths of the contact law and the closest-point query equal the general code bit for bit.

``ContactLaw.force``/``engagement`` skip the vertex rule when no vertex is within reach, and
``ContactLaw.local_force`` (the PyBullet backend's per-substep law) evaluates only the faces found once
per period; ``Contour.closest`` inlines the piece arithmetic. Each is compared with ``==`` against the
general formulation on points scattered around every task's contour, corners and arc ends included.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from edgefollow.envs.contact import ContactLaw, _arc_within_reach, _interior
from edgefollow.envs.contours import Arc, Contour
from edgefollow.envs.tasks import TASK_NAMES, make_contour, polyline_contour

LAW = ContactLaw(stiffness=13850.0, friction=0.07, tool_radius=0.005)
POINTS = 400


def contours() -> list[Contour]:
    out = [make_contour(task, np.random.default_rng(7), {}) for task in TASK_NAMES]
    out.append(make_contour("step", None, {"corner": "convex"}))
    return out


def scatter(contour: Contour, seed: int) -> list[tuple[float, float, int]]:
    """Points within ~12 mm of the edge (both sides), with the hint of their arc length."""
    rng = np.random.default_rng(seed)
    out = []
    for s in rng.uniform(-0.005, contour.length + 0.005, POINTS):
        px, py = contour.point(float(s))
        nx, ny = contour.normal(float(s))
        off = float(rng.uniform(-0.007, 0.012))
        out.append((px + off * nx, py + off * ny, contour.index(float(s))))
    for j, (vx, vy) in enumerate(contour.vertices):  # points at the vertices, where the fast paths step aside
        hint = contour.index(float(contour.starts[j]))
        out.extend((vx + dx, vy + dy, hint) for dx, dy in rng.uniform(-0.006, 0.006, (20, 2)))
    return out


def reference_force(contour: Contour, x: float, y: float, vx: float, vy: float, hint: int) -> tuple[float, float]:
    fx = fy = 0.0
    for delta, nx, ny in LAW.contacts(contour, x, y, hint)[0]:
        gx, gy = LAW._feature(delta, nx, ny, vx, vy)
        fx, fy = fx + gx, fy + gy
    return fx, fy


def reference_engagement(contour: Contour, x: float, y: float, hint: int) -> float:
    found, distance = LAW.contacts(contour, x, y, hint, with_distance=True)
    if not found:
        return LAW.tool_radius - distance
    return math.hypot(sum(d * nx for d, nx, _ in found), sum(d * ny for d, _, ny in found))


@pytest.mark.parametrize("contour", contours(), ids=lambda c: f"{c.name}-{len(c.pieces)}")
def test_force_engagement_and_closest_equal_the_general_code(contour: Contour) -> None:
    in_contact = 0
    for x, y, hint in scatter(contour, 1):
        vx, vy = 0.02, -0.003
        fx, fy, _ = LAW.force(contour, x, y, vx, vy, hint)
        assert (fx, fy) == reference_force(contour, x, y, vx, vy, hint)
        assert LAW.engagement(contour, x, y, hint) == reference_engagement(contour, x, y, hint)
        assert contour.closest(x, y, hint) == contour.closest_by_pieces(x, y, hint)
        in_contact += fx != 0.0 or fy != 0.0
    assert in_contact > POINTS // 4  # the scatter exercises the contact, not only free space


@pytest.mark.parametrize("contour", contours(), ids=lambda c: f"{c.name}-{len(c.pieces)}")
def test_local_force_equals_force_within_and_beyond_its_reach(contour: Contour) -> None:
    rng = np.random.default_rng(2)
    kinds = set()
    for x0, y0, hint in scatter(contour, 3)[::4]:
        reach = float(rng.uniform(0.0005, 0.004))
        field = LAW.local_force(contour, x0, y0, hint, reach)
        local = LAW.local(contour, x0, y0, hint, reach)
        assert local is not None
        kinds.add(bool(local[1]))
        for radius in (0.3 * reach, 0.9 * reach, 1.5 * reach):  # the last one is beyond the reach
            angle = float(rng.uniform(0.0, 2.0 * math.pi))
            x, y = x0 + radius * math.cos(angle), y0 + radius * math.sin(angle)
            vx, vy = float(rng.normal(0.0, 0.02)), float(rng.normal(0.0, 0.02))
            assert field(x, y, vx, vy) == LAW.force(contour, x, y, vx, vy, hint)[:2]
    assert kinds == {False, True}  # both the faces-only and the corner forms were exercised


@pytest.mark.parametrize("sweep", [0.3, 2.0, 5.9, 6.2])
def test_arc_within_reach_is_false_only_where_no_foot_within_reach_is_inside(sweep: float) -> None:
    """The arc filter of ``ContactLaw.local``: no point within reach of a rejected point has its foot inside."""
    rng = np.random.default_rng(int(sweep * 10))
    rejected = 0
    for _ in range(300):
        radius, turn = float(rng.uniform(0.005, 0.08)), int(rng.choice([-1, 1]))
        arc = Arc((0.01, -0.02), radius, float(rng.uniform(-math.pi, math.pi)), turn, sweep * radius)
        rec = arc.record(0)
        rho, phi = radius * float(rng.uniform(0.0, 2.5)), float(rng.uniform(0.0, 2.0 * math.pi))
        x, y = 0.01 + rho * math.cos(phi), -0.02 + rho * math.sin(phi)
        reach = float(rng.uniform(0.0005, 0.01))
        if _arc_within_reach(rec, x, y, math.hypot(x - 0.01, y + 0.02), reach):
            continue
        rejected += 1
        for dist, angle in rng.uniform(0.0, 1.0, (200, 2)):
            px = x + reach * math.sqrt(dist) * math.cos(2.0 * math.pi * angle)
            py = y + reach * math.sqrt(dist) * math.sin(2.0 * math.pi * angle)
            assert not 0.0 < arc.foot(px, py)[0] < arc.length
    assert rejected >= (5 if sweep < 6.0 else 0)  # the filter does reject (hardly for near-full circles)


def test_local_drops_an_arc_whose_foot_stays_outside() -> None:
    """Next to a line tangent to an arc, the arc's circle is within the band but its foot is not inside."""
    contour = make_contour("curved", None, {})
    line, arc = contour.pieces[0], contour.pieces[1]
    assert isinstance(arc, Arc)
    x, y = line.point(line.length - 0.012)
    x, y = x + 0.004 * line.tangent[1], y - 0.004 * line.tangent[0]  # 4 mm off the edge: in contact
    records, corners = LAW.local(contour, x, y, 0, 0.002) or ((), ())
    assert [rec[0] for rec in records] == [False] and corners == ()
    field = LAW.local_force(contour, x, y, 0, 0.002)
    assert field.__name__ == "one_line"
    for dx, dy in np.random.default_rng(4).uniform(-0.0014, 0.0014, (200, 2)):
        assert field(x + dx, y + dy, 0.02, 0.0) == LAW.force(contour, x + dx, y + dy, 0.02, 0.0, 0)[:2]


def test_local_lists_the_corner_only_next_to_it() -> None:
    contour = make_contour("step", None, {})
    vx, vy = contour.vertices[1]
    pieces, corners = LAW.local(contour, vx, vy - 0.006, 1, 0.002) or ((), ())
    assert [c[:3] for c in corners] == [(vx, vy, True)] and len(pieces) == 2
    pieces, corners = LAW.local(contour, 0.02, -0.004, 0, 0.002) or ((), ())
    assert corners == () and len(pieces) == 1
    assert LAW.local(contour, 0.02, -0.004, 5, 0.002) is None  # a hint beyond the contour


@pytest.mark.parametrize("contour", contours(), ids=lambda c: f"{c.name}-{len(c.pieces)}")
def test_interior_flags_from_records_equal_the_pieces_feet(contour: Contour) -> None:
    """The vertex rule's interior flags, read from piece records, equal ``0 < foot < length`` near both ends."""
    checked = 0
    for piece, rec in zip(contour.pieces, contour.records, strict=True):
        length = piece.length
        for u in (-1e-6, 0.0, 1e-9, 0.5 * length, (1.0 - 1e-4) * length, length, length + 1e-6):
            on = min(max(u, 0.0), length)  # beyond the ends: along the end tangent
            (px, py), (tx, ty) = piece.point(on), piece.tangent_at(on)
            for off in (-0.004, 0.0, 0.003):  # along the outward normal (ty, -tx)
                x, y = px + (u - on) * tx + off * ty, py + (u - on) * ty - off * tx
                inside = 0.0 < piece.foot(x, y)[0] < length
                assert _interior(rec, x, y) == inside, (rec, u, off)
                checked += inside
    assert checked > 0


def test_a_finely_sampled_straight_edge_presses_like_one_segment():
    """Pieces shorter than the tool radius: only the vertex whose Voronoi region holds the centre counts.

    (With "neither neighbouring face has the foot inside" as the convex rule, every vertex within the
    radius whose faces the foot has passed would add a feature: several times the force.)
    """
    angle, spacing = 0.3, 0.0007
    direction, normal = np.array([math.cos(angle), math.sin(angle)]), np.array([math.sin(angle), -math.cos(angle)])
    fine = polyline_contour(np.arange(0.0, 0.1, spacing)[:, None] * direction)
    coarse = polyline_contour(np.array([[0.0, 0.0], fine.vertices[-1]]))
    rng = np.random.default_rng(5)
    for s, depth in zip(rng.uniform(0.01, 0.09, 200), rng.uniform(0.0, 0.002, 200), strict=True):
        x, y = s * direction + (LAW.tool_radius - depth) * normal
        hint = fine.closest(x, y, fine.index(float(s)))[1]
        fx, fy, _ = LAW.force(fine, x, y, 0.01, 0.0, hint)
        assert (fx, fy) == pytest.approx(LAW.force(coarse, x, y, 0.01, 0.0, 0)[:2], rel=1e-9, abs=1e-9)
        assert fx * fx + fy * fy > 0.0
