"""Start-up cost of the compiled kernels: wall time of one env step in a fresh process.

    python benchmarks/bench_startup.py [--repeats 5]

Times ``python -c "import edgefollow, gymnasium as gym; e = gym.make('EdgeFollow/Curved-v0');
e.reset(seed=0); e.step(e.action_space.sample())"`` with an empty cache folder (cold: numba compiles the
kernels and writes them) and then with that folder filled (warm: numba loads them), and, inside the warm
process, the time of the first reset + step (the kernels' load) against the second env's. Also the wall
time of ``python -c "import edgefollow"`` (no numba import) and ``edgefollow --help``. Medians.
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time

STEP = (
    "import edgefollow, gymnasium as gym; e = gym.make('EdgeFollow/Curved-v0'); e.reset(seed=0); "
    "e.step(e.action_space.sample())"
)
SPLIT = (
    "import time; t0 = time.perf_counter(); import edgefollow, gymnasium as gym; t1 = time.perf_counter(); "
    "e = gym.make('EdgeFollow/Curved-v0'); e.reset(seed=0); e.step(e.action_space.sample()); "
    "t2 = time.perf_counter(); f = gym.make('EdgeFollow/Curved-v0'); f.reset(seed=0); "
    "f.step(f.action_space.sample()); t3 = time.perf_counter(); print(t1 - t0, t2 - t1, t3 - t2)"
)


def wall(args: list[str], env: dict[str, str]) -> float:
    start = time.perf_counter()
    subprocess.run(args, check=True, env=env, capture_output=True)
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    repeats = parser.parse_args().repeats
    py = sys.executable
    cold, warm, splits = [], [], []
    for _ in range(repeats):
        folder = tempfile.mkdtemp(prefix="numba-cache-")
        env = {**os.environ, "NUMBA_CACHE_DIR": folder}
        cold.append(wall([py, "-c", STEP], env))
        warm.append(wall([py, "-c", STEP], env))
        out = subprocess.run([py, "-c", SPLIT], check=True, env=env, capture_output=True, text=True).stdout
        splits.append([float(v) for v in out.split()])
        shutil.rmtree(folder)
    imports = [wall([py, "-c", "import edgefollow"], dict(os.environ)) for _ in range(repeats)]
    helps = [wall([py, "-m", "edgefollow.cli", "--help"], dict(os.environ)) for _ in range(repeats)]
    med = statistics.median
    print(f"cold cache, one step:  {med(cold):.2f} s wall (runs {min(cold):.2f}-{max(cold):.2f})")
    print(f"warm cache, one step:  {med(warm):.2f} s wall (runs {min(warm):.2f}-{max(warm):.2f})")
    first, second = med(s[1] for s in splits), med(s[2] for s in splits)
    print(
        f"  in the warm process: import {med(s[0] for s in splits):.2f} s, first env's make+reset+step "
        f"{first:.3f} s, second env's {second:.3f} s: kernels' load {first - second:.3f} s"
    )
    print(f"import edgefollow:     {med(imports):.2f} s wall;  edgefollow --help: {med(helps):.2f} s wall")


if __name__ == "__main__":
    main()
