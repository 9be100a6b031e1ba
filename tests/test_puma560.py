import subprocess
import sys

import numpy as np
import pytest
from edgefollow.envs import puma560

from tests import helpers

RNG_SEED = 560


def random_poses(n: int) -> np.ndarray:
    rng = np.random.default_rng(RNG_SEED)
    lower = np.array([link.qlim[0] for link in puma560.PUMA560_LINKS])
    upper = np.array([link.qlim[1] for link in puma560.PUMA560_LINKS])
    return rng.uniform(lower, upper, size=(n, puma560.N_JOINTS))


@pytest.mark.parametrize("index", range(puma560.N_JOINTS))
def test_link_inertia_is_physical(index: int) -> None:
    _, inertia = puma560.urdf_inertial(puma560.PUMA560_LINKS[index])
    moments = np.linalg.eigvalsh(inertia)
    assert moments.min() > 0.0
    assert moments.sum() - moments.max() >= moments.max()  # triangle inequality
    puma560.check_inertia(inertia, f"link{index + 1}")


@pytest.mark.parametrize(
    ("moments", "match"),
    [((0.066, 0.086, 0.0125), "triangle inequality"),  # the raw link-3 entry of the table
     ((0.1, -0.1, 0.1), "positive definite")],
)  # fmt: skip
def test_check_inertia_rejects_unphysical_tensors(moments: tuple[float, ...], match: str) -> None:
    with pytest.raises(ValueError, match=match):
        puma560.check_inertia(np.diag(moments), "link")


def test_urdf_inertia_is_rotated_into_urdf_frames() -> None:
    # link 3 has alpha = -pi/2: DH y and z swap, so the forearm-axis moment Izz lands on URDF y.
    com, inertia = puma560.urdf_inertial(puma560.PUMA560_LINKS[2])
    assert np.allclose(np.diag(inertia), [0.066, puma560.LINK3_IZZ_CORRECTED_KG_M2, 0.086])
    assert np.allclose(com, [0.0, 0.070, 0.15005 + 0.0141])


def test_urdf_loads_with_nonzero_inertias() -> None:
    dynamics = helpers.puma560_link_dynamics()
    expected = [f"link{i + 1}" for i in range(puma560.N_JOINTS)] + ["tool", puma560.TIP_LINK]
    assert list(dynamics) == expected
    for name, (mass, inertia) in dynamics.items():
        assert mass > 0.0, name
        assert min(inertia) > 0.0, name
    for i, link in enumerate(puma560.PUMA560_LINKS):
        assert dynamics[f"link{i + 1}"][0] == pytest.approx(link.mass)


@pytest.mark.parametrize("q", random_poses(6))
def test_pybullet_flange_matches_dh_forward_kinematics(q: np.ndarray) -> None:
    pose = helpers.puma560_link_poses(q, "tool")
    expected = helpers.dh_forward_kinematics(q)
    assert np.linalg.norm(pose[:3, 3] - expected[:3, 3]) < 1e-6
    assert np.abs(pose[:3, :3] - expected[:3, :3]).max() < 1e-6


def test_tip_is_tool_length_beyond_flange() -> None:
    q = random_poses(1)[0]
    flange, tip = helpers.puma560_link_poses(q, "tool"), helpers.puma560_link_poses(q, puma560.TIP_LINK)
    assert np.allclose(tip[:3, 3], flange[:3, 3] + puma560.TOOL_LENGTH_M * flange[:3, 2], atol=1e-6)


def test_dh_jacobian_matches_finite_differences() -> None:
    q, eps = random_poses(1)[0], 1e-7
    offset = puma560.FLANGE_OFFSET_M
    jac = helpers.dh_jacobian(q, offset)
    for i in range(puma560.N_JOINTS):
        dq = np.zeros(puma560.N_JOINTS)
        dq[i] = eps
        diff = (helpers.dh_forward_kinematics(q + dq) - helpers.dh_forward_kinematics(q - dq))[:3, 3] / (2 * eps)
        assert np.allclose(jac[:3, i], diff, atol=1e-6)


def test_dh_forward_kinematics_zero_pose() -> None:
    # q = 0: upper arm along x, forearm up, wrist offset d3 along -y (Corke's 'qz' pose).
    pose = helpers.dh_forward_kinematics(np.zeros(6))
    expected = [0.4318 + 0.0203, -0.15005, 0.672 + 0.4318 + puma560.FLANGE_OFFSET_M]
    assert np.allclose(pose[:3, 3], expected)
    with pytest.raises(ValueError, match="expected shape"):
        helpers.dh_forward_kinematics(np.zeros(5))


def test_urdf_cache_is_content_addressed(tmp_path) -> None:
    first = puma560.write_puma560_urdf(tmp_path)
    assert first == puma560.write_puma560_urdf(tmp_path)
    assert first != puma560.write_puma560_urdf(tmp_path, tool_radius=0.004)
    assert 'name="ft_sensor" type="fixed"' in first.read_text()
    with pytest.raises(ValueError, match="tool_radius"):
        puma560.puma560_urdf(tool_radius=0.2, tool_length=0.1)


def test_the_default_urdf_cache_cannot_shadow_the_package(tmp_path, monkeypatch) -> None:
    """Python started in the temp directory must still import the installed package, not the cache folder."""
    monkeypatch.setattr(puma560.tempfile, "gettempdir", lambda: str(tmp_path))
    path = puma560.write_puma560_urdf()
    assert path.parent == tmp_path / puma560.URDF_CACHE_DIR
    assert not puma560.URDF_CACHE_DIR.isidentifier()  # so `import` can never find it as a package
    out = subprocess.run(
        [sys.executable, "-c", "import edgefollow; print(edgefollow.__file__)"],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        check=True,
    )
    assert out.stdout.strip().endswith("__init__.py")
