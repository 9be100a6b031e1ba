import itertools
import math
import pathlib
import re
from collections.abc import Iterator

import numpy as np
import pytest
from edgefollow.envs import bullet, render, tasks
from edgefollow.envs.bullet import PyBulletBackend
from edgefollow.envs.edge_env import EdgeFollowEnv
from edgefollow.envs.jit import machine_code
from scipy.linalg import lapack

from tests import helpers

STRAIGHT = np.array([[0.0, 0.0], [0.3, 0.0]])
START = (0.0, -0.002)
TRACKING_TOLERANCE_M = 5e-5  # brief: 0.05 mm in steady state
SENSOR_RELATIVE_TOLERANCE = 0.02
NO_CONTACT = lambda x, y, vx, vy: (0.0, 0.0)  # noqa: E731


@pytest.fixture(scope="module")
def backend() -> Iterator[PyBulletBackend]:
    b = PyBulletBackend()
    yield b
    b.close()


def error(pos: tuple[float, float], target: tuple[float, float]) -> float:
    return float(np.hypot(pos[0] - target[0], pos[1] - target[1]))


def test_reset_puts_the_tip_at_rest_at_the_start(backend: PyBulletBackend) -> None:
    backend.reset(STRAIGHT, START)
    assert error(backend.tool_position(), START) < 1e-9
    pos, force = backend.step(START, NO_CONTACT)
    assert error(pos, START) < 1e-9
    assert np.hypot(*force) < 1e-3  # tared: the tool's own weight is not reported


def test_10_mm_move_settles_within_10_periods(backend: PyBulletBackend) -> None:
    # A 10 mm jump in one period saturates the joint torques, so the first periods lag and ring.
    backend.reset(STRAIGHT, START)
    target = (START[0] + 0.010, START[1])
    errors = [error(backend.step(target, NO_CONTACT)[0], target) for _ in range(15)]
    settled = 1 + max(k for k, e in enumerate(errors) if e >= TRACKING_TOLERANCE_M)  # periods to settle
    assert settled <= 10
    assert errors[-1] < 1e-6  # converging to exact at rest


@pytest.mark.parametrize("speed_m_s", [0.015, 0.093])  # Yong's speed range
def test_moving_target_is_tracked_without_lag(backend: PyBulletBackend, speed_m_s: float) -> None:
    backend.reset(STRAIGHT, (0.0, 0.0))
    advance = speed_m_s * backend.period
    errors = [error(backend.step((k * advance, 0.0), NO_CONTACT)[0], (k * advance, 0.0)) for k in range(1, 60)]
    assert max(errors[2:]) < TRACKING_TOLERANCE_M


@pytest.mark.parametrize("force", [(0.0, -12.0), (3.0, -12.0), (-1.2, 9.5), (20.0, 0.0)])
def test_sensor_reads_a_constant_contact_force(backend: PyBulletBackend, force: tuple[float, float]) -> None:
    backend.reset(STRAIGHT, START)
    for _ in range(5):
        pos, measured = backend.step(START, lambda x, y, vx, vy: force)
    assert error(pos, START) < TRACKING_TOLERANCE_M  # the stiff servo does not yield to the contact
    assert np.hypot(measured[0] - force[0], measured[1] - force[1]) <= SENSOR_RELATIVE_TOLERANCE * np.hypot(*force)


def test_contact_callback_sees_the_actual_tip_state(backend: PyBulletBackend) -> None:
    backend.reset(STRAIGHT, (0.0, 0.0))
    seen: list[tuple[tuple[float, float], tuple[float, float]]] = []
    speed = 0.05
    for k in range(1, 6):
        backend.step(
            (k * speed * backend.period, 0.0), lambda x, y, vx, vy: seen.append(((x, y), (vx, vy))) or (0.0, 0.0)
        )
    assert len(seen) == 5 * backend.n_substeps
    (x_prev, _), _ = seen[-backend.n_substeps - 1]
    (x_last, _), (vx, vy) = seen[-1]
    assert vx == pytest.approx(speed, rel=1e-2) and abs(vy) < 1e-2 * speed
    assert x_last - x_prev == pytest.approx(speed * backend.period, rel=1e-2)  # one period apart


def test_backends_stepped_interleaved_do_not_disturb_each_other() -> None:
    # The calls of a period pass the client id positionally (see PyBulletBackend.__init__): a wrong client
    # would step or read the other simulation. Both clients hold a body with the same ids.
    def run(backends: list[PyBulletBackend], pushes: list[float]) -> list[list[tuple]]:
        traces: list[list[tuple]] = [[] for _ in backends]
        for b in backends:
            b.reset(STRAIGHT, START)
        for k in range(1, 8):
            for b, push, trace in zip(backends, pushes, traces, strict=True):
                contact = lambda x, y, vx, vy, f=push: (0.0, f)  # noqa: E731
                trace.append(b.step((START[0] + 0.0005 * k, START[1]), contact))
        return traces

    a, b = PyBulletBackend(), PyBulletBackend()
    try:
        together = run([a, b], [-12.0, 5.0])
        alone = [run([a], [-12.0])[0], run([b], [5.0])[0]]
    finally:
        a.close()
        b.close()
    assert together == alone  # bit for bit
    assert together[0] != together[1]  # and the two runs really differ (different contact forces)


def test_mirror_copies_the_whole_free_space_state() -> None:
    # bench_bullet.py times bare_period on a twin mirrored from the env's backend: the joint positions
    # and velocities must be the whole state, so that the twin then steps bit for bit like the original.
    from benchmarks.bullet_reference import mirror

    a, b = PyBulletBackend(), PyBulletBackend()
    try:
        a.reset(STRAIGHT, START)
        b.reset(STRAIGHT, START)  # the same sensor tare
        b.step((0.01, -0.01), NO_CONTACT)  # elsewhere
        for k in range(1, 6):  # moving, in contact
            a.step((START[0] + 0.0006 * k, START[1]), lambda x, y, vx, vy: (0.0, -3.0))
        mirror(b, a)
        assert b.tool_position() == a.tool_position()
        target = (START[0] + 0.004, START[1] + 0.001)
        push = lambda x, y, vx, vy: (1.0, -4.0)  # noqa: E731
        assert b.step(target, push) == a.step(target, push)
    finally:
        a.close()
        b.close()


def test_sensor_enabled_only_for_the_last_substep_reads_as_if_enabled_throughout(monkeypatch) -> None:
    # bullet.py enables the F/T sensor for the reported substep only (an enabled sensor costs time every substep).
    def spring(x: float, y: float, vx: float, vy: float) -> tuple[float, float]:
        return (0.3 * float(np.tanh(vx / 1e-4)), -13850.0 * (y - 0.004)) if y > 0.004 else (0.0, 0.0)

    def run(b: PyBulletBackend) -> list[tuple]:
        b.reset(STRAIGHT, (0.0, 0.0035))
        out = [b.step((0.0005 * k, 0.0045 + 0.0002 * np.sin(k)), spring) for k in range(40)]
        b.close()
        return out

    toggled = run(PyBulletBackend())
    b = PyBulletBackend()
    bullet.p.enableJointForceTorqueSensor(b._robot, b._ft, 1, physicsClientId=b._cid)
    monkeypatch.setattr(bullet.p, "enableJointForceTorqueSensor", lambda *args, **kwargs: None)
    throughout = run(b)
    assert max(abs(force[1]) for _, force in toggled) > 5.0  # in contact
    assert toggled == throughout  # bit for bit


@pytest.mark.parametrize(
    ("polyline", "tool_position", "match"),
    [(np.array([[0.0, 0.0], [1.5, 0.0]]), (0.0, 0.0), "reachable|singularity"),
     (np.array([[0.0, 0.0], [0.0, 0.5]]), (0.0, 0.0), "reachable|singularity"),
     (STRAIGHT, (2.0, 0.0), "tool_position.*reachable"),
     (np.zeros((3, 3)), (0.0, 0.0), r"expected a finite \(M, 2\) array"),
     (np.array([[0.0, 0.0]]), (0.0, 0.0), "M >= 2")],
)  # fmt: skip
def test_reset_rejects_bad_contours(
    backend: PyBulletBackend, polyline: np.ndarray, tool_position: tuple[float, float], match: str
) -> None:
    with pytest.raises(ValueError, match=match):
        backend.reset(polyline, tool_position)


@pytest.mark.parametrize(("kwargs", "match"), [({"period": 0.0}, "period"), ({"substep": 0.05}, "substep")])
def test_constructor_rejects_bad_arguments(kwargs: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        PyBulletBackend(**kwargs)


def test_substeps_do_not_exceed_the_requested_substep() -> None:
    b = PyBulletBackend(period=0.028, substep=0.0015)
    assert b.n_substeps == 19 and b.period / b.n_substeps <= 0.0015
    b.close()


def _blue(image: np.ndarray) -> np.ndarray:
    """Pixels of the workpiece's colour (blue well above red)."""
    rgb = image.astype(int)
    return rgb[..., 2] > rgb[..., 0] + 40


def _grey(image: np.ndarray) -> np.ndarray:
    """Pixels of the arm and tool's colour (grey: channels within 12 of each other, not dark)."""
    rgb = image.astype(int)
    return (rgb.max(axis=-1) - rgb.min(axis=-1) < 12) & (rgb.mean(axis=-1) > 60)


def test_render_rgb_is_640_by_480_and_frames_the_tool_and_the_edge(backend: PyBulletBackend) -> None:
    backend.reset(STRAIGHT, START)
    image = backend.render_rgb()
    assert image.shape == (480, 640, 3) and image.dtype == np.uint8
    assert backend.render_rgb(64, 48).shape == (48, 64, 3)
    centre = image[240 - 80 : 240 + 80, 320 - 80 : 320 + 80]  # the camera looks at the tool tip
    assert _blue(centre).mean() > 0.1  # the workpiece next to the tip: tens of pixels, not a few
    assert _grey(centre).mean() > 0.1  # the tool
    corner = image[-60:, -60:]  # far from the tip: the table (the background's colour)
    assert (corner == bullet.TABLE_RGB_U8).all(axis=-1).mean() > 0.9
    backend.reset(STRAIGHT, (START[0] + 0.05, START[1]))  # the camera follows the tool 50 mm along the edge
    moved = backend.render_rgb()
    assert _grey(moved[160:320, 240:400]).mean() > 0.1 and not np.array_equal(moved, image)


def test_render_rgb_draws_the_contact_force(backend: PyBulletBackend) -> None:
    backend.reset(STRAIGHT, START)
    plain = backend.render_rgb()
    bias = backend.render_rgb(force=(0.0, -12.0), bias_force=12.0)
    double = backend.render_rgb(force=(0.0, -24.0), bias_force=12.0)
    assert np.array_equal(bias, backend.render_rgb(force=(0.0, -12.0), bias_force=12.0))  # deterministic
    label = (slice(0, 60), slice(0, 260))  # the value at the top left
    assert not np.array_equal(bias[label], plain[label]) and not np.array_equal(bias[label], double[label])
    arrow = (slice(240, 480), slice(0, 640))  # the force on the tool points to the camera side: below the tip
    changed = lambda a, b: int((np.abs(a.astype(int) - b.astype(int)).sum(axis=-1) > 0).sum())  # noqa: E731
    assert changed(bias[arrow], plain[arrow]) > 200  # an arrow, not a dot
    assert changed(double[arrow], plain[arrow]) > 1.5 * changed(bias[arrow], plain[arrow])  # twice as long
    # The tip marker (at the image centre) has the force's colour on the top-down picture's scale: the bias
    # force is its neutral middle, twice the bias force red.
    assert tuple(bias[240, 320]) == render.force_rgb(12.0, 12.0) == (221, 220, 220)
    assert tuple(double[240, 320]) == render.force_rgb(24.0, 12.0) == (180, 4, 38)
    for bias_force, match in ((None, "bias_force: expected the desired force"), (0.0, "expected a positive force")):
        with pytest.raises(ValueError, match=match):
            backend.render_rgb(16, 12, force=(0.0, -12.0), bias_force=bias_force)


def test_scene_is_built_when_first_rendered_and_does_not_change_the_motion() -> None:
    # The workpiece is visual only, built at the first render_rgb (it costs physics time).
    a, b = PyBulletBackend(), PyBulletBackend()
    try:
        traces: list[list[tuple]] = [[], []]
        for backend, trace in zip((a, b), traces, strict=True):
            backend.reset(STRAIGHT, START)
            for k in range(1, 6):
                if backend is a and k == 3:
                    assert a._c.getNumBodies() == 1  # the robot alone
                    a.render_rgb(32, 24, force=(0.0, -4.0), bias_force=4.0)  # with the force overlay
                    assert a._c.getNumBodies() == 2  # + the workpiece (the table is painted, GUI only)
                trace.append(backend.step((START[0] + 0.0005 * k, START[1]), lambda x, y, vx, vy: (0.0, -4.0)))
        assert traces[0] == traces[1]  # bit for bit
        a.reset(STRAIGHT, START)
        first = a.render_rgb(160, 120)
        a.reset(np.array([[0.0, 0.0], [0.1, 0.0], [0.2, 0.08]]), START)  # the same start, the edge bends
        assert a._c.getNumBodies() == 2  # the workpiece was rebuilt, not added
        assert not np.array_equal(a.render_rgb(160, 120), first)  # the arm is where it was: the edge moved
    finally:
        a.close()
        b.close()


def test_arm_collision_shapes_are_loaded_and_filtering_them_does_not_change_the_motion() -> None:
    a, b = PyBulletBackend(), PyBulletBackend()
    try:
        links = range(-1, b._c.getNumJoints(b._robot))
        assert sum(len(b._c.getCollisionShapeData(b._robot, link)) for link in links) >= 6  # primitives in the URDF
        for link in links:  # b: collision detection back on for the arm
            b._c.setCollisionFilterGroupMask(b._robot, link, 1, -1)
        traces: list[list[tuple]] = [[], []]
        for backend, trace in zip((a, b), traces, strict=True):
            backend.reset(STRAIGHT, START)
            for k in range(1, 8):
                trace.append(backend.step((START[0] + 0.0008 * k, START[1]), lambda x, y, vx, vy: (0.5, -6.0)))
        assert traces[0] == traces[1]  # bit for bit
    finally:
        a.close()
        b.close()


def test_make_reset_close_cycles_leave_no_clients() -> None:
    before = helpers.connected_clients()
    for _ in range(50):
        b = PyBulletBackend()
        b.reset(STRAIGHT, START)
        b.close()
        b.close()  # idempotent
    assert helpers.connected_clients() == before
    with pytest.raises(RuntimeError, match="closed"):
        b.step(START, NO_CONTACT)


def test_only_the_backend_imports_pybullet() -> None:
    root = pathlib.Path(bullet.__file__).resolve().parents[1]
    pattern = re.compile(r"^\s*(import|from)\s+pybullet", re.MULTILINE)
    offenders = [
        str(path.relative_to(root))
        for folder in ("edgefollow", "envs", "baselines", "agents", "evaluation", "benchmarks")
        for path in (root / folder).rglob("*.py")
        if pattern.search(path.read_text()) and path.name != "bullet.py"
    ]
    assert offenders == []


def test_random_contours_stay_where_the_arm_is_well_conditioned():
    """WORKSPACE_ANNULUS is centred on the base axis, and sigma_min >= 2 x the reset threshold across it."""
    cx, cy, r_min, r_max = tasks.WORKSPACE_ANNULUS
    assert (cx, cy) == pytest.approx((-bullet.PLANE_ORIGIN_WORLD_M[0], -bullet.PLANE_ORIGIN_WORLD_M[1]))
    backend = PyBulletBackend()
    try:
        q = np.array(bullet.NOMINAL_Q_RAD)
        for angle in (-0.5, 0.0, 0.5):  # rays from the base axis through the plane
            base, c, s = np.array([cx, cy]), math.cos(angle), math.sin(angle)
            ray = np.array([[c, -s], [s, c]]) @ (-base / np.linalg.norm(base))  # towards the plane origin, turned
            for rho in np.linspace(r_min, r_max, 10):
                q = backend._solve_ik(base + rho * ray, q, "point")
                sigma = np.linalg.svd(backend._jacobian(q.tolist()), compute_uv=False)[-1]
                assert sigma >= 2.0 * bullet.MIN_SINGULAR_VALUE, (angle, rho, sigma)
    finally:
        backend.close()


def test_random_contours_reset_on_pybullet():
    """Seeds whose unbounded Random contour came near a singularity (140, 176, 256), and a run of others."""
    env = EdgeFollowEnv(task="random")
    try:
        for seed in [140, 176, 256, *range(100, 120)]:
            env.reset(seed=seed)
    finally:
        env.close()


def python_newton_rates(linear, angular, pos, orn, target, period) -> tuple[list[float], bool]:
    """The square Newton step as bullet.py computed it in Python before it was compiled (NumPy, scipy's dgesv)."""
    tx, ty, tz, tw = bullet.TOOL_QUATERNION
    cx, cy, cz, cw = -orn[0], -orn[1], -orn[2], orn[3]
    s = 2.0 if tw * cw - tx * cx - ty * cy - tz * cz >= 0.0 else -2.0
    rot = (
        s * (tw * cx + tx * cw + ty * cz - tz * cy),
        s * (tw * cy - tx * cz + ty * cw + tz * cx),
        s * (tw * cz + tx * cy - ty * cx + tz * cw),
    )
    err = np.array([target[0] - pos[0], target[1] - pos[1], target[2] - pos[2], *rot])
    jac = np.fromiter(itertools.chain(*linear, *angular), float, 36).reshape(6, 6)
    dq, info = lapack.dgesv(jac, err.copy(), overwrite_a=1, overwrite_b=1)[2:]
    usable = info == 0 and not max(map(abs, dq.tolist())) > bullet.IK_MAX_STEP_RAD
    return [d / period for d in dq.tolist()], usable


def newton_cases(rng: np.random.Generator, n: int) -> Iterator[tuple]:
    """Jacobians, tip poses and targets around the servo's: small steps, large ones, both quaternion signs."""
    for k in range(n):
        jac = rng.standard_normal((6, 6)) * rng.choice([0.05, 0.5, 1.0])
        if k % 10 == 0:
            jac[5] = 2.0 * jac[4]  # singular
        quat = np.array([0.0, 1.0, 0.0, 0.0]) + rng.standard_normal(4) * rng.choice([1e-6, 1e-3, 1e-1])
        quat *= rng.choice([-1.0, 1.0]) / np.linalg.norm(quat)
        pos = (0.2 + rng.uniform(-0.1, 0.1), -0.52 + rng.uniform(-0.1, 0.1), 0.4 + rng.uniform(-1e-4, 1e-4))
        target = tuple((np.array(pos) + rng.standard_normal(3) * rng.choice([1e-5, 1e-3, 3e-2])).tolist())
        rows = tuple(map(tuple, jac.tolist()))
        yield rows[:3], rows[3:], pos, tuple(quat.tolist()), target, float(rng.choice([1.0, bullet.CONTROL_PERIOD_S]))


def test_compiled_newton_step_is_the_python_one_bit_for_bit() -> None:
    # The servo's numbers must not change: numba's np.linalg.solve is scipy's LAPACK dgesv.
    entry = machine_code(bullet._square_newton_rates, *bullet.NEWTON_EXAMPLE)
    assert entry is not bullet._square_newton_rates  # the machine-code entry (numba has one)
    usable = []
    for case in newton_cases(np.random.default_rng(18), 3000):
        expected, expected_usable = python_newton_rates(*case)
        for kernel in (entry, bullet._square_newton_rates):
            rates, ok = kernel(*case)
            assert ok == expected_usable, case
            if ok:
                assert list(rates) == expected, case  # exact
        usable.append(expected_usable)
    assert 0.3 < np.mean(usable) < 0.9  # both branches are exercised


def test_machine_code_falls_back_to_the_callable_itself() -> None:
    def plain(x: float) -> float:
        return 2.0 * x

    assert machine_code(plain, 1.0) is plain


def test_newton_step_on_the_arm_is_the_python_one_bit_for_bit(backend: PyBulletBackend) -> None:
    # PyBullet's own Jacobians and tip states along a move, small and large target offsets.
    backend.reset(STRAIGHT, START)
    for k in range(1, 30):
        backend.step((START[0] + 0.0004 * k, START[1]), lambda x, y, vx, vy: (0.0, -2.0))
        q = [s[0] for s in bullet.p.getJointStates(backend._robot, backend._joints, backend._cid)]
        linear, angular = bullet.p.calculateJacobian(
            backend._robot, backend._tip, bullet.TIP_ORIGIN, q, bullet.ZEROS_6, bullet.ZEROS_6, backend._cid
        )
        pos, orn = backend._state[:2]
        for offset in (1e-5, 1e-3, 0.05):
            target = (pos[0] + offset, pos[1] - offset, bullet.TIP_HEIGHT_M)
            expected, usable = python_newton_rates(linear, angular, pos, orn, target, backend.period)
            if usable:
                assert list(backend._newton_step(target, backend.period)) == expected
