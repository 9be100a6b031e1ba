"""The widening curriculum (agents/curriculum.py): its ranges move out only on its rule."""

from __future__ import annotations

import math

import numpy as np
import pytest
from edgefollow.agents.curriculum import Boundaries, CurriculumConfig, CurriculumVecEnv
from edgefollow.envs.config import EnvConfig
from edgefollow.envs.vector import EdgeFollowSB3VecEnv

TARGETS = {
    "tangential_speed_range": (0.002, 0.5),
    "tangential_speed_draw": "log-uniform",
    "stiffness_range": (1000.0, 200000.0),
    "friction_range": (0.0, 0.2),
    "measurement_delay_range": (0, 3),
}
AXES = ["tangential_speed", "stiffness", "friction", "measurement_delay"]


def boundaries(**rule) -> Boundaries:
    config = CurriculumConfig.from_dict({"axes": AXES, "start": {"tangential_speed": [0.015, 0.12]}, **rule}, TARGETS)
    return Boundaries(config, EnvConfig.from_kwargs({"backend": "model", **TARGETS}))


def test_the_ranges_start_at_the_nominal_values_or_the_given_start() -> None:
    b = boundaries()
    ranges = b.ranges()
    assert ranges["stiffness"] == pytest.approx((13850.0, 13850.0))
    assert ranges["friction"] == pytest.approx((0.07, 0.07))
    assert ranges["measurement_delay"] == (0.0, 0.0)
    assert ranges["tangential_speed"] == pytest.approx((0.015, 0.12))


def test_steps_are_log_uniform_linear_or_whole_periods() -> None:
    b = boundaries(steps=4)
    assert b.value(("stiffness", "high"), 2) == pytest.approx(math.sqrt(13850.0 * 200000.0))
    assert b.value(("stiffness", "low"), 4) == pytest.approx(1000.0)
    assert b.value(("friction", "high"), 1) == pytest.approx(0.07 + 0.25 * 0.13)
    assert [b.value(("measurement_delay", "high"), k) for k in range(4)] == [0.0, 1.0, 2.0, 3.0]
    assert b.steps["measurement_delay", "high"] == 3 and b.steps["measurement_delay", "low"] == 0  # 0 is the target


def test_a_boundary_widens_only_after_a_window_that_holds() -> None:
    b = boundaries(window=4, threshold=0.75)
    key = ("stiffness", "high")
    for success in (True, True, False):
        assert b.record(key, 0, success) is None
    assert b.record(key, 0, False) is None  # 2 of 4 < 0.75: stays, counts restart
    assert b.position[key] == 0 and b.counts[key] == [0, 0]
    for success in (True, True, True):
        assert b.record(key, 0, success) is None
    share, value = b.record(key, 0, False)  # 3 of 4 = 0.75: widens one step
    assert share == 0.75 and b.position[key] == 1 and value == pytest.approx(b.value(key, 1))
    assert b.record(key, 0, True) is None and b.counts[key] == [0, 0]  # an episode of the old position is not counted


def test_the_rule_is_relative_to_the_unpinned_episodes() -> None:
    b = boundaries(window=2, threshold=0.8)
    key = ("friction", "high")
    for success in (True, False, False, False):  # the task at the current ranges: 1 in 4
        b.record(None, 0, success)
    assert b.reference() == 0.25
    assert b.record(key, 0, False) is None and b.record(key, 0, True) is not None  # 1 in 2 >= 0.8 * 0.25
    assert b.record(key, 1, False) is None and b.record(key, 1, False) is None  # 0 in 2: never widens on nothing
    assert b.position[key] == 1


def test_a_boundary_never_passes_its_target() -> None:
    b = boundaries(window=1, threshold=1.0, steps=2)
    key = ("friction", "low")
    for position in range(2):
        assert b.record(key, position, True) is not None
    assert b.record(key, 2, True) is None and b.position[key] == 2
    assert b.ranges()["friction"][0] == pytest.approx(0.0)
    assert key not in b.open()


def test_pinned_episodes_draw_the_boundary_and_the_rest_the_current_ranges() -> None:
    rule = CurriculumConfig.from_dict({"axes": AXES, "boundary_share": 1.0, "window": 1}, TARGETS)
    raw = EdgeFollowSB3VecEnv(32, "EdgeFollow/Random-v0", seed=0, backend="model", **TARGETS)
    venv = CurriculumVecEnv(raw, rule, seed=0)
    venv.reset()
    draws = raw.model.draws
    for pinned in venv.pinned:
        assert pinned is not None  # every open boundary's share is 1
        (axis, _), _ = pinned
        assert axis in ("tangential_speed", "stiffness", "friction", "measurement_delay")
    # nothing has widened: every draw is at the nominal values (the speed's start is its nominal 20 mm/s)
    np.testing.assert_allclose(draws.stiffness, 13850.0, rtol=1e-9)
    np.testing.assert_allclose(draws.friction, 0.07)
    np.testing.assert_array_equal(draws.measurement_delay, 0)
    np.testing.assert_allclose(draws.tangential_speed, 0.02, rtol=1e-9)


def test_the_curriculum_is_seeded() -> None:
    def pins(seed: int) -> list:
        rule = CurriculumConfig.from_dict({"axes": AXES}, TARGETS)
        raw = EdgeFollowSB3VecEnv(16, "EdgeFollow/Random-v0", seed=0, backend="model", **TARGETS)
        venv = CurriculumVecEnv(raw, rule, seed=seed)
        venv.reset()
        return list(venv.pinned)

    assert pins(3) == pins(3)
    assert pins(3) != pins(4)


def test_a_batch_refuses_a_config_its_delay_rings_cannot_hold() -> None:
    raw = EdgeFollowSB3VecEnv(2, "EdgeFollow/Straight-v0", seed=0, backend="model", measurement_delay_range=(0, 1))
    narrower = EnvConfig.from_kwargs({"backend": "model", "measurement_delay_range": (0, 0)})
    raw.model.set_row_configs(np.array([0, 1]), [narrower, narrower])
    back = EnvConfig.from_kwargs({"backend": "model", "measurement_delay_range": (1, 1)})
    raw.model.set_row_configs(np.array([0]), [back])  # the rings keep the size the batch was built with
    wider = EnvConfig.from_kwargs({"backend": "model", "measurement_delay_range": (0, 3)})
    with pytest.raises(ValueError, match=r"expected delays of at most 1 periods"):
        raw.model.set_row_configs(np.array([0]), [wider])


@pytest.mark.parametrize(
    ("rule", "message"),
    [
        ({"axes": ["stiffnes"]}, "unknown axis 'stiffnes'.*Did you mean 'stiffness'"),
        ({"axes": ["bias_force"]}, "env_kwargs.bias_force_range, which is not set"),
        ({"axes": AXES, "threshold": 1.5}, r"curriculum.threshold: expected a number in \(0, 1\]"),
        ({"axes": AXES, "window": 0}, "curriculum.window: expected an integer >= 1"),
        (
            {"axes": AXES, "start": {"stiffness": [500.0, 2000.0]}},
            "curriculum.start.stiffness: expected a range inside",
        ),
        ({"axes": AXES, "windw": 3}, "unknown key 'windw'"),
        ({"axes": []}, "curriculum.axes: expected a list"),
    ],
)
def test_bad_curricula_are_named(rule: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        CurriculumConfig.from_dict(rule, TARGETS)
