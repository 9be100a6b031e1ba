"""Teacher-student training: the teacher is refused as a benchmark agent, the student reads the env only."""

from __future__ import annotations

import csv
import pathlib
import shutil

import gymnasium as gym
import numpy as np
import pytest
import torch
import yaml
from edgefollow.agents import artifacts
from edgefollow.agents.config import TrainConfig
from edgefollow.agents.distill import DISTILL_FILE, DistillConfig, collect, distill, load_teacher, rollout_env
from edgefollow.agents.policies import LearnedController
from edgefollow.agents.privileged import PRIVILEGED_FEATURES
from edgefollow.agents.teacher import TeacherController, known_physics, task_kwargs
from edgefollow.agents.train import train
from stable_baselines3 import PPO

TEACHER = {
    "env_id": "EdgeFollow/Random-v0",
    "env_kwargs": {"backend": "model", "tangential_speed": 0.03, "random_pool_size": 8},
    "n_envs": 4,
    "n_timesteps": 256,
    "policy_kwargs": {"net_arch": [16]},
    "hyperparams": {"n_steps": 32, "batch_size": 64, "n_epochs": 1},
    "eval_freq": 0,
    "checkpoint_freq": 0,
    "progress_bar": False,
    "eval_env_kwargs": {"tangential_speed": 0.02},
    "residual": True,
    "residual_scale": 0.2,
    "base_controller": "fdp",
    "privileged_actor": True,
}
TINY = DistillConfig(iterations=4, steps_per_iteration=1024, n_envs=8, epochs=8, batch_size=128, learning_rate=3.0e-3)
SIZE = 2 + 5 + 2 * 4  # the env's observation (preview_steps 5, history 4)


@pytest.fixture(scope="module")
def teacher_dir(tmp_path_factory: pytest.TempPathFactory) -> pathlib.Path:
    """A tiny teacher whose action head is drawn large, so that its actions are far from a fresh student's."""
    out = tmp_path_factory.mktemp("teacher")
    train(TrainConfig.from_dict(TEACHER), out)
    model = PPO.load(str(out / "model.zip"), device="cpu")
    generator = torch.Generator().manual_seed(5)
    with torch.no_grad():
        head = model.policy.action_net
        head.weight.copy_(torch.randn(head.weight.shape, generator=generator) * 0.5)
    model.save(str(out / "model.zip"))
    return out


@pytest.fixture(scope="module")
def student_dir(teacher_dir: pathlib.Path, tmp_path_factory: pytest.TempPathFactory) -> pathlib.Path:
    out = tmp_path_factory.mktemp("student")
    distill(teacher_dir, out, TINY)
    return out


def _rows(directory: pathlib.Path) -> list[dict[str, str]]:
    with (directory / DISTILL_FILE).open() as handle:
        return list(csv.DictReader(handle))


def test_learned_controller_refuses_a_teacher(teacher_dir: pathlib.Path) -> None:
    with pytest.raises(ValueError, match=r"got a teacher \(privileged_actor: true\).*edgefollow distill"):
        LearnedController(teacher_dir)


def test_the_student_takes_the_env_observation_space(student_dir: pathlib.Path) -> None:
    controller = LearnedController(student_dir)
    env = gym.make("EdgeFollow/Step-v0", backend="model")
    assert controller.model.observation_space.shape == env.observation_space.shape == (SIZE,)
    assert controller.normalizer.obs_rms.mean.shape == (SIZE,)
    assert not controller.config.privileged_actor and not controller.config.privileged_critic
    obs, _ = env.reset(seed=0)
    action, _ = controller.predict(obs)
    assert action.shape == (1,) and np.isfinite(action).all()


def test_the_privileged_columns_change_nothing_the_student_does(
    teacher_dir: pathlib.Path, student_dir: pathlib.Path
) -> None:
    teacher, student = load_teacher(teacher_dir), LearnedController(student_dir).model
    runs = []
    for scale in (0.0, 50.0):
        venv = rollout_env(teacher.config, 4, seed=3)
        obs = venv.reset()
        obs[:, SIZE:] += scale * np.arange(1, len(PRIVILEGED_FEATURES) + 1, dtype=np.float32)
        runs.append(collect(venv, obs, teacher, student, SIZE, 1, 0.0, np.random.default_rng(0)))
        venv.close()
    (inputs_a, labels_a, _, next_a), (inputs_b, labels_b, _, next_b) = runs
    np.testing.assert_array_equal(inputs_a, inputs_b)
    np.testing.assert_array_equal(next_a, next_b)  # the same student actions: the same next states
    assert not np.array_equal(labels_a, labels_b)  # the teacher does read them


def test_a_residual_teacher_gives_a_residual_student(student_dir: pathlib.Path) -> None:
    controller = LearnedController(student_dir)
    assert controller.config.residual and controller.config.base_controller == "fdp"
    assert controller.config.residual_scale == 0.2
    assert type(controller.base).__name__ == "PreviewController"


def test_distillation_drives_the_error_to_the_teacher_down(student_dir: pathlib.Path) -> None:
    rows = _rows(student_dir)
    assert [int(r["iteration"]) for r in rows] == [0, 1, 2, 3]
    assert [int(r["dataset_size"]) for r in rows] == [1024, 2048, 3072, 4096]
    assert [float(r["teacher_share"]) for r in rows] == [1.0, 0.0, 0.0, 0.0]
    first, last = float(rows[0]["rollout_mse"]), float(rows[-1]["rollout_mse"])
    assert last < first / 2


def test_the_same_seed_gives_the_same_student(
    teacher_dir: pathlib.Path, student_dir: pathlib.Path, tmp_path: pathlib.Path
) -> None:
    distill(teacher_dir, tmp_path / "again", TINY)
    a, b = artifacts.saved_arrays(student_dir), artifacts.saved_arrays(tmp_path / "again")
    assert a.keys() == b.keys() and "vecnormalize/obs_rms.mean" in a
    for name in a:
        np.testing.assert_array_equal(a[name], b[name], err_msg=name)
    assert _rows(student_dir) == _rows(tmp_path / "again")


def test_the_student_records_its_teacher_and_budget(teacher_dir: pathlib.Path, student_dir: pathlib.Path) -> None:
    meta = yaml.safe_load((student_dir / "meta.json").read_text())
    assert meta["teacher"] == str(teacher_dir)
    assert meta["distillation"]["iterations"] == 4
    assert meta["timesteps"] == 256 + 4 * 1024
    assert LearnedController(student_dir).training_budget == f"{256 + 4 * 1024} env steps"


def test_the_teacher_on_known_physics(teacher_dir: pathlib.Path) -> None:
    config = TrainConfig.from_dict(TEACHER)
    env = gym.make("EdgeFollow/Curved-v0", disable_env_checker=True, **task_kwargs(config, 0.03))
    features = known_physics(env.unwrapped.config)
    np.testing.assert_allclose(features[0, [0, 5]], [np.log10(env.unwrapped.config.stiffness), np.log10(0.03)])
    controller = TeacherController(teacher_dir, env.unwrapped.config)
    obs, _ = env.reset(seed=0)
    action, _ = controller.predict(obs, episode_start=np.array([True]))
    assert action.shape == (1,) and np.isfinite(action).all()
    ranged = gym.make("EdgeFollow/Curved-v0", backend="model", stiffness_range=(1000.0, 5000.0))
    with pytest.raises(ValueError, match=r"expected fixed physics.*stiffness_range"):
        known_physics(ranged.unwrapped.config)


def test_a_folder_without_privileged_inputs_is_no_teacher(teacher_dir: pathlib.Path, tmp_path: pathlib.Path) -> None:
    folder = tmp_path / "plain"
    shutil.copytree(teacher_dir, folder)
    data = yaml.safe_load((folder / "config.yaml").read_text())
    (folder / "config.yaml").write_text(yaml.safe_dump({**data, "privileged_actor": False}))
    with pytest.raises(ValueError, match=r"--teacher .*: expected a teacher \(privileged_actor: true"):
        load_teacher(folder)
    with pytest.raises(ValueError, match="expected a run folder with config.yaml and model.zip"):
        load_teacher(tmp_path / "missing")


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"iterations": 0}, r"iterations: expected an integer >= 1, got 0"),
        ({"steps_per_iteration": 4, "n_envs": 8}, r"steps_per_iteration: expected at least n_envs=8"),
        ({"teacher_share": 1.5}, r"teacher_share: expected a number in \[0, 1\], got 1.5"),
    ],
)
def test_bad_distillation_arguments(changes: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        DistillConfig(**changes)


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"privileged_critic": True}, "privileged_actor: expected privileged_critic false"),
        ({"algo": "sac", "hyperparams": {}}, "privileged_actor: expected algo 'ppo'"),
        ({"vec_env": "dummy", "n_envs": 1}, "privileged_actor: expected algo 'ppo' on the batched"),
    ],
)
def test_a_teacher_needs_ppo_on_the_batched_backend(changes: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        TrainConfig.from_dict({**TEACHER, **changes})


def test_distill_command_rejects_bad_arguments(
    teacher_dir: pathlib.Path, tmp_path: pathlib.Path, capsys: pytest.CaptureFixture
) -> None:
    from edgefollow.cli import main

    with pytest.raises(SystemExit) as exit_info:
        main(["distill", "--teacher", str(teacher_dir), "--out", str(tmp_path / "s"), "--iterations", "0"])
    assert exit_info.value.code == 2
    assert "expected an integer iteration count >= 1, got 0" in capsys.readouterr().err
    assert main(["distill", "--teacher", str(tmp_path), "--out", str(tmp_path / "s")]) == 2
    assert "--teacher: expected a run folder" in capsys.readouterr().err
