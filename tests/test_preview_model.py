"""The two preview models of docs/design.md §2: the paper's geometry window (default) and the path window."""

from __future__ import annotations

import json
import math
import pathlib

import gymnasium as gym
import numpy as np
import pytest
from edgefollow.baselines import make_controller
from edgefollow.envs import ENV_IDS
from edgefollow.envs.config import PREVIEW_MODELS
from edgefollow.envs.contours import Arc, Line
from edgefollow.envs.edge_env import EdgeFollowEnv
from edgefollow.envs.observation import ObservationLayout
from edgefollow.envs.vector import EdgeFollowVectorEnv

from .conftest import LeadCompensator

ZERO_TOL_N = 1e-9
CLOSED_FORM_TOL_N = 1e-6
#: Probes whose clearance to a face is within this (m) of touching are not judged (rounding at touch-down).
TOUCH_MARGIN_M = 1e-7


def window(obs: np.ndarray, config) -> np.ndarray:
    return ObservationLayout(config.preview_steps, config.history).split(np.asarray(obs))["preview"]


def test_geometry_is_the_default_and_path_is_an_option() -> None:
    assert PREVIEW_MODELS == ("geometry", "path")
    assert EdgeFollowEnv(backend="model").config.preview_model == "geometry"
    assert EdgeFollowEnv(backend="model", preview_model="path").config.preview_model == "path"


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_unknown_preview_model_is_a_did_you_mean_error(env_id: str) -> None:
    with pytest.raises(ValueError, match=r"preview_model: expected one of .*'geometry'.*Did you mean 'geometry'"):
        gym.make(env_id, backend="model", preview_model="geometri")


@pytest.mark.parametrize("friction", [0.0, 0.07, 0.2])
@pytest.mark.parametrize("speed", [0.015, 0.06, 0.2])
@pytest.mark.parametrize("backend", ["model", "batched", "pybullet"])
def test_geometry_window_is_zero_on_a_straight_edge(backend: str, friction: float, speed: float) -> None:
    kwargs = {"friction": friction, "tangential_speed": speed}
    steps = 40 if backend == "pybullet" else 200
    if backend == "batched":
        env = EdgeFollowVectorEnv(num_envs=3, task="straight", **kwargs)
        policy = make_controller("fdp", env)
        obs, _ = env.reset(seed=1)
        cfg = env.model.config
    else:
        env = EdgeFollowEnv(task="straight", backend=backend, **kwargs)
        policy = make_controller("fdp", env)
        obs, _ = env.reset(seed=1)
        cfg = env.config
    # judged while the farthest probe's sphere stays on the edge (it ends 150 mm on; nothing lies beyond)
    end = 0.15 - cfg.preview_steps * speed * cfg.period - cfg.tool_radius
    seen = [window(obs, cfg)]
    for _ in range(steps):
        obs, _, terminated, _, info = env.step(policy.predict(obs)[0])
        inside = np.atleast_1d(info["arc_length"]) < end
        seen.append(window(obs, cfg)[inside] if backend == "batched" else window(obs, cfg) * inside[0])
        if backend != "batched" and terminated:  # (the batched env resets by itself)
            break
    env.close()
    assert np.max(np.abs(np.concatenate([np.atleast_2d(w) for w in seen]))) < ZERO_TOL_N


def test_path_window_shows_the_friction_drift_on_a_straight_edge() -> None:
    env = EdgeFollowEnv(
        task="straight", backend="model", preview_model="path", tangential_speed=0.06, force_noise_std=0.0
    )
    policy = make_controller("standard", env)
    obs, _ = env.reset(seed=0)
    for _ in range(60):
        obs, *_ = env.step(policy.predict(obs)[0])
    drift = window(obs, env.config)
    # the frame is tilted by atan(mu): each period's travel along its tangent leaves the edge by
    # v_d T sin(atan mu) = v_d T mu / sqrt(1 + mu^2)
    mu = env.config.friction
    per_step = env.config.stiffness * 0.06 * env.config.period * mu / math.sqrt(1.0 + mu * mu)
    np.testing.assert_allclose(np.diff(np.concatenate([[0.0], drift])), per_step, rtol=1e-4)


def _run_with_lead(env: EdgeFollowEnv, steps: int, seed: int = 0):
    controller = LeadCompensator(env.config.max_normal_speed)
    obs, _ = env.reset(seed=seed)
    for _ in range(steps):
        obs, _, terminated, truncated, _ = env.step(controller(obs)[0])
        if terminated or truncated:
            return
        yield obs


def test_geometry_window_on_a_convex_arc_is_the_rolling_closed_form() -> None:
    """On an arc of radius R the tip's centre is at ρ = |c - C| ≈ R + r - δ from the arc centre C; moving
    a along the tangent puts it at sqrt(ρ² + a²), so x_p(k+i) = K_t (sqrt(ρ² + (i v_d T)²) - ρ)."""
    env = EdgeFollowEnv(task="curved", backend="model", tangential_speed=0.03, force_noise_std=0.0)
    (arc_index, arc), *_ = [(j, p) for j, p in enumerate(env.contour.pieces) if isinstance(p, Arc)]
    start = sum(p.length for p in env.contour.pieces[:arc_index])
    a_step = 0.03 * env.config.period
    judged = 0
    for _ in _run_with_lead(env, 2000):
        s = env.arc_length
        if not (start < s and s + env.config.preview_steps * a_step < start + arc.length):
            continue
        rho = math.hypot(env.tool[0] - arc.center[0], env.tool[1] - arc.center[1])
        k, n_p = env.config.preview_gain, env.config.preview_steps
        expected = [k * (math.hypot(rho, i * a_step) - rho) for i in range(1, n_p + 1)]
        np.testing.assert_allclose(env.preview(), expected, rtol=0.0, atol=CLOSED_FORM_TOL_N)
        judged += 1
    assert judged > 50


def _face(line: Line) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A line's start, unit tangent and outward normal (tangent rotated by -90°)."""
    t = np.array(line.tangent)
    return np.array(line.start), t, np.array([t[1], -t[0]])


def test_geometry_window_meets_the_concave_corner_where_the_sphere_meets_the_second_face() -> None:
    """Step's corner: until the probe's sphere reaches face 2, the engagement along face 1 is unchanged
    (x_p = 0); from then on it is the two-face resultant, x_p = K_t (δ1 - |δ1 n1 + δ2 n2|), with
    δj = r - (q - V)·nj the penetration of face j at the probe centre q."""
    env = EdgeFollowEnv(task="step", backend="model", tangential_speed=0.02, force_noise_std=0.0)
    first, second = env.contour.pieces[:2]
    vertex, t1, n1 = _face(first)
    vertex = vertex + t1 * first.length
    _, t2, n2 = _face(second)
    r, a_step, k = env.config.tool_radius, 0.02 * env.config.period, env.config.preview_gain
    onsets = 0
    for _ in _run_with_lead(env, 2000):
        c = np.array(env.tool)
        if env._hint != 0 or (c - vertex) @ t1 > -r:  # on face 1, the sphere not yet past the corner
            continue
        values, expected, judged = env.preview(), [], True
        delta1_now = r - (c - vertex) @ n1
        for i in range(1, env.config.preview_steps + 1):
            q = c + i * a_step * t1
            d1, d2 = r - (q - vertex) @ n1, r - (q - vertex) @ n2
            if abs(d2) < TOUCH_MARGIN_M or (q - vertex) @ t1 > 0.0 or (d2 > 0.0 and (q - vertex) @ t2 < 0.0):
                judged = False
            expected.append(0.0 if d2 <= 0.0 else k * (delta1_now - np.hypot(*(d1 * n1 + d2 * n2))))
        if not judged:
            continue
        np.testing.assert_allclose(values, expected, rtol=0.0, atol=CLOSED_FORM_TOL_N)
        onsets += any(e != 0.0 for e in expected) and expected[0] == 0.0
    assert onsets > 0  # the onset of the second face was inside the judged window


@pytest.mark.parametrize("model", PREVIEW_MODELS)
@pytest.mark.parametrize("task", ["straight", "step", "curved", "random"])
def test_preview_is_the_engagement_difference_along_the_models_tangent(task: str, model: str) -> None:
    """x_p(k+i) = K_t (p(c) - p(c + i v_d T t)), every engagement afresh; t from the model's normal."""
    env = EdgeFollowEnv(task=task, backend="model", preview_model=model)
    controller = LeadCompensator(env.config.max_normal_speed)
    obs, _ = env.reset(seed=4)
    step = env.speed * env.config.period
    for _ in range(300):
        obs, _, terminated, truncated, _ = env.step(controller(obs)[0])
        if terminated or truncated:
            obs, _ = env.reset()
            controller = LeadCompensator(env.config.max_normal_speed)
            step = env.speed * env.config.period
        (x, y), law, contour = env.tool, env.law, env.contour
        nx, ny = env._frame if model == "path" else env.edge_normal()
        hints = contour.indices_ahead(env.arc_length, step, env.config.preview_steps, env._hint)
        now = law.engagement(contour, x, y, env._hint)
        expected = [
            env.config.preview_gain * (now - law.engagement(contour, x - i * step * ny, y + i * step * nx, h))
            for i, h in enumerate(hints, 1)
        ]
        np.testing.assert_array_equal(window(obs, env.config), np.float32(expected))


def test_edge_normal_is_the_frictionless_contact_normal() -> None:
    """On a face: its normal; at a convex vertex: radial from the vertex; at a concave corner with both faces
    touched: the penetration-weighted blend of the two normals; out of contact: from the closest point."""
    env = EdgeFollowEnv(task="step", backend="model", contour_options={"corner": "convex"}, force_noise_std=0.0)
    env.reset(seed=0)
    np.testing.assert_allclose(env.edge_normal(), env.contour.normal(env.arc_length), atol=1e-15)
    (_, _, n1), (_, _, n2) = _face(env.contour.pieces[0]), _face(env.contour.pieces[1])
    vertex = np.array(env.contour.vertex(1))
    radial = (n1 + n2) / np.linalg.norm(n1 + n2)  # inside the vertex's Voronoi region
    env.tool, env._hint = tuple(vertex + 0.004 * radial), 1
    np.testing.assert_allclose(env.edge_normal(), radial, atol=1e-12)
    env.tool = tuple(vertex + 0.008 * radial)  # out of contact: from the closest point
    env._contact_point, env._frame = tuple(vertex), tuple(radial)
    np.testing.assert_allclose(env.edge_normal(), radial, atol=1e-12)
    concave = EdgeFollowEnv(task="step", backend="model", force_noise_std=0.0)
    concave.reset(seed=0)
    (_, _, m1), (_, _, m2) = _face(concave.contour.pieces[0]), _face(concave.contour.pieces[1])
    corner = np.array(concave.contour.vertex(1))
    centre = corner + 0.0045 * (m1 + m2) / np.linalg.norm(m1 + m2)  # pressed into both faces
    d1, d2 = 0.005 - (centre - corner) @ m1, 0.005 - (centre - corner) @ m2
    assert d1 > 0 and d2 > 0
    concave.tool, concave._hint = tuple(centre), 0
    blend = d1 * m1 + d2 * m2
    np.testing.assert_allclose(concave.edge_normal(), blend / np.linalg.norm(blend), atol=1e-12)


@pytest.mark.parametrize("task", ["step", "curved", "random"])
def test_batched_geometry_window_equals_the_single_env(task: str) -> None:
    kwargs = {"force_noise_std": 0.0, "tangential_speed": 0.025}
    single = EdgeFollowEnv(backend="model", task=task, **kwargs)
    vec = EdgeFollowVectorEnv(num_envs=2, task=task, **kwargs)
    o1, _ = single.reset(seed=0)
    o2, _ = vec.reset(seed=0)
    if task == "random":  # the batched pool differs from the single env's draws: give both the same contour
        single = EdgeFollowEnv(backend="model", task=task, contour=vec.model.pool.contours[vec.model.cid[0]], **kwargs)
        o1, _ = single.reset(seed=0)
        vec = EdgeFollowVectorEnv(num_envs=1, task=task, contour=single.contour, **kwargs)
        o2, _ = vec.reset(seed=0)
    c1, c2 = LeadCompensator(), LeadCompensator(n=len(o2))
    nonzero = 0
    for _ in range(1500):
        np.testing.assert_allclose(o2[0], o1, rtol=1e-5, atol=1e-5)
        nonzero += bool(np.any(window(o1, single.config) != 0.0))
        o1, _, t1, tr1, _ = single.step(c1(o1)[0])
        o2, _, t2, tr2, _ = vec.step(c2(o2))
        if t1 or tr1:
            break
    assert nonzero > 10


def _trace_hash(arrays) -> str:
    import hashlib

    digest = hashlib.sha256()
    for a in arrays:
        digest.update(np.ascontiguousarray(a).tobytes())
    return digest.hexdigest()[:16]


RECORDED = json.loads((pathlib.Path(__file__).parent / "data" / "path_trace_hashes.json").read_text())


@pytest.mark.parametrize("key", [k for k in RECORDED if not k.startswith("_")])
def test_path_window_reproduces_the_former_traces_bit_for_bit(key: str) -> None:
    """``preview_model="path"`` is the window of the releases before it (hashes recorded before it existed)."""
    task, kind, *rest = key.split("/")
    if kind == "batched":
        env = gym.make_vec(
            f"EdgeFollow/{task}-v0",
            num_envs=16,
            backend="model",
            tangential_speed_range=(0.015, 0.12),
            preview_model="path",
        )
        policy = make_controller("fdp", env)
        obs, _ = env.reset(seed=5)
        record = [obs]
        for _ in range(300):
            obs, reward, *_ = env.step(policy.predict(obs)[0])
            record += [obs, reward]
    else:
        speed, _ = rest
        env = gym.make(f"EdgeFollow/{task}-v0", backend="model", tangential_speed=float(speed), preview_model="path")
        policy = make_controller(kind, env)
        obs, _ = env.reset(seed=3)
        record = [obs]
        for _ in range(10000):
            obs, reward, terminated, truncated, info = env.step(policy.predict(obs)[0])
            record += [obs, np.array([reward, info["contact_force"]])]
            if terminated or truncated:
                break
    env.close()
    assert _trace_hash(record) == RECORDED[key]
