"""The kernels' exactness baseline: trace hashes of every backend recorded before the compiled kernel.

``tests/data/kernel_trace_hashes.json`` was recorded before any kernel existed (the NumPy bank, the Python
contact law and its fast paths; its ``_about`` names the revision) by
``python -m tests.test_kernel_hashes --record``: the contact forces and rewards enter the hash as float64,
the observations as float32. The kernels reproduce every single-env (model backend) and
PyBullet hash bit for bit. The batched backend's were re-recorded with the kernels
(``--record-batched``): it now runs the single env's kernels per env, and is equal to the single env bit for
bit (``tests/test_vector.py``), where the former NumPy bank did the law's arithmetic in another order (unit
stiffness scaled afterwards, arc normals as d / |d| rather than (cos, sin), NumPy's summation order and
libm's hypot). Its forces differed by at most 1.9e-13 N per evaluation (``benchmarks/compare_traces.py``'s
note) and its rollouts here by at most 1.6e-12 N after 300 closed-loop steps, every episode ending alike.
They were re-recorded once more when the batched step became the single env's compiled step
(``envs/step_kernel.py``): its reward is now ``math.exp`` (libm) like the single env's, where NumPy's own
``exp`` differed by at most 5.6e-17; the observations, forces and episode ends were identical
(``benchmarks/compare_traces.py`` against the revision before that change; docs/performance.md, Exactness).
"""

from __future__ import annotations

import hashlib
import json
import pathlib
import sys

import gymnasium as gym
import numpy as np
import pytest
from edgefollow.baselines import make_controller

DATA = pathlib.Path(__file__).parent / "data" / "kernel_trace_hashes.json"
TASKS = ("Straight", "Step", "Curved", "Random")
CONTROLLERS = ("standard", "fep", "fdp")
MODELS = ("geometry", "path")
#: (backend, speed m/s or None for the batched draw, steps cap)
RUNS = (("model", 0.02, 10000), ("model", 0.06, 10000), ("pybullet", 0.02, 250), ("batched", None, 300))
BATCH = 16
BATCH_SPEEDS_M_S = (0.015, 0.12)


def keys() -> list[str]:
    return [
        f"{task}/{ctrl}/{model}/{backend}/{speed}"
        for backend, speed, _ in RUNS
        for task in TASKS
        for ctrl in CONTROLLERS
        for model in MODELS
    ]


def trace_hash(key: str) -> str:
    """The sha256[:16] of one rollout (see the module docstring)."""
    task, ctrl, model, backend, speed = key.split("/")
    cap = {(b, str(s)): c for b, s, c in RUNS}[(backend, speed)]
    digest = hashlib.sha256()
    if backend == "batched":
        env = gym.make_vec(
            f"EdgeFollow/{task}-v0",
            num_envs=BATCH,
            backend="model",
            tangential_speed_range=BATCH_SPEEDS_M_S,
            preview_model=model,
        )
        policy = make_controller(ctrl, env)
        obs, _ = env.reset(seed=5)
        digest.update(obs.tobytes())
        for _ in range(cap):
            obs, reward, terminated, truncated, info = env.step(policy.predict(obs)[0])
            for a in (obs, reward, info["contact_force"], terminated, truncated):
                digest.update(np.ascontiguousarray(a).tobytes())
    else:
        env = gym.make(f"EdgeFollow/{task}-v0", backend=backend, tangential_speed=float(speed), preview_model=model)
        policy = make_controller(ctrl, env)
        obs, _ = env.reset(seed=3)
        digest.update(obs.tobytes())
        for _ in range(cap):
            obs, reward, terminated, truncated, info = env.step(policy.predict(obs)[0])
            digest.update(obs.tobytes())
            digest.update(np.array([reward, info["contact_force"], terminated, truncated], dtype=np.float64).tobytes())
            if terminated or truncated:
                break
    env.close()
    return digest.hexdigest()[:16]


RECORDED = json.loads(DATA.read_text()) if DATA.exists() else {}


@pytest.mark.parametrize("key", keys())
def test_kernel_reproduces_the_traces_recorded_before_it(key: str) -> None:
    assert trace_hash(key) == RECORDED[key]


if __name__ == "__main__" and sys.argv[1:] == ["--record"]:
    recorded = {"_about": "sha256[:16] of rollouts, the exactness baseline recorded before the compiled kernel"}
    recorded |= {key: trace_hash(key) for key in keys()}
    DATA.write_text(json.dumps(recorded, indent=1) + "\n")
    print(len(recorded) - 1, "hashes")
elif __name__ == "__main__" and sys.argv[1:] == ["--record-batched"]:
    recorded = dict(RECORDED)
    note = "; the batched entries re-recorded with the kernels (see tests/test_kernel_hashes.py)"
    recorded["_about"] = recorded["_about"].split(note)[0] + note
    recorded |= {key: trace_hash(key) for key in keys() if "/batched/" in key}
    DATA.write_text(json.dumps(recorded, indent=1) + "\n")
