"""The kernels' disk cache (envs/jit.py): unusable, they are compiled in memory with one warning, never a crash."""

from __future__ import annotations

import json
import pathlib
import subprocess
import sys

import pytest

STEP = """
import json, warnings
warnings.simplefilter("always")
with warnings.catch_warnings(record=True) as seen:
    {prelude}
    import edgefollow, gymnasium as gym
    e = gym.make("EdgeFollow/Curved-v0")
    e.reset(seed=0)
    _, reward, *_ = e.step(e.action_space.sample())
    e2 = gym.make("EdgeFollow/Step-v0", backend="model")
    e2.reset(seed=1)
    e2.step(e2.action_space.sample())
print(json.dumps([str(w.message) for w in seen if "disk cache is unusable" in str(w.message)] + [reward]))
"""


def _run(prelude: str, env: dict[str, str]) -> list:
    code = STEP.format(prelude=prelude or "pass")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=600)
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout.strip().splitlines()[-1])


@pytest.fixture
def base_env(monkeypatch: pytest.MonkeyPatch) -> dict[str, str]:
    import os

    return {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}


def test_an_unwritable_cache_dir_compiles_in_memory_with_one_warning(tmp_path: pathlib.Path, base_env) -> None:
    blocker = tmp_path / "a_file"
    blocker.write_text("not a folder")
    *warned, reward = _run("", {**base_env, "NUMBA_CACHE_DIR": str(blocker / "cache")})
    assert len(warned) == 1 and "NUMBA_CACHE_DIR" in warned[0]
    assert 0.0 <= reward <= 1.0


def test_no_cache_locator_compiles_in_memory_with_one_warning(base_env) -> None:
    prelude = "import numba.core.caching as c; c.CacheImpl._locator_classes = []"
    *warned, reward = _run(prelude, base_env)
    assert len(warned) == 1 and "no locator" in warned[0]
    assert 0.0 <= reward <= 1.0


def test_a_writable_cache_dir_is_used_without_warning(tmp_path: pathlib.Path, base_env) -> None:
    *warned, _ = _run("", {**base_env, "NUMBA_CACHE_DIR": str(tmp_path / "cache")})
    assert warned == []
    assert list((tmp_path / "cache").rglob("*.nbi"))  # the kernels' index files were written
