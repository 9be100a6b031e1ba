"""Evaluating a training run's checkpoint: its own normalizer, or a refusal naming the file it needs."""

from __future__ import annotations

import pathlib

import gymnasium as gym
import numpy as np
import pytest
from edgefollow.agents import train as train_module
from edgefollow.agents.policies import load_normalizer
from edgefollow.agents.train import train
from edgefollow.evaluation.controllers import load_controller
from stable_baselines3.common.callbacks import BaseCallback

from tests.test_agents import tiny

#: Env steps after which the fake Ctrl-C stops the tiny training.
INTERRUPT_AT = 128


class _Interrupt(BaseCallback):
    def _on_step(self) -> bool:
        if self.num_timesteps >= INTERRUPT_AT:
            raise KeyboardInterrupt
        return True


@pytest.fixture(scope="module")
def interrupted_run(tmp_path_factory: pytest.TempPathFactory) -> pathlib.Path:
    """A tiny PPO run stopped by Ctrl-C: config.yaml and checkpoints/interrupted_128_steps.*, no model.zip."""
    run = tmp_path_factory.mktemp("interrupted") / "run"
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(train_module, "callbacks", lambda config, out: _Interrupt())
        assert train(tiny("ppo"), run).interrupted
    return run


def _env() -> gym.Env:
    return gym.make("EdgeFollow/Straight-v0", backend="model", tangential_speed=0.05)


def test_a_checkpoint_evaluates_with_its_own_normalizer(interrupted_run: pathlib.Path) -> None:
    checkpoint = interrupted_run / "checkpoints" / f"interrupted_{INTERRUPT_AT}_steps.zip"
    stats = load_normalizer(interrupted_run / "checkpoints" / f"interrupted_vecnormalize_{INTERRUPT_AT}_steps.pkl")
    env = _env()
    policy = load_controller(str(checkpoint), env)
    assert policy.normalizer is not None
    np.testing.assert_array_equal(policy.normalizer.obs_rms.mean, stats.obs_rms.mean)
    np.testing.assert_array_equal(policy.normalizer.obs_rms.var, stats.obs_rms.var)
    assert policy.training_budget == f"{INTERRUPT_AT} env steps"
    env.close()


def test_a_checkpoint_without_its_statistics_is_refused_naming_them(
    interrupted_run: pathlib.Path, tmp_path: pathlib.Path
) -> None:
    import shutil

    run = tmp_path / "run"
    shutil.copytree(interrupted_run, run)
    stats = run / "checkpoints" / f"interrupted_vecnormalize_{INTERRUPT_AT}_steps.pkl"
    stats.unlink()
    env = _env()
    with pytest.raises(FileNotFoundError, match=str(stats)):
        load_controller(str(run / "checkpoints" / f"interrupted_{INTERRUPT_AT}_steps.zip"), env)
    env.close()


def test_a_foreign_zip_without_statistics_is_evaluated_with_a_warning(
    interrupted_run: pathlib.Path, tmp_path: pathlib.Path
) -> None:
    import shutil

    foreign = tmp_path / "agent.zip"  # an SB3 file outside any run folder: no config says it normalized
    shutil.copy(interrupted_run / "checkpoints" / f"interrupted_{INTERRUPT_AT}_steps.zip", foreign)
    env = _env()
    with pytest.warns(UserWarning, match="no observation statistics 'vecnormalize.pkl'"):
        assert load_controller(str(foreign), env).normalizer is None
    env.close()


def test_an_interrupted_run_folder_points_to_its_checkpoint(interrupted_run: pathlib.Path) -> None:
    from edgefollow.evaluation.controllers import check_controller_spec

    checkpoint = interrupted_run / "checkpoints" / f"interrupted_{INTERRUPT_AT}_steps.zip"
    with pytest.raises(ValueError, match="no model.zip") as error:
        check_controller_spec(str(interrupted_run))
    assert f"--controllers {checkpoint}" in str(error.value) and "--resume" in str(error.value)
    assert "without config.yaml" not in str(error.value)
