"""The batched model backend equals the single env step by step."""

import gymnasium as gym
import numpy as np
import pytest
from edgefollow.envs import ENV_IDS, TEST_ENV_ID
from edgefollow.envs.config import EnvConfig
from edgefollow.envs.edge_env import EdgeFollowEnv
from edgefollow.envs.tasks import make_contour, random_contour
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
        np.testing.assert_array_equal(o2[0], o1)  # the same kernels: bit for bit
        np.testing.assert_array_equal(o2[0], o2[1])
        o1, r1, t1, tr1, i1 = single.step(c1(o1)[0])
        o2, r2, t2, tr2, i2 = vec.step(c2(o2))
        assert r2[0] == pytest.approx(r1, abs=1e-15)  # NumPy's exp and square against math's
        assert i2["contact_force"][0] == i1["contact_force"]
        assert (t2[0], tr2[0]) == (t1, tr1)
        if t1 or tr1:
            assert i2["termination_reason"][0] == i1["termination_reason"] == "success"
            np.testing.assert_array_equal(i2["final_obs"][0], o1)
            break
    else:
        pytest.fail("episode did not end")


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
    for seed in (-1, [1, 2, 3], 1.5, True):
        with pytest.raises(ValueError, match=r"seed: expected"):
            env.reset(seed=seed)
    with pytest.raises(ValueError, match="options: expected none"):
        env.reset(seed=0, options={"task": "step"})
    sb3 = EdgeFollowSB3VecEnv(num_envs=2)
    sb3.seed(-3)
    with pytest.raises(ValueError, match=r"seed: expected None, an integer >= 0"):
        sb3.reset()


def test_stiffness_randomization_is_log_uniform_and_hidden_from_the_preview():
    env = EdgeFollowVectorEnv(num_envs=256, stiffness_range=(1000.0, 200000.0), force_noise_std=0.0)
    obs, _ = env.reset(seed=0)
    k = env.model.stiffness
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


def _contours():
    contours = [random_contour(np.random.default_rng(s)) for s in range(6)]
    contours += [make_contour(task, None, {}) for task in ("straight", "step", "curved")]
    return [*contours, make_contour("step", None, {"corner": "convex"})]


def _rollouts_equal(vec: EdgeFollowVectorEnv, singles: list[EdgeFollowEnv], steps: int) -> int:
    """Step both with the lead compensator; obs and contact force equal bit for bit; return the steps compared."""
    obs = vec.reset(seed=0)[0]
    ones = [env.reset(seed=0)[0] for env in singles]
    c = LeadCompensator(n=len(singles))
    live = list(range(len(singles)))
    for step in range(steps):
        for i in live:
            np.testing.assert_array_equal(obs[i], ones[i])
        actions = c(obs)
        obs, reward, term, trunc, info = vec.step(actions)
        for i in list(live):
            ones[i], r1, t1, tr1, i1 = singles[i].step(actions[i])
            assert info["contact_force"][i] == i1["contact_force"]
            assert reward[i] == pytest.approx(r1, abs=1e-15)  # NumPy's exp and square against math's
            assert (term[i], trunc[i]) == (t1, tr1)
            if t1 or tr1:
                live.remove(i)
        if not live:
            return step
    return steps


@pytest.mark.parametrize("contour", _contours(), ids=lambda c: f"{c.name}-{len(c.pieces)}")
def test_batched_rows_equal_the_single_env_bit_for_bit(contour):
    """Random contours (arcs, both corner kinds) and the tasks' own: each row is the single env exactly."""
    kwargs = {"force_noise_std": 0.0, "tangential_speed": 0.02, "start": "contact"}
    vec = EdgeFollowVectorEnv(num_envs=2, contour=contour, **kwargs)
    singles = [EdgeFollowEnv(backend="model", contour=contour, **kwargs) for _ in range(2)]
    assert _rollouts_equal(vec, singles, 400) > 50


def test_batched_random_pool_rows_equal_the_single_env_bit_for_bit():
    kwargs = {"force_noise_std": 0.0, "tangential_speed": 0.03, "preview_model": "geometry"}
    vec = EdgeFollowVectorEnv(num_envs=6, task="random", random_pool_size=6, **kwargs)
    vec.reset(seed=0)
    singles = [EdgeFollowEnv(backend="model", contour=vec.model.pool.contours[c], **kwargs) for c in vec.model.cid]
    assert _rollouts_equal(vec, singles, 300) > 50


def test_results_do_not_depend_on_the_thread_count():
    import numba

    runs = []
    for threads in sorted({1, numba.config.NUMBA_NUM_THREADS}):
        env = EdgeFollowVectorEnv(num_envs=64, task="random", num_threads=threads)
        assert env.model.num_threads == threads
        obs, _ = env.reset(seed=2)
        lead, record = LeadCompensator(n=64), [obs]
        for _ in range(150):
            obs, reward, *_ = env.step(lead(obs))
            record += [obs, reward]
        runs.append(np.concatenate([np.ravel(r).astype(np.float64) for r in record]))
    assert all(np.array_equal(runs[0], r) for r in runs)
    with pytest.raises(ValueError, match="num_threads: expected None"):
        EdgeFollowVectorEnv(num_envs=2, num_threads=0)


@pytest.mark.parametrize("num_envs", [3, 200])
def test_the_serial_and_the_parallel_step_are_the_same(num_envs, monkeypatch):
    """Small batches (or one thread) step in turn (``SERIAL_BELOW``), others in the parallel loop: the same bits."""
    import numba
    from edgefollow.envs import batched

    runs = []
    for below in (0, 10**6):  # every step parallel, then every step serial
        monkeypatch.setattr(batched, "SERIAL_BELOW", below)
        kwargs = {"tangential_speed_range": (0.01, 0.2), "force_noise_std": 0.1, "max_episode_steps": 60}
        threads = numba.config.NUMBA_NUM_THREADS
        env = EdgeFollowVectorEnv(num_envs=num_envs, task="curved", num_threads=threads, **kwargs)
        obs, _ = env.reset(seed=4)
        lead, record = LeadCompensator(n=num_envs), [obs]
        for _ in range(130):
            obs, reward, terminated, truncated, _ = env.step(lead(obs))
            record += [obs, reward, terminated, truncated]
        runs.append(np.concatenate([np.ravel(r).astype(np.float64) for r in record]))
    assert np.array_equal(runs[0], runs[1])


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


def test_a_row_given_sensor_noise_after_the_batch_was_built_draws_the_single_envs_noise():
    """set_row_configs may give a batch built without sensor noise a noisy row: it reads the single env's noise."""
    quiet = {"force_noise_std": 0.0, "tangential_speed": 0.02, "start": "contact"}
    noisy = {**quiet, "force_noise_std": 0.3}
    vec = EdgeFollowVectorEnv(num_envs=2, task="curved", **quiet)
    vec.model.set_row_configs(np.array([0]), [EnvConfig.from_kwargs({"backend": "model", **noisy})])
    singles = [EdgeFollowEnv(backend="model", task="curved", **kwargs) for kwargs in (noisy, quiet)]
    assert _rollouts_equal(vec, singles, 300) > 50
    assert vec.model._row_noisy.tolist() == [True, False]
