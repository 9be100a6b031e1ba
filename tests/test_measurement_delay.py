"""The ``measurement_delay`` env argument: the controller sees the reading ``d`` periods late."""

import gymnasium as gym
import numpy as np
import pytest

import edgefollow  # noqa: F401

PULSE = [0.0] * 5 + [0.05] + [0.0] * 30  # an open-loop normal-velocity pulse (normalized action)


def _run(delay: int, backend: str = "model", seed: int = 0, **kwargs):
    env = gym.make(
        "EdgeFollow/Straight-v0",
        backend=backend,
        measurement_delay=delay,
        force_noise_std=0.0,
        friction=0.0,
        disable_env_checker=True,
        **kwargs,
    )
    obs, _ = env.reset(seed=seed)
    seen, true = [obs[0]], []
    for a in PULSE:
        obs, _, term, trunc, info = env.step(np.array([a], dtype=np.float32))
        assert not (term or trunc), info["termination_reason"]
        seen.append(float(obs[0]))
        true.append(info["force_error"])
    env.close()
    return np.array(seen), np.array(true)


def test_pulse_response_shifts_by_exactly_one_sample():
    """Model backend, open loop, straight frictionless edge: the same motion, observed one period later."""
    seen0, true0 = _run(0)
    seen1, true1 = _run(1)
    assert np.max(np.abs(seen0[1:])) > 0.5  # the pulse moves the force by more than 1 N
    np.testing.assert_array_equal(true1, true0)
    np.testing.assert_allclose(seen1[2:], seen0[1:-1], rtol=0, atol=1e-12)
    assert seen1[1] == seen0[0]  # the first observation after reset repeats the steady reading
    assert np.max(np.abs(seen1[1:] - seen0[1:])) > 0.5


def test_pulse_response_shifts_by_one_sample_on_pybullet():
    """PyBullet: the arm's contact force is not exactly normal, so the delayed frame moves the tool by a
    few micrometres; the observed pulse is still the undelayed one a period later (within 0.02 N of a 2 N
    pulse), and far from it unshifted."""
    seen0, true0 = _run(0, "pybullet")
    seen1, true1 = _run(1, "pybullet")
    np.testing.assert_allclose(true1, true0, rtol=0, atol=0.02)
    np.testing.assert_allclose(seen1[2:], seen0[1:-1], rtol=0, atol=0.02)
    assert np.max(np.abs(seen1[1:] - seen0[1:])) > 0.5


def test_delay_zero_is_the_default_bit_for_bit():
    env = gym.make("EdgeFollow/Curved-v0", backend="model", disable_env_checker=True)
    ref = gym.make("EdgeFollow/Curved-v0", backend="model", measurement_delay=0, disable_env_checker=True)
    from edgefollow.baselines import make_controller

    for e in (env, ref):
        e.reset(seed=3)
    policy = make_controller("fdp", env)
    obs_a, _ = env.reset(seed=3)
    obs_b, _ = ref.reset(seed=3)
    for _ in range(200):
        action, _ = policy.predict(obs_a, deterministic=True)
        obs_a, *_ = env.step(action)
        obs_b, *_ = ref.step(action)
        np.testing.assert_array_equal(obs_a, obs_b)


def test_delay_destabilizes_a_closed_loop_more_than_no_delay():
    """A delayed force loop is worse: the FDP rms at 20 mm/s on Curved grows with one sample of delay."""
    from edgefollow.baselines import make_controller
    from edgefollow.evaluation.runner import run_episode

    rms = []
    for delay in (0, 1):
        env = gym.make("EdgeFollow/Curved-v0", backend="model", measurement_delay=delay, disable_env_checker=True)
        rms.append(run_episode(env, make_controller("fdp", env), seed=0).rms_force_error)
        env.close()
    assert rms[1] > rms[0]


@pytest.mark.parametrize("bad", [-1, 1.5, True, 11, "1"])
def test_bad_delay_is_refused_with_the_argument_named(bad):
    with pytest.raises((ValueError, TypeError), match="measurement_delay"):
        gym.make("EdgeFollow/Straight-v0", backend="model", measurement_delay=bad)


def test_the_batched_backend_delays_as_the_single_env():
    """``gym.make_vec`` on the batched backend with a delay: every env the single env of its seed, bit for bit."""
    vec = gym.make_vec(
        "EdgeFollow/Straight-v0",
        num_envs=2,
        vectorization_mode="vector_entry_point",
        backend="model",
        measurement_delay=2,
        force_noise_std=0.0,
        friction=0.0,
    )
    obs, _ = vec.reset(seed=0)
    seen0, _ = _run(2)
    seen1, _ = _run(2, seed=1)
    batch = [obs[:, 0]]
    for a in PULSE:
        obs, *_ = vec.step(np.full((2, 1), a, dtype=np.float32))
        batch.append(obs[:, 0])
    np.testing.assert_array_equal(np.array(batch), np.stack((seen0, seen1), axis=1))
