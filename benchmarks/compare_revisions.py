"""Model-backend throughput of two git revisions, measured side by side (runs interleaved).

Each revision's package is exported (``git archive``) into a flat import tree in a temporary
directory; the runs alternate between the two, one subprocess each, so both see the same machine
phases. The benchmark functions are this checkout's ``bench_env.single`` / ``bench_env.batched``.

Run: ``python benchmarks/compare_revisions.py dab56e9 HEAD [--rounds 5] [--mode batched|single]
[--tasks straight,step,curved,random]``. Prints medians over the rounds and their ratio (new / old).
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import statistics
import subprocess
import sys
import tarfile
import tempfile

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    tomllib = None  # type: ignore[assignment]

ROOT = pathlib.Path(__file__).resolve().parent.parent
TASKS = ("straight", "step", "curved", "random")
RUN = """
import json, sys
sys.path.insert(0, {bench!r})
import bench_env
calls = {{"batched": lambda t: bench_env.batched(t, 1024, 100), "single": lambda t: bench_env.single(t, 20000)}}
print(json.dumps({{t: calls[{mode!r}](t) for t in {tasks!r}}}))
"""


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


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("old", help="git revision measured first in each round (e.g. the previous release)")
    parser.add_argument("new", help="git revision compared with it (e.g. HEAD)")
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--mode", choices=("batched", "single"), default="batched")
    parser.add_argument("--tasks", default=",".join(TASKS), help="comma-separated subset of " + ",".join(TASKS))
    args = parser.parse_args()
    tasks = args.tasks.split(",")
    unknown = sorted(set(tasks) - set(TASKS))
    if unknown:
        parser.error(f"--tasks: expected names among {', '.join(TASKS)}, got {', '.join(unknown)}")
    if args.rounds < 1:
        parser.error(f"--rounds: expected a positive integer, got {args.rounds}")
    code = RUN.format(bench=str(ROOT / "benchmarks"), mode=args.mode, tasks=tasks)
    with tempfile.TemporaryDirectory() as tmp:
        trees = {}
        for name in ("old", "new"):
            export(getattr(args, name), pathlib.Path(tmp) / name)
            trees[name] = str(pathlib.Path(tmp) / name / "tree")
        runs: dict[str, list[dict[str, float]]] = {"old": [], "new": []}
        for _ in range(args.rounds):
            for name in ("old", "new"):
                env = {**os.environ, "PYTHONPATH": trees[name]}  # ahead of the installed (editable) package
                out = subprocess.run(  # run from the tree: the current directory comes first on sys.path
                    [sys.executable, "-c", code], env=env, cwd=trees[name], capture_output=True, text=True
                )
                if out.returncode:
                    raise SystemExit(f"{name} ({getattr(args, name)}): the benchmark failed:\n{out.stderr}")
                runs[name].append(json.loads(out.stdout.strip().splitlines()[-1]))
    print(f"{args.mode}, medians of {args.rounds} interleaved rounds: {args.old} (old) vs {args.new} (new)")
    for task in tasks:
        old = statistics.median(r[task] for r in runs["old"])
        new = statistics.median(r[task] for r in runs["new"])
        print(f"{task:9s} old {old:11,.0f}  new {new:11,.0f} steps/s  new/old {new / old:5.2f}")


if __name__ == "__main__":
    main()
