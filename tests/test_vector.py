"""The batched model backend equals the single env step by step."""

import gymnasium as gym
import numpy as np
import pytest
from edgefollow.envs import ENV_IDS, TEST_ENV_ID
from edgefollow.envs.bank import ContourBank
from edgefollow.envs.contact import ContactLaw
from edgefollow.envs.edge_env import EdgeFollowEnv
from edgefollow.envs.tasks import make_contour, polyline_contour, random_contour
from edgefollow.envs.vector import EdgeFollowSB3VecEnv, EdgeFollowVectorEnv

from .conftest import LeadCompensator


@pytest.mark.parametrize("task", ["straight", "step", "curved"])
@pytest.mark.parametrize("start", ["contact", "approach"])
def test_batched_equals_single_env(task, start):
    kwargs = {"force_noise_std": 0.0, "tangential_speed": 0.025, "start": start}
    single = EdgeFollowEnv(backend="model", task=task, **kwargs)
    vec = EdgeFollowVectorEnv(num_envs=2, task=task, **kwargs)
    o1, _ = single.reset(seed=0)
    o2, _ = vec.reset(seed=0)
    c1, c2 = LeadCompensator(), LeadCompensator(n=2)
    for _ in range(2000):
        np.testing.assert_allclose(o2[0], o1, rtol=1e-5, atol=1e-5)
        np.testing.assert_array_equal(o2[0], o2[1])
        o1, r1, t1, tr1, i1 = single.step(c1(o1)[0])
        o2, r2, t2, tr2, i2 = vec.step(c2(o2))
        assert r2[0] == pytest.approx(r1, abs=1e-9)
        assert i2["contact_force"][0] == pytest.approx(i1["contact_force"], abs=1e-7)
        assert (t2[0], tr2[0]) == (t1, tr1)
        if t1 or tr1:
            assert i2["termination_reason"][0] == i1["termination_reason"] == "success"
            np.testing.assert_allclose(i2["final_obs"][0], o1, rtol=1e-5, atol=1e-5)
            break
    else:
        pytest.fail("episode did not end")


def test_bank_geometry_matches_scalar_contour():
    fine = np.arange(0.0, 0.1, 0.0007)  # a straight edge in pieces shorter than the tool radius
    contours = [random_contour(np.random.default_rng(s)) for s in range(5)]
    contours.append(polyline_contour(np.column_stack([fine * np.cos(0.3), fine * np.sin(0.3)])))
    bank = ContourBank(contours)
    law = ContactLaw()
    rng = np.random.default_rng(0)
    for cid, contour in enumerate(contours):
        s = np.sort(rng.uniform(-0.01, contour.length + 0.01, 50))
        px, py, tx, ty = bank.point(np.array([cid]), s[None, :])
        for k, sk in enumerate(s):
            assert (px[0, k], py[0, k]) == pytest.approx(contour.point(sk), abs=1e-12)
        for sk in s[(s > 0) & (s < contour.length)]:
            p, n = contour.point(sk), contour.normal(sk)
            depth = rng.uniform(-0.002, 0.003)
            x, y = p[0] + n[0] * (law.tool_radius - depth), p[1] + n[1] * (law.tool_radius - depth)
            hint = contour.index(sk)
            fx, fy, _ = law.force(contour, x, y, 0.01, -0.02, hint)
            force, found, piece = bank.contact(
                law, np.array([cid]), np.array([hint]), np.array([[x, y]]), np.array([[0.01, -0.02]])
            )
            assert force[0] == pytest.approx((fx, fy), abs=1e-9)
            assert (found[0], piece[0]) == pytest.approx(contour.closest(x, y, hint), abs=1e-12)


def test_locate_with_a_guess_equals_the_search():
    contours = _bank_contours()
    bank, rng = ContourBank(contours), np.random.default_rng(2)
    cid = rng.integers(len(contours), size=3000)
    s = rng.uniform(-0.01, bank.total[cid] + 0.01)[:, None] + rng.uniform(0.0, 0.02, (1, 6))
    s[::7, 0] = bank.s0[cid[::7], 0]  # on piece starts and contour ends
    s[1::7, 0] = bank.total[cid[1::7]]
    guess = rng.integers(-1, 3, size=(3000, 1)) + bank.locate(cid, s[:, :1])
    guess = np.clip(guess, 0, bank.count[cid][:, None] - 1)
    np.testing.assert_array_equal(bank.locate(cid, s, guess), bank.locate(cid, s))


def test_bank_distance_matches_scalar_contour():
    contours = [random_contour(np.random.default_rng(s)) for s in range(4)]
    bank = ContourBank(contours)
    rng = np.random.default_rng(1)
    for cid, contour in enumerate(contours):
        x = rng.uniform(-0.05, 0.25, size=(1, 40))
        y = rng.uniform(-0.1, 0.1, size=(1, 40))
        hints = rng.integers(0, len(contour.pieces), size=(1, 40))
        d = bank.distance(np.array([cid]), hints, x, y)
        for k in range(40):
            assert d[0, k] == pytest.approx(contour.distance(x[0, k], y[0, k], int(hints[0, k]))[0], abs=1e-12)


def test_make_vec_uses_the_batched_backend():
    env = gym.make_vec("EdgeFollow/Curved-v0", num_envs=8, backend="model")
    assert isinstance(env, EdgeFollowVectorEnv)
    obs, _ = env.reset(seed=1)
    assert obs.shape == (8, 15) and env.observation_space.contains(obs)
    obs, reward, term, trunc, info = env.step(np.zeros((8, 1), dtype=np.float32))
    assert reward.shape == (8,) and term.dtype == bool
    assert np.all((0 <= reward) & (reward <= 1))
    with pytest.raises(ValueError, match="vectorization_mode='sync'"):  # PyBullet envs: Gymnasium's vector envs
        gym.make_vec("EdgeFollow/Curved-v0", num_envs=2, backend="pybullet")


# The batched env runs the tasks of TASK_NAMES; Test-v0's named contours: tests/test_test_split.py.
@pytest.mark.parametrize("env_id", [env_id for env_id in ENV_IDS if env_id != TEST_ENV_ID])
def test_sb3_vecenv_autoresets(env_id):
    venv = EdgeFollowSB3VecEnv(4, env_id, seed=0, tangential_speed=0.1)
    obs = venv.reset()
    assert obs.shape == (4, 15)
    controller = LeadCompensator(n=4)
    ends = 0
    for _ in range(400):
        obs, reward, done, infos = venv.step(controller(obs))
        for i in np.flatnonzero(done):
            ends += 1
            assert "terminal_observation" in infos[i] and infos[i]["termination_reason"]
            controller.v[i], controller.fe[i] = 0.0, -obs[i, 0]
        assert all(venv.observation_space.contains(o) for o in obs)
    assert ends > 0


def test_random_pool_is_seeded():
    a = EdgeFollowVectorEnv(num_envs=4, task="random", random_pool_size=8)
    b = EdgeFollowVectorEnv(num_envs=4, task="random", random_pool_size=8)
    a.reset(seed=5)
    b.reset(seed=5)
    np.testing.assert_array_equal(a.model.cid, b.model.cid)


def test_vector_errors():
    with pytest.raises(ValueError, match="num_envs"):
        EdgeFollowVectorEnv(num_envs=0)
    with pytest.raises(TypeError, match="Did you mean 'friction'"):
        EdgeFollowVectorEnv(num_envs=2, frictoin=0.1)
    env = EdgeFollowVectorEnv(num_envs=2)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="finite"):
        env.step(np.array([[np.nan], [0.0]]))
    for wrong in (np.zeros((3, 2)), np.zeros(3), np.zeros((2, 2))):
        with pytest.raises(ValueError, match=r"actions: expected shape \(2, 1\)"):
            env.step(wrong)
    for seed in (-1, [1, 2], 1.5, True):
        with pytest.raises(ValueError, match=r"seed: expected None or an integer >= 0"):
            env.reset(seed=seed)
    with pytest.raises(ValueError, match="options: expected none"):
        env.reset(seed=0, options={"task": "step"})
    sb3 = EdgeFollowSB3VecEnv(num_envs=2)
    sb3.seed(-3)
    with pytest.raises(ValueError, match=r"seed: expected None or an integer >= 0"):
        sb3.reset()


def test_stiffness_randomization_is_log_uniform_and_hidden_from_the_preview():
    env = EdgeFollowVectorEnv(num_envs=256, stiffness_range=(1000.0, 200000.0), force_noise_std=0.0)
    obs, _ = env.reset(seed=0)
    k = env.model.k
    assert 1000.0 <= k.min() and k.max() <= 200000.0
    assert np.median(np.log(k)) == pytest.approx(0.5 * (np.log(1000.0) + np.log(200000.0)), abs=0.5)  # 4 sigma
    assert np.allclose(obs[:, 0], 0.0, atol=1e-9)  # every env starts at the bias force, whatever its K
    single = EdgeFollowEnv(backend="model", stiffness_range=(1000.0, 200000.0), force_noise_std=0.0)
    single.reset(seed=3)
    assert 1000.0 <= single.stiffness <= 200000.0 and single.law.stiffness == single.stiffness
    _, _, _, _, info = single.step(np.zeros(1))
    assert info["stiffness"] == single.stiffness


def test_stiffness_scales_the_contact_but_not_the_preview_gain():
    soft = EdgeFollowEnv(backend="model", task="curved", stiffness=5000.0, preview_stiffness=13850.0)
    assert soft.config.preview_gain == 13850.0
    soft.reset(seed=0)
    p, n = soft.contour.point(0.03), soft.contour.normal(0.03)
    fx, fy, _ = soft.law.force(soft.contour, p[0] + n[0] * 0.004, p[1] + n[1] * 0.004, 0.0, 0.0, 0)
    assert np.hypot(fx, fy) == pytest.approx(5000.0 * 0.001)


def _bank_contours():
    contours = [random_contour(np.random.default_rng(s)) for s in range(6)]
    contours += [make_contour(task, None, {}) for task in ("straight", "step", "curved")]
    contours.append(make_contour("step", None, {"corner": "convex"}))
    # a slot 9 mm wide (either side): a tool can touch two faces that share no vertex near it
    slot = [(0.0, 0.0), (0.1, 0.0), (0.1, 0.009), (0.0, 0.009), (0.0, 0.05), (0.1, 0.05)]
    # a 3 mm piece between two 25-degree corners: a tool on one face can reach the far end of the other
    a = np.radians(25.0)
    short = [(0.0, 0.0), (0.05, 0.0), (0.05 + 0.003 * np.cos(a), -0.003 * np.sin(a))]
    short.append((short[-1][0] + 0.05 * np.cos(2 * a), short[-1][1] - 0.05 * np.sin(2 * a)))
    return contours + [polyline_contour(c) for c in (slot, slot[::-1], short, short[::-1])]


@pytest.mark.parametrize("stiffness", [13850.0, 1000.0])
def test_probe_engagement_equals_engagement_bit_for_bit(stiffness):
    """The batched preview of near faces only (near_faces + probe_engagement) is engagement() exactly."""
    contours = _bank_contours()
    bank, law = ContourBank(contours), ContactLaw(1.0, 0.1, 0.005)
    rng = np.random.default_rng(4)
    m, k = 4000, 6
    cid = rng.integers(len(contours), size=m)
    s = rng.uniform(-0.005, bank.total[cid] + 0.005)
    px, py, tx, ty = bank.point(cid, s[:, None])
    depth = np.where(rng.random(m) < 0.8, 12.0 / stiffness, rng.uniform(-0.004, 0.012, m))[:, None]
    tool = np.concatenate([px + ty * (0.005 - depth), py - tx * (0.005 - depth)], axis=1)
    # a third of the tools within 9 mm of a vertex: short pieces, joins and corners
    corner = rng.random(m) < 0.35
    j = rng.integers(0, bank.count[cid] + 1)
    vertex = np.stack([bank.vx[cid, j], bank.vy[cid, j]], axis=1) + rng.uniform(-0.009, 0.009, (m, 2))
    tool = np.where(corner[:, None], vertex, tool)
    s = np.where(corner, bank.s0[cid, np.minimum(j, bank.count[cid] - 1)], s)
    hint = bank.locate(cid, s[:, None])[:, 0]
    *_, w = bank.contact_window(law, cid, hint, tool, np.zeros((m, 2)))
    reach = rng.uniform(0.0, 0.01, m)
    faces = bank.near_faces(law, w, reach)
    angle, radius = rng.uniform(0, 2 * np.pi, (m, k)), reach[:, None] * np.sqrt(rng.random((m, k)))
    x, y = tool[:, :1] + radius * np.cos(angle), tool[:, 1:] + radius * np.sin(angle)
    hints = np.where(rng.random((m, k)) < 0.9, hint[:, None], rng.integers(0, 12, (m, k)) % bank.count[cid][:, None])
    usable = hints == hint[:, None]
    fast = bank.probe_engagement(law, cid, hints, x, y, w, faces, usable)
    np.testing.assert_array_equal(fast, bank.engagement(law, cid, hints, x, y))
    one, two = faces.first >= 0, faces.second >= 0
    assert 0.3 < np.mean(one) < 0.99 and 0.02 < np.mean(two)  # every path is exercised
    for need in (faces.need_first, faces.need_second):
        assert (need & one).any()
    assert bank.table[w["rows"][one, faces.first[one]], 8].any()  # arcs among the faces
    assert (faces.corner >= 0).any()  # and concave corners


def test_observing_some_rows_equals_observing_all():
    env = EdgeFollowVectorEnv(num_envs=64, task="random")
    obs, _ = env.reset(seed=1)
    lead = LeadCompensator(n=64)
    for _ in range(30):
        obs, *_ = env.step(lead(obs))
    rows = np.array([0, 7, 8, 63])
    env.model.reset(rows)
    full = env.model.observe()
    part = env.model.observe(rows)
    np.testing.assert_array_equal(part[0], full[0][rows])
    np.testing.assert_array_equal(part[1], full[1][rows])
