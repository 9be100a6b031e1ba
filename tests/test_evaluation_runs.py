"""Evaluate runs: resumable and partial runs, CLI checks of configs and agent files, progress bars, --help."""

import pathlib
import re

import matplotlib
import pytest

matplotlib.use("Agg")

ROOT = pathlib.Path(__file__).resolve().parents[1]


# --------------------------------------------------------------------------- evaluate: shared helpers

TABLES = ("leaderboard.csv", "speed_sweep.csv", "paper_comparison.csv")
SMALL = """\
controllers: [standard, fdp]
tasks: [straight]
backend: model
seeds: [0, 1]
sweep_speeds_m_s: [0.02, 0.04]
search: {start_m_s: 0.02, coarse_step_m_s: 0.02, maximum_m_s: 0.06}
preview_study: {enabled: false}
"""


def _evaluate(*argv):
    import argparse

    from edgefollow.evaluation import commands

    parser = argparse.ArgumentParser()
    commands.register(parser.add_subparsers())
    return commands.run(parser.parse_args(["evaluate", "--workers", "1", "--no-progress", *argv]))


def _small_config(tmp_path):
    path = tmp_path / "small.yaml"
    path.write_text(SMALL)
    return str(path)


def _tables(out):
    import csv

    from edgefollow.evaluation.provenance import PROVENANCE_COLUMNS

    def rows(name):
        with (out / name).open(newline="") as handle:
            return [{k: v for k, v in r.items() if k not in PROVENANCE_COLUMNS} for r in csv.DictReader(handle)]

    return {name: rows(name) for name in TABLES}


class Counting:
    """A job function that counts its jobs and raises KeyboardInterrupt (Ctrl-C) after ``stop_after``."""

    def __init__(self, stop_after=None):
        from edgefollow.evaluation.runner import run_job

        self.run_job, self.stop_after, self.jobs = run_job, stop_after, []

    def __call__(self, job):
        if self.stop_after is not None and len(self.jobs) == self.stop_after:
            raise KeyboardInterrupt
        self.jobs.append(job)
        return self.run_job(job)


# --------------------------------------------------------------------------- resumable evaluate


def test_an_interrupted_evaluate_resumes_without_recomputing_and_matches_an_uninterrupted_run(
    tmp_path, monkeypatch, capsys
):
    from edgefollow.evaluation import executors

    config = _small_config(tmp_path)
    reference = Counting()
    monkeypatch.setattr(executors, "run_job", reference)
    assert _evaluate("--no-batch", "--config", config, "--out", str(tmp_path / "reference"), "--skip-figures") == 0
    total = len(reference.jobs)
    assert total > 6

    out = tmp_path / "resumed"
    interrupted = Counting(stop_after=5)
    monkeypatch.setattr(executors, "run_job", interrupted)
    capsys.readouterr()
    assert _evaluate("--no-batch", "--config", config, "--out", str(out), "--skip-figures") == 130
    err = [line for line in capsys.readouterr().err.strip().splitlines() if not line.startswith("note:")]
    assert len(err) == 1 and "interrupted; 5 finished jobs kept in" in err[0] and "Traceback" not in err[0]
    assert len((out / executors.JOBS_FILE).read_text().splitlines()) == 5
    assert not (out / "leaderboard.csv").exists()

    resumed = Counting()
    monkeypatch.setattr(executors, "run_job", resumed)
    assert _evaluate("--no-batch", "--config", config, "--out", str(out), "--skip-figures") == 0
    assert "resuming: 5 finished jobs" in capsys.readouterr().err
    assert len(resumed.jobs) == total - 5 and not set(resumed.jobs) & set(interrupted.jobs)
    assert _tables(out) == _tables(tmp_path / "reference")
    assert not (out / executors.JOBS_FILE).exists()  # a finished run leaves no cache to go stale


def test_no_resume_recomputes_and_another_config_does_not_reuse_jobs(tmp_path, monkeypatch):
    from edgefollow.evaluation import executors

    config, out = _small_config(tmp_path), tmp_path / "out"
    monkeypatch.setattr(executors, "run_job", Counting(stop_after=4))
    assert _evaluate("--no-batch", "--config", config, "--out", str(out), "--skip-figures") == 130
    fresh = Counting()
    monkeypatch.setattr(executors, "run_job", fresh)
    assert _evaluate("--no-batch", "--config", config, "--out", str(out), "--skip-figures", "--no-resume") == 0
    assert len(fresh.jobs) > 4 and not (out / executors.JOBS_FILE).exists()


def test_an_interrupted_batched_evaluate_resumes_and_matches_single_envs(tmp_path, monkeypatch, capsys):
    from edgefollow.evaluation import executors

    config = _small_config(tmp_path)
    assert _evaluate("--no-batch", "--config", config, "--out", str(tmp_path / "single"), "--skip-figures") == 0
    units, run_batch = [], executors.run_batch

    def interrupted(jobs):
        if len(units) == 2:
            raise KeyboardInterrupt
        units.append(jobs)
        return run_batch(jobs)

    monkeypatch.setattr(executors, "run_batch", interrupted)
    out = tmp_path / "batched"
    assert _evaluate("--config", config, "--out", str(out), "--skip-figures") == 130
    kept = sum(len(unit) for unit in units)
    assert len((out / executors.JOBS_FILE).read_text().splitlines()) == kept > 0
    monkeypatch.undo()
    capsys.readouterr()
    assert _evaluate("--config", config, "--out", str(out), "--skip-figures") == 0
    assert f"resuming: {kept} finished jobs" in capsys.readouterr().err
    assert _tables(out) == _tables(tmp_path / "single")


def test_job_store_skips_a_line_cut_by_a_crash(tmp_path):
    from edgefollow.evaluation.executors import JobStore
    from edgefollow.evaluation.runner import EpisodeJob, Setting, run_job

    job = EpisodeJob(Setting("standard", "straight", "model", 5), 0.05, (0,), keep_trace=True)
    store = JobStore(tmp_path / "jobs.jsonl", "hash")
    result = run_job(job)
    store.add(result)
    with (tmp_path / "jobs.jsonl").open("a") as handle:
        handle.write('{"key": "abc", "episo')
    again = JobStore(tmp_path / "jobs.jsonl", "hash")
    assert again.get(job) == result and again.resumed == 1
    assert JobStore(tmp_path / "jobs.jsonl", "another hash").get(job) is None


@pytest.mark.slow
def test_sigint_during_a_parallel_evaluate_exits_130_with_one_line_and_resumes(tmp_path):
    import signal
    import subprocess
    import sys
    import time

    out = tmp_path / "out"
    command = [sys.executable, "-m", "edgefollow", "evaluate", "--config", _small_config(tmp_path), "--out", str(out)]
    command += ["--workers", "2", "--no-progress", "--skip-figures", "--backend", "pybullet"]
    process = subprocess.Popen(
        command,
        stderr=subprocess.PIPE,
        stdout=subprocess.DEVNULL,
        text=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    jobs = out / ".evaluate_jobs.jsonl"
    deadline = time.monotonic() + 120
    while not (jobs.exists() and len(jobs.read_text().splitlines()) >= 2) and time.monotonic() < deadline:
        time.sleep(0.2)
    process.send_signal(signal.SIGINT)
    _, err = process.communicate(timeout=60)
    lines = [line for line in err.splitlines() if "pybullet build time" not in line and not line.startswith("note:")]
    assert process.returncode == 130 and "Traceback" not in err
    assert len(lines) == 1 and "interrupted" in lines[0]
    kept = len(jobs.read_text().splitlines())
    assert kept >= 2
    done = subprocess.run(command, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0 and f"resuming: {kept} finished jobs" in done.stderr


# --------------------------------------------------------------------------- partial runs


def test_a_partial_run_goes_to_its_own_folder_and_leaves_the_full_one_intact(tmp_path, capsys):
    config, out = _small_config(tmp_path), tmp_path / "out"
    assert _evaluate("--config", config, "--out", str(out)) == 0
    before = {p.relative_to(out): p.read_bytes() for p in out.rglob("*") if p.is_file()}
    assert _evaluate("--config", config, "--out", str(out), "--controllers", "standard") == 0
    note = capsys.readouterr().err
    after = {p.relative_to(out): p.read_bytes() for p in out.rglob("*") if p.is_file() and "runs" not in p.parts}
    assert after == before  # the folder's tables, figures and config still describe one experiment
    (partial,) = (out / "runs").iterdir()
    assert f"writing to {partial}/" in note and "controllers" in note
    from edgefollow.evaluation.config import load_config

    assert load_config(partial / "evaluate_config.yaml").controllers == ("standard",)
    partial_rows = _tables(partial)["leaderboard.csv"]
    assert "fdp" not in {r["controller"] for r in partial_rows if r.get("preview_model", "geometry") == "geometry"}
    assert (partial / "figures" / "traces_straight.png").is_file()
    assert _evaluate("--config", config, "--out", str(out), "--skip-figures") == 0  # the same experiment
    assert sorted(p.name for p in (out / "runs").iterdir()) == [partial.name]


def test_an_unreadable_recorded_config_is_a_usage_error(tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    (out / "evaluate_config.yaml").write_text("experiment: {controllers: [standard], colour: red}\n")
    assert _evaluate("--quick", "--out", str(out)) == 2
    assert "evaluate_config.yaml to be a readable evaluate config" in capsys.readouterr().err


# --------------------------------------------------------------------------- CLI checks


@pytest.mark.parametrize(
    ("content", "message"),
    [
        (b"controllers: [standard\ntasks: x\n", r"--config .*bad\.yaml: expected valid YAML, got a syntax error at"),
        (b"\xff\xfe\x00garbage\x80", r"--config .*bad\.yaml: expected a UTF-8 text YAML file"),
        (b"- a list\n", r"bad\.yaml: expected a YAML mapping"),
        (b"tasks: []\n", r"tasks: expected at least one task"),
    ],
)
def test_bad_config_files_are_usage_errors_naming_the_file(tmp_path, capsys, content, message):
    path = tmp_path / "bad.yaml"
    path.write_bytes(content)
    assert _evaluate("--config", str(path), "--out", str(tmp_path / "out")) == 2
    err = capsys.readouterr().err
    assert re.search(message, err) and "Traceback" not in err


@pytest.mark.parametrize("option", ["--tasks", "--controllers"])
def test_empty_name_lists_are_usage_errors(tmp_path, capsys, option):
    assert _evaluate("--quick", option, "", "--out", str(tmp_path)) == 2
    assert f"{option}: expected at least one name" in capsys.readouterr().err
    assert not (tmp_path / "leaderboard.csv").exists()


def _bad_models(tmp_path):
    import zipfile

    empty = tmp_path / "empty.zip"
    zipfile.ZipFile(empty, "w").close()
    (tmp_path / "random.zip").write_bytes(bytes(range(256)) * 8)
    model = ROOT / "agents" / "zoo" / "ppo" / "seed0" / "model.zip"
    (tmp_path / "truncated.zip").write_bytes(model.read_bytes()[: model.stat().st_size // 2])
    return [empty, tmp_path / "random.zip", tmp_path / "truncated.zip"]


def test_bad_agent_files_are_usage_errors_before_any_job(tmp_path, monkeypatch, capsys):
    import time

    from edgefollow.evaluation import executors

    def no_job(job):
        raise AssertionError("a job ran")

    monkeypatch.setattr(executors, "run_job", no_job)
    for path in _bad_models(tmp_path):
        start = time.perf_counter()
        assert _evaluate("--quick", "--controllers", str(path), "--out", str(tmp_path / "out")) == 2
        assert time.perf_counter() - start < 5.0
        err = capsys.readouterr().err
        assert f"controller '{path}': expected a loadable saved model" in err and "Traceback" not in err


def test_render_rejects_a_bad_agent_file_with_exit_2(tmp_path, capsys):
    import argparse

    from edgefollow.evaluation import render

    parser = argparse.ArgumentParser()
    render.register(parser.add_subparsers())
    path = _bad_models(tmp_path)[1]
    args = parser.parse_args(["render", "--controller", str(path), "--out", str(tmp_path / "x.gif")])
    assert render.run(args) == 2
    assert "expected a loadable saved model" in capsys.readouterr().err
    assert not (tmp_path / "x.gif").exists()


# --------------------------------------------------------------------------- progress


def test_every_progress_bar_has_a_fixed_total_and_ends_full(monkeypatch, tmp_path):
    from edgefollow.evaluation import executors
    from edgefollow.evaluation.config import load_config
    from edgefollow.evaluation.sweep import run_evaluation

    bars = []

    class Recorder:
        def __init__(self, total, initial, desc, **kwargs):
            self.total, self.n, self.desc, self.totals = total, initial, desc, {total}
            bars.append(self)

        def update(self, n):
            self.n += n
            assert self.n <= self.total

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            self.totals.add(self.total)

    monkeypatch.setattr(executors, "tqdm", Recorder)
    config = load_config(pathlib.Path(_small_config(tmp_path)))
    with executors.LocalExecutor(workers=1, progress=True) as executor:
        run_evaluation(config, executor)
    assert len(bars) >= 2 and bars[0].desc == "evaluate: sweeps and traces"
    assert bars[1].desc == "evaluate: speed search, round 1"
    assert all(len(bar.totals) == 1 and bar.n == bar.total for bar in bars)


# --------------------------------------------------------------------------- evaluate --help


def test_evaluate_help_states_the_real_default_backend_and_existing_examples():
    import argparse

    from edgefollow.evaluation import commands
    from edgefollow.evaluation.config import EvaluateConfig, quick_config

    parser = argparse.ArgumentParser()
    commands.register(parser.add_subparsers())
    evaluate = parser._subparsers._group_actions[0].choices["evaluate"]
    (backend,) = [a for a in evaluate._actions if "--backend" in a.option_strings]
    assert f"default: {EvaluateConfig().backend}" in backend.help
    assert f"--quick: {quick_config().backend}" in backend.help
    for example in re.findall(r"agents/zoo/\S+", commands.__doc__):
        assert (ROOT / example).exists(), example
