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
        (
            ["evaluate", "--seeds", "0-100000"],
            r"22 controller runs x 4 tasks x 100001 seeds = 8,800,088 episodes per speed point(.|\n)*pass --yes",
        ),
        (["evaluate", "--seeds", ""], r"--seeds: expected at least one seed"),
        (["evaluate", "--preview-steps", "1000"], r"preview_steps: expected at most 50 periods"),
        (["evaluate", "--controllers", "FDP"], r"got 'FDP'\. Did you mean 'fdp'\?"),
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


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["sysid", "--out", "{tmp}/bode.txt"], r"--out: expected a folder or a \.png file, got '.*bode\.txt'"),
    ],
)
def test_a_bad_argument_value_is_refused_while_parsing(
    argv: list, message: str, tmp_path: pathlib.Path, capsys: pytest.CaptureFixture
) -> None:
    with pytest.raises(SystemExit) as exit_info:
        main([arg.format(tmp=tmp_path) for arg in argv])
    assert exit_info.value.code == 2
    assert re.search(message, capsys.readouterr().err)
    assert not list(tmp_path.iterdir())


def test_controller_names_are_stripped_of_spaces() -> None:
    from edgefollow.evaluation.commands import _names

    assert _names("--controllers", ["standard, fdp", " ppo"]) == ("standard", "fdp", "ppo")


def test_an_unknown_controller_lists_the_names_once() -> None:
    from edgefollow.baselines import make_controller
    from edgefollow.envs.config import EnvConfig

    config = EnvConfig(backend="model")
    with pytest.raises(ValueError, match=r"name: expected a controller name \(a string such as 'fdp'\), got int 123"):
        make_controller(123, config)
    with pytest.raises(ValueError) as error:
        make_controller("FDP", config)
    message = str(error.value)
    assert message.endswith("got 'FDP'. Did you mean 'fdp'?") and "ppo@1" not in message
    assert message.count("@k") == 1 and len(message) < 300, message


def test_a_number_given_as_a_string_is_named_a_string() -> None:
    from edgefollow.envs.config import EnvConfig

    with pytest.raises(ValueError, match=r"tangential_speed: expected a number in m/s, got the string '0\.02'"):
        EnvConfig.from_kwargs({"tangential_speed": "0.02"})
    with pytest.raises(ValueError, match=r"stiffness: expected a number in N/m, got the string '1e4'"):
        EnvConfig.from_kwargs({"stiffness": "1e4"})
