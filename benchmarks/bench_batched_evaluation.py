"""The model backend's evaluation on single envs (``--no-batch``) and batched, side by side in one run.

Targets (docs/design.md §5): ``edgefollow robustness`` (its default grid) and the test-split stage of the
full protocol (``evaluate --config configs/experiments/test_split.yaml``) each run twice as subprocesses,
once with ``--no-batch``, once batched; the CPU time of each is its process's and its worker processes'
(``os.wait4``), beside the wall time (the machine may be shared: the CPU time is the comparable number).
Every CSV both runs write is compared cell for cell, provenance columns aside, and, with ``--reference``,
with the committed files. ``search``: one controller's tolerable-speed search on Curved (model backend,
5 seeds, no sweep) in this process (one worker), single envs then batched.

Run: ``python benchmarks/bench_batched_evaluation.py [--targets robustness,test-split,search] [--workers 2]
[--out /tmp/bench_batched] [--reference results] [--controller fdp] [--modes single,batched]
[--robustness-controllers standard fdp ppo ...]`` (the suite's single-env run on its default grid takes
over an hour of wall time on two cores: ``--robustness-controllers`` measures a subset side by side, and
``--modes batched`` the whole grid batched against ``--reference``).
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import os
import pathlib
import shutil
import subprocess
import sys
import time

ROOT = pathlib.Path(__file__).resolve().parent.parent
TARGETS = ("robustness", "test-split", "search")
MODES = ("single", "batched")
COMMANDS = {
    "robustness": ["robustness"],
    "test-split": ["evaluate", "--config", str(ROOT / "configs/experiments/test_split.yaml")],
}
#: Where each target's files are in the committed results folder.
REFERENCE = {"robustness": ".", "test-split": "test_split"}


def run_command(argv: list[str], out: pathlib.Path) -> tuple[float, float]:
    """(CPU s of the process and its children, wall s) of ``python -m edgefollow <argv> --out out``."""
    command = [sys.executable, "-m", "edgefollow", *argv, "--out", str(out), "--no-progress", "--skip-figures"]
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    start = time.perf_counter()
    process = subprocess.Popen(command, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    stderr = process.stderr.read() if process.stderr else ""
    _, status, usage = os.wait4(process.pid, 0)
    process.returncode = os.waitstatus_to_exitcode(status)
    wall = time.perf_counter() - start
    if process.returncode:
        raise SystemExit(f"{' '.join(command)} failed ({process.returncode}):\n{stderr[-2000:]}")
    return usage.ru_utime + usage.ru_stime, wall


def tables(folder: pathlib.Path, names: set[str] | None = None) -> dict[str, list[dict[str, str]]]:
    """Every CSV under ``folder`` (by file name), provenance columns dropped."""
    from edgefollow.evaluation.provenance import PROVENANCE_COLUMNS

    out = {}
    for path in sorted(folder.rglob("*.csv")):
        if names is not None and path.name not in names:
            continue
        with path.open(newline="") as handle:
            rows = list(csv.DictReader(handle))
        out[path.name] = [{k: v for k, v in r.items() if k not in PROVENANCE_COLUMNS} for r in rows]
    return out


def differences(a: dict[str, list[dict[str, str]]], b: dict[str, list[dict[str, str]]]) -> list[str]:
    """The files and cells where ``a`` and ``b`` differ (empty: equal cell for cell)."""
    found = []
    for name in sorted(set(a) | set(b)):
        rows_a, rows_b = a.get(name), b.get(name)
        if rows_a is None or rows_b is None:
            found.append(f"{name}: only in one")
            continue
        if len(rows_a) != len(rows_b):
            found.append(f"{name}: {len(rows_a)} rows vs {len(rows_b)}")
        for i, (x, y) in enumerate(zip(rows_a, rows_b, strict=False)):
            for column in sorted(set(x) | set(y)):
                if x.get(column) != y.get(column):
                    found.append(f"{name} row {i} {column}: {x.get(column)!r} vs {y.get(column)!r}")
    return found


def bench_command(
    target: str,
    base: pathlib.Path,
    workers: int,
    reference: pathlib.Path | None,
    modes: tuple[str, ...] = MODES,
    controllers: list[str] | None = None,
) -> None:
    """Single envs then batched for one target: CPU and wall time, ratio, and the CSV comparison.

    ``controllers``: the robustness suite's controllers (default: its own); the committed rows of the others
    are left out of the comparison with ``reference``.
    """
    times = {}
    extra_args = ["--controllers", *controllers] if controllers and target == "robustness" else []
    for mode in modes:
        shutil.rmtree(base / target / mode, ignore_errors=True)  # robustness.csv is merged into, not replaced
        argv = [
            *COMMANDS[target],
            *extra_args,
            "--workers",
            str(workers),
            *(["--no-batch"] if mode == "single" else []),
        ]
        times[mode] = run_command(argv, base / target / mode)
        print(f"{target:11s} {mode:8s} CPU {times[mode][0]:8.1f} s  wall {times[mode][1]:8.1f} s", flush=True)
    found = {mode: tables(base / target / mode) for mode in modes}
    if len(modes) == 2:
        (cpu_single, wall_single), (cpu_batched, wall_batched) = times["single"], times["batched"]
        print(
            f"{target:11s} single/batched: CPU {cpu_single / cpu_batched:.1f}x, wall {wall_single / wall_batched:.1f}x"
        )
        diff = differences(found["single"], found["batched"])
        verdict = "equal cell for cell" if not diff else diff[:20]
        print(f"{target:11s} batched vs single: {verdict} ({sorted(found['single'])})")
    if reference is not None:
        mode = modes[-1]
        committed = tables(reference / REFERENCE[target], set(found[mode]))
        if extra_args:
            names = {r["controller"] for r in found[mode].get("robustness.csv", [])}
            committed = {k: [r for r in v if r.get("controller", "") in names] for k, v in committed.items()}
        diff = differences(committed, found[mode])
        print(f"{target:11s} {mode} vs {reference}: {'equal cell for cell' if not diff else diff[:20]}")


def bench_search(controller: str) -> None:
    """One controller's tolerable-speed search on Curved (model backend, seeds 0-4), single envs then batched."""
    from edgefollow.evaluation.config import EvaluateConfig, PreviewStudy
    from edgefollow.evaluation.executors import LocalExecutor
    from edgefollow.evaluation.sweep import run_evaluation

    config = EvaluateConfig(
        controllers=(controller,),
        path_controllers=(),
        tasks=("curved",),
        backend="model",
        seeds=(0, 1, 2, 3, 4),
        sweep_speeds_m_s=(),
        training_seeds=(0,),
        preview_study=PreviewStudy(enabled=False),
    )
    found = {}
    for batch in (False, True):
        cpu, wall = time.process_time(), time.perf_counter()
        with LocalExecutor(workers=1, progress=False, batch=batch) as executor:
            results = run_evaluation(config, executor)
        cpu, wall = time.process_time() - cpu, time.perf_counter() - wall
        (study,) = results.main
        found[batch] = dataclasses.astuple(results.speeds[study])
        episodes = sum(len(job.seeds) for job in results.jobs)
        mode = "batched" if batch else "single"
        print(f"search {controller} curved {mode:8s} CPU {cpu:6.1f} s  wall {wall:6.1f} s  ({episodes} episodes)")
    same = "the same" if found[False] == found[True] else "DIFFERENT"
    print(f"search {controller} curved: tolerable speed {found[True][0] * 1e3:.0f} mm/s, {same} single and batched")


def main() -> None:
    """Parse the arguments and run the targets."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--targets", default=",".join(TARGETS), help="comma-separated subset of " + ",".join(TARGETS))
    parser.add_argument("--workers", type=int, default=2, help="worker processes of the subprocess commands")
    parser.add_argument("--out", type=pathlib.Path, default=pathlib.Path("/tmp/bench_batched_evaluation"))
    parser.add_argument("--reference", type=pathlib.Path, help="a results folder to compare the CSVs with")
    parser.add_argument("--controller", default="fdp", help="the controller of the search target")
    parser.add_argument("--modes", default=",".join(MODES), help="single,batched (default) or one of them")
    parser.add_argument(
        "--robustness-controllers", nargs="+", help="the robustness target's controllers (default: the suite's)"
    )
    args = parser.parse_args()
    modes = tuple(args.modes.split(","))
    if not modes or any(m not in MODES for m in modes):
        parser.error(f"--modes: expected names from {MODES}, got {args.modes!r}")
    targets = args.targets.split(",")
    unknown = [t for t in targets if t not in TARGETS]
    if unknown:
        parser.error(f"--targets: expected names from {TARGETS}, got {unknown}")
    sys.path.insert(0, str(ROOT))
    for target in targets:
        if target == "search":
            bench_search(args.controller)
        else:
            bench_command(target, args.out, args.workers, args.reference, modes, args.robustness_controllers)


if __name__ == "__main__":
    main()
