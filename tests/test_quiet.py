"""PyBullet's native banners are silenced, and nothing else printed is lost."""

from __future__ import annotations

import subprocess
import sys

SCRIPT = """
import sys
print("before", flush=True)
import edgefollow, gymnasium as gym
env = gym.make("EdgeFollow/Curved-v0", backend="pybullet")
env.reset(seed=0)
env.step(env.action_space.sample())
env.close()
print("after")
print("to stderr", file=sys.stderr)
"""


def test_pybullet_banners_are_silenced_and_other_output_kept() -> None:
    done = subprocess.run([sys.executable, "-c", SCRIPT], capture_output=True, text=True, timeout=120, check=True)
    for banner in ("argv[0]", "build time", "switched solver", "Constraint Solver"):
        assert banner not in done.stdout and banner not in done.stderr
    assert done.stdout.split() == ["before", "after"]
    assert "to stderr" in done.stderr


def test_without_the_silencer_pybullet_prints_its_banner() -> None:
    """The test above can fail: PyBullet really prints these lines on this machine."""
    script = "import pybullet as p; p.connect(p.DIRECT)"
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=60, check=True)
    assert "build time" in done.stdout + done.stderr
