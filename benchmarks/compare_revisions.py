"""Throughput of two git revisions, measured side by side in one process (samples alternated), twice.

Each revision's package is exported (``git archive``) into an import tree in a temporary directory, the
old one under the import root ``edgefollow_old`` (its imports rewritten), so that both are imported into
one process. Short samples then alternate between the two (ABBA order), so both see the same phases of
the shared machine, and a ratio is the median of the samples' paired ratios (new / old). In one process the
revision whose envs are built first runs faster (docs/performance.md, "The batched Random auto-reset"), so
the measurement runs in two processes, one building the old revision's envs first and one the new one's,
and the reported ratio is the geometric mean of the two medians.

Modes: ``single`` (one env, model backend), ``batched`` (the batched VectorEnv, 1,024 envs) and ``bullet``
(one env, PyBullet backend), each driven by the lead compensator of Yong eq. (17) along the task at
20 mm/s; episode resets are not timed (the vector env resets inside its step, as in training).

Run: ``python benchmarks/compare_revisions.py REV HEAD [--mode single|batched|bullet] [--samples 60]
[--tasks straight,step,curved,random]``.
"""

from __future__ import annotations

import argparse
import importlib
import json
import math
import pathlib
import re
import statistics
import subprocess
import sys
import tarfile
import tempfile
import time
from typing import Any

import numpy as np

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    tomllib = None  # type: ignore[assignment]

ROOT = pathlib.Path(__file__).resolve().parent.parent
TASKS = ("straight", "step", "curved", "random")
MODES = {"single": ("model", 400), "batched": ("model", 10), "bullet": ("pybullet", 40)}  # backend, steps/sample
NUM_ENVS = 1024
OLD_ROOT = "edgefollow_old"
#: Which revision's envs a measuring process builds (and so loads and runs) first: one process each.
FIRSTS = ("old", "new")
IMPORT = re.compile(r"\bedgefollow(?=[.\s:])")  # the import root in imports and entry-point strings


def package_dirs(revision: str) -> dict[str, str]:
    """Package -> source folder of the import root at ``revision`` (its pyproject's ``package-dir``)."""
    if tomllib is None:
        raise SystemExit("compare_revisions: needs Python >= 3.11 (tomllib) to read the revisions' pyproject")
    text = git("show", f"{revision}:pyproject.toml").decode()
    return dict(tomllib.loads(text)["tool"]["setuptools"]["package-dir"])


def git(*args: str) -> bytes:
    out = subprocess.run(["git", "-C", str(ROOT), *args], capture_output=True, check=False)
    if out.returncode:
        raise SystemExit(f"revision: git {' '.join(args)} failed: {out.stderr.decode().strip()}")
    return out.stdout


def export(revision: str, dest: pathlib.Path) -> None:
    """The package of ``revision`` as an import tree under ``dest`` (dest/tree/edgefollow/...)."""
    mapping = package_dirs(revision)
    raw = dest / "raw"
    raw.mkdir(parents=True)
    tar_path = dest / "src.tar"
    tar_path.write_bytes(git("archive", "--format=tar", revision, *sorted(set(mapping.values()))))
    with tarfile.open(tar_path) as tar:
        safe = {"filter": "data"} if hasattr(tarfile, "data_filter") else {}  # Python >= 3.10.12 / 3.11.4
        tar.extractall(raw, **safe)  # noqa: S202 - our own git archive
    for package, source in sorted(mapping.items()):  # parents first: edgefollow before edgefollow.envs
        target = dest / "tree" / package.replace(".", "/")
        target.parent.mkdir(parents=True, exist_ok=True)
        (raw / source).rename(target)


def rename_root(tree: pathlib.Path) -> None:
    """Move ``tree/edgefollow`` to ``tree/edgefollow_old`` and rewrite the import root in its sources."""
    (tree / "edgefollow").rename(tree / OLD_ROOT)
    for path in (tree / OLD_ROOT).rglob("*.py"):
        path.write_text(IMPORT.sub(OLD_ROOT, path.read_text()))


class LeadLoop:
    """One env (or the vector env) of a revision, driven by that revision's lead compensator (Yong eq. 17)."""

    def __init__(self, root: str, mode: str, task: str) -> None:
        plants = importlib.import_module(f"{root}.baselines.plants")
        self.lead = (plants.LEAD_GAIN_M_PER_S_PER_N, plants.LEAD_ZERO, plants.LEAD_POLE)
        backend, self.steps = MODES[mode]
        if mode == "batched":
            vector = importlib.import_module(f"{root}.envs.vector")
            self.env = vector.EdgeFollowVectorEnv(num_envs=NUM_ENVS, task=task)
        else:
            edge_env = importlib.import_module(f"{root}.envs.edge_env")
            self.env = edge_env.EdgeFollowEnv(task=task, backend=backend)
        # The action is v_n scaled to the default limit (as in bench_env.py; the envs keep the default).
        self.vmax = float(importlib.import_module(f"{root}.envs.config").EnvConfig().max_normal_speed)
        self.batched = mode == "batched"
        self.restart()

    def restart(self) -> None:
        self.obs, _ = self.env.reset(seed=0)
        self.v = np.zeros(NUM_ENVS) if self.batched else 0.0
        self.fe = -self.obs[..., 0].astype(np.float64) if self.batched else -float(self.obs[0])

    def step(self) -> bool:
        """One control period; True when the (single) episode ended."""
        gain, zero, pole = self.lead
        if self.batched:
            fe = -self.obs[:, 0].astype(np.float64)
            self.v = pole * self.v + gain * (fe - zero * self.fe)
            self.fe = fe
            self.obs, _, term, trunc, _ = self.env.step(np.clip(self.v / self.vmax, -1.0, 1.0)[:, None])
            done = term | trunc
            self.v[done], self.fe[done] = 0.0, -self.obs[done, 0]
            return False
        fe = -float(self.obs[0])
        self.v = pole * self.v + gain * (fe - zero * self.fe)
        self.fe = fe
        action = np.array([max(-1.0, min(1.0, self.v / self.vmax))], dtype=np.float32)
        self.obs, _, term, trunc, _ = self.env.step(action)
        return bool(term or trunc)

    def sample(self) -> float:
        """Seconds per env step over ``steps`` periods (resets of single envs excluded)."""
        total = 0.0
        for _ in range(self.steps):
            start = time.perf_counter()
            done = self.step()
            total += time.perf_counter() - start
            if done:
                self.restart()
        return total / (self.steps * (NUM_ENVS if self.batched else 1))


def main() -> None:
    args = parse_args()
    if args.trees:  # a child process: measure with the trees exported by the parent
        measure(args)
        return
    with tempfile.TemporaryDirectory() as tmp:
        for name in ("old", "new"):
            export(getattr(args, name), pathlib.Path(tmp) / name)
            if name == "old":
                rename_root(pathlib.Path(tmp) / name / "tree")
        runs = {first: child(args, tmp, first) for first in FIRSTS}
    print(f"{args.mode}: {args.old} (old) vs {args.new} (new); {args.samples} alternated samples per revision")
    print("ratio = median of the paired ratios new/old, in a process that builds old's envs first and in one that")
    print("builds new's first (the first revision built runs faster), combined as their geometric mean")
    for task in args.tasks.split(","):
        medians = {first: statistics.median(runs[first][task]["ratios"]) for first in FIRSTS}
        speeds = {name: statistics.median(runs[first][task][name] for first in FIRSTS) for name in ("old", "new")}
        ranges = "  ".join(
            f"{first} first {medians[first]:.3f} (IQR {q[0]:.3f}-{q[1]:.3f})"
            for first in FIRSTS
            for q in [np.percentile(runs[first][task]["ratios"], [25, 75])]
        )
        print(
            f"{task:9s} old {speeds['old']:11,.0f}  new {speeds['new']:11,.0f} steps/s  "
            f"new/old {math.sqrt(medians['old'] * medians['new']):5.3f}  [{ranges}]"
        )


def parse_args() -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("old", help="git revision measured against (e.g. the previous release)")
    parser.add_argument("new", help="git revision compared with it (e.g. HEAD)")
    parser.add_argument("--samples", type=int, default=60, help="samples per revision and task")
    parser.add_argument("--mode", choices=sorted(MODES), default="single")
    parser.add_argument("--tasks", default=",".join(TASKS), help="comma-separated subset of " + ",".join(TASKS))
    parser.add_argument("--trees", help=argparse.SUPPRESS)  # a child: the exported trees' folder
    parser.add_argument("--first", choices=FIRSTS, default="old", help=argparse.SUPPRESS)  # a child: built first
    args = parser.parse_args()
    unknown = sorted(set(args.tasks.split(",")) - set(TASKS))
    if unknown:
        parser.error(f"--tasks: expected names among {', '.join(TASKS)}, got {', '.join(unknown)}")
    if args.samples < 2:
        parser.error(f"--samples: expected an integer >= 2, got {args.samples}")
    return args


def child(args: argparse.Namespace, trees: str, first: str) -> dict[str, dict[str, Any]]:
    """Run :func:`measure` in a new process that builds ``first``'s envs first; its results by task."""
    command = [sys.executable, __file__, args.old, args.new, "--mode", args.mode, "--samples", str(args.samples)]
    command += ["--tasks", args.tasks, "--trees", trees, "--first", first]
    out = subprocess.run(command, capture_output=True, text=True, check=False)
    if out.returncode:
        raise SystemExit(f"compare_revisions: the measuring process failed:\n{out.stderr.strip()}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def measure(args: argparse.Namespace) -> None:
    """Import both trees, then per task alternate samples (ABBA); print the results as one JSON line."""
    roots = {"old": OLD_ROOT, "new": "edgefollow"}
    for name in ("old", "new"):
        sys.path.insert(0, str(pathlib.Path(args.trees) / name / "tree"))  # ahead of the installed package
    for name in roots.values():
        importlib.import_module(name)
    order = ("old", "new") if args.first == "old" else ("new", "old")
    results = {}
    for task in args.tasks.split(","):
        loops = {name: LeadLoop(roots[name], args.mode, task) for name in order}
        times: dict[str, list[float]] = {"old": [], "new": []}
        for k in range(args.samples):
            for name in ("old", "new") if k % 2 == 0 else ("new", "old"):
                times[name].append(loops[name].sample())
        ratios = [o / n for o, n in zip(times["old"], times["new"], strict=True)]  # throughput new / old
        results[task] = {"ratios": ratios, **{name: 1.0 / statistics.median(times[name]) for name in times}}
        for loop in loops.values():
            loop.env.close()
    print(json.dumps(results))


if __name__ == "__main__":
    main()
