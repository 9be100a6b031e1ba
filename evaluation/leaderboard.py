"""Result tables: schemas, atomic CSV writes that replace rows by key, Markdown, paper comparison.

Every table is a CSV of strings with a fixed column order. Re-running an evaluation replaces the
rows whose key columns match instead of appending duplicates; rows are sorted deterministically
(controllers in the paper's order then alphabetically, tasks in catalogue order, numbers numerically).
Writes go to a temporary file in the same directory followed by ``os.replace``, so a crash mid-write
leaves the previous file intact.
"""

from __future__ import annotations

import csv
import io
import pathlib
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

from edgefollow.evaluation.config import CLASSICAL_CONTROLLERS, EVAL_TASKS
from edgefollow.evaluation.provenance import PROVENANCE_COLUMNS

from edgefollow import atomic

Row = dict[str, str]


@dataclass(frozen=True)
class Schema:
    """A table: its columns, key columns and which columns sort numerically.

    ``legacy``: the values of columns added later, for rows written before them (``preview_model`` =
    path: the only window before the column existed).
    """

    name: str
    columns: tuple[str, ...]
    key: tuple[str, ...]
    numeric: tuple[str, ...] = ()
    legacy: tuple[tuple[str, str], ...] = (("preview_model", "path"),)


#: The columns that name a setting (controller, task, backend, preview length and window): every table's key.
SETTING_COLUMNS = ("controller", "task", "backend", "preview_steps", "preview_model")

#: The tolerable-speed columns of a leaderboard row (:class:`~edgefollow.evaluation.speed.SpeedResult`):
#: ``top_speed_mm_s`` the tolerable speed (0 after a low-speed failure; an IQM over training seeds for an
#: agent), ``at_cap`` whether it is censored by the search's cap ("k/n" seeds for an agent),
#: ``low_speed_failure_mm_s`` the lowest failing low speed, ``search_speed_mm_s`` what the scan above the
#: low speeds found, ``failure_reason`` the commonest termination there, ``highest_pass_mm_s`` the highest
#: passing speed evaluated (above the tolerable speed when not monotone).
SPEED_COLUMNS = (
    "top_speed_mm_s",
    "at_cap",
    "low_speed_failure_mm_s",
    "search_speed_mm_s",
    "coarse_top_speed_mm_s",
    "first_failure_mm_s",
    "failure_reason",
    "monotone",
    "highest_pass_mm_s",
)
#: An agent over training seeds: the 95 % interval of its IQM speed, and P(agent > reference) with its interval.
INTERVAL_COLUMNS = (
    "top_speed_ci_low_mm_s",
    "top_speed_ci_high_mm_s",
    "reference",
    "prob_improvement",
    "prob_improvement_ci_low",
    "prob_improvement_ci_high",
)
#: The task's clairvoyant limit (the LP bound of ``edgefollow limit``, read from ``limit.csv``; Random: the lowest
#: over its seeds) and the tolerable speed's share of it; empty when no ``limit.csv`` was found.
LIMIT_COLUMNS = ("limit_mm_s", "limit_share")
LEADERBOARD = Schema(
    "leaderboard.csv",
    (
        *SETTING_COLUMNS,
        *SPEED_COLUMNS,
        *LIMIT_COLUMNS,
        *INTERVAL_COLUMNS,
        "rms_force_error_n",
        "rms_force_error_std_n",
        "rms_ci_low_n",
        "rms_ci_high_n",
        "peak_force_error_n",
        "success_rate_at_trace",
        "mean_abs_normal_velocity_m_s",
        "trace_speed_mm_s",
        "n_seeds",
        "seeds",
        "training_seeds",
        "training_budget",
        *PROVENANCE_COLUMNS,
    ),
    key=SETTING_COLUMNS,
    numeric=("preview_steps",),
)
#: One row per training seed of the agents aggregated in the leaderboard (``agent`` = its zoo name).
LEADERBOARD_SEEDS = Schema(
    "leaderboard_seeds.csv",
    (
        "agent",
        "training_seed",
        *(c for c in LEADERBOARD.columns if c not in (*INTERVAL_COLUMNS, "rms_ci_low_n", "rms_ci_high_n")),
    ),
    key=("agent", "training_seed", *SETTING_COLUMNS),
    numeric=("training_seed", "preview_steps"),
)
SWEEP = Schema(
    "speed_sweep.csv",
    (
        *SETTING_COLUMNS,
        "tangential_speed_mm_s",
        "rms_force_error_n",
        "rms_force_error_std_n",
        "peak_force_error_n",
        "success_rate",
        "n_seeds",
        "seeds",
        "training_seeds",
        *PROVENANCE_COLUMNS,
    ),
    key=(*SETTING_COLUMNS, "tangential_speed_mm_s"),
    numeric=("preview_steps", "tangential_speed_mm_s"),
)
PREVIEW_STUDY = Schema(
    "preview_study.csv",
    (
        *SETTING_COLUMNS,
        "top_speed_mm_s",
        "rms_force_error_n",
        "rms_force_error_std_n",
        "peak_force_error_n",
        "success_rate_at_trace",
        "mean_abs_normal_velocity_m_s",
        "trace_speed_mm_s",
        "n_seeds",
        "seeds",
        "effective_preview_speed",
        "effective_preview_rms",
        "has_maximum_effective_preview",
        *PROVENANCE_COLUMNS,
    ),
    key=SETTING_COLUMNS,
    numeric=("preview_steps",),
)
COMPARISON = Schema(
    "paper_comparison.csv",
    (
        *SETTING_COLUMNS,
        "top_speed_mm_s",
        "paper_top_speed_mm_s",
        "difference_mm_s",
    ),
    key=SETTING_COLUMNS,
    numeric=("preview_steps",),
)

#: Yong §5.2-5.4: tolerable speeds (mm/s) of standard / FEP / FDP on the three tasks.
PAPER_TOP_SPEEDS_MM_S = {
    ("standard", "straight"): 62.0, ("fep", "straight"): 72.0, ("fdp", "straight"): 93.0,
    ("standard", "step"): 23.0, ("fep", "step"): 28.0, ("fdp", "step"): 32.0,
    ("standard", "curved"): 24.0, ("fep", "curved"): 29.0, ("fdp", "curved"): 32.0,
}  # fmt: skip
#: Decimal places of floats in the CSVs (fixed so that re-runs are bit-identical).
FLOAT_DECIMALS = 4


def fmt(value: float | int | bool | str | None, decimals: int = FLOAT_DECIMALS) -> str:
    """Fixed CSV formatting: floats to ``decimals`` places, bools as yes/no, None as ""."""
    if value is None:
        return ""
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        return f"{value:.{decimals}f}"
    return str(value)


def sort_key(schema: Schema, row: Row) -> tuple:
    """Deterministic order: known controllers and tasks first in their canonical order, then by name."""
    parts: list[tuple] = []
    for column in schema.key:
        value = row.get(column, "")
        if column in schema.numeric:
            parts.append((0, float(value) if value else 0.0, ""))
        elif column in ("controller", "task"):
            order = CLASSICAL_CONTROLLERS if column == "controller" else EVAL_TASKS
            parts.append((order.index(value) if value in order else len(order), 0.0, value))
        else:
            parts.append((0, 0.0, value))
    return tuple(parts)


def read_rows(path: pathlib.Path) -> list[Row]:
    """Rows of a CSV (empty if the file does not exist)."""
    if not path.is_file():
        return []
    with path.open(newline="") as handle:
        return list(csv.DictReader(handle))


def render_csv(schema: Schema, rows: Iterable[Row]) -> str:
    """CSV text of ``rows`` in schema column order (missing columns empty, extra ones dropped)."""
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=schema.columns, extrasaction="ignore", lineterminator="\n")
    writer.writeheader()
    for row in rows:
        writer.writerow({column: row.get(column, "") for column in schema.columns})
    return buffer.getvalue()


def write_atomic(path: pathlib.Path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file in the same directory and ``os.replace``."""
    atomic.write_text(path, text)


def upsert(path: pathlib.Path, schema: Schema, rows: Sequence[Row]) -> list[Row]:
    """Merge ``rows`` into the table at ``path`` (same key replaces), sort, write atomically; return all rows."""
    old = [{**dict(schema.legacy), **row} for row in read_rows(path)]  # rows of an older layout keep their meaning
    merged = {_key(schema, row): row for row in old}
    merged.update({_key(schema, row): row for row in rows})
    ordered = sorted(merged.values(), key=lambda row: sort_key(schema, row))
    write_atomic(path, render_csv(schema, ordered))
    return ordered


def _key(schema: Schema, row: Row) -> tuple[str, ...]:
    return tuple(row.get(column, "") for column in schema.key)


def with_limits(rows: Sequence[Row], limits: dict[str, float] | None) -> list[Row]:
    """``rows`` with :data:`LIMIT_COLUMNS` filled from ``limits`` (task -> mm/s; None: left empty)."""
    out = []
    for row in rows:
        limit = (limits or {}).get(row["task"])
        top = row.get("top_speed_mm_s", "")
        share = fmt(float(top) / limit, 3) if limit and top else ""
        out.append({**row, "limit_mm_s": fmt(limit, 0) if limit is not None else "", "limit_share": share})
    return out


def paper_comparison(leaderboard: Sequence[Row]) -> list[Row]:
    """Our tolerable speeds beside Yong's (difference = ours - paper, mm/s), for the paper's pairs."""
    rows = []
    for row in leaderboard:
        paper = PAPER_TOP_SPEEDS_MM_S.get((row["controller"], row["task"]))
        if paper is None or not row.get("top_speed_mm_s") or row.get("training_seeds"):
            continue
        ours = float(row["top_speed_mm_s"])
        rows.append(
            {
                **{c: row[c] for c in COMPARISON.key},
                "top_speed_mm_s": fmt(ours, 0),
                "paper_top_speed_mm_s": fmt(paper, 0),
                "difference_mm_s": fmt(ours - paper, 0),
            }
        )
    return sorted(rows, key=lambda row: sort_key(COMPARISON, row))


#: Leaderboard columns of the Markdown table (results/leaderboard.md), with their headers ("speed" and
#: "improvement" are composed from several CSV columns: :func:`speed_cell`, :func:`improvement_cell`).
MARKDOWN_COLUMNS = (
    ("controller", "controller"), ("task", "task"), ("backend", "backend"), ("preview_steps", "N_p"),
    ("preview_model", "preview"),
    ("speed", "tolerable speed (mm/s)"), ("limit_mm_s", "limit (mm/s)"), ("limit_share", "share of limit"),
    ("improvement", "P(> fdp)"),
    ("rms", "rms force error @20 mm/s (N)"),
    ("rms_force_error_std_n", "± std (N)"), ("peak_force_error_n", "peak \\|e\\| @20 mm/s (N)"),
    ("n_seeds", "seeds"), ("n_training_seeds", "training seeds"), ("training_budget", "training budget"),
)  # fmt: skip


def speed_cell(row: Row) -> str:
    """The tolerable speed as the tables show it: its interval, "≥" when censored, low-speed failures, passes above.

    "131.0 [118.0, 140.0]" (an agent's IQM over training seeds and its 95 % interval), "≥ 500" (no failure
    up to the cap; for an agent: some seeds at the cap), "0 (fails at 2)" (a low speed failed; the scan above
    it found ``search_speed_mm_s``), "85; passes at 110" (not monotone).
    """
    top = row.get("top_speed_mm_s", "")
    if not top:
        return ""
    capped = row.get("at_cap", "")
    censored = capped == "yes" or ("/" in capped and not capped.startswith("0/"))
    text = ("≥ " if censored else "") + top
    if row.get("top_speed_ci_low_mm_s"):
        text += f" [{row['top_speed_ci_low_mm_s']}, {row['top_speed_ci_high_mm_s']}]"
    if row.get("low_speed_failure_mm_s"):
        scan = row.get("search_speed_mm_s")
        text += f" (fails at {row['low_speed_failure_mm_s']}" + (f"; {scan} above it)" if scan else ")")
    highest = row.get("highest_pass_mm_s", "")
    if row.get("monotone") == "no" and highest and float(highest) > float(top) and not row.get("training_seeds"):
        text += f"; passes at {highest}"
    elif row.get("monotone") == "no" and row.get("training_seeds"):
        text += "; not monotone"
    return text


def improvement_cell(row: Row) -> str:
    """P(agent > reference) with its interval ("" for single agents and classical controllers)."""
    if not row.get("prob_improvement"):
        return ""
    return f"{row['prob_improvement']} [{row['prob_improvement_ci_low']}, {row['prob_improvement_ci_high']}]"


def rms_cell(row: Row) -> str:
    """The rms force error, with its interval for an agent over training seeds."""
    rms = row.get("rms_force_error_n", "")
    return f"{rms} [{row['rms_ci_low_n']}, {row['rms_ci_high_n']}]" if row.get("rms_ci_low_n") else rms


def _display(row: Row) -> Row:
    seeds = row.get("training_seeds", "")
    return {
        **row,
        "speed": speed_cell(row),
        "improvement": improvement_cell(row),
        "rms": rms_cell(row),
        "n_training_seeds": str(len(seeds.split(";"))) if seeds else "",
    }


def markdown_table(rows: Sequence[Row], columns: Sequence[tuple[str, str]] = MARKDOWN_COLUMNS) -> str:
    """A GitHub Markdown table of ``rows`` (``|`` in values escaped)."""
    header = "| " + " | ".join(title for _, title in columns) + " |"
    text = ("controller", "task", "backend", "preview_model", "speed", "improvement", "rms")
    rule = "|" + "|".join("---" if c in text else "---:" for c, _ in columns) + "|"
    body = ["| " + " | ".join(_cell(_display(row).get(c, "")) for c, _ in columns) + " |" for row in rows]
    return "\n".join([header, rule, *body]) + "\n"


def _cell(text: str) -> str:
    return text.replace("|", "\\|")


def leaderboard_markdown(path: pathlib.Path) -> str:
    """The leaderboard CSV at ``path`` as a Markdown table (results/leaderboard.md)."""
    return markdown_table(read_rows(path))
