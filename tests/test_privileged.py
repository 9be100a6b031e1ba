"""The privileged critic (agents/privileged.py) and the residual on FDP: what the deployed agent reads and its bound."""

from __future__ import annotations

import pathlib

import gymnasium as gym
import numpy as np
import pytest
import torch
from edgefollow.agents.config import TrainConfig
from edgefollow.agents.envs import train_env
from edgefollow.agents.policies import LearnedController, residual_action
from edgefollow.agents.privileged import PRIVILEGED_FEATURES, AsymmetricActorCriticPolicy, privileged_features
from edgefollow.agents.train import train
from edgefollow.envs.config import EpisodeDraw

PHYSICS = {
    "stiffness_range": [1000.0, 200000.0],
    "friction_range": [0.0, 0.2],
    "force_noise_std_range": [0.0, 0.3],
    "bias_force_range": [8.0, 16.0],
    "measurement_delay_range": [0, 3],
}
TINY = {
    "env_id": "EdgeFollow/Random-v0",
    "env_kwargs": {"backend": "model", "tangential_speed_range": [0.015, 0.05], "random_pool_size": 8, **PHYSICS},
    "n_envs": 4,
    "n_timesteps": 256,
    "policy_kwargs": {"net_arch": [8]},
    "hyperparams": {"n_steps": 32, "batch_size": 64, "n_epochs": 1},
    "eval_freq": 0,
    "checkpoint_freq": 0,
    "progress_bar": False,
    "eval_env_kwargs": {"tangential_speed": 0.05, "stiffness_range": None},
}


def tiny(**changes) -> TrainConfig:
    return TrainConfig.from_dict({**TINY, **changes})


@pytest.fixture(scope="module")
def privileged_dir(tmp_path_factory: pytest.TempPathFactory) -> pathlib.Path:
    out = tmp_path_factory.mktemp("privileged")
    train(tiny(privileged_critic=True, residual=True, residual_scale=0.2, base_controller="fdp"), out)
    return out


def test_features_are_the_draws_in_order() -> None:
    draw = EpisodeDraw(0.02, 13850.0, 0.07, 0.1, 12.0, 2)
    expected = [np.log10(13850.0), 0.07, 0.1, 12.0, 2.0, np.log10(0.02)]
    np.testing.assert_allclose(privileged_features(draw)[0], expected, rtol=1e-6)
    assert len(PRIVILEGED_FEATURES) == 6


def test_training_env_appends_the_episode_draws() -> None:
    venv = train_env(tiny(privileged_critic=True, normalize=False))
    obs = venv.reset()
    size = 2 + 5 + 2 * 4
    assert obs.shape == (4, size + len(PRIVILEGED_FEATURES))
    model = venv.unwrapped.model
    np.testing.assert_allclose(obs[:, size:], privileged_features(model.draws), rtol=1e-6)
    venv.close()


def test_terminal_observation_carries_its_own_episode_draws() -> None:
    venv = train_env(tiny(privileged_critic=True, normalize=False))
    venv.reset()
    model = venv.unwrapped.model
    before = privileged_features(model.draws)
    for _ in range(2000):
        _, _, dones, infos = venv.step(np.ones((4, 1), dtype=np.float32))  # pull away: contact loss ends it soon
        if dones.any():
            i = int(np.flatnonzero(dones)[0])
            np.testing.assert_allclose(infos[i]["terminal_observation"][-6:], before[i], rtol=1e-6)
            break
        before = privileged_features(model.draws)
    else:
        pytest.fail("no episode ended")
    venv.close()


def test_the_actor_never_reads_the_privileged_columns(privileged_dir: pathlib.Path) -> None:
    controller = LearnedController(privileged_dir)
    policy = controller.model.policy
    assert isinstance(policy, AsymmetricActorCriticPolicy)
    rng = np.random.default_rng(1)
    obs = rng.normal(size=(5, controller.size + 6)).astype(np.float32)
    other = obs.copy()
    other[:, controller.size :] = rng.normal(scale=100.0, size=(5, 6))
    with torch.no_grad():
        a = policy.get_distribution(torch.as_tensor(obs)).distribution.mean
        b = policy.get_distribution(torch.as_tensor(other)).distribution.mean
        va, vb = policy.predict_values(torch.as_tensor(obs)), policy.predict_values(torch.as_tensor(other))
    np.testing.assert_array_equal(a.numpy(), b.numpy())
    assert not np.allclose(va.numpy(), vb.numpy())  # the critic does read them


def test_the_deployed_agent_takes_the_env_observation_space(privileged_dir: pathlib.Path) -> None:
    controller = LearnedController(privileged_dir)
    env = gym.make("EdgeFollow/Curved-v0", backend="model")
    assert env.observation_space.shape == (controller.size,)
    obs, _ = env.reset(seed=0)
    action, _ = controller.predict(obs)
    assert action.shape == (1,) and np.isfinite(action).all()
    with pytest.raises(ValueError, match=rf"expected shape \({controller.size},\)"):
        controller.predict(np.zeros(controller.size + 6, dtype=np.float32))
    sampled, _ = controller.predict(obs, deterministic=False)  # SB3's predict on the padded observation
    assert sampled.shape == (1,)


def test_residual_on_fdp_stays_within_its_bound(privileged_dir: pathlib.Path) -> None:
    controller = LearnedController(privileged_dir)
    base = controller.base
    assert type(base).__name__ == "PreviewController"
    rng = np.random.default_rng(2)
    obs = rng.normal(scale=3.0, size=(64, controller.size)).astype(np.float32)
    starts = np.ones(64, dtype=bool)
    actions, _ = controller.predict(obs, episode_start=starts)
    base.reset()
    base_actions, _ = base.predict(obs, episode_start=starts)
    gap = np.abs(actions - np.clip(base_actions, -1.0, 1.0))
    assert gap.max() <= 0.2 + 1e-6


@pytest.mark.parametrize("scale", [0.2, 0.5, 1.0])
def test_residual_action_bound(scale: float) -> None:
    rng = np.random.default_rng(3)
    base = rng.uniform(-1.0, 1.0, size=(1000, 1)).astype(np.float32)
    learned = rng.uniform(-1.0, 1.0, size=(1000, 1)).astype(np.float32)
    applied = residual_action(base, learned, scale)
    assert np.all(np.abs(applied - base) <= scale + 1e-6) and np.all(np.abs(applied) <= 1.0)


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"privileged_critic": True, "algo": "sac", "hyperparams": {}}, "privileged_critic: expected algo 'ppo'"),
        (
            {"privileged_critic": True, "vec_env": "dummy", "n_envs": 1},
            "privileged_critic: expected algo 'ppo' on the batched",
        ),
    ],
)
def test_privileged_critic_needs_ppo_on_the_batched_backend(changes: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        tiny(**changes)


def test_a_run_with_every_training_aid_retrains_bit_for_bit(tmp_path: pathlib.Path) -> None:
    from edgefollow.agents.artifacts import saved_arrays

    curriculum = {"axes": ["stiffness", "measurement_delay"], "window": 1, "threshold": 0.1, "boundary_share": 1.0}
    aids = {"privileged_critic": True, "residual": True, "base_controller": "fdp", "curriculum": curriculum}
    config = tiny(**aids, eval_freq=128)  # the evaluation callback syncs the statistics through the same chain
    runs = [train(config, tmp_path / name) for name in ("a", "b")]
    first, second = (saved_arrays(run.out_dir) for run in runs)
    assert first.keys() == second.keys() and len(first) > 10
    for name in first:
        np.testing.assert_array_equal(first[name], second[name], err_msg=name)
    assert (tmp_path / "a" / "curriculum.csv").read_text() == (tmp_path / "b" / "curriculum.csv").read_text()
