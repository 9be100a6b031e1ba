"""The benchmark's figures (matplotlib Agg, PNG): Yong's Figs. 5-8, 10-12, 14-17 and the preview study.

* ``traces_<task>.png``: force error vs time at the trace speed, one panel per controller, same axes
  (Figs. 5-7 straight, 10-12 step, 14-16 curved).
* ``rms_vs_speed_<task>.png``: rms force error vs tangential speed, one line per controller
  (Figs. 8 and 17); hollow markers where not every seed completed the contour.
* ``tolerable_speed.png``: grouped bars per task, one bar per controller (hatched: the path preview
  window), the paper's values as markers, the task's clairvoyant limit as a dashed line.
* ``preview_study.png``: tolerable speed and rms vs N_p of the preview controllers, with the
  effective preview lengths marked.
"""

from __future__ import annotations

import pathlib
from collections.abc import Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from edgefollow.evaluation.leaderboard import PAPER_TOP_SPEEDS_MM_S, Row  # noqa: E402
from edgefollow.evaluation.tables import DEFAULT_PREVIEW_MODEL  # noqa: E402

from edgefollow.atomic import atomic_path  # noqa: E402

#: Paper figures reproduced by each task's traces and rms curves.
TRACE_FIGURES = {"straight": "Figs. 5-7", "step": "Figs. 10-12", "curved": "Figs. 14-16"}
RMS_FIGURES = {"straight": "Fig. 8", "curved": "Fig. 17"}
#: Figure geometry (inches) and resolution (dots per inch).
PANEL_WIDTH_IN, PANEL_HEIGHT_IN, DPI = 6.4, 1.6, 120
#: Font size (pt) of a figure's multi-line title.
TITLE_FONT_SIZE = 9
BAR_GROUP_WIDTH = 0.8
#: The tolerable-speed figure's title, one clause per line (at the default size the notes were wider than the figure).
TOLERABLE_SPEED_TITLE = (
    "Tolerable tangential speed (bars: ours, hatched: path preview window; black: paper)\n"
    "agents: IQM over training seeds with 95 % bootstrap interval; dashed: the task's clairvoyant limit\n"
    "≥: censored at the cap; 0*: fails a low speed; ~: not monotone"
)
#: The tolerable-speed figure's y range: this times the highest bar, error bar or paper mark (room for labels).
LABEL_HEADROOM = 1.45
#: Gap between a bar's top and its vertical value label, as a fraction of the y range.
LABEL_GAP = 0.01
#: A limit above this fraction of the y range is drawn there, labelled with its value and an arrow.
LIMIT_CLIP = 0.93
#: Colour map and number of distinct colours of the series (controllers and preview windows).
SERIES_COLOURMAP, SERIES_COLOURS = "tab20", 20
#: PNG metadata without the matplotlib version, so that re-runs give identical files.
PNG_METADATA = {"Software": None}


def save_figure(fig: plt.Figure, path: pathlib.Path) -> pathlib.Path:
    """Write ``fig`` as a PNG (DPI, no version metadata: re-runs give identical files) and close it."""
    with atomic_path(path) as temp:
        fig.savefig(temp, dpi=DPI, metadata=PNG_METADATA)
    plt.close(fig)
    return path


def trace_figure(
    task: str, traces: Sequence[tuple[str, Sequence[float]]], period: float, speed_mm_s: str, out: pathlib.Path
) -> pathlib.Path:
    """Force-error traces (N) vs time (s, ``period`` per sample) of each controller on ``task``."""
    fig, axes = plt.subplots(
        len(traces),
        1,
        sharex=True,
        sharey=True,
        squeeze=False,
        figsize=(PANEL_WIDTH_IN, PANEL_HEIGHT_IN * len(traces) + 0.6),
    )
    for ax, (controller, trace) in zip(axes[:, 0], traces, strict=True):
        time = period * np.arange(1, len(trace) + 1)
        ax.plot(time, trace, lw=0.8)
        ax.axhline(0.0, color="0.6", lw=0.5)
        ax.set_ylabel("e (N)")
        ax.set_title(controller, fontsize=9, loc="left")
    axes[-1, 0].set_xlabel("time (s)")
    paper = f" (cf. Yong {TRACE_FIGURES[task]})" if task in TRACE_FIGURES else ""
    fig.suptitle(f"Force error e = f - f_d, {task}, {speed_mm_s} mm/s{paper}", fontsize=10)
    fig.tight_layout()
    return save_figure(fig, out / f"traces_{task.replace(':', '_')}.png")


def row_label(row: Row) -> str:
    """A row's controller, marked " (path)" for rows of the path preview window (docs/design.md §2)."""
    model = row.get("preview_model", DEFAULT_PREVIEW_MODEL) or DEFAULT_PREVIEW_MODEL
    return row["controller"] if model == DEFAULT_PREVIEW_MODEL else f"{row['controller']} ({model})"


def series_colour(index: int) -> tuple[float, ...]:
    """A distinct colour for series ``index`` (20 before repeating: the grid has up to 12 series)."""
    return tuple(plt.get_cmap(SERIES_COLOURMAP)(index % SERIES_COLOURS))


def rms_figure(task: str, sweep: Sequence[Row], out: pathlib.Path) -> pathlib.Path:
    """RMS force error vs tangential speed on ``task``, one line per controller (and preview window)."""
    fig, ax = plt.subplots(figsize=(PANEL_WIDTH_IN, 4.0))
    for i, label in enumerate(dict.fromkeys(row_label(r) for r in sweep if r["task"] == task)):
        rows = [r for r in sweep if r["task"] == task and row_label(r) == label]
        speed = np.array([float(r["tangential_speed_mm_s"]) for r in rows])
        rms = np.array([float(r["rms_force_error_n"]) for r in rows])
        ok = np.array([float(r["success_rate"]) == 1.0 for r in rows])
        style = "o--" if label.endswith(")") else "o-"
        (line,) = ax.plot(speed[ok], rms[ok], style, ms=4, label=label, color=series_colour(i))
        ax.plot(speed[~ok], rms[~ok], "o", ms=4, mfc="none", color=line.get_color())
    paper = f" (cf. Yong {RMS_FIGURES[task]})" if task in RMS_FIGURES else ""
    ax.set(xlabel="tangential speed (mm/s)", ylabel="rms force error (N)", title=f"{task}{paper}")
    ax.set_yscale("log")
    ax.legend(fontsize=8, title="hollow: not all seeds completed", title_fontsize=7)
    fig.tight_layout()
    return save_figure(fig, out / f"rms_vs_speed_{task.replace(':', '_')}.png")


def tolerable_speed_figure(leaderboard: Sequence[Row], out: pathlib.Path) -> pathlib.Path:
    """Grouped bars of tolerable speed (mm/s) per task and controller; the paper's values and the limit over them.

    Rows of the path preview window are hatched bars labelled "<controller> (path)", beside the default
    (geometry) bars; the paper's mark is drawn on both. The task's clairvoyant limit (``limit_mm_s``) is a
    dashed line over its group, clipped (and labelled with its value) where it lies far above the bars. The
    value labels stand vertically above each bar and its error bar, so that neighbours do not overlap.
    """
    tasks = list(dict.fromkeys(r["task"] for r in leaderboard))
    labels_ = list(dict.fromkeys(row_label(r) for r in leaderboard))
    width = BAR_GROUP_WIDTH / max(len(labels_), 1)
    fig, ax = plt.subplots(figsize=(PANEL_WIDTH_IN + 3.0, 5.2))
    texts: list[tuple[float, float, str]] = []
    for i, label in enumerate(labels_):
        x = np.arange(len(tasks)) + (i - (len(labels_) - 1) / 2) * width
        rows = {r["task"]: r for r in leaderboard if row_label(r) == label}
        controller = next(iter(rows.values()))["controller"]
        top = [float(rows[t]["top_speed_mm_s"]) if t in rows else np.nan for t in tasks]
        hatch = "///" if label.endswith(")") else None
        ax.bar(x, top, width, label=label, hatch=hatch, color=series_colour(i))
        low = [_float(rows[t].get("top_speed_ci_low_mm_s")) if t in rows else np.nan for t in tasks]
        high = [_float(rows[t].get("top_speed_ci_high_mm_s")) if t in rows else np.nan for t in tasks]
        if not np.all(np.isnan(low)):  # an agent over training seeds: IQM and its 95 % interval
            err = np.array([np.subtract(top, low), np.subtract(high, top)])
            ax.errorbar(x, top, yerr=err, fmt="none", ecolor="k", elinewidth=0.8, capsize=2)
        paper = [PAPER_TOP_SPEEDS_MM_S.get((controller, t), np.nan) for t in tasks]
        ax.plot(x, paper, "k_", ms=12, mew=2, label="Yong §5" if i == 0 else None)
        for j, t in enumerate(tasks):
            if t in rows:
                texts.append((x[j], float(np.nanmax([top[j], high[j], paper[j]])), _bar_label(rows[t])))
    ceiling = LABEL_HEADROOM * max([y for _, y, _ in texts] + [1.0])
    _limit_lines(ax, tasks, leaderboard, ceiling)
    for x_bar, y, text in texts:
        ax.text(x_bar, y + LABEL_GAP * ceiling, text, rotation=90, ha="center", va="bottom", fontsize=6)
    ax.set_ylim(0.0, ceiling)
    ax.set_xticks(np.arange(len(tasks)), tasks)
    ax.set_ylabel("tolerable speed (mm/s)")
    ax.set_title(TOLERABLE_SPEED_TITLE, fontsize=TITLE_FONT_SIZE)
    ax.legend(fontsize=6, ncols=6, loc="upper center", bbox_to_anchor=(0.5, -0.07))  # below: clear of the limits
    fig.tight_layout()
    return save_figure(fig, out / "tolerable_speed.png")


def _limit_lines(ax: plt.Axes, tasks: Sequence[str], leaderboard: Sequence[Row], ceiling: float) -> None:
    """The clairvoyant limit of each task as a dashed line over its bar group (clipped below ``ceiling``)."""
    limits = {r["task"]: float(r["limit_mm_s"]) for r in leaderboard if r.get("limit_mm_s")}
    for j, task in enumerate(tasks):
        if task not in limits:
            continue
        value = limits[task]
        y = min(value, LIMIT_CLIP * ceiling)
        ax.hlines(y, j - BAR_GROUP_WIDTH / 2, j + BAR_GROUP_WIDTH / 2, colors="k", linestyles="--", lw=1.0)
        mark = "" if value == y else " ↑"
        ax.text(j - BAR_GROUP_WIDTH / 2, y, f"limit {value:.0f}{mark}", ha="left", va="bottom", fontsize=6)


def _float(text: str | None) -> float:
    return float(text) if text else np.nan


def _bar_label(row: Row) -> str:
    """The bar's value: "≥" when censored at the cap, "*" after a low-speed failure, "~" when not monotone."""
    capped = row.get("at_cap", "")
    censored = capped == "yes" or ("/" in capped and not capped.startswith("0/"))
    mark = ("*" if row.get("low_speed_failure_mm_s") else "") + ("~" if row.get("monotone") == "no" else "")
    return ("≥" if censored else "") + f"{float(row['top_speed_mm_s']):.0f}" + mark


def preview_figure(rows: Sequence[Row], out: pathlib.Path) -> pathlib.Path:
    """Tolerable speed and rms at the trace speed vs N_p, per task (columns) and controller (lines)."""
    tasks = list(dict.fromkeys(r["task"] for r in rows))
    width = max(4.0 * len(tasks), PANEL_WIDTH_IN)
    fig, axes = plt.subplots(2, len(tasks), sharex=True, squeeze=False, figsize=(width, 6.4))
    for j, task in enumerate(tasks):
        for label in dict.fromkeys(row_label(r) for r in rows if r["task"] == task):
            group = [r for r in rows if (r["task"], row_label(r)) == (task, label)]
            _preview_lines(axes[0, j], axes[1, j], label, sorted(group, key=lambda r: int(r["preview_steps"])))
        axes[0, j].set(title=task, ylabel="tolerable speed (mm/s)")
        axes[1, j].set(xlabel="preview length N_p (steps)", ylabel="rms force error (N)")
        for ax in axes[:, j]:
            ax.legend(fontsize=7)
    fig.suptitle(_preview_title(rows), fontsize=9)
    fig.tight_layout()
    return save_figure(fig, out / "preview_study.png")


def _preview_lines(speed_ax: plt.Axes, rms_ax: plt.Axes, controller: str, group: Sequence[Row]) -> None:
    n_p = [int(r["preview_steps"]) for r in group]
    speeds = [float(r["top_speed_mm_s"]) for r in group]
    rms = [float(r["rms_force_error_n"]) for r in group]
    speed_ax.plot(
        n_p, speeds, "o-", ms=3, label=f"{controller} (effective N_p = {group[0]['effective_preview_speed']})"
    )
    rms_ax.plot(n_p, rms, "o-", ms=3, label=f"{controller} (effective N_p = {group[0]['effective_preview_rms']})")


def _preview_title(rows: Sequence[Row]) -> str:
    """States whether a maximum effective preview length exists (the CSV's ``has_maximum_effective_preview``)."""
    flags = frozenset(r.get("has_maximum_effective_preview") == "yes" for r in rows)
    longest = max(int(r["preview_steps"]) for r in rows)
    verdict = {frozenset({True}): "exists for every curve", frozenset({False}): f"is not reached by N_p = {longest}"}
    which = verdict.get(flags, "exists for some curves (legend)")
    return f"Preview length study (effective N_p: no change beyond it)\na maximum effective N_p {which}"
