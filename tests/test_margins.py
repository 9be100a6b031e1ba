"""Loop margins of the classical designs and of learned agents' local linear models (baselines/margins.py,
evaluation/linearize.py, evaluation/margins.py, evaluation/breakpoints.py)."""

import math
from types import SimpleNamespace

import control
import numpy as np
import pytest
from edgefollow.baselines import margins
from edgefollow.baselines.plants import (
    ARM_DENOMINATOR,
    ARM_NUMERATOR,
    CONTROL_PERIOD_S,
    LEAD_GAIN_M_PER_S_PER_N,
    LEAD_POLE,
    LEAD_ZERO,
    TOTAL_STIFFNESS_N_PER_M,
)
from edgefollow.envs.observation import ObservationLayout

T = CONTROL_PERIOD_S
MAX_NORMAL_SPEED = 0.1  # m/s, the env's default actuator limit
LAYOUT = ObservationLayout(5, 4)


def _closed_form_loop(controller):
    """-C K_t (T/2)(z+1)/(z-1) G(z) written out from Yong eq. (15) and §2.2."""
    arm = control.tf(ARM_NUMERATOR, ARM_DENOMINATOR, T)
    return -controller * TOTAL_STIFFNESS_N_PER_M * control.tf([T / 2, T / 2], [1.0, -1.0], T) * arm


@pytest.mark.parametrize("name", margins.LINEAR_CONTROLLERS)
def test_classical_margins_equal_python_control_on_the_closed_form_loop(name):
    c = margins.classical_controller(name)
    got = margins.loop_margins(c)
    gm, pm, _, _, wc, _ = control.stability_margins(_closed_form_loop(c))
    assert got.gain_margin == pytest.approx(control.margin(_closed_form_loop(c))[0], rel=1e-6)
    assert (got.gain_margin, got.phase_margin_deg, got.crossover_rad_s) == pytest.approx((gm, pm, wc), rel=1e-6)
    # one phase crossover: the pole-based critical stiffness is the gain margin times K_t
    assert got.critical_stiffness_n_m == pytest.approx(gm * TOTAL_STIFFNESS_N_PER_M, rel=1e-6)
    assert got.delay_margin_periods == pytest.approx(math.radians(pm) / (wc * T), rel=1e-9)
    # the whole-period delay margin is the continuous one rounded down, and d + 1 is unstable
    assert got.tolerable_delay_periods == math.floor(got.delay_margin_periods)
    assert margins.pole_radius(c, delay=got.tolerable_delay_periods) < 1.0
    assert margins.pole_radius(c, delay=got.breaking_delay_periods) >= 1.0
    assert 0.0 < got.disk_margin < 2.0 and got.disk_gain_margin > 1.0


def test_classical_margins_are_the_designs_numbers():
    table = {n: margins.loop_margins(margins.classical_controller(n)) for n in ("standard", "fep", "fdp")}
    assert [round(m.critical_stiffness_n_m) for m in table.values()] == [43559, 41268, 30501]
    assert [m.tolerable_delay_periods for m in table.values()] == [5, 5, 3]


def test_controller_from_taps_is_the_difference_equation():
    c = margins.controller_from_taps(np.array([2.0, -1.0]), np.array([0.5, 0.0, 0.25]), 0.1)
    # v(k) = 0.1 (2 e(k) - e(k-1)) + 0.05 v(k-1) + 0.025 v(k-3)
    z = np.exp(1j * 0.7)
    expected = 0.1 * (2.0 - z**-1) / (1.0 - 0.05 * z**-1 - 0.025 * z**-3)
    assert complex(c(z)) == pytest.approx(expected, rel=1e-12)


def _standard_taps():
    """The standard controller's action a = v_n / v_max as taps: v(k) = p v(k-1) - g e(k) + g z0 e(k-1)."""
    g, z0, p = LEAD_GAIN_M_PER_S_PER_N, LEAD_ZERO, LEAD_POLE
    jac = np.zeros(LAYOUT.size)
    sl = LAYOUT.slices
    jac[sl["force_error"]] = -g / MAX_NORMAL_SPEED
    jac[sl["past_force_error"].start] = g * z0 / MAX_NORMAL_SPEED
    jac[sl["past_command"].start] = p / MAX_NORMAL_SPEED
    return jac


def _linear_ppo():
    """A PPO whose MLP (identity activations) behind a VecNormalize scaling reproduces the standard controller."""
    import gymnasium as gym
    import torch
    from stable_baselines3 import PPO

    env = gym.make("EdgeFollow/Straight-v0", backend="model")
    kwargs = {"net_arch": {"pi": [1], "vf": [1]}, "activation_fn": torch.nn.Identity}
    model = PPO("MlpPolicy", env, policy_kwargs=kwargs, seed=0, device="cpu")
    env.close()
    rng = np.random.default_rng(0)
    mean, var = rng.normal(size=LAYOUT.size), rng.uniform(0.5, 2.0, size=LAYOUT.size)
    normalizer = SimpleNamespace(
        norm_obs=True, obs_rms=SimpleNamespace(mean=mean, var=var), epsilon=1e-8, clip_obs=1.0e6
    )
    scale = np.sqrt(var + 1e-8)
    first, last = model.policy.mlp_extractor.policy_net[0], model.policy.action_net
    with torch.no_grad():  # a = w · (x - mean) / scale + b  with w = taps * scale, b = taps · mean
        first.weight.copy_(torch.as_tensor(_standard_taps() * scale, dtype=torch.float32)[None, :])
        first.bias.copy_(torch.as_tensor([float(_standard_taps() @ mean)], dtype=torch.float32))
        last.weight.fill_(1.0)
        last.bias.fill_(0.0)
    return model, normalizer


def test_identity_mlp_reproducing_the_standard_controller_gets_its_margins():
    from edgefollow.evaluation import linearize

    model, normalizer = _linear_ppo()
    actor = linearize.sb3_actor(model, normalizer, LAYOUT, MAX_NORMAL_SPEED)
    obs = np.random.default_rng(1).normal(size=(7, LAYOUT.size))
    rows, _ = linearize.jacobians(actor, obs)
    assert rows == pytest.approx(np.tile(_standard_taps(), (7, 1)), rel=1e-6, abs=1e-9)
    got = margins.loop_margins(linearize.jacobian_controller(actor, rows.mean(axis=0)))
    want = margins.loop_margins(margins.classical_controller("standard"))
    assert got.critical_stiffness_n_m == pytest.approx(want.critical_stiffness_n_m, rel=1e-5)
    assert got.gain_margin == pytest.approx(want.gain_margin, rel=1e-5)
    assert got.phase_margin_deg == pytest.approx(want.phase_margin_deg, rel=1e-5)
    assert got.tolerable_delay_periods == want.tolerable_delay_periods == 5


class _TorchPolicy:
    """A stateless policy running an :class:`Actor` (for the frequency-response check)."""

    def __init__(self, actor):
        self.actor = actor

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        import torch

        x = torch.as_tensor(np.asarray(observation, dtype=np.float64)[None, :])
        with torch.no_grad():
            return np.clip(self.actor.forward(x).numpy()[0], -1.0, 1.0).astype(np.float32), state


def test_frequency_response_equals_the_jacobian_of_a_linear_stateless_agent():
    from edgefollow.evaluation import linearize

    model, normalizer = _linear_ppo()
    actor = linearize.sb3_actor(model, normalizer, LAYOUT, MAX_NORMAL_SPEED)
    omega, measured, seen = linearize.frequency_response(_TorchPolicy(actor), LAYOUT, MAX_NORMAL_SPEED)
    assert len(seen) == linearize.MULTISINE_ANALYSED_PERIODS * linearize.MULTISINE_PERIOD_STEPS
    jacobian = linearize.jacobian_controller(actor, linearize.jacobians(actor, seen)[0].mean(axis=0))
    predicted = np.array([complex(jacobian(np.exp(1j * w * T))) for w in omega])
    assert np.abs(measured / predicted - 1.0)[2:] == pytest.approx(0.0, abs=0.01)


def test_frequency_response_agrees_with_the_jacobian_of_a_zoo_agent():
    from edgefollow.agents.catalogue import load_agent
    from edgefollow.evaluation import linearize
    from edgefollow.evaluation.margins import fr_check

    agent = load_agent("ppo@0")
    actor = linearize.learned_actor(agent)

    def local(seen):
        return linearize.jacobian_controller(actor, linearize.jacobians(actor, seen)[0].mean(axis=0))

    assert fr_check(agent, actor.layout, actor.max_normal_speed, local) < 0.10


def test_check_speed_is_half_the_nominal_rounded_up_to_the_grid():
    from edgefollow.evaluation.breakpoints import check_speed

    assert [check_speed(v) for v in (0.033, 0.134, 0.001)] == [0.017, 0.067, 0.001]
