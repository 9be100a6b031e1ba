"""The clairvoyant limit: the LP bound on the paper's linear loop and its replayed certificate."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from edgefollow.baselines import make_controller
from edgefollow.baselines.limit_lp import clairvoyant_limit, limit_problem
from edgefollow.envs.config import MAX_TANGENTIAL_SPEED_M_S
from edgefollow.evaluation import limit
from edgefollow.evaluation.config import CLASSICAL_CONTROLLERS, SearchGrid

RESOLUTION_M_S = 0.001
PAPER_ENV_IDS = {"straight": "EdgeFollow/Straight-v0", "step": "EdgeFollow/Step-v0", "curved": "EdgeFollow/Curved-v0"}


def contour_and_config(task: str, seed: int = 0, **env_kwargs):
    """The contour and config of a limit task's env (noise off; ``env_kwargs`` on top)."""
    from edgefollow.evaluation.runner import env_of_task

    env_id, extra = env_of_task(task)
    env = gym.make(env_id, backend="model", **{**limit.LIMIT_ENV, **extra, **env_kwargs})
    env.reset(seed=seed)
    return env.unwrapped.contour, env.unwrapped.config


def bound_of(task: str, seeds: tuple[int, ...] = (0,)) -> float:
    """The lowest bound over ``seeds`` (a tolerable speed must complete every seed's contour), m/s."""
    return min(
        clairvoyant_limit(*contour_and_config(task, seed), RESOLUTION_M_S, MAX_TANGENTIAL_SPEED_M_S)[0]
        for seed in seeds
    )


def test_straight_without_friction_is_at_the_cap() -> None:
    """No geometry and no drift: u = 0 keeps e = 0 at every speed, so the bound is the search's cap."""
    contour, config = contour_and_config("straight", friction=0.0)
    bound, margins = clairvoyant_limit(contour, config, RESOLUTION_M_S, MAX_TANGENTIAL_SPEED_M_S)
    assert bound == MAX_TANGENTIAL_SPEED_M_S
    assert margins[bound] == pytest.approx(config.force_ceiling - config.bias_force, abs=1e-6)
    problem = limit_problem(contour, config, bound)
    assert np.all(problem.workpiece == 0.0) and problem.drift == 0.0


def test_limit_is_reproducible() -> None:
    contour, config = contour_and_config("step")
    first = clairvoyant_limit(contour, config, RESOLUTION_M_S, MAX_TANGENTIAL_SPEED_M_S)
    assert clairvoyant_limit(contour, config, RESOLUTION_M_S, MAX_TANGENTIAL_SPEED_M_S) == first
    bound, margins = first
    assert 0.0 < bound < MAX_TANGENTIAL_SPEED_M_S
    assert margins[bound] >= 0.0 > margins[round(bound + RESOLUTION_M_S, 9)]


def test_linear_loop_predicts_the_straight_edge_with_friction() -> None:
    """Open loop on Straight (friction drift only), the env's force error follows the LP's to 0.2 N."""
    speed = 0.100
    problem, solution = limit.solve_at("straight", 0, speed)
    env, _ = limit.task_env("straight", 0, speed, "model")
    errors = []
    for u in solution.u:
        obs, _, terminated, truncated, info = env.step(np.array([u / problem.u_max], dtype=np.float32))
        errors.append(float(obs[0]))
        if terminated or truncated:
            break
    assert info["is_success"] and len(errors) == problem.periods
    assert np.max(np.abs(np.array(errors[:-1]) - solution.force_error[: len(errors) - 1])) <= 0.2


def test_certificate_replays_through_gym_make(tmp_path) -> None:
    """The saved certificate completes the contour when replayed open loop through gym.make."""
    rows = limit.run_limit((("straight", 0),), ("model",), tmp_path)
    assert rows[0]["bound_mm_s"] == rows[0]["achieved_model_mm_s"] == MAX_TANGENTIAL_SPEED_M_S * 1e3
    data = np.load(tmp_path / rows[0]["certificate"])
    env = gym.make(
        "EdgeFollow/Straight-v0", backend="model", force_noise_std=0.0, tangential_speed=float(data["speed_m_s"])
    )
    env.reset(seed=int(data["seed"]))
    for a in data["action"]:
        _, _, terminated, truncated, info = env.step(np.array([a], dtype=np.float32))
        if terminated or truncated:
            break
    assert info["is_success"]
    assert limit.read_limits(tmp_path / limit.LIMIT_FILE) == {"straight": 500.0}
    assert limit.read_limits(tmp_path / "absent.csv") is None


@pytest.mark.parametrize("task", ["step", "curved"])
def test_no_classical_controller_completes_above_the_bound(task: str) -> None:
    """Just above the bound every classical controller fails (a pass there would be a bug in one of the two)."""
    contour, config = contour_and_config(task)
    bound, _ = clairvoyant_limit(contour, config, RESOLUTION_M_S, MAX_TANGENTIAL_SPEED_M_S)
    speed = round(bound + RESOLUTION_M_S, 9)
    for name in CLASSICAL_CONTROLLERS:
        env = gym.make(PAPER_ENV_IDS[task], backend="model", force_noise_std=0.0, tangential_speed=speed)
        policy = make_controller(name, env)
        obs, _ = env.reset(seed=0)
        while True:
            obs, _, terminated, truncated, info = env.step(policy.predict(obs)[0])
            if terminated or truncated:
                break
        assert not info["is_success"], f"{name} completes {task} at {speed} m/s, above the bound {bound} m/s"


@pytest.mark.slow
def test_bound_is_above_every_classical_tolerable_speed() -> None:
    """The speed search of every classical controller (model backend, seeds 0-4) stays below each bound."""
    from edgefollow.evaluation.config import EvaluateConfig, PreviewStudy
    from edgefollow.evaluation.executors import LocalExecutor
    from edgefollow.evaluation.sweep import run_evaluation

    tasks = ("straight", "step", "curved", "random")
    config = EvaluateConfig(
        backend="model",
        controllers=CLASSICAL_CONTROLLERS,
        path_controllers=(),
        tasks=tasks,
        sweep_speeds_m_s=(),
        search=SearchGrid(),
        preview_study=PreviewStudy(enabled=False),
    )
    with LocalExecutor(workers=1, progress=False, batch=True) as executor:
        results = run_evaluation(config, executor)
    bounds = {task: bound_of(task, config.seeds if task == "random" else (0,)) for task in tasks}
    assert len(results.speeds) == len(tasks) * len(CLASSICAL_CONTROLLERS)
    for study, speed in results.speeds.items():
        task = study.setting.task
        assert speed.highest_pass <= bounds[task], (study.setting.controller, task, speed.highest_pass, bounds[task])
