"""The command line's start-up: parsing imports no heavy library, every command parses its own arguments,
and the installed package wins over a clone folder named ``edgefollow``."""

from __future__ import annotations

import os
import pathlib
import subprocess
import sys

import pytest

from edgefollow import cli
from edgefollow.cli import build_parser, main

REPO = pathlib.Path(__file__).resolve().parents[1]
#: Libraries that parsing the command line must not import (seconds of start-up).
HEAVY = ("torch", "stable_baselines3", "matplotlib", "pybullet")


# ------------------------------------------------------- a fast command line
def _run_cli(argv: list[str], cwd: pathlib.Path) -> tuple[int, list[str]]:
    """``main(argv)`` in a fresh interpreter: its exit code and the heavy libraries it left imported."""
    code = (
        "import sys\nfrom edgefollow.cli import main\n"
        f"try:\n    code = main({argv!r})\nexcept SystemExit as exc:\n    code = exc.code\n"
        f"print('exit', code, *(name for name in {HEAVY + ('control', 'scipy')!r} if name in sys.modules))"
    )
    done = subprocess.run([sys.executable, "-c", code], cwd=cwd, capture_output=True, text=True, check=True)
    _, exit_code, *imported = done.stdout.splitlines()[-1].split()
    return int(exit_code), imported


@pytest.mark.parametrize(
    ("argv", "allowed"),
    [
        (["--help"], ()),
        (["--version"], ()),
        ([], ()),
        (["evalute"], ()),  # a usage error: unknown command
        (["train", "--help"], ()),
        (["train", "--config", "x.yaml", "--out", "{blocked}"], ()),  # a usage error
        (["sysid", "--samples", "5"], ("scipy",)),
        *(([name, "--help"], ()) for name in ("evaluate", "design", "stability", "render", "stiffness-study")),
    ],
)
def test_parsing_the_command_line_imports_no_heavy_library(
    argv: list[str], allowed: tuple[str, ...], tmp_path: pathlib.Path
) -> None:
    (tmp_path / "file").write_text("x")
    argv = [arg.format(blocked=tmp_path / "file" / "out") for arg in argv]
    assert [name for name in _run_cli(argv, tmp_path)[1] if name not in allowed] == []


@pytest.mark.parametrize(
    "argv",
    [
        ["evaluate", "--workers", "0"],
        ["evaluate", "--controllers", "nosuch"],  # checked after parsing, against the registry
        ["design", "--preview-steps", "-1"],
        ["stability", "--stiffness", "-5"],
        ["render", "--speed", "0.9"],  # --controller is required
        ["render", "--controller", "fdp", "--speed", "0.9"],  # checked after parsing, by EnvConfig
        ["stiffness-study", "--out", "{blocked}"],
        ["stiffness-study", "--controllers", "nosuch"],  # checked after parsing
    ],
)
def test_a_usage_error_of_a_heavy_command_exits_2_before_importing_a_heavy_library(
    argv: list[str], tmp_path: pathlib.Path
) -> None:
    """The commands that run python-control, SciPy, PyBullet, torch or matplotlib import none to reject input."""
    (tmp_path / "file").write_text("x")
    argv = [arg.format(blocked=tmp_path / "file" / "out") for arg in argv]
    assert _run_cli(argv, tmp_path) == (2, [])


@pytest.mark.parametrize("name", list(cli.COMMANDS))
def test_every_command_parses_its_own_arguments(name: str, capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exit_info:
        main([name, "--help"])
    assert exit_info.value.code == 0 and capsys.readouterr().out.startswith(f"usage: edgefollow {name} ")


def test_the_help_lists_every_command_as_its_module_does() -> None:
    assert build_parser(()).format_help() == build_parser().format_help()
    assert cli.requested_command(["--help"]) is None and cli.requested_command(["train", "--help"]) == "train"
    assert cli.requested_command(["evalute"]) is None and set(cli.COMMANDS) >= {"evaluate", "train", "design"}


# ------------------------------------------ a clone folder named edgefollow
def test_the_installed_package_wins_over_a_clone_folder_named_edgefollow(tmp_path: pathlib.Path) -> None:
    """Python started above a clone named ``edgefollow`` imports the package, not the folder."""
    (tmp_path / "edgefollow").symlink_to(REPO, target_is_directory=True)
    code = (
        "import pathlib, edgefollow, gymnasium as gym\n"
        "print(pathlib.Path(edgefollow.__file__).resolve())\n"
        "gym.make('EdgeFollow/Curved-v0', backend='model').reset(seed=0)\n"
    )
    env = {key: value for key, value in os.environ.items() if key != "PYTHONPATH"}
    done = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, env=env)
    assert done.returncode == 0, (
        f"{done.stderr[-600:]}\n(an editable install made before setup.cfg's editable mode 'strict' loses to the "
        "folder: reinstall with pip install -e .)"
    )
    assert done.stdout.splitlines()[-1] == str(REPO / "edgefollow" / "__init__.py")
