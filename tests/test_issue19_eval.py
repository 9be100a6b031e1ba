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
    "agents/artifacts.py",
    "agents/train.py",
    "agents/zoo.py",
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
