"""Issue 19: atomic outputs, resumable and partial evaluate runs, CLI checks, progress (evaluation side)."""

import pathlib
import re

import matplotlib
import pytest

from edgefollow import atomic

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

ROOT = pathlib.Path(__file__).resolve().parents[1]
PACKAGES = ("edgefollow", "envs", "baselines", "agents", "evaluation")
#: Writer calls that must go through edgefollow.atomic (a writer that takes a path or a text).
WRITER = re.compile(
    r"\.savefig\(|\.to_csv\(|open\([^)]*['\"][wa]b?['\"]|\.write_text\(|\.write_bytes\(|json\.dump\(|\.save\("
)
#: Known writers outside this change (agents/ is another engineer's; reported in issue 19).
NOT_YET_ATOMIC = {
    "envs/puma560.py",  # a URDF cache in the temp folder, already written with mkstemp + os.replace
}


# --------------------------------------------------------------------------- item 3: atomic writes


class WriterFailed(Exception):
    pass


@pytest.mark.parametrize("interrupt", [WriterFailed, KeyboardInterrupt])
def test_a_failing_writer_leaves_no_partial_file_and_the_old_file_intact(tmp_path, interrupt):
    path = tmp_path / "figures" / "plot.png"
    atomic.write_bytes(path, b"old")
    with pytest.raises(interrupt), atomic.atomic_path(path) as temp:
        temp.write_bytes(b"half a fi")
        raise interrupt()
    assert path.read_bytes() == b"old"
    assert sorted(p.name for p in path.parent.iterdir()) == ["plot.png"]


def test_a_failing_first_write_leaves_no_file(tmp_path):
    with pytest.raises(WriterFailed), atomic.atomic_path(tmp_path / "new.csv") as temp:
        temp.write_text("a,b\n1,")
        raise WriterFailed()
    assert list(tmp_path.iterdir()) == []


def test_the_temporary_file_keeps_the_suffix_and_the_result_is_complete(tmp_path):
    fig, ax = plt.subplots()
    ax.plot([0, 1], [1, 0])
    with atomic.atomic_path(tmp_path / "f.png") as temp:
        assert temp.parent == tmp_path and temp.name.endswith(".png") and temp.name.startswith(".f.png.")
        fig.savefig(temp)
    plt.close(fig)
    assert (tmp_path / "f.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert [p.name for p in tmp_path.iterdir()] == ["f.png"]


def test_save_figure_interrupted_mid_write_keeps_the_previous_png(tmp_path, monkeypatch):
    from edgefollow.evaluation import figures

    path = tmp_path / "traces_step.png"
    fig, _ = plt.subplots()
    figures.save_figure(fig, path)
    before = path.read_bytes()

    def half_then_interrupt(self, target, **kwargs):
        pathlib.Path(target).write_bytes(before[: len(before) // 2])
        raise KeyboardInterrupt

    monkeypatch.setattr(plt.Figure, "savefig", half_then_interrupt)
    fig, _ = plt.subplots()
    with pytest.raises(KeyboardInterrupt):
        figures.save_figure(fig, path)
    assert path.read_bytes() == before and [p.name for p in tmp_path.iterdir()] == [path.name]


def test_append_line_rejects_newlines(tmp_path):
    atomic.append_line(tmp_path / "log.jsonl", '{"a": 1}')
    with pytest.raises(ValueError, match="single line"):
        atomic.append_line(tmp_path / "log.jsonl", "a\nb")
    assert (tmp_path / "log.jsonl").read_text() == '{"a": 1}\n'


def _writer_lines(relative: str) -> list[tuple[int, str]]:
    lines = (ROOT / relative).read_text().splitlines()
    hits = []
    for number, line in enumerate(lines):
        if line.lstrip().startswith("#") or not WRITER.search(line):
            continue
        context = "\n".join(lines[max(0, number - 2) : number + 1])
        if "atomic_path(" in context or "atomic." in line or "print(" in line:
            continue
        hits.append((number + 1, line.strip()))
    return hits


def test_every_writer_call_site_goes_through_the_atomic_helper():
    sources = sorted(str(p.relative_to(ROOT)) for package in PACKAGES for p in (ROOT / package).glob("*.py"))
    offenders = {
        path: hits for path in sources if path not in NOT_YET_ATOMIC and path != "edgefollow/atomic.py"
        if (hits := _writer_lines(path))
    }
    assert offenders == {}


# --------------------------------------------------------------------------- item 9: --out is really writable


@pytest.mark.skipif(not pathlib.Path("/proc/self").exists(), reason="needs Linux /proc")
@pytest.mark.parametrize("text", ["/proc/nope", "/proc/nope/deeper"])
def test_output_dir_rejects_a_folder_where_no_file_can_be_created(text):
    import argparse

    from edgefollow.cli import output_dir, output_file

    with pytest.raises(argparse.ArgumentTypeError, match="cannot create a file in '/proc'"):
        output_dir(text)
    with pytest.raises(argparse.ArgumentTypeError, match="cannot create a file in '/proc'"):
        output_file(".gif")(text + ".gif")


def test_output_dir_leaves_nothing_behind(tmp_path):
    from edgefollow.cli import output_dir

    assert output_dir(str(tmp_path / "new" / "folder")) == tmp_path / "new" / "folder"
    assert list(tmp_path.iterdir()) == []


@pytest.mark.skipif(not pathlib.Path("/proc/self").exists(), reason="needs Linux /proc")
def test_evaluate_out_proc_is_a_usage_error_before_any_job(capsys):
    from edgefollow.cli import main

    with pytest.raises(SystemExit) as exit_info:
        main(["evaluate", "--quick", "--out", "/proc/nope"])
    assert exit_info.value.code == 2
    assert "--out" in capsys.readouterr().err


# --------------------------------------------------------------------------- item 12: stability margins


def _stability_numbers(text):
    gm = float(re.search(r"gain margin ([0-9.]+)", text).group(1))
    limit = float(re.search(r"stable up to E = ([0-9.e+]+)", text).group(1))
    return gm, limit, "-> stable" in text


@pytest.mark.parametrize("name", ["standard", "fep", "fdp", "compliance"])
@pytest.mark.parametrize("factor", [0.25, 0.9, 1.1, 6.0])
def test_stability_margin_and_verdict_agree_on_both_sides_of_the_limit(name, factor):
    from edgefollow.baselines.commands import stability_report

    nominal_gm, limit, _ = _stability_numbers(stability_report(name, 13850.0))
    stiffness = factor * limit
    gm, same_limit, stable = _stability_numbers(stability_report(name, stiffness))
    assert same_limit == pytest.approx(limit, rel=1e-5)
    assert gm == pytest.approx(1.0 / factor, rel=1e-3)
    assert stable is (factor < 1.0) and (gm > 1.0) is stable
    assert nominal_gm == pytest.approx(limit / 13850.0, rel=1e-3)


def test_fdp_at_80000_n_m_is_unstable_with_its_real_limit():
    from edgefollow.baselines.commands import stability_report

    text = stability_report("fdp", 80000.0)
    gm, limit, stable = _stability_numbers(text)
    assert not stable and "UNSTABLE" in text and "phase margin: none" in text
    assert limit == pytest.approx(30501, abs=1.0) and gm == pytest.approx(30501 / 80000, rel=1e-3)


def test_stability_accepts_compliance_and_gives_the_readme_limits():
    import argparse

    from edgefollow.baselines import commands as baseline_commands

    parser = argparse.ArgumentParser()
    baseline_commands.register(parser.add_subparsers())
    args = parser.parse_args(["stability", "--controller", "compliance"])
    text = baseline_commands.stability_report(args.controller, 13850.0)
    _, limit, stable = _stability_numbers(text)
    assert stable and limit == pytest.approx(17760, rel=1e-3)  # README: 17,760 N/m exact
    assert float(re.search(r"up to E = ([0-9.]+) N/m \(sufficient", text).group(1)) == pytest.approx(17310, rel=1e-3)


# --------------------------------------------------------------------------- item 17: sysid printing


def test_sysid_prints_each_sign_once(monkeypatch, capsys, tmp_path):
    import argparse
    from types import SimpleNamespace

    from edgefollow.envs import commands as envs_commands

    identified = SimpleNamespace(
        paper_form=(0.003343, 20.7, -0.4, (0.281, 0.0349, -0.0058)), max_gain_error_db=0.1, max_phase_error_deg=0.2
    )
    monkeypatch.setattr(envs_commands, "identify", lambda backend, samples, seed: identified)
    monkeypatch.setattr(envs_commands, "bode_figure", lambda identified, path: None)
    args = argparse.Namespace(backend="model", samples=500, seed=0, out=tmp_path)
    assert envs_commands.run_sysid(args) == 0
    out = capsys.readouterr().out
    assert "- -" not in out and "+ -" not in out
    assert "(z^-1 + 20.7000 z^-2 - 0.4000 z^-3) / (1 - 0.2810 z^-1 - 0.0349 z^-2 + 0.0058 z^-3)" in out
    assert "(1 - 0.2810 z^-1 - 0.0349 z^-2 - 0.0863 z^-3)" in out  # eq. (15) as Yong prints it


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


# --------------------------------------------------------------------------- item 4: resumable evaluate


def test_an_interrupted_evaluate_resumes_without_recomputing_and_matches_an_uninterrupted_run(
    tmp_path, monkeypatch, capsys
):
    from edgefollow.evaluation import executors

    config = _small_config(tmp_path)
    reference = Counting()
    monkeypatch.setattr(executors, "run_job", reference)
    assert _evaluate("--config", config, "--out", str(tmp_path / "reference"), "--skip-figures") == 0
    total = len(reference.jobs)
    assert total > 6

    out = tmp_path / "resumed"
    interrupted = Counting(stop_after=5)
    monkeypatch.setattr(executors, "run_job", interrupted)
    capsys.readouterr()
    assert _evaluate("--config", config, "--out", str(out), "--skip-figures") == 130
    err = [line for line in capsys.readouterr().err.strip().splitlines() if not line.startswith("note:")]
    assert len(err) == 1 and "interrupted; 5 finished jobs kept in" in err[0] and "Traceback" not in err[0]
    assert len((out / executors.JOBS_FILE).read_text().splitlines()) == 5
    assert not (out / "leaderboard.csv").exists()

    resumed = Counting()
    monkeypatch.setattr(executors, "run_job", resumed)
    assert _evaluate("--config", config, "--out", str(out), "--skip-figures") == 0
    assert "resuming: 5 finished jobs" in capsys.readouterr().err
    assert len(resumed.jobs) == total - 5 and not set(resumed.jobs) & set(interrupted.jobs)
    assert _tables(out) == _tables(tmp_path / "reference")
    assert not (out / executors.JOBS_FILE).exists()  # a finished run leaves no cache to go stale


def test_no_resume_recomputes_and_another_config_does_not_reuse_jobs(tmp_path, monkeypatch):
    from edgefollow.evaluation import executors

    config, out = _small_config(tmp_path), tmp_path / "out"
    monkeypatch.setattr(executors, "run_job", Counting(stop_after=4))
    assert _evaluate("--config", config, "--out", str(out), "--skip-figures") == 130
    fresh = Counting()
    monkeypatch.setattr(executors, "run_job", fresh)
    assert _evaluate("--config", config, "--out", str(out), "--skip-figures", "--no-resume") == 0
    assert len(fresh.jobs) > 4 and not (out / executors.JOBS_FILE).exists()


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


# --------------------------------------------------------------------------- item 5: partial runs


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


# --------------------------------------------------------------------------- item 11: CLI checks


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


# --------------------------------------------------------------------------- item 14: progress


def test_every_progress_bar_has_a_fixed_total_and_ends_full(monkeypatch):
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
    config = load_config(pathlib.Path(_small_config(pathlib.Path(__import__("tempfile").mkdtemp()))))
    with executors.LocalExecutor(workers=1, progress=True) as executor:
        run_evaluation(config, executor)
    assert len(bars) >= 2 and bars[0].desc == "evaluate: sweeps and traces"
    assert bars[1].desc == "evaluate: speed search, round 1"
    assert all(len(bar.totals) == 1 and bar.n == bar.total for bar in bars)


# --------------------------------------------------------------------------- item 17: evaluate --help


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


# --------------------------------------------------------------------------- items 6 and 14: stiffness study


def _stiffness_study(*argv):
    import argparse

    from edgefollow.evaluation import stiffness_report

    parser = argparse.ArgumentParser()
    stiffness_report.register(parser.add_subparsers())
    return stiffness_report.run(parser.parse_args(["stiffness-study", *argv]))


def test_quick_stiffness_study_goes_to_results_quick_with_seeds_provenance_and_a_full_progress_bar(
    tmp_path, monkeypatch
):
    import csv

    import tqdm
    from edgefollow.evaluation.provenance import PROVENANCE_COLUMNS
    from edgefollow.evaluation.stiffness_report import QUICK_GRID_N_M

    bars = []
    real = tqdm.tqdm

    def recording(*args, **kwargs):
        bar = real(*args, **kwargs)
        bars.append(bar)
        return bar

    monkeypatch.setattr(tqdm, "tqdm", recording)
    monkeypatch.chdir(tmp_path)
    assert _stiffness_study("--quick", "--controllers", "standard") == 0
    assert not (tmp_path / "results" / "stiffness_study.csv").exists()  # the committed study is not touched
    with (tmp_path / "results" / "quick" / "stiffness_study.csv").open(newline="") as handle:
        rows = list(csv.DictReader(handle))
    assert len(rows) == len(QUICK_GRID_N_M)
    assert all(r["seeds"] == "0" and r["n_seeds"] == "1" for r in rows)
    assert all(re.fullmatch("[0-9a-f]{64}", r["config_sha256"]) and r["git_commit"] and r["date_utc"] for r in rows)
    assert set(PROVENANCE_COLUMNS) <= set(rows[0])
    (bar,) = bars
    assert bar.total == len(QUICK_GRID_N_M) and bar.n == bar.total


def test_the_study_hash_follows_what_decides_the_numbers():
    from edgefollow.evaluation.stiffness_report import study_config, study_sha256

    base = study_sha256(study_config(("standard",), (13850.0,), (0,), True))
    assert base == study_sha256(study_config(("standard",), (13850.0,), (0,), True))
    assert base != study_sha256(study_config(("standard",), (13850.0,), (0, 1), True))
    assert base != study_sha256(study_config(("standard",), (13850.0, 30000.0), (0,), True))
