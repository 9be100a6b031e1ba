"""The NumPy actor (agents/inference.py) gives SB3's deterministic action for every zoo agent."""

import numpy as np
import pytest
from edgefollow.agents import load_agent
from edgefollow.agents.inference import numpy_actor
from edgefollow.agents.zoo import zoo_agents


@pytest.mark.parametrize("name", zoo_agents())
def test_numpy_actor_equals_sb3_predict(name):
    agent = load_agent(name)
    assert agent._forward is not None  # every zoo architecture is known
    obs = np.random.default_rng(0).normal(scale=3.0, size=(256, agent.size)).astype(np.float32)
    normalized = agent.normalizer.normalize_obs(obs)
    expected, _ = agent.model.predict(normalized, deterministic=True)
    np.testing.assert_allclose(agent._forward(normalized), expected, rtol=0, atol=1e-5)
    single, _ = agent.predict(obs[0])
    assert single.shape == (1,) and -1.0 <= single[0] <= 1.0


def test_an_unknown_architecture_keeps_sb3_predict():
    import torch

    agent = load_agent("ppo")
    agent.model.policy.mlp_extractor.policy_net[1] = torch.nn.GELU()
    assert numpy_actor(agent.model) is None
