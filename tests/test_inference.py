"""The NumPy actor (agents/inference.py) gives SB3's deterministic action for every zoo agent."""

import numpy as np
import pytest
from edgefollow.agents import load_agent
from edgefollow.agents.catalogue import zoo_agents
from edgefollow.agents.inference import numpy_actor


@pytest.mark.parametrize("name", zoo_agents())
def test_numpy_actor_equals_sb3_predict(name):
    agent = load_agent(name)
    assert agent._forward is not None  # every zoo architecture is known
    width = agent.model.observation_space.shape[0]  # a privileged critic's model also has the physics columns
    obs = np.random.default_rng(0).normal(scale=3.0, size=(256, width)).astype(np.float32)
    normalized = agent.normalizer.normalize_obs(obs)
    expected, _ = agent.model.predict(normalized, deterministic=True)
    np.testing.assert_allclose(agent._forward(normalized), expected, rtol=0, atol=1e-5)
    obs = obs[:, : agent.size]
    single, _ = agent.predict(obs[0])
    assert single.shape == (1,) and -1.0 <= single[0] <= 1.0


@pytest.mark.parametrize("name", zoo_agents())
def test_the_frozen_normalization_is_vecnormalize_s_bit_for_bit(name):
    agent = load_agent(name)
    width = agent.model.observation_space.shape[0]  # a privileged critic's statistics cover its physics columns too
    full = np.random.default_rng(1).normal(scale=40.0, size=(512, width)).astype(np.float32)  # clipped too
    obs = full[:, : agent.size].copy()
    before = obs.copy()
    normalized = agent._normalize(obs)
    expected = obs if agent.normalizer is None else agent.normalizer.normalize_obs(full)[:, : agent.size]
    assert normalized.dtype == expected.dtype and np.array_equal(normalized, expected)
    assert np.array_equal(obs, before)  # the observation is not modified
    if agent.normalizer is not None:
        assert (np.abs(normalized) == agent.normalizer.clip_obs).any()


def test_an_unknown_architecture_keeps_sb3_predict():
    import torch

    agent = load_agent("ppo")
    agent.model.policy.mlp_extractor.policy_net[1] = torch.nn.GELU()
    assert numpy_actor(agent.model) is None


def test_shared_models_are_loaded_once_and_act_the_same(monkeypatch):
    from edgefollow.agents import policies

    policies.share_loaded_models(False)  # whatever ran before in this process
    loads = []
    original = policies.load_normalizer
    monkeypatch.setattr(policies, "load_normalizer", lambda path: loads.append(path) or original(path))
    obs = np.random.default_rng(1).normal(size=(32, load_agent("ppo").size)).astype(np.float32)
    fresh = load_agent("ppo@1").predict(obs)[0]
    policies.share_loaded_models(True)
    try:
        first, second = load_agent("ppo@1"), load_agent("ppo@1")
        assert first.model is second.model
        np.testing.assert_array_equal(second.predict(obs)[0], fresh)
    finally:
        policies.share_loaded_models(False)
    assert len(loads) == 3  # without sharing, then once for both shared loads (ppo's own load came first)
    assert load_agent("ppo@1").model is not first.model  # off: a fresh load again


def test_jobs_run_in_the_callers_process_do_not_turn_sharing_on():
    from edgefollow.agents import policies
    from edgefollow.evaluation.runner import _share_models

    policies.share_loaded_models(False)
    _share_models()
    assert not policies._SHARING
