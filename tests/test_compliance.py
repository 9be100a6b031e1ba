import control as ct
import gymnasium as gym
import numpy as np
import pytest
from edgefollow.baselines import make_controller
from edgefollow.baselines.compliance import ComplianceController, compliance_bounds, positioning_system, tracking_filter


def test_tracking_filter_has_unit_dc_gain_and_is_stable():
    tin = tracking_filter()
    assert ct.dcgain(tin) == pytest.approx(1.0)
    assert np.all(np.abs(tin.poles()) < 1.0)


@pytest.mark.parametrize("stiffness", [1000.0, 13850.0, 200000.0])
def test_bounds_scale_with_one_over_stiffness(stiffness):
    small_gain, root_locus = compliance_bounds(stiffness)
    omega = np.linspace(1e-3, np.pi / 0.028, 4000)
    peak = np.max(np.abs(positioning_system()(np.exp(1j * omega * 0.028))))
    assert small_gain == pytest.approx(1.0 / (stiffness * peak), rel=1e-3)  # (27) with S = 0
    assert small_gain < root_locus  # (27) is sufficient, the root locus exact


def _straight_run(preview_model: str) -> tuple[ComplianceController, dict, list[float]]:
    env = gym.make(
        "EdgeFollow/Straight-v0",
        backend="model",
        tangential_speed=0.02,
        preview_model=preview_model,
        force_noise_std=0.0,
    )
    controller = make_controller("compliance", env)
    assert isinstance(controller, ComplianceController)
    obs, _ = env.reset(seed=0)
    errors = []
    for k in range(1000):
        action, _ = controller.predict(obs, episode_start=np.array([k == 0]))
        obs, _, terminated, truncated, info = env.step(action)
        errors.append(info["force_error"])
        if terminated or truncated:
            break
    return controller, info, errors


def test_compliance_controller_is_stable_and_follows_a_straight_edge():
    """With the path window the reference r carries the friction drift, and the force is held."""
    controller, info, errors = _straight_run("path")
    assert controller.h == pytest.approx(0.8 * controller.bounds[0])
    assert info["is_success"]
    assert np.sqrt(np.mean(np.square(errors))) < 0.5


def test_compliance_controller_with_the_geometry_window_settles_at_the_integral_error():
    """The geometry window is 0 on a straight edge, so r does not see the friction drift
    d = v_d T mu / sqrt(1 + mu^2) per period; the integral compliance must ramp instead, which it does
    at a constant error e = -d / (k_i T)."""
    controller, info, errors = _straight_run("geometry")
    assert info["is_success"]
    mu, period = 0.07, controller.period
    drift = 0.02 * period * mu / np.sqrt(1.0 + mu * mu)
    assert errors[-1] == pytest.approx(-drift / (controller.integral_gain * period), rel=0.01)
    assert np.ptp(errors[-50:]) < 1e-4  # settled


def test_compliance_beyond_the_root_locus_bound_is_refused():
    env = gym.make("EdgeFollow/Straight-v0", backend="model")
    small_gain, root_locus = compliance_bounds(13850.0)
    with pytest.raises(ValueError, match="unstable"):
        ComplianceController(env, compliance=1.2 * root_locus, integral_time=None)


def test_a_stiffer_environment_than_designed_for_goes_unstable():
    """h designed near the root-locus bound for 13,850 N/m; the env is 2x stiffer: the simulation diverges."""
    env = gym.make("EdgeFollow/Straight-v0", backend="model", stiffness=27700.0, force_noise_std=0.0, friction=0.0)
    small_gain, root_locus = compliance_bounds(13850.0)
    controller = ComplianceController(env, compliance=0.95 * root_locus, integral_time=None)
    obs, _ = env.reset(seed=0)
    for k in range(300):
        action, _ = controller.predict(obs + (0.5 if k == 0 else 0.0), episode_start=np.array([k == 0]))
        obs, _, terminated, truncated, info = env.step(action)
        if terminated:
            break
    assert terminated and info["termination_reason"] in ("contact_loss", "excessive_force", "saturation")
    stable = gym.make("EdgeFollow/Straight-v0", backend="model", force_noise_std=0.0, friction=0.0)
    controller = ComplianceController(stable, compliance=0.95 * root_locus, integral_time=None)
    obs, _ = stable.reset(seed=0)
    for k in range(300):
        action, _ = controller.predict(obs + (0.5 if k == 0 else 0.0), episode_start=np.array([k == 0]))
        obs, _, terminated, truncated, info = stable.step(action)
        assert not terminated or info["is_success"]


def test_bad_compliance_arguments():
    env = gym.make("EdgeFollow/Straight-v0", backend="model")
    with pytest.raises(ValueError, match="compliance"):
        ComplianceController(env, compliance=-1.0)
    with pytest.raises(ValueError, match="stiffness"):
        compliance_bounds(-5.0)
    with pytest.raises(ValueError, match="alpha"):
        tracking_filter(1.5)


def test_the_compliance_controller_refuses_a_drawn_bias_force():
    env = gym.make("EdgeFollow/Straight-v0", backend="model", bias_force_range=(8.0, 16.0))
    with pytest.raises(ValueError, match=r"bias_force_range: the compliance controller regulates the env's fixed"):
        make_controller("compliance", env)
