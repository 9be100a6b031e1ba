"""Write an evaluation's results: CSV tables (merged by key), the resolved config and the figures.

Files under ``out`` (default ``results/``): ``leaderboard.csv``, ``leaderboard_seeds.csv`` (the training
seeds of the agents aggregated in the leaderboard), ``speed_sweep.csv``,
``preview_study.csv``, ``paper_comparison.csv``, ``generalization.csv`` (when Random and the test split
are both in the folder), ``leaderboard.md``, ``evaluate_config.yaml`` and
``figures/*.png``. Tables are merged with earlier runs (rows of the same key are replaced); figures
and the comparison are drawn from the merged tables.
"""

from __future__ import annotations

import pathlib
import sys
from typing import Any

from edgefollow.envs.config import EnvConfig
from edgefollow.evaluation import leaderboard
from edgefollow.evaluation.config import config_sha256, config_yaml
from edgefollow.evaluation.generalization import GENERALIZATION, generalization_markdown, generalization_rows
from edgefollow.evaluation.leaderboard import COMPARISON, LEADERBOARD, LEADERBOARD_SEEDS, PREVIEW_STUDY, SWEEP, Row
from edgefollow.evaluation.provenance import provenance
from edgefollow.evaluation.sweep import EvaluationResults
from edgefollow.evaluation.tables import leaderboard_rows, mm_s, preview_rows, seed_rows, sweep_rows, traces

from edgefollow import atomic

CONFIG_FILE = "evaluate_config.yaml"
MARKDOWN_FILE = "leaderboard.md"
FIGURES_DIR = "figures"


def write_results(
    results: EvaluationResults, out: pathlib.Path, execution: dict[str, Any], draw_figures: bool = True
) -> dict[str, pathlib.Path]:
    """Write every result file of ``results`` under ``out``; return name -> path of what was written."""
    config = results.config
    config_text = config_yaml(config, execution)
    written = {CONFIG_FILE: out / CONFIG_FILE}
    atomic.write_text(written[CONFIG_FILE], config_text)
    stamp = provenance(config_sha256(config))
    rows = leaderboard.with_limits(leaderboard_rows(results, stamp), task_limits(out))
    tables = {
        LEADERBOARD.name: leaderboard.upsert(out / LEADERBOARD.name, LEADERBOARD, rows),
        SWEEP.name: leaderboard.upsert(out / SWEEP.name, SWEEP, sweep_rows(results, stamp)),
    }
    seeds = seed_rows(results, stamp)
    if seeds:
        tables[LEADERBOARD_SEEDS.name] = leaderboard.upsert(out / LEADERBOARD_SEEDS.name, LEADERBOARD_SEEDS, seeds)
    if results.preview:
        tables[PREVIEW_STUDY.name] = leaderboard.upsert(
            out / PREVIEW_STUDY.name, PREVIEW_STUDY, preview_rows(results, stamp)
        )
    gap = generalization_rows(tables[LEADERBOARD.name], tables.get(LEADERBOARD_SEEDS.name, []))
    if gap:  # Random and the test split in the same folder: the generalization gap beside them
        tables[GENERALIZATION.name] = leaderboard.upsert(out / GENERALIZATION.name, GENERALIZATION, gap)
    comparison = leaderboard.paper_comparison(tables[LEADERBOARD.name])
    atomic.write_text(out / COMPARISON.name, leaderboard.render_csv(COMPARISON, comparison))
    markdown = leaderboard.markdown_table(tables[LEADERBOARD.name])
    if GENERALIZATION.name in tables:
        markdown += "\n## Generalization: train split (Random) vs test split\n\n"
        markdown += generalization_markdown(tables[GENERALIZATION.name])
    atomic.write_text(out / MARKDOWN_FILE, markdown)
    written.update({name: out / name for name in (*tables, COMPARISON.name, MARKDOWN_FILE)})
    if draw_figures:
        written.update(draw(results, tables, out / FIGURES_DIR))
    return written


def task_limits(out: pathlib.Path) -> dict[str, float] | None:
    """Task -> clairvoyant limit (mm/s) from ``<out>/limit.csv``, else ``results/limit.csv``; None (with a note)."""
    from edgefollow.evaluation.limit import LIMIT_FILE, read_limits

    for path in (out / LIMIT_FILE, pathlib.Path("results") / LIMIT_FILE):
        limits = read_limits(path)
        if limits is not None:
            return limits
    print(f"note: no {out / LIMIT_FILE} or results/{LIMIT_FILE}: the leaderboard's limit columns stay empty "
          "(compute them with 'edgefollow limit')", file=sys.stderr)  # fmt: skip
    return None


def draw(results: EvaluationResults, tables: dict[str, list[Row]], out: pathlib.Path) -> dict[str, pathlib.Path]:
    """Draw the figures of this run's backend and N_p from the merged tables."""
    from edgefollow.evaluation import figures  # matplotlib only when drawing

    config = results.config
    same = _matches(config.backend, config.preview_steps)
    period = EnvConfig.from_kwargs(dict(config.env_options)).period
    paths = []
    for task, task_traces in traces(results).items():
        paths.append(figures.trace_figure(task, task_traces, period, mm_s(config.trace_speed_m_s), out))
    sweep = [r for r in tables[SWEEP.name] if same(r)]
    for task in dict.fromkeys(r["task"] for r in sweep):
        paths.append(figures.rms_figure(task, sweep, out))
    paths.append(figures.tolerable_speed_figure([r for r in tables[LEADERBOARD.name] if same(r)], out))
    study = [r for r in tables.get(PREVIEW_STUDY.name, []) if r["backend"] == config.backend]
    if study:
        paths.append(figures.preview_figure(study, out))
    return {f"{FIGURES_DIR}/{p.name}": p for p in paths}


def _matches(backend: str, preview_steps: int) -> Any:
    def same(row: Row) -> bool:
        return row["backend"] == backend and row["preview_steps"] == str(preview_steps)

    return same
