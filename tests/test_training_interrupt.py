"""Ctrl-C during PyBullet training in subprocesses: exit 130 with the resume line, workers gone, no temp folders.

A terminal's Ctrl-C sends SIGINT to the whole process group (the trainer, the forkserver and the env
workers); ``kill -INT PID`` sends it to the trainer only. Both run ``edgefollow train`` in a subprocess
of its own session, wait until an evaluation has run, send the signal and check what is left.
"""

from __future__ import annotations

import os
import pathlib
import signal
import subprocess
import sys
import time

import pytest
import yaml

REPO = pathlib.Path(__file__).resolve().parents[1]
#: PyBullet in two worker processes, a tiny network, an evaluation (model backend) every 64 env steps.
CONFIG = {
    "env_id": "EdgeFollow/Random-v0",
    "env_kwargs": {"backend": "pybullet", "tangential_speed_range": [0.015, 0.05]},
    "n_envs": 2,
    "vec_env": "subproc",
    "n_timesteps": 1_000_000,
    "policy_kwargs": {"net_arch": [8]},
    "hyperparams": {"n_steps": 32, "batch_size": 64, "n_epochs": 1},
    "eval_env_kwargs": {"backend": "model", "tangential_speed": 0.05},
    "eval_freq": 64,
    "n_eval_episodes": 1,
    "checkpoint_freq": 0,
    "progress_bar": False,
    "tensorboard": False,
}
#: Seconds to wait for the first evaluation (start-up imports torch and PyBullet in each worker).
START_TIMEOUT_S = 240.0
#: Seconds the trainer may take from SIGINT to its exit.
EXIT_TIMEOUT_S = 60.0  # generous: a loaded 2-core machine saves the checkpoint and stops the workers slowly


def _descendants(pid: int) -> set[int]:
    """Every process below ``pid`` (the forkserver and the env workers it forked), from /proc."""
    children: dict[int, list[int]] = {}
    for stat in pathlib.Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        children.setdefault(int(fields[1]), []).append(int(stat.parent.name))
    found, todo = set(), [pid]
    while todo:
        for child in children.get(todo.pop(), []):
            found.add(child)
            todo.append(child)
    return found


def _alive(pid: int) -> bool:
    try:
        return "Z" not in pathlib.Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False


@pytest.mark.skipif(not pathlib.Path("/proc").is_dir(), reason="reads the process tree from /proc")
@pytest.mark.parametrize("to_group", [True, False], ids=["process-group", "trainer-only"])
def test_ctrl_c_during_subprocess_training_exits_cleanly(tmp_path: pathlib.Path, to_group: bool) -> None:
    config, run, temp = tmp_path / "pybullet.yaml", tmp_path / "run", tmp_path / "tmp"
    config.write_text(yaml.safe_dump(CONFIG))
    temp.mkdir()
    env = {**os.environ, "PYTHONPATH": str(REPO), "TMPDIR": str(temp)}
    command = [sys.executable, "-m", "edgefollow", "train", "--config", str(config), "--out", str(run)]
    trainer = subprocess.Popen(
        command, env=env, cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True
    )
    try:
        deadline = time.monotonic() + START_TIMEOUT_S
        while not (run / "eval" / "evaluations.npz").is_file():
            assert trainer.poll() is None, trainer.communicate()[1].decode()
            assert time.monotonic() < deadline, "no evaluation ran"
            time.sleep(0.2)
        workers = _descendants(trainer.pid)
        assert len(workers) >= 2  # the forkserver and the env workers
        if to_group:
            os.killpg(trainer.pid, signal.SIGINT)
        else:
            os.kill(trainer.pid, signal.SIGINT)
        _, err = trainer.communicate(timeout=EXIT_TIMEOUT_S)
    finally:
        if trainer.poll() is None:
            os.killpg(trainer.pid, signal.SIGKILL)
            trainer.wait()
    stderr = err.decode()
    assert trainer.returncode == 130, stderr
    assert f"(continue with --resume {run})" in stderr and "Traceback" not in stderr, stderr
    assert list((run / "checkpoints").glob("interrupted_*_steps.zip"))
    deadline = time.monotonic() + 5.0
    while any(_alive(pid) for pid in workers) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not [pid for pid in workers if _alive(pid)]
    assert not list(temp.glob("pymp-*"))
