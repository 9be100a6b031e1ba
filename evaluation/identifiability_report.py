"""``edgefollow identify``: which history length tells the sensor delay and 5x stiffness apart.

For every speed draw of :data:`~edgefollow.evaluation.identifiability.SPEED_RANGES` (default both) and every
history h of :data:`~edgefollow.evaluation.identifiability.HISTORIES`, the probes of
:mod:`edgefollow.evaluation.identifiability` are fitted on training episodes and scored on held-out
episodes. One row per (speed range, h, window) in ``results/identifiability.csv``, with the provenance
columns; the windows are ``all`` (every recorded period), ``settled`` (periods >= ``SETTLED_PERIOD``) and
each K_t band of ``STIFFNESS_BANDS`` (every period). The figure is ``results/figures/identifiability.png``.
``--quick`` (fewer episodes and epochs, h = 1 and 8) writes to ``results/quick/``, never over ``results/``.
"""

from __future__ import annotations

import argparse
import dataclasses
import pathlib
import time
from collections.abc import Sequence
from typing import Any

from edgefollow.evaluation import identifiability as ident
from edgefollow.evaluation.provenance import PROVENANCE_COLUMNS, provenance

from edgefollow.arguments import int_at_least, output_dir

DEFAULT_OUT = pathlib.Path("results")
QUICK_OUT = DEFAULT_OUT / "quick"
RESULT_FILE = "identifiability.csv"
FIGURE = pathlib.Path("figures") / "identifiability.png"
#: The quick run's study (a smoke test of the command, not a measurement).
QUICK = {"train_episodes": 256, "test_episodes": 128, "epochs": 2, "periods": 48}
QUICK_HISTORIES = (1, 8)
#: A history is "enough" when both held-out scores reach these shares (delay accuracy, within sqrt(5)).
TARGETS = (0.9, 0.9)
SCORES = ("delay_accuracy", "stiffness_within_factor", "log10_stiffness_rmse")
COLUMNS = (
    "speed_range_mm_s",
    "history",
    "window",
    *SCORES,
    "episodes",
    "observations",
    "train_episodes",
    "train_observations",
    "exploration_std",
    *PROVENANCE_COLUMNS,
)


def run_study(
    configs: dict[str, ident.StudyConfig], histories: Sequence[int], out: pathlib.Path
) -> list[dict[str, Any]]:
    """Collect, probe and score every (speed range, h); write ``<out>/identifiability.csv`` and the figure."""
    rows: list[dict[str, Any]] = []
    for label, config in configs.items():
        stamp = provenance(config.sha256())
        start = time.perf_counter()
        train = ident.collect(config, config.train_episodes, config.train_seed, pool_seed=config.train_seed + 1)
        test = ident.collect(config, config.test_episodes, config.test_seed, pool_seed=config.test_seed + 1)
        print(f"{label} mm/s: {len(train.obs)} training and {len(test.obs)} held-out observations "
              f"({time.perf_counter() - start:.1f} s)", flush=True)  # fmt: skip
        for history in histories:
            start = time.perf_counter()
            scored = ident.probe_history(train, test, history, config)
            for window, scores in scored.items():
                rows.append({
                    "speed_range_mm_s": label, "history": history, "window": window, **scores,
                    "train_episodes": config.train_episodes, "train_observations": len(train.obs),
                    "exploration_std": config.exploration_std, **stamp,
                })  # fmt: skip
            print(f"  h = {history}: {_summary(scored['all'])} ({time.perf_counter() - start:.1f} s)", flush=True)
    out.mkdir(parents=True, exist_ok=True)
    write_csv(out / RESULT_FILE, rows)
    figure(rows, out / FIGURE)
    return rows


def _summary(row: dict[str, Any]) -> str:
    delay, within = 100 * row["delay_accuracy"], 100 * row["stiffness_within_factor"]
    return f"delay {delay:.1f} %, K_t within sqrt(5) {within:.1f} %, rms log10 K_t {row['log10_stiffness_rmse']:.3f}"


def write_csv(path: pathlib.Path, rows: Sequence[dict[str, Any]]) -> None:
    """The rows, floats to 4 places, written atomically."""
    import csv

    from edgefollow.atomic import atomic_path

    with atomic_path(path) as temporary, open(temporary, "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=COLUMNS)
        writer.writeheader()
        for row in rows:
            writer.writerow({k: f"{v:.4f}" if isinstance(v, float) else v for k, v in row.items()})


def smallest_sufficient(rows: Sequence[dict[str, Any]], label: str, window: str = "all") -> int | None:
    """The smallest h whose held-out scores reach :data:`TARGETS` (None if no h does)."""
    for row in sorted((r for r in rows if r["speed_range_mm_s"] == label and r["window"] == window),
                      key=lambda r: int(r["history"])):  # fmt: skip
        if float(row["delay_accuracy"]) >= TARGETS[0] and float(row["stiffness_within_factor"]) >= TARGETS[1]:
            return int(row["history"])
    return None


def read_csv(path: pathlib.Path) -> list[dict[str, str]]:
    """The rows of an ``identifiability.csv``."""
    import csv

    with open(path, newline="") as handle:
        return list(csv.DictReader(handle))


def markdown_table(rows: Sequence[dict[str, Any]], label: str) -> str:
    """One speed range's table as in docs/results.md: per h, the held-out scores of "all" and "settled"."""
    lines = [
        "| h | delay accuracy, all / settled | K_t within sqrt(5), all / settled | rms log10 K_t, all / settled |",
        "|---|---|---|---|",
    ]
    cell: dict[tuple[int, str], dict[str, Any]] = {
        (int(r["history"]), r["window"]): r for r in rows if r["speed_range_mm_s"] == label
    }
    for h in sorted({h for h, _ in cell}):
        a, s = cell[(h, "all")], cell[(h, "settled")]
        pct = [f"{100 * float(a[n]):.1f} / {100 * float(s[n]):.1f} %" for n in SCORES[:2]]
        rms = f"{float(a[SCORES[2]]):.3f} / {float(s[SCORES[2]]):.3f}"
        lines.append(f"| {h} | {pct[0]} | {pct[1]} | {rms} |")
    return "\n".join(lines)


def figure(rows: Sequence[dict[str, Any]], path: pathlib.Path) -> pathlib.Path:
    """Delay accuracy and the share within sqrt(5) of K_t against h, one line per speed range and window."""
    from edgefollow.evaluation.figures import plt, save_figure, series_colour

    fig, axes = plt.subplots(1, 2, figsize=(10, 4), sharex=True)
    labels = list(dict.fromkeys(r["speed_range_mm_s"] for r in rows))
    for i, label in enumerate(labels):
        for window, style in (("all", "-"), ("settled", "--")):
            part = sorted((r for r in rows if r["speed_range_mm_s"] == label and r["window"] == window),
                          key=lambda r: int(r["history"]))  # fmt: skip
            h = [int(r["history"]) for r in part]
            for ax, name in zip(axes, SCORES[:2], strict=False):
                ax.plot(h, [100 * float(r[name]) for r in part], style, marker="o", color=series_colour(2 * i),
                        label=f"{label} mm/s, {window}")  # fmt: skip
    axes[0].axhline(25.0, color="grey", lw=0.8, ls=":", label="chance (4 classes)")
    for ax, title in zip(axes, ("sensor delay 0-3 periods: accuracy", "K_t within a factor sqrt(5)"), strict=True):
        ax.axhline(100 * TARGETS[0], color="black", lw=0.6, ls=":")
        ax.set(xscale="log", xlabel="history h (periods)", ylabel="held-out episodes (%)", title=title, ylim=(0, 100))
        ticks = sorted({int(r["history"]) for r in rows})
        ax.set_xticks(ticks, [str(v) for v in ticks])
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    return save_figure(fig, path)


def study_configs(speed_ranges: Sequence[str], quick: bool) -> dict[str, ident.StudyConfig]:
    """One study per speed range (the quick run's reduced study with ``quick``)."""
    extra: dict[str, Any] = QUICK if quick else {}
    return {
        label: dataclasses.replace(ident.StudyConfig(), speed_range_m_s=ident.SPEED_RANGES[label], **extra)
        for label in speed_ranges
    }


def register(subparsers: Any) -> None:
    """Add the ``identify`` subcommand."""
    p = subparsers.add_parser(
        "identify",
        help="which history length tells the sensor delay and 5x stiffness apart (probes)",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--speed-ranges", nargs="+", choices=tuple(ident.SPEED_RANGES), default=list(ident.SPEED_RANGES),
                   help="speed draws (mm/s, log-uniform; default: all)")  # fmt: skip
    p.add_argument("--histories", nargs="+", type=_history, default=None, metavar="H",
                   help=f"history lengths (default {' '.join(map(str, ident.HISTORIES))})")  # fmt: skip
    p.add_argument("--quick", action="store_true", help="a small smoke run into results/quick/")
    p.add_argument("--out", type=output_dir, default=None, help="output folder (default results/)")
    p.set_defaults(func=_main)


def _history(text: str) -> int:
    """An argparse type: a history length in 1..max(HISTORIES) (the study's env keeps the longest)."""
    longest = max(ident.HISTORIES)
    value = int_at_least(1, "history")(text)
    if value > longest:
        raise argparse.ArgumentTypeError(
            f"expected a history of at most {longest} periods (the study's env), got {value}"
        )
    return value


def _main(args: argparse.Namespace) -> int:
    histories = tuple(args.histories or (QUICK_HISTORIES if args.quick else ident.HISTORIES))
    out = pathlib.Path(args.out) if args.out is not None else (QUICK_OUT if args.quick else DEFAULT_OUT)
    start = time.process_time()
    rows = run_study(study_configs(args.speed_ranges, args.quick), histories, out)
    for label in args.speed_ranges:
        print(f"{label} mm/s: smallest h with >= {100 * TARGETS[0]:.0f} % delay accuracy and >= "
              f"{100 * TARGETS[1]:.0f} % within sqrt(5): {smallest_sufficient(rows, label)}")  # fmt: skip
    print(f"wrote {out / RESULT_FILE} and {out / FIGURE} ({time.process_time() - start:.0f} CPU-s in this process)")
    return 0
