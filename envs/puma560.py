"""PUMA 560 model: standard DH kinematics, rigid-body dynamics and a generated URDF.

Pure Python/numpy (no PyBullet import). The kinematic and inertial data are the standard-DH table of
robotics-toolbox-python, ``roboticstoolbox/models/DH/Puma560.py`` (MIT licence, P. Corke and J. Haviland),
which tabulates:

[1] B. Armstrong, O. Khatib, J. Burdick, "The explicit dynamic model and inertial parameters of the PUMA
    560 arm", Proc. IEEE ICRA 1986, pp. 510-518 (masses, COMs, inertias; Table 7 maximum joint torques).
[2] P. Corke, B. Armstrong-Hélouvry, "A search for consensus among model parameters reported for the
    PUMA 560 robot", Proc. IEEE ICRA 1994, pp. 1608-1613 (consensus kinematic and dynamic values).
[3] L.-C. T. Wang, C. C. Chen, "A combined optimization method for solving the inverse kinematics
    problem", IEEE Trans. Robot. Autom. 7(4), 1991 (joint limits).
[4] K. S. Fu, R. C. Gonzalez, C. S. G. Lee, "Robotics: Control, Sensing, Vision and Intelligence",
    McGraw-Hill 1987, Table 2.2 (d6 = 56.25 mm from the wrist centre to the tool flange).

Frames. DH frame i is attached to the distal end of link i: ``A_i = Rz(q_i) Tz(d_i) Tx(a_i) Rx(alpha_i)``.
A URDF joint rotates its child about the child's own z axis, so URDF link i is DH frame i-1 rotated by
q_i, and DH frame i sits at the constant offset ``Tz(d_i) Tx(a_i) Rx(alpha_i)`` in it. The table's COM
vectors and COM inertia tensors (DH frame i axes) are mapped into URDF link i by that offset.

Corrections to the table (both dynamically documented, both checked by :func:`check_inertia`):

* Link 1: [1] gives no mass and only the inertia about the joint-1 axis (0.35 kg m^2). Link 1 sits on
  the fixed base with its COM on the joint-1 axis, so its mass and transverse moments never enter the
  joint torques; nominal values that make the tensor physical are used.
* Link 3: the tabulated (0.066, 0.086, 0.0125) kg m^2 violates the triangle inequality
  (Ixx + Izz < Iyy), which no rigid body can; Izz (about the forearm axis) is raised just above the bound.

Motor armature (``Jm G^2``) and joint friction of [2] are not modelled; the simulated arm is driven by
stiff servos, the arm's closed-loop dynamics being Yong's G(z) upstream.
"""

from __future__ import annotations

import hashlib
import math
import os
import pathlib
import tempfile
from dataclasses import dataclass

import numpy as np

DEG = math.pi / 180.0  # rad per degree
GRAVITY_M_S2 = 9.81  # m/s^2

BASE_HEIGHT_M = 0.672  # mounting surface to shoulder axis, d1 of the table [2]
FLANGE_OFFSET_M = 0.05625  # wrist centre to tool flange along z6 [4]
TOOL_RADIUS_M = 0.005  # radius of the spherical tool tip
TOOL_LENGTH_M = 0.1  # tool flange to the centre of the tip sphere
TOOL_MASS_KG = 0.25  # F/T sensor plate + tool shaft (nominal)
TOOL_SHAFT_RADIUS_M = 0.008  # tool shaft radius (collision/visual)
SENSOR_RADIUS_M = 0.035  # wrist F/T sensor body radius (collision/visual)
SENSOR_THICKNESS_M = 0.02  # wrist F/T sensor body thickness
TIP_DENSITY_KG_M3 = 7850.0  # steel ball of the tool tip

LINK1_MASS_KG = 13.0  # nominal; dynamically irrelevant (COM on the fixed joint-1 axis), see docstring
LINK1_TRANSVERSE_INERTIA_KG_M2 = 0.18  # nominal Ixx = Izz, so that Ixx + Izz >= Iyy = 0.35
LINK3_IZZ_CORRECTED_KG_M2 = 0.021  # bound Iyy - Ixx = 0.020 of the table + 5 % so round-off cannot break it

ROUND_OFF = 1e-12  # |values| below this are written as 0 in the URDF (m, rad, kg m^2)
INERTIA_TOLERANCE_KG_M2 = 1e-12  # slack for round-off in the triangle-inequality check

TORQUE_LIMITS_NM = (97.6, 186.4, 89.4, 24.2, 20.1, 21.3)  # [1] Table 7, maximum joint torques
JOINT_VELOCITY_LIMIT_RAD_S = 3.0  # URDF velocity attribute (not enforced by the backend)


@dataclass(frozen=True)
class DHLink:
    """One revolute link in standard DH convention (SI units).

    Attributes:
        d: Link offset along z_{i-1}, m.
        a: Link length along x_i, m.
        alpha: Link twist about x_i, rad.
        mass: Link mass, kg.
        com: COM position in DH frame i, m.
        inertia: Principal moments (Ixx, Iyy, Izz) about the COM, DH frame i axes, kg m^2.
        qlim: Joint position limits (lower, upper), rad.
    """

    d: float
    a: float
    alpha: float
    mass: float
    com: tuple[float, float, float]
    inertia: tuple[float, float, float]
    qlim: tuple[float, float]


PUMA560_LINKS: tuple[DHLink, ...] = (
    DHLink(BASE_HEIGHT_M, 0.0, math.pi / 2, LINK1_MASS_KG, (0.0, 0.0, 0.0),
           (LINK1_TRANSVERSE_INERTIA_KG_M2, 0.35, LINK1_TRANSVERSE_INERTIA_KG_M2), (-160 * DEG, 160 * DEG)),
    DHLink(0.0, 0.4318, 0.0, 17.4, (-0.3638, 0.006, 0.2275), (0.13, 0.524, 0.539), (-45 * DEG, 225 * DEG)),
    DHLink(0.15005, 0.0203, -math.pi / 2, 4.8, (-0.0203, -0.0141, 0.070),
           (0.066, 0.086, LINK3_IZZ_CORRECTED_KG_M2), (-225 * DEG, 45 * DEG)),
    DHLink(0.4318, 0.0, math.pi / 2, 0.82, (0.0, 0.019, 0.0), (1.8e-3, 1.3e-3, 1.8e-3),
           (-110 * DEG, 170 * DEG)),
    DHLink(0.0, 0.0, -math.pi / 2, 0.34, (0.0, 0.0, 0.0), (0.3e-3, 0.4e-3, 0.3e-3), (-100 * DEG, 100 * DEG)),
    DHLink(0.0, 0.0, 0.0, 0.09, (0.0, 0.0, 0.032), (0.15e-3, 0.15e-3, 0.04e-3), (-266 * DEG, 266 * DEG)),
)  # fmt: skip
"""Standard DH and dynamics table [1]-[3] as tabulated in robotics-toolbox-python, with the two
corrections of the module docstring."""

N_JOINTS = len(PUMA560_LINKS)
JOINT_NAMES = tuple(f"joint{i + 1}" for i in range(N_JOINTS))
FT_SENSOR_JOINT = "ft_sensor"  # fixed joint wrist (link6) -> tool; PyBullet F/T sensor goes here
TIP_JOINT = "tool_tip"  # fixed joint tool -> tip (the tip link's COM is the sphere centre)
TIP_LINK = "tip"


# --------------------------------------------------------------------------- kinematics
def _rot_x(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def _homogeneous(rotation: np.ndarray, translation: np.ndarray) -> np.ndarray:
    t = np.eye(4)
    t[:3, :3] = rotation
    t[:3, 3] = translation
    return t


def link_offset(link: DHLink) -> np.ndarray:
    """Constant transform ``Tz(d) Tx(a) Rx(alpha)`` from URDF link i to DH frame i (4x4, m)."""
    return _homogeneous(_rot_x(link.alpha), np.array([link.a, 0.0, link.d]))


def dh_transform(link: DHLink, q: float) -> np.ndarray:
    """Standard DH link transform ``A_i = Rz(q) Tz(d) Tx(a) Rx(alpha)`` (4x4, m)."""
    c, s = math.cos(q), math.sin(q)
    rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    return _homogeneous(rz, np.zeros(3)) @ link_offset(link)


def dh_frames(q: np.ndarray) -> list[np.ndarray]:
    """Base -> DH frame i transforms for i = 0..6 (4x4, m)."""
    frames = [np.eye(4)]
    for link, qi in zip(PUMA560_LINKS, q, strict=True):
        frames.append(frames[-1] @ dh_transform(link, float(qi)))
    return frames


# --------------------------------------------------------------------------- inertia
def check_inertia(inertia: np.ndarray, name: str) -> None:
    """Raise ``ValueError`` unless an inertia tensor is physical.

    Args:
        inertia: 3x3 tensor about the COM, kg m^2; must be symmetric and positive definite, and its
            principal moments must satisfy the triangle inequality (PyBullet zeroes tensors that do not).
        name: Link name for the error message.
    """
    if not np.allclose(inertia, inertia.T, atol=INERTIA_TOLERANCE_KG_M2):
        raise ValueError(f"{name}: inertia tensor is not symmetric: {inertia.tolist()}")
    moments = np.linalg.eigvalsh(inertia)
    if moments[0] <= 0.0:
        raise ValueError(f"{name}: inertia must be positive definite, got principal moments {moments}")
    for k in range(3):
        others = moments.sum() - moments[k]
        if others + INERTIA_TOLERANCE_KG_M2 < moments[k]:
            raise ValueError(
                f"{name}: principal moments {moments} violate the triangle inequality "
                f"({others:.6g} < {moments[k]:.6g}); fix the table entry"
            )


def urdf_inertial(link: DHLink) -> tuple[np.ndarray, np.ndarray]:
    """COM position (m) and COM inertia tensor (kg m^2) of a DH link expressed in its URDF link frame."""
    offset = link_offset(link)
    com = offset[:3, :3] @ np.asarray(link.com) + offset[:3, 3]
    inertia = offset[:3, :3] @ np.diag(link.inertia) @ offset[:3, :3].T
    return com, inertia


def sphere_inertia(mass: float, radius: float) -> float:
    """Moment of inertia of a solid sphere about a diameter, kg m^2 (mass in kg, radius in m)."""
    return 0.4 * mass * radius**2


def cylinder_inertia(mass: float, radius: float, length: float) -> tuple[float, float]:
    """Solid cylinder along z: (transverse, axial) moments about the COM, kg m^2."""
    return mass * (3 * radius**2 + length**2) / 12.0, 0.5 * mass * radius**2


# --------------------------------------------------------------------------- URDF
@dataclass(frozen=True)
class Shape:
    """A primitive collision/visual shape in a URDF link frame.

    Attributes:
        kind: ``"capsule"``, ``"cylinder"`` or ``"sphere"`` (capsules and cylinders lie along local z).
        radius: Radius, m.
        length: Cylinder length or capsule length between the cap centres, m (unused for spheres).
        xyz: Shape centre in the link frame, m.
        rpy: Shape orientation (URDF roll-pitch-yaw), rad.
    """

    kind: str
    radius: float
    length: float
    xyz: tuple[float, float, float]
    rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)


ALONG_X = (0.0, math.pi / 2, 0.0)  # rpy turning a shape's z axis onto the link x axis
ALONG_Y = (math.pi / 2, 0.0, 0.0)  # rpy turning a shape's z axis onto the link y axis
PEDESTAL_TOP_M = 0.5  # height of the fixed pedestal, m
_A2, _D3, _A3, _D4 = (PUMA560_LINKS[1].a, PUMA560_LINKS[2].d, PUMA560_LINKS[2].a, PUMA560_LINKS[3].d)
_UPPER_ARM_Z_M = 0.2  # upper-arm beam offset along the shoulder axis (COM at 0.2275 m [2])
_TRUNK_LENGTH_M = BASE_HEIGHT_M + 0.05 - PEDESTAL_TOP_M

LINK_SHAPES: tuple[tuple[Shape, ...], ...] = (
    (Shape("cylinder", 0.09, _TRUNK_LENGTH_M, (0.0, 0.0, PEDESTAL_TOP_M + _TRUNK_LENGTH_M / 2)),),
    (Shape("capsule", 0.06, _A2, (_A2 / 2, 0.0, _UPPER_ARM_Z_M), ALONG_X),
     Shape("cylinder", 0.08, _UPPER_ARM_Z_M, (0.0, 0.0, _UPPER_ARM_Z_M / 2))),
    (Shape("capsule", 0.045, _D4 - 0.1, (_A3, (_D4 - 0.1) / 2, _D3), ALONG_Y),),
    (Shape("capsule", 0.04, 0.05, (0.0, 0.0, _D4 - 0.08)),),
    (Shape("capsule", 0.035, 0.05, (0.0, 0.0, 0.0)),),
    (Shape("cylinder", 0.03, FLANGE_OFFSET_M, (0.0, 0.0, FLANGE_OFFSET_M / 2)),),
)  # fmt: skip
"""Primitive shapes of links 1-6, URDF link frames (approximate PUMA 560 envelope, m)."""

PEDESTAL_SHAPE = Shape("cylinder", 0.1, PEDESTAL_TOP_M, (0.0, 0.0, PEDESTAL_TOP_M / 2))
PEDESTAL_MASS_KG = 30.0  # nominal; the base is fixed
# The base inertial frame is put at the base origin: PyBullet's IK expresses targets relative to it.


def rpy_from_matrix(rotation: np.ndarray) -> tuple[float, float, float]:
    """URDF roll-pitch-yaw (rad) of a rotation matrix ``R = Rz(yaw) Ry(pitch) Rx(roll)``."""
    roll = math.atan2(rotation[2, 1], rotation[2, 2])
    pitch = math.atan2(-rotation[2, 0], math.hypot(rotation[2, 1], rotation[2, 2]))
    yaw = math.atan2(rotation[1, 0], rotation[0, 0])
    return roll, pitch, yaw


def _f(values: tuple[float, ...] | np.ndarray) -> str:
    return " ".join(f"{_clean(float(v)):.9g}" for v in values)


def _clean(value: float) -> float:
    return 0.0 if abs(value) < ROUND_OFF else value


def _origin(xyz: tuple[float, ...] | np.ndarray, rpy: tuple[float, ...] = (0.0, 0.0, 0.0)) -> str:
    return f'<origin xyz="{_f(xyz)}" rpy="{_f(rpy)}"/>'


def _geometry(shape: Shape) -> str:
    if shape.kind == "sphere":
        return f'<sphere radius="{shape.radius:.9g}"/>'
    if shape.kind in ("capsule", "cylinder"):
        return f'<{shape.kind} radius="{shape.radius:.9g}" length="{shape.length:.9g}"/>'
    raise ValueError(f"shape.kind: expected 'capsule', 'cylinder' or 'sphere', got {shape.kind!r}")


def _inertial(name: str, mass: float, com: np.ndarray, inertia: np.ndarray) -> str:
    check_inertia(inertia, name)
    i = np.vectorize(_clean)(inertia)
    return (
        f'<inertial>{_origin(com)}<mass value="{mass:.9g}"/>'
        f'<inertia ixx="{i[0, 0]:.9g}" ixy="{i[0, 1]:.9g}" ixz="{i[0, 2]:.9g}" '
        f'iyy="{i[1, 1]:.9g}" iyz="{i[1, 2]:.9g}" izz="{i[2, 2]:.9g}"/></inertial>'
    )


def _link(name: str, inertial: str, shapes: tuple[Shape, ...], colour: str) -> str:
    body = [inertial]
    for s in shapes:
        geometry = f"{_origin(s.xyz, s.rpy)}<geometry>{_geometry(s)}</geometry>"
        body.append(f'<visual>{geometry}<material name="{colour}"/></visual>')
        body.append(f"<collision>{geometry}</collision>")
    return f'<link name="{name}">{"".join(body)}</link>'


def _joint(name: str, parent: str, child: str, offset: np.ndarray, index: int | None) -> str:
    xyz, rpy = offset[:3, 3], rpy_from_matrix(offset[:3, :3])
    if index is None:
        links = f'<parent link="{parent}"/><child link="{child}"/>'
        return f'<joint name="{name}" type="fixed">{links}{_origin(xyz, rpy)}</joint>'
    lower, upper = PUMA560_LINKS[index].qlim
    return (
        f'<joint name="{name}" type="revolute"><parent link="{parent}"/><child link="{child}"/>'
        f'{_origin(xyz, rpy)}<axis xyz="0 0 1"/><limit lower="{lower:.9g}" upper="{upper:.9g}" '
        f'effort="{TORQUE_LIMITS_NM[index]:.9g}" velocity="{JOINT_VELOCITY_LIMIT_RAD_S:.9g}"/></joint>'
    )


def _tool_links(tool_radius: float, tool_length: float) -> list[str]:
    transverse, axial = cylinder_inertia(TOOL_MASS_KG, TOOL_SHAFT_RADIUS_M, tool_length)
    shaft_length = tool_length - SENSOR_THICKNESS_M
    tool_shapes = (
        Shape("cylinder", SENSOR_RADIUS_M, SENSOR_THICKNESS_M, (0.0, 0.0, SENSOR_THICKNESS_M / 2)),
        Shape("cylinder", TOOL_SHAFT_RADIUS_M, shaft_length, (0.0, 0.0, SENSOR_THICKNESS_M + shaft_length / 2)),
    )
    tool_inertial = _inertial(
        "tool", TOOL_MASS_KG, np.array([0.0, 0.0, tool_length / 2]), np.diag([transverse, transverse, axial])
    )
    tip_mass = TIP_DENSITY_KG_M3 * 4.0 / 3.0 * math.pi * tool_radius**3
    tip_inertial = _inertial(TIP_LINK, tip_mass, np.zeros(3), np.eye(3) * sphere_inertia(tip_mass, tool_radius))
    flange = link_offset(PUMA560_LINKS[-1]) @ _homogeneous(np.eye(3), np.array([0.0, 0.0, FLANGE_OFFSET_M]))
    tip = _homogeneous(np.eye(3), np.array([0.0, 0.0, tool_length]))
    return [
        _joint(FT_SENSOR_JOINT, f"link{N_JOINTS}", "tool", flange, None),
        _link("tool", tool_inertial, tool_shapes, "grey"),
        _joint(TIP_JOINT, "tool", TIP_LINK, tip, None),
        _link(TIP_LINK, tip_inertial, (Shape("sphere", tool_radius, 0.0, (0.0, 0.0, 0.0)),), "red"),
    ]


def puma560_urdf(tool_radius: float = TOOL_RADIUS_M, tool_length: float = TOOL_LENGTH_M) -> str:
    """URDF of the PUMA 560 with a wrist F/T sensor joint and a spherical tool tip.

    Links: ``base_link`` (pedestal, frame = DH frame 0 on the floor), ``link1``..``link6`` (revolute
    ``joint1``..``joint6``), ``tool`` (flange frame, fixed joint ``ft_sensor``), ``tip`` (sphere centre,
    fixed joint ``tool_tip``).

    Args:
        tool_radius: Radius of the tip sphere, m.
        tool_length: Distance from the tool flange to the centre of the tip sphere, m.

    Returns:
        The URDF document.
    """
    if not 0.0 < tool_radius < tool_length:
        raise ValueError(f"expected 0 < tool_radius < tool_length, got {tool_radius} and {tool_length} m")
    ped = PEDESTAL_SHAPE
    ped_transverse, ped_axial = cylinder_inertia(PEDESTAL_MASS_KG, ped.radius, ped.length)
    parts = [
        '<?xml version="1.0"?><robot name="puma560">',
        '<material name="grey"><color rgba="0.7 0.7 0.72 1"/></material>',
        '<material name="red"><color rgba="0.85 0.1 0.1 1"/></material>',
        _link("base_link", _inertial("base_link", PEDESTAL_MASS_KG, np.zeros(3),
                                     np.diag([ped_transverse, ped_transverse, ped_axial])), (ped,), "grey"),
    ]  # fmt: skip
    offset = np.eye(4)  # joint 1 is at the base origin
    for i, link in enumerate(PUMA560_LINKS):
        name = f"link{i + 1}"
        com, inertia = urdf_inertial(link)
        parts.append(_joint(JOINT_NAMES[i], "base_link" if i == 0 else f"link{i}", name, offset, i))
        parts.append(_link(name, _inertial(name, link.mass, com, inertia), LINK_SHAPES[i], "grey"))
        offset = link_offset(link)
    parts += _tool_links(tool_radius, tool_length)
    parts.append("</robot>")
    return "\n".join(parts)


#: The URDF cache's folder in the system temp directory. Not an identifier: a folder named ``edgefollow`` there
#: would be imported as a namespace package, instead of the installed one, by Python started in that directory.
URDF_CACHE_DIR = "edgefollow-urdf"


def write_puma560_urdf(
    directory: str | os.PathLike[str] | None = None,
    tool_radius: float = TOOL_RADIUS_M,
    tool_length: float = TOOL_LENGTH_M,
) -> pathlib.Path:
    """Write :func:`puma560_urdf` to a content-addressed cache file and return its path.

    The write is atomic (temporary file + rename), so concurrent processes can share the cache.

    Args:
        directory: Cache directory; default ``<system temp>/edgefollow-urdf`` (:data:`URDF_CACHE_DIR`).
        tool_radius: Radius of the tip sphere, m.
        tool_length: Flange to tip-centre distance, m.
    """
    text = puma560_urdf(tool_radius, tool_length)
    folder = pathlib.Path(directory) if directory is not None else pathlib.Path(tempfile.gettempdir()) / URDF_CACHE_DIR
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"puma560_{hashlib.sha256(text.encode()).hexdigest()[:16]}.urdf"
    if not path.exists():
        fd, tmp = tempfile.mkstemp(dir=folder, suffix=".urdf.tmp")
        with os.fdopen(fd, "w") as handle:
            handle.write(text)
        os.replace(tmp, path)
    return path


# --------------------------------------------------------------------------- differential kinematics
def within_limits(q: np.ndarray) -> bool:
    """True if every joint angle (rad) lies within its table limits."""
    return all(link.qlim[0] <= qi <= link.qlim[1] for link, qi in zip(PUMA560_LINKS, q, strict=True))
