"""How far the batched backend's traces moved from a git revision's (the kernels' exactness record).

    python benchmarks/compare_traces.py REV [--steps 300]

``REV`` is any git revision, e.g. the one ``tests/data/kernel_trace_hashes.json`` was recorded at.

The old revision is exported and imported as ``edgefollow_old`` (as compare_revisions.py does); both run
the rollouts of ``tests/test_kernel_hashes.py`` on the batched backend (16 envs, speeds drawn in
15-120 mm/s, seed 5; every task, preview model and controller). Printed per rollout: the largest
difference of the contact force (N) and of the observation, and whether the episode ends agree.
"""

from __future__ import annotations

import argparse
import importlib
import pathlib
import sys
import tempfile

import numpy as np

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
from compare_revisions import OLD_ROOT, export, rename_root  # noqa: E402

TASKS, CONTROLLERS, MODELS = ("Straight", "Step", "Curved", "Random"), ("standard", "fep", "fdp"), ("geometry", "path")


def rollout(root: str, task: str, ctrl: str, model: str, steps: int) -> tuple[np.ndarray, ...]:
    vector = importlib.import_module(f"{root}.envs.vector")
    make_controller = importlib.import_module(f"{root}.baselines").make_controller
    env = vector.EdgeFollowVectorEnv(
        num_envs=16, task=task.lower(), tangential_speed_range=(0.015, 0.12), preview_model=model
    )
    policy = make_controller(ctrl, env)
    obs, _ = env.reset(seed=5)
    forces, observations, ends, rewards = [], [obs], [], []
    for _ in range(steps):
        obs, reward, terminated, truncated, info = env.step(policy.predict(obs)[0])
        forces.append(info["contact_force"])
        observations.append(obs)
        ends.append(terminated | truncated)
        rewards.append(reward)
    return np.array(forces), np.array(observations, dtype=np.float64), np.array(ends), np.array(rewards)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("old")
    parser.add_argument("--steps", type=int, default=300)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        export(args.old, pathlib.Path(tmp) / "old")
        rename_root(pathlib.Path(tmp) / "old" / "tree")
        sys.path.insert(0, str(pathlib.Path(tmp) / "old" / "tree"))
        worst_force = worst_obs = worst_reward = 0.0
        agree = 0
        for task in TASKS:
            for model in MODELS:
                for ctrl in CONTROLLERS:
                    (f0, o0, e0, r0), (f1, o1, e1, r1) = (
                        rollout(r, task, ctrl, model, args.steps) for r in (OLD_ROOT, "edgefollow")
                    )
                    df, do, dr, same = (
                        float(np.max(np.abs(f1 - f0))),
                        float(np.max(np.abs(o1 - o0))),
                        float(np.max(np.abs(r1 - r0))),
                        bool(np.array_equal(e0, e1)),
                    )
                    worst_force, worst_obs, agree = max(worst_force, df), max(worst_obs, do), agree + same
                    worst_reward = max(worst_reward, dr)
                    print(
                        f"{task:8s} {model:8s} {ctrl:8s} max |dF| {df:.3e} N  max |d obs| {do:.3e}  "
                        f"max |d reward| {dr:.3e}  ends equal {same}"
                    )
        print(
            f"worst |dF| {worst_force:.3e} N, worst |d obs| {worst_obs:.3e}, worst |d reward| {worst_reward:.3e}; "
            f"ends equal in {agree} of 24 rollouts"
        )


if __name__ == "__main__":
    main()
