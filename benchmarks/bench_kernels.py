"""The kernels' throughput targets as ratios to Gymnasium's CartPole-v1 (unwrapped), measured side by side.

    python benchmarks/bench_kernels.py [--rounds 9] [--mode single|batched|both|scaling] [--threads N]

single: one env through ``gym.make`` (Gymnasium's default wrappers), the model backend, driven by the
standard controller (``make_controller("standard", env)``), against ``CartPole-v1``'s unwrapped env stepped
with a fixed action (reset when done). batched: the batched model backend with 1,024 envs (the same
controller, one call per step for all envs) against the same CartPole; scaling: the batched backend on
Curved with 64 to 16,384 envs. ``--threads``: the batched kernels' threads (default all). Each round
times one short sample of each, back to back, in wall time (the batched kernels use several threads); the
ratio is taken per round and the median over rounds is reported with the medians of the rates.
"""

from __future__ import annotations

import argparse
import statistics
import time

import gymnasium as gym
import numpy as np
from edgefollow.baselines import make_controller

TASKS = ("Straight", "Step", "Curved", "Random")
LAST = None  # the subject of the last side_by_side (for its env-step-only rates)


def cartpole_rate(steps: int) -> float:
    env = gym.make("CartPole-v1").unwrapped
    env.reset(seed=0)
    start = time.perf_counter()
    for i in range(steps):
        _, _, terminated, truncated, _ = env.step(i & 1)
        if terminated or truncated:
            env.reset()
    return steps / (time.perf_counter() - start)


class Single:
    def __init__(self, task: str) -> None:
        self.env = gym.make(f"EdgeFollow/{task}-v0", backend="model")
        self.policy = make_controller("standard", self.env)
        self.obs, _ = self.env.reset(seed=0)
        self.stepping: list[float] = []  # per sample: the steps/s of env.step alone (the controller not timed)

    def rate(self, steps: int) -> float:
        env, policy, obs, clock = self.env, self.policy, self.obs, time.perf_counter
        in_step = 0.0
        start = clock()
        for _ in range(steps):
            action = policy.predict(obs)[0]
            before = clock()
            obs, _, terminated, truncated, _ = env.step(action)
            in_step += clock() - before
            if terminated or truncated:
                obs, _ = env.reset()
        total = clock() - start
        self.obs = obs
        self.stepping.append(steps / in_step)
        return steps / total


class Batched:
    def __init__(self, task: str, num_envs: int, threads: int | None = None) -> None:
        self.env = gym.make_vec(f"EdgeFollow/{task}-v0", num_envs=num_envs, backend="model", num_threads=threads)
        self.policy = make_controller("standard", self.env)
        self.obs, _ = self.env.reset(seed=0)
        self.num_envs = num_envs

    def rate(self, steps: int) -> float:
        env, policy, obs = self.env, self.policy, self.obs
        start = time.perf_counter()
        for _ in range(steps):
            obs, *_ = env.step(policy.predict(obs)[0])
        self.obs = obs
        return steps * self.num_envs / (time.perf_counter() - start)


def side_by_side(make, steps: int, pole_steps: int, rounds: int) -> tuple[float, float, float]:
    global LAST
    subject = LAST = make()
    subject.rate(max(steps // 10, 1))  # warm-up (kernels loaded, caches filled)
    ours, poles, ratios = [], [], []
    for _ in range(rounds):
        pole, rate = cartpole_rate(pole_steps), subject.rate(steps)
        ours.append(rate)
        poles.append(pole)
        ratios.append(rate / pole)
    return statistics.median(ours), statistics.median(poles), statistics.median(ratios)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=9)
    parser.add_argument("--mode", choices=("single", "batched", "both", "scaling"), default="both")
    parser.add_argument("--num-envs", type=int, default=1024)
    parser.add_argument("--threads", type=int, default=None)
    args = parser.parse_args()
    np.seterr(all="ignore")
    if args.mode == "scaling":
        for n in (64, 256, 1024, 4096, 16384):
            steps = max(4, 20 * 1024 // n)
            ours, pole, ratio = side_by_side(lambda n=n: Batched("Curved", n, args.threads), steps, 20000, args.rounds)
            print(f"Curved batched x{n:6d}: {ours:11,.0f} steps/s; CartPole-v1 {pole:9,.0f}; ratio {ratio:.2f}")
        return
    for task in TASKS:
        if args.mode in ("single", "both"):
            ours, pole, ratio = side_by_side(lambda t=task: Single(t), 5000, 20000, args.rounds)
            alone = statistics.median(LAST.stepping[1:])  # type: ignore[union-attr]
            print(
                f"{task:9s} single env (gym.make, standard): {ours:9,.0f} steps/s; CartPole-v1 {pole:9,.0f}; "
                f"ratio {ratio:.3f}; env.step alone {alone:9,.0f} steps/s ({alone / pole:.3f}x)"
            )
        if args.mode in ("batched", "both"):
            ours, pole, ratio = side_by_side(
                lambda t=task: Batched(t, args.num_envs, args.threads), 20, 20000, args.rounds
            )
            print(
                f"{task:9s} batched x{args.num_envs} (standard): {ours:11,.0f} steps/s; CartPole-v1 {pole:9,.0f}; "
                f"ratio {ratio:.2f}"
            )


if __name__ == "__main__":
    main()
