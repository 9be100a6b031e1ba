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
    from edgefollow.envs.contact import ContactLaw
    from edgefollow.envs.tasks import make_contour
    law, curved, step = ContactLaw(), make_contour("curved", None, {}), make_contour("step", None, {})
    fx, fy, _ = law.force(curved, 0.03, -0.0045, 0.01, 0.0, 0)
    law.force(step, 0.03, -0.0045, 0.01, 0.0, 0)  # a second contour, the same compiled kernels
print(json.dumps([str(w.message) for w in seen if "disk cache is unusable" in str(w.message)] + [fy]))
"""


def _run(prelude: str, env: dict[str, str]) -> list:
    code = STEP.replace("{prelude}", prelude or "pass")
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
    *warned, fy = _run("", {**base_env, "NUMBA_CACHE_DIR": str(blocker / "cache")})
    assert len(warned) == 1 and "NUMBA_CACHE_DIR" in warned[0]
    assert fy == pytest.approx(-13850.0 * 0.0005)  # 0.5 mm into the lead-in face (normal -y)


def test_no_cache_locator_compiles_in_memory_with_one_warning(base_env) -> None:
    prelude = "import numba.core.caching as c; c.CacheImpl._locator_classes = []"
    *warned, fy = _run(prelude, base_env)
    assert len(warned) == 1 and "no locator" in warned[0]
    assert fy == pytest.approx(-13850.0 * 0.0005)


def test_a_writable_cache_dir_is_used_without_warning(tmp_path: pathlib.Path, base_env) -> None:
    *warned, _ = _run("", {**base_env, "NUMBA_CACHE_DIR": str(tmp_path / "cache")})
    assert warned == []
    assert list((tmp_path / "cache").rglob("*.nbi"))  # the kernels' index files were written


def test_cached_kernels_are_stamped_with_every_kernel_source(tmp_path: pathlib.Path, base_env) -> None:
    """A kernel compiled into another (step_kernel -> kernels) must not outlive a change of the callee's file."""
    import pickle

    from edgefollow.envs import jit

    _run("", {**base_env, "NUMBA_CACHE_DIR": str(tmp_path / "cache")})
    indexes = list((tmp_path / "cache").rglob("*.nbi"))
    assert indexes
    for index in indexes:
        with index.open("rb") as handle:
            pickle.load(handle)  # numba's format version
            stamp, _ = pickle.loads(handle.read())
        assert stamp == ("edgefollow", jit._sources_digest())


def test_the_sources_digest_follows_every_envs_module(tmp_path: pathlib.Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from edgefollow.envs import jit

    for name in ("kernels.py", "step_kernel.py"):
        (tmp_path / name).write_text("x = 1\n")
    monkeypatch.setattr(jit, "__file__", str(tmp_path / "jit.py"))
    before = jit._sources_digest()
    (tmp_path / "kernels.py").write_text("x = 2\n")
    assert jit._sources_digest() != before
