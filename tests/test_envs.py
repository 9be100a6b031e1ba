import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest
from edgefollow.envs import ENV_IDS, split_observation
from edgefollow.envs.edge_env import EdgeFollowEnv
from edgefollow.envs.observation import ObservationLayout
from gymnasium.utils.env_checker import check_env as gym_check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

from .conftest import LeadCompensator, run_episode


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_gymnasium_env_checker(env_id):
    env = gym.make(env_id, backend="model")
    gym_check_env(env.unwrapped, skip_render_check=True)


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_sb3_env_checker(env_id):
    sb3_check_env(gym.make(env_id, backend="model").unwrapped, warn=True)


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_same_seed_rollouts_are_identical(env_id):
    a = run_episode(gym.make(env_id, backend="model"), seed=3)
    b = run_episode(gym.make(env_id, backend="model"), seed=3)
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1], b[1])
    c = run_episode(gym.make(env_id, backend="model"), seed=4)
    assert len(c[0]) != len(a[0]) or not np.array_equal(c[0], a[0])  # the sensor noise differs


def test_different_seeds_give_different_random_contours():
    env = gym.make("EdgeFollow/Random-v0", backend="model").unwrapped
    env.reset(seed=1)
    first = env.contour.polyline(5e-3)
    env.reset(seed=2)
    second = env.contour.polyline(5e-3)
    env.reset(seed=1)
    assert first.shape != second.shape or not np.allclose(first, second)
    np.testing.assert_array_equal(env.contour.polyline(5e-3), first)


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_reward_is_exact_sum_of_terms_and_bounded(env_id):
    env = gym.make(env_id, backend="model")
    _, rewards, infos = run_episode(env, seed=0)
    for r, info in zip(rewards, infos[1:], strict=True):
        assert r == info["reward_force"] + info["reward_effort"]
        assert 0.0 <= r <= 1.0


@pytest.mark.parametrize("env_id", ENV_IDS)
@pytest.mark.parametrize("speed", [0.015, 0.08])
def test_observations_are_finite_and_inside_the_space(env_id, speed):
    env = gym.make(env_id, backend="model", tangential_speed=speed)
    observations, _, infos = run_episode(env, seed=0)
    assert np.all(np.isfinite(observations))
    for obs in observations:
        assert env.observation_space.contains(obs)
    for key in (
        "contact_force",
        "force_error",
        "normal_velocity_command",
        "arc_length",
        "is_success",
        "termination_reason",
    ):
        assert key in infos[-1]


def test_lead_compensator_completes_the_paper_tasks_at_15_mm_s():
    for env_id in ENV_IDS[:3]:
        _, _, infos = run_episode(gym.make(env_id, backend="model", tangential_speed=0.015), seed=0)
        assert infos[-1]["is_success"], (env_id, infos[-1]["termination_reason"])
        assert infos[-1]["termination_reason"] == "success"


def test_observation_layout_and_split():
    env = gym.make("EdgeFollow/Curved-v0", backend="model", preview_steps=3, history=2)
    obs, _ = env.reset(seed=0)
    assert obs.shape == (2 + 3 + 2 * 2,)
    parts = split_observation(obs, preview_steps=3, history=2)
    assert parts["preview"].shape == (3,)
    assert parts["tangential_speed"][0] == pytest.approx(0.020)
    assert parts["past_command"].tolist() == [0.0, 0.0]
    obs2, *_ = env.step(np.array([0.5], dtype=np.float32))
    parts2 = ObservationLayout(3, 2).split(obs2)
    assert parts2["past_command"][0] == pytest.approx(0.05)  # 0.5 * 0.1 m/s
    assert parts2["past_force_error"][0] == pytest.approx(obs[0], abs=1e-6)
    with pytest.raises(ValueError, match="expected last dimension 9"):
        split_observation(obs[:-1], 3, 2)


def test_action_is_clipped_and_reported():
    env = gym.make("EdgeFollow/Straight-v0", backend="model")
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.array([7.0], dtype=np.float32))
    assert info["normal_velocity_command"] == pytest.approx(0.1)


def test_module_prefix_make_works_without_prior_import():
    code = (
        "import gymnasium as gym; e = gym.make('edgefollow:EdgeFollow/Curved-v0', backend='model');"
        " print(e.reset(seed=0)[0].shape)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "(15,)"  # 2 + N_p + 2h = 2 + 5 + 8


def test_start_approach_reaches_the_contact_threshold():
    env = gym.make("EdgeFollow/Straight-v0", backend="model", start="approach", force_noise_std=0.0)
    obs, info = env.reset(seed=0)
    assert 2.0 <= info["contact_force"] < 12.0
    _, _, infos = run_episode(env, seed=0)
    assert infos[-1]["is_success"]


def test_render_rgb_array():
    env = gym.make("EdgeFollow/Step-v0", backend="model", render_mode="rgb_array")
    env.reset(seed=0)
    for _ in range(5):
        env.step(np.zeros(1, dtype=np.float32))
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    assert frame.std() > 0


def test_custom_contour_kwarg():
    env = gym.make("EdgeFollow/Straight-v0", backend="model", contour=[[0, 0], [0.06, 0], [0.12, -0.01]])
    _, _, infos = run_episode(env, seed=0)
    assert infos[-1]["is_success"]
    assert env.unwrapped.contour.length == pytest.approx(0.06 + np.hypot(0.06, 0.01))


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"task": "curvy"}, ValueError, "Did you mean 'curved'"),
        ({"tangential_sped": 0.02}, TypeError, "Did you mean 'tangential_speed'"),
        ({"tangential_speed": -0.01}, ValueError, "tangential_speed"),
        ({"tangential_speed": 20.0}, ValueError, "SI units"),
        ({"stiffness": -1.0}, ValueError, "stiffness"),
        ({"stiffness": float("nan")}, ValueError, "stiffness"),
        ({"preview_steps": -1}, ValueError, "preview_steps"),
        ({"preview_steps": 2.5}, ValueError, "preview_steps"),
        ({"backend": "mujoco"}, ValueError, "backend"),
        ({"start": "approch"}, ValueError, "Did you mean 'approach'"),
        ({"bias_force": 0.5}, ValueError, "bias_force"),
        ({"max_force": 10.0}, ValueError, "bias_force"),
        ({"contour": [[0, 0]]}, ValueError, "at least two points"),
        ({"contour": [[0, 0], [0.05, 0], [0.052, 0.001], [0.1, 0]]}, ValueError, r"segment 1 is 2\.24 mm long"),
        ({"contour": [[0, 0], [0.05, 0], [0.1, 0]], "tool_radius": 0.06}, ValueError, r"at least 60\.00 mm"),
        (
            {"contour": [[0, 0], [0.05, 0], [0.054, 0], [0.1, 0]], "tool_radius": 0.001, "tangential_speed": 0.3},
            ValueError,
            r"half the travel in one period, 4\.20 mm",
        ),
        ({"tangential_speed_range": (0.05, 0.01)}, ValueError, "low <= high"),
        ({"render_mode": "ansi"}, ValueError, "render_mode"),
    ],
)
def test_bad_arguments_raise_clear_errors(kwargs, error, match):
    with pytest.raises(error, match=match):
        EdgeFollowEnv(**{"backend": "model", **kwargs})


def test_step_before_reset_is_a_clear_error():
    env = EdgeFollowEnv(backend="model")
    with pytest.raises(RuntimeError, match=r"call reset\(\) before"):
        env.step(np.zeros(1, dtype=np.float32))


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_reset_options_are_an_error_not_ignored(env_id):
    env = gym.make(env_id, backend="model")
    env.reset(seed=0, options={})  # empty options (as gymnasium's checker and SB3 pass) are fine
    with pytest.raises(ValueError, match=r"options: expected none .* got \{'contour': 'step'\}"):
        env.reset(seed=0, options={"contour": "step"})
    env.close()


@pytest.mark.parametrize("action", [[np.nan], [np.inf], [0.1, 0.2]])
def test_bad_actions_raise(action):
    env = EdgeFollowEnv(backend="model")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action"):
        env.step(np.array(action))


def test_speed_randomization_draws_per_episode():
    env = EdgeFollowEnv(backend="model", tangential_speed_range=(0.01, 0.05))
    speeds = {env.reset(seed=s)[0][-1] for s in range(5)}
    assert len(speeds) == 5 and all(0.01 <= v <= 0.05 for v in speeds)


def test_terminations():
    env = EdgeFollowEnv(backend="model", force_noise_std=0.0)
    env.reset(seed=0)
    reasons = []
    for _ in range(50):  # pulling away loses contact
        *_, term, trunc, info = env.step(np.array([-0.3]))
        if term:
            reasons.append(info["termination_reason"])
            break
    env.reset(seed=0)
    for _ in range(50):  # pushing hard gives excessive force
        *_, term, trunc, info = env.step(np.array([0.9]))
        if term:
            reasons.append(info["termination_reason"])
            break
    env.reset(seed=0)
    for _ in range(5):
        *_, term, trunc, info = env.step(np.array([-1.0]))
        if term:
            reasons.append(info["termination_reason"])
            break
    assert reasons == ["contact_loss", "excessive_force", "saturation"]
    env = EdgeFollowEnv(backend="model", max_episode_steps=10)
    env.reset(seed=0)
    controller = LeadCompensator()
    obs = env.reset(seed=0)[0]
    for _ in range(10):
        obs, _, term, trunc, _ = env.step(controller(obs)[0])
    assert trunc and not term
