import json

import numpy as np
import pytest
from edgefollow.agents.policies import VECNORMALIZE_FILE
from edgefollow.evaluation.controllers import (
    SB3Policy,
    _algorithm_candidates,
    load_controller,
    training_budget,
)
from edgefollow.evaluation.runner import EpisodeJob, Setting, make_env, run_job
from stable_baselines3 import PPO, SAC
from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

SETTING = Setting("unused", "straight", "model", 5)
TINY_NET = {"net_arch": [8]}


@pytest.fixture(scope="module")
def env():
    return make_env(SETTING, 0.02)


@pytest.fixture(scope="module")
def ppo_zip(tmp_path_factory, env):
    path = tmp_path_factory.mktemp("ppo") / "model.zip"
    PPO("MlpPolicy", env, policy_kwargs=TINY_NET, n_steps=16, batch_size=16, seed=0, device="cpu").save(path)
    return path


#: A bare model.zip is evaluated on raw observations, and says so.
NO_STATISTICS = r"no observation statistics 'vecnormalize\.pkl' beside it; evaluating it on raw observations"


def test_sb3_zip_loads_and_predicts(ppo_zip, env):
    with pytest.warns(UserWarning, match=NO_STATISTICS):
        policy = load_controller(str(ppo_zip), env)
    assert isinstance(policy, SB3Policy) and policy.normalizer is None
    obs, _ = env.reset(seed=0)
    action, state = policy.predict(obs, episode_start=np.array([True]), deterministic=True)
    assert action.shape == (1,) and state is None
    assert training_budget(policy) == "0 env steps"


def test_vecnormalize_beside_the_model_normalizes_observations(tmp_path, ppo_zip, env):
    model_path = tmp_path / "model.zip"
    model_path.write_bytes(ppo_zip.read_bytes())
    stats = VecNormalize(DummyVecEnv([lambda: make_env(SETTING, 0.02)]), norm_reward=False)
    stats.obs_rms.mean[:] = 3.0
    stats.obs_rms.var[:] = 4.0
    stats.save(str(tmp_path / VECNORMALIZE_FILE))
    policy = load_controller(str(model_path), env)
    obs, _ = env.reset(seed=0)
    expected = np.clip((obs - 3.0) / np.sqrt(4.0 + stats.epsilon), -stats.clip_obs, stats.clip_obs)
    np.testing.assert_allclose(policy.normalizer.normalize_obs(obs), expected, rtol=1e-6)
    raw = PPO.load(model_path).predict(expected, deterministic=True)[0]
    np.testing.assert_allclose(policy.predict(obs)[0], raw)


def test_algorithm_from_the_saved_policy_and_from_a_sidecar(tmp_path, env, ppo_zip):
    sac = tmp_path / "sac.zip"
    SAC("MlpPolicy", env, policy_kwargs=TINY_NET, buffer_size=10, seed=0, device="cpu").save(sac)
    assert _algorithm_candidates(sac)[0] == "SAC"
    with pytest.warns(UserWarning, match=NO_STATISTICS):
        assert isinstance(load_controller(str(sac), env).model, SAC)
    assert _algorithm_candidates(ppo_zip)[0] == "PPO"
    (tmp_path / "sac.json").write_text(json.dumps({"algorithm": "sac"}))
    assert _algorithm_candidates(sac)[0] == "SAC"
    (tmp_path / "sac.json").write_text(json.dumps({"algorithm": "dqn"}))
    with pytest.raises(ValueError, match="algorithm expected one of"):
        _algorithm_candidates(sac)


def test_missing_model_and_unknown_name(env, tmp_path):
    with pytest.raises(FileNotFoundError, match="no saved model"):
        load_controller(str(tmp_path / "nope.zip"), env)
    with pytest.raises(ValueError, match="Did you mean 'standard'"):
        load_controller("standrd", env)


def test_a_saved_model_runs_as_a_job(ppo_zip):
    with pytest.warns(UserWarning, match=NO_STATISTICS):
        result = run_job(EpisodeJob(Setting(str(ppo_zip), "straight", "model", 5), 0.05, (0,)))
    assert len(result.episodes) == 1 and result.episodes[0].steps > 0
    assert result.training_budget == "0 env steps"


@pytest.mark.parametrize("name", ["standard", "fep", "fdp", "fep_nopreview", "fdp_nopreview"])
def test_registry_controllers_complete_the_straight_edge_slowly(name):
    (episode,) = run_job(EpisodeJob(Setting(name, "straight", "model", 5), 0.02, (0,))).episodes
    assert episode.completed and episode.completion == 1.0


def test_agent_directories_go_through_the_agents_loader(tmp_path, monkeypatch, env):
    import edgefollow.agents.catalogue as zoo

    (tmp_path / "model.zip").write_bytes(b"")
    (tmp_path / "config.yaml").write_text("{}")
    calls = []
    monkeypatch.setattr(zoo, "load_agent", lambda path, env: calls.append(str(path)) or "agent")
    assert load_controller(str(tmp_path / "model.zip"), env) == "agent"
    assert load_controller(str(tmp_path), env) == "agent"
    assert len(calls) == 2


def test_unknown_names_ask_the_agents_to_register(monkeypatch, env):
    import edgefollow.agents.catalogue as zoo
    from edgefollow.baselines import registry

    def register():
        registry.register_controller("fake_learned", lambda env: "learned", overwrite=True)
        return ("fake_learned",)

    monkeypatch.setattr(zoo, "register_learned_controllers", register)
    monkeypatch.delitem(registry.CONTROLLERS, "fake_learned", raising=False)
    try:
        assert load_controller("fake_learned", env) == "learned"
    finally:
        registry.CONTROLLERS.pop("fake_learned", None)


def test_an_agent_with_a_longer_history_runs_with_its_own(tmp_path) -> None:
    from edgefollow.agents.config import TrainConfig
    from edgefollow.agents.train import train
    from edgefollow.evaluation.controllers import agent_env_options, with_agent_options, without_agent_options
    from edgefollow.evaluation.runner import EpisodeJob, Setting, run_job

    config = TrainConfig.from_dict(
        {
            "env_kwargs": {"backend": "model", "history": 8, "tangential_speed_range": [0.015, 0.05]},
            "n_envs": 4,
            "n_timesteps": 128,
            "policy_kwargs": {"net_arch": [8]},
            "hyperparams": {"n_steps": 32, "batch_size": 64, "n_epochs": 1},
            "eval_freq": 0,
            "checkpoint_freq": 0,
            "progress_bar": False,
        }
    )
    train(config, tmp_path)
    spec = str(tmp_path)
    assert agent_env_options(spec) == (("history", 8),)
    assert agent_env_options("fdp") == () and agent_env_options("ppo") == ()  # the zoo's ppo has the default 4
    options = with_agent_options(spec, (("stiffness", 30000.0),))
    assert options == (("history", 8), ("stiffness", 30000.0))
    assert without_agent_options(options) == (("stiffness", 30000.0),)
    result = run_job(EpisodeJob(Setting(spec, "straight", "model", 5, options), 0.02, (0,)))
    assert len(result.episodes) == 1 and result.training_budget == "128 env steps"
