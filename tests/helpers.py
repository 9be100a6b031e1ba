"""Helpers only the tests use: references and probes that the package itself does not need."""

from __future__ import annotations

import numpy as np
import scipy.linalg
from edgefollow.baselines.design import preview_shift_matrix
from edgefollow.baselines.plants import FloatArray, PlantModel
from edgefollow.envs.bullet import MAX_PHYSICS_CLIENTS, bullet_client, load_puma560, p, puma560, quiet_native_output
from edgefollow.envs.contours import Contour
from edgefollow.envs.puma560 import FLANGE_OFFSET_M, N_JOINTS, _homogeneous, dh_frames
from edgefollow.envs.test_split import TEST_SPLIT


def puma560_link_dynamics(tool_radius: float = puma560.TOOL_RADIUS_M) -> dict[str, tuple[float, tuple]]:
    """Load the URDF in a private client; return ``{link: (mass kg, local inertia diagonal kg m^2)}``."""
    with quiet_native_output():
        client = bullet_client.BulletClient(connection_mode=p.DIRECT)
    try:
        body = load_puma560(client, tool_radius)
        out = {}
        for j in range(client.getNumJoints(body)):
            info = client.getDynamicsInfo(body, j)
            out[client.getJointInfo(body, j)[12].decode()] = (info[0], tuple(info[2]))
        return out
    finally:
        client.disconnect()


def puma560_link_poses(q: np.ndarray, link: str = "tool") -> np.ndarray:
    """World pose (4x4, m) of a URDF link frame for joint angles ``q`` (rad), from PyBullet's kinematics."""
    with quiet_native_output():
        client = bullet_client.BulletClient(connection_mode=p.DIRECT)
    try:
        body = load_puma560(client)
        names = [client.getJointInfo(body, j)[12].decode() for j in range(client.getNumJoints(body))]
        for j, qj in enumerate(q):
            client.resetJointState(body, j, float(qj))
        state = client.getLinkState(body, names.index(link), computeForwardKinematics=1)
        pose = np.eye(4)
        pose[:3, :3] = np.reshape(client.getMatrixFromQuaternion(state[5]), (3, 3))
        pose[:3, 3] = state[4]
        return pose
    finally:
        client.disconnect()


def connected_clients() -> int:
    """Number of PyBullet clients currently connected in this process."""
    return sum(p.getConnectionInfo(physicsClientId=i)["isConnected"] for i in range(MAX_PHYSICS_CLIENTS))


def dh_forward_kinematics(q: np.ndarray | list[float], flange_offset: float = FLANGE_OFFSET_M) -> np.ndarray:
    """Pose of the tool flange in the base frame (on the floor, z up) from the DH table.

    Args:
        q: Joint angles, rad, shape (6,).
        flange_offset: Distance from the wrist centre (DH frame 6) to the flange along z6, m.

    Returns:
        4x4 homogeneous transform base -> flange (m).
    """
    q = np.asarray(q, dtype=float)
    if q.shape != (N_JOINTS,):
        raise ValueError(f"q: expected shape ({N_JOINTS},), got {q.shape}")
    return dh_frames(q)[-1] @ _homogeneous(np.eye(3), np.array([0.0, 0.0, flange_offset]))


def dh_jacobian(q: np.ndarray, tool_offset: float) -> np.ndarray:
    """Geometric Jacobian of a tool point in the base frame.

    Args:
        q: Joint angles, rad, shape (6,).
        tool_offset: Distance of the point beyond the wrist centre along z6, m.

    Returns:
        6x6 matrix; rows 0-2 linear velocity (m/rad), rows 3-5 angular velocity (rad/rad).
    """
    frames = dh_frames(q)
    point = frames[-1][:3, 3] + frames[-1][:3, 2] * tool_offset
    jac = np.empty((6, N_JOINTS))
    for i in range(N_JOINTS):
        z, o = frames[i][:3, 2], frames[i][:3, 3]
        jac[:3, i] = np.cross(z, point - o)
        jac[3:, i] = z
    return jac


def split_contours() -> list[Contour]:
    """Every contour of the split, in order."""
    return [entry.build() for entry in TEST_SPLIT]


def augmented_system(plant: PlantModel, preview_steps: int) -> tuple[FloatArray, FloatArray, FloatArray]:
    """A, B, C of the augmented system z = [x; x_p], e = C z (Yong eqs. 5-6)."""
    phi_t = preview_shift_matrix(preview_steps)
    m = phi_t.shape[0]
    a = scipy.linalg.block_diag(plant.Phi, phi_t)
    b = np.vstack([plant.Gamma, np.zeros((m, 1))])
    c = np.hstack([plant.H, -np.eye(1, m)])  # H̃ = [1 0 ... 0]
    return a, b, c
