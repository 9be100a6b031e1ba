"""The built wheel installs and works outside the checkout: ids, a zoo agent, the configs, the commands.

Slow (it builds the wheel and makes a venv): ``python -m pytest -m slow tests/test_wheel.py``; ``.ci/run`` runs it.
"""

import pathlib
import subprocess
import sys
import zipfile

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]

CHECK = """
import gymnasium as gym, numpy as np, edgefollow
from edgefollow.baselines import make_controller
from edgefollow.evaluation.studies.tune_space import DEFAULT_SPACE
assert "site-packages" in edgefollow.__file__, edgefollow.__file__
env = gym.make("EdgeFollow/Curved-v0", backend="model")
obs, _ = env.reset(seed=0)
action, _ = make_controller("ppo@1", env).predict(obs)
obs, reward, *_ = env.step(action)
assert np.isfinite(reward) and action.shape == (1,)
assert DEFAULT_SPACE.is_file(), DEFAULT_SPACE
print("ok")
"""


def _run(args: list[str], cwd: pathlib.Path) -> str:
    done = subprocess.run(args, cwd=cwd, capture_output=True, text=True, timeout=900)
    assert done.returncode == 0, f"{args}: {done.stdout[-2000:]}\n{done.stderr[-4000:]}"
    return done.stdout + done.stderr


@pytest.fixture(scope="module")
def wheel(tmp_path_factory: pytest.TempPathFactory) -> pathlib.Path:
    out = tmp_path_factory.mktemp("dist")
    log = _run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-w", str(out), str(ROOT)], ROOT)
    assert "SetuptoolsDeprecationWarning" not in log and "is absent from the `packages`" not in log, log
    (built,) = out.glob("edgefollow-*.whl")
    return built


@pytest.mark.slow
def test_the_wheel_holds_the_package_the_zoo_and_the_configs_and_nothing_else(wheel: pathlib.Path) -> None:
    names = zipfile.ZipFile(wheel).namelist()
    top = {name.split("/")[1] for name in names if name.startswith("edgefollow/") and name.count("/") > 1}
    assert top == {"envs", "baselines", "agents", "evaluation", "configs"}
    assert "edgefollow/configs/tuning/ppo_space.yaml" in names
    assert any(name.startswith("edgefollow/agents/zoo/ppo/seed1/") for name in names)
    assert not any(part in name for name in names for part in ("/tests/", "/benchmarks/", "/docs/"))


@pytest.mark.slow
def test_the_installed_wheel_works_outside_the_checkout(wheel: pathlib.Path, tmp_path: pathlib.Path) -> None:
    venv = tmp_path / "venv"
    _run([sys.executable, "-m", "venv", "--system-site-packages", str(venv)], tmp_path)
    python = venv / "bin" / "python"
    _run([str(python), "-m", "pip", "install", "--no-deps", "--quiet", str(wheel)], tmp_path)
    assert _run([str(python), "-c", CHECK], tmp_path).strip().endswith("ok")
    assert "--trials" in _run([str(venv / "bin" / "edgefollow"), "tune", "--help"], tmp_path)


@pytest.mark.parametrize("folder", ["tests", "benchmarks", "docs", "results"])
def test_the_checkout_s_other_folders_are_not_subpackages(folder: str) -> None:
    import importlib

    with pytest.raises(ModuleNotFoundError):
        importlib.import_module(f"edgefollow.{folder}")
