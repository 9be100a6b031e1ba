"""What the robustness suite's table says: where each controller breaks, how it compares with the standard.

``where_it_breaks``: per controller, task and axis, the perturbation that lowers its tolerable speed most
and the ratio to its nominal speed; an entry below :data:`~edgefollow.evaluation.robustness.BREAK_RATIO`
(or a low-speed failure) counts as broken.

``against_the_standard``: per controller and task, whether it holds (keeps ``BREAK_RATIO`` of its own
nominal speed, no low-speed failure) at every perturbation where the standard controller holds, the
first perturbation where it does not, and where it holds beyond the standard controller. Both are pure
functions of the suite's rows (``robustness.csv``); ``robustness_figure`` draws the rows.
"""

from __future__ import annotations

import pathlib

from edgefollow.evaluation.leaderboard import Row
from edgefollow.evaluation.robustness import (
    AXES,
    AXIS_NAMES,
    BREAK_RATIO,
    NOMINAL,
    NOMINAL_LABEL,
    STANDARD,
    setting_key,
)


def where_it_breaks(rows: list[Row]) -> list[Row]:
    """Per (controller, task): for every axis the harshest value and its speed ratio; "broken" below the ratio."""
    out: list[Row] = []
    for who in dict.fromkeys(setting_key(r) for r in rows):
        mine = [r for r in rows if setting_key(r) == who]
        nominal = next((r for r in mine if r["perturbation"] == NOMINAL_LABEL), None)
        if nominal is None:
            continue
        entry: Row = {"controller": who[0], "task": who[1], "nominal_top_speed_mm_s": nominal["top_speed_mm_s"]}
        for axis in dict.fromkeys(r["perturbation"] for r in mine if r["perturbation"] != NOMINAL_LABEL):
            points = [r for r in mine if r["perturbation"] == axis and r.get("ratio_to_nominal")]
            if not points:
                entry[axis] = "n/a (nominal speed 0)"
                continue
            worst = min(points, key=lambda r: (float(r["ratio_to_nominal"]), float(r["value"])))
            broken = [r for r in points if float(r["ratio_to_nominal"]) < BREAK_RATIO or r["low_speed_failure_mm_s"]]
            ratio = float(worst["ratio_to_nominal"])
            text = f"{ratio:.2f} at {_value(worst)}"
            if broken:
                values = ", ".join(_value(r) for r in broken)
                text = f"breaks at {values} ({text}{_reason(worst)})"
            entry[axis] = text
        out.append(entry)
    return out


def _value(row: Row) -> str:
    value = float(row["value"])
    text = f"{value:,.0f}" if value >= 100 else f"{value:g}"
    return f"{text} {row['unit']}".strip()


def _reason(row: Row) -> str:
    if row.get("low_speed_failure_mm_s"):
        return f"; fails at {row['low_speed_failure_mm_s']} mm/s"
    return f"; {row['failure_reason']}" if row.get("failure_reason") and float(row["top_speed_mm_s"]) == 0 else ""


def breaks_markdown(rows: list[Row], axes: tuple[str, ...] = AXIS_NAMES) -> str:
    """The "where each controller breaks" table (Markdown)."""
    entries = where_it_breaks(rows)
    present = [a for a in axes if any(a in e for e in entries)]
    header = "| controller | task | nominal (mm/s) | " + " | ".join(present) + " |"
    rule = "|---|---|---:|" + "---|" * len(present)
    body = [
        f"| {e['controller']} | {e['task']} | {e['nominal_top_speed_mm_s']} | "
        + " | ".join(e.get(a, "") for a in present)
        + " |"
        for e in entries
    ]
    return "\n".join([header, rule, *body]) + "\n"


def holds(row: Row) -> bool | None:
    """True if ``row`` keeps :data:`BREAK_RATIO` of its nominal speed without a low-speed failure; None if unknown."""
    if row.get("low_speed_failure_mm_s"):
        return False
    if not row.get("ratio_to_nominal"):
        return None  # the nominal speed is 0 (or the nominal row is missing): no ratio to judge
    return float(row["ratio_to_nominal"]) >= BREAK_RATIO


def against_the_standard(rows: list[Row], standard: str = STANDARD) -> list[Row]:
    """Per (controller, task): does it hold at every perturbation where ``standard`` holds, and where beyond?

    "Holds" is :func:`holds` (ratio to its own nominal speed). ``holds_where_standard_holds`` is "yes",
    "no (<first axis and value where not>)", "reference" for ``standard`` itself, or "n/a (<why>)" when the
    rows cannot tell (no standard rows for the task, a nominal speed of 0, a perturbation the standard ran
    and the controller did not). ``beyond_standard`` lists the perturbations where the controller holds
    and the standard does not ("none" if none). Perturbations go in :data:`AXES` order, values ascending.
    """
    reference: dict[tuple[str, ...], dict[tuple[str, str], Row]] = {}
    for row in rows:
        if row["controller"] == standard:
            reference.setdefault((row["task"], row["backend"]), {}).setdefault(_point(row), row)
    out: list[Row] = []
    for who in dict.fromkeys(setting_key(r) for r in rows):
        mine = {_point(r): r for r in rows if setting_key(r) == who}
        if who[0] == standard:
            verdict, beyond = "reference", ""
        else:
            verdict, beyond = _against(mine, reference.get((who[1], who[2]), {}))
        out.append({"controller": who[0], "task": who[1], "holds_where_standard_holds": verdict,
                    "beyond_standard": beyond})  # fmt: skip
    return out


def _against(mine: dict[tuple[str, str], Row], theirs: dict[tuple[str, str], Row]) -> tuple[str, str]:
    nominal = (NOMINAL_LABEL, "")
    if nominal not in theirs or not float(theirs[nominal]["top_speed_mm_s"]) > 0:
        return "n/a (no nominal speed of the standard controller)", ""
    if nominal not in mine or not float(mine[nominal]["top_speed_mm_s"]) > 0:
        return "n/a (nominal speed 0)", ""
    failed: Row | None = None
    missing: Row | None = None
    beyond: list[Row] = []
    for point in sorted((set(mine) | set(theirs)) - {nominal}, key=_order):
        standard_holds = holds(theirs[point]) if point in theirs else None
        it_holds = holds(mine[point]) if point in mine else None
        if standard_holds and it_holds is None:
            missing = missing or theirs[point]
        elif standard_holds and not it_holds:
            failed = failed or mine[point]
        elif standard_holds is False and it_holds:
            beyond.append(mine[point])
    axes = dict.fromkeys(r["perturbation"] for r in beyond)
    text = "; ".join(f"{a} " + ", ".join(_value(r) for r in beyond if r["perturbation"] == a) for a in axes)
    if failed is not None:
        return f"no ({_label(failed)}: {_shortfall(failed)})", text or "none"
    if missing is not None:
        return f"n/a (no row at {_label(missing)})", text or "none"
    return "yes", text or "none"


def _point(row: Row) -> tuple[str, str]:
    return row["perturbation"], row["value"]


def _order(point: tuple[str, str]) -> tuple[int, float]:
    axis, value = point
    return (AXIS_NAMES.index(axis) if axis in AXIS_NAMES else len(AXIS_NAMES)), float(value or 0)


def _label(row: Row) -> str:
    return f"{row['perturbation']} {_value(row)}"


def _shortfall(row: Row) -> str:
    if row.get("low_speed_failure_mm_s"):
        return f"fails at {row['low_speed_failure_mm_s']} mm/s"
    return f"{float(row['ratio_to_nominal']):.2f}× nominal" if row.get("ratio_to_nominal") else "no ratio"


def against_markdown(rows: list[Row]) -> str:
    """The "against the standard controller" table (Markdown)."""
    header = "| controller | task | holds wherever the standard holds | beyond the standard |"
    body = [
        f"| {e['controller']} | {e['task']} | {e['holds_where_standard_holds']} | {e['beyond_standard']} |"
        for e in against_the_standard(rows)
    ]
    return "\n".join([header, "|---|---|---|---|", *body]) + "\n"


def robustness_figure(rows: list[Row], out: pathlib.Path) -> pathlib.Path:
    """Tolerable speed against each perturbation (columns) per task (rows), one line per controller."""
    import numpy as np
    from edgefollow.evaluation.figures import plt, save_figure, series_colour

    axes_present = [a for a in AXES if any(r["perturbation"] == a.name for r in rows)]
    tasks = list(dict.fromkeys(r["task"] for r in rows))
    fig, grid = plt.subplots(
        len(tasks), len(axes_present), figsize=(3.4 * len(axes_present), 3.2 * len(tasks) + 0.8), squeeze=False
    )
    controllers = list(dict.fromkeys(r["controller"] + _model(r) for r in rows))
    for i, task in enumerate(tasks):
        for j, axis in enumerate(axes_present):
            ax = grid[i, j]
            for k, name in enumerate(controllers):
                mine = [r for r in rows if r["task"] == task and r["controller"] + _model(r) == name]
                nominal = [r for r in mine if r["perturbation"] == NOMINAL_LABEL]
                points = sorted(
                    [(float(r["value"]), r) for r in mine if r["perturbation"] == axis.name]
                    + [(float(axis.nominal), r) for r in nominal],
                    key=lambda p: p[0],
                )
                if not points:
                    continue
                x = np.array([p[0] for p in points])
                y = np.array([float(p[1]["top_speed_mm_s"]) for p in points])
                style = "s--" if name.endswith(")") else "o-"
                ax.plot(x, y, style, ms=3, lw=1, color=series_colour(k), label=name)
                lo = [p[1].get("top_speed_ci_low_mm_s") for p in points]
                if all(lo):
                    hi = [float(p[1]["top_speed_ci_high_mm_s"]) for p in points]
                    ax.fill_between(x, [float(v) for v in lo], hi, color=series_colour(k), alpha=0.15, lw=0)
            ax.axvline(float(axis.nominal), color="grey", lw=0.8, ls=":")
            if axis.name == "stiffness":
                ax.set_xscale("log")
            ax.set_xlabel(f"{axis.name} ({axis.unit})" if axis.unit else axis.name)
            ax.set_title(f"{task}: {axis.name}", fontsize=9)
            if j == 0:
                ax.set_ylabel("tolerable speed (mm/s)")
    handles, labels = grid[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncols=min(len(labels), 7), fontsize=7)
    fig.suptitle(
        "Robustness: one perturbation at a time (dotted: nominal)\n"
        "agents: IQM over training seeds, band: 95 % interval; 0: failed a low speed or every speed",
        fontsize=9,
    )
    fig.tight_layout(rect=(0, 0.08, 1, 0.96))
    return save_figure(fig, out / "robustness.png")


def _model(row: Row) -> str:
    return "" if row["preview_model"] == NOMINAL.preview_model else f" ({row['preview_model']})"
