"""PyBullet backend: a PUMA 560 holding a spherical tool on a workpiece edge (the only PyBullet module).

Scene. The PUMA 560 of :mod:`edgefollow.envs.puma560` stands on the floor (base frame = world frame, z up).
A table (GUI only; the camera image paints its colour as the background) and the workpiece are visual only:
the contact is the project's analytic contact law, applied as an external force at the tool tip, so PyBullet
never computes a contact. They are built when the scene is first rendered (at once with the GUI): bodies
without collision shapes still cost time in each physics step and each reset
(docs/performance.md#design-measurements-behind-the-code), and do not change the motion (bit for bit). For
the same reason the arm's collision shapes are filtered out of collision detection (nothing could touch
them). The workpiece plane
(x, y) maps to the world by the fixed offset :data:`PLANE_ORIGIN_WORLD_M` at height :data:`TIP_HEIGHT_M`;
its axes are the world axes. The tool points straight down with a constant orientation (Yong §2.1).

Servo. Each control period the joint increment that moves the tip from its *measured* pose to the target
pose is computed by one damped-least-squares Newton step with PyBullet's Jacobian; the joints are then driven
at the constant velocity ``dq / period`` by PyBullet's velocity motors (``VELOCITY_CONTROL``, force limit =
the PUMA's maximum joint torques). The motors are constraints solved inside each substep, so they are
infinitely stiff below the torque limit (no sag under gravity or contact force), and the tip reaches the
target at the end of the period: a deadbeat position loop closed once per period. Substeps of at most
``substep`` s are stepped by hand so that the joint F/T sensor reports the full force.

Rendering. :meth:`PyBulletBackend.render_rgb` is a 640x480 tiny-renderer camera (headless) that follows the
tool tip from above at an angle, with the measured contact force drawn on it (:mod:`edgefollow.envs.render`).
``render=True`` opens PyBullet's GUI window when a display is reachable, and falls back with a warning to the
headless client when not. Neither changes the motion (bit for bit, ``tests/test_bullet.py``).

Sensor. The fixed joint ``ft_sensor`` between link 6 and the tool carries PyBullet's joint F/T sensor. Its
reading is tared at reset (tool at rest, no contact), which removes the weight of the tool and tip exactly
as a real sensor's bias compensation does; the orientation is held constant, so the tare stays valid.
The tool's inertial force (0.25 kg times mm/s^2 accelerations at constant-velocity travel) is below
1 mN and is not compensated. The force is reported in plane coordinates as the force of the workpiece on
the tool. The sensor is enabled only for the last substep of a period, whose reading is the one reported:
an enabled sensor costs time at every substep and does not take part in the dynamics (readings and motion
are bit for bit those of a sensor enabled throughout, ``tests/test_bullet.py``).
"""

from __future__ import annotations

import itertools
import math
import time
import warnings

import numpy as np
from edgefollow.envs import puma560
from edgefollow.envs.backends import ContactCallback
from edgefollow.envs.constants import CONTROL_PERIOD_S
from edgefollow.envs.jit import machine_code, njit
from edgefollow.envs.quiet import quiet_native_output
from edgefollow.envs.render import display_connection, draw_force, force_rgb, project

with quiet_native_output():  # "pybullet build time: ..." on import
    import pybullet as p
    from pybullet_utils import bullet_client

Vec2 = tuple[float, float]

SUBSTEP_S = 0.002  # largest physics substep
GRAVITY_M_S2 = puma560.GRAVITY_M_S2
PLANE_ORIGIN_WORLD_M = (0.20, -0.52)  # world (x, y) of the plane origin; contours start near it
TIP_HEIGHT_M = 0.40  # world z of the tip centre, mid-height of the workpiece
WORKPIECE_HEIGHT_M = 0.02  # workpiece thickness, m
WORKPIECE_WIDTH_M = 0.03  # width of the rendered band behind the edge, m
TABLE_HALF_EXTENTS_M = (0.45, 0.45, 0.01)  # table top box, m
TABLE_CENTRE_OFFSET_M = (0.38, 0.0)  # table centre relative to the plane origin, m (clear of the pedestal)
TOOL_QUATERNION = (0.0, 1.0, 0.0, 0.0)  # (x, y, z, w): pi about world y, tool z axis pointing down
NOMINAL_Q_RAD = (0.0, 0.482, -3.302, 0.0, -0.322, 0.0)  # elbow up, wrist down; IK seed at reset
MIN_SINGULAR_VALUE = 0.05  # smallest allowed singular value of the 6x6 tip Jacobian (rows m/rad, rad/rad)
CONTOUR_POLYLINE_SPACING_M = 0.002  # sampling of a Contour object passed to reset
CONTOUR_CHECK_SPACING_M = 0.005  # contour resampling for the reachability/singularity check
IK_DAMPING = 1e-4  # damped least squares, (m, rad): negligible against MIN_SINGULAR_VALUE
IK_TOLERANCE = 1e-9  # IK convergence, norm of (position error m, orientation error rad)
IK_MAX_ITERATIONS = 100  # per target at reset
IK_MAX_STEP_RAD = 0.1  # largest joint update per IK iteration at reset
MAX_PHYSICS_CLIENTS = 1024  # PyBullet's client-table size (for connection counting)
SENSOR_SIGN = -1.0  # PyBullet reports the wrist's force on the tool (tool frame); the contact force opposes it
TIP_ORIGIN = (0.0, 0.0, 0.0)  # the Jacobian's point in the tip frame
ZEROS_6 = [0.0] * puma560.N_JOINTS  # joint velocities/accelerations for calculateJacobian (only positions matter)
# setJointMotorControlArray's velocity gains, passed positionally with the client id: PyBullet's default (1.0) for
# VELOCITY_CONTROL, whose motors ignore the target positions and position gains passed before them (ZEROS_6).
MOTOR_VELOCITY_GAINS = [1.0] * puma560.N_JOINTS
TABLE_RGBA = (0.55, 0.4, 0.25, 1.0)
TABLE_RGB_U8 = tuple(round(255 * c) for c in TABLE_RGBA[:3])  # render_rgb's background
WORKPIECE_RGBA = (0.3, 0.45, 0.7, 1.0)
UP_AXIS_Z = 2  # PyBullet camera up-axis index
RENDER_SIZE_PX = (640, 480)  # render_rgb's default (width, height)
# The camera looks at the tool tip from above at an angle, from -y (the free side of the built-in tasks' edges);
# the picture spans about 0.33 m x 0.25 m at the tip (m, degrees). The GUI window starts with the same view.
CAMERA = {"distance": 0.30, "yaw": -25.0, "pitch": -35.0, "fov_deg": 45.0, "near_m": 0.02, "far_m": 3.0}
FORCE_ARROW_M_PER_N = 0.006  # drawn length of the contact-force arrow, m per N (the bias force 12 N: 72 mm)
GUI_FORCE_LINE_WIDTH_PX = 5.0
GUI_TEXT_SIZE = 1.5  # PyBullet's debug-text scale
GUI_TEXT_OFFSET_M = 0.005  # height of the GUI's force value above the line's end (clear of the tool), m
# Replacing a debug item waits for the GUI's next frame: the force line and value are redrawn at most this
# often (s), so that the window keeps up with real time.
GUI_FORCE_REFRESH_S = 0.1


def load_puma560(client: bullet_client.BulletClient, tool_radius: float = puma560.TOOL_RADIUS_M) -> int:
    """Load the generated PUMA 560 URDF (inertias from the file, fixed base) and return its body id."""
    path = puma560.write_puma560_urdf(tool_radius=tool_radius)
    return int(client.loadURDF(str(path), useFixedBase=True, flags=p.URDF_USE_INERTIA_FROM_FILE))


@njit
def _pose_error(target: tuple, pos: tuple, orn: tuple) -> tuple[float, float, float, float, float, float]:
    """Tip pose error (world frame): ``target`` minus ``pos`` (m), then the rotation vector to the tool's orientation.

    The rotation vector (rad, small angle) takes the tip quaternion ``orn`` (x, y, z, w) to :data:`TOOL_QUATERNION`.
    """
    tx, ty, tz, tw = TOOL_QUATERNION
    cx, cy, cz, cw = -orn[0], -orn[1], -orn[2], orn[3]  # conjugate
    w = tw * cw - tx * cx - ty * cy - tz * cz
    s = 2.0 if w >= 0.0 else -2.0
    return (
        target[0] - pos[0],
        target[1] - pos[1],
        target[2] - pos[2],
        s * (tw * cx + tx * cw + ty * cz - tz * cy),
        s * (tw * cy - tx * cz + ty * cw + tz * cx),
        s * (tw * cz + tx * cy - ty * cx + tz * cw),
    )


@njit
def _square_newton_rates(linear: tuple, angular: tuple, pos: tuple, orn: tuple, target: tuple, period: float) -> tuple:
    """The square Newton step ``J dq = e`` (:func:`_pose_error`) as joint rates ``dq / period``, and its usability.

    ``linear`` and ``angular`` are PyBullet's tip Jacobian (3 x 6 each; rows m/rad, rad/rad). numba's
    ``np.linalg.solve`` is LAPACK ``dgesv`` from scipy's LAPACK (``scipy.linalg.cython_lapack``), the routine
    and library of ``scipy.linalg.lapack.dgesv``: the rates are bit for bit theirs. Returns ``(rates, usable)``:
    the six increments dq (rad) divided by ``period``, and False (rates zero) if J is singular (or not finite) or
    if the largest ``|dq|`` (as Python's ``max`` finds it) exceeds :data:`IK_MAX_STEP_RAD`.
    """
    jac, err = np.empty((6, 6)), np.empty(6)
    for i in range(3):
        for j in range(6):
            jac[i, j], jac[3 + i, j] = linear[i][j], angular[i][j]
    for i, e in enumerate(_pose_error(target, pos, orn)):
        err[i] = e
    try:
        dq = np.linalg.solve(jac, err)
    except Exception:  # numba's LinAlgError: dgesv's info > 0 (singular), or a NaN or inf entry
        return (0.0, 0.0, 0.0, 0.0, 0.0, 0.0), False
    largest = abs(dq[0])
    for d in dq[1:]:
        largest = abs(d) if abs(d) > largest else largest
    rates = (dq[0] / period, dq[1] / period, dq[2] / period, dq[3] / period, dq[4] / period, dq[5] / period)
    return rates, not largest > IK_MAX_STEP_RAD


#: Arguments of the types :func:`_square_newton_rates` is called with: PyBullet's tip Jacobian (3 x 6, twice), the tip
#: position (m) and quaternion, the world target (m), the period (s).
_JACOBIAN_EXAMPLE = ((0.0,) * puma560.N_JOINTS,) * 3
NEWTON_EXAMPLE = (_JACOBIAN_EXAMPLE, _JACOBIAN_EXAMPLE, (0.0,) * 3, (0.0,) * 4, (0.0,) * 3, 1.0)


def _jacobian_matrix(linear: tuple, angular: tuple) -> np.ndarray:
    """PyBullet's linear and angular tip Jacobian (3 x 6 each) as one 6 x 6 array (rows m/rad, rad/rad)."""
    return np.fromiter(itertools.chain(*linear, *angular), float, 36).reshape(6, 6)


def _resample(points: np.ndarray, spacing: float) -> np.ndarray:
    """Polyline points with extra points inserted so that no gap exceeds ``spacing`` (m)."""
    out = [points[:1]]
    for a, b in zip(points[:-1], points[1:], strict=True):
        n = max(1, math.ceil(float(np.linalg.norm(b - a)) / spacing))
        out.append(a + np.outer(np.arange(1, n + 1) / n, b - a))
    return np.concatenate(out)


def _band_mesh(points: np.ndarray) -> tuple[list[list[float]], list[int]]:
    """Vertices (m) and triangle indices of a band of width WORKPIECE_WIDTH_M on the left of the polyline."""
    tangents = np.gradient(points, axis=0)
    tangents /= np.maximum(np.linalg.norm(tangents, axis=1, keepdims=True), IK_TOLERANCE)
    inner = points + WORKPIECE_WIDTH_M * np.column_stack([-tangents[:, 1], tangents[:, 0]])
    vertices: list[list[float]] = []
    for (ex, ey), (ix, iy) in zip(points, inner, strict=True):
        vertices += [[ex, ey, 0.0], [ex, ey, WORKPIECE_HEIGHT_M], [ix, iy, WORKPIECE_HEIGHT_M], [ix, iy, 0.0]]
    indices: list[int] = []
    for i in range(len(points) - 1):
        a, b = 4 * i, 4 * (i + 1)
        for k in range(3):  # edge wall, top, back wall; both windings so no face is culled
            quad = (a + k, b + k, b + k + 1, a + k + 1)
            indices += [quad[0], quad[1], quad[2], quad[0], quad[2], quad[3]]
            indices += [quad[0], quad[2], quad[1], quad[0], quad[3], quad[2]]
    return vertices, indices


class PyBulletBackend:
    """PUMA 560 in PyBullet tracking Cartesian tip targets while feeling an analytic contact force.

    Coordinates are the workpiece plane's (x, y), m; the world position of a plane point is
    ``(x + PLANE_ORIGIN_WORLD_M[0], y + PLANE_ORIGIN_WORLD_M[1], TIP_HEIGHT_M)``. Forces are N. The
    default offset was chosen by scanning the contour check on a 25 mm grid: the whole rectangle
    x in [-0.10, 0.35] m, y in [-0.125, 0.20] m is accepted (the built-in tasks start at the origin and
    stay inside it); beyond, the arm nears a singularity or the end of its reach.

    Args:
        period: Control period, s (Yong's T = 0.028 s).
        substep: Largest physics substep, s; the period is split into ``ceil(period / substep)`` equal steps.
        tool_radius: Radius of the spherical tool tip, m.
        render: Open the PyBullet GUI instead of a headless (DIRECT) client. Where it cannot open (no
            reachable display, or another GUI in this process: PyBullet allows one), a ``UserWarning``
            says why and the client is headless; :attr:`gui` tells which.
    """

    name = "pybullet"

    def __init__(
        self,
        period: float = CONTROL_PERIOD_S,
        substep: float = SUBSTEP_S,
        tool_radius: float = puma560.TOOL_RADIUS_M,
        render: bool = False,
    ) -> None:
        for arg, value in (("period", period), ("substep", substep), ("tool_radius", tool_radius)):
            if not value > 0.0:
                raise ValueError(f"{arg}: expected a positive number (s or m), got {value!r}")
        if substep > period:
            raise ValueError(f"substep: expected at most period = {period} s, got {substep} s")
        self.period = float(period)
        self.n_substeps = math.ceil(period / substep - IK_TOLERANCE)
        with display_connection(render) as problem:  # held open through the GUI connect: see display_connection
            self.gui = render and self._gui_possible(problem)
            with quiet_native_output():  # the connect and solver banners ("argv[0]=", "switched solver", ...)
                self._c = bullet_client.BulletClient(connection_mode=p.GUI if self.gui else p.DIRECT)
                self._connected = True
                self._c.setTimeStep(self.period / self.n_substeps)
                self._c.setGravity(0.0, 0.0, -GRAVITY_M_S2)
                # The direct (Dantzig) LCP solve makes the velocity motors exact; iterative PGS leaves a gravity
                # creep of ~1e-3 rad/s at joint 5 with the default residual threshold (measured).
                self._c.setPhysicsEngineParameter(constraintSolverType=p.CONSTRAINT_SOLVER_LCP_DANTZIG)
        self._robot = load_puma560(self._c, tool_radius)
        # Nothing in the scene collides (the contact is analytic, self-collision is off): the arm's collision
        # shapes stay loaded but are filtered out of collision detection, which shortens each physics step.
        for link in range(-1, self._c.getNumJoints(self._robot)):
            self._c.setCollisionFilterGroupMask(self._robot, link, 0, 0)
        self._joints = list(range(puma560.N_JOINTS))
        names = [self._c.getJointInfo(self._robot, j)[1].decode() for j in range(self._c.getNumJoints(self._robot))]
        self._ft = names.index(puma560.FT_SENSOR_JOINT)
        self._tip = names.index(puma560.TIP_JOINT)
        # The F/T sensor is enabled only for the substep whose reading is reported (step, _tare).
        self._forces = list(puma560.TORQUE_LIMITS_NM)
        self._sensed = (False,) * (self.n_substeps - 1) + (True,)  # per substep: is its sensor reading reported
        self._newton_rates = machine_code(_square_newton_rates, *NEWTON_EXAMPLE)
        self._table: int | None = None  # GUI only: the camera paints the background in the table's colour
        self._workpiece: int | None = None
        self._scene_shown = False  # the visual bodies exist (built at the first render_rgb, at once with the GUI)
        self._points: np.ndarray | None = None  # the workpiece edge of the last reset, for the scene
        self._gui_items = {"line": -1, "text": -1}  # debug-item ids of the GUI's force arrow and value
        self._gui_shown_at = self._gui_drawn_at = -math.inf  # time.monotonic() of the last update, redraw; s
        self._bias = (0.0, 0.0, 0.0)
        self._state: tuple = ()
        # The calls of a period are PyBullet's module functions with this client's id passed positionally (the
        # last parameter of each): BulletClient.__getattr__ and a functools.partial with the physicsClientId
        # keyword both add to every call (docs/performance.md#design-measurements-behind-the-code).
        # tests/test_bullet.py checks that two backends stepped interleaved do not disturb each other.
        self._cid = self._c._client
        self._set_joints(np.array(NOMINAL_Q_RAD))
        if self.gui:
            self._c.configureDebugVisualizer(p.COV_ENABLE_GUI, 0)  # the scene alone, without the side panels
            self._build_table()
            self._scene_shown = True
            target = (*PLANE_ORIGIN_WORLD_M, TIP_HEIGHT_M)  # reset() then follows the tip
            self._c.resetDebugVisualizerCamera(CAMERA["distance"], CAMERA["yaw"], CAMERA["pitch"], target)

    # ------------------------------------------------------------------ public interface
    def reset(self, polyline: np.ndarray, tool_position: Vec2) -> None:
        """Build the workpiece from ``polyline`` and put the tool tip at rest at ``tool_position``.

        Args:
            polyline: (M, 2) contour points in plane coordinates, m; the workpiece lies on the left of
                the direction of travel. A ``Contour`` (anything with ``polyline(spacing)``) is sampled.
            tool_position: Initial tip position (x, y) in plane coordinates, m.

        Raises:
            ValueError: Malformed polyline, or a contour/tool point the arm cannot reach with the tool
                vertical, or a configuration on the way closer to a singularity than MIN_SINGULAR_VALUE.
        """
        if hasattr(polyline, "polyline"):  # an edgefollow Contour (the env and envs/sysid.py pass one)
            polyline = polyline.polyline(CONTOUR_POLYLINE_SPACING_M)
        points = np.asarray(polyline, dtype=float)
        if points.ndim != 2 or points.shape[1] != 2 or len(points) < 2 or not np.all(np.isfinite(points)):
            raise ValueError(f"polyline: expected a finite (M, 2) array with M >= 2 in m, got shape {points.shape}")
        q = self._solve_ik(tool_position, np.array(NOMINAL_Q_RAD), "tool_position")
        self._check_contour(points, q)
        self._set_joints(q)
        self._points = points
        if self._scene_shown:  # rebuild the workpiece now
            self._build_workpiece(points)
        self._tare()
        if self.gui:
            self.show_in_gui(None, 0.0)

    def step(self, target: Vec2, contact_force: ContactCallback) -> tuple[Vec2, Vec2]:
        """Advance one control period with the tip tracking ``target`` and feeling ``contact_force``.

        Args:
            target: Tip position at the end of the period, plane coordinates, m.
            contact_force: ``(x, y, vx, vy) -> (fx, fy)``: the force (N) of the workpiece on the tool at tip
                position (x, y) m moving with (vx, vy) m/s; evaluated every substep from the actual tip
                state and applied at the tip.

        Returns:
            (tip position m, sensor force N) at the end of the period, plane coordinates.
        """
        if not self._connected:
            raise RuntimeError("step: the backend is closed; create a new PyBulletBackend")
        ox, oy = PLANE_ORIGIN_WORLD_M
        robot, tip, ft, state, world, cid = self._robot, self._tip, self._ft, self._state, p.WORLD_FRAME, self._cid
        rates = self._newton_step((target[0] + ox, target[1] + oy, TIP_HEIGHT_M), self.period)
        p.setJointMotorControlArray(
            robot, self._joints, p.VELOCITY_CONTROL, ZEROS_6, rates, self._forces, ZEROS_6, MOTOR_VELOCITY_GAINS, cid
        )
        apply_force, enable_sensor = p.applyExternalForce, p.enableJointForceTorqueSensor
        step_simulation, link_state = p.stepSimulation, p.getLinkState
        for sensed in self._sensed:
            pos, vel = state[0], state[6]
            fx, fy = contact_force(pos[0] - ox, pos[1] - oy, vel[0], vel[1])
            apply_force(robot, tip, (fx, fy, 0.0), pos, world, cid)
            if sensed:  # an enabled F/T sensor costs time every substep; only the last one's reading is reported
                enable_sensor(robot, ft, 1, cid)
            step_simulation(cid)
            state = link_state(robot, tip, 1, 1, cid)  # with velocity and FK: the cached link state lags a substep
        self._state = state
        force = self._sensor_force()
        enable_sensor(robot, ft, 0, cid)
        return (state[0][0] - ox, state[0][1] - oy), force

    def tool_position(self) -> Vec2:
        """Current tip position in plane coordinates, m."""
        pos = self._state[0]
        return pos[0] - PLANE_ORIGIN_WORLD_M[0], pos[1] - PLANE_ORIGIN_WORLD_M[1]

    def render_rgb(
        self,
        width: int = RENDER_SIZE_PX[0],
        height: int = RENDER_SIZE_PX[1],
        force: Vec2 | None = None,
        bias_force: float | None = None,
    ) -> np.ndarray:
        """RGB image (uint8, height x width x 3) from the CPU tiny renderer (works headless).

        The camera (:data:`CAMERA`) looks at the tool tip. Reading the scene changes nothing in the simulation.

        Args:
            width: Image width, px.
            height: Image height, px.
            force: If given, the measured contact force (fx, fy) of the workpiece on the tool, plane
                coordinates, N, drawn as an arrow from the tip (:data:`FORCE_ARROW_M_PER_N`) with its value.
            bias_force: Desired force f_d, N, the middle of the arrow's colour scale (required with ``force``).

        Raises:
            ValueError: ``force`` without a positive ``bias_force``.
        """
        if not self._scene_shown:  # the first picture: build the scene
            self._scene_shown = True
            if self._points is not None:
                self._build_workpiece(self._points)
        tip = self._state[0]
        view = self._c.computeViewMatrixFromYawPitchRoll(
            tip, CAMERA["distance"], CAMERA["yaw"], CAMERA["pitch"], 0.0, UP_AXIS_Z
        )
        proj = self._c.computeProjectionMatrixFOV(CAMERA["fov_deg"], width / height, CAMERA["near_m"], CAMERA["far_m"])
        image, _, segmentation = self._c.getCameraImage(width, height, view, proj, renderer=p.ER_TINY_RENDERER)[2:]
        rgb = np.reshape(np.asarray(image, dtype=np.uint8), (height, width, 4))[:, :, :3].copy()
        # The table top fills the picture and would cost the tiny renderer more than the arm itself
        # (docs/performance.md#design-measurements-behind-the-code): its flat colour is painted on the
        # background pixels instead.
        rgb[np.reshape(np.asarray(segmentation), (height, width)) < 0] = TABLE_RGB_U8
        if force is None:
            return rgb
        if bias_force is None:
            raise ValueError("bias_force: expected the desired force in N (the colour scale) with force, got None")
        tip_px, head_px = project(view, proj, (width, height), [tip, self._arrow_head(tip, force)])
        return draw_force(rgb, tip_px, head_px, force, bias_force)

    def show_in_gui(self, force: Vec2 | None, bias_force: float) -> None:
        """GUI window (``render=True``): keep the camera on the tool tip and show the contact force.

        The camera keeps the distance, yaw and pitch the user set with the mouse; only its target follows
        the tip. Calls are paced to real time (one control period apart at most), so the window plays
        the episode at its own speed; the force is redrawn every :data:`GUI_FORCE_REFRESH_S`. Does nothing on
        a headless client.

        Args:
            force: Measured contact force (fx, fy) of the workpiece on the tool, plane coordinates, N, drawn
                as a debug line from the tip with its value; None draws nothing.
            bias_force: Desired force f_d, N, the middle of the line's colour scale.
        """
        if not self.gui:
            return
        tip = self._state[0]
        camera = self._c.getDebugVisualizerCamera()  # (..., yaw, pitch, distance, target)
        self._c.resetDebugVisualizerCamera(camera[10], camera[8], camera[9], tip)
        if force is not None and time.monotonic() >= self._gui_drawn_at + GUI_FORCE_REFRESH_S:
            self._gui_drawn_at = time.monotonic()
            magnitude = math.hypot(*force)
            colour = [c / 255.0 for c in force_rgb(magnitude, bias_force)]
            items, head = self._gui_items, self._arrow_head(tip, force)
            items["line"] = self._c.addUserDebugLine(
                tip, head, colour, GUI_FORCE_LINE_WIDTH_PX, replaceItemUniqueId=items["line"]
            )
            items["text"] = self._c.addUserDebugText(
                f"{magnitude:.2f} N",
                (head[0], head[1], head[2] + GUI_TEXT_OFFSET_M),
                colour,
                GUI_TEXT_SIZE,
                replaceItemUniqueId=items["text"],
            )
        time.sleep(max(0.0, self._gui_shown_at + self.period - time.monotonic()))
        self._gui_shown_at = time.monotonic()

    @staticmethod
    def _arrow_head(tip: tuple, force: Vec2) -> tuple[float, float, float]:
        """World point (m) of the force arrow's head: the tip plus the force at the drawing scale."""
        return (tip[0] + FORCE_ARROW_M_PER_N * force[0], tip[1] + FORCE_ARROW_M_PER_N * force[1], tip[2])

    @staticmethod
    def _gui_possible(problem: str | None) -> bool:
        """Whether the GUI can open, given the display's ``problem`` (None: none); if not, warn why."""
        if problem is None and any(
            p.getConnectionInfo(physicsClientId=i)["connectionMethod"] == p.GUI for i in range(MAX_PHYSICS_CLIENTS)
        ):
            problem = "another PyBullet GUI is open in this process (PyBullet allows one)"
        if problem is not None:
            warnings.warn(
                f"render: the PyBullet GUI cannot open ({problem}); running headless (DIRECT) instead and showing "
                "nothing. For a window, set DISPLAY to a running X server (e.g. run under xvfb-run); for pictures, "
                "use render_mode='rgb_array'.",
                UserWarning,
                stacklevel=3,
            )
        return problem is None

    def close(self) -> None:
        """Disconnect from PyBullet; calling it again does nothing."""
        if getattr(self, "_connected", False):
            self._connected = False
            with quiet_native_output():  # the GUI's threads report their shutdown
                self._c.disconnect()

    # ------------------------------------------------------------------ kinematics
    def _tip_error(self, target_world: tuple[float, float, float]) -> np.ndarray:
        """Measured tip pose error (m, rad) to the world target with the tool vertical (:func:`_pose_error`)."""
        return np.array(_pose_error(target_world, self._state[0], self._state[1]))

    def _jacobian(self, q: list[float]) -> np.ndarray:
        linear, angular = p.calculateJacobian(self._robot, self._tip, TIP_ORIGIN, q, ZEROS_6, ZEROS_6, self._cid)
        return _jacobian_matrix(linear, angular)

    def _newton_step(self, target_world: tuple[float, float, float], period: float = 1.0) -> tuple[float, ...]:
        """Joint increment (rad) taking the measured tip pose to the target pose (one Newton step), over ``period``.

        The square solve (compiled, LAPACK ``dgesv``: :func:`_square_newton_rates`) is used when the Jacobian is
        regular and the step is small; otherwise the damped least-squares step (NumPy). ``period`` (s) makes the
        increments joint velocities (rad/s); the default 1.0 leaves them the increments, bit for bit.
        """
        robot, cid, (pos, orn) = self._robot, self._cid, self._state[:2]
        q = [s[0] for s in p.getJointStates(robot, self._joints, cid)]
        linear, angular = p.calculateJacobian(robot, self._tip, TIP_ORIGIN, q, ZEROS_6, ZEROS_6, cid)
        # The shapes _newton_rates needs (NEWTON_EXAMPLE): PyBullet refuses q of another length than the arm's
        # 6 degrees of freedom, so its Jacobian is 3 x 6 twice; link states hold 3-vectors and quaternions.
        rates, usable = self._newton_rates(linear, angular, pos, orn, target_world, period)
        if usable:
            return rates
        jac, err = _jacobian_matrix(linear, angular), np.array(_pose_error(target_world, pos, orn))
        dq = jac.T @ np.linalg.solve(jac @ jac.T + IK_DAMPING**2 * np.eye(6), err)
        return tuple(d / period for d in dq.tolist())

    def _solve_ik(self, xy: Vec2 | np.ndarray, q0: np.ndarray, what: str) -> np.ndarray:
        """Iterate Newton steps from ``q0`` (rad) until the tip is at plane point ``xy`` (m), tool vertical."""
        (ox, oy), x, y = PLANE_ORIGIN_WORLD_M, float(xy[0]), float(xy[1])
        world = (x + ox, y + oy, TIP_HEIGHT_M)
        q = np.array(q0, dtype=float)
        for _ in range(IK_MAX_ITERATIONS):
            self._set_joints(q)
            if np.linalg.norm(self._tip_error(world)) < IK_TOLERANCE:
                break
            dq = np.array(self._newton_step(world))
            q += dq * min(1.0, IK_MAX_STEP_RAD / max(float(np.abs(dq).max()), IK_TOLERANCE))
        residual = float(np.linalg.norm(self._tip_error(world)))
        if residual > IK_TOLERANCE or not puma560.within_limits(q):
            raise ValueError(
                f"{what}: plane point ({x:.4f}, {y:.4f}) m is outside the PUMA 560's reachable workspace "
                f"with the tool vertical (IK residual {residual:.2e}); expected points near the plane "
                f"origin (world {PLANE_ORIGIN_WORLD_M} m), see the PyBulletBackend docstring"
            )
        return q

    def _check_contour(self, points: np.ndarray, q: np.ndarray) -> None:
        """Walk the IK along the resampled contour; raise ValueError if unreachable or near-singular."""
        for point in _resample(points, CONTOUR_CHECK_SPACING_M):
            q = self._solve_ik(point, q, "polyline")
            sigma = float(np.linalg.svd(self._jacobian(q.tolist()), compute_uv=False)[-1])
            if sigma < MIN_SINGULAR_VALUE:
                raise ValueError(
                    f"polyline: the arm is near a singularity at plane point ({point[0]:.4f}, {point[1]:.4f}) m "
                    f"(smallest Jacobian singular value {sigma:.3f}, expected >= {MIN_SINGULAR_VALUE}); "
                    "move the contour"
                )

    # ------------------------------------------------------------------ state and scene
    def _set_joints(self, q: np.ndarray) -> None:
        """Teleport the arm to ``q`` (rad) at rest and hold it there."""
        self._c.resetJointStatesMultiDof(
            self._robot, self._joints, [[float(v)] for v in q], targetVelocities=[[0.0]] * len(q)
        )
        self._c.setJointMotorControlArray(
            self._robot,
            self._joints,
            p.VELOCITY_CONTROL,
            targetVelocities=[0.0] * len(q),
            forces=self._forces,
        )
        self._state = self._c.getLinkState(self._robot, self._tip, computeLinkVelocity=1, computeForwardKinematics=1)

    def _tare(self) -> None:
        """Hold still for one period without contact and record the sensor bias (tool weight)."""
        self._bias = (0.0, 0.0, 0.0)
        for k in range(self.n_substeps):
            if k == self.n_substeps - 1:
                self._c.enableJointForceTorqueSensor(self._robot, self._ft, True)
            self._c.stepSimulation()
        self._state = self._c.getLinkState(self._robot, self._tip, computeLinkVelocity=1, computeForwardKinematics=1)
        self._bias = tuple(self._c.getJointState(self._robot, self._ft)[2][:3])
        self._c.enableJointForceTorqueSensor(self._robot, self._ft, False)

    def _sensor_force(self) -> Vec2:
        """Tared F/T sensor force, world frame -> plane (x, y), N (force of the workpiece on the tool)."""
        reading, (bx, by, bz) = p.getJointState(self._robot, self._ft, self._cid)[2], self._bias
        lx, ly, lz = reading[0] - bx, reading[1] - by, reading[2] - bz
        rot = p.getMatrixFromQuaternion(self._state[1])
        return (
            SENSOR_SIGN * (rot[0] * lx + rot[1] * ly + rot[2] * lz),
            SENSOR_SIGN * (rot[3] * lx + rot[4] * ly + rot[5] * lz),
        )

    def _build_table(self) -> None:
        half = TABLE_HALF_EXTENTS_M
        centre = (
            PLANE_ORIGIN_WORLD_M[0] + TABLE_CENTRE_OFFSET_M[0],
            PLANE_ORIGIN_WORLD_M[1] + TABLE_CENTRE_OFFSET_M[1],
            TIP_HEIGHT_M - WORKPIECE_HEIGHT_M / 2 - half[2],
        )
        shape = self._c.createVisualShape(p.GEOM_BOX, halfExtents=half, rgbaColor=TABLE_RGBA)
        self._table = self._c.createMultiBody(baseMass=0.0, baseVisualShapeIndex=shape, basePosition=centre)

    def _build_workpiece(self, points: np.ndarray) -> None:
        if self._workpiece is not None:
            self._c.removeBody(self._workpiece)
        vertices, indices = _band_mesh(points)
        shape = self._c.createVisualShape(p.GEOM_MESH, vertices=vertices, indices=indices, rgbaColor=WORKPIECE_RGBA)
        origin = (*PLANE_ORIGIN_WORLD_M, TIP_HEIGHT_M - WORKPIECE_HEIGHT_M / 2)
        self._workpiece = self._c.createMultiBody(baseMass=0.0, baseVisualShapeIndex=shape, basePosition=origin)
