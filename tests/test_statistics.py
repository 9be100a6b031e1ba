"""Aggregate statistics over training seeds against hand-computed cases, and the leaderboard's use of them."""

import itertools

import numpy as np
import pytest
from edgefollow.evaluation import leaderboard
from edgefollow.evaluation import statistics as st
from edgefollow.evaluation.config import EvaluateConfig, PreviewStudy
from edgefollow.evaluation.executors import LocalExecutor
from edgefollow.evaluation.leaderboard import LEADERBOARD, LEADERBOARD_SEEDS, SWEEP, markdown_table
from edgefollow.evaluation.metrics import EpisodeMetrics
from edgefollow.evaluation.provenance import PROVENANCE_COLUMNS
from edgefollow.evaluation.runner import JobResult

STAMP = dict.fromkeys(PROVENANCE_COLUMNS, "x")


def test_iqm_is_the_mean_of_the_middle_half():
    assert st.iqm([1.0, 2.0, 3.0, 4.0, 100.0]) == pytest.approx(3.0)  # 5 runs: the middle 3
    assert st.iqm([1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 100.0]) == pytest.approx(4.5)  # 8 runs: the middle 4
    assert st.iqm([7.0]) == 7.0


def test_interval_of_three_runs_is_the_enumerated_bootstrap_range():
    """x = (1, 2, 10): the 27 equally likely resamples have means from 1 (all 1s, p = 1/27 > 2.5 %) to 10,
    so the 95 % percentile interval is exactly [1, 10]."""
    result = st.iqm_interval([1.0, 2.0, 10.0])
    assert result.value == pytest.approx(13.0 / 3.0)
    assert (result.low, result.high) == (pytest.approx(1.0), pytest.approx(10.0))
    means = sorted(np.mean(c) for c in itertools.product([1.0, 2.0, 10.0], repeat=3))
    assert means[0] == 1.0 and means[-1] == 10.0


def test_interval_of_two_runs_is_their_range():
    result = st.iqm_interval([0.0, 1.0])  # resample means 0, 0.5, 1 with p 1/4, 1/2, 1/4
    assert (result.value, result.low, result.high) == (0.5, 0.0, 1.0)


def test_constant_scores_have_a_zero_width_interval_and_the_bootstrap_is_reproducible():
    assert st.iqm_interval([60.0] * 5) == st.Interval(60.0, 60.0, 60.0)
    assert st.iqm_interval([80.0, 85, 90, 100, 131]) == st.iqm_interval([80.0, 85, 90, 100, 131])


def test_stratified_interval_resamples_each_task_on_its_own():
    """Two tasks, each constant within itself: every stratified resample pools the same values."""
    result = st.iqm_interval([1.0, 1.0, 1.0], [5.0, 5.0, 5.0])
    assert (result.low, result.high) == (pytest.approx(3.0), pytest.approx(3.0))
    unstratified = st.iqm_interval([1.0, 1.0, 1.0, 5.0, 5.0, 5.0])
    assert unstratified.high - unstratified.low > 1.0


def test_probability_of_improvement_counts_pairs_and_half_ties():
    assert st.probability_of_improvement([50.0, 60.0, 70.0], [60.0]).value == pytest.approx(0.5)
    assert st.probability_of_improvement([1.0, 2.0], [0.0, 3.0]).value == pytest.approx(0.5)
    p = st.probability_of_improvement([90.0, 100.0, 110.0, 120.0, 130.0], [46.0])
    assert (p.value, p.low, p.high) == (1.0, 1.0, 1.0)
    q = st.probability_of_improvement([40.0, 50.0, 60.0], [46.0])
    assert q.value == pytest.approx(2.0 / 3.0) and q.low == 0.0 and q.high == 1.0


@pytest.mark.parametrize("bad", [[], [1.0, float("nan")], [[1.0, 2.0]]])
def test_bad_scores_are_refused(bad):
    with pytest.raises(ValueError, match="scores"):
        st.iqm_interval(bad)


LIMITS = {"synthetic@0": 0.090, "synthetic@1": 0.100, "synthetic@2": 0.110, "fdp": 0.046}


def fake_run_job(job):
    limit = LIMITS[job.setting.controller]
    episodes = []
    for _seed in job.seeds:
        ok = job.tangential_speed <= limit + 1e-12
        rms = 10.0 * job.tangential_speed + 0.1 * int(job.setting.controller[-1] == "2")
        episodes.append(EpisodeMetrics(rms, 2 * rms, ok, 1.0, "success" if ok else "contact_loss", 0.001, 20, ()))
    return JobResult(job, tuple(episodes), "1000 env steps" if "@" in job.setting.controller else "")


def test_leaderboard_aggregates_an_agent_over_its_training_seeds(monkeypatch):
    from edgefollow.evaluation import sweep, tables

    monkeypatch.setattr(
        sweep, "seeded_agents", lambda config, specs: {"synthetic": ("synthetic@0", "synthetic@1", "synthetic@2")}
    )
    config = EvaluateConfig(
        controllers=("fdp", "synthetic"),
        path_controllers=(),
        tasks=("curved",),
        seeds=(0, 1),
        training_seeds=(0, 1, 2),
        preview_study=PreviewStudy(enabled=False),
    )
    with LocalExecutor(workers=1, progress=False, function=fake_run_job) as executor:
        results = sweep.run_evaluation(config, executor)
    rows = leaderboard.with_limits(tables.leaderboard_rows(results, STAMP), None)  # the limit: filled on output
    assert [r["controller"] for r in rows] == ["fdp", "synthetic"]
    fdp, agent = rows
    assert set(agent) == set(LEADERBOARD.columns) and set(fdp) == set(LEADERBOARD.columns)
    assert agent["top_speed_mm_s"] == "100.0"  # IQM of 90, 100, 110 (3 runs: their mean)
    assert (agent["top_speed_ci_low_mm_s"], agent["top_speed_ci_high_mm_s"]) == ("90.0", "110.0")
    assert agent["training_seeds"] == "0;1;2" and agent["at_cap"] == "0/3"
    assert (agent["reference"], agent["prob_improvement"], agent["prob_improvement_ci_low"]) == ("fdp", "1.00", "1.00")
    assert fdp["prob_improvement"] == "" and fdp["top_speed_mm_s"] == "46" and fdp["failure_reason"] == "contact_loss"
    seeds = leaderboard.with_limits(tables.seed_rows(results, STAMP), None)
    assert [(r["agent"], r["training_seed"], r["top_speed_mm_s"]) for r in seeds] == [
        ("synthetic", "0", "90"), ("synthetic", "1", "100"), ("synthetic", "2", "110"),
    ]  # fmt: skip
    assert {c for c in LEADERBOARD_SEEDS.columns} <= set(seeds[0])
    sweep_rows = [r for r in tables.sweep_rows(results, STAMP) if r["controller"] == "synthetic"]
    assert len(sweep_rows) == len(config.sweep_speeds_m_s) and set(sweep_rows[0]) == set(SWEEP.columns)
    assert sweep_rows[0]["training_seeds"] == "0;1;2"
    assert "| synthetic | curved |" in markdown_table(rows) and "100.0 [90.0, 110.0]" in markdown_table(rows)
    assert [label for label, _ in tables.traces(results)["curved"]] == ["fdp", "synthetic"]


def test_generalization_rows_put_random_beside_the_test_split():
    from edgefollow.evaluation.generalization import generalization_markdown, generalization_rows

    def lb_row(controller, task, speed, **extra):
        return {"controller": controller, "task": task, "backend": "model", "preview_steps": "5",
                "preview_model": "geometry", "top_speed_mm_s": speed, **extra}  # fmt: skip

    leaderboard = [
        lb_row("fdp", "random", "20"),
        lb_row("fdp", "test:wave", "30"),
        lb_row("fdp", "test:zigzag", "10"),
        lb_row("fdp", "curved", "46"),
        lb_row("agent", "random", "60.0", training_seeds="0;1"),
        lb_row("agent", "test:wave", "40.0", training_seeds="0;1"),
        lb_row("standard", "curved", "30"),  # no Random, no test split: no row
    ]
    seeds = [
        {**lb_row("x", "test:wave", speed), "agent": "agent", "training_seed": str(k)}
        for k, speed in enumerate(("30", "50"))
    ]
    rows = generalization_rows(leaderboard, seeds)
    assert [r["controller"] for r in rows] == ["fdp", "agent"]
    fdp, agent = rows
    assert (fdp["test_top_speed_mm_s"], fdp["hardest_contour"], fdp["gap"]) == ("20.0", "zigzag", "1.00")
    assert (agent["test_top_speed_mm_s"], agent["test_top_speed_ci_low_mm_s"], agent["gap"]) == ("40.0", "30.0", "0.67")
    assert "| fdp | model | geometry | 20 | 20.0 [10.0, 30.0] | zigzag (10) | 1.00 |" in generalization_markdown(rows)


def test_a_zoo_name_folder_is_a_controller_spec(tmp_path):
    """``--controllers agents/zoo/ppo`` (the documented form) means the agent's seed 0."""
    import gymnasium as gym
    from edgefollow.agents.catalogue import ZOO_DIR
    from edgefollow.evaluation.controllers import check_controller_spec, load_controller

    check_controller_spec(str(ZOO_DIR / "ppo"))
    check_controller_spec(str(ZOO_DIR / "ppo" / "seed3"))
    env = gym.make("EdgeFollow/Curved-v0", backend="model")
    assert load_controller(str(ZOO_DIR / "ppo"), env).model_dir == ZOO_DIR / "ppo" / "seed0"
    (tmp_path / "empty").mkdir()
    with pytest.raises(ValueError, match="a folder without"):
        check_controller_spec(str(tmp_path / "empty"))
