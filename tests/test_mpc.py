"""The constrained MPC baseline: FDP's LQ preview law when no constraint is active, hard input bound, soft band."""

from __future__ import annotations

import pickle

import gymnasium as gym
import numpy as np
import pytest
from edgefollow.baselines import make_controller
from edgefollow.baselines.design import design_fdp
from edgefollow.baselines.mpc import SATURATION_MARGIN, MPCController
from edgefollow.envs.observation import ObservationLayout

WIDE_BAND = {"min_force": 0.01, "max_force": 400.0}  # N: no predicted force comes near either end
ACTION_TOL = 1e-6
U_TOL = 1e-3  # N/s of u = K_t v_n: 1e-3 N/s is 7e-7 of the action's full scale (K_t 0.1 m/s = 1,385 N/s)


def lockstep(names: tuple[str, ...], env_id: str, speed: float, **env_kwargs):
    """Drive the env with the first controller; every controller sees the same observations.

    Returns: actions (steps, len(names)) and, per step, the first controller's estimate and window.
    """
    env = gym.make(env_id, backend="model", tangential_speed=speed, **env_kwargs)
    policies = [make_controller(name, env) for name in names]
    obs, _ = env.reset(seed=0)
    actions, estimates = [], []
    while True:
        row = [float(p.predict(obs)[0][0]) for p in policies]
        actions.append(row)
        estimates.append((policies[0].x_hat[0].copy(), policies[0]._u[0]))
        obs, _, terminated, truncated, _ = env.step(np.array([row[0]], dtype=np.float32))
        if terminated or truncated:
            env.close()
            return np.array(actions), estimates, policies


@pytest.mark.parametrize("name", ["mpc", "mpc_long"])
@pytest.mark.parametrize("env_id", ["EdgeFollow/Step-v0", "EdgeFollow/Curved-v0"])
def test_mpc_without_active_constraints_is_fdp(name: str, env_id: str) -> None:
    """A wide band, small errors: u_0 equals FDP's u = -K x̂ - K_p x̄_p (terminal cost = the LQ value)."""
    actions, estimates, policies = lockstep((name, "fdp"), env_id, 0.020, **WIDE_BAND)
    assert len(actions) > 100
    assert np.max(np.abs(actions[:, 0] - actions[:, 1])) <= ACTION_TOL
    design = design_fdp(5)  # the LQ preview law of the same cost, from the design code
    assert policies[0].design.K == pytest.approx(design.K, rel=0, abs=0)
    assert np.max(policies[0].last_slack) <= 1e-6


def test_mpc_u_equals_the_lq_preview_law_of_its_estimate() -> None:
    """Per step, the QP's u_0 equals -K x̂(k) - K_p x̄_p(k) of design_fdp for the estimate it used."""
    env = gym.make("EdgeFollow/Curved-v0", backend="model", tangential_speed=0.020, **WIDE_BAND)
    mpc = make_controller("mpc", env)
    design = design_fdp(5)
    obs, _ = env.reset(seed=1)
    window = ObservationLayout(5, 4).slices["preview"]
    worst = 0.0
    for _ in range(200):
        action, _ = mpc.predict(obs)
        lq = -float(mpc.x_hat[0] @ design.K) - float(obs[window] @ design.Kp)
        worst = max(worst, abs(mpc._u[0] - lq))
        obs, _, terminated, truncated, _ = env.step(action)
        assert not (terminated or truncated)
    assert worst <= U_TOL


def observation(force_error_n: float, preview_n: float = 0.0) -> np.ndarray:
    """One observation of the default layout (N_p = 5, history 4) at 50 mm/s."""
    layout = ObservationLayout(5, 4)
    obs = np.zeros(layout.size, dtype=np.float32)
    obs[0] = force_error_n
    obs[layout.slices["preview"]] = preview_n
    obs[-1] = 0.05
    return obs


@pytest.mark.parametrize(("force_error_n", "sign"), [(150.0, -1.0), (-150.0, 1.0)])
def test_mpc_input_bound_is_hard(force_error_n: float, sign: float) -> None:
    """Far outside the band the QP stays feasible, the action sits at the bound, and the slack is used."""
    env = gym.make("EdgeFollow/Step-v0", backend="model")
    mpc = make_controller("mpc", env)
    for _ in range(3):
        action, _ = mpc.predict(observation(force_error_n))
        assert float(action[0]) == pytest.approx(sign * (1.0 - SATURATION_MARGIN), abs=1e-6)
    assert mpc.last_slack[0] > 0.0


def test_mpc_infeasible_band_keeps_a_feasible_qp() -> None:
    """A preview that no bounded input can follow (the workpiece 300 N in 5 steps): solved, with slack."""
    env = gym.make("EdgeFollow/Step-v0", backend="model")
    mpc = make_controller("mpc", env)
    action, _ = mpc.predict(observation(0.0, preview_n=-300.0))
    assert abs(float(action[0])) <= 1.0 - SATURATION_MARGIN + 1e-7
    assert mpc.last_slack[0] > 1.0


def test_mpc_batches_rows_like_single_envs_and_pickles() -> None:
    """Two rows of one batch act as two single controllers; the pickled controller rebuilds its QPs."""
    env = gym.make("EdgeFollow/Step-v0", backend="model")
    batch, single = make_controller("mpc", env), make_controller("mpc", env)
    rows = np.stack([observation(2.0, -0.5), observation(-3.0, 0.4)])
    actions, _ = batch.predict(rows)
    assert actions.shape == (2, 1)
    assert float(actions[1, 0]) == pytest.approx(float(single.predict(rows[1])[0][0]), abs=1e-7)
    copy = pickle.loads(pickle.dumps(batch))
    assert copy.solvers == []
    assert float(copy.predict(rows[0])[0][0]) == pytest.approx(float(actions[0, 0]), abs=1e-7)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"horizon": 0}, "horizon: expected an integer number of steps N >= 1, got 0"),
        ({"horizon": 2.5}, "horizon: expected an integer"),
        ({"horizon": True}, "horizon: expected an integer"),
        ({"horizon": 5, "slack_penalty": -1.0}, "slack_penalty: expected a finite number > 0, got -1.0"),
    ],
)
def test_mpc_rejects_bad_arguments(kwargs: dict, match: str) -> None:
    env = gym.make("EdgeFollow/Step-v0", backend="model")
    with pytest.raises(ValueError, match=match):
        MPCController(env, design_fdp(5), **kwargs)


def test_mpc_design_must_fit_the_window() -> None:
    env = gym.make("EdgeFollow/Step-v0", backend="model", preview_steps=3)
    with pytest.raises(ValueError, match="design: expected N_p <= the env's preview_steps = 3"):
        MPCController(env, design_fdp(5), horizon=5)
