"""Env arguments are refused with clear messages where they leave the plausible."""

import math
import warnings
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import yaml
from edgefollow.envs import ENV_IDS, TASK_IDS
from edgefollow.envs.config import EnvConfig
from edgefollow.envs.contours import tool_pocket
from edgefollow.envs.edge_env import EXTRA_TIME_S, EdgeFollowEnv
from edgefollow.envs.tasks import make_contour, polyline_contour, user_contour
from edgefollow.evaluation.stiffness import STIFFNESS_GRID_N_M

ROOT = Path(__file__).resolve().parents[1]
TOOL_RADIUS_M = 0.005


def _concave_corner(turn_deg: float) -> list[list[float]]:
    """Two 50 mm segments with a concave (rightward) turn of ``turn_deg`` between them."""
    a = math.radians(turn_deg)
    return [[0.0, 0.0], [0.05, 0.0], [0.05 + 0.05 * math.cos(a), -0.05 * math.sin(a)]]


def _slot(width: float) -> list[list[float]]:
    """A 50 mm lead-in, then a 40 mm deep slot of ``width`` (m) on the tool's side, then out."""
    return [[0, 0], [0.05, 0], [0.1, 0], [0.1, -width], [0.06, -width], [0.06, -0.05]]


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"stiffness": 1e300}, r"stiffness: expected a stiffness in \[100, 1e\+07\] N/m, got 1e\+300"),
        ({"stiffness": 1e-3}, r"stiffness: expected a stiffness in \[100, 1e\+07\] N/m, got 0\.001"),
        ({"stiffness": 300.0}, r"stiffness: the bias force 12 N presses a 300 N/m contact 40\.0 mm deep.*at least 400"),
        ({"stiffness_range": (1000.0, 1e300)}, r"stiffness_range\[1\]: expected a stiffness in"),
        ({"stiffness_range": (300.0, 1000.0)}, r"stiffness_range\[0\]: the bias force 12 N presses"),
        ({"preview_stiffness": 1e9}, r"preview_stiffness: expected a stiffness in \[100, 1e\+07\] N/m"),
        ({"bias_force": 1000.0}, r"bias_force: expected a force in \[0\.01, 500\] N, got 1000\.0"),
        ({"friction": 1.5}, r"friction: expected a Coulomb friction coefficient in \[0, 1\]"),
        ({"friction": -0.1}, "friction"),
        ({"force_noise_std": 50.0}, r"force_noise_std: expected a noise standard deviation in \[0, 10\] N"),
        ({"tool_radius": 5.0}, r"tool_radius: expected a tool radius in \[0\.0001, 0\.1\] m, got 5\.0"),
        ({"approach_distance": 5.0}, r"approach_distance: expected a distance in \[0\.0001, 0\.1\] m"),
        ({"approach_speed": 5.0}, r"approach_speed: expected a speed in \[0\.0001, 1\] m/s"),
        ({"approach_force": 0.0}, "approach_force"),
        ({"min_force": 1e-4}, r"min_force: expected a force in \[0\.01, 500\] N"),
        ({"max_force": 1e4}, r"max_force: expected a force"),
        ({"max_normal_speed": 10.0}, r"max_normal_speed: expected a speed in \[0\.0001, 1\] m/s"),
        ({"workspace_margin": 20.0}, r"workspace_margin: expected a distance in \[0\.0001, 0\.5\] m"),
        ({"sensor_range": 1e6}, r"sensor_range: expected a force in \[1, 10000\] N"),
        ({"period": 28.0}, r"period: expected a control period in \[0\.0001, 0\.1\] s, got 28\.0 \(SI units"),
        ({"tangential_speed": 1e-6}, r"tangential_speed: expected a tangential speed in \[0\.0001, 0\.5\] m/s"),
    ],
)
def test_physical_arguments_outside_their_plausible_range_raise(kwargs, match):
    with pytest.raises(ValueError, match=match):
        EdgeFollowEnv(backend="model", **kwargs)


def _committed_env_kwargs() -> list[dict]:
    found = []
    for path in [*ROOT.glob("configs/agents/*.yaml"), *ROOT.glob("agents/zoo/*/seed*/config.yaml")]:
        config = yaml.safe_load(path.read_text())
        found += [config.get("env_kwargs") or {}, {**(config.get("env_kwargs") or {}), **config["eval_env_kwargs"]}]
    for path in ROOT.glob("configs/experiments/*.yaml"):
        found.append(yaml.safe_load(path.read_text()).get("env_options") or {})
    return found


def test_defaults_committed_configs_and_the_stiffness_study_are_valid():
    EnvConfig().validate()
    kwargs = _committed_env_kwargs()
    assert len(kwargs) >= 10
    for k in kwargs:
        EnvConfig.from_kwargs(k)
    for stiffness in STIFFNESS_GRID_N_M:  # evaluation/stiffness.py sweeps 1,000-200,000 N/m
        EnvConfig.from_kwargs({"stiffness": stiffness, "preview_stiffness": 13850.0})
    for low, high in ((1000.0, 200000.0), (2000.0, 100000.0)):  # ppo_stiffness's range and a narrower one
        EnvConfig.from_kwargs({"stiffness_range": (low, high)})


@pytest.mark.parametrize(
    "kwargs",
    [
        {"stiffness": 401.0},  # just stiffer than the softest the bias force allows (400 N/m)
        {"stiffness": 100.0, "bias_force": 2.5},  # the softest stiffness, with a bias force it can hold
        {"stiffness": 1e7},  # the stiffest
    ],
)
def test_extreme_valid_stiffnesses_give_finite_observations_and_do_not_end_at_once(kwargs):
    env = EdgeFollowEnv(backend="model", force_noise_std=0.0, **kwargs)
    obs, _ = env.reset(seed=0)
    obs, _, terminated, _, info = env.step(np.zeros(1, dtype=np.float32))
    assert env.observation_space.contains(obs) and np.all(np.isfinite(obs))
    assert not terminated, info["termination_reason"]


@pytest.mark.parametrize(
    ("contour", "match"),
    [
        ([[0, 0], [150, 0]], r"contour: the contour reaches 150 m from its start, expected at most 2 m"),
        ([[0, 0], [50, 0], [100, -20]], "contour coordinates are in metres \\(SI\\); did you type millimetres\\?"),
        ([[0, 0], [0.05, 0], [0.0, -0.006]], r"touching segment 0 .* would press into segment 1 .*hairpin or slot"),
        ([[0, 0], [0.05, 0], [0.0, -0.002]], "narrower than the tool's 10.00 mm diameter"),
        (_slot(0.006), r"would press into segment 3 .*hairpin or slot narrower"),
        (_slot(0.0099), "hairpin or slot narrower"),
        (_concave_corner(100.0), "concave corner sharper than 90°"),
    ],
)
def test_contours_beyond_reach_or_with_a_pocket_the_tool_cannot_enter_raise(contour, match):
    with pytest.raises(ValueError, match=match):
        EdgeFollowEnv(backend="model", contour=contour)
    with pytest.raises(ValueError, match=match):
        gym.make_vec("EdgeFollow/Straight-v0", num_envs=2, backend="model", contour=contour)


@pytest.mark.parametrize("contour", [_slot(0.0101), _concave_corner(89.0), _concave_corner(30.0)])
def test_pockets_the_tool_fits_are_accepted(contour):
    """A slot just wider than the tool and a concave corner of interior angle just over 90° are followable."""
    assert tool_pocket(user_contour(contour, TOOL_RADIUS_M), TOOL_RADIUS_M) is None


def test_a_slot_is_refused_for_a_tool_too_wide_for_it():
    assert tool_pocket(polyline_contour(_slot(0.0101)), 0.0051) is not None


def test_shipped_and_random_contours_pass_the_contour_checks():
    contours = [make_contour(task, None, {}) for task in ("straight", "step", "curved")]
    contours += [make_contour("step", None, {"corner": "convex"}), make_contour("step", None, {"angle_deg": 89.0})]
    contours += [make_contour("random", np.random.default_rng(seed)) for seed in range(200)]
    for contour in contours:
        assert user_contour(contour, TOOL_RADIUS_M) is contour  # within reach, no pocket, no short piece
        assert tool_pocket(contour, TOOL_RADIUS_M) is None


@pytest.mark.parametrize(
    ("task", "options", "error", "match"),
    [
        ("straight", {"lenght": 0.1}, TypeError, r"task 'straight': unknown option 'lenght'\. Did you mean 'length'\?"),
        ("step", {"angel_deg": 20.0}, TypeError, r"Did you mean 'angle_deg'\? Valid options: lead_in, after"),
        ("curved", {"raduis": 0.05}, TypeError, "Did you mean 'radius'"),
        ("random", {"total_lenght": 0.2}, TypeError, "Did you mean 'total_length'"),
        ("straight", {"length": 150.0}, ValueError, r"contour_options: the contour reaches 150 m.*millimetres"),
        ("curved", {"radius": 40.0}, ValueError, "contour_options: the contour reaches"),
        ("random", {"total_length": 300.0}, ValueError, r"total_length: .* at most 2 m.*millimetres"),
        (
            "random",
            {"radius_range": (20.0, 80.0)},
            ValueError,
            r"radius_range: .*at most 2 m; SI units: did you type millimetres\?",
        ),
    ],
)
def test_contour_options_typos_and_millimetres_are_clear_errors(task, options, error, match):
    with pytest.raises(error, match=match):
        make_contour(task, np.random.default_rng(0), options)
    env_id = {t: i for i, t in TASK_IDS.items()}[task]
    with pytest.raises(error, match=match):
        gym.make(env_id, backend="model", contour_options=options)


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_a_task_that_conflicts_with_the_id_is_an_error(env_id):
    other = "curved" if TASK_IDS[env_id] != "curved" else "step"
    right = {t: i for i, t in TASK_IDS.items()}[other]
    match = rf"task: {env_id} is the '{TASK_IDS[env_id]}' task, got task='{other}'; .*gym\.make\('{right}'\)"
    with pytest.raises(ValueError, match=match):
        gym.make(env_id, task=other, backend="model")
    with pytest.raises(ValueError, match=match):
        gym.make_vec(env_id, num_envs=2, task=other, backend="model")
    with pytest.raises(ValueError, match="Did you mean 'curved'"):
        gym.make(env_id, task="curvy", backend="model")
    env = gym.make(env_id, task=TASK_IDS[env_id], backend="model")  # the id's own task is fine
    assert env.unwrapped.task == TASK_IDS[env_id]


def test_make_vec_without_a_backend_warns_and_names_both_backends():
    with pytest.warns(UserWarning, match=r"batched 'model' backend.*backend='pybullet'.*pass backend='model'"):
        venv = gym.make_vec("EdgeFollow/Curved-v0", num_envs=2)
    assert venv.unwrapped.model.config.backend == "model"
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        gym.make_vec("EdgeFollow/Curved-v0", num_envs=2, backend="model")


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_the_episode_limit_is_the_envs_own_not_the_specs(env_id):
    """spec.max_episode_steps is None (no TimeLimit); each episode's limit is the env's max_steps."""
    assert gym.spec(env_id).max_episode_steps is None
    env = gym.make(env_id, backend="model", tangential_speed_range=(0.01, 0.1))
    assert not any(isinstance(w, gym.wrappers.TimeLimit) for w in _wrappers(env))
    limits = set()
    for seed in range(3):
        env.reset(seed=seed)
        inner = env.unwrapped
        expected = math.ceil((2.0 * inner.contour.length / inner.speed + EXTRA_TIME_S) / inner.config.period)
        assert inner.max_steps == expected
        limits.add(inner.max_steps)
    assert len(limits) == 3  # it varies per episode: no single spec value fits


def _wrappers(env: gym.Env) -> list[gym.Env]:
    out = []
    while isinstance(env, gym.Wrapper):
        out.append(env)
        env = env.env
    return out
