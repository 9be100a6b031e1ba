"""Benchmark of the PyBullet backend: the bare PyBullet cost of one control period vs a full env step.

Measured side by side in one process, interleaved period by period (the target is a ratio taken in the
same run):

(a) ``bullet_reference.bare_period``: exactly the PyBullet calls one period needs (joint-state query,
    Jacobian for the IK Newton step, motor command, per substep an external force, a physics step and a
    tip-state query, then the F/T sensor read), without the Python logic. It runs on a twin backend put
    in the joint state the env step just reached (``bullet_reference.mirror``; the arm is moving, and the
    solver costs more in motion), so the episode itself goes on undisturbed. (Saving and restoring the
    env's own state instead, with ``saveState``, would evict the caches and inflate (a) by ~20 %.)
(b) ``PyBulletBackend.step`` alone, on a second backend, with a trivial contact callback (a linear spring
    on y = 0), and (a') ``bare_period`` on the twin put in (b)'s state just before: b - a' is the backend's
    own Python, both sides doing the same physics. (b - a is not: the two simulations are in different states,
    whose physics differed by 3-13 us a period in runs of 5, measured.)
(c) ``EdgeFollowEnv.step`` on the PyBullet backend: the whole env step (G(z), the analytic contact law at
    every substep, the sensor, the frame, the preview, observation, reward, termination), driven by the
    lead compensator of Yong eq. (17) along each paper task at 20 mm/s; the compensator's own arithmetic and
    resets are not timed.

Each period of a run times (c), then (a) in the state (c) left, then (a') and (b): the four of one period are
measured within about a millisecond of each other, so a change of the shared machine's speed (which
shifts the costs by up to 1.5x within seconds) cancels in the period's own ratio c/a. A run's figures are
the medians over its periods; the reported ones the medians over the runs. Interleaving makes each call
~3 % dearer (the three simulations share the caches), so the env's rate (steps/s) is measured apart:
each run first steps the env alone for the same number of periods. The split of (c) is: PyBullet
calls (a), the backend's Python (b - a'), the env's Python (the rest, c - a - (b - a')). Run:
``python benchmarks/bench_bullet.py [--periods N] [--runs R] [--clock process|wall]``; the default clock is
this process's CPU time.
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections.abc import Callable

import numpy as np
from bullet_reference import bare_period, mirror
from edgefollow.baselines import plants
from edgefollow.envs.bullet import PyBulletBackend
from edgefollow.envs.config import EnvConfig
from edgefollow.envs.edge_env import EdgeFollowEnv

TOTAL_STIFFNESS_N_PER_M = 13_850.0  # Yong's total stiffness K_t, N/m
SPEED_M_S = 0.05  # tangential travel speed of the backend-only run (b), m/s
TARGET_STEPS_PER_S = 1_500.0
TARGET_RATIO = 1.15  # env step / bare PyBullet calls (docs/performance.md, Throughput)
WARM_UP_PERIODS = 20
#: Yong eq. (17): gain (m/s)/N, zero, pole of the lead compensator H(z), as the baselines define them.
LEAD = (plants.LEAD_GAIN_M_PER_S_PER_N, plants.LEAD_ZERO, plants.LEAD_POLE)
MAX_NORMAL_SPEED_M_S = EnvConfig().max_normal_speed  # the action is v_n scaled to this limit
TASKS = ("straight", "step", "curved")
LINE = np.array([[0.0, 0.0], [0.3, 0.0]])  # the workpiece edge of run (b), m
CLOCKS = {"process": time.process_time, "wall": time.perf_counter}
WIDTHS = (11, 14, 10, 8, 8, 6)  # the table's columns after the task's


def spring_contact(x: float, y: float, vx: float, vy: float) -> tuple[float, float]:
    """Workpiece occupying y > 0: penetration y pushes the tool back along -y (N)."""
    return (0.0, -TOTAL_STIFFNESS_N_PER_M * y) if y > 0.0 else (0.0, 0.0)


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
        self.command()
        self.advance()

    def command(self) -> None:
        """The lead compensator's action for the current observation (eq. 17)."""
        fe = -float(self.obs[0])
        self.v = LEAD[2] * self.v + LEAD[0] * (fe - LEAD[1] * self.fe)
        self.fe = fe
        self.act[0] = max(-1.0, min(1.0, self.v / MAX_NORMAL_SPEED_M_S))

    def advance(self) -> None:
        """``env.step`` with the action of :meth:`command`."""
        self.obs, _, terminated, truncated, _ = self.env.step(self.act)
        if terminated or truncated:
            raise RuntimeError("the lead compensator ended the episode early; shorten --periods")


def timed(fn: Callable[[], None], periods: int, clock: Callable[[], float]) -> float:
    """Mean time (s) of ``fn`` over ``periods`` calls in a row."""
    start = clock()
    for _ in range(periods):
        fn()
    return (clock() - start) / periods


def timed_bare(twin: PyBulletBackend, original: PyBulletBackend, clock: Callable[[], float]) -> float:
    """Time (s) of one ``bare_period`` on ``twin`` put in the state of ``original`` (left undisturbed)."""
    mirror(twin, original)
    start = clock()
    bare_period(twin)
    return clock() - start


def interleaved(
    run: LeadRun, twin: PyBulletBackend, spring: PyBulletBackend, periods: int, clock: Callable[[], float]
) -> tuple[list[float], list[float], list[float], list[float]]:
    """Per-period times (s) of (a), (a'), (b), (c) over ``periods`` periods of one run, interleaved (module doc)."""
    spring.reset(LINE, (0.0, 0.0))
    advance = SPEED_M_S * spring.period
    bare, bare_b, back, full = [], [], [], []
    for k in range(periods):
        run.command()  # the controller's arithmetic is not the env's: (c) times env.step alone
        start = clock()
        run.advance()
        full.append(clock() - start)
        bare.append(timed_bare(twin, run.env.backend, clock))
        bare_b.append(timed_bare(twin, spring, clock))
        target = (k * advance, 0.0008)
        start = clock()
        spring.step(target, spring_contact)
        back.append(clock() - start)
    return bare, bare_b, back, full


def measure(task: str, twin: PyBulletBackend, spring: PyBulletBackend, args: argparse.Namespace) -> dict[str, float]:
    """One task's figures: medians over the runs of (a), (b), (c), b - a' (s), c/a, and the env's rate (steps/s)."""
    clock, run = CLOCKS[args.clock], LeadRun(task)
    alone, per_run = [], []
    for _ in range(args.runs):
        run.restart()
        alone.append(timed(run.step, args.periods, clock))
        run.restart()
        a_k, a2_k, b_k, c_k = interleaved(run, twin, spring, args.periods, clock)
        backend = statistics.median(b - a2 for b, a2 in zip(b_k, a2_k, strict=True))
        ratio = statistics.median(c / a for c, a in zip(c_k, a_k, strict=True))
        per_run.append((statistics.median(a_k), statistics.median(b_k), statistics.median(c_k), backend, ratio))
    run.env.close()
    names = ("a", "b", "c", "backend", "ratio")
    out = {name: statistics.median(r[i] for r in per_run) for i, name in enumerate(names)}
    ratios = [r[4] for r in per_run]
    return out | {"rate": 1 / statistics.median(alone), "ratio_min": min(ratios), "ratio_max": max(ratios)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--periods", type=int, default=150, help="control periods per run (< one episode)")
    parser.add_argument("--runs", type=int, default=7, help="runs per task; the median is reported")
    parser.add_argument("--clock", choices=sorted(CLOCKS), default="process", help="timer")
    args = parser.parse_args()
    spring, twin = PyBulletBackend(), PyBulletBackend()
    twin.reset(LINE, (0.0, 0.0))
    print(f"substeps/period: {spring.n_substeps}; {args.runs} runs x {args.periods} periods; {args.clock} clock")
    names = ("(a) bare us", "(b) backend us", "(c) env us", "b-a' us", "steps/s", "c/a")
    print(f"{'task':9s} " + " ".join(f"{n:>{w}s}" for n, w in zip(names, WIDTHS, strict=True)))
    print(f"{'':9s} (a)-(c), b-a' and c/a interleaved; steps/s: the env stepped alone")
    worst_rate, worst_ratio = float("inf"), 0.0
    for task in TASKS:
        m = measure(task, twin, spring, args)
        a, b, c, backend = m["a"], m["b"], m["c"], m["backend"]
        worst_rate, worst_ratio = min(worst_rate, m["rate"]), max(worst_ratio, m["ratio"])
        figures = f"{a * 1e6:11.1f} {b * 1e6:14.1f} {c * 1e6:10.1f} {backend * 1e6:8.1f} {m['rate']:8.0f}"
        print(f"{task:9s} {figures} {m['ratio']:6.3f}  (runs {m['ratio_min']:.3f}-{m['ratio_max']:.3f})")
        split = f"PyBullet {a / c:.0%}, backend Python {backend / c:.0%}, env Python {(c - a - backend) / c:.0%}"
        print(f"{'':9s} split of (c): {split}")
    spring.close()
    twin.close()
    rate_met = "met" if worst_rate >= TARGET_STEPS_PER_S else "NOT met"
    ratio_met = "met" if worst_ratio <= TARGET_RATIO else "NOT met"
    print(f"slowest env (stepped alone): {worst_rate:.0f} steps/s (target >= {TARGET_STEPS_PER_S:.0f}: {rate_met})")
    print(f"largest ratio env / bare (interleaved): {worst_ratio:.3f} (target <= {TARGET_RATIO}: {ratio_met})")


if __name__ == "__main__":
    main()
