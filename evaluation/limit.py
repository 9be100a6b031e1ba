"""``edgefollow limit``: each task's clairvoyant speed limit, and a certificate replayed in the env.

For every task (Straight, Step, Curved, every test-split contour, Random seeds 0-4):

* **bound** (:func:`~edgefollow.baselines.limit_lp.clairvoyant_limit`): the highest speed, to 1 mm/s up to
  the speed search's cap, at which the paper's linear loop admits a command sequence keeping the force in the
  termination band with |a| <= 1. Above it no controller of that model can succeed.
* **achieved**: the highest speed (bisected below the bound) at which the LP's sequence, replayed through
  ``gym.make`` (sensor noise off), completes (``info["is_success"]``): open loop, or, where open loop drifts
  (the linear loop ignores the turning constraint frame), tracked by FDP's no-preview feedback on the
  difference between the measured and the LP's predicted force error. The actions applied in the model
  backend's successful replay are saved as the certificate (``<out>/limit/<task>.npz``): replayed open loop
  they complete the contour again, bit for bit.

Results: ``<out>/limit.csv`` (one row per task, with provenance). The leaderboard reads it; ``edgefollow
evaluate`` never recomputes it.
"""

from __future__ import annotations

import argparse
import csv
import hashlib
import json
import pathlib
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
from edgefollow.envs.config import BACKENDS, MAX_TANGENTIAL_SPEED_M_S
from edgefollow.evaluation.config import TEST_TASKS, SearchGrid
from edgefollow.evaluation.provenance import provenance

from edgefollow.atomic import atomic_path

#: Random contours of the limit: the evaluation's seeds (the contour is drawn from the reset seed).
RANDOM_SEEDS = (0, 1, 2, 3, 4)
#: (task, reset seed) of every row: the paper's tasks, the test split, Random seeds 0-4.
LIMIT_TASKS: tuple[tuple[str, int], ...] = (
    *((task, 0) for task in ("straight", "step", "curved", *TEST_TASKS)),
    *(("random", seed) for seed in RANDOM_SEEDS),
)
#: Env arguments of every limit run: the defaults, without sensor noise (the limit is clairvoyant).
LIMIT_ENV: dict[str, Any] = {"force_noise_std": 0.0}
#: |a| of a replayed command stays below 1 by this: the env counts |a| >= 1 as a saturated sample.
REPLAY_ACTION_BOUND = 1.0 - 1e-3
LIMIT_FILE, CERTIFICATE_DIR = "limit.csv", "limit"
#: PyBullet's replays start this many coarse steps above the model's achieved speed, not at the bound (a
#: PyBullet replay costs ~100x a model one; the two backends agree to a few mm/s on the paper's tasks).
PYBULLET_PROBE_ABOVE = 3
COLUMNS = (
    "task",
    "seed",
    "bound_mm_s",
    "bound_at_cap",
    "bound_margin_n",
    "achieved_model_mm_s",
    "replay_model",
    "achieved_pybullet_mm_s",
    "replay_pybullet",
    "certificate",
    "config_sha256",
    "git_commit",
    "package_versions",
    "date_utc",
)


@dataclass(frozen=True)
class Replay:
    """One replay: did it complete, how (``open-loop`` or ``tracked``), and the actions it applied."""

    success: bool
    mode: str
    actions: np.ndarray


def task_env(task: str, seed: int, speed: float, backend: str) -> tuple[Any, np.ndarray]:
    """``gym.make`` of a limit task at ``speed`` (m/s), reset with ``seed`` (the Random contour's draw)."""
    import gymnasium as gym
    from edgefollow.evaluation.runner import env_of_task

    env_id, extra = env_of_task(task)
    env = gym.make(env_id, backend=backend, tangential_speed=speed, **LIMIT_ENV, **extra)
    obs, _ = env.reset(seed=seed)
    return env, obs


def solve_at(task: str, seed: int, speed: float) -> Any:
    """The LP's solution of ``task`` at ``speed`` (on the model backend's contour and config)."""
    from edgefollow.baselines.limit_lp import limit_problem, solve_limit_lp

    env, _ = task_env(task, seed, speed, "model")
    problem = limit_problem(env.unwrapped.contour, env.unwrapped.config, speed)
    env.close()
    return problem, solve_limit_lp(problem)


def replay(task: str, seed: int, speed: float, backend: str, tracked: bool) -> Replay:
    """Replay the LP's sequence at ``speed``: open loop, or tracked by FDP's no-preview feedback."""
    from edgefollow.baselines import make_controller

    problem, solution = solve_at(task, seed, speed)
    env, obs = task_env(task, seed, speed, backend)
    feedback = make_controller("fdp_nopreview", env) if tracked else None
    applied, info = [], {"is_success": False}
    for k, u in enumerate(solution.u):
        a = u / problem.u_max
        if feedback is not None:
            residual = np.array(obs, dtype=np.float64)
            residual[0] -= 0.0 if k == 0 else solution.force_error[k - 1]
            a += float(feedback.predict(residual)[0][0])
        a = min(max(a, -REPLAY_ACTION_BOUND), REPLAY_ACTION_BOUND)
        applied.append(a)
        obs, _, terminated, truncated, info = env.step(np.array([a], dtype=np.float32))
        if terminated or truncated:
            break
    env.close()
    return Replay(bool(info.get("is_success")), "tracked" if tracked else "open-loop", np.array(applied))


def best_replay(task: str, seed: int, speed: float, backend: str) -> Replay:
    """Open loop first; tracked if open loop does not complete."""
    first = replay(task, seed, speed, backend, tracked=False)
    return first if first.success else replay(task, seed, speed, backend, tracked=True)


def achieved(task: str, seed: int, top: float, backend: str, grid: SearchGrid) -> tuple[float, Replay | None]:
    """The highest grid speed <= ``top`` whose replay completes; 0 and None if none does.

    Replays are not monotone in speed (the LP's sequence changes with it), so the coarse grid is scanned
    down from ``top`` to the first completing speed, then the bracket above it is bisected at the resolution.
    """
    resolution = grid.resolution_m_s
    step = round(grid.coarse_step_m_s / resolution)
    passing: dict[int, Replay] = {}

    def passes(index: int) -> bool:
        result = best_replay(task, seed, round(index * resolution, 9), backend)
        if result.success:
            passing[index] = result
        return result.success

    hi = round(top / resolution)
    if hi == 0 or passes(hi):
        return round(hi * resolution, 9), passing.get(hi)
    lo = hi - hi % step if hi % step else hi - step
    while lo > 0 and not passes(lo):
        hi, lo = lo, lo - step
    lo = max(lo, 0)
    while hi - lo > 1:
        mid = (lo + hi) // 2
        lo, hi = (mid, hi) if passes(mid) else (lo, mid)
    return round(lo * resolution, 9), passing.get(lo)


def limit_row(task: str, seed: int, backends: tuple[str, ...], grid: SearchGrid, out: pathlib.Path) -> dict[str, Any]:
    """One row of ``limit.csv``: the bound, the achieved speeds, the certificate written under ``out``."""
    from edgefollow.baselines.limit_lp import clairvoyant_limit

    env, _ = task_env(task, seed, grid.start_m_s, "model")
    contour, config = env.unwrapped.contour, env.unwrapped.config
    env.close()
    cap = contour_cap(contour, config.period, grid)
    bound, margins = clairvoyant_limit(contour, config, grid.resolution_m_s, cap)
    row: dict[str, Any] = {"task": task, "seed": seed, "bound_mm_s": round(bound * 1e3, 3)}
    row["bound_at_cap"] = bound >= cap
    row["bound_margin_n"] = round(margins.get(bound, float("nan")), 4)
    top = bound
    for backend in BACKENDS:  # the model first: PyBullet's scan starts a few coarse steps above its result
        if backend not in backends:
            row[f"achieved_{backend}_mm_s"], row[f"replay_{backend}"] = "", ""
            continue
        speed, result = achieved(task, seed, top, backend, grid)
        top = min(bound, speed + PYBULLET_PROBE_ABOVE * grid.coarse_step_m_s)
        row[f"achieved_{backend}_mm_s"] = round(speed * 1e3, 3)
        row[f"replay_{backend}"] = "" if result is None else result.mode
        if backend == "model" and result is not None:
            row["certificate"] = write_certificate(out, task, seed, speed, result)
    row.setdefault("certificate", "")
    return row


def contour_cap(contour: Any, period: float, grid: SearchGrid) -> float:
    """The search's cap, or lower where the env refuses the speed: a piece shorter than half a period's travel."""
    shortest = min(piece.length for piece in contour.pieces)
    steps = int(np.floor(2.0 * shortest / period / grid.resolution_m_s + 1e-9))
    return min(grid.maximum_m_s, round(steps * grid.resolution_m_s, 9))


def write_certificate(out: pathlib.Path, task: str, seed: int, speed: float, result: Replay) -> str:
    """Save the applied actions of a completed model-backend replay; returns the path relative to ``out``."""
    folder = out / CERTIFICATE_DIR
    folder.mkdir(parents=True, exist_ok=True)
    name = f"{task.replace(':', '_')}_seed{seed}.npz"
    env = json.dumps({"task": task, "seed": seed, "tangential_speed": speed, "backend": "model", **LIMIT_ENV})
    np.savez_compressed(folder / name, action=result.actions.astype(np.float32), speed_m_s=speed, seed=seed, env=env)
    return f"{CERTIFICATE_DIR}/{name}"


def limit_config_sha256(grid: SearchGrid) -> str:
    """SHA-256 of what decides the numbers: the env arguments (defaults resolved) and the speed grid."""
    import dataclasses

    from edgefollow.envs.config import EnvConfig

    env = dataclasses.asdict(EnvConfig.from_kwargs({"backend": "model", **LIMIT_ENV}))
    text = json.dumps({"env": env, "grid": dataclasses.asdict(grid), "tasks": LIMIT_TASKS}, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()


def run_limit(tasks: tuple[tuple[str, int], ...], backends: tuple[str, ...], out: pathlib.Path) -> list[dict[str, Any]]:
    """Compute every row and write ``<out>/limit.csv``; returns the rows."""
    grid = SearchGrid(maximum_m_s=MAX_TANGENTIAL_SPEED_M_S)
    stamp = provenance(limit_config_sha256(grid))
    rows = []
    for task, seed in tasks:
        start = time.perf_counter()
        rows.append({**limit_row(task, seed, backends, grid, out), **stamp})
        print(f"{task} (seed {seed}): bound {rows[-1]['bound_mm_s']} mm/s, achieved model "
              f"{rows[-1]['achieved_model_mm_s']} / pybullet {rows[-1]['achieved_pybullet_mm_s']} mm/s "
              f"({time.perf_counter() - start:.1f} s)", flush=True)  # fmt: skip
    out.mkdir(parents=True, exist_ok=True)
    with atomic_path(out / LIMIT_FILE) as temporary, open(temporary, "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=COLUMNS)
        writer.writeheader()
        writer.writerows(rows)
    return rows


def read_limits(path: pathlib.Path) -> dict[str, float] | None:
    """Task -> bound (mm/s) from ``limit.csv`` (Random: the lowest of its seeds); None if the file is missing."""
    if not path.is_file():
        return None
    limits: dict[str, float] = {}
    with open(path, newline="") as handle:
        for row in csv.DictReader(handle):
            bound = float(row["bound_mm_s"])
            limits[row["task"]] = min(bound, limits.get(row["task"], bound))
    return limits


def register(subparsers: Any) -> None:
    """Add the ``limit`` subcommand."""
    p = subparsers.add_parser(
        "limit",
        help="each task's clairvoyant speed limit (LP bound) and its replayed certificate",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    names = sorted({task for task, _ in LIMIT_TASKS})
    p.add_argument("--tasks", nargs="+", metavar="TASK", help=f"a subset of {', '.join(names)} (default: all)")
    p.add_argument("--backends", nargs="+", choices=BACKENDS, default=list(BACKENDS), help="replay backends")
    p.add_argument("--out", type=pathlib.Path, default=pathlib.Path("results"), help="output folder (default results/)")
    p.set_defaults(func=_main)


def _main(args: argparse.Namespace) -> int:
    tasks = LIMIT_TASKS
    if args.tasks:
        unknown = sorted(set(args.tasks) - {task for task, _ in LIMIT_TASKS})
        if unknown:
            from edgefollow.validation import suggest

            names = [task for task, _ in LIMIT_TASKS]
            raise SystemExit(f"edgefollow limit: --tasks: unknown {unknown[0]!r}.{suggest(unknown[0], names)}")
        tasks = tuple(item for item in LIMIT_TASKS if item[0] in args.tasks)
    start = time.perf_counter()
    run_limit(tasks, tuple(args.backends), args.out)
    print(f"wrote {args.out / LIMIT_FILE} in {time.perf_counter() - start:.0f} s")
    return 0
