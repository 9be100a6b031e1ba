"""Throughput of the model backend: one env, and the batched VectorEnv (median of several runs).

Run: ``python benchmarks/bench_env.py [--repeats 5]``. Targets: >= 20,000 env steps/s for one
env; >= 1,000,000 env steps/s for the batched backend with 1,024 envs. The controller is the lead
compensator of Yong eq. (17) (so episodes are realistic: full contours, few resets); its cost is
included in both numbers. Times are process CPU time (the machine is shared; wall time under load is not the cost).
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
from edgefollow.baselines import plants
from edgefollow.envs.config import EnvConfig
from edgefollow.envs.edge_env import EdgeFollowEnv
from edgefollow.envs.vector import EdgeFollowVectorEnv

#: Yong eq. (17): gain (m/s)/N, zero, pole of the lead compensator H(z), as the baselines define them.
LEAD = (plants.LEAD_GAIN_M_PER_S_PER_N, plants.LEAD_ZERO, plants.LEAD_POLE)
MAX_NORMAL_SPEED_M_S = EnvConfig().max_normal_speed  # the action is v_n scaled to this limit


def lead(v, fe_prev, obs):
    fe = -obs[..., 0].astype(np.float64)
    v = LEAD[2] * v + LEAD[0] * (fe - LEAD[1] * fe_prev)
    return v, fe, np.clip(v / MAX_NORMAL_SPEED_M_S, -1.0, 1.0)


def single(task: str, steps: int) -> float:
    env = EdgeFollowEnv(task=task, backend="model")
    obs, _ = env.reset(seed=0)
    v, fe = 0.0, -float(obs[0])
    act = np.zeros(1, dtype=np.float32)
    t0 = time.process_time()
    for _ in range(steps):
        fe_now = -float(obs[0])
        v = LEAD[2] * v + LEAD[0] * (fe_now - LEAD[1] * fe)
        fe = fe_now
        act[0] = max(-1.0, min(1.0, v / MAX_NORMAL_SPEED_M_S))
        obs, _, term, trunc, _ = env.step(act)
        if term or trunc:
            obs, _ = env.reset()
            v, fe = 0.0, -float(obs[0])
    return steps / (time.process_time() - t0)


def batched(task: str, num_envs: int, steps: int) -> float:
    env = EdgeFollowVectorEnv(num_envs=num_envs, task=task)
    obs, _ = env.reset(seed=0)
    v, fe = np.zeros(num_envs), -obs[:, 0].astype(np.float64)
    t0 = time.process_time()
    for _ in range(steps):
        v, fe, a = lead(v, fe, obs)
        obs, _, term, trunc, _ = env.step(a[:, None])
        done = term | trunc
        v[done], fe[done] = 0.0, -obs[done, 0]
    return steps * num_envs / (time.process_time() - t0)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--num-envs", type=int, default=1024)
    args = parser.parse_args()
    for task in ("straight", "step", "curved", "random"):
        one = [single(task, 20_000) for _ in range(args.repeats)]
        many = [batched(task, args.num_envs, 100) for _ in range(args.repeats)]
        print(
            f"{task:9s} single env: median {statistics.median(one):9,.0f} steps/s "
            f"(runs {min(one):,.0f}-{max(one):,.0f}); "
            f"batched x{args.num_envs}: median {statistics.median(many):11,.0f} steps/s "
            f"(runs {min(many):,.0f}-{max(many):,.0f})"
        )


if __name__ == "__main__":
    main()
