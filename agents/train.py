"""Train an SB3 agent (PPO or SAC) from a :class:`TrainConfig`; read it top to bottom.

``train(config, out_dir, resume=None)``: build the vector envs, build (or resume) the algorithm,
learn with checkpoint and evaluation callbacks and a progress bar, save the agent with its
normalization statistics, resolved config and provenance, then evaluate it on the held-out task
(summary.json). Ctrl-C saves a checkpoint (``checkpoints/interrupted_<N>_steps.zip``) and returns;
``resume`` may name that checkpoint or the run directory (its newest checkpoint).

The progress bar is a tqdm bar driven by :class:`TqdmProgressBar` (SB3's own needs ``rich``, which is
not a dependency). SB3's logger writes to stdout (``verbose >= 1``) and to ``OUT/tb`` (TensorBoard)
only: without a TensorBoard folder SB3 would make an empty ``SB3-<date>`` folder in the system temp
folder on every ``learn``.
"""

from __future__ import annotations

import importlib.util
import inspect
import logging
import pathlib
import sys
import time
from dataclasses import dataclass
from typing import Any

import torch
from edgefollow.agents import artifacts, envs
from edgefollow.agents.config import LINEAR_SCHEDULE_PREFIX, SCHEDULABLE, TrainConfig
from edgefollow.agents.policies import MODEL_FILE, SUMMARY_FILE, VECNORMALIZE_FILE
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback, CallbackList, CheckpointCallback, EvalCallback
from stable_baselines3.common.logger import HumanOutputFormat, KVWriter, Logger
from stable_baselines3.common.utils import LinearSchedule
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper, VecNormalize
from tqdm import tqdm

LOG = logging.getLogger(__name__)
#: ``policy_kwargs.activation_fn`` names -> torch modules.
#: Every widening of a curriculum run, and its ranges at the end (agents/curriculum.py).
CURRICULUM_FILE = "curriculum.csv"
ACTIVATIONS = {"tanh": torch.nn.Tanh, "relu": torch.nn.ReLU, "elu": torch.nn.ELU, "leaky_relu": torch.nn.LeakyReLU}


@dataclass(frozen=True)
class TrainResult:
    """What a training run produced.

    Attributes:
        out_dir: The run directory.
        timesteps: Env steps trained in total (including resumed ones).
        wall_time_s: Wall time of this run (s).
        interrupted: True if stopped by Ctrl-C (a checkpoint was saved).
        summary: The final evaluation (empty when interrupted).
    """

    out_dir: pathlib.Path
    timesteps: int
    wall_time_s: float
    interrupted: bool
    summary: dict[str, Any]


def algorithm_class(config: TrainConfig) -> type[BaseAlgorithm]:
    """``stable_baselines3.PPO`` / ``SAC``."""
    import stable_baselines3

    cls: type[BaseAlgorithm] = getattr(stable_baselines3, config.algo_class_name)
    return cls


def resolved_hyperparams(config: TrainConfig) -> dict[str, Any]:
    """``hyperparams`` with ``lin_<x>`` strings turned into linear schedules (x -> 0)."""
    params = dict(config.hyperparams)
    for key in SCHEDULABLE:
        value = params.get(key)
        if isinstance(value, str) and value.startswith(LINEAR_SCHEDULE_PREFIX):
            params[key] = LinearSchedule(float(value[len(LINEAR_SCHEDULE_PREFIX) :]), 0.0, 1.0)
    return params


def resolved_policy_kwargs(config: TrainConfig) -> dict[str, Any]:
    """``policy_kwargs`` with the activation name turned into the torch class."""
    kwargs = dict(config.policy_kwargs)
    if "activation_fn" in kwargs:  # a name of ACTIVATION_NAMES (checked by TrainConfig)
        kwargs["activation_fn"] = ACTIVATIONS[kwargs["activation_fn"]]
    return kwargs


def tensorboard_dir(config: TrainConfig, out_dir: pathlib.Path) -> str | None:
    """``OUT/tb`` if asked for (``tensorboard: true``) and tensorboard is installed, else None.

    Asked for but not installed: one warning (a run calls this once, to build or to resume its model).
    """
    if not config.tensorboard:
        return None
    if importlib.util.find_spec("tensorboard") is None:
        LOG.warning("tensorboard is not installed: skipping TensorBoard logs (pip install tensorboard)")
        return None
    return str(out_dir / "tb")


def use_run_logger(model: BaseAlgorithm, config: TrainConfig) -> BaseAlgorithm:
    """Without TensorBoard, give ``model`` a logger that writes only to stdout (``verbose >= 1``) or nowhere.

    SB3's default logger (set up in ``learn``) makes a ``SB3-<date>`` folder in the system temp folder
    whenever it has no TensorBoard folder to write to; with one, SB3's own logger is kept.
    """
    if model.tensorboard_log is None:
        formats: list[KVWriter] = [HumanOutputFormat(sys.stdout)] if config.verbose >= 1 else []
        model.set_logger(Logger(folder=None, output_formats=formats))
    return model


def build_model(config: TrainConfig, venv: VecEnv, out_dir: pathlib.Path) -> BaseAlgorithm:
    """A fresh algorithm on ``venv`` (CPU, seeded); a privileged critic's policy reads the env's columns only."""
    policy: Any = config.policy
    policy_kwargs = resolved_policy_kwargs(config)
    if config.privileged_critic:
        from edgefollow.agents.privileged import PRIVILEGED_FEATURES, AsymmetricActorCriticPolicy

        policy = AsymmetricActorCriticPolicy
        shape = venv.observation_space.shape or (0,)
        policy_kwargs["actor_inputs"] = int(shape[0]) - len(PRIVILEGED_FEATURES)
    model = algorithm_class(config)(
        policy,
        venv,
        policy_kwargs=policy_kwargs,
        seed=config.seed,
        device="cpu",
        verbose=config.verbose,
        tensorboard_log=tensorboard_dir(config, out_dir),
        **resolved_hyperparams(config),
    )
    return use_run_logger(model, config)


def resume_model(
    config: TrainConfig, path: str | pathlib.Path | artifacts.CheckpointFiles, out_dir: pathlib.Path
) -> BaseAlgorithm:
    """Load a checkpoint: timesteps, policy, optimizer, normalization statistics, replay buffer.

    Args:
        config: The training config (the env and the algorithm).
        path: A checkpoint ``.zip``, a run directory (its newest checkpoint, see
            :func:`~edgefollow.agents.artifacts.checkpoint_files`) or the resolved files.
        out_dir: The run directory of the continued run (TensorBoard logs).

    Returns:
        The algorithm, ready to ``learn`` on the rebuilt training env.
    """
    if config.curriculum:
        raise ValueError(
            "resume: a run with a curriculum cannot resume (its ranges and counts are not in the checkpoint); "
            "retrain it from the start"
        )
    files = path if isinstance(path, artifacts.CheckpointFiles) else artifacts.checkpoint_files(path)
    raw = envs.raw_vec_env(config, config.env_id, config.env_kwargs, config.n_envs, config.seed)
    venv = envs.wrap(config, raw, config.env_kwargs, training=True)
    if config.normalize:
        if not files.vecnormalize.is_file():
            raise FileNotFoundError(f"resume: normalize is on but {files.vecnormalize} is missing")
        venv = VecNormalize.load(str(files.vecnormalize), venv.venv)
        venv.training = True
    model = algorithm_class(config).load(
        str(files.model), env=venv, device="cpu", tensorboard_log=tensorboard_dir(config, out_dir)
    )
    if files.replay_buffer.is_file() and hasattr(model, "load_replay_buffer"):
        model.load_replay_buffer(str(files.replay_buffer))
    return use_run_logger(model, config)


def collection_steps(config: TrainConfig) -> int:
    """Env steps (summed over envs) ``learn`` collects between two checks of its budget.

    PPO collects whole rollouts of ``n_steps`` per env, SAC ``train_freq`` steps per env (a number in
    a config); ``learn`` stops at the first multiple past its budget.
    """
    key = "n_steps" if config.algo == "ppo" else "train_freq"
    default = inspect.signature(algorithm_class(config).__init__).parameters[key].default
    return config.n_envs * int(config.hyperparams.get(key, default))


def steps_to_train(config: TrainConfig, remaining: int) -> int:
    """The env steps ``learn(remaining)`` trains: ``remaining`` rounded up to :func:`collection_steps`."""
    block = collection_steps(config)
    return -(-remaining // block) * block


def note_rounding(config: TrainConfig, remaining: int) -> None:
    """Say once, before training, that the budget is rounded up to whole rollouts (if it is)."""
    trained = steps_to_train(config, remaining)
    if trained != remaining:
        unit = "rollouts of n_steps" if config.algo == "ppo" else "collections of train_freq"
        LOG.info(
            "n_timesteps: training %d env steps, not %d: %s x n_envs = %d steps are collected at a time; "
            "set n_timesteps to a multiple of %d for an exact budget",
            trained, remaining, unit, collection_steps(config), collection_steps(config),
        )  # fmt: skip


class TqdmProgressBar(BaseCallback):
    """A tqdm progress bar over the env steps still to train (on stderr).

    The same bar as SB3's ``ProgressBarCallback``, without its ``rich`` dependency. Its total is the
    budget rounded up to whole rollouts (:func:`steps_to_train`), so it does not jump at the end.
    """

    def __init__(self, config: TrainConfig | None = None) -> None:
        super().__init__()
        self.bar: tqdm | None = None
        self.config = config

    def _on_training_start(self) -> None:
        # ``learn`` adds the steps already trained to ``total_timesteps`` when it resumes.
        remaining = int(self.locals["total_timesteps"]) - int(self.model.num_timesteps)
        total = steps_to_train(self.config, remaining) if self.config is not None else remaining
        self.bar = tqdm(total=total, unit="step", unit_scale=True, desc=type(self.model).__name__)

    def _on_step(self) -> bool:
        if self.bar is not None:
            self.bar.update(self.training_env.num_envs)
        return True

    def _on_training_end(self) -> None:
        if self.bar is not None and self.bar.n > (self.bar.total or 0):
            self.bar.total = self.bar.n  # learn ends on a whole rollout: past the budget, shown as 100 %
            self.bar.refresh()
        self.close()

    def close(self) -> None:
        """Close the bar (also after Ctrl-C, when ``learn`` ends without ``_on_training_end``)."""
        if self.bar is not None:
            self.bar.close()
            self.bar = None


def callbacks(config: TrainConfig, out_dir: pathlib.Path) -> CallbackList:
    """Progress bar (if ``progress_bar``), checkpoints (with VecNormalize, replay buffer), held-out evaluation."""
    items: list[Any] = [TqdmProgressBar(config)] if config.progress_bar else []
    if config.checkpoint_freq:
        items.append(
            CheckpointCallback(
                save_freq=max(config.checkpoint_freq // config.n_envs, 1),
                save_path=str(out_dir / artifacts.CHECKPOINT_DIR),
                name_prefix=artifacts.CHECKPOINT_PREFIX,
                save_replay_buffer=config.algo == "sac",
                save_vecnormalize=config.normalize,
            )
        )
    if config.eval_freq:
        items.append(
            EvalCallback(
                envs.eval_env(config),
                n_eval_episodes=config.n_eval_episodes,
                eval_freq=max(config.eval_freq // config.n_envs, 1),
                log_path=str(out_dir / "eval"),
                deterministic=True,
                verbose=config.verbose,
            )
        )
    return CallbackList(items)


def write_curriculum(venv: VecEnv | None, out_dir: pathlib.Path) -> None:
    """``curriculum.csv``: every widening of a curriculum run (with the ranges at the end), if the run had one."""
    from edgefollow.agents.curriculum import CurriculumVecEnv

    while isinstance(venv, VecEnvWrapper) and not isinstance(venv, CurriculumVecEnv):
        venv = venv.venv
    if not isinstance(venv, CurriculumVecEnv) or not venv.active:
        return
    rows = list(venv.events)
    for (axis, side), _ in venv.boundaries.ends.items():
        value = venv.boundaries.value((axis, side))
        rows.append({"env_steps": venv.env_steps, "axis": axis, "side": side, "before": value, "after": value,
                     "success_share": "", "window": "final"})  # fmt: skip
    artifacts.write_csv(out_dir / CURRICULUM_FILE, rows)


def save_agent(model: BaseAlgorithm, out_dir: pathlib.Path) -> None:
    """model.zip and vecnormalize.pkl (what :class:`LearnedController` loads)."""
    artifacts.save_model(model, out_dir / MODEL_FILE, out_dir / VECNORMALIZE_FILE)


def final_summary(config: TrainConfig, out_dir: pathlib.Path, timesteps: int, wall_time_s: float) -> dict[str, Any]:
    """Evaluate the saved agent on the held-out task (model backend) and write summary.json."""
    from edgefollow.agents.policies import LearnedController
    from edgefollow.agents.rollouts import evaluate

    kwargs = dict(envs.single_env_kwargs(envs.eval_env_kwargs(config)), backend="model")
    if config.privileged_actor:  # a teacher is no benchmark agent: it is told the held-out task's physics
        from edgefollow.agents.policies import config_of_env_kwargs
        from edgefollow.agents.teacher import TeacherController, fixed_physics

        kwargs = fixed_physics(kwargs)
        controller: Any = TeacherController(out_dir, config_of_env_kwargs(kwargs))
    else:
        controller = LearnedController(out_dir)
    result = evaluate(controller, config.eval_env_id, kwargs, config.n_eval_episodes, config.seed)
    summary = {"timesteps": timesteps, "wall_time_s": round(wall_time_s, 1), "seed": config.seed}
    summary["final_evaluation"] = result.to_dict()
    artifacts.write_json(out_dir / SUMMARY_FILE, summary)
    return summary


def train(
    config: TrainConfig,
    out_dir: str | pathlib.Path,
    resume: str | pathlib.Path | None = None,
    command: str | None = None,
) -> TrainResult:
    """Train, save and evaluate; see the module docstring.

    ``command`` (the command line that retrains this run, e.g. ``edgefollow train --config C seed=3``) is
    recorded in meta.json. Training is reproducible: the same config (and seed) gives the same parameters
    and normalization statistics on CPU, in any process (``torch_threads`` threads).
    """
    out = pathlib.Path(out_dir)
    torch.set_num_threads(config.torch_threads)
    # Resolved before config.yaml/meta.json are rewritten: ``resume`` may be ``out`` itself.
    checkpoint = artifacts.checkpoint_files(resume) if resume is not None else None
    resumed_from = str(checkpoint.model) if checkpoint is not None else None
    artifacts.write_config(out, config, resumed_from=resumed_from, command=command)
    if checkpoint is not None:
        LOG.info("resuming from %s", checkpoint.model)
        model = resume_model(config, checkpoint, out)
    else:
        model = build_model(config, envs.train_env(config), out)
    remaining = max(config.n_timesteps - model.num_timesteps, 0)
    note_rounding(config, remaining)
    start, interrupted = time.perf_counter(), False
    run_callbacks = callbacks(config, out)
    try:
        model.learn(
            remaining,
            callback=run_callbacks,
            progress_bar=False,  # the bar is TqdmProgressBar, in run_callbacks
            reset_num_timesteps=checkpoint is None,
            tb_log_name=config.algo,
        )
    except KeyboardInterrupt:
        interrupted = True
        files = artifacts.save_checkpoint(model, out / artifacts.CHECKPOINT_DIR, artifacts.INTERRUPT_PREFIX)
        LOG.warning("interrupted: checkpoint saved to %s (resume with --resume %s)", files.model, out)
    finally:
        for item in getattr(run_callbacks, "callbacks", [run_callbacks]):
            if isinstance(item, TqdmProgressBar):
                item.close()
            if isinstance(item, EvalCallback):
                envs.close_env(item.eval_env)
    wall = time.perf_counter() - start
    timesteps = int(model.num_timesteps)
    artifacts.write_config(out, config, resumed_from=resumed_from, command=command, timesteps=timesteps,
                           wall_time_s=round(wall, 1), interrupted=interrupted)  # fmt: skip
    write_curriculum(model.get_env(), out)
    envs.close_env(model.get_env())
    if interrupted:
        return TrainResult(out, timesteps, wall, True, {})
    save_agent(model, out)
    return TrainResult(out, timesteps, wall, False, final_summary(config, out, timesteps, wall))
