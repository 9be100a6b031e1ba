"""Training runs: the progress bar without rich, resuming a run folder, zoo export, no SB3 temp folders."""

from __future__ import annotations

import json
import pathlib
import sys
import tempfile
import zipfile

import pytest
import yaml
from edgefollow.agents import artifacts, catalogue, export
from edgefollow.agents import train as train_module
from edgefollow.agents.config import load_config
from edgefollow.agents.train import build_model, train
from stable_baselines3.common.callbacks import BaseCallback

from edgefollow.cli import main
from tests.test_agents import TINY, TINY_HYPERPARAMS, tiny

REPO = pathlib.Path(__file__).resolve().parents[1]
CONFIGS = sorted((REPO / "configs" / "agents").glob("*.yaml"))
#: Overrides that shrink a shipped config to a few seconds; its callbacks and progress bar stay as configured.
SHRINK = {
    "n_envs": 2,
    "vec_env": "dummy",
    "n_timesteps": 64,
    "policy_kwargs.net_arch": [8],
    "env_kwargs.backend": "model",
    "n_eval_episodes": 1,
    "eval_env_kwargs.tangential_speed": 0.1,
    "eval_env_kwargs.backend": "model",
}
SHRINK_HYPERPARAMS = {
    "ppo": {"n_steps": 32, "batch_size": 32, "n_epochs": 1},
    "sac": {"learning_starts": 16, "batch_size": 16, "buffer_size": 1000, "gradient_steps": 1},
}
#: Libraries that parsing the command line must not import (seconds of start-up).
HEAVY = ("torch", "stable_baselines3", "matplotlib", "pybullet")


def _without_rich(monkeypatch: pytest.MonkeyPatch) -> None:
    """Make ``import rich`` fail, as in the default install (rich is not a dependency)."""
    monkeypatch.setitem(sys.modules, "rich", None)
    monkeypatch.setitem(sys.modules, "tqdm.rich", None)


def _shrunk(path: pathlib.Path) -> list[str]:
    data = yaml.safe_load(path.read_text())
    items = {**SHRINK, **{f"hyperparams.{key}": value for key, value in SHRINK_HYPERPARAMS[data["algo"]].items()}}
    if data.get("privileged_critic") or data.get("privileged_actor") or data.get("curriculum"):  # batched backend only
        items["vec_env"] = "batched"
    return [f"{key}={json.dumps(value)}" for key, value in items.items()]


# ------------------------------------------------------------ progress bar
def test_training_shows_a_progress_bar_without_rich(
    tmp_path: pathlib.Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    _without_rich(monkeypatch)
    result = train(tiny("ppo", progress_bar=True), tmp_path)
    assert not result.interrupted and result.timesteps == 256
    assert "256/256" in capsys.readouterr().err  # tqdm's "n/total" at the end


@pytest.mark.parametrize("path", CONFIGS, ids=lambda p: p.stem)
def test_shipped_configs_train_with_their_callbacks(
    path: pathlib.Path, tmp_path: pathlib.Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """Each shipped config's callbacks, progress bar included, on a tiny budget and the model backend."""
    _without_rich(monkeypatch)
    config = load_config(path, _shrunk(path))
    kinds = [type(item) for item in train_module.callbacks(config, tmp_path / "probe").callbacks]
    assert (train_module.TqdmProgressBar in kinds) == config.progress_bar
    result = train(config, tmp_path / "run")
    assert not result.interrupted and result.timesteps >= config.n_timesteps
    assert (tmp_path / "run" / "model.zip").is_file()
    if config.progress_bar:
        assert f"/{config.n_timesteps}" in capsys.readouterr().err


# --------------------------------------------------- resume from a run folder
class _Interrupt(BaseCallback):
    def _on_step(self) -> bool:
        if self.num_timesteps >= 128:
            raise KeyboardInterrupt
        return True


def test_resume_a_run_folder_after_ctrl_c(
    tmp_path: pathlib.Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    run = tmp_path / "run"
    with monkeypatch.context() as patch:
        patch.setattr(train_module, "callbacks", lambda config, out: _Interrupt())
        assert train(tiny("ppo"), run).interrupted
    assert not (run / "model.zip").exists()
    config_file = tmp_path / "tiny.yaml"
    config_file.write_text(yaml.safe_dump({**TINY, "n_timesteps": 256, "hyperparams": TINY_HYPERPARAMS["ppo"]}))
    assert main(["train", "--config", str(config_file), "--resume", str(run / "checkpoints")]) == 0  # no --out
    meta = json.loads((run / "meta.json").read_text())
    assert meta["resumed_from"] == str(run / "checkpoints" / "interrupted_128_steps.zip")
    assert meta["timesteps"] == 256 and (run / "model.zip").is_file()
    assert "saved agent to" in capsys.readouterr().out


def _fake_model(path: pathlib.Path, timesteps: int) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    with zipfile.ZipFile(path, "w") as archive:
        archive.writestr("data", json.dumps({"num_timesteps": timesteps}))


@pytest.mark.parametrize(
    ("files", "final_steps", "expected"),
    [
        (["rl_model_128_steps.zip", "interrupted_192_steps.zip"], None, "checkpoints/interrupted_192_steps.zip"),
        (["rl_model_256_steps.zip", "interrupted_192_steps.zip"], None, "checkpoints/rl_model_256_steps.zip"),
        (["rl_model_128_steps.zip"], 256, "model.zip"),  # the finished run trained more
        (["rl_model_256_steps.zip"], 256, "checkpoints/rl_model_256_steps.zip"),  # a tie: the checkpoint
        ([], 256, "model.zip"),
    ],
)
def test_a_run_folder_resumes_from_its_newest_checkpoint(
    tmp_path: pathlib.Path, files: list[str], final_steps: int | None, expected: str
) -> None:
    for name in files:
        _fake_model(tmp_path / "checkpoints" / name, int(name.split("_")[-2]))
    if final_steps is not None:
        _fake_model(tmp_path / "model.zip", final_steps)
    resolved = artifacts.checkpoint_files(tmp_path)
    assert resolved.model == tmp_path / expected
    if expected.startswith("checkpoints/"):  # with the checkpoint's own statistics and replay buffer
        assert resolved == artifacts.checkpoint_files(tmp_path / expected)
        assert artifacts.checkpoint_files(tmp_path / "checkpoints") == resolved  # the folder the CLI prints


def test_resume_of_an_empty_folder_names_what_it_looked_for(tmp_path: pathlib.Path, capsys) -> None:
    assert main(["train", "--config", str(REPO / "configs/agents/ppo.yaml"), "--resume", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "resume: no model" in err and "no checkpoint" in err and str(tmp_path / "checkpoints") in err


# ---------------------------------------------------------- zoo overwrite
def _run_dir(path: pathlib.Path, text: str, seed: int = 0) -> pathlib.Path:
    from edgefollow.agents.config import TrainConfig

    path.mkdir(parents=True)
    for name in ("model.zip", "vecnormalize.pkl"):
        (path / name).write_text(f"{text} {name}")
    (path / "config.yaml").write_text(TrainConfig(seed=seed).to_yaml())
    return path


def test_export_to_zoo_refuses_to_overwrite_an_agent(tmp_path: pathlib.Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(catalogue, "ZOO_DIR", tmp_path / "zoo")
    first = export.export_to_zoo(_run_dir(tmp_path / "first", "first"), "ppo", sweep=False)
    assert first == tmp_path / "zoo" / "ppo" / "seed0" and (first / "model.zip").read_text() == "first model.zip"
    second = _run_dir(tmp_path / "second", "second")
    (second / "vecnormalize.pkl").unlink()
    with pytest.raises(FileExistsError, match=r"export_to_zoo\(name='ppo', seed=0\).*pass overwrite=True"):
        export.export_to_zoo(second, "ppo", sweep=False)
    assert (first / "model.zip").read_text() == "first model.zip"  # untouched
    export.export_to_zoo(second, "ppo", sweep=False, overwrite=True)
    assert (first / "model.zip").read_text() == "second model.zip"
    assert not (first / "vecnormalize.pkl").exists()  # nothing of the replaced agent stays


def test_export_to_zoo_needs_a_trained_run(tmp_path: pathlib.Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(catalogue, "ZOO_DIR", tmp_path / "zoo")
    with pytest.raises(FileNotFoundError, match=r"run_dir: expected a run directory .* with model\.zip"):
        export.export_to_zoo(tmp_path, "new", sweep=False)
    assert not (tmp_path / "zoo").exists()


# ------------------------------------------------------ no SB3-* temp folders
def test_training_leaves_no_folder_in_the_system_temp_folder(
    tmp_path: pathlib.Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    temp = tmp_path / "tmp"
    temp.mkdir()
    monkeypatch.setenv("TMPDIR", str(temp))
    monkeypatch.setattr(tempfile, "tempdir", None)  # tempfile.gettempdir() reads TMPDIR again
    assert tempfile.gettempdir() == str(temp)
    train(tiny("ppo"), tmp_path / "run")
    train(tiny("ppo", n_timesteps=384), tmp_path / "run", resume=tmp_path / "run")
    config = tiny("sac")
    build_model(config, train_module.envs.train_env(config), tmp_path / "sac").learn(64)
    assert not list(temp.glob("SB3-*"))


@pytest.mark.parametrize(("asked", "warnings"), [(None, 0), (True, 1)])
def test_the_missing_tensorboard_is_mentioned_only_when_asked_for(
    asked: bool | None, warnings: int, tmp_path: pathlib.Path, monkeypatch: pytest.MonkeyPatch, caplog
) -> None:
    import importlib.util

    find_spec = importlib.util.find_spec
    missing = {"tensorboard"}  # as in the default install
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name in missing else find_spec(name, *a))
    changes = {} if asked is None else {"tensorboard": asked}
    with caplog.at_level("WARNING", logger="edgefollow.agents.train"):
        train(tiny("ppo", n_timesteps=128, eval_freq=0, checkpoint_freq=0, **changes), tmp_path)
    assert sum("tensorboard is not installed" in r.getMessage() for r in caplog.records) == warnings
