"""``edgefollow reproduce``: the per-seed tolerance, the interval check, the report and the argument errors."""

from __future__ import annotations

import pathlib

import pytest
import yaml
from edgefollow.evaluation import reproduce
from edgefollow.evaluation.reproduce import TaskComparison, check_name_and_seeds, report_csv, seed_agrees

from edgefollow.cli import main


@pytest.mark.parametrize(
    ("shipped", "retrained", "agrees"),
    [
        (100.0, 120.0, True),  # 20 % of 100 mm/s
        (100.0, 80.0, True),
        (100.0, 120.5, False),
        (20.0, 30.0, True),  # 10 mm/s is more than 20 % of 20 mm/s
        (20.0, 30.5, False),
        (0.0, 0.0, True),  # both fail at a low speed
        (0.0, 5.0, False),  # a low-speed failure on one side only
        (8.0, 0.0, False),
    ],
)
def test_a_seed_agrees_within_ten_mm_s_or_a_fifth_of_the_shipped_speed(
    shipped: float, retrained: float, agrees: bool
) -> None:
    assert seed_agrees(shipped, retrained) is agrees


def test_a_retrained_iqm_inside_the_shipped_interval_reproduces_and_one_above_it_does_not() -> None:
    shipped = (10.0, 20.0, 30.0, 40.0, 50.0)  # IQM 30 (the mean of the middle three)
    near = TaskComparison("curved", (0, 1, 2, 3, 4), shipped, (12.0, 25.0, 30.0, 35.0, 70.0))
    far = TaskComparison("curved", (0, 1, 2, 3, 4), shipped, (100.0,) * 5)
    assert near.shipped_iqm.value == 30.0 and near.retrained_iqm.value == 30.0
    assert near.shipped_iqm.low < 30.0 < near.shipped_iqm.high and near.inside
    assert near.agreeing == (True, True, True, True, False)  # 70 vs 50: 20 mm/s > max(10, 10)
    assert far.retrained_iqm.value == 100.0 and far.shipped_iqm.high <= 50.0 and not far.inside


def test_a_comparison_needs_one_speed_per_seed_on_each_side() -> None:
    with pytest.raises(ValueError, match=r"TaskComparison step: expected one shipped and one retrained speed per seed"):
        TaskComparison("step", (0, 1), (27.0, 28.0), (27.0,))


def test_the_csv_report_has_one_row_per_task_and_seed_with_the_task_verdict() -> None:
    rows = report_csv([TaskComparison("step", (0, 1), (27.0, 27.0), (15.0, 27.0))]).splitlines()
    assert rows[0].split(",")[:6] == ["task", "training_seed", "shipped_mm_s", "retrained_mm_s", "difference_mm_s",
                                      "seed_agrees"]  # fmt: skip
    # Two equal shipped speeds: a degenerate interval [27, 27]; the retrained IQM is the mean of 15 and 27.
    assert rows[1:] == [
        "step,0,27.0,15.0,-12.0,no,27.0,27.0,27.0,21.0,no",
        "step,1,27.0,27.0,+0.0,yes,27.0,27.0,27.0,21.0,no",
    ]


def test_an_unknown_agent_name_is_answered_with_the_closest_one() -> None:
    with pytest.raises(
        ValueError, match=r"NAME: expected an agent of the zoo .* got 'ppo_robus'\. Did you mean 'ppo_robust'\?"
    ):
        check_name_and_seeds("ppo_robus", "0-4")


def test_seeds_the_zoo_lacks_or_that_do_not_parse_are_rejected() -> None:
    assert check_name_and_seeds("ppo_robust", "0,2-3") == (0, 2, 3)
    with pytest.raises(
        ValueError, match=r"--seeds: expected seeds of the zoo's 'ppo_robust' \[0, 1, 2, 3, 4\], got \[5, 6\]"
    ):
        check_name_and_seeds("ppo_robust", "4-6")
    with pytest.raises(ValueError, match=r"seeds: expected seeds like 0-4"):
        check_name_and_seeds("ppo_robust", "one")


def test_the_command_exits_2_on_an_unknown_name(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["reproduce", "sacc", "--seeds", "0"]) == reproduce.USAGE_ERROR
    assert "Did you mean 'sac'?" in capsys.readouterr().err


@pytest.mark.slow
def test_reproduce_retrains_a_seed_from_its_zoo_config_and_reports_it(tmp_path: pathlib.Path) -> None:
    """One seed, 4,096 env steps (learn rounds them up to one rollout of 128 envs x 64 steps), one task."""
    argv = ["reproduce", "ppo_robust", "--seeds", "1", "--timesteps", "4096", "--tasks", "step", "--workers", "1"]
    code = main([*argv, "--out", str(tmp_path), "--no-progress"])
    rows = (tmp_path / reproduce.REPORT_CSV).read_text().splitlines()
    assert len(rows) == 2 and rows[1].startswith("step,1,")
    assert code == (0 if rows[1].endswith(",yes") else reproduce.NOT_REPRODUCED)
    retrained = yaml.safe_load((tmp_path / "retrained" / "seed1" / "config.yaml").read_text())
    shipped = yaml.safe_load(pathlib.Path("agents/zoo/ppo_robust/seed1/config.yaml").read_text())
    assert {key for key in shipped if shipped[key] != retrained[key]} == {"n_timesteps"}
    assert retrained["n_timesteps"] == 4096 and retrained["seed"] == 1
    assert (tmp_path / reproduce.REPORT_MD).read_text().startswith("# Reproduction of `ppo_robust`: seeds 1, 4,096")
