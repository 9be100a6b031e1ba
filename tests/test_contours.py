import math

import numpy as np
import pytest
from edgefollow.envs import tasks
from edgefollow.envs.contours import Arc, Line, curved_contour, step_contour, straight_contour
from edgefollow.envs.tasks import RandomContourSpec, make_contour, polyline_contour, random_contour


def paper_contours():
    return [
        straight_contour(),
        step_contour(),
        step_contour(corner="convex"),
        curved_contour(),
        random_contour(np.random.default_rng(3)),
    ]


@pytest.mark.parametrize("contour", paper_contours(), ids=lambda c: c.name)
def test_arc_length_parametrization(contour):
    s = np.linspace(0.0, contour.length, 400)
    pts = np.array([contour.point(x) for x in s])
    chord = np.hypot(*np.diff(pts, axis=0).T)
    # Chords never exceed arc length and add up to it (within discretization of arcs).
    assert np.all(chord <= np.diff(s) + 1e-12)
    assert chord.sum() == pytest.approx(contour.length, rel=1e-3)
    for x in s[::37]:
        t, n = contour.tangent(x), contour.normal(x)
        assert math.hypot(*t) == pytest.approx(1.0)
        assert t[0] * n[0] + t[1] * n[1] == pytest.approx(0.0, abs=1e-12)
        assert n == pytest.approx((t[1], -t[0]))  # outward normal: tangent rotated by -90 deg


def test_step_corner_turns_into_the_tool_path_by_30_degrees():
    c = step_contour()
    t0, t1 = c.tangent(0.01), c.tangent(c.length - 0.01)
    turn = math.degrees(math.atan2(t0[0] * t1[1] - t0[1] * t1[0], t0[0] * t1[0] + t0[1] * t1[1]))
    assert turn == pytest.approx(-30.0)  # right turn: towards the tool (concave)
    assert c.vertex_turns[1] == pytest.approx(math.radians(-30.0))
    convex = step_contour(corner="convex")
    assert convex.vertex_turns[1] == pytest.approx(math.radians(30.0))


def test_curved_is_a_convex_40mm_arc():
    c = curved_contour()
    arc = c.pieces[1]
    assert isinstance(arc, Arc) and arc.radius == pytest.approx(0.040) and arc.turn == 1
    # Every arc point is 40 mm from the centre, and the centre is on the workpiece side (-normal).
    for s in np.linspace(c.starts[1], c.starts[2], 9):
        p, n = c.point(s), c.normal(s)
        assert math.hypot(p[0] - arc.center[0], p[1] - arc.center[1]) == pytest.approx(0.040)
        assert (arc.center[0] - p[0]) * n[0] + (arc.center[1] - p[1]) * n[1] == pytest.approx(-0.040)


@pytest.mark.parametrize("contour", paper_contours(), ids=lambda c: c.name)
def test_closest_point_recovers_arc_length(contour):
    for s in np.linspace(0.01, contour.length - 0.01, 25):
        p, n = contour.point(s), contour.normal(s)
        x, y = p[0] + 0.003 * n[0], p[1] + 0.003 * n[1]
        found, _ = contour.closest(x, y, contour.index(s))
        if min(abs(s - b) for b in contour.starts) > 0.005:  # away from corners the foot is unique
            assert found == pytest.approx(s, abs=1e-9)


@pytest.mark.parametrize("contour", paper_contours(), ids=lambda c: c.name)
def test_closest_point_is_the_point_at_the_closest_arc_length(contour):
    rng = np.random.default_rng(4)
    for s in rng.uniform(-0.01, contour.length + 0.01, 60):
        p, n = contour.point(float(s)), contour.normal(float(s))
        off = float(rng.uniform(-0.006, 0.008))
        x, y, hint = p[0] + off * n[0], p[1] + off * n[1], contour.index(float(s))
        found, piece, px, py = contour.closest_point(x, y, hint)
        assert (found, piece) == contour.closest(x, y, hint) == contour.closest_by_pieces(x, y, hint)
        assert (px, py) == pytest.approx(contour.point(found), abs=1e-15)
        assert contour.closest_point(x, y, hint, window=4)[2:] == pytest.approx(contour.point(found), abs=1e-15)


@pytest.mark.parametrize("contour", paper_contours(), ids=lambda c: c.name)
def test_indices_ahead_equal_index(contour):
    rng = np.random.default_rng(5)
    for s0 in [*contour.starts, *rng.uniform(-0.01, contour.length + 0.01, 40)]:
        s0 = float(s0)
        for step in (0.0, 0.0005, 0.003, 0.05):
            expected = [contour.index(s0 + i * step) for i in range(1, 8)]
            start = contour.index(s0)
            assert contour.indices_ahead(s0, step, 7, start) == expected
            assert contour.indices_ahead(s0, step, 7, 0) == expected  # walking from the first piece
            assert contour.indices_ahead(s0, step, 7, len(contour.pieces) - 1) == expected  # beyond s0
    assert contour.indices_ahead(0.05, -0.01, 3, 0) == [contour.index(0.05 - 0.01 * i) for i in (1, 2, 3)]


def test_random_contours_respect_their_ranges_and_seed():
    spec = RandomContourSpec()
    a, b = random_contour(np.random.default_rng(7)), random_contour(np.random.default_rng(7))
    assert [p.length for p in a.pieces] == [p.length for p in b.pieces]
    c = random_contour(np.random.default_rng(8))
    assert [p.length for p in a.pieces] != [p.length for p in c.pieces]
    kinds = {"convex": 0, "concave": 0}
    for seed in range(20):
        contour = random_contour(np.random.default_rng(seed))
        for piece in contour.pieces:
            if isinstance(piece, Arc):
                assert piece.radius >= spec.radius_range[0]
        for turn in contour.vertex_turns[1:-1]:
            assert abs(turn) <= spec.corner_range[1] + 1e-12
            if abs(turn) > 1e-9:
                kinds["convex" if turn > 0 else "concave"] += 1
        assert contour.length >= spec.total_length - spec.exit_length
    assert kinds["convex"] > 0 and kinds["concave"] > 0


def test_polyline_contour_is_pieces_of_lines():
    c = polyline_contour([[0, 0], [0.05, 0], [0.1, -0.02]])
    assert all(isinstance(p, Line) for p in c.pieces)
    assert c.length == pytest.approx(0.05 + math.hypot(0.05, 0.02))


@pytest.mark.parametrize(
    ("points", "match"),
    [
        ([[0, 0]], "at least two points"),
        ([[0, 0, 0], [1, 1, 1]], r"shape \(M, 2\)"),
        ([[0, 0], [np.nan, 1]], "finite"),
        ([[0, 0], [0.1, 0], [0.1, 0], [0.2, 0]], "zero length"),
        ([[0, 0], [0.1, 0], [0.1, 0.1], [0.05, -0.05]], "intersects itself"),
        ([[0, 0], [0.1, 0], [0.2, 0], [0.05, 0]], "intersects itself"),  # doubles back along itself
        ([[0, 0], [0.1, 0], [0.2, 0], [0.2, 0.1], [0.1, 0]], "intersects itself"),  # touches a vertex
        ("not points", "expected an"),
    ],
)
def test_polyline_validation(points, match):
    with pytest.raises(ValueError, match=match):
        polyline_contour(points)


def test_a_straight_run_sampled_at_many_points_is_not_a_self_intersection():
    s = np.arange(0.0, 0.2, 0.0007)
    for angle in (0.0, 0.3, 2.0):  # slanted: the collinear points' orientations are rounding noise
        contour = polyline_contour(np.column_stack([s * math.cos(angle), s * math.sin(angle)]))
        assert len(contour.pieces) == len(s) - 1


def pairwise_self_intersects(pts: np.ndarray) -> bool:
    """Reference: every segment against every later non-adjacent one, a segment at a time."""
    a, b, n = pts[:-1], pts[1:], len(pts) - 1
    for i in range(n - 2):
        for j in range(i + 2, n):
            if i == 0 and j == n - 1 and np.allclose(pts[0], pts[-1]):
                continue  # a closed polyline's first and last segments share the closing point
            if tasks._segments_intersect(a[i], b[i], a[j], b[j]):
                return True
    return False


def test_self_intersection_check_equals_the_pairwise_reference():
    """The compiled check (kernels.self_intersects) against tasks._segments_intersect (NumPy), pair by pair."""
    rng = np.random.default_rng(0)
    answers = []
    for trial in range(1500):
        pts = np.cumsum(rng.normal(size=(int(rng.integers(2, 25)), 2)), axis=0)
        if trial % 3 == 0:
            pts = np.round(pts)  # collinear, touching and overlapping segments
        if trial % 5 == 0:
            pts[-1] = pts[0]  # closed
        if trial % 7 == 0:  # nearly collinear: the rounding tolerance of the orientation decides
            pts = pts[:1] + np.outer(np.cumsum(rng.random(len(pts))), [1.0, 0.3]) + rng.normal(size=pts.shape) * 1e-13
        answers.append(tasks._polyline_self_intersects(pts))
        assert answers[-1] == pairwise_self_intersects(pts), trial
    assert 0.1 < np.mean(answers) < 0.9  # both outcomes were exercised


@pytest.mark.parametrize(
    ("task", "options", "error", "match"),
    [
        ("stepp", {}, ValueError, "Did you mean 'step'"),
        ("step", {"corner": "sideways"}, ValueError, "corner"),
        ("step", {"angle": 30}, TypeError, "contour_options"),
        ("curved", {"radius": -0.04}, ValueError, "radius"),
        ("straight", {"length": 0}, ValueError, "length"),
    ],
)
def test_make_contour_errors(task, options, error, match):
    with pytest.raises(error, match=match):
        make_contour(task, None, options)


def test_random_contours_stay_inside_the_workspace_annulus():
    cx, cy, r_min, r_max = tasks.WORKSPACE_ANNULUS
    left = 0
    for seed in range(200):
        points = make_contour("random", np.random.default_rng(seed)).polyline(2e-3)
        r = np.hypot(points[:, 0] - cx, points[:, 1] - cy)
        assert r_min <= r.min() and r.max() <= r_max, seed
        free = make_contour("random", np.random.default_rng(seed), {"workspace": None}).polyline(2e-3)
        left += tasks._leaves(free, tasks.WORKSPACE_ANNULUS)
    assert left > 0  # unbounded, some contours do leave it


@pytest.mark.parametrize("workspace", [(0.0, 0.5), (0.0, 0.5, 0.8, 0.4), (0.0, float("nan"), 0.1, 0.2), "annulus"])
def test_a_bad_workspace_annulus_is_a_clear_error(workspace):
    with pytest.raises(ValueError, match="workspace: expected"):
        make_contour("random", np.random.default_rng(0), {"workspace": workspace})


@pytest.mark.parametrize(
    ("options", "error", "match"),
    [
        ({"radius_range": (0.05, 0.01)}, ValueError, r"radius_range: expected \(low, high\)"),
        ({"straight_range": (0.0, 0.01)}, ValueError, "straight_range"),
        ({"arc_sweep_range": (0.1, 4.0)}, ValueError, "arc_sweep_range"),
        ({"corner_range": "wide"}, ValueError, "corner_range"),
        ({"total_length": -1.0}, ValueError, "total_length: expected a positive length"),
        ({"lead_in": float("nan")}, ValueError, "lead_in"),
        ({"piece_probabilities": (1, 1, 1)}, ValueError, "summing to 1"),
        ({"max_attempts": 0}, ValueError, "max_attempts"),
        ({"radius": 0.05}, TypeError, "Did you mean 'radius_range'"),
    ],
)
def test_bad_random_contour_options_are_clear_errors(options, error, match):
    with pytest.raises(error, match=match):
        make_contour("random", np.random.default_rng(0), options)


@pytest.mark.parametrize(
    ("first_segment", "scale", "match"),
    [
        (1e-4, 1.0, r"segment 0 is 0\.10 mm long"),  # shorter than the tool radius
        (1e-3, 1e3, r"did you type millimetres"),  # a valid start, typed in millimetres
    ],
)
def test_a_long_polyline_is_refused_by_the_cheap_checks_before_the_intersection_search(
    first_segment: float, scale: float, match: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    from edgefollow.envs import tasks

    def search(points):
        raise AssertionError("the self-intersection search ran before the cheap checks")

    monkeypatch.setattr(tasks, "_polyline_self_intersects", search)
    # 100,000 points 2 mm apart on an Archimedean spiral r = b theta (turns 12.6 mm apart, 0.9 m out),
    # with a point inserted ``first_segment`` from the start.
    b, s = 2e-3, 2e-3 * np.arange(100_000)
    theta = np.sqrt(2.0 * s / b) + 1.0
    spiral = np.column_stack([b * theta * np.cos(theta), b * theta * np.sin(theta)])
    ahead = spiral[0] + first_segment * (spiral[1] - spiral[0]) / np.hypot(*(spiral[1] - spiral[0]))
    points = scale * np.vstack([spiral[:1], ahead, spiral[1:]])
    with pytest.raises(ValueError, match=match):
        tasks.user_contour(points, tool_radius=1e-3)
