"""The public test split (envs/test_split.py, EdgeFollow/Test-v0): fixed, outside Random's support, runnable."""

import math

import gymnasium as gym
import numpy as np
import pytest
from edgefollow.baselines import make_controller
from edgefollow.envs import ENV_IDS, TEST_ENV_ID, TEST_SPLIT_NAMES, TEST_SPLIT_VERSION
from edgefollow.envs.contours import Arc, Line, tool_pocket
from edgefollow.envs.tasks import WORKSPACE_ANNULUS, RandomContourSpec, make_contour
from edgefollow.envs.test_split import (
    TEST_SPLIT,
    contour_geometry,
    contour_problems,
    contour_sha256,
    draw_test_split,
    split_contour,
)
from edgefollow.envs.vector import EdgeFollowSB3VecEnv

from tests import helpers

#: SHA-256 of every contour's name and geometry (contour_sha256): the split v0 is fixed. A change here is a
#: new split version (TEST_SPLIT_VERSION), never an edit of v0.
SPLIT_V0_SHA256 = {
    "sharp_convex": "c197edbd76db821cef476db0482451f0e7e4115a722a95cc63e56f1df96e0ac5",
    "sharp_concave": "3efb7f85260e206e3d303aea5a48f64e8d32c6aaceb6a7e5f0da3cb80b159042",
    "small_radius": "d59a6bb3c5ee9a1e648df340429d4f02ca97e0ebdf0aaf21942dd5145a4a1bff",
    "wave": "c67e7d3cb290c85c82ee6d65ee317c16317eee4e78dfd08266bec66893ef273a",
    "zigzag": "4600b77fb6695c43cbe0f5c54d24cd9360d78ecd7f0bec0ce1fa4face52f3324",
    "castellated": "609421abbca3b3e6b917100427f1696fc67d1ae8b6dfded4ba4a52c050066d02",
    "mixed": "a618fa6cee98cda97e9a38b9fb34b2e7f904caed2e3ee5e18b4090213236fda5",
}

#: What puts each contour outside Random's support (computed by out_of_distribution, compared exactly).
FAMILIES = {
    "sharp_convex": {"sharp_convex_corner"},
    "sharp_concave": {"sharp_concave_corner"},
    "small_radius": {"small_radius", "smooth"},
    "wave": {"small_radius", "wide_sweep", "smooth"},
    "zigzag": {"close_corners"},
    "castellated": {"sharp_convex_corner", "sharp_concave_corner", "close_corners"},
    "mixed": {"sharp_convex_corner", "sharp_concave_corner", "small_radius", "wide_sweep", "close_corners"},
}


def out_of_distribution(contour) -> set[str]:
    """The features of ``contour`` that RandomContourSpec never draws (and "smooth": no corner at all)."""
    spec = RandomContourSpec()
    turns = np.array(contour.vertex_turns[1:-1])  # interior vertices
    sharp = np.abs(turns) > 1e-9
    found = set()
    if np.any(turns > spec.corner_range[1] + 1e-9):
        found.add("sharp_convex_corner")
    if np.any(turns < -spec.corner_range[1] - 1e-9):
        found.add("sharp_concave_corner")
    arcs = [p for p in contour.pieces if isinstance(p, Arc)]
    if any(a.radius < spec.radius_range[0] for a in arcs):
        found.add("small_radius")
    if any(a.length / a.radius > spec.arc_sweep_range[1] + 1e-9 for a in arcs):
        found.add("wide_sweep")
    corner_s = contour.starts[1:-1][sharp]
    if len(corner_s) > 1 and np.min(np.diff(corner_s)) < spec.straight_range[0]:
        found.add("close_corners")  # Random follows every corner by a straight of at least 15 mm
    if not sharp.any():
        found.add("smooth")
    return found


def _make(**kwargs):
    return gym.make(TEST_ENV_ID, backend="model", **kwargs)


def test_the_split_is_versioned_named_and_registered():
    assert TEST_SPLIT_VERSION == "v0"
    assert TEST_SPLIT_NAMES == tuple(SPLIT_V0_SHA256) == tuple(FAMILIES)
    assert TEST_ENV_ID == "EdgeFollow/Test-v0" and TEST_ENV_ID in ENV_IDS
    assert [c.name for c in helpers.split_contours()] == list(TEST_SPLIT_NAMES)
    assert [e.seed for e in TEST_SPLIT if e.seed is not None] == [17]  # only mixed is drawn, from seed 17


@pytest.mark.parametrize("name", TEST_SPLIT_NAMES)
def test_every_contour_is_fixed(name):
    contour = split_contour(name)
    assert contour_sha256(contour) == SPLIT_V0_SHA256[name]
    assert contour_sha256(make_contour("test", None, {"name": name})) == SPLIT_V0_SHA256[name]
    assert contour_geometry(contour) == contour_geometry(split_contour(name))  # rebuilt identically


def test_the_hash_sees_a_nanometre():
    contour = split_contour("sharp_convex")
    first = contour.pieces[0]
    moved = type(contour)([Line(first.start, first.tangent, first.length + 2e-9), *contour.pieces[1:]], contour.name)
    assert contour_sha256(moved) != contour_sha256(contour)


@pytest.mark.parametrize("name", TEST_SPLIT_NAMES)
def test_every_contour_is_outside_the_random_support(name):
    assert out_of_distribution(split_contour(name)) == FAMILIES[name]


@pytest.mark.parametrize("name", TEST_SPLIT_NAMES)
def test_every_contour_is_followable_and_in_the_workspace(name):
    contour = split_contour(name)
    assert contour_problems(contour) == []
    assert 0.15 <= contour.length <= 0.30
    pts = contour.polyline(1e-3)
    cx, cy, r_min, r_max = WORKSPACE_ANNULUS
    r = np.hypot(pts[:, 0] - cx, pts[:, 1] - cy)
    assert r_min <= r.min() and r.max() <= r_max
    assert contour.point(0.0) == (0.0, 0.0) and contour.tangent(0.0) == (1.0, 0.0)
    assert min(p.length for p in contour.pieces) >= 0.005  # the default tool radius
    assert tool_pocket(contour, 0.005) is None
    concave = [-t for t in contour.vertex_turns[1:-1] if t < 0.0]
    assert all(t < math.radians(90.0) for t in concave)  # interior angles above 90°: the tip fits


def test_the_unnamed_id_cycles_through_the_split_by_seed():
    env = gym.make(TEST_ENV_ID, backend="model")
    n = len(TEST_SPLIT_NAMES)
    for seed in (*range(2 * n), 10**6):
        env.reset(seed=seed)
        assert env.unwrapped.contour.name == TEST_SPLIT_NAMES[seed % n]
        assert env.unwrapped.task == "test"
    env.reset(seed=n - 1)
    env.reset()
    assert env.unwrapped.contour.name == TEST_SPLIT_NAMES[0]  # the next one, wrapping round
    env.reset()
    assert env.unwrapped.contour.name == TEST_SPLIT_NAMES[1]
    fresh = gym.make(TEST_ENV_ID, backend="model")
    fresh.reset()
    assert fresh.unwrapped.contour.name == TEST_SPLIT_NAMES[0]  # no seed ever given: the first


def test_a_named_contour_stays_whatever_the_seed():
    env = gym.make(TEST_ENV_ID, backend="model", contour_options={"name": "wave"})
    for seed in range(3):
        env.reset(seed=seed)
        assert contour_sha256(env.unwrapped.contour) == SPLIT_V0_SHA256["wave"]
    venv = gym.make_vec(TEST_ENV_ID, num_envs=2, backend="model", contour_options={"name": "zigzag"})
    obs, _ = venv.reset(seed=0)
    assert obs.shape == (2, 15)
    assert contour_sha256(venv.unwrapped.model.pool.contours[0]) == SPLIT_V0_SHA256["zigzag"]


@pytest.mark.parametrize(
    ("make", "error", "match"),
    [
        (lambda: _make(contour_options={"name": "wav"}), ValueError, r"name: .*Did you mean 'wave'"),
        (lambda: _make(contour_options={"name": 3}), ValueError, r"name: expected a test-split"),
        (lambda: _make(contour_options={"nmae": "wave"}), TypeError, r"Did you mean 'name'"),
        (lambda: _make(contour=[[0, 0], [0.1, 0]]), ValueError, r"contour: .*fixed test split"),
        (lambda: _make(task="tset"), ValueError, r"Did you mean 'test'"),
        (lambda: make_contour("test", None, {"name": "zig_zag"}), ValueError, r"Did you mean 'zigzag'"),
        (lambda: make_contour("tets"), ValueError, r"Did you mean 'test'"),
        (lambda: gym.make_vec(TEST_ENV_ID, num_envs=2, backend="model"), ValueError, r"contour_options=\{'name'"),
        (lambda: _make(tool_radius=0.015), ValueError, r"tool cannot enter|at least"),
    ],
)
def test_bad_arguments_are_clear_errors(make, error, match):
    with pytest.raises(error, match=match):
        make()


def test_make_contour_without_a_name_is_the_first():
    assert make_contour("test").name == TEST_SPLIT_NAMES[0]


def _standard_run(name: str, backend: str, steps: int | None, speed: float = 0.010) -> tuple[int, dict]:
    env = gym.make(TEST_ENV_ID, backend=backend, tangential_speed=speed, contour_options={"name": name})
    policy = make_controller("standard", env)
    obs, info = env.reset(seed=0)
    k = 0
    while steps is None or k < steps:
        obs, _, terminated, truncated, info = env.step(policy.predict(obs)[0])
        k += 1
        if terminated or truncated:
            break
    env.close()
    return k, info


@pytest.mark.parametrize("backend", ["model", "pybullet"])
@pytest.mark.parametrize("name", TEST_SPLIT_NAMES)
def test_every_contour_resets_and_steps_on_both_backends(name, backend):
    steps, info = _standard_run(name, backend, 40)
    assert steps == 40 and info["termination_reason"] == ""
    assert 5.0 < info["contact_force"] < 15.0  # pressing near f_d = 10 N on the lead-in


@pytest.mark.parametrize("name", TEST_SPLIT_NAMES)
def test_the_standard_controller_completes_every_contour_at_10_mm_s(name):
    _, info = _standard_run(name, "model", None)
    assert info["termination_reason"] == "success" and info["is_success"]


@pytest.mark.slow
@pytest.mark.parametrize("name", TEST_SPLIT_NAMES)
def test_the_standard_controller_completes_every_contour_at_10_mm_s_on_pybullet(name):
    _, info = _standard_run(name, "pybullet", None)
    assert info["termination_reason"] == "success" and info["is_success"]


def test_draw_test_split(tmp_path):
    path = draw_test_split(tmp_path / "split.png")
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_the_sb3_vecenv_runs_a_named_contour():
    venv = EdgeFollowSB3VecEnv(2, "straight", contour=split_contour("castellated"), seed=0, tangential_speed=0.01)
    obs = venv.reset()
    assert obs.shape == (2, 15)
    assert contour_sha256(venv.model.pool.contours[0]) == SPLIT_V0_SHA256["castellated"]
