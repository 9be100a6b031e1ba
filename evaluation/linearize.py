"""Local linear models of any controller around steady contact: Jacobians and frequency responses.

A stateless learned policy is a ≈ π(o), o the observation of :mod:`edgefollow.envs.observation`. Around
an operating point o* (a step of a nominal episode in steady contact) its first-order model is
a(k) ≈ π(o*) + J (o(k) - o*), and the observation's history makes that an IIR filter from the force
error e to the command v_n = v_max a: C(z) = v_max Σ_i ∂a/∂e(k-i) z^-i / (1 - v_max Σ_i ∂a/∂v_n(k-i) z^-i)
(:func:`~edgefollow.baselines.margins.controller_from_taps`). The preview window and v_d act on the known
contour only: they move the operating point, not the loop. J is computed by torch autograd in float64
through the saved VecNormalize scaling (x -> clip((x - mean)/sqrt(var + eps), ±clip_obs)) and the actor
network (PPO: the mean action; SAC: the tanh-squashed mean).

The check, and the model of a stateful controller: :func:`frequency_response` adds a periodic multisine
to the force error the controller sees (its history entries included, as a sensor offset would be) in
the model-backend env and reads C(e^{jωT}) = V_n(ω) / E_seen(ω) at the excited DFT bins, averaged over
whole periods after one period of transient. That is a ratio of the controller's own input and output,
so it holds in closed loop; for a nonlinear policy it is the describing function at that amplitude.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np
from edgefollow.envs.contours import Arc, Line
from edgefollow.envs.observation import ObservationLayout

#: Periods skipped before an operating point counts as steady (the start-up and the arc's entry).
TRANSIENT_STEPS = 40
#: Multisine of the frequency-response check: DFT length (control periods) and excited bins.
MULTISINE_PERIOD_STEPS = 256
MULTISINE_BINS = (2, 4, 8, 16, 32, 64, 96)
#: Amplitude of each tone (N): a few times the sensor noise, far inside the force band.
MULTISINE_AMPLITUDE_N = 0.3
#: Whole multisine periods analysed after the first (transient) one.
MULTISINE_ANALYSED_PERIODS = 2
#: Speed (m/s) of the frequency-response run: slow enough that the straight edge lasts the multisine.
MULTISINE_SPEED_M_S = 0.005


@dataclass(frozen=True)
class Actor:
    """A stateless policy's deterministic action as a float64 torch function of the raw observation.

    Attributes:
        forward: raw observations (n, obs_dim) -> actions (n, 1) before the final clip to [-1, 1].
        layout: the observation layout the policy reads.
        max_normal_speed: v_max in m/s (a = v_n / v_max).
    """

    forward: Callable[[Any], Any]
    layout: ObservationLayout
    max_normal_speed: float


def normalization(normalizer: Any) -> Callable[[Any], Any]:
    """SB3's frozen ``VecNormalize.normalize_obs`` as a float64 torch function (identity if None)."""
    import torch

    if normalizer is None or not normalizer.norm_obs:
        return lambda x: x
    rms = normalizer.obs_rms
    mean = torch.as_tensor(np.asarray(rms.mean, dtype=np.float64))
    scale = torch.as_tensor(np.sqrt(np.asarray(rms.var, dtype=np.float64) + normalizer.epsilon))
    bound = float(normalizer.clip_obs)
    return lambda x: torch.clamp((x - mean) / scale, -bound, bound)


def sb3_actor(model: Any, normalizer: Any, layout: ObservationLayout, max_normal_speed: float) -> Actor:
    """The :class:`Actor` of an SB3 PPO or SAC MLP policy with its (optional) VecNormalize statistics."""
    import copy

    import torch
    from stable_baselines3 import PPO, SAC

    normalize = normalization(normalizer)
    policy = model.policy
    if isinstance(model, PPO):
        net = copy.deepcopy(torch.nn.Sequential(*policy.mlp_extractor.policy_net, policy.action_net)).double()

        def ppo(x: Any) -> Any:
            return net(normalize(x))

        return Actor(ppo, layout, max_normal_speed)
    if isinstance(model, SAC):
        net = copy.deepcopy(torch.nn.Sequential(*policy.actor.latent_pi, policy.actor.mu)).double()
        space: Any = model.action_space
        low = torch.as_tensor(np.asarray(space.low, dtype=np.float64))
        high = torch.as_tensor(np.asarray(space.high, dtype=np.float64))

        def sac(x: Any) -> Any:
            return low + 0.5 * (torch.tanh(net(normalize(x))) + 1.0) * (high - low)  # SB3 unscale_action

        return Actor(sac, layout, max_normal_speed)
    raise ValueError(f"model: expected an SB3 PPO or SAC with an MLP policy, got {type(model).__name__}")


def learned_actor(controller: Any) -> Actor:
    """The :class:`Actor` of a :class:`~edgefollow.agents.policies.LearnedController` (not residual)."""
    if controller.base is not None:
        raise ValueError(
            f"controller: a residual agent ({controller.model_dir}) carries its base controller's filter state; "
            "expected a stateless agent (use frequency_response for it)"
        )
    from edgefollow.agents.policies import inference_env_config

    vmax = inference_env_config(controller.config).max_normal_speed
    layout = ObservationLayout(controller.preview_steps, controller.history)
    return sb3_actor(controller.model, controller.normalizer, layout, vmax)


def jacobians(actor: Actor, observations: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """∂a/∂o at every observation (n, obs_dim) and the unclipped actions (n,), by autograd in float64."""
    import torch

    x = torch.as_tensor(np.atleast_2d(np.asarray(observations, dtype=np.float64))).requires_grad_(True)
    actions = actor.forward(x)[:, 0]
    (grad,) = torch.autograd.grad(actions.sum(), x)  # rows are independent: row i's gradient is J_i
    return grad.detach().numpy(), actions.detach().numpy()


def taps(actor: Actor, jacobian: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(error taps b_0..b_h in 1/N, command taps c_1..c_h in s/m) of one Jacobian row."""
    parts = actor.layout.split(np.asarray(jacobian))
    return np.concatenate([parts["force_error"], parts["past_force_error"]]), parts["past_command"]


def jacobian_controller(actor: Actor, jacobian: np.ndarray) -> Any:
    """C(z) (e in N -> v_n in m/s) of one Jacobian row."""
    from edgefollow.baselines.margins import controller_from_taps

    errors, commands = taps(actor, jacobian)
    return controller_from_taps(errors, commands, actor.max_normal_speed)


def nominal_observations(
    policy: Any, task: str, speed: float, seed: int = 0, transient: int = TRANSIENT_STEPS, **env_kwargs: Any
) -> tuple[np.ndarray, np.ndarray]:
    """Observations of a model-backend episode at their steady-contact steps, and every force error.

    Steady contact: on a line piece (Straight) or on an arc piece (Curved), more than ``transient``
    periods after the episode's start or the piece's entry. ``env_kwargs``: the env's (e.g. a stiffness).
    """
    from edgefollow.envs import ENV_ID_OF_TASK

    env = gym.make(
        ENV_ID_OF_TASK[task], backend="model", tangential_speed=speed, disable_env_checker=True, **env_kwargs
    )
    try:
        obs, _ = env.reset(seed=seed)
        contour = env.unwrapped.contour  # type: ignore[attr-defined]
        piece = Arc if any(isinstance(p, Arc) for p in contour.pieces) else Line
        kept, errors, run, done = [], [], 0, False
        while not done:
            action, _ = policy.predict(obs, deterministic=True)
            obs, _, terminated, truncated, info = env.step(action)
            done = terminated or truncated
            on_piece = isinstance(contour.pieces[contour.index(float(info["arc_length"]))], piece)
            run = run + 1 if on_piece else 0
            errors.append(float(info["force_error"]))
            if run > transient and not done:
                kept.append(np.asarray(obs, dtype=np.float64))
    finally:
        env.close()
    if not kept:
        raise ValueError(f"task {task!r}: the nominal episode at {speed} m/s never reached steady contact")
    return np.array(kept), np.array(errors)


class MultisinePolicy:
    """Adds a periodic multisine s(k) to the force error a policy sees (current and past entries)."""

    def __init__(self, policy: Any, layout: ObservationLayout, max_normal_speed: float) -> None:
        self.policy, self.layout, self.vmax = policy, layout, max_normal_speed
        n = MULTISINE_PERIOD_STEPS
        k = np.arange(n)
        bins = np.array(MULTISINE_BINS)
        phases = np.pi * bins * (bins - 1) / bins.size  # Schroeder phases: a low crest factor
        self.signal = MULTISINE_AMPLITUDE_N * np.cos(2 * np.pi * np.outer(k, bins) / n + phases).sum(axis=1)
        self.step = 0
        self.seen: list[float] = []  # e(k) + s(k), N
        self.commands: list[float] = []  # v_n(k), m/s
        self.observations: list[np.ndarray] = []  # what the policy saw

    def injected(self, k: int) -> float:
        """s(k) in N (0 before the run)."""
        return float(self.signal[k % MULTISINE_PERIOD_STEPS]) if k >= 0 else 0.0

    def predict(self, observation: Any, state: Any = None, episode_start: Any = None, deterministic: bool = True):
        """The wrapped policy's action for the observation with s(k), s(k-1), ... added to e(k), e(k-1), ..."""
        obs = np.array(observation, dtype=np.float64)
        sl = self.layout.slices
        obs[sl["force_error"]] += self.injected(self.step)
        past = sl["past_force_error"]
        obs[past] += [self.injected(self.step - i) for i in range(1, past.stop - past.start + 1)]
        action, state = self.policy.predict(obs.astype(np.float32), state, episode_start, deterministic)
        self.seen.append(float(obs[0]))
        self.observations.append(obs)
        self.commands.append(float(np.clip(np.asarray(action).ravel()[0], -1.0, 1.0)) * self.vmax)
        self.step += 1
        return action, state


def frequency_response(
    policy: Any, layout: ObservationLayout, max_normal_speed: float, seed: int = 0, **env_kwargs: Any
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(frequencies in rad/s, C(e^{jωT}), the analysed observations) of ``policy``, in closed loop on Straight.

    Raises:
        ValueError: the episode ended before the analysed periods.
    """
    from edgefollow.envs import ENV_ID_OF_TASK
    from edgefollow.envs.loop import CONTROL_PERIOD_S

    probe = MultisinePolicy(policy, layout, max_normal_speed)
    env = gym.make(
        ENV_ID_OF_TASK["straight"],
        backend="model",
        tangential_speed=MULTISINE_SPEED_M_S,
        preview_steps=layout.preview_steps,
        history=layout.history,
        disable_env_checker=True,
        **env_kwargs,
    )
    n, periods = MULTISINE_PERIOD_STEPS, MULTISINE_ANALYSED_PERIODS
    try:
        obs, _ = env.reset(seed=seed)
        for _ in range((periods + 1) * n):
            obs, _, terminated, truncated, info = env.step(probe.predict(obs)[0])
            if terminated or truncated:
                raise ValueError(
                    f"frequency_response: the episode ended ({info['termination_reason']}) after {probe.step} of "
                    f"{(periods + 1) * n} periods; expected the straight edge to last the multisine"
                )
    finally:
        env.close()
    seen = np.array(probe.seen[n:]).reshape(periods, n)
    commands = np.array(probe.commands[n:]).reshape(periods, n)
    bins = list(MULTISINE_BINS)
    ratio = np.fft.fft(commands, axis=1)[:, bins].mean(axis=0) / np.fft.fft(seen, axis=1)[:, bins].mean(axis=0)
    return 2 * np.pi * np.array(bins) / (n * CONTROL_PERIOD_S), ratio, np.array(probe.observations[n:])
