"""Command-line arguments: the shared argparse types, and every subcommand's usage errors (exit code 2).

Bad arguments are rejected before a run starts, so that no command runs for minutes and then fails to
save (or crashes in NumPy or gymnasium with a traceback).
"""

from __future__ import annotations

import argparse
import os
import pathlib

import pytest

from edgefollow.arguments import int_at_least, output_dir, output_file
from edgefollow.cli import main

CONFIG = str(pathlib.Path(__file__).resolve().parent.parent / "configs" / "agents" / "ppo.yaml")


def test_int_at_least() -> None:
    seed = int_at_least(0, "seed")
    assert seed("0") == 0 and seed("17") == 17
    with pytest.raises(argparse.ArgumentTypeError, match=r"expected an integer seed >= 0, got -1"):
        seed("-1")
    with pytest.raises(argparse.ArgumentTypeError, match=r"expected an integer seed >= 0, got '1.5'"):
        seed("1.5")


def test_output_dir(tmp_path: pathlib.Path) -> None:
    assert output_dir(str(tmp_path / "new" / "deeper")) == tmp_path / "new" / "deeper"  # can be created
    assert output_dir(str(tmp_path)) == tmp_path
    (tmp_path / "file").write_text("x")
    with pytest.raises(argparse.ArgumentTypeError, match=r"\(it is a file\)"):
        output_dir(str(tmp_path / "file"))
    with pytest.raises(argparse.ArgumentTypeError, match=r"file' is not a folder"):
        output_dir(str(tmp_path / "file" / "below"))
    assert not (tmp_path / "new").exists()  # checking creates nothing


@pytest.mark.skipif(os.geteuid() == 0, reason="root may write anywhere")
def test_output_dir_not_writable(tmp_path: pathlib.Path) -> None:
    locked = tmp_path / "locked"
    locked.mkdir(mode=0o500)
    with pytest.raises(argparse.ArgumentTypeError, match="is not writable"):
        output_dir(str(locked / "out"))


def test_output_file(tmp_path: pathlib.Path) -> None:
    gif = output_file(".gif")
    assert gif(str(tmp_path / "a" / "run.GIF")) == tmp_path / "a" / "run.GIF"
    with pytest.raises(argparse.ArgumentTypeError, match=r"expected a \.gif file, got"):
        gif(str(tmp_path / "run.png"))
    (tmp_path / "folder.gif").mkdir()
    with pytest.raises(argparse.ArgumentTypeError, match=r"\(it is a folder\)"):
        gif(str(tmp_path / "folder.gif"))
    assert output_file(".png", ".svg")(str(tmp_path / "x.svg")).name == "x.svg"


BLOCKED = "{tmp}/file/out"  # below a file: cannot be created


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["sysid", "--samples", "50"], "argument --samples: expected an integer number of control periods >= 100"),
        (["sysid", "--seed", "-2"], "argument --seed: expected an integer seed >= 0, got -2"),
        (["sysid", "--out", BLOCKED], "argument --out: expected a folder that can be written"),
        (["sysid", "--out", BLOCKED + ".png"], "argument --out: expected a file that can be written"),
        (["render", "--controller", "fep", "--out", "{tmp}/run.txt"], "argument --out: expected a .gif file"),
        (["render", "--controller", "fep", "--out", BLOCKED + ".gif"], "expected a file that can be written"),
        (["render", "--controller", "fep", "--seed", "-1"], "argument --seed: expected an integer seed >= 0"),
        (["evaluate", "--workers", "0"], "argument --workers: expected an integer number of worker processes >= 1"),
        (["evaluate", "--out", BLOCKED], "argument --out: expected a folder that can be written"),
        (["stiffness-study", "--out", BLOCKED], "argument --out: expected a folder that can be written"),
        (["design", "--controller", "fep", "--out", BLOCKED], "argument --out: expected a folder that can be written"),
        (["train", "--config", CONFIG, "--out", BLOCKED], "argument --out: expected a folder that can be written"),
    ],
)
def test_bad_arguments_are_usage_errors(argv: list[str], message: str, tmp_path: pathlib.Path, capsys) -> None:
    (tmp_path / "file").write_text("x")
    with pytest.raises(SystemExit) as exit_info:
        main([a.format(tmp=tmp_path) for a in argv])
    assert exit_info.value.code == 2
    assert message in capsys.readouterr().err


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["render", "--controller", "fep", "--backend", "model", "--speed", "-1"], "tangential_speed: expected"),
        (["render", "--controller", "fep", "--backend", "model", "--speed", "0.9"], "in [0.0001, 0.5] m/s"),
        (["evaluate", "--quick", "--seeds", "3-1"], "--seeds: expected ranges low-high with low <= high"),
        (["stiffness-study", "--quick", "--controllers", "standrad"], "Did you mean 'standard'"),
        (["train", "--config", CONFIG, "--resume", "{tmp}/none.zip"], "resume: no checkpoint at"),
        (["train", "--config", CONFIG, "--resume", "{tmp}"], "resume: no model"),
    ],
)
def test_bad_values_stop_before_the_run(argv: list[str], message: str, tmp_path: pathlib.Path, capsys) -> None:
    out = tmp_path / "out"
    extra = ["--out", str(out / "run.gif" if argv[0] == "render" else out)]
    assert main([a.format(tmp=tmp_path) for a in argv] + extra) == 2
    assert message in capsys.readouterr().err
    assert not out.exists()  # nothing was run or written
