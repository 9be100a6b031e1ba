"""The compiled kernels (envs/kernels.py) equal the Python formulation bit for bit.

``ContactLaw.contacts`` (the reference law, in Python), ``Contour.closest_point``, ``Contour.distance``,
``Contour.indices_ahead``/``normal`` and Python's ``math.hypot`` and ``x ** 2`` are the oracles; each kernel
is compared with ``==`` on points scattered around every task's contour, corners and arc ends included.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from edgefollow.envs import kernels, step_kernel
from edgefollow.envs import step_layout as lay
from edgefollow.envs.config import EnvConfig
from edgefollow.envs.contact import FRICTION_REGULARIZATION_M_S, ContactLaw
from edgefollow.envs.contours import Contour
from edgefollow.envs.tasks import TASK_NAMES, make_contour, polyline_contour

LAW = ContactLaw(stiffness=13850.0, friction=0.07, tool_radius=0.005)
POINTS = 400


def contours() -> list[Contour]:
    out = [make_contour(task, np.random.default_rng(7), {}) for task in TASK_NAMES]
    out.append(make_contour("step", None, {"corner": "convex"}))
    out.extend(make_contour("random", np.random.default_rng(seed), {}) for seed in (11, 12))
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
    for j, (vx, vy) in enumerate(contour.vertices):  # points at the vertices, where the vertex rule decides
        hint = contour.index(float(contour.starts[j]))
        out.extend((vx + dx, vy + dy, hint) for dx, dy in rng.uniform(-0.006, 0.006, (20, 2)))
    return out


def reference_force(contour: Contour, x: float, y: float, vx: float, vy: float, hint: int) -> tuple[float, float]:
    fx = fy = 0.0
    for delta, nx, ny in LAW.contacts(contour, x, y, hint)[0]:
        tx, ty = -ny, nx
        normal = LAW.stiffness * delta
        slide = math.tanh((vx * tx + vy * ty) / FRICTION_REGULARIZATION_M_S)
        fx, fy = fx + normal * (nx - LAW.friction * slide * tx), fy + normal * (ny - LAW.friction * slide * ty)
    return fx, fy


def reference_static(contour: Contour, x: float, y: float, hint: int) -> tuple[float, float, float]:
    found, distance = LAW.contacts(contour, x, y, hint, with_distance=True)
    if not found:
        return LAW.tool_radius - distance, 0.0, 0.0
    sx = sy = 0.0
    for d, nx, ny in found:
        sx, sy = sx + d * nx, sy + d * ny
    size = math.hypot(sx, sy)
    return size, sx / size, sy / size


def reference_preview(contour: Contour, x: float, y: float, hint: int, s: float, step: float, frame, point, path):
    """The Python preview before the kernels (EdgeFollowEnv.preview with its edge_normal), on the reference law."""
    now, rx, ry = reference_static(contour, x, y, hint)
    if path:
        nx, ny = frame
    elif rx or ry:
        nx, ny = rx, ry
    else:
        dx, dy = x - point[0], y - point[1]
        d = math.hypot(dx, dy)
        nx, ny = (dx / d, dy / d) if d > 0.0 and dx * frame[0] + dy * frame[1] > 0.0 else contour.normal(s)
    hints = contour.indices_ahead(s, step, 6, hint)
    return [
        13850.0 * (now - reference_static(contour, x - i * step * ny, y + i * step * nx, h)[0])
        for i, h in enumerate(hints, 1)
    ]


@pytest.mark.parametrize("contour", contours(), ids=lambda c: f"{c.name}-{len(c.pieces)}")
def test_force_static_contact_distance_and_closest_equal_the_python_code(contour: Contour) -> None:
    arrays, in_contact = kernels.ContourArrays.of(contour), 0
    for x, y, hint in scatter(contour, 1):
        vx, vy = 0.02, -0.003
        fx, fy, _ = LAW.force(contour, x, y, vx, vy, hint)
        assert (fx, fy) == reference_force(contour, x, y, vx, vy, hint)
        assert LAW.static_contact(contour, x, y, hint) == reference_static(contour, x, y, hint)
        assert kernels.distance(arrays.pieces, arrays.ends, x, y, hint) == contour.distance(x, y, hint)[0]
        assert kernels.closest_point(arrays.pieces, arrays.starts, x, y, hint) == contour.closest_point(x, y, hint)
        in_contact += fx != 0.0 or fy != 0.0
    assert in_contact > POINTS // 4  # the scatter exercises the contact, not only free space


@pytest.mark.parametrize("path", [False, True])
@pytest.mark.parametrize("contour", contours(), ids=lambda c: f"{c.name}-{len(c.pieces)}")
def test_preview_window_equals_the_python_preview(contour: Contour, path: bool) -> None:
    arrays, rng = kernels.ContourArrays.of(contour), np.random.default_rng(3)
    out, scratch = np.empty(6), kernels.scratch()
    for x, y, hint in scatter(contour, 2):
        s, _, px, py = contour.closest_point(x, y, hint)
        step = float(rng.uniform(0.0, 0.004))
        angle = float(rng.uniform(0.0, 2.0 * math.pi))
        frame = (math.cos(angle), math.sin(angle))
        state, params = np.zeros(1, dtype=lay.STATE)[0], lay.params_of(EnvConfig(preview_model="path"))[0]
        state["tool"], state["hint"], state["arc"], state["frame"], state["point"] = (x, y), hint, s, frame, (px, py)
        state["speed"], params["period"], params["path_preview"] = step, 1.0, path
        params["preview_gain"], params["tool_radius"] = 13850.0, LAW.tool_radius
        step_kernel.preview_window(arrays, state, params, out, scratch)
        assert out.tolist() == reference_preview(contour, x, y, hint, s, step, frame, (px, py), path)


def test_hypot_and_square_are_pythons() -> None:
    """Python's math.hypot is CPython's vector_norm, not libm's hypot; x ** 2 is libm's pow, not x * x."""
    rng = np.random.default_rng(0)
    scale = rng.choice([1e-300, 1e-9, 1e-3, 1.0, 1e3, 1e300], (2, 50_000))
    xs, ys = (rng.standard_normal((2, 50_000)) * scale).tolist()
    special = [0.0, -0.0, 5e-324, -2.5e-310, math.inf, -math.inf, 1.0, 3.0]
    pairs = list(zip(xs, ys, strict=True)) + [(a, b) for a in special for b in special]
    assert [kernels.py_hypot(a, b) for a, b in pairs] == [math.hypot(a, b) for a, b in pairs]
    assert math.isnan(kernels.py_hypot(math.nan, 1.0)) and kernels.py_hypot(math.nan, math.inf) == math.inf
    finite = [a for a in xs if abs(a) < 1e100]  # Python's ** raises OverflowError where pow overflows
    assert [kernels.py_square(a) for a in finite] == [a**2 for a in finite]
    assert sum(math.hypot(a, b) != float(np.hypot(a, b)) for a, b in pairs) > 0  # libm's differs (why it matters)
    assert sum(a**2 != a * a for a in finite) > 0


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


def test_the_step_kernels_arm_and_frame_are_the_loop_modules() -> None:
    """step_kernel.arm / update_frame against ArmChannel.step / constraint_frame (envs/loop.py), with ==."""
    from edgefollow.envs.loop import CONTROL_PERIOD_S, ArmChannel, constraint_frame

    rng = np.random.default_rng(18)
    state, params = np.zeros(1, dtype=lay.STATE)[0], lay.params_of(EnvConfig())[0]
    channels = (ArmChannel(CONTROL_PERIOD_S), ArmChannel(CONTROL_PERIOD_S))
    for v in (rng.standard_normal((500, 2)) * 0.05).tolist():
        for axis in (0, 1):
            assert step_kernel.arm(state, axis, v[axis], CONTROL_PERIOD_S) == channels[axis].step(v[axis])
    frame = (0.0, 1.0)
    for fx, fy in (rng.standard_normal((500, 2)) * rng.choice([0.1, 1.0, 20.0], (500, 1))).tolist():
        state["frame"] = frame
        step_kernel.update_frame(state, params, fx, fy)
        frame = constraint_frame(fx, fy, frame, float(params["min_force"]))
        assert tuple(state["frame"].tolist()) == frame
