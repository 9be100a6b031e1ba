"""Physics of the loop against closed forms (docs/design.md §1)."""

import numpy as np
import pytest
from edgefollow.envs.edge_env import EdgeFollowEnv
from edgefollow.envs.loop import (
    ARM_FEEDBACK_COEFFICIENTS,
    ARM_GAIN,
    ARM_NUMERATOR_COEFFICIENTS,
    CONTROL_PERIOD_S,
    TOTAL_STIFFNESS_N_PER_M,
)
from scipy.signal import lfilter

from .conftest import LeadCompensator, lead_dc_gain


def exact_env(**kwargs):
    return EdgeFollowEnv(backend="model", force_noise_std=0.0, friction=0.0, history=0, preview_steps=0, **kwargs)


def returned_force_transfer():
    """K_t * (T/2)(z+1)/(z-1) * z G(z), as a filter in z^-1 mapping v_n(k) to the force returned by step k."""
    half = CONTROL_PERIOD_S / 2
    num = TOTAL_STIFFNESS_N_PER_M * np.convolve([half, half], ARM_GAIN * np.asarray(ARM_NUMERATOR_COEFFICIENTS))
    den = np.convolve([1.0, -1.0], [1.0, *(-a for a in ARM_FEEDBACK_COEFFICIENTS)])
    return num, den


@pytest.mark.parametrize("pulse_steps", [1, 3])
def test_pulse_response_equals_stiffness_tustin_zG(pulse_steps):
    env = exact_env(tangential_speed=0.01)
    obs, _ = env.reset(seed=0)
    amplitude = 0.2  # of max_normal_speed = 0.1 m/s -> 20 mm/s
    actions = np.zeros(40)
    actions[:pulse_steps] = amplitude
    forces = []
    for a in actions:
        *_, info = env.step(np.array([a]))
        forces.append(info["contact_force"] - env.config.bias_force)
    num, den = returned_force_transfer()
    expected = lfilter(num, den, actions * env.config.max_normal_speed)
    np.testing.assert_allclose(forces, expected, atol=1e-9)
    assert forces[0] != 0.0  # f(k+1) responds to v_n(k) in the same step: the delay is G's only
    assert expected[0] == pytest.approx(TOTAL_STIFFNESS_N_PER_M * CONTROL_PERIOD_S / 2 * ARM_GAIN * amplitude * 0.1)


def test_lead_compensator_holds_the_bias_on_a_frictionless_straight_edge():
    env = exact_env(tangential_speed=0.03)
    controller = LeadCompensator()
    obs, _ = env.reset(seed=0)
    errors = []
    for _ in range(150):
        obs, *_, info = env.step(controller(obs)[0])
        errors.append(info["force_error"])
    assert np.max(np.abs(errors)) < 1e-9


@pytest.mark.parametrize("friction", [0.05, 0.1])
def test_friction_makes_a_ramp_disturbance_linear_in_speed(friction):
    """Steady force error = -mu v_d / H(1): the ramp mu*v_d over the velocity-error constant K_t H(1)."""
    speeds = np.array([0.005, 0.010, 0.015, 0.020])
    steady = []
    for v in speeds:
        env = EdgeFollowEnv(backend="model", force_noise_std=0.0, friction=friction, tangential_speed=float(v))
        controller = LeadCompensator()
        obs, _ = env.reset(seed=0)
        errors = []
        for _ in range(int(0.12 / v / CONTROL_PERIOD_S)):
            obs, _, term, _, info = env.step(controller(obs)[0])
            errors.append(info["force_error"])
            assert not term
        steady.append(np.mean(errors[-20:]))
    steady = np.array(steady)
    predicted = -friction * speeds / lead_dc_gain()
    np.testing.assert_allclose(steady, predicted, rtol=0.01)
    slope = np.polyfit(speeds, steady, 1)[0]
    assert slope == pytest.approx(-friction / lead_dc_gain(), rel=0.01)
    kv = TOTAL_STIFFNESS_N_PER_M * lead_dc_gain()  # velocity-error constant of the loop (1/s per N/m ... N/(m/s))
    assert slope == pytest.approx(-friction * TOTAL_STIFFNESS_N_PER_M / kv, rel=0.01)


def test_contact_law_is_a_linear_spring_along_the_normal():
    env = exact_env(tangential_speed=0.01)
    env.reset(seed=0)
    law, contour = env.law, env.contour
    p, n = contour.point(0.05), contour.normal(0.05)
    for depth in (0.0002, 0.001, 0.002):
        centre = (p[0] + n[0] * (law.tool_radius - depth), p[1] + n[1] * (law.tool_radius - depth))
        fx, fy, delta = law.force(contour, *centre, 0.0, 0.0, 0)
        assert delta == pytest.approx(depth)
        k_t = TOTAL_STIFFNESS_N_PER_M
        assert (fx, fy) == pytest.approx((k_t * depth * n[0], k_t * depth * n[1]))


def test_coulomb_friction_opposes_sliding():
    env = EdgeFollowEnv(backend="model", friction=0.2)
    env.reset(seed=0)
    law, contour = env.law, env.contour
    p, n = contour.point(0.05), contour.normal(0.05)
    t = contour.tangent(0.05)
    centre = (p[0] + n[0] * (law.tool_radius - 0.001), p[1] + n[1] * (law.tool_radius - 0.001))
    fx, fy, _ = law.force(contour, *centre, 0.02 * t[0], 0.02 * t[1], 0)
    assert fx * t[0] + fy * t[1] == pytest.approx(-0.2 * TOTAL_STIFFNESS_N_PER_M * 0.001)
    assert fx * n[0] + fy * n[1] == pytest.approx(TOTAL_STIFFNESS_N_PER_M * 0.001)


def test_concave_corner_pushes_from_both_faces():
    env = exact_env(task="step")
    env.reset(seed=0)
    law, contour = env.law, env.contour
    corner = contour.vertex(1)
    n0, n1 = contour.normal(0.03), contour.normal(contour.length - 0.01)
    bis = np.array(n0) + np.array(n1)
    bis /= np.linalg.norm(bis)
    # A disc touching both faces at depth d: centre on the bisector.
    half = np.arccos(np.dot(n0, bis))
    centre = np.array(corner) + bis * (law.tool_radius - 0.001) / np.cos(half)
    fx, fy, _ = law.force(contour, *centre, 0.0, 0.0, 1)
    expected = TOTAL_STIFFNESS_N_PER_M * 0.001 * (np.array(n0) + np.array(n1))
    np.testing.assert_allclose([fx, fy], expected, rtol=1e-9)
