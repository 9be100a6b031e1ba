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
from edgefollow.agents import catalogue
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

    shutil.copytree(catalogue.ZOO_DIR / "ppo" / "seed0", tmp_path / "mine" / "seed0")
    monkeypatch.setattr(catalogue, "ZOO_DIR", tmp_path)
    monkeypatch.setattr(registry, "CONTROLLERS", dict(registry.CONTROLLERS))  # no name outlives the test
    assert catalogue.zoo_agents() == ("mine",)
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


# ----------------------------------------------- train -> Ctrl-C -> resume -> evaluate -> leaderboard
#: docs/own-agent.md's walkthrough shrunk to seconds: the model backend, a tiny network, a checkpoint every 256 steps.
OWN_CONFIG = {
    "algo": "ppo",
    "env_id": "EdgeFollow/Random-v0",
    "env_kwargs": {"backend": "model", "tangential_speed_range": [0.015, 0.05], "random_pool_size": 8},
    "n_envs": 4,
    "n_timesteps": 10_000_000,  # stopped by Ctrl-C long before
    "policy_kwargs": {"net_arch": [8]},
    "hyperparams": {"n_steps": 32, "batch_size": 64, "n_epochs": 1},
    "eval_freq": 0,
    "checkpoint_freq": 256,
    "progress_bar": False,
}
#: The evaluation of docs/own-agent.md on one task, two seeds and a coarse speed search.
OWN_EXPERIMENT = """\
tasks: [straight]
backend: model
seeds: [0, 1]
sweep_speeds_m_s: [0.02, 0.04]
search: {start_m_s: 0.02, coarse_step_m_s: 0.02, maximum_m_s: 0.06}
"""
#: Env steps the resumed run trains beyond its checkpoint (whole rollouts of 32 x 4).
RESUMED_STEPS = 512


def test_a_users_agent_trains_resumes_after_ctrl_c_and_joins_the_leaderboard(
    tmp_path: pathlib.Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    import csv
    import os
    import signal
    import subprocess
    import time

    import yaml
    from edgefollow.agents.artifacts import latest_checkpoint, saved_timesteps

    from edgefollow.cli import main

    monkeypatch.chdir(tmp_path)
    pathlib.Path("mine.yaml").write_text(yaml.safe_dump(OWN_CONFIG))
    pathlib.Path("experiment.yaml").write_text(OWN_EXPERIMENT)
    run = tmp_path / "runs" / "mine"
    trainer = subprocess.Popen(
        [sys.executable, "-m", "edgefollow", "train", "--config", "mine.yaml", "--out", str(run)],
        env={**os.environ, "PYTHONPATH": str(REPO)},
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        deadline = time.monotonic() + 180.0
        while not list((run / "checkpoints").glob("rl_model_*_steps.zip")):
            assert trainer.poll() is None and time.monotonic() < deadline, "no checkpoint was written"
            time.sleep(0.1)
        trainer.send_signal(signal.SIGINT)  # Ctrl-C
        _, err = trainer.communicate(timeout=180.0)  # a hang, not a slow exit on a loaded machine
    finally:
        if trainer.poll() is None:
            trainer.kill()
    assert trainer.returncode == 130 and f"(continue with --resume {run})" in err, err
    checkpoint = latest_checkpoint(run).model
    interrupted_at = saved_timesteps(checkpoint)
    assert checkpoint.name == f"interrupted_{interrupted_at}_steps.zip" and not (run / "model.zip").exists()

    budget = f"n_timesteps={interrupted_at + RESUMED_STEPS}"
    assert main(["train", "--config", "mine.yaml", budget, "--resume", str(run)]) == 0
    assert saved_timesteps(run / "model.zip") == interrupted_at + RESUMED_STEPS

    specs = ["standard", str(checkpoint), str(run)]
    argv = ["evaluate", "--config", "experiment.yaml", "--controllers", *specs, "--out", "results", "--workers", "1"]
    assert main([*argv, "--no-progress", "--skip-figures"]) == 0
    with open("results/leaderboard.csv", newline="") as handle:
        rows = {row["controller"]: row for row in csv.DictReader(handle)}
    assert set(rows) == set(specs)
    assert rows[str(checkpoint)]["training_budget"] == f"{interrupted_at} env steps"
    assert rows[str(run)]["training_budget"] == f"{interrupted_at + RESUMED_STEPS} env steps"
    assert str(run) in capsys.readouterr().out  # the leaderboard printed at the end
