import ctypes.util
import os
import pathlib
import shutil
import subprocess
import sys
from collections.abc import Iterator

import gymnasium as gym
import numpy as np
import pytest
from edgefollow.envs.edge_env import EdgeFollowEnv
from PIL import Image

from edgefollow.cli import main


@pytest.mark.parametrize("backend", ["model", pytest.param("pybullet", marks=pytest.mark.slow)])
def test_render_gif(tmp_path, backend, capsys):
    out = tmp_path / "run.gif"
    args = [
        "render",
        "--controller",
        "standard",
        "--task",
        "straight",
        "--backend",
        backend,
        "--speed",
        "0.03",
        "--out",
        str(out),
    ]
    assert main(args) == 0
    assert "success" in capsys.readouterr().out
    with Image.open(out) as gif:
        assert gif.n_frames > 3


def test_render_unknown_controller(tmp_path, capsys):
    out = tmp_path / "x.gif"
    assert main(["render", "--controller", "fepp", "--backend", "model", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "controller: expected one of" in err and "Did you mean 'fep'" in err
    assert not out.exists()


# ---------------------------------------------------------------- render modes of the env
STRAIGHT_ID = "EdgeFollow/Straight-v0"
STEPS = 8
GUI_TIMEOUT_S = 120.0
linux_only = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="the display check is for X11 (Linux)")


def _trace(env: gym.Env, steps: int = STEPS) -> list[tuple]:
    """(tool position m, measured force N) over ``steps`` periods of a constant push from reset(seed=0)."""
    _, info = env.reset(seed=0)
    trace = [(info["tool_position"], info["contact_force"])]
    for _ in range(steps):
        info = env.step(np.full(1, 0.05, dtype=np.float32))[4]
        trace.append((info["tool_position"], info["contact_force"]))
    return trace


def test_render_modes_are_declared_and_others_are_a_clear_error() -> None:
    assert EdgeFollowEnv.metadata["render_modes"] == ["human", "rgb_array"]
    with pytest.raises(ValueError, match=r"render_mode: expected None, 'human' or 'rgb_array', got 'ansi'"):
        EdgeFollowEnv(backend="model", render_mode="ansi")


def test_model_backend_human_mode_warns_and_shows_nothing() -> None:
    with pytest.warns(UserWarning, match="the model backend has no window"):
        env = gym.make(STRAIGHT_ID, backend="model", render_mode="human")
    assert _trace(env) == _trace(gym.make(STRAIGHT_ID, backend="model"))  # bit for bit
    assert env.render() is None
    env.close()


@linux_only
@pytest.mark.parametrize(("display", "reason"), [(None, "DISPLAY is not set"), (":4321", "cannot connect to the X")])
def test_human_mode_without_a_display_warns_and_runs_headless(monkeypatch, display: str | None, reason: str) -> None:
    # PyBullet's own GUI connect would print "cannot connect to X server" and exit the process.
    if display is None:
        monkeypatch.delenv("DISPLAY", raising=False)
    elif ctypes.util.find_library("X11") is None:
        pytest.skip("libX11 is not installed: the X server cannot be probed")
    else:
        monkeypatch.setenv("DISPLAY", display)
    with pytest.warns(UserWarning, match=f"PyBullet GUI cannot open \\({reason}.*running headless"):
        env = gym.make(STRAIGHT_ID, backend="pybullet", render_mode="human")
    plain = gym.make(STRAIGHT_ID, backend="pybullet")
    try:
        assert not env.unwrapped.backend.gui
        assert _trace(env) == _trace(plain)  # bit for bit
        assert env.render() is None  # Gymnasium's human mode
    finally:
        env.close()
        plain.close()


@pytest.fixture
def xvfb_display() -> Iterator[str]:
    """A fresh virtual X server (Xvfb on a free display number); yields its DISPLAY."""
    if shutil.which("Xvfb") is None:
        pytest.skip("Xvfb is not installed (apt-get install xvfb): the GUI test needs an X server")
    read_fd, write_fd = os.pipe()
    server = subprocess.Popen(
        ["Xvfb", "-displayfd", str(write_fd), "-screen", "0", "1024x768x24", "-nolisten", "tcp"],
        pass_fds=(write_fd,),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    os.close(write_fd)
    try:
        with os.fdopen(read_fd) as numbers:  # Xvfb writes the display number when it is ready
            number = numbers.readline().strip()
        if not number:
            pytest.fail(f"Xvfb did not start (exit code {server.poll()})")
        yield f":{number}"
    finally:
        server.terminate()
        server.wait(timeout=10)


GUI_SCRIPT = """
import warnings
import gymnasium as gym
import numpy as np
import edgefollow
from edgefollow.envs import bullet
from tests.test_render import STRAIGHT_ID, _trace

warnings.filterwarnings("error", message="render")  # the GUI must open, not fall back
env = gym.make(STRAIGHT_ID, backend="pybullet", render_mode="human")
backend = env.unwrapped.backend
assert backend.gui and backend._c.getConnectionInfo()["connectionMethod"] == bullet.p.GUI
plain = gym.make(STRAIGHT_ID, backend="pybullet")
assert _trace(env) == _trace(plain), "the GUI changed the motion"
assert env.render() is None
camera = backend._c.getDebugVisualizerCamera()
assert np.allclose(camera[11], backend._state[0], atol=1e-6), "the camera does not follow the tool"
assert camera[8] == bullet.CAMERA["yaw"] and min(backend._gui_items.values()) >= 0, "no force line or value"
warnings.resetwarnings()
with warnings.catch_warnings(record=True) as caught:
    warnings.simplefilter("always")
    second = gym.make(STRAIGHT_ID, backend="pybullet", render_mode="human")  # PyBullet allows one GUI
assert not second.unwrapped.backend.gui and "another PyBullet GUI" in str(caught[-1].message)
second.close()
env.close()
plain.close()
print("GUI OK")
"""


@linux_only
def test_human_mode_opens_the_pybullet_gui_under_xvfb(xvfb_display: str) -> None:
    result = subprocess.run(
        [sys.executable, "-c", GUI_SCRIPT],
        cwd=pathlib.Path(__file__).parents[1],  # for ``tests.test_render``
        env={**os.environ, "DISPLAY": xvfb_display},
        capture_output=True,
        text=True,
        timeout=GUI_TIMEOUT_S,
    )
    assert result.returncode == 0 and "GUI OK" in result.stdout, result.stderr[-3000:]
