"""Throughput of two git revisions, measured side by side in one process (samples alternated).

Each revision's package is exported (``git archive``) into an import tree in a temporary directory, the
old one under the import root ``edgefollow_old`` (its imports rewritten), so that both are imported into
this one process. Short samples then alternate between the two (ABBA order), so both see the same phases of
the shared machine, and the reported ratio is the median of the samples' paired ratios (new / old).

Modes: ``single`` (one env, model backend), ``batched`` (the batched VectorEnv, 1,024 envs) and ``bullet``
(one env, PyBullet backend), each driven by the lead compensator of Yong eq. (17) along the task at
20 mm/s; episode resets are not timed (the vector env resets inside its step, as in training).

Run: ``python benchmarks/compare_revisions.py REV HEAD [--mode single|batched|bullet] [--samples 60]
[--tasks straight,step,curved,random]``.
"""

from __future__ import annotations

import argparse
import importlib
import pathlib
import re
import statistics
import subprocess
import sys
import tarfile
import tempfile
import time
from types import ModuleType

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
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("old", help="git revision measured against (e.g. the previous release)")
    parser.add_argument("new", help="git revision compared with it (e.g. HEAD)")
    parser.add_argument("--samples", type=int, default=60, help="samples per revision and task")
    parser.add_argument("--mode", choices=sorted(MODES), default="single")
    parser.add_argument("--tasks", default=",".join(TASKS), help="comma-separated subset of " + ",".join(TASKS))
    args = parser.parse_args()
    tasks = args.tasks.split(",")
    unknown = sorted(set(tasks) - set(TASKS))
    if unknown:
        parser.error(f"--tasks: expected names among {', '.join(TASKS)}, got {', '.join(unknown)}")
    if args.samples < 2:
        parser.error(f"--samples: expected an integer >= 2, got {args.samples}")
    with tempfile.TemporaryDirectory() as tmp:
        roots = {}
        for name, root in (("old", OLD_ROOT), ("new", "edgefollow")):
            export(getattr(args, name), pathlib.Path(tmp) / name)
            tree = pathlib.Path(tmp) / name / "tree"
            if name == "old":
                rename_root(tree)
            sys.path.insert(0, str(tree))  # ahead of the installed (editable) package
            roots[name] = root
        for name in ("edgefollow", OLD_ROOT):
            if name in sys.modules:
                raise SystemExit(f"compare_revisions: {name} was imported before the trees were exported")
        modules: list[ModuleType] = [importlib.import_module(root) for root in roots.values()]
        print(f"{args.mode}: {args.old} (old, {modules[0].__file__}) vs {args.new} (new, {modules[1].__file__})")
        print(f"medians of {args.samples} alternated samples per revision; ratio = median of paired ratios new/old")
        for task in tasks:
            loops = {name: LeadLoop(root, args.mode, task) for name, root in roots.items()}
            times: dict[str, list[float]] = {"old": [], "new": []}
            for k in range(args.samples):
                for name in ("old", "new") if k % 2 == 0 else ("new", "old"):
                    times[name].append(loops[name].sample())
            ratios = [o / n for o, n in zip(times["old"], times["new"], strict=True)]  # throughput new / old
            old, new = (1.0 / statistics.median(times[name]) for name in ("old", "new"))
            q1, q3 = np.percentile(ratios, [25, 75])
            print(
                f"{task:9s} old {old:11,.0f}  new {new:11,.0f} steps/s  new/old {statistics.median(ratios):5.3f}"
                f"  (IQR {q1:.3f}-{q3:.3f})"
            )
            for loop in loops.values():
                loop.env.close()


if __name__ == "__main__":
    main()
