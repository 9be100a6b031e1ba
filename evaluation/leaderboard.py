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

from edgefollow.envs.tasks import TASK_NAMES
from edgefollow.evaluation.config import CLASSICAL_CONTROLLERS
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

LEADERBOARD = Schema(
    "leaderboard.csv",
    (
        *SETTING_COLUMNS,
        "top_speed_mm_s",
        "coarse_top_speed_mm_s",
        "first_failure_mm_s",
        "monotone",
        "rms_force_error_n",
        "rms_force_error_std_n",
        "peak_force_error_n",
        "success_rate_at_trace",
        "mean_abs_normal_velocity_m_s",
        "trace_speed_mm_s",
        "n_seeds",
        "seeds",
        "training_budget",
        *PROVENANCE_COLUMNS,
    ),
    key=SETTING_COLUMNS,
    numeric=("preview_steps",),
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
            order = CLASSICAL_CONTROLLERS if column == "controller" else TASK_NAMES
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


def paper_comparison(leaderboard: Sequence[Row]) -> list[Row]:
    """Our tolerable speeds beside Yong's (difference = ours - paper, mm/s), for the paper's pairs."""
    rows = []
    for row in leaderboard:
        paper = PAPER_TOP_SPEEDS_MM_S.get((row["controller"], row["task"]))
        if paper is None or not row.get("top_speed_mm_s"):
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


#: Leaderboard columns shown in the README table, with their headers.
MARKDOWN_COLUMNS = (
    ("controller", "controller"), ("task", "task"), ("backend", "backend"), ("preview_steps", "N_p"),
    ("preview_model", "preview"),
    ("top_speed_mm_s", "tolerable speed (mm/s)"), ("rms_force_error_n", "rms force error @20 mm/s (N)"),
    ("rms_force_error_std_n", "± std (N)"), ("peak_force_error_n", "peak |e| @20 mm/s (N)"),
    ("n_seeds", "seeds"), ("training_budget", "training budget"),
)  # fmt: skip


def markdown_table(rows: Sequence[Row], columns: Sequence[tuple[str, str]] = MARKDOWN_COLUMNS) -> str:
    """A GitHub Markdown table of ``rows`` (``|`` in values escaped)."""
    header = "| " + " | ".join(_cell(title) for _, title in columns) + " |"
    text = ("controller", "task", "backend", "preview_model")
    rule = "|" + "|".join("---" if c in text else "---:" for c, _ in columns) + "|"
    body = ["| " + " | ".join(_cell(row.get(c, "")) for c, _ in columns) + " |" for row in rows]
    return "\n".join([header, rule, *body]) + "\n"


def _cell(text: str) -> str:
    return text.replace("|", "\\|")


def leaderboard_markdown(path: pathlib.Path) -> str:
    """The leaderboard CSV at ``path`` as a Markdown table (for the README)."""
    return markdown_table(read_rows(path))
