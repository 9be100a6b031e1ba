"""Distil a deployable student from a privileged teacher: DAgger on the student's own rollouts (RMA phase 2).

A teacher (``privileged_actor: true``, agents/teacher.py) acts on the env's observation plus the episode's true
physics. :func:`distill` rolls out the *student* (its deterministic mean action; in the first iteration each
step takes the teacher's action instead with probability ``teacher_share``, the β-mixture of Ross et al. 2011)
in the teacher's training env distribution (the batched model backend with the teacher's ``env_kwargs``,
ranges included, and no curriculum), labels every visited state with the teacher's deterministic action (the
teacher sees the observation and the privileged columns through its own saved, frozen ``VecNormalize``
statistics), aggregates the dataset and regresses the student's actor mean on it (MSE, Adam, seeded):
Kumar et al. 2021 §III-C; Lee et al. 2020.

The student reads the env's observation only (the teacher's columns minus :data:`PRIVILEGED_FEATURES`),
normalized with the teacher's statistics of those columns. It is saved as a normal run folder: model.zip
(an SB3 PPO with ``MlpPolicy`` whose actor holds the regressed weights; its critic is untrained),
vecnormalize.pkl, config.yaml (the teacher's config without the privileged actor), meta.json (the teacher
and the distillation arguments), summary.json and distill.csv (per iteration: the student's MSE to the
teacher on its own fresh rollout before the update, the fit on the aggregate after it). A residual teacher
gives a residual student (same base controller and scale), as the saved config carries them.
"""

from __future__ import annotations

import dataclasses
import pathlib
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch
from edgefollow.agents import artifacts, envs
from edgefollow.agents.config import TrainConfig, load_config
from edgefollow.agents.inference import numpy_actor
from edgefollow.agents.policies import CONFIG_FILE, MODEL_FILE, VECNORMALIZE_FILE, frozen_normalization, load_normalizer
from edgefollow.agents.privileged import PRIVILEGED_FEATURES

from edgefollow.atomic import atomic_path

#: Per-iteration record of a distillation, in the student's run folder.
DISTILL_FILE = "distill.csv"


@dataclass(frozen=True)
class DistillConfig:
    """The distillation's arguments.

    Attributes:
        iterations: DAgger iterations (rollout, label, aggregate, regress).
        steps_per_iteration: Env steps per iteration, summed over envs (rounded down to whole steps of all envs).
        seed: Seed of the student's initial weights, the env, the β-mixture and the minibatches.
        n_envs: Parallel envs of the rollouts (batched model backend).
        epochs: Passes over the aggregated dataset per iteration.
        batch_size: Minibatch size of the regression.
        learning_rate: Adam's step size.
        teacher_share: β of the first iteration: the share of its steps that take the teacher's action (0..1);
            later iterations are the student's alone.
    """

    iterations: int = 8
    steps_per_iteration: int = 65536
    seed: int = 0
    n_envs: int = 128
    epochs: int = 4
    batch_size: int = 1024
    learning_rate: float = 1.0e-3
    teacher_share: float = 1.0

    def __post_init__(self) -> None:
        for name in ("iterations", "n_envs", "epochs", "batch_size"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"{name}: expected an integer >= 1, got {value!r}")
        if self.steps_per_iteration < self.n_envs:
            raise ValueError(
                f"steps_per_iteration: expected at least n_envs={self.n_envs} (one step of every env), "
                f"got {self.steps_per_iteration}"
            )
        if not self.learning_rate > 0:
            raise ValueError(f"learning_rate: expected a positive number, got {self.learning_rate!r}")
        if not 0.0 <= self.teacher_share <= 1.0:
            raise ValueError(f"teacher_share: expected a number in [0, 1], got {self.teacher_share!r}")


@dataclass(frozen=True)
class Teacher:
    """A loaded teacher: its config, SB3 model, frozen statistics and deterministic actor on the full observation."""

    directory: pathlib.Path
    config: TrainConfig
    model: Any
    normalizer: Any
    forward: Callable[[np.ndarray], np.ndarray]

    def act(self, obs: np.ndarray) -> np.ndarray:
        """The teacher's deterministic action (n, 1) in [-1, 1] for raw privileged observations (n, size + 6)."""
        return np.asarray(self.forward(frozen_normalization(self.normalizer)(obs)), dtype=np.float32)


def load_teacher(teacher_dir: str | pathlib.Path) -> Teacher:
    """The teacher of ``teacher_dir`` (a ``privileged_actor: true`` run folder), or a ``ValueError`` saying why not."""
    from stable_baselines3 import PPO

    directory = pathlib.Path(teacher_dir)
    path = directory / CONFIG_FILE
    if not path.is_file() or not (directory / MODEL_FILE).is_file():
        raise ValueError(
            f"--teacher: expected a run folder with {CONFIG_FILE} and {MODEL_FILE}, got {str(directory)!r}"
        )
    config = load_config(path)
    if not config.privileged_actor:
        raise ValueError(
            f"--teacher {directory}: expected a teacher (privileged_actor: true in its {CONFIG_FILE}, e.g. trained "
            "with configs/agents/ppo_teacher.yaml), got an agent without privileged inputs"
        )
    normalizer = load_normalizer(directory / VECNORMALIZE_FILE) if config.normalize else None
    model = PPO.load(str(directory / MODEL_FILE), device="cpu")
    forward = numpy_actor(model)
    assert forward is not None, "a teacher is a plain MlpPolicy"
    return Teacher(directory, config, model, normalizer, forward)


def student_config(teacher: TrainConfig, seed: int) -> TrainConfig:
    """The student's config: the teacher's env, network and base controller; no privileged input, no curriculum."""
    return dataclasses.replace(teacher, privileged_actor=False, curriculum={}, seed=seed)


def rollout_env(teacher: TrainConfig, n_envs: int, seed: int) -> Any:
    """The teacher's training env distribution (residual and privileged columns; raw, no curriculum or penalty)."""
    config = dataclasses.replace(teacher, curriculum={}, normalize=False, action_rate_penalty=0.0, n_envs=n_envs)
    raw = envs.raw_vec_env(config, config.env_id, config.env_kwargs, n_envs, seed)
    return envs.wrap(config, raw, config.env_kwargs, training=False)


def build_student(config: TrainConfig) -> Any:
    """A fresh, seeded SB3 PPO with ``MlpPolicy`` on the env's observation space (the teacher's network shape)."""
    from edgefollow.agents.train import resolved_hyperparams, resolved_policy_kwargs
    from stable_baselines3 import PPO

    spaces_env = envs.raw_vec_env(config, config.env_id, config.env_kwargs, 1, config.seed)
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", "You have specified a mini-batch size")  # never trained by PPO itself
        student = PPO("MlpPolicy", spaces_env, policy_kwargs=resolved_policy_kwargs(config), seed=config.seed,
                      device="cpu", **resolved_hyperparams(config))  # fmt: skip
    spaces_env.close()
    return student


def actor_mean(policy: Any, obs: torch.Tensor) -> torch.Tensor:
    """The actor's mean action (before clipping) of an SB3 ``ActorCriticPolicy`` on normalized observations."""
    features = policy.extract_features(obs, policy.pi_features_extractor)
    return policy.action_net(policy.mlp_extractor.forward_actor(features))


def collect(
    venv: Any, obs: np.ndarray, teacher: Teacher, student: Any, columns: int, steps: int, share: float,
    rng: np.random.Generator,
) -> tuple[np.ndarray, np.ndarray, dict[str, float], np.ndarray]:  # fmt: skip
    """``steps`` steps of every env: the student's (normalized) inputs, the teacher's labels, statistics, last obs."""
    normalize = frozen_normalization(teacher.normalizer, columns)
    forward = numpy_actor(student)
    assert forward is not None
    inputs, labels, errors, ended, succeeded = [], [], [], 0, 0
    for _ in range(steps):
        seen = normalize(obs[:, :columns])  # the student never reads the privileged columns
        label, own = teacher.act(obs), np.asarray(forward(seen), dtype=np.float32)
        inputs.append(seen)
        labels.append(label)
        errors.append((own - label) ** 2)
        action = np.where(rng.random((len(obs), 1)) < share, label, own) if share > 0 else own
        obs, _, dones, infos = venv.step(action)
        ended += int(np.sum(dones))
        succeeded += sum(bool(info.get("is_success", False)) for info, done in zip(infos, dones, strict=True) if done)
    stats = {"rollout_mse": float(np.mean(errors)), "episodes_ended": ended,
             "success_share": succeeded / ended if ended else float("nan")}  # fmt: skip
    return np.concatenate(inputs), np.concatenate(labels), stats, obs


def regress(
    student: Any, optimizer: torch.optim.Optimizer, inputs: np.ndarray, labels: np.ndarray, config: DistillConfig,
    generator: torch.Generator,
) -> float:  # fmt: skip
    """``epochs`` passes of minibatch MSE regression of the actor mean on the dataset; the last pass's mean loss."""
    x, y = torch.as_tensor(inputs), torch.as_tensor(labels)
    policy = student.policy
    policy.set_training_mode(True)
    losses: list[float] = []
    for _ in range(config.epochs):
        losses = []
        order = torch.randperm(len(x), generator=generator)
        for start in range(0, len(x), config.batch_size):
            batch = order[start : start + config.batch_size]
            loss = torch.nn.functional.mse_loss(actor_mean(policy, x[batch]), y[batch])
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
            losses.append(float(loss.detach()) * len(batch))
    policy.set_training_mode(False)
    return sum(losses) / len(x)


def actor_parameters(policy: Any) -> list[torch.nn.Parameter]:
    """The parameters of the actor's mean (policy net and action head; the flatten extractor has none)."""
    return [*policy.mlp_extractor.policy_net.parameters(), *policy.action_net.parameters()]


def student_normalizer(teacher: Teacher, config: TrainConfig, columns: int) -> Any:
    """A frozen ``VecNormalize`` on the env's observation with the teacher's statistics of those ``columns``."""
    from stable_baselines3.common.vec_env import VecNormalize

    if teacher.normalizer is None:
        return None
    source = teacher.normalizer
    spaces_env = envs.raw_vec_env(config, config.env_id, config.env_kwargs, 1, config.seed)
    normalizer = VecNormalize(spaces_env, training=False, norm_obs=True, norm_reward=False, clip_obs=source.clip_obs,
                              gamma=source.gamma, epsilon=source.epsilon)  # fmt: skip
    rms: Any = normalizer.obs_rms  # one RunningMeanStd (a Box observation)
    rms.mean, rms.var = np.array(source.obs_rms.mean[:columns]), np.array(source.obs_rms.var[:columns])
    rms.count = source.obs_rms.count
    spaces_env.close()
    return normalizer


def save_student(student: Any, normalizer: Any, out: pathlib.Path) -> None:
    """model.zip and (if any) vecnormalize.pkl, each written atomically."""
    with atomic_path(out / MODEL_FILE) as temp:
        student.save(str(temp))
    if normalizer is not None:
        with atomic_path(out / VECNORMALIZE_FILE) as temp:
            normalizer.save(str(temp))


def distill(
    teacher_dir: str | pathlib.Path, out_dir: str | pathlib.Path, config: DistillConfig, command: str | None = None
) -> dict[str, Any]:
    """Distil a student of ``teacher_dir`` into ``out_dir`` (see the module docstring); returns its summary."""
    from edgefollow.agents.train import final_summary

    teacher = load_teacher(teacher_dir)
    out, start = pathlib.Path(out_dir), time.perf_counter()
    torch.set_num_threads(teacher.config.torch_threads)
    run_config = student_config(teacher.config, config.seed)
    extra = {"teacher": str(teacher.directory), "distillation": dataclasses.asdict(config), "command": command}
    artifacts.write_config(out, run_config, **extra)
    student = build_student(run_config)
    venv = rollout_env(teacher.config, config.n_envs, config.seed)
    columns = int(venv.observation_space.shape[0]) - len(PRIVILEGED_FEATURES)
    assert student.observation_space.shape == (columns,), "the student reads the env's observation only"
    rng, generator = np.random.default_rng(config.seed), torch.Generator().manual_seed(config.seed)
    optimizer = torch.optim.Adam(actor_parameters(student.policy), lr=config.learning_rate)
    obs, inputs, labels, rows = venv.reset(), [], [], []
    steps = config.steps_per_iteration // config.n_envs
    for iteration in range(config.iterations):
        share = config.teacher_share if iteration == 0 else 0.0
        seen, label, stats, obs = collect(venv, obs, teacher, student, columns, steps, share, rng)
        inputs.append(seen)
        labels.append(label)
        fit = regress(student, optimizer, np.concatenate(inputs), np.concatenate(labels), config, generator)
        rows.append({"iteration": iteration, "teacher_share": share, "env_steps": (iteration + 1) * steps *
                     config.n_envs, "dataset_size": sum(map(len, inputs)), **stats, "fit_mse": fit})  # fmt: skip
    venv.close()
    artifacts.write_csv(out / DISTILL_FILE, rows)
    distilled = config.iterations * steps * config.n_envs
    student.num_timesteps = int(teacher.model.num_timesteps) + distilled  # the budget: teacher's + distillation's
    save_student(student, student_normalizer(teacher, run_config, columns), out)
    wall = time.perf_counter() - start
    artifacts.write_config(out, run_config, **extra, timesteps=student.num_timesteps, wall_time_s=round(wall, 1))
    return final_summary(run_config, out, int(student.num_timesteps), wall)
