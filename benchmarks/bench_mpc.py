"""Per-step cost of the constrained MPC baseline (``mpc``, ``mpc_long``) beside FDP, on the model backend.

Run: ``python benchmarks/bench_mpc.py [--speeds 0.02 0.05]``. For each controller, task and speed one
episode (seed 0, sensor noise on) is driven by the controller; every ``predict`` call is timed (process
CPU time, the machine being shared) and so is the OSQP solve alone (OSQP's own ``solve_time``).
Reported: the median and the 99th percentile of a step in µs and the median solve. Target: median <= 200 µs.
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import numpy as np
from edgefollow.baselines import make_controller

import edgefollow  # noqa: F401  (registers the env ids)

TASKS = ("Straight", "Step", "Curved", "Random")


def episode(name: str, task: str, speed: float) -> tuple[list[float], list[float], str]:
    """Per-step predict times (s), OSQP solve times (s) and the episode's termination reason."""
    env = gym.make(f"EdgeFollow/{task}-v0", backend="model", tangential_speed=speed)
    policy = make_controller(name, env)
    obs, _ = env.reset(seed=0)
    predict_s, solve_s = [], []
    while True:
        start = time.process_time()
        action, _ = policy.predict(obs)
        predict_s.append(time.process_time() - start)
        if hasattr(policy, "last_solve_s"):
            solve_s.append(float(policy.last_solve_s[0]))
        obs, _, terminated, truncated, info = env.step(action)
        if terminated or truncated:
            env.close()
            return predict_s, solve_s, str(info.get("termination_reason", ""))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--speeds", nargs="+", type=float, default=[0.020, 0.050], help="m/s")
    parser.add_argument("--controllers", nargs="+", default=["fdp", "mpc", "mpc_long"])
    args = parser.parse_args()
    print("controller task speed_mm_s steps reason predict_median_us predict_p99_us solve_median_us")
    for name in args.controllers:
        for task in TASKS:
            for speed in args.speeds:
                predict_s, solve_s, reason = episode(name, task, speed)
                p = np.array(predict_s) * 1e6
                solve = f"{np.median(solve_s) * 1e6:.0f}" if solve_s else "-"
                print(
                    f"{name} {task} {speed * 1e3:.0f} {len(p)} {reason} {np.median(p):.0f} "
                    f"{np.percentile(p, 99):.0f} {solve}",
                    flush=True,
                )


if __name__ == "__main__":
    main()
