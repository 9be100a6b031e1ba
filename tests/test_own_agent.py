"""A user's own controller and agent: module:factory from the working directory, exported zoo names,
a run that names its controllers, and the training budget's rounding said up front."""

from __future__ import annotations

import argparse
import logging
import pathlib
import shutil
import sys

import gymnasium as gym
import pytest
from edgefollow.agents import zoo
from edgefollow.evaluation import commands
from edgefollow.evaluation.controllers import check_controller_spec, load_controller

from tests.test_agents import tiny

REPO = pathlib.Path(__file__).resolve().parents[1]
FACTORY_MODULE = "my_edge_controller"


def _env() -> gym.Env:
    return gym.make("EdgeFollow/Straight-v0", backend="model", tangential_speed=0.05)


def test_a_module_factory_is_found_in_the_working_directory(
    tmp_path: pathlib.Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    (tmp_path / f"{FACTORY_MODULE}.py").write_text(
        "from edgefollow.baselines import make_controller\n\n\n"
        "def factory(env):\n    return make_controller('standard', env)\n"
    )
    monkeypatch.chdir(tmp_path)
    monkeypatch.delitem(sys.modules, FACTORY_MODULE, raising=False)
    monkeypatch.setattr(sys, "path", [p for p in sys.path if p not in ("", ".", str(tmp_path))])
    check_controller_spec(f"{FACTORY_MODULE}:factory")
    env = _env()
    assert type(load_controller(f"{FACTORY_MODULE}:factory", env)).__name__ == "StandardController"
    env.close()
    assert str(tmp_path) not in sys.path  # looked up for that import only
    monkeypatch.delitem(sys.modules, FACTORY_MODULE, raising=False)


def test_an_exported_agent_is_a_controller_name(tmp_path: pathlib.Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from edgefollow.baselines import make_controller, registry

    shutil.copytree(zoo.ZOO_DIR / "ppo" / "seed0", tmp_path / "mine" / "seed0")
    monkeypatch.setattr(zoo, "ZOO_DIR", tmp_path)
    monkeypatch.setattr(registry, "CONTROLLERS", dict(registry.CONTROLLERS))  # no name outlives the test
    assert zoo.zoo_agents() == ("mine",)
    check_controller_spec("mine")
    check_controller_spec("mine@0")
    env = _env()
    assert make_controller("mine", env).model_dir == tmp_path / "mine" / "seed0"
    env.close()


def _evaluate_args(*argv: str) -> argparse.Namespace:
    parser = argparse.ArgumentParser()
    commands.register(parser.add_subparsers())
    return parser.parse_args(["evaluate", *argv])


@pytest.mark.parametrize(
    ("argv", "enabled"),
    [
        ((), True),
        (("--controllers", "standard", "--tasks", "step"), False),
        (("--controllers", "standard", "--preview-study"), True),
        (("--no-preview-study",), False),
    ],
)
def test_a_run_that_names_its_controllers_skips_the_preview_study(argv: tuple[str, ...], enabled: bool) -> None:
    assert commands.build_config(_evaluate_args(*argv)).preview_study.enabled == enabled


@pytest.mark.parametrize(
    ("algo", "n_timesteps", "changes", "trained"),
    [
        ("ppo", 200, {}, 256),  # rollouts of n_steps 32 x 4 envs
        ("ppo", 256, {}, 256),
        ("sac", 201, {}, 204),  # train_freq 1 x 4 envs
        ("sac", 201, {"train_freq": 2}, 208),
    ],
)
def test_the_budget_is_rounded_to_whole_rollouts(algo: str, n_timesteps: int, changes: dict, trained: int) -> None:
    from edgefollow.agents.train import steps_to_train

    config = tiny(algo, n_timesteps=n_timesteps)
    config = tiny(algo, n_timesteps=n_timesteps, hyperparams={**config.hyperparams, **changes})
    assert steps_to_train(config, n_timesteps) == trained


def test_training_says_once_that_it_rounds_the_budget(
    tmp_path: pathlib.Path, caplog: pytest.LogCaptureFixture, capsys: pytest.CaptureFixture[str]
) -> None:
    from edgefollow.agents.train import train

    with caplog.at_level(logging.INFO, logger="edgefollow.agents.train"):
        result = train(tiny("ppo", n_timesteps=200, eval_freq=0, checkpoint_freq=0, progress_bar=True), tmp_path)
    assert result.timesteps == 256
    notes = [r.getMessage() for r in caplog.records if r.getMessage().startswith("n_timesteps:")]
    assert notes == [
        "n_timesteps: training 256 env steps, not 200: rollouts of n_steps x n_envs = 128 steps are collected at "
        "a time; set n_timesteps to a multiple of 128 for an exact budget"
    ]
    assert "256/256" in capsys.readouterr().err  # the bar's total was the rounded budget from the start
