"""Benchmark of the PyBullet backend: the bare PyBullet cost of one control period vs a full env step.

Measured side by side in one process, interleaved period by period (issue 4 asks for the ratio in the
same run):

(a) ``PyBulletBackend.bare_period``: exactly the PyBullet calls one period needs (joint-state query,
    Jacobian for the IK Newton step, motor command, per substep an external force, a physics step and a
    tip-state query, then the F/T sensor read), without the Python logic. It runs on a twin backend put
    in the joint state the env step just reached (``PyBulletBackend.mirror``; the arm is moving, and the
    solver costs more in motion), so the episode itself goes on undisturbed. (Saving and restoring the
    env's own state instead, with ``saveState``, would evict the caches and inflate (a) by ~20 %.)
(b) ``PyBulletBackend.step`` alone, on a second backend, with a trivial contact callback (a linear spring
    on y = 0).
(c) ``EdgeFollowEnv.step`` on the PyBullet backend: the whole env step (G(z), the analytic contact law at
    every substep, the sensor, the frame, the preview, observation, reward, termination), driven by the
    lead compensator of Yong eq. (17) along each paper task at 20 mm/s; resets are not timed.

Each period of a run times (c), then (a) in the state (c) left, then (b): the three of one period are
measured within about a millisecond of each other, so a change of the shared machine's speed (which
shifts the costs by up to 1.5x within seconds) cancels in the period's own ratio c/a. A run's figures are
the medians over its periods; the reported ones the medians over the runs. Interleaving makes each call
~3 % dearer (the three simulations share the caches), so the env's rate (steps/s) is measured apart:
each run first steps the env alone for the same number of periods. The split of (c) is: PyBullet
calls (a), the backend's Python (b - a), the env's Python (c - b). Run:
``python benchmarks/bench_bullet.py [--periods N] [--runs R] [--clock process|wall]``; the default clock is
this process's CPU time.
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections.abc import Callable

import numpy as np
from edgefollow.baselines import plants
from edgefollow.envs.bullet import PyBulletBackend
from edgefollow.envs.config import EnvConfig
from edgefollow.envs.edge_env import EdgeFollowEnv

STIFFNESS_N_M = 13_850.0  # Yong's total stiffness K_t, N/m
SPEED_M_S = 0.05  # tangential travel speed of the backend-only run (b), m/s
TARGET_STEPS_PER_S = 1_500.0
TARGET_RATIO = 1.3
WARM_UP_PERIODS = 20
#: Yong eq. (17): gain (m/s)/N, zero, pole of the lead compensator H(z), as the baselines define them.
LEAD = (plants.LEAD_GAIN_M_PER_S_PER_N, plants.LEAD_ZERO, plants.LEAD_POLE)
MAX_NORMAL_SPEED_M_S = EnvConfig().max_normal_speed  # the action is v_n scaled to this limit
TASKS = ("straight", "step", "curved")
LINE = np.array([[0.0, 0.0], [0.3, 0.0]])  # the workpiece edge of run (b), m
CLOCKS = {"process": time.process_time, "wall": time.perf_counter}


def spring_contact(x: float, y: float, vx: float, vy: float) -> tuple[float, float]:
    """Workpiece occupying y > 0: penetration y pushes the tool back along -y (N)."""
    return (0.0, -STIFFNESS_N_M * y) if y > 0.0 else (0.0, 0.0)


class LeadRun:
    """The env driven by the lead compensator; ``step()`` advances one period (resetting when done)."""

    def __init__(self, task: str) -> None:
        self.env = EdgeFollowEnv(task=task, backend="pybullet")
        self.act = np.zeros(1, dtype=np.float32)
        self.restart()

    def restart(self) -> None:
        obs, _ = self.env.reset(seed=0)
        self.v, self.fe, self.obs = 0.0, -float(obs[0]), obs
        for _ in range(WARM_UP_PERIODS):
            self.step()

    def step(self) -> None:
        fe = -float(self.obs[0])
        self.v = LEAD[2] * self.v + LEAD[0] * (fe - LEAD[1] * self.fe)
        self.fe = fe
        self.act[0] = max(-1.0, min(1.0, self.v / MAX_NORMAL_SPEED_M_S))
        self.obs, _, terminated, truncated, _ = self.env.step(self.act)
        if terminated or truncated:
            raise RuntimeError("the lead compensator ended the episode early; shorten --periods")


def timed(fn: Callable[[], None], periods: int, clock: Callable[[], float]) -> float:
    """Mean time (s) of ``fn`` over ``periods`` calls in a row."""
    start = clock()
    for _ in range(periods):
        fn()
    return (clock() - start) / periods


def interleaved(
    run: LeadRun, twin: PyBulletBackend, spring: PyBulletBackend, periods: int, clock: Callable[[], float]
) -> tuple[list[float], list[float], list[float]]:
    """Per-period times (s) of (a), (b), (c) over ``periods`` periods of one run, interleaved (module doc)."""
    spring.reset(LINE, (0.0, 0.0))
    advance = SPEED_M_S * spring.period
    bare, back, full = [], [], []
    for k in range(periods):
        start = clock()
        run.step()
        full.append(clock() - start)
        twin.mirror(run.env.backend)
        start = clock()
        twin.bare_period()
        bare.append(clock() - start)
        target = (k * advance, 0.0008)
        start = clock()
        spring.step(target, spring_contact)
        back.append(clock() - start)
    return bare, back, full


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--periods", type=int, default=150, help="control periods per run (< one episode)")
    parser.add_argument("--runs", type=int, default=7, help="runs per task; the median is reported")
    parser.add_argument("--clock", choices=sorted(CLOCKS), default="process", help="timer")
    args = parser.parse_args()
    clock = CLOCKS[args.clock]
    spring, twin = PyBulletBackend(), PyBulletBackend()
    twin.reset(LINE, (0.0, 0.0))
    print(f"substeps/period: {spring.n_substeps}; {args.runs} runs x {args.periods} periods; {args.clock} clock")
    print(f"{'task':9s} {'(a) bare us':>11s} {'(b) backend us':>14s} {'(c) env us':>10s} {'steps/s':>8s} {'c/a':>6s}")
    print(f"{'':9s} (a)-(c) and c/a interleaved; steps/s: the env stepped alone")
    worst_rate, worst_ratio = float("inf"), 0.0
    for task in TASKS:
        run = LeadRun(task)
        alone, bare, back, full, ratios = [], [], [], [], []
        for _ in range(args.runs):
            run.restart()
            alone.append(timed(run.step, args.periods, clock))
            run.restart()
            a_k, b_k, c_k = interleaved(run, twin, spring, args.periods, clock)
            bare.append(statistics.median(a_k))
            back.append(statistics.median(b_k))
            full.append(statistics.median(c_k))
            ratios.append(statistics.median(c / a for c, a in zip(c_k, a_k, strict=True)))
        run.env.close()
        a, b, c = statistics.median(bare), statistics.median(back), statistics.median(full)
        ratio, rate = statistics.median(ratios), 1 / statistics.median(alone)
        worst_rate, worst_ratio = min(worst_rate, rate), max(worst_ratio, ratio)
        spread = f"runs {min(ratios):.3f}-{max(ratios):.3f}"
        print(f"{task:9s} {a * 1e6:11.1f} {b * 1e6:14.1f} {c * 1e6:10.1f} {rate:8.0f} {ratio:6.3f}  ({spread})")
        split = f"PyBullet {a / c:.0%}, backend Python {(b - a) / c:.0%}, env Python {(c - b) / c:.0%}"
        print(f"{'':9s} split of (c): {split}")
    spring.close()
    twin.close()
    rate_met = "met" if worst_rate >= TARGET_STEPS_PER_S else "NOT met"
    ratio_met = "met" if worst_ratio <= TARGET_RATIO else "NOT met"
    print(f"slowest env (stepped alone): {worst_rate:.0f} steps/s (target >= {TARGET_STEPS_PER_S:.0f}: {rate_met})")
    print(f"largest ratio env / bare (interleaved): {worst_ratio:.3f} (target <= {TARGET_RATIO}: {ratio_met})")


if __name__ == "__main__":
    main()
