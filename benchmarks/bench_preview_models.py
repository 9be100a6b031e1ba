"""The cost of the two preview windows (docs/design.md §2), measured side by side: CPU time, medians of 5 paired runs.

Usage: python benchmarks/bench_preview_models.py
"""

import statistics
import time

import gymnasium as gym
from edgefollow.baselines import make_controller

import edgefollow  # noqa: F401

PAIRS = 5
BATCH = 1024


def single(model: str, task: str, steps: int = 1500) -> float:
    """Steps/s of one model-backend env driven by the standard controller."""
    env = gym.make(f"EdgeFollow/{task}-v0", backend="model", preview_model=model, tangential_speed=0.02)
    policy = make_controller("standard", env)
    obs, _ = env.reset(seed=0)
    start = time.process_time()
    for _ in range(steps):
        obs, _, terminated, truncated, _ = env.step(policy.predict(obs)[0])
        if terminated or truncated:
            obs, _ = env.reset()
    return steps / (time.process_time() - start)


def batched(model: str, task: str, steps: int = 60) -> float:
    """Steps/s of BATCH batched model-backend envs."""
    env = gym.make_vec(
        f"EdgeFollow/{task}-v0",
        num_envs=BATCH,
        backend="model",
        preview_model=model,
        tangential_speed_range=(0.015, 0.12),
    )
    policy = make_controller("standard", env)
    obs, _ = env.reset(seed=0)
    start = time.process_time()
    for _ in range(steps):
        obs, *_ = env.step(policy.predict(obs)[0])
    return steps * BATCH / (time.process_time() - start)


def main() -> None:
    for task in ("Curved", "Random"):
        for bench in (single, batched):
            geometry, path = [], []
            for _ in range(PAIRS):
                geometry.append(bench("geometry", task))
                path.append(bench("path", task))
            ratio = statistics.median(g / p for g, p in zip(geometry, path, strict=True))
            print(
                f"{task} {bench.__name__}: geometry {statistics.median(geometry):.0f}, "
                f"path {statistics.median(path):.0f} steps/s, ratio {ratio:.3f}"
            )


if __name__ == "__main__":
    main()
