"""Shared test helpers."""

from __future__ import annotations

import numpy as np
import pytest
from edgefollow.envs.loop import CONTROL_PERIOD_S

import edgefollow  # noqa: F401  (registers the ids)

#: Yong eq. (17): H(z) = 2.058e-3 (z - 0.5890) / (z + 0.5650), wired in the tests independently of baselines/.
LEAD_GAIN, LEAD_ZERO, LEAD_POLE = 2.058e-3, 0.5890, -0.5650


class LeadCompensator:
    """v_n(k) = -0.565 v_n(k-1) + g (f_e(k) - 0.589 f_e(k-1)) on f_e = -e, for a batch of envs."""

    def __init__(self, max_normal_speed: float = 0.1, n: int = 1) -> None:
        self.scale, self.v, self.fe = max_normal_speed, np.zeros(n), None

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        fe = -np.atleast_2d(obs)[:, 0].astype(np.float64)
        if self.fe is None:
            self.fe = fe.copy()
        self.v = LEAD_POLE * self.v + LEAD_GAIN * (fe - LEAD_ZERO * self.fe)
        self.fe = fe
        return np.clip(self.v / self.scale, -1.0, 1.0)[:, None]


def lead_dc_gain() -> float:
    """H(1) in (m/s)/N."""
    return LEAD_GAIN * (1.0 - LEAD_ZERO) / (1.0 - LEAD_POLE)


def run_episode(env, controller=None, seed: int = 0, max_steps: int = 100_000):
    """Roll out one episode; returns (observations, rewards, infos)."""
    controller = controller or LeadCompensator(env.unwrapped.config.max_normal_speed)
    obs, info = env.reset(seed=seed)
    observations, rewards, infos = [obs], [], [info]
    for _ in range(max_steps):
        obs, reward, terminated, truncated, info = env.step(controller(obs)[0].astype(np.float32))
        observations.append(obs)
        rewards.append(reward)
        infos.append(info)
        if terminated or truncated:
            break
    return np.array(observations), np.array(rewards), infos


@pytest.fixture
def period() -> float:
    return CONTROL_PERIOD_S
