import pytest
from edgefollow.evaluation.stiffness import completes, predict
from edgefollow.evaluation.stiffness_report import STUDY, STUDY_COLUMNS, merge, study_rows

from edgefollow.cli import main


def test_gain_margin_scales_inversely_with_stiffness():
    nominal = predict("standard", 13850.0).exact
    assert nominal == pytest.approx(3.145, abs=1e-3)  # the standard loop's gain margin (Tustin), design report
    assert predict("standard", 27700.0).exact == pytest.approx(nominal / 2, rel=1e-6)


def test_compliance_prediction_brackets_the_sufficient_bound():
    pred = predict("compliance", 13850.0)
    assert pred.sufficient == pytest.approx(1 / 0.8)  # h = 0.8 x bound (27) at the design stiffness
    assert pred.sufficient < pred.exact  # (27) is sufficient, the root locus exact


@pytest.mark.parametrize(("stiffness", "stable"), [(13850.0, True), (60000.0, False)])
def test_simulation_agrees_with_the_gain_margin(stiffness, stable):
    """The standard loop is unstable beyond 3.145 x 13,850 = 43,560 N/m, in theory and in simulation."""
    assert (predict("standard", stiffness).exact > 1.0) is stable
    assert completes("standard", stiffness, 0.020, (0,))[0] is stable


def test_learned_controllers_have_no_linear_prediction():
    assert predict("ppo", 13850.0).exact is None


def test_rows_and_csv(tmp_path):
    rows = study_rows(("standard",), (13850.0,), (0,))
    merge(tmp_path, STUDY, rows)  # the study's writer (leaderboard.upsert with the project's float format)
    text = (tmp_path / STUDY.name).read_text()
    assert text.splitlines()[0] == ",".join(STUDY_COLUMNS)
    assert rows[0]["stable_in_simulation"] is True and "top_speed_straight_mm_s" not in rows[0]  # speeds: robustness


def test_quick_cli(tmp_path, capsys):
    assert main(["stiffness-study", "--quick", "--controllers", "standard", "--out", str(tmp_path)]) == 0
    assert (tmp_path / "stiffness_study.csv").read_text().count("\n") == 4
    assert (tmp_path / "figures" / "stiffness_bounds_fig5.png").stat().st_size > 1000
