"""Privileged training: a critic that sees the episode's true physics, an actor that never does.

The asymmetric actor-critic (Pinto et al. 2018): at training time the value function also reads what the
episode drew (the true contact stiffness K_t, friction mu, sensor noise std, bias force, sensor delay and
tangential speed), which makes the advantage estimates of a randomized task far less noisy; the actor reads
the benchmark's observation only, so the deployed policy needs nothing the FEP/FDP controllers do not have.

:class:`PrivilegedObservation` appends the draws as :data:`PRIVILEGED_FEATURES` columns after the env's
observation (the batched model backend reports them; the terminal observation of a finished episode gets
that episode's, for the value bootstrap of a truncated episode). :class:`AsymmetricActorCriticPolicy` is
SB3's ``ActorCriticPolicy`` with two feature extractors: the actor's keeps the first ``actor_inputs``
columns (:class:`LeadingColumns`), the critic's all of them. The saved agent's :class:`LearnedController`
slices the observation statistics and the actor the same way, so it takes the env's observation space.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
from gymnasium import spaces
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor, FlattenExtractor, MlpExtractor
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper
from stable_baselines3.common.vec_env.base_vec_env import VecEnvObs, VecEnvStepReturn

#: The appended columns, in order (what the critic sees beyond the observation).
PRIVILEGED_FEATURES = (
    "log10_stiffness",  # log10(K_t / (N/m)), the true total contact stiffness
    "friction",  # Coulomb mu
    "force_noise_std",  # N
    "bias_force",  # N, f_d
    "measurement_delay",  # periods
    "log10_tangential_speed",  # log10(v_d / (m/s))
)


def privileged_features(draw: Any) -> np.ndarray:
    """(n, 6) float32 :data:`PRIVILEGED_FEATURES` of an :class:`~edgefollow.envs.config.EpisodeDraw`."""
    columns = (
        np.log10(np.asarray(draw.stiffness, dtype=np.float64)),
        np.asarray(draw.friction, dtype=np.float64),
        np.asarray(draw.force_noise_std, dtype=np.float64),
        np.asarray(draw.bias_force, dtype=np.float64),
        np.asarray(draw.measurement_delay, dtype=np.float64),
        np.log10(np.asarray(draw.tangential_speed, dtype=np.float64)),
    )
    return np.stack([np.atleast_1d(c) for c in columns], axis=-1).astype(np.float32)


def batched_model(venv: VecEnv) -> Any:
    """The :class:`~edgefollow.envs.batched.BatchedEdgeModel` under ``venv`` (its episode draws), or an error."""
    base = venv.unwrapped if isinstance(venv, VecEnvWrapper) else venv
    model = getattr(base, "model", None)
    if model is None or not hasattr(model, "draws"):
        raise ValueError(
            "privileged_critic: expected the batched model backend (env_kwargs.backend: model), which reports each "
            f"episode's draws; got {type(base).__name__}"
        )
    return model


class PrivilegedObservation(VecEnvWrapper):
    """Appends the episode's true physics (:data:`PRIVILEGED_FEATURES`) to every observation (training only)."""

    def __init__(self, venv: VecEnv) -> None:
        self.model = batched_model(venv)
        inner = venv.observation_space
        assert isinstance(inner, spaces.Box)
        self.actor_inputs = int(inner.shape[0])
        k = len(PRIVILEGED_FEATURES)
        low = np.concatenate([inner.low, np.full(k, -np.inf, dtype=np.float32)])
        high = np.concatenate([inner.high, np.full(k, np.inf, dtype=np.float32)])
        super().__init__(venv, observation_space=spaces.Box(low, high, dtype=np.float32))

    def _with_draws(self, obs: np.ndarray) -> np.ndarray:
        return np.concatenate([np.asarray(obs, dtype=np.float32), privileged_features(self.model.draws)], axis=1)

    def reset(self) -> VecEnvObs:
        """Reset and append the new episodes' draws."""
        return self._with_draws(np.asarray(self.venv.reset()))

    def step_wait(self) -> VecEnvStepReturn:
        """Append the (new) episodes' draws; a terminal observation gets its own episode's."""
        obs, rewards, dones, infos = self.venv.step_wait()
        for info in infos:
            if "terminal_observation" in info:
                extra = privileged_features(info["episode_draw"])[0]
                info["terminal_observation"] = np.concatenate([info["terminal_observation"], extra])
        return self._with_draws(np.asarray(obs)), rewards, dones, infos


class LeadingColumns(BaseFeaturesExtractor):
    """The first ``columns`` entries of a flat observation (the actor's view: no privileged columns)."""

    def __init__(self, observation_space: spaces.Box, columns: int) -> None:
        if not 1 <= columns <= int(np.prod(observation_space.shape)):
            raise ValueError(f"columns: expected 1..{int(np.prod(observation_space.shape))}, got {columns}")
        super().__init__(observation_space, features_dim=columns)
        self.columns = columns

    def forward(self, observations: torch.Tensor) -> torch.Tensor:
        """The leading columns."""
        return torch.flatten(observations, start_dim=1)[:, : self.columns]


class TwoInputMlpExtractor(MlpExtractor):
    """SB3's ``MlpExtractor`` with a policy net on ``actor_inputs`` features and a value net on ``critic_inputs``."""

    def __init__(self, actor_inputs: int, critic_inputs: int, net_arch: Any, activation_fn: type, device: Any) -> None:
        super().__init__(actor_inputs, net_arch, activation_fn, device)
        value = MlpExtractor(critic_inputs, net_arch, activation_fn, device)
        self.value_net = value.value_net
        self.latent_dim_vf = value.latent_dim_vf


class AsymmetricActorCriticPolicy(ActorCriticPolicy):
    """``MlpPolicy`` whose actor reads the first ``actor_inputs`` observation columns and whose critic reads all.

    Args:
        actor_inputs: The env's observation size (the privileged columns come after it).
        *args, **kwargs: Those of SB3's ``ActorCriticPolicy`` (``share_features_extractor`` is forced off).
    """

    def __init__(self, *args: Any, actor_inputs: int, **kwargs: Any) -> None:
        self.actor_inputs = int(actor_inputs)
        kwargs["share_features_extractor"] = False
        kwargs["features_extractor_class"] = FlattenExtractor
        super().__init__(*args, **kwargs)

    def _build_mlp_extractor(self) -> None:
        assert isinstance(self.observation_space, spaces.Box)
        self.pi_features_extractor = LeadingColumns(self.observation_space, self.actor_inputs)
        self.mlp_extractor = TwoInputMlpExtractor(
            self.actor_inputs, self.features_dim, self.net_arch, self.activation_fn, self.device
        )
