"""The batched evaluation (evaluation/batch.py) gives the single envs' metrics and results, cell for cell."""

import dataclasses

import numpy as np
import pytest
from edgefollow.baselines.policies import batch_identity
from edgefollow.evaluation import config as cfg
from edgefollow.evaluation import robustness as rb
from edgefollow.evaluation.batch import EpisodeRow, run_batch, run_rows
from edgefollow.evaluation.executors import LocalExecutor, batch_units
from edgefollow.evaluation.provenance import PROVENANCE_COLUMNS
from edgefollow.evaluation.runner import EpisodeJob, Setting, run_job
from edgefollow.evaluation.sweep import run_evaluation

#: Conditions of the robustness axes (a delayed one runs on single envs) and the test split's contours.
OPTIONS = ((), (("friction", 0.14),), (("bias_force", 8.0),), (("force_noise_std", 0.3),), (("measurement_delay", 1),))


def _jobs(controllers, tasks, speeds=(0.005, 0.06), seeds=(0, 1), options=OPTIONS):
    return [
        EpisodeJob(Setting(c, t, "model", 5, o), v, seeds, keep_trace=v == speeds[0])
        for c in controllers
        for t in tasks
        for o in options
        for v in speeds
    ]


@pytest.mark.parametrize(
    "controllers, tasks",
    [
        (("standard", "fep", "fdp", "compliance"), ("curved", "random")),
        (("ppo", "sac", "ppo_residual"), ("step", "test:wave")),
    ],
)
def test_batched_jobs_equal_single_env_jobs(controllers, tasks):
    jobs = _jobs(controllers, tasks)
    assert run_batch(jobs) == [run_job(job) for job in jobs]  # every metric and trace, bit for bit


class Unbatched:
    """A policy of one observation at a time (no batched ``predict``)."""

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        assert np.ndim(observation) == 1
        return np.clip(np.array([0.05 * -observation[0]], dtype=np.float32), -1.0, 1.0), state


def unbatched(env):
    return Unbatched()


def test_a_controller_without_a_batched_predict_runs_on_single_envs():
    rows = [EpisodeRow("straight", (("backend", "model"), ("tangential_speed", 0.06)), 0)]
    assert run_rows(rows, lambda key, env: Unbatched()) is None
    spec = f"{__name__}:unbatched"
    jobs = [EpisodeJob(Setting(spec, "straight", "model", 5), v, tuple(range(8))) for v in (0.05, 0.06)]
    assert run_batch(jobs) == [run_job(job) for job in jobs]


class UserBatched:
    """A user's controller that opts in to batching: a proportional law on the force error, per row."""

    acts_on_batches = True
    stateless = True
    batch_calls = 0

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        obs = np.atleast_2d(observation)
        UserBatched.batch_calls += obs.shape[0] > 1
        actions = np.clip(-0.05 * obs[:, :1], -1.0, 1.0).astype(np.float32)
        return (actions[0] if np.ndim(observation) == 1 else actions), state


def user_batched(env):
    return UserBatched()


def test_a_user_controller_that_opts_in_runs_batched_with_the_single_env_results():
    speeds = (0.05, 0.06)
    rows = [EpisodeRow("straight", (("backend", "model"), ("tangential_speed", v)), s) for v in speeds for s in (0, 1)]
    assert batch_identity(UserBatched()) is not None and batch_identity(Unbatched()) is None
    UserBatched.batch_calls = 0
    assert run_rows(rows, lambda key, env: UserBatched()) is not None
    assert UserBatched.batch_calls > 0  # it was stepped on a batch, not one env at a time
    spec = f"{__name__}:user_batched"
    jobs = [EpisodeJob(Setting(spec, "straight", "model", 5), v, tuple(range(4))) for v in (0.05, 0.06)]
    assert run_batch(jobs) == [run_job(job) for job in jobs]


def test_a_batch_identity_that_is_not_bytes_is_named():
    class Wrong(UserBatched):
        def batch_identity(self):
            return "fdp"

    with pytest.raises(TypeError, match=r"Wrong.batch_identity\(\): expected bytes .* got str"):
        batch_identity(Wrong())


def test_equal_controllers_share_a_predict_and_others_do_not():
    from edgefollow.baselines import make_controller
    from edgefollow.envs.config import EnvConfig

    nominal, biased = EnvConfig(backend="model"), EnvConfig(backend="model", bias_force=8.0)
    assert batch_identity(make_controller("fep", nominal)) == batch_identity(make_controller("fep", biased))
    compliance = [batch_identity(make_controller("compliance", config)) for config in (nominal, biased)]
    assert compliance[0] != compliance[1]


def test_batch_units_group_a_controller_s_model_jobs_and_keep_others_apart():
    jobs = _jobs(("standard", "fep"), ("curved",))
    bullet = EpisodeJob(Setting("standard", "curved", "pybullet", 5), 0.02, (0,))
    units = batch_units([*jobs, bullet], workers=1)
    assert sorted(len(u) for u in units) == [1, len(OPTIONS) * 2, len(OPTIONS) * 2]  # delayed jobs batch too
    assert len(batch_units(jobs, workers=6)) >= 6  # split until every worker has a batch


def test_one_controller_s_tasks_and_contours_step_in_one_batch(monkeypatch):
    """The paper's tasks, test-split contours and Random in one batched model (each row its own contour)."""
    from edgefollow.evaluation import batch

    tasks = ("straight", "step", "random", "test:wave", "test:mixed")
    jobs = _jobs(("fdp",), tasks, seeds=(0, 1, 2), options=((), (("friction", 0.14),)))
    assert len(batch_units(jobs, workers=1)) == 1
    runs = []
    run = batch._run
    monkeypatch.setattr(batch, "_run", lambda rows, *args: runs.append({r.task for r in rows}) or run(rows, *args))
    assert run_batch(jobs) == [run_job(job) for job in jobs]
    assert runs == [set(tasks)]


def _rows(config, batch):
    with LocalExecutor(workers=1, progress=False, batch=batch) as executor:
        results = rb.run_suite(config, executor)
    rows = rb.suite_rows(results, config, {c: "" for c in PROVENANCE_COLUMNS})
    return rows, results


@pytest.mark.slow
def test_robustness_suite_on_a_reduced_grid_is_the_same_batched():
    config = rb.RobustnessConfig(
        controllers=("standard", "fdp", "ppo"),
        seeds=(0, 1),
        training_seeds=(0,),
        axes=("friction", "measurement_delay", "bias_force"),
        search=cfg.SearchGrid(start_m_s=0.020, coarse_step_m_s=0.040, maximum_m_s=0.140),
    )
    single, single_results = _rows(config, batch=False)
    batched, batched_results = _rows(config, batch=True)
    assert batched == single  # every cell
    assert batched_results.jobs == single_results.jobs
    assert any(r["failure_reason"] for r in single) and len({r["top_speed_mm_s"] for r in single}) > 3


@pytest.mark.slow
def test_evaluate_quick_grid_is_the_same_batched():
    config = dataclasses.replace(
        cfg.quick_config(),
        controllers=("standard", "fep"),
        tasks=("curved", "random", "test:zigzag"),
        seeds=(0, 1),
    )
    results = []
    for batch in (False, True):
        with LocalExecutor(workers=1, progress=False, batch=batch) as executor:
            results.append(run_evaluation(config, executor))
    assert results[0].jobs == results[1].jobs and results[0].speeds == results[1].speeds


def test_stiffness_study_rows_are_the_same_batched():
    from edgefollow.evaluation.stiffness_report import map_rows, study_rows

    controllers, grid = ("standard", "compliance", "ppo"), (2000.0, 13850.0, 200000.0)
    assert study_rows(controllers, grid, (0, 1), batch=True) == study_rows(controllers, grid, (0, 1), batch=False)
    maps = [map_rows(("fdp", "compliance"), grid, (0.5, 3.0), batch=batch) for batch in (True, False)]
    assert maps[0] == maps[1] and {r["stable_in_simulation"] for r in maps[0]} == {True, False}


def test_batched_mpc_jobs_match_single_env_jobs():
    """The MPC's rows (one OSQP workspace each) in a batch act as its single envs, to OSQP's tolerance.

    A batch's Kalman step sums in another order, and OSQP (ε = 1e-6) then stops at another iterate: the
    actions differ by ~1e-8, the episodes' outcomes and lengths not at all.
    """
    jobs = _jobs(("mpc",), ("step",), speeds=(0.02, 0.06), options=OPTIONS[:2])
    for batched, single in zip(run_batch(jobs), [run_job(job) for job in jobs], strict=True):
        for a, b in zip(batched.episodes, single.episodes, strict=True):
            assert (a.termination_reason, a.steps, a.completed) == (b.termination_reason, b.steps, b.completed)
            assert a.rms_force_error == pytest.approx(b.rms_force_error, rel=0, abs=1e-6)
