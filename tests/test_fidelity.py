"""Fidelity of the PyBullet PUMA 560 backend to the paper's robot and to the model backend."""

import gc
import resource

import gymnasium as gym
import numpy as np
import pytest
from edgefollow.envs import ENV_IDS, PAPER_TASKS, TASK_IDS
from edgefollow.envs.bullet import PyBulletBackend
from edgefollow.envs.edge_env import EdgeFollowEnv
from edgefollow.envs.loop import CONTROL_PERIOD_S, TOTAL_STIFFNESS_N_PER_M
from edgefollow.envs.sysid import identify
from gymnasium.utils.env_checker import check_env as gym_check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

from tests.helpers import connected_clients

from .conftest import LeadCompensator, run_episode

TASK_ENV = {task: env_id for env_id, task in TASK_IDS.items()}


def test_registered_ids_default_to_pybullet():
    env = gym.make("EdgeFollow/Straight-v0")
    assert env.unwrapped.backend.name == "pybullet"
    env.close()


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_env_checkers_on_pybullet(env_id):
    env = gym.make(env_id, backend="pybullet")
    gym_check_env(env.unwrapped, skip_render_check=True)
    sb3_check_env(env.unwrapped, warn=True)
    env.close()


def test_quasi_static_stiffness_within_3_percent():
    """Press into a straight edge in steps; the slope of sensed force over penetration is K_t."""
    env = EdgeFollowEnv(backend="pybullet", force_noise_std=0.0, friction=0.0, tangential_speed=0.001)
    env.reset(seed=0)
    depths, forces = [], []
    for _ in range(4):
        for a in [0.05] * 3 + [0.0] * 25:  # push 3 samples, then let the arm settle
            *_, info = env.step(np.array([a]))
        contour, law = env.contour, env.law
        p, n = contour.point(info["arc_length"]), contour.normal(info["arc_length"])
        tool = info["tool_position"]
        depths.append(law.tool_radius - ((tool[0] - p[0]) * n[0] + (tool[1] - p[1]) * n[1]))
        forces.append(info["contact_force"])
    stiffness = np.polyfit(depths, forces, 1)[0]
    assert stiffness == pytest.approx(TOTAL_STIFFNESS_N_PER_M, rel=0.03)
    env.close()


def test_system_identification_matches_eq15_to_10_hz():
    backend = PyBulletBackend(period=CONTROL_PERIOD_S)
    try:
        identified = identify(backend, samples=1500, seed=0)
    finally:
        backend.close()
    assert identified.max_gain_error_db < 1.0
    assert identified.max_phase_error_deg < 5.0


@pytest.mark.parametrize("task", PAPER_TASKS)
def test_model_and_pybullet_agree_within_15_percent(task):
    rms = {}
    for backend in ("model", "pybullet"):
        env = gym.make(TASK_ENV[task], backend=backend, tangential_speed=0.020)
        _, _, infos = run_episode(env, LeadCompensator(), seed=0)
        errors = np.array([i["force_error"] for i in infos[1:]])
        assert infos[-1]["is_success"]
        rms[backend] = float(np.sqrt(np.mean(errors**2)))
        env.close()
    assert rms["pybullet"] == pytest.approx(rms["model"], rel=0.15)


def test_rgb_array_from_the_pybullet_camera():
    env = gym.make("EdgeFollow/Curved-v0", backend="pybullet", render_mode="rgb_array")
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (480, 640, 3) and frame.dtype == np.uint8 and frame.std() > 0
    env.close()


def _cycles(n: int) -> None:
    for _ in range(n):
        env = gym.make("EdgeFollow/Step-v0", backend="pybullet")
        env.reset(seed=0)
        env.step(np.zeros(1, dtype=np.float32))
        env.close()


@pytest.mark.slow
def test_1000_make_reset_close_cycles_leak_nothing():
    _cycles(50)  # warm-up: caches, URDF file, allocator pools
    gc.collect()
    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    rss_before = _rss_kib()
    _cycles(1000)
    gc.collect()
    assert connected_clients() == 0
    assert _rss_kib() < 1.10 * rss_before, (before, rss_before, _rss_kib())


def test_make_close_cycles_leak_no_clients():
    _cycles(20)
    assert connected_clients() == 0


def _rss_kib() -> int:
    with open("/proc/self/status") as status:
        for line in status:
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
    raise RuntimeError("VmRSS not found")
