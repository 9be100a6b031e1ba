"""Atomic writes and writable output folders: no partial file, the previous file kept on a failure."""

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
#: Writers that need not go through the atomic helper, and why.
NOT_YET_ATOMIC = {
    "envs/puma560.py",  # a URDF cache in the temp folder, already written with mkstemp + os.replace
}


# --------------------------------------------------------------------------- atomic writes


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
        path: hits
        for path in sources
        if path not in NOT_YET_ATOMIC and path != "edgefollow/atomic.py"
        if (hits := _writer_lines(path))
    }
    assert offenders == {}


# --------------------------------------------------------------------------- --out is really writable


@pytest.mark.skipif(not pathlib.Path("/proc/self").exists(), reason="needs Linux /proc")
@pytest.mark.parametrize("text", ["/proc/nope", "/proc/nope/deeper"])
def test_output_dir_rejects_a_folder_where_no_file_can_be_created(text):
    import argparse

    from edgefollow.arguments import output_dir, output_file

    with pytest.raises(argparse.ArgumentTypeError, match="cannot create a file in '/proc'"):
        output_dir(text)
    with pytest.raises(argparse.ArgumentTypeError, match="cannot create a file in '/proc'"):
        output_file(".gif")(text + ".gif")


def test_output_dir_leaves_nothing_behind(tmp_path):
    from edgefollow.arguments import output_dir

    assert output_dir(str(tmp_path / "new" / "folder")) == tmp_path / "new" / "folder"
    assert list(tmp_path.iterdir()) == []


@pytest.mark.skipif(not pathlib.Path("/proc/self").exists(), reason="needs Linux /proc")
def test_evaluate_out_proc_is_a_usage_error_before_any_job(capsys):
    from edgefollow.cli import main

    with pytest.raises(SystemExit) as exit_info:
        main(["evaluate", "--quick", "--out", "/proc/nope"])
    assert exit_info.value.code == 2
    assert "--out" in capsys.readouterr().err
