"""The deterministic action of a saved agent's actor as a NumPy forward pass (evaluation speed).

SB3's ``predict`` spends most of a call in torch dispatch for a [64, 64] network, more than an env step of
the model backend costs; the same network in NumPy is an order of magnitude faster
(docs/performance.md#design-measurements-behind-the-code). :func:`numpy_actor` reads the actor's
layers once (PPO: ``mlp_extractor.policy_net`` + ``action_net`` on the actor's columns; SAC:
``actor.latent_pi`` + ``mu`` and the tanh squash) and returns a function of the normalized observation
batch with SB3's deterministic post-processing (PPO: the mean action clipped to the action space; SAC: the
squashed mean unscaled to it). The arithmetic is float32 like torch's, but NumPy's matrix product sums in
another order, so an action can differ from SB3's in the last bits (tested within 1e-5); it is used only
for deterministic evaluation, never in training. An architecture it does not know returns None (the caller
keeps SB3's ``predict``).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

Forward = Callable[[np.ndarray], np.ndarray]


def _activation(module: Any) -> Callable[[np.ndarray], np.ndarray] | None:
    import torch

    if isinstance(module, torch.nn.Tanh):
        return np.tanh
    if isinstance(module, torch.nn.ReLU):
        return lambda x: np.maximum(x, np.float32(0.0))
    if isinstance(module, torch.nn.LeakyReLU):
        slope = np.float32(module.negative_slope)
        return lambda x: np.where(x >= 0, x, slope * x)
    return None


def _linear(weight: np.ndarray, bias: np.ndarray) -> Callable[[np.ndarray], np.ndarray]:
    w, b = weight.astype(np.float32).T.copy(), bias.astype(np.float32).copy()

    def linear(x: np.ndarray) -> np.ndarray:
        # Row by row ((n, 1, k) @ (k, m)): each row's product is the one of a batch of one, so an action
        # does not depend on the batch it is computed in (a (n, k) product sums in another order).
        return (x[..., None, :] @ w)[..., 0, :] + b

    return linear


def _layers(modules: Any) -> list[Callable[[np.ndarray], np.ndarray]] | None:
    """NumPy versions of a Sequential of Linear layers and known activations (None if any is unknown)."""
    import torch

    out: list[Callable[[np.ndarray], np.ndarray]] = []
    for module in modules:
        if isinstance(module, torch.nn.Linear):
            out.append(_linear(module.weight.detach().numpy(), module.bias.detach().numpy()))
        else:
            act = _activation(module)
            if act is None:
                return None
            out.append(act)
    return out


def _forward(layers: list[Callable[[np.ndarray], np.ndarray]], obs: np.ndarray) -> np.ndarray:
    x = np.asarray(obs, dtype=np.float32)
    for layer in layers:
        x = layer(x)
    return x


def _flat_features(extractor: Any) -> bool:
    from edgefollow.agents.privileged import LeadingColumns
    from stable_baselines3.common.torch_layers import FlattenExtractor

    return isinstance(extractor, FlattenExtractor | LeadingColumns)


def numpy_actor(model: Any) -> Forward | None:
    """The deterministic action of ``model`` (an SB3 PPO or SAC with an MLP policy) in NumPy, or None."""
    from stable_baselines3 import PPO, SAC

    policy = model.policy
    low = np.asarray(model.action_space.low, dtype=np.float32)
    high = np.asarray(model.action_space.high, dtype=np.float32)
    if isinstance(model, PPO):
        if getattr(policy, "squash_output", False) or not _flat_features(policy.pi_features_extractor):
            return None
        ppo_layers = _layers([*policy.mlp_extractor.policy_net, policy.action_net])
        if ppo_layers is None:
            return None

        columns = getattr(policy.pi_features_extractor, "columns", None)  # the actor's view (agents/privileged.py)

        def ppo(obs: np.ndarray) -> np.ndarray:
            return np.clip(_forward(ppo_layers, obs if columns is None else obs[:, :columns]), low, high)

        return ppo
    if isinstance(model, SAC):
        actor = policy.actor
        if not _flat_features(actor.features_extractor) or getattr(actor, "use_sde", False):
            return None
        sac_layers = _layers([*actor.latent_pi, actor.mu])
        if sac_layers is None:
            return None

        def sac(obs: np.ndarray) -> np.ndarray:
            squashed = np.tanh(_forward(sac_layers, obs))
            return low + (np.float32(0.5) * (squashed + np.float32(1.0)) * (high - low))  # SB3 unscale_action

        return sac
    return None
