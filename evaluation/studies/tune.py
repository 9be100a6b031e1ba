"""Hyperparameter search for a training config with Optuna (as the RL Zoo's ``-optimize``).

``tune(config, space, trials, timesteps, out_dir, seed)`` runs an Optuna study (TPE sampler seeded by
``seed``) stored in ``OUT/study.db`` (SQLite: the same command resumes an interrupted study). Each trial
draws the space's parameters, trains the config with them for ``timesteps`` env steps
(:func:`edgefollow.agents.train.train`, batched model backend, one torch thread; the agent is kept in
``OUT/trials/<number>/``) and scores the agent with :func:`objective_value`. After every trial the trial
table is written to ``OUT/trials.csv`` and the best parameters, as config overrides, to ``OUT/best.yaml``.

The objective (maximized, in [0, 1]) is the fraction of episodes the agent completes, on the model
backend, over every (condition, task, tangential speed, evaluation seed) of the space file's
``objective`` grid: the nominal env and each of ``objective_conditions`` (env overrides such as
``{stiffness: 60000.0, preview_stiffness: 13850.0}``), the tasks Straight, Step, Curved and Random,
the speeds 2, 5, 20, 50, 100 and 200 mm/s and the seeds 0-2 by default. The low speeds are the
benchmark's 2 and 5 mm/s checks; the higher ones stand in for the tolerable-speed search
(docs/design.md §3), which a speed grid samples at fixed points so that every trial costs the same.
Every condition has as many episodes as the nominal one, so the value is also the mean of the
per-condition fractions (kept per trial as ``fraction_<k>``). Episodes run batched
(:func:`edgefollow.evaluation.batch.run_rows`: the model backend's, sensor delays included); others
(:func:`~edgefollow.evaluation.batch.batchable`: another backend) run on single envs.
"""

from __future__ import annotations

import csv
import io
import json
import pathlib
import time
from dataclasses import dataclass
from typing import Any

import yaml
from edgefollow.agents.config import TrainConfig
from edgefollow.evaluation.studies.tune_space import Space, merged

from edgefollow.atomic import write_text

STUDY_FILE = "study.db"
TRIALS_FILE = "trials.csv"
BEST_FILE = "best.yaml"
TRIALS_DIR = "trials"
#: What must match for a study in ``OUT`` to be continued (the study's user attributes).
STUDY_IDENTITY = ("config", "space", "timesteps", "seed")


class UsageError(ValueError):
    """Bad input to ``edgefollow tune`` (reported as a usage error, exit code 2)."""


@dataclass(frozen=True)
class TrialScore:
    """A trained trial's objective and its parts.

    Attributes:
        value: Fraction of all episodes completed, in [0, 1].
        fractions: Fraction completed per condition (nominal first).
        episodes: Episodes run.
        train_s: Wall time of training (s).
        objective_s: Wall time of the objective's episodes (s).
    """

    value: float
    fractions: tuple[float, ...]
    episodes: int
    train_s: float
    objective_s: float


# ------------------------------------------------------------------ one trial
def trial_config(config: TrainConfig, overrides: dict[str, Any], timesteps: int) -> TrainConfig:
    """``config`` with ``overrides`` (nested config keys), ``timesteps`` env steps, on the batched model backend.

    No periodic evaluation or checkpoint (a trial is scored by the objective), one torch thread.
    """
    data = merged(
        config,
        overrides,
        n_timesteps=timesteps,
        eval_freq=0,
        checkpoint_freq=0,
        n_eval_episodes=1,
        torch_threads=1,
        progress_bar=False,
        tensorboard=False,
        verbose=0,
        vec_env="batched",
    )
    data["env_kwargs"] = {**data["env_kwargs"], "backend": "model"}
    return TrainConfig.from_dict(data, where="trial config")


def evaluation_env_kwargs(config: TrainConfig) -> dict[str, Any]:
    """The agent's env for scoring: its observation layout, no training-only argument and no per-episode draw.

    A ``*_range`` argument draws a parameter per episode in training; scoring runs the nominal parameter
    (or the condition's), as the benchmark does.
    """
    from edgefollow.agents.envs import TRAINING_ONLY_KWARGS

    kwargs = {k: v for k, v in config.env_kwargs.items() if k not in TRAINING_ONLY_KWARGS and not k.endswith("_range")}
    return {**kwargs, "backend": "model"}


def objective_value(run_dir: pathlib.Path, config: TrainConfig, space: Space) -> tuple[float, tuple[float, ...], int]:
    """(fraction completed, fraction per condition, episodes) of the agent in ``run_dir``; see the module docstring."""
    from edgefollow.evaluation.batch import EpisodeRow, _shared_models

    grid = space.objective
    base = evaluation_env_kwargs(config)
    rows, condition_of = [], []
    conditions: tuple[dict[str, Any], ...] = ({}, *grid.conditions)
    for c, condition in enumerate(conditions):
        for task in grid.tasks:
            for speed in grid.speeds_m_s:
                kwargs = {**base, **condition, "tangential_speed": speed}
                rows += [EpisodeRow(task, tuple(kwargs.items()), seed) for seed in grid.seeds]
                condition_of += [c] * len(grid.seeds)
    # The agent's network is loaded once for every env setting: SB3's load rebuilds and re-initializes the
    # network, a large part of the objective's time (docs/performance.md#design-measurements-behind-the-code).
    with _shared_models():
        completed = _completed(run_dir, rows)
    fractions = []
    for c in range(1 + len(grid.conditions)):
        members = [completed[r] for r in range(len(rows)) if condition_of[r] == c]
        fractions.append(sum(members) / len(members))
    return sum(completed) / len(rows), tuple(fractions), len(rows)


def _completed(run_dir: pathlib.Path, rows: list[Any]) -> list[bool]:
    """Whether each row's episode completes: batched where :func:`batchable`, else on single envs."""
    from edgefollow.evaluation.batch import batchable, run_rows

    batched = [r for r, row in enumerate(rows) if batchable(row.task, dict(row.env_kwargs))]
    completed = [False] * len(rows)
    metrics = run_rows([rows[r] for r in batched], lambda _key, env: _agent(run_dir, env)) if batched else []
    if metrics is None:  # the agent has no batched predict: every episode on a single env
        batched, metrics = [], []
    for r, episode in zip(batched, metrics, strict=True):
        completed[r] = episode.completed
    single = sorted(set(range(len(rows))) - set(batched))
    for r, ok in zip(single, _run_single(run_dir, [rows[r] for r in single]), strict=True):
        completed[r] = ok
    return completed


def _agent(run_dir: pathlib.Path, env: Any) -> Any:
    from edgefollow.agents.catalogue import load_agent

    return load_agent(run_dir, env)


def _run_single(run_dir: pathlib.Path, rows: list[Any]) -> list[bool]:
    """Whether each row's episode completes, on single envs (one env and controller per env setting)."""
    import gymnasium as gym
    from edgefollow.evaluation.runner import env_of_task, run_episode

    out: dict[int, bool] = {}
    groups: dict[tuple, list[int]] = {}
    for r, row in enumerate(rows):
        groups.setdefault((row.task, row.env_kwargs), []).append(r)
    for (task, kwargs), members in groups.items():
        env_id, extra = env_of_task(task)
        env = gym.make(env_id, **extra, **dict(kwargs), disable_env_checker=True)
        try:
            policy = _agent(run_dir, env)
            out.update({r: run_episode(env, policy, rows[r].seed).completed for r in members})
        finally:
            env.close()
    return [out[r] for r in range(len(rows))]


def run_trial(config: TrainConfig, space: Space, overrides: dict[str, Any], timesteps: int,
              run_dir: pathlib.Path) -> TrialScore:  # fmt: skip
    """Train ``config`` with ``overrides`` into ``run_dir`` and score it."""
    from edgefollow.agents.train import train

    trained = trial_config(config, overrides, timesteps)
    start = time.perf_counter()
    result = train(trained, run_dir, command=f"edgefollow tune (trial overrides {json.dumps(overrides)})")
    train_s = time.perf_counter() - start
    if result.interrupted:
        raise KeyboardInterrupt
    start = time.perf_counter()
    value, fractions, episodes = objective_value(run_dir, trained, space)
    return TrialScore(value, fractions, episodes, train_s, time.perf_counter() - start)


# ------------------------------------------------------------------ the study
def tune(config: TrainConfig, space: Space, trials: int, timesteps: int, out_dir: pathlib.Path, seed: int = 0,
         config_name: str = "") -> Any:  # fmt: skip
    """Run (or continue) the study in ``out_dir`` until it has ``trials`` finished trials; returns it.

    Raises:
        UsageError: ``timesteps`` below one collection of the config, ``out_dir`` holds a study of
            another config, space, budget or seed, or Optuna is not installed.
    """
    import importlib.util

    from edgefollow.agents.train import collection_steps

    block = collection_steps(config)
    if timesteps < block:
        raise UsageError(f"--timesteps: expected at least n_envs x n_steps = {block} (one rollout of the config), "
                         f"got {timesteps}")  # fmt: skip
    if importlib.util.find_spec("optuna") is None:  # after the input's checks, which need no Optuna
        raise UsageError('needs Optuna, which is not installed; install it with pip install -e ".[optuna]"')
    import optuna

    out_dir.mkdir(parents=True, exist_ok=True)
    identity = {"config": config.to_yaml(), "space": space.to_yaml(), "timesteps": timesteps, "seed": seed}
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    study = optuna.create_study(
        study_name="edgefollow-tune",
        storage=f"sqlite:///{out_dir / STUDY_FILE}",
        sampler=optuna.samplers.TPESampler(seed=seed),
        direction="maximize",
        load_if_exists=True,
    )
    _check_identity(study, identity, out_dir, config_name)
    _fail_stale(study)
    done = sum(t.state in (optuna.trial.TrialState.COMPLETE, optuna.trial.TrialState.PRUNED) for t in study.trials)

    def objective(trial: optuna.Trial) -> float:
        overrides = space.config_overrides(space.suggest(trial))
        score = run_trial(config, space, overrides, timesteps, out_dir / TRIALS_DIR / str(trial.number))
        trial.set_user_attr("train_s", round(score.train_s, 2))
        trial.set_user_attr("objective_s", round(score.objective_s, 2))
        trial.set_user_attr("episodes", score.episodes)
        for c, fraction in enumerate(score.fractions):
            trial.set_user_attr(f"fraction_{c}", fraction)
        print(f"trial {trial.number}: {score.value:.4f} (per condition {[round(f, 3) for f in score.fractions]}); "
              f"training {score.train_s:.1f} s, objective {score.objective_s:.1f} s", flush=True)  # fmt: skip
        return score.value

    def write(study: optuna.Study, _trial: Any) -> None:
        write_outputs(study, space, out_dir)

    if trials > done:
        study.optimize(objective, n_trials=trials - done, callbacks=[write])
    write_outputs(study, space, out_dir)
    return study


def _check_identity(study: Any, identity: dict[str, Any], out_dir: pathlib.Path, config_name: str) -> None:
    """Record what the study is of; refuse to continue a study of something else."""
    stored = study.user_attrs
    if not stored:
        for key, value in identity.items():
            study.set_user_attr(key, value)
        study.set_user_attr("config_name", config_name)
        return
    for key in STUDY_IDENTITY:
        if stored.get(key) != identity[key]:
            option = {"config": "--config", "space": "--space", "timesteps": "--timesteps", "seed": "--seed"}[key]
            found = stored.get("config_name", "?") if key == "config" else stored.get(key)
            raise UsageError(
                f"--out {out_dir}: holds a study with another {key} ({option}; the study's: "
                f"{found if key != 'space' else 'a different space'}); continue it with its own options or pass "
                "a new --out"
            )


def _fail_stale(study: Any) -> None:
    """Mark trials left RUNNING by an interrupted process as FAIL (one process owns a study at a time)."""
    from optuna.trial import TrialState

    for trial in study.get_trials(deepcopy=False, states=(TrialState.RUNNING,)):
        study._storage.set_trial_state_values(trial._trial_id, state=TrialState.FAIL)


# ------------------------------------------------------------------ outputs
def trials_table(study: Any) -> str:
    """The trial table as CSV: number, value, state, one column per parameter, wall times (s)."""
    names = sorted({name for trial in study.trials for name in trial.params})
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(["number", "value", "state", *names, "train_s", "objective_s", "wall_time_s"])
    for trial in study.trials:
        done = trial.datetime_complete is not None
        wall = round((trial.datetime_complete - trial.datetime_start).total_seconds(), 2) if done else ""
        attrs = trial.user_attrs
        writer.writerow([trial.number, "" if trial.value is None else trial.value, trial.state.name,
                         *(trial.params.get(name, "") for name in names), attrs.get("train_s", ""),
                         attrs.get("objective_s", ""), wall])  # fmt: skip
    return buffer.getvalue()


def best_yaml(study: Any, space: Space) -> str | None:
    """The best trial's parameters as a YAML snippet of config overrides (None before a trial completes)."""
    try:
        best = study.best_trial
    except ValueError:
        return None
    header = (f"# edgefollow tune: best of {len(study.trials)} trials: trial {best.number}, objective "
              f"{best.value:.4f}; merge into the config (agent in trials/{best.number}/)\n")  # fmt: skip
    return header + yaml.safe_dump(space.config_overrides(best.params), sort_keys=False)


def write_outputs(study: Any, space: Space, out_dir: pathlib.Path) -> None:
    """Write trials.csv and (once a trial completed) best.yaml, atomically."""
    write_text(out_dir / TRIALS_FILE, trials_table(study))
    best = best_yaml(study, space)
    if best is not None:
        write_text(out_dir / BEST_FILE, best)
