"""The episode module both backends share, and the named records of the compiled step (envs/step_layout.py)."""

import numpy as np
import pytest
from edgefollow.envs import episode
from edgefollow.envs import step_layout as lay
from edgefollow.envs.config import EnvConfig
from edgefollow.envs.edge_env import EdgeFollowEnv
from edgefollow.envs.vector import EdgeFollowVectorEnv


def test_termination_member_names_are_the_termination_reasons() -> None:
    assert lay.REASONS[0] == "" and lay.Termination(0) is lay.Termination.none
    assert [code.name for code in lay.Termination][1:] == list(lay.REASONS[1:])
    assert [int(code) for code in lay.Termination] == list(range(len(lay.REASONS)))


def test_records_type_integers_as_integers_and_the_arm_as_one_field() -> None:
    for name in ("hint", "steps", "low", "saturated", "noise_at", "ring_at"):
        assert lay.STATE[name] == np.int64, name
    integers = ("contact_loss_steps", "saturation_steps", "max_steps", "preview_steps", "history", "measurement_delay")
    for name in integers:
        assert lay.PARAMS[name] == np.int64, name
    assert lay.PARAMS["path_preview"] == np.bool_
    assert lay.STATE["arm"].shape == (2, lay.ARM_SIZE)
    assert lay.STATE.isalignedstruct and lay.PARAMS.isalignedstruct and lay.STEP_RESULT.isalignedstruct
    assert lay.STEP_RESULT.names == lay.StepResult._fields


def test_params_of_takes_every_config_field_of_the_field_list() -> None:
    config = EnvConfig(preview_steps=3, history=2, measurement_delay=1, preview_model="path", bias_force=7.0)
    params = lay.params_of(config, 2)
    assert params.shape == (2,)
    assert params["preview_steps"].tolist() == [3, 3] and params["history"].tolist() == [2, 2]
    assert params["measurement_delay"].tolist() == [1, 1] and params["path_preview"].all()
    assert params["bias_force"].tolist() == [7.0, 7.0]
    assert params["workspace_limit"][0] == config.tool_radius + config.workspace_margin
    assert params["success_arc"][0] == 0.0 and params["max_steps"][0] == 0  # set per episode


def test_period_limit_is_twice_the_traversal_plus_the_extra_time() -> None:
    config = EnvConfig()
    limit = episode.period_limit(config, np.array([0.15, 0.3]), np.array([0.02, 0.05]))
    expected = [
        np.ceil((2.0 * length / speed + episode.EXTRA_TIME_S) / config.period)
        for length, speed in ((0.15, 0.02), (0.3, 0.05))
    ]
    assert limit.tolist() == expected and limit.dtype == np.int64
    assert episode.period_limit(EnvConfig(max_episode_steps=77), np.array([0.15]), np.array([0.02])).tolist() == [77]


@pytest.mark.parametrize("start", ["contact", "approach"])
def test_the_batched_info_has_the_single_envs_keys_and_values(start: str) -> None:
    kwargs = {"force_noise_std": 0.0, "tangential_speed": 0.02, "start": start}
    single, vec = EdgeFollowEnv(backend="model", task="curved", **kwargs), EdgeFollowVectorEnv(2, "curved", **kwargs)
    single.reset(seed=0)
    vec.reset(seed=0)
    _, _, _, _, one = single.step(np.array([0.1]))
    _, _, _, _, batch = vec.step(np.array([[0.1], [0.1]]))
    assert set(batch) == set(one)
    for key, value in one.items():
        assert np.array_equal(np.asarray(batch[key][0]), np.asarray(value)), key


def test_the_batched_model_uses_the_single_envs_names() -> None:
    model = EdgeFollowVectorEnv(num_envs=3, task="step", stiffness_range=(5000.0, 20000.0)).model
    model.reset(slice(None), seed=1)
    assert isinstance(model.config, EnvConfig) and model.stiffness.shape == (3,)
    assert all(5000.0 <= k <= 20000.0 for k in model.stiffness)
    assert len(model.pool.contours) == 1
    for gone in ("cfg", "bank", "k"):
        assert not hasattr(model, gone), gone
