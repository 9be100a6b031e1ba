"""Per-episode draws of the robustness axes (``friction_range``, ``force_noise_std_range``, ``bias_force_range``,
``measurement_delay_range``) and the log-uniform speed draw: validated, drawn from the episode's seed, reported
in ``info``, and changing the physics they name on both backends."""

import math

import gymnasium as gym
import numpy as np
import pytest
from edgefollow.envs.config import EnvConfig

import edgefollow  # noqa: F401

RANGES = {
    "friction_range": (0.0, 0.2),
    "force_noise_std_range": (0.05, 0.3),
    "bias_force_range": (8.0, 16.0),
    "measurement_delay_range": (0, 3),
}
#: The info key and fixed argument of each range.
FIXED = {
    "friction_range": "friction",
    "force_noise_std_range": "force_noise_std",
    "bias_force_range": "bias_force",
    "measurement_delay_range": "measurement_delay",
}
PULSE = [0.0] * 3 + [0.05] + [0.0] * 12  # an open-loop normal-velocity pulse (normalized action)


def _draws(seeds, **kwargs):
    env = gym.make("EdgeFollow/Straight-v0", backend="model", disable_env_checker=True, **kwargs)
    out = [env.reset(seed=s)[1] for s in seeds]
    env.close()
    return out


@pytest.mark.parametrize("name", list(RANGES))
def test_each_range_is_drawn_per_episode_within_it_and_reported(name):
    lo, hi = RANGES[name]
    infos = _draws(range(40), **{name: RANGES[name]})
    values = [info[FIXED[name]] for info in infos]
    assert all(lo <= v <= hi for v in values)
    if name == "measurement_delay_range":
        assert set(values) == set(range(lo, hi + 1)) and all(type(v) is int for v in values)
    else:
        assert len(set(values)) == 40 and np.ptp(values) > 0.6 * (hi - lo)
    assert [i[FIXED[name]] for i in _draws(range(5), **{name: RANGES[name]})] == values[:5]  # by seed


def test_without_a_range_the_fixed_argument_is_reported():
    (info,) = _draws([0], friction=0.1, force_noise_std=0.2, bias_force=10.0, measurement_delay=2)
    assert (info["friction"], info["force_noise_std"], info["bias_force"], info["measurement_delay"]) == (
        0.1,
        0.2,
        10.0,
        2,
    )


def test_the_log_uniform_speed_draw_covers_both_decades():
    lo, hi = 0.002, 0.5
    config = EnvConfig(backend="model", tangential_speed_range=(lo, hi), tangential_speed_draw="log-uniform")
    rng = np.random.default_rng(0)
    speeds = np.array([config.draw(rng).tangential_speed for _ in range(4000)])
    assert speeds.min() >= lo and speeds.max() <= hi
    below = math.log(0.02 / lo) / math.log(hi / lo)  # P(v < 20 mm/s) of a log-uniform draw: 0.417
    assert np.mean(speeds < 0.02) == pytest.approx(below, abs=0.03)
    assert np.median(speeds) == pytest.approx(math.sqrt(lo * hi), rel=0.08)
    uniform = EnvConfig(backend="model", tangential_speed_range=(lo, hi))
    assert np.mean([uniform.draw(rng).tangential_speed < 0.02 for _ in range(2000)]) < 0.06


def test_the_draws_after_the_speed_and_stiffness_leave_those_unchanged():
    """A range draws after the speed and stiffness: adding one keeps their values (and older episodes)."""
    base = {"tangential_speed_range": (0.01, 0.1), "stiffness_range": (5000.0, 50000.0)}
    plain = _draws(range(6), **base)
    ranged = _draws(range(6), **base, **RANGES)
    for a, b in zip(plain, ranged, strict=True):
        assert (a["tangential_speed"], a["stiffness"]) == (b["tangential_speed"], b["stiffness"])


def _pulse(backend: str, seed: int, **kwargs):
    """Open loop on the noiseless Straight edge: the observed errors, true force errors and the last info."""
    env = gym.make("EdgeFollow/Straight-v0", backend=backend, force_noise_std=0.0, disable_env_checker=True, **kwargs)
    obs, info = env.reset(seed=seed)
    seen, true, measured = [obs[0]], [], []
    for a in PULSE:
        obs, _, term, trunc, info = env.step(np.array([a], dtype=np.float32))
        assert not (term or trunc), info["termination_reason"]
        seen.append(float(obs[0]))
        true.append(info["force_error"])
        measured.append(env.unwrapped._measured)
    env.close()
    return np.array(seen), np.array(true), np.array(measured), info


@pytest.mark.parametrize("backend", ["model", "pybullet"])
@pytest.mark.parametrize("seed", [0, 3])
def test_a_drawn_episode_is_the_episode_of_its_values_fixed(backend, seed):
    """Friction, bias force and delay drawn: the same episode, bit for bit, as those values given fixed."""
    ranges = {**{k: v for k, v in RANGES.items() if k != "force_noise_std_range"}, "friction_range": (0.0, 0.05)}
    drawn = _pulse(backend, seed, **ranges)
    info = drawn[-1]
    fixed = _pulse(backend, seed, **{FIXED[k]: info[FIXED[k]] for k in ranges})
    for a, b in zip(drawn[:3], fixed[:3], strict=True):
        np.testing.assert_array_equal(a, b)
    assert fixed[-1]["bias_force"] == info["bias_force"] and fixed[-1]["measurement_delay"] == info["measurement_delay"]


def test_the_drawn_physics_acts_in_the_episode():
    """Per episode: the rest force is the drawn bias (and the band follows it), the delay shifts the pulse."""
    ranges = {name: RANGES[name] for name in ("bias_force_range", "measurement_delay_range")}
    checked = set()
    for seed in range(12):
        seen, true, _, info = _pulse("model", seed, friction=0.0, **ranges)
        env = gym.make("EdgeFollow/Straight-v0", backend="model", force_noise_std=0.0, **ranges)
        _, reset_info = env.reset(seed=seed)
        assert reset_info["contact_force"] == pytest.approx(info["bias_force"])
        assert reset_info["force_error"] == pytest.approx(0.0, abs=1e-9)
        assert float(env.unwrapped._params["force_ceiling"]) == pytest.approx(2 * info["bias_force"] - 1.0)
        d = info["measurement_delay"]
        first = int(np.flatnonzero(np.abs(true) > 0.5)[0])  # the pulse's first effect on the true force
        seen_at = int(np.flatnonzero(np.abs(seen[1:]) > 0.5)[0])
        assert seen_at == first + d
        checked.add(d)
    assert len(checked) >= 3


@pytest.mark.parametrize("backend", ["model", "pybullet"])
def test_the_drawn_friction_tilts_the_measured_force(backend):
    for seed in range(4):
        env = gym.make("EdgeFollow/Straight-v0", backend=backend, force_noise_std=0.0, friction_range=(0.0, 0.2))
        _, info = env.reset(seed=seed)
        for _ in range(3):
            env.step(np.array([0.0], dtype=np.float32))
        fx, fy = env.unwrapped._measured  # the edge runs along x: fy normal, fx the sliding friction
        tolerance = 1e-9 if backend == "model" else 0.02  # the arm's contact is not exactly at rest on PyBullet
        assert abs(fx) / abs(fy) == pytest.approx(info["friction"], abs=tolerance)
        env.close()


def test_the_drawn_noise_std_is_the_sensor_s():
    for seed in (0, 1):
        env = gym.make("EdgeFollow/Straight-v0", backend="model", force_noise_std_range=(0.05, 0.3), friction=0.0)
        _, info = env.reset(seed=seed)
        readings = [env.unwrapped._sense((0.0, 12.0)) for _ in range(4000)]
        assert np.std(readings) == pytest.approx(info["force_noise_std"], rel=0.05)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"friction_range": (0.0, 1.5)}, r"friction_range\[1\]: expected a Coulomb friction coefficient in \[0, 1\]"),
        ({"friction_range": (0.2, 0.1)}, r"friction_range: expected low <= high"),
        ({"friction_range": 0.1}, r"friction_range: expected a \(low, high\) pair"),
        ({"force_noise_std_range": ("0", 0.3)}, r"force_noise_std_range\[0\]: expected a number in N, got the string"),
        ({"bias_force_range": (0.5, 12.0)}, r"bias_force_range: expected min_force < low"),
        ({"bias_force_range": (8.0, 16.0), "max_force": 15.0}, r"bias_force_range: expected .* < max_force"),
        ({"measurement_delay_range": (0, 1.5)}, r"measurement_delay_range\[1\]: expected an integer >= 0"),
        ({"measurement_delay_range": (0, 11)}, r"measurement_delay_range\[1\]: expected at most 10"),
        ({"measurement_delay_range": (2, 1)}, r"measurement_delay_range: expected low <= high"),
        ({"tangential_speed_draw": "loguniform", "tangential_speed_range": (0.01, 0.1)}, r"Did you mean 'log-uniform'"),
        ({"tangential_speed_draw": "log-uniform"}, r"tangential_speed_draw: 'log-uniform' draws from"),
        ({"bias_force_range": (8.0, 40.0), "stiffness": 1000.0}, r"the bias force 40 N presses"),
    ],
)
def test_bad_ranges_are_refused_naming_the_argument(kwargs, match):
    with pytest.raises(ValueError, match=match):
        gym.make("EdgeFollow/Straight-v0", backend="model", **kwargs)
