"""A user's mistake on the command line is a usage error (exit 2) naming the argument, never a traceback.

Each case also leaves no output folder behind: the check runs before anything is written.
"""

from __future__ import annotations

import pathlib
import re

import pytest

from edgefollow.cli import main

REPO = pathlib.Path(__file__).resolve().parents[1]
PPO_RUN = REPO / "agents" / "zoo" / "ppo" / "seed0"  # a finished PPO run folder (config.yaml, model.zip)


def _corrupt_zip(tmp: pathlib.Path) -> str:
    (tmp / "corrupt.zip").write_bytes(b"PK\x03\x04 not really a zip")
    return str(tmp / "corrupt.zip")


def _ppo_checkpoint_without_statistics(tmp: pathlib.Path) -> str:
    import shutil

    (tmp / "checkpoints").mkdir()
    shutil.copy(PPO_RUN / "model.zip", tmp / "checkpoints" / "rl_model_64_steps.zip")
    return str(tmp / "checkpoints" / "rl_model_64_steps.zip")


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (
            ["train", "--config", "configs/agents/sac.yaml", "--resume", str(PPO_RUN)],
            r"--resume .*: expected a checkpoint of algo 'sac' \(--config\), got a 'ppo' model",
        ),
        (["train", "--config", "configs/agents/ppo.yaml", "--resume", _corrupt_zip], "expected a stable-baselines3"),
        (
            ["train", "--config", "configs/agents/ppo.yaml", "--resume", _ppo_checkpoint_without_statistics],
            r"statistics '.*rl_model_vecnormalize_64_steps\.pkl' are missing",
        ),
        (
            ["train", "--config", "configs/agents/ppo.yaml", "policy_kwargs.net_arch=64"],
            r"policy_kwargs\.net_arch: expected layer widths such as \[64, 64\] or \{pi: \[64, 64\], vf: ",
        ),
        (
            ["train", "--config", "configs/agents/sac.yaml", "policy_kwargs.net_arch={pi: [8], vf: [8]}"],
            r"policy_kwargs\.net_arch: expected the keys \('pi', 'qf'\) \(sac\), got 'vf'",
        ),
        (
            ["train", "--config", "configs/agents/ppo.yaml", "policy_kwargs.activation=tanh"],
            r"policy_kwargs\.activation: not an argument of MlpPolicy \(ppo\)\. Did you mean 'activation_fn'\?",
        ),
        (
            ["train", "--config", "configs/agents/ppo.yaml", "policy_kwargs.activation_fn=tanhh"],
            r"policy_kwargs\.activation_fn: expected one of .*Did you mean 'tanh'\?",
        ),
        (["train", "--config", "configs/agents/ppo.yaml", "policy=MlpPolcy"], r"policy: .*Did you mean 'MlpPolicy'"),
        (
            ["robustness", "--controllers", "ppo", "--training-seeds", "7", "--quick"],
            r"training_seeds: the zoo agent 'ppo' has seeds \[0, 1, 2, 3, 4\], expected all of \[7\]",
        ),
    ],
)
def test_a_mistake_is_a_usage_error_and_writes_nothing(
    argv: list, message: str, tmp_path: pathlib.Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture
) -> None:
    monkeypatch.chdir(REPO)
    argv = [arg(tmp_path) if callable(arg) else arg for arg in argv]
    out = tmp_path / "out"
    assert main([*argv, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert re.search(message, err), err
    assert "Traceback" not in err and not out.exists()
