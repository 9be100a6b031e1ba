"""The robustness suite's defaults, its optional zoo agents, and what its table says against the standard."""

import dataclasses
import warnings

import pytest
from edgefollow.agents import catalogue
from edgefollow.agents.policies import CONFIG_FILE, MODEL_FILE
from edgefollow.evaluation import robustness as rb
from edgefollow.evaluation import robustness_report
from edgefollow.evaluation import robustness_summary as summary
from edgefollow.evaluation.config import SearchGrid
from edgefollow.evaluation.executors import LocalExecutor
from edgefollow.evaluation.leaderboard import fmt
from edgefollow.evaluation.provenance import PROVENANCE_COLUMNS

import edgefollow  # noqa: F401

STAMP = dict.fromkeys(PROVENANCE_COLUMNS, "x")
UNITS = {a.name: a.unit for a in rb.AXES}


# ---------------------------------------------------------------- the defaults
def test_the_suite_runs_curved_and_step_by_default_and_the_full_protocol_does_too():
    config = rb.RobustnessConfig(controllers=("standard",))
    assert set(config.tasks) == {"curved", "step"}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # ppo_robust may not be in the zoo yet
        assert robustness_report.default_config().tasks == config.tasks  # --protocol full runs default_config()
    assert robustness_report.default_config(quick=True).tasks == ("curved",)


def test_the_delay_axis_goes_to_three_periods_and_stiffness_to_200000():
    values = {a.name: a.values for a in rb.AXES}
    assert values["measurement_delay"] == (1, 2, 3)
    assert max(values["stiffness"]) == 200000.0
    labels = rb.conditions(rb.RobustnessConfig(controllers=("standard",), axes=("measurement_delay",)))
    assert [(axis, value) for axis, value, _ in labels] == [
        ("nominal", ""), ("measurement_delay", 1), ("measurement_delay", 2), ("measurement_delay", 3),
    ]  # fmt: skip


# ---------------------------------------------------------------- optional zoo agents
def _fake_zoo(root, names):
    for name in names:
        seed = root / name / "seed0"
        seed.mkdir(parents=True)
        (seed / MODEL_FILE).write_bytes(b"")
        (seed / CONFIG_FILE).write_text("")
    return root


def test_ppo_robust_is_a_learned_agent_of_the_suite():
    assert "ppo_robust" in rb.LEARNED and "ppo_robust" in rb.CONTROLLERS


def test_default_controllers_drop_absent_zoo_agents_with_a_warning_naming_them(tmp_path, monkeypatch):
    monkeypatch.setattr(catalogue, "ZOO_DIR", _fake_zoo(tmp_path, ("ppo", "sac")))
    with pytest.warns(UserWarning, match="has no ppo_robust, ppo_adaptive, ppo_residual, ppo_stiffness") as caught:
        controllers = rb.RobustnessConfig().controllers
    assert len(caught) == 1 and "\n" not in str(caught[0].message)
    classical = tuple(c for c in rb.CLASSICAL_CONTROLLERS if c not in rb.SLOW_CONTROLLERS)
    assert controllers == (*classical, "ppo", "sac") and "mpc" not in controllers


def test_default_controllers_keep_every_zoo_agent_present_without_a_warning(tmp_path, monkeypatch):
    monkeypatch.setattr(catalogue, "ZOO_DIR", _fake_zoo(tmp_path, rb.LEARNED))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert rb.default_controllers() == rb.CONTROLLERS


def test_named_controllers_make_no_default_list_and_no_warning(tmp_path, monkeypatch):
    from edgefollow.cli import main

    monkeypatch.setattr(catalogue, "ZOO_DIR", _fake_zoo(tmp_path / "zoo", ("ppo",)))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert robustness_report.default_config(controllers=("standard",)).controllers == ("standard",)
        assert main(["robustness", "--controllers", "standard", "--axes", "bogus", "--out", str(tmp_path)]) == 2
    with pytest.warns(UserWarning, match="ppo_robust"):
        assert main(["robustness", "--axes", "bogus", "--out", str(tmp_path)]) == 2


def test_the_default_suite_validates_with_the_committed_zoo():
    """With or without a ``ppo_robust`` folder: absent agents are left out, present ones run."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        config = rb.RobustnessConfig()
    config.validate()
    assert [c for c in config.controllers if c in rb.LEARNED] == [c for c in rb.LEARNED if c in catalogue.zoo_agents()]
    assert ("ppo_robust" in config.controllers) == ("ppo_robust" in catalogue.zoo_agents())


# ---------------------------------------------------------------- against the standard controller
def _row(controller, axis="nominal", value=None, ratio="1.00", low="", task="curved", top="40"):
    return {
        "controller": controller, "task": task, "backend": "model", "preview_steps": "5",
        "preview_model": "geometry", "perturbation": axis, "value": "" if value is None else fmt(value),
        "unit": UNITS.get(axis, ""), "top_speed_mm_s": "0" if low else top, "ratio_to_nominal": ratio,
        "low_speed_failure_mm_s": low, "failure_reason": "",
    }  # fmt: skip


#: The standard controller holds at 30,000 N/m, μ = 0.2 and 2 periods; not at 60,000 N/m nor 3 periods.
STANDARD_ROWS = [
    _row("standard", top="33"),
    _row("standard", "stiffness", 30000.0, "0.95"),
    _row("standard", "stiffness", 60000.0, "", low="2"),
    _row("standard", "friction", 0.2, "0.61"),
    _row("standard", "measurement_delay", 2, "0.82"),
    _row("standard", "measurement_delay", 3, "0.31"),
]


def _verdict(agent_rows, standard_rows=STANDARD_ROWS):
    entries = {e["controller"]: e for e in summary.against_the_standard([*standard_rows, *agent_rows])}
    return entries["standard"], entries["agent"]


def test_a_controller_that_holds_everywhere_the_standard_holds_and_beyond():
    standard, agent = _verdict([
        _row("agent", top="120"),
        _row("agent", "measurement_delay", 3, "0.60"),
        _row("agent", "measurement_delay", 2, "0.70"),
        _row("agent", "friction", 0.2, "0.50"),  # exactly the ratio: holds
        _row("agent", "stiffness", 60000.0, "0.90"),
        _row("agent", "stiffness", 30000.0, "1.00"),
    ])  # fmt: skip
    assert standard == {"controller": "standard", "task": "curved", "holds_where_standard_holds": "reference",
                        "beyond_standard": ""}  # fmt: skip
    assert agent["holds_where_standard_holds"] == "yes"
    assert agent["beyond_standard"] == "stiffness 60,000 N/m; measurement_delay 3 periods"


def test_a_controller_below_the_ratio_where_the_standard_holds_does_not_hold():
    _, agent = _verdict([
        _row("agent", top="120"),
        _row("agent", "stiffness", 30000.0, "0.90"),
        _row("agent", "stiffness", 60000.0, "0.20"),  # the standard breaks here too: not counted
        _row("agent", "friction", 0.2, "0.49"),
        _row("agent", "measurement_delay", 2, "0.30"),
        _row("agent", "measurement_delay", 3, "0.80"),
    ])  # fmt: skip
    assert agent["holds_where_standard_holds"] == "no (friction 0.2: 0.49× nominal)"  # the first axis, not delay
    assert agent["beyond_standard"] == "measurement_delay 3 periods"


def test_a_low_speed_failure_does_not_hold_whatever_the_ratio():
    _, agent = _verdict([
        _row("agent", top="120"),
        _row("agent", "measurement_delay", 2, "0.90"),
        _row("agent", "stiffness", 30000.0, "0.90", low="2"),
        _row("agent", "stiffness", 60000.0, "0.90", low="5"),
        _row("agent", "friction", 0.2, "0.90"),
    ])  # fmt: skip
    assert agent["holds_where_standard_holds"] == "no (stiffness 30,000 N/m: fails at 2 mm/s)"
    assert agent["beyond_standard"] == "none"


@pytest.mark.parametrize(
    "agent_rows, standard_rows, expected",
    [
        ([_row("agent", "stiffness", 30000.0, "0.9")], STANDARD_ROWS, "n/a (nominal speed 0)"),  # no nominal row
        ([_row("agent", top="0"), _row("agent", "stiffness", 30000.0, "")], STANDARD_ROWS, "n/a (nominal speed 0)"),
        ([_row("agent"), _row("agent", "stiffness", 30000.0, "0.9")], [], "n/a (no nominal speed of the standard"),
        ([_row("agent", task="step")], STANDARD_ROWS, "n/a (no nominal speed of the standard"),  # Curved only
        (
            [_row("agent"), _row("agent", "stiffness", 30000.0, "0.9"), _row("agent", "friction", 0.2, "0.9")],
            STANDARD_ROWS,
            "n/a (no row at measurement_delay 2 periods)",
        ),
        (
            [_row("agent"), _row("agent", "stiffness", 30000.0, "0.4")],  # a "no" is a "no" with rows missing
            STANDARD_ROWS,
            "no (stiffness 30,000 N/m: 0.40× nominal)",
        ),
    ],
)
def test_missing_rows_give_no_verdict_they_cannot_support(agent_rows, standard_rows, expected):
    entries = {e["controller"]: e for e in summary.against_the_standard([*standard_rows, *agent_rows])}
    assert entries["agent"]["holds_where_standard_holds"].startswith(expected)


def test_each_task_is_held_against_the_standard_on_that_task():
    step = [_row("standard", task="step"), _row("standard", "friction", 0.2, "0.30", task="step")]
    rows = [*STANDARD_ROWS, *step, _row("agent", task="step"), _row("agent", "friction", 0.2, "0.40", task="step")]
    entries = {(e["controller"], e["task"]): e for e in summary.against_the_standard(rows)}
    assert entries["agent", "step"]["holds_where_standard_holds"] == "yes"  # the standard breaks at μ 0.2 on Step
    assert entries["agent", "step"]["beyond_standard"] == "none"
    assert ("agent", "curved") not in entries


def test_the_report_has_the_against_the_standard_table():
    rows = [*STANDARD_ROWS, _row("agent", top="120"), _row("agent", "friction", 0.2, "0.30")]
    text = robustness_report.markdown(rows)
    assert "| controller | task | holds wherever the standard holds | beyond the standard |" in text
    assert "| agent | curved | no (friction 0.2: 0.30× nominal) | none |" in text
    assert "| standard | curved | reference |  |" in text
    assert text.index("## Against the standard controller") < text.index("## Every perturbation")


# ---------------------------------------------------------------- the suite on Step (model backend)
def test_the_suite_on_step_with_three_periods_of_delay(monkeypatch):
    """One classical controller, one seed, one axis value: the real rows and their verdicts."""
    delay = rb.AXES[rb.AXIS_NAMES.index("measurement_delay")]
    monkeypatch.setattr(rb, "AXES", (dataclasses.replace(delay, values=(3,)),))
    config = rb.RobustnessConfig(
        controllers=("standard",), tasks=("step",), seeds=(0,), axes=("measurement_delay",),
        search=SearchGrid(start_m_s=0.010, coarse_step_m_s=0.010, maximum_m_s=0.060),
    )  # fmt: skip
    with LocalExecutor(workers=1, progress=False) as executor:
        results = rb.run_suite(config, executor)
    nominal, delayed = rb.suite_rows(results, config, STAMP)
    assert (nominal["perturbation"], delayed["perturbation"], delayed["value"]) == (
        "nominal", "measurement_delay", "3"
    )  # fmt: skip
    assert {nominal["task"], delayed["task"]} == {"step"} and delayed["unit"] == "periods"
    assert float(nominal["top_speed_mm_s"]) > 0 and nominal["ratio_to_nominal"] == "1.00"
    assert delayed["nominal_top_speed_mm_s"] == nominal["top_speed_mm_s"]
    ratio = float(delayed["top_speed_mm_s"]) / float(nominal["top_speed_mm_s"])
    assert float(delayed["ratio_to_nominal"]) == pytest.approx(ratio, abs=0.005)
    assert ratio < 1.0  # three periods of sensor delay cost the loop speed at the corner
    (entry,) = summary.where_it_breaks([nominal, delayed])
    assert entry["task"] == "step" and "at 3 periods" in entry["measurement_delay"]
    (verdict,) = summary.against_the_standard([nominal, delayed])
    assert verdict["holds_where_standard_holds"] == "reference"


def test_an_agent_s_layout_is_read_from_a_relative_run_folder(tmp_path, monkeypatch):
    """A run folder given relative to the working directory is read as the zoo's are (N_p and window)."""
    import shutil

    from edgefollow.agents.catalogue import ZOO_DIR
    from edgefollow.evaluation.robustness import agent_layout

    shutil.copytree(ZOO_DIR / "ppo_np10" / "seed0", tmp_path / "run")
    monkeypatch.chdir(tmp_path)
    assert agent_layout("run", 5) == (10, "geometry")
    assert agent_layout("standard", 5) == (5, "geometry")
