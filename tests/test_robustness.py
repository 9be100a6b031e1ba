"""The robustness suite: each perturbation changes the physics it names; the suite's rows and verdicts."""

import argparse
import dataclasses
import pathlib
import re

import numpy as np
import pytest
from edgefollow.evaluation import robustness as rb
from edgefollow.evaluation import robustness_summary as summary
from edgefollow.evaluation.config import full_protocol
from edgefollow.evaluation.executors import LocalExecutor
from edgefollow.evaluation.metrics import EpisodeMetrics
from edgefollow.evaluation.provenance import PROVENANCE_COLUMNS
from edgefollow.evaluation.runner import JobResult, Setting, make_env

import edgefollow  # noqa: F401

STAMP = dict.fromkeys(PROVENANCE_COLUMNS, "x")


def _options(axis: str, value):
    return next(
        o for a, v, o in rb.conditions(rb.RobustnessConfig(controllers=("standard",))) if a == axis and v == value
    )


def _env(axis, value, backend="model", **extra):
    options = dict(_options(axis, value))
    options.update(extra)
    setting = Setting("standard", "straight", backend, 5, tuple(sorted(options.items())), "geometry")
    return make_env(setting, 0.020)


def test_the_axes_cover_the_issue_ranges():
    values = {a.name: a.values for a in rb.AXES}
    assert min(values["stiffness"]) <= 2000 and max(values["stiffness"]) >= 100000
    assert min(values["friction"]) == 0.0 and max(values["friction"]) == 0.2
    assert max(values["force_noise_std"]) == pytest.approx(3 * rb.NOMINAL.force_noise_std)
    assert 1 in values["measurement_delay"]
    assert min(values["bias_force"]) == 8.0 and max(values["bias_force"]) == 16.0
    labels = rb.conditions(rb.RobustnessConfig(controllers=("standard",)))
    assert labels[0] == (rb.NOMINAL_LABEL, "", ()) and len(labels) == 1 + sum(len(v) for v in values.values())


@pytest.mark.parametrize("stiffness", rb.AXES[0].values)
def test_stiffness_axis_sets_the_measured_contact_stiffness(stiffness):
    """Open loop on the frictionless straight edge: delta force / delta penetration is K_t (model: exact)."""
    env = _env("stiffness", stiffness, friction=0.0, force_noise_std=0.0)
    env.reset(seed=0)
    force, depth = [], []
    for a in (0.0, 0.02, 0.02, 0.0):
        *_, info = env.step(np.array([a], dtype=np.float32))
        force.append(info["contact_force"])
        depth.append(info["tool_position"][1])  # the outward edge normal is -y: pressing in is +y
    np.testing.assert_allclose(np.diff(force) / np.diff(depth), stiffness, rtol=1e-6)
    assert env.unwrapped.config.preview_gain == rb.NOMINAL.stiffness  # the preview keeps the nominal K_t


def test_stiffness_axis_on_pybullet_within_the_arm_s_compliance():
    env = _env("stiffness", 2000.0, backend="pybullet", friction=0.0, force_noise_std=0.0)
    env.reset(seed=0)
    force, depth = [], []
    for a in (0.0, 0.02, 0.02, 0.0):
        *_, info = env.step(np.array([a], dtype=np.float32))
        force.append(info["contact_force"])
        depth.append(info["tool_position"][1])
    env.close()
    np.testing.assert_allclose(np.diff(force) / np.diff(depth), 2000.0, rtol=0.1)


@pytest.mark.parametrize("friction", rb.AXES[1].values)
def test_friction_axis_sets_the_tangential_to_normal_force_ratio(friction):
    env = _env("friction", friction, force_noise_std=0.0)
    env.reset(seed=0)
    for _ in range(5):
        env.step(np.array([0.0], dtype=np.float32))
    fx, fy = env.unwrapped._measured  # the edge runs along x: fy normal, fx the sliding friction
    assert abs(fx) / abs(fy) == pytest.approx(friction, abs=1e-9)


@pytest.mark.parametrize("noise", rb.AXES[2].values)
def test_noise_axis_sets_the_sensor_noise(noise):
    env = _env("force_noise_std", noise, friction=0.0)
    env.reset(seed=0)
    readings = [env.unwrapped._sense((0.0, 12.0)) for _ in range(4000)]
    assert np.std(readings) == pytest.approx(noise, rel=0.05)


@pytest.mark.parametrize("bias", rb.AXES[4].values)
def test_bias_axis_sets_the_desired_force_and_its_band(bias):
    env = _env("bias_force", bias, force_noise_std=0.0)
    _, info = env.reset(seed=0)
    assert info["contact_force"] == pytest.approx(bias) and info["force_error"] == pytest.approx(0.0, abs=1e-9)
    assert env.unwrapped.config.force_ceiling == pytest.approx(2 * bias - rb.NOMINAL.min_force)


@pytest.mark.parametrize("delay", rb.AXES[3].values)
def test_delay_axis_sets_the_env_argument(delay):
    env = _env("measurement_delay", delay)
    assert env.unwrapped.config.measurement_delay == delay  # its effect: tests/test_measurement_delay.py


# ---------------------------------------------------------------- the suite on a synthetic controller
def fake_run_job(job):
    """Completes below a speed that halves with stiffness above nominal and with any delay."""
    options = dict(job.setting.env_options)
    limit = (
        0.040 * (0.3 if options.get("stiffness", 0) > 50000 else 1.0) * (0.9 if "measurement_delay" in options else 1.0)
    )
    low_fail = options.get("friction") == 0.2 and job.tangential_speed == 0.002
    episodes = []
    for _seed in job.seeds:
        ok = job.tangential_speed <= limit + 1e-12 and not low_fail
        episodes.append(EpisodeMetrics(1.0, 2.0, ok, 1.0, "success" if ok else "excessive_force", 0.001, 10, ()))
    return JobResult(job, tuple(episodes), "")


def test_suite_rows_and_where_it_breaks():
    config = rb.RobustnessConfig(
        controllers=("standard",), tasks=("curved",), seeds=(0,), axes=("stiffness", "friction", "measurement_delay")
    )
    with LocalExecutor(workers=1, progress=False, function=fake_run_job) as executor:
        results = rb.run_suite(config, executor)
    rows = rb.suite_rows(results, config, STAMP)
    assert all(set(rb.ROBUSTNESS.columns) <= set(r) for r in rows)
    by = {(r["perturbation"], r["value"]): r for r in rows}
    assert by[("nominal", "")]["top_speed_mm_s"] == "40" and by[("nominal", "")]["ratio_to_nominal"] == "1.00"
    assert by[("stiffness", "100000.0000")]["top_speed_mm_s"] == "12"
    assert by[("stiffness", "100000.0000")]["ratio_to_nominal"] == "0.30"
    assert by[("friction", "0.2000")]["top_speed_mm_s"] == "0"
    assert by[("friction", "0.2000")]["low_speed_failure_mm_s"] == "2"
    (entry,) = summary.where_it_breaks(rows)
    assert entry["stiffness"].startswith("breaks at 60,000 N/m, 100,000 N/m, 200,000 N/m (0.30 at")
    assert entry["friction"].startswith("breaks at 0.2 (0.00 at 0.2")
    assert entry["measurement_delay"] == "0.90 at 1 periods"
    assert "| standard | curved | 40 |" in summary.breaks_markdown(rows)


def test_bad_axis_names_are_refused():
    with pytest.raises(ValueError, match="axes: expected names from"):
        rb.RobustnessConfig(axes=("stifness",)).validate()


def test_full_protocol_stages_validate_and_exclude_experiment_options(capsys):
    for stage in full_protocol():
        stage.config.validate()
    from edgefollow.evaluation.commands import run

    args = argparse.Namespace(protocol="full", controllers=["fdp"], config=None, tasks=None, backend=None, seeds=None,
                              preview_steps=None, quick=False, preview_study=None)  # fmt: skip
    assert run(args) == 2
    assert "--controllers" in capsys.readouterr().err


def test_robustness_quick_cli_writes_its_files(tmp_path):
    from edgefollow.cli import main

    code = main(["robustness", "--quick", "--axes", "measurement_delay", "--out", str(tmp_path), "--no-progress"])
    assert code == 0
    text = (tmp_path / "robustness.csv").read_text()
    assert text.count("\n") == 1 + 2 * 4  # nominal + delay 1, 2, 3 for standard and fdp, on Curved
    assert (tmp_path / "figures" / "robustness.png").stat().st_size > 1000
    report = (tmp_path / "robustness.md").read_text()
    assert "where each controller breaks" in report and "| standard | curved | reference |  |" in report
    assert re.search(r"^\| fdp \| curved \| (yes|no \(measurement_delay [123] periods: .*\)) \| ", report, re.M)
    assert main(["robustness", "--axes", "bogus", "--out", str(tmp_path)]) == 2


def test_the_full_protocol_runs_its_stages_into_their_folders(tmp_path, monkeypatch, capsys):
    """--protocol full on two tiny stages and a tiny suite (the real stages: full_protocol())."""
    import dataclasses

    from edgefollow.evaluation import config as cfg
    from edgefollow.evaluation import robustness_report

    from edgefollow.cli import main

    tiny = dataclasses.replace(
        cfg.quick_config(), controllers=("standard",), path_controllers=(), tasks=("straight",), seeds=(0,),
        preview_study=cfg.PreviewStudy(enabled=False), sweep_speeds_m_s=(0.020,),
        search=cfg.SearchGrid(start_m_s=0.020, coarse_step_m_s=0.020, maximum_m_s=0.040),
    )  # fmt: skip
    stages = (cfg.Stage("one", tiny, "."), cfg.Stage("two", dataclasses.replace(tiny, tasks=("step",)), "sub", False))
    monkeypatch.setattr(cfg, "full_protocol", lambda: stages)
    suite = rb.RobustnessConfig(controllers=("standard",), seeds=(0,), axes=("measurement_delay",), search=tiny.search)
    monkeypatch.setattr(robustness_report, "default_config", lambda quick=False: suite)
    assert main(["evaluate", "--protocol", "full", "--out", str(tmp_path), "--no-progress"]) == 0
    assert "straight" in (tmp_path / "leaderboard.csv").read_text()
    assert "step" in (tmp_path / "sub" / "leaderboard.csv").read_text()
    assert not (tmp_path / "sub" / "figures").exists()  # stage two draws no figures
    assert (tmp_path / "robustness.csv").read_text().count("\n") == 1 + 2 * 4  # nominal + 3 delays, 2 tasks
    assert "full protocol:" in capsys.readouterr().out
    assert main(["evaluate", "--protocol", "full", "--tasks", "step", "--out", str(tmp_path)]) == 2


def test_the_full_protocol_passes_each_stage_the_typed_execution_options(tmp_path, monkeypatch):
    """Every stage gets the command line's executor options, figures off where the stage draws none."""
    from edgefollow.evaluation import commands, robustness_report
    from edgefollow.evaluation import config as cfg

    from edgefollow.cli import main

    tiny = dataclasses.replace(cfg.quick_config(), controllers=("standard",), path_controllers=(), seeds=(0,))
    monkeypatch.setattr(cfg, "full_protocol", lambda: (cfg.Stage("one", tiny, "."), cfg.Stage("two", tiny, "b", False)))
    calls: list[tuple[str, object, pathlib.Path, commands.Execution]] = []
    monkeypatch.setattr(commands, "_evaluate", lambda config, out, store, ex: calls.append(("stage", config, out, ex)))
    monkeypatch.setattr(
        robustness_report, "run_config", lambda config, out, ex: calls.append(("suite", config, out, ex)) or 0
    )
    argv = ["evaluate", "--protocol", "full", "--out", str(tmp_path), "--workers", "3", "--no-progress", "--no-resume"]
    assert main([*argv, "--no-batch"]) == 0
    expected = commands.Execution(workers=3, progress=False, resume=False, batch=False)
    assert [(kind, out, ex) for kind, _, out, ex in calls] == [
        ("stage", tmp_path, expected),
        ("stage", tmp_path / "b", dataclasses.replace(expected, figures=False)),
        ("suite", tmp_path, expected),
    ]
    assert calls[0][1] == tiny and calls[2][1] == rb.RobustnessConfig()


@pytest.mark.parametrize("batch", [True, False])
def test_evaluate_and_the_suite_hand_the_executor_the_batch_option(tmp_path, monkeypatch, batch):
    from edgefollow.evaluation import commands, executors, robustness_report
    from edgefollow.evaluation import config as cfg

    class Made(Exception):
        pass

    def make_executor(*args):
        raise Made(args[5])

    monkeypatch.setattr(executors, "make_executor", make_executor)
    execution = commands.Execution(progress=False, figures=False, batch=batch)
    store = executors.JobStore(tmp_path / executors.JOBS_FILE, "0" * 64, resume=False)
    with pytest.raises(Made) as made:
        commands._evaluate(cfg.quick_config(), tmp_path, store, execution)
    assert made.value.args == (batch,)
    with pytest.raises(Made) as made:
        robustness_report.run_config(rb.RobustnessConfig(), tmp_path / "suite", execution)
    assert made.value.args == (batch,)
