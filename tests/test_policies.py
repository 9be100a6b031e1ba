"""Classical controllers as policies: closed-loop behaviour on the paper's tasks, batching, resets, registry."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from edgefollow.baselines import CONTROLLER_NAMES, PreviewController, make_controller, register_controller
from edgefollow.baselines.policies import integrator_direction
from edgefollow.baselines.registry import CONTROLLERS
from edgefollow.envs import ENV_IDS, PAPER_TASKS, TASK_IDS
from edgefollow.envs.config import PREVIEW_MODELS
from edgefollow.envs.edge_env import EdgeFollowEnv

TASK_ENV_IDS = {task: env_id for env_id, task in TASK_IDS.items()}
PAPER_ENV_IDS = [TASK_ENV_IDS[task] for task in PAPER_TASKS]
PREVIEW_NAMES = ("fep", "fdp")
SLOW_SPEED_M_S = 0.015
CURVED_SPEED_M_S = 0.020
SEEDS = (0, 1, 2)
TRANSIENT_STEPS = 40  # 1.1 s; the slowest closed-loop pole has |p| < 0.66
HOLD_TOL_N = 0.05


def make_env(env_id: str, **kwargs) -> gym.Env:
    """The env on the planar model backend (the compiled loop of docs/design.md §1)."""
    return gym.make(env_id, **{"backend": "model", **kwargs})


def rollout(name: str, env_id: str, seed: int = 0, controller_kwargs: dict | None = None, **env_kwargs):
    """Run one episode; return (info of the last step, force errors (N), actions)."""
    env = make_env(env_id, **env_kwargs)
    policy = make_controller(name, env, **(controller_kwargs or {}))
    obs, info = env.reset(seed=seed)
    errors, actions, start = [], [], True
    while True:
        action, _ = policy.predict(obs, episode_start=np.array([start]))
        start = False
        obs, _, terminated, truncated, info = env.step(action)
        errors.append(info["force_error"])
        actions.append(float(action[0]))
        if terminated or truncated:
            env.close()
            return info, np.array(errors), np.array(actions)


def record_observations(env_id: str, seed: int, steps: int, **env_kwargs) -> np.ndarray:
    """Observations of an episode driven by the standard controller."""
    env = make_env(env_id, **env_kwargs)
    policy = make_controller("standard", env)
    obs, _ = env.reset(seed=seed)
    history = [obs]
    for _ in range(steps - 1):
        obs, _, terminated, truncated, _ = env.step(policy.predict(obs)[0])
        history.append(obs)
        assert not (terminated or truncated)
    return np.array(history)


def test_paper_env_ids_are_registered() -> None:
    assert set(PAPER_ENV_IDS) <= set(ENV_IDS)


COMPLETION_CASES = [(name, env_id) for name in CONTROLLER_NAMES for env_id in PAPER_ENV_IDS]


@pytest.mark.parametrize(("name", "env_id"), COMPLETION_CASES)
def test_every_controller_completes_the_paper_tasks_at_15_mm_s(name: str, env_id: str) -> None:
    info, errors, actions = rollout(name, env_id, tangential_speed=SLOW_SPEED_M_S)
    assert info["is_success"], info["termination_reason"]
    assert np.all(np.abs(actions) <= 1.0)
    assert np.all(np.isfinite(errors))


@pytest.mark.parametrize("name", PREVIEW_NAMES)
def test_preview_reduces_rms_force_error_on_curved_at_20_mm_s(name: str) -> None:
    def mean_rms(controller: str) -> float:
        runs = [rollout(controller, TASK_ENV_IDS["curved"], s, tangential_speed=CURVED_SPEED_M_S) for s in SEEDS]
        return float(np.mean([np.sqrt(np.mean(errors**2)) for _, errors, _ in runs]))

    assert mean_rms(name) < mean_rms("standard")


# The compliance controller (Kazerooni) is excluded: its proportional part h ~ 1/E corrects the approach's
# -10 N in about one period and overshoots the band (a measured property, tests/test_compliance.py).
PAPER_CONTROLLERS = tuple(name for name in CONTROLLER_NAMES if name != "compliance")


@pytest.mark.parametrize("model", PREVIEW_MODELS)
@pytest.mark.parametrize("rebase", [True, False])
@pytest.mark.parametrize("name", PAPER_CONTROLLERS)
def test_frictionless_straight_edge_holds_the_bias_force(name: str, rebase: bool, model: str) -> None:
    # Start from the approach (f = 2 N, e = -10 N): a wrong sign anywhere would diverge.
    kwargs = {"rebase": rebase} if name in PREVIEW_NAMES else None
    info, errors, _ = rollout(
        name,
        TASK_ENV_IDS["straight"],
        controller_kwargs=kwargs,
        friction=0.0,
        force_noise_std=0.0,
        start="approach",
        preview_model=model,
    )
    assert info["is_success"]
    assert abs(errors[0]) > 1.0  # the transient is really there
    assert np.max(np.abs(errors[TRANSIENT_STEPS:])) < HOLD_TOL_N


def _mean_rms(controller: str, task: str, **env_kwargs) -> float:
    runs = [rollout(controller, TASK_ENV_IDS[task], s, tangential_speed=CURVED_SPEED_M_S, **env_kwargs) for s in SEEDS]
    return float(np.mean([np.sqrt(np.mean(errors**2)) for _, errors, _ in runs]))


@pytest.mark.parametrize("name", PREVIEW_NAMES)
def test_geometry_preview_is_yong_fig_8_on_straight_and_helps_on_curved(name: str) -> None:
    """Yong §5.2 / Fig. 8: on a straight edge preview "does not really reduce the force error" (the
    geometry window is 0 there); on the arc it does (§5.4)."""
    straight = _mean_rms(name, "straight"), _mean_rms(f"{name}_nopreview", "straight")
    assert straight[0] == pytest.approx(straight[1], rel=0.15)
    assert _mean_rms(name, "curved") < _mean_rms(f"{name}_nopreview", "curved")


@pytest.mark.parametrize("name", PREVIEW_NAMES)
def test_path_preview_cancels_the_friction_drift_on_straight(name: str) -> None:
    assert _mean_rms(name, "straight", preview_model="path") < 0.2 * _mean_rms(f"{name}_nopreview", "straight")


def test_the_two_windows_coincide_where_the_force_is_the_edge_normal() -> None:
    """Frictionless, noiseless, one contact (Curved): the force frame is the true edge normal, so the path
    and geometry windows (and so the rebased estimators) are the same."""
    kwargs = {"friction": 0.0, "force_noise_std": 0.0}
    geometry = record_observations(TASK_ENV_IDS["curved"], 0, 200, preview_model="geometry", **kwargs)
    path = record_observations(TASK_ENV_IDS["curved"], 0, 200, preview_model="path", **kwargs)
    np.testing.assert_allclose(geometry, path, rtol=0.0, atol=1e-4)
    assert np.max(geometry[:, 5]) > 1.0  # the window really saw the arc (x_p(k+5) ~ 1.2 N at 20 mm/s)


@pytest.mark.parametrize("model", PREVIEW_MODELS)
def test_rebase_lowers_the_corner_peak_of_fep(model: str) -> None:
    """docs/design.md §2: the estimator's origin moves with the window's; without the shift FEP's corner peak grows."""
    kwargs = {"friction": 0.0, "force_noise_std": 0.0, "tangential_speed": CURVED_SPEED_M_S, "preview_model": model}
    runs = [rollout("fep", TASK_ENV_IDS["step"], controller_kwargs={"rebase": r}, **kwargs) for r in (True, False)]
    peaks = [np.max(np.abs(errors[TRANSIENT_STEPS:])) for _, errors, _ in runs]
    assert peaks[0] < peaks[1]


@pytest.mark.parametrize("name", CONTROLLER_NAMES)
def test_batch_predict_equals_per_env_predict(name: str) -> None:
    steps = 60
    sequences = [record_observations(TASK_ENV_IDS["curved"], seed, steps) for seed in SEEDS]
    env = make_env(TASK_ENV_IDS["curved"])
    batched = make_controller(name, env)
    singles = [make_controller(name, env) for _ in SEEDS]
    for k in range(steps):
        batch = np.stack([seq[k] for seq in sequences])
        actions, state = batched.predict(batch, episode_start=np.full(len(SEEDS), k == 0))
        assert actions.shape == (len(SEEDS), 1) and actions.dtype == np.float32 and state is None
        for i, policy in enumerate(singles):
            single, _ = policy.predict(sequences[i][k])
            assert single.shape == (1,)
            np.testing.assert_allclose(actions[i], single, rtol=1e-6, atol=1e-7)


@pytest.mark.parametrize("name", CONTROLLER_NAMES)
def test_episode_start_resets_the_state(name: str) -> None:
    sequence = record_observations(TASK_ENV_IDS["step"], 0, 40, tangential_speed=CURVED_SPEED_M_S)
    policy = make_controller(name, make_env(TASK_ENV_IDS["step"]))

    def run() -> np.ndarray:
        return np.array([policy.predict(obs, episode_start=np.array([k == 0]))[0] for k, obs in enumerate(sequence)])

    first, second = run(), run()
    np.testing.assert_array_equal(first, second)
    assert np.ptp(first) > 0.0  # the controller really had state to forget


def test_episode_start_resets_only_flagged_rows() -> None:
    sequence = record_observations(TASK_ENV_IDS["curved"], 0, 20)
    policy = make_controller("fep", make_env(TASK_ENV_IDS["curved"]))
    for obs in sequence:
        policy.predict(np.stack([obs, obs]))
    fresh = make_controller("fep", make_env(TASK_ENV_IDS["curved"]))
    actions, _ = policy.predict(np.stack([sequence[0], sequence[0]]), episode_start=np.array([True, False]))
    np.testing.assert_array_equal(actions[0], fresh.predict(sequence[0])[0])
    assert actions[1, 0] != actions[0, 0]


@pytest.mark.parametrize("name", ["fep_nopreview", "fdp_nopreview", "standard"])
def test_no_preview_controllers_ignore_the_window(name: str) -> None:
    env = make_env(TASK_ENV_IDS["curved"])
    sequence = record_observations(TASK_ENV_IDS["curved"], 0, 30)
    window = env.unwrapped.layout.slices["preview"]
    scrambled = sequence.copy()
    scrambled[:, window] = np.random.default_rng(0).normal(0.0, 5.0, scrambled[:, window].shape)
    plain, other = make_controller(name, env), make_controller(name, env)
    for a, b in zip(sequence, scrambled, strict=True):
        np.testing.assert_array_equal(plain.predict(a)[0], other.predict(b)[0])


@pytest.mark.parametrize("name", PREVIEW_NAMES)
def test_rebase_direction_is_the_integrator_mode_and_leaves_the_law_shift_invariant(name: str) -> None:
    policy = make_controller(name, make_env(TASK_ENV_IDS["straight"]))
    assert isinstance(policy, PreviewController)
    d, v = policy.design, integrator_direction(policy.design)
    np.testing.assert_allclose(d.Phi @ v, v, atol=1e-12)
    assert float((d.H @ v)[0]) == pytest.approx(1.0)
    assert float(d.K @ v) == pytest.approx(-float(np.sum(d.Kp)), rel=1e-9)  # K v = -Σ K_p


def test_preview_design_follows_the_env_window() -> None:
    env = make_env(TASK_ENV_IDS["curved"], preview_steps=2)
    assert make_controller("fep", env).design.preview_steps == 2
    with pytest.warns(UserWarning, match="N_p = 2"):
        assert make_controller("fdp", env, preview_steps=5).design.preview_steps == 2
    assert make_controller("fdp", env, preview_steps=1).design.preview_steps == 1
    assert make_controller("fep_nopreview", env).design.preview_steps == 0
    assert not make_controller("fep_nopreview", env).rebase


def test_controllers_accept_vector_envs() -> None:
    envs = gym.make_vec(TASK_ENV_IDS["straight"], num_envs=2, backend="model", tangential_speed=SLOW_SPEED_M_S)
    policy = make_controller("fdp", envs)
    obs, _ = envs.reset(seed=0)
    actions, _ = policy.predict(obs)
    assert actions.shape == (2, 1)
    envs.close()


@pytest.mark.parametrize(
    ("call", "error", "match"),
    [
        (lambda env: make_controller("fepp", env), ValueError, "Did you mean 'fep'"),
        (lambda env: make_controller("nonsense", env), ValueError, "expected one of"),
        (lambda env: make_controller("fep", env, rebse=False), TypeError, "rebse"),
        (lambda env: make_controller("standard", env, rebase=False), TypeError, "rebase"),
        (lambda env: make_controller("fep", object()), ValueError, "EnvConfig"),
        (lambda env: make_controller("fep", env).predict(np.zeros(3)), ValueError, "expected shape"),
        (lambda env: make_controller("fep", env).predict(np.zeros((2, 3))), ValueError, "expected shape"),
        (lambda env: register_controller("fep", lambda env: None), ValueError, "already registered"),
        (lambda env: register_controller("", lambda env: None), ValueError, "non-empty"),
        (lambda env: register_controller("x", 3), ValueError, "callable"),
        (lambda env: make_controller("fep", make_env(TASK_ENV_IDS["straight"], period=0.01)), ValueError, "period"),
    ],
)
def test_make_controller_errors(call, error: type[Exception], match: str) -> None:
    with pytest.raises(error, match=match):
        call(make_env(TASK_ENV_IDS["straight"]))


def test_episode_start_shape_is_checked() -> None:
    env = make_env(TASK_ENV_IDS["straight"])
    policy = make_controller("standard", env)
    obs, _ = env.reset(seed=0)
    policy.predict(np.stack([obs, obs]))
    with pytest.raises(ValueError, match="episode_start"):
        policy.predict(np.stack([obs, obs]), episode_start=np.array([True, False, True]))


def test_register_controller_adds_a_factory() -> None:
    def factory(env, gain: float = 1.0):
        return make_controller("standard", env)

    register_controller("test_dummy", factory)
    try:
        assert make_controller("test_dummy", make_env(TASK_ENV_IDS["straight"]), gain=2.0) is not None
    finally:
        del CONTROLLERS["test_dummy"]


@pytest.mark.parametrize("task", ["straight", "step", "random"])
def test_the_standard_controllers_one_env_path_is_the_batched_path_bit_for_bit(task: str) -> None:
    """StandardController.predict on one env's observation (Python floats) against the batched NumPy path."""
    env = EdgeFollowEnv(task=task, backend="model", tangential_speed=0.04)
    fast, batched = make_controller("standard", env), make_controller("standard", env)
    obs, _ = env.reset(seed=2)
    for _ in range(400):
        action, _ = fast.predict(obs)
        reference, _ = batched.predict(obs, episode_start=np.array([False]))  # the batched path
        assert action.dtype == reference.dtype == np.float32 and action.shape == reference.shape == (1,)
        assert action.tobytes() == reference.tobytes()
        obs, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            break
    assert fast.num_envs == 1 and fast.lead.v_prev.tolist() == batched.lead.v_prev.tolist()
