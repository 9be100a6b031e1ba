"""Rows of the result tables, built from :class:`~edgefollow.evaluation.sweep.EvaluationResults`.

Speeds are m/s inside and mm/s only in column names and values of the CSVs.

Effective preview length (preview study): for each (controller, task), ``effective_preview_speed``
is the smallest N_p from which on the tolerable speed stays within ``SPEED_PLATEAU_TOLERANCE_M_S``
(1 mm/s, the search resolution) of its value at the longest studied N_p, and
``effective_preview_rms`` the smallest N_p from which on the rms force error at the trace speed stays
within ``RMS_PLATEAU_TOLERANCE`` (relative) of its value there. Longer previews change nothing beyond
them; a value below the longest studied N_p means there is a maximum effective preview length
(``has_maximum_effective_preview``).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

from edgefollow.envs.config import EnvConfig
from edgefollow.evaluation.leaderboard import Row, fmt
from edgefollow.evaluation.metrics import summarize
from edgefollow.evaluation.sweep import EvaluationResults, Study

#: The env's default preview window (design.md §2); rows of another model are labelled with it.
DEFAULT_PREVIEW_MODEL = EnvConfig.preview_model
#: mm per m, for display columns.
MM_PER_M = 1000.0
#: Relative rms difference (dimensionless) that counts as "no further change".
RMS_PLATEAU_TOLERANCE = 0.02
#: Tolerable-speed difference (m/s) that counts as "no further change": one search step.
SPEED_PLATEAU_TOLERANCE_M_S = 0.001


def mm_s(speed: float | None) -> str:
    """A speed (m/s) as whole mm/s ("" for None); the search grid is 1 mm/s."""
    return "" if speed is None else str(round(speed * MM_PER_M))


def _identity(study: Study) -> Row:
    s = study.setting
    return {
        "controller": s.controller,
        "task": s.task,
        "backend": s.backend,
        "preview_steps": str(s.preview_steps),
        "preview_model": s.preview_model,
        "n_seeds": str(len(study.seeds)),
        "seeds": ";".join(str(seed) for seed in study.seeds),
    }


def _at_trace(results: EvaluationResults, study: Study) -> Row:
    trace = results.config.trace_speed_m_s
    summary = summarize(results.result(study, trace).episodes)
    return {
        "rms_force_error_n": fmt(summary.rms_force_error),
        "rms_force_error_std_n": fmt(summary.rms_force_error_std),
        "peak_force_error_n": fmt(summary.peak_force_error),
        "success_rate_at_trace": fmt(summary.success_rate),
        "mean_abs_normal_velocity_m_s": fmt(summary.mean_abs_normal_velocity, 6),
        "trace_speed_mm_s": mm_s(trace),
    }


def leaderboard_rows(results: EvaluationResults, provenance: Row) -> list[Row]:
    """One row per leaderboard study."""
    rows = []
    for study in results.main:
        speed = results.speeds[study]
        budget = results.result(study, results.config.trace_speed_m_s).training_budget
        rows.append({
            **_identity(study),
            "top_speed_mm_s": mm_s(speed.top_speed),
            "coarse_top_speed_mm_s": mm_s(speed.coarse_top_speed),
            "first_failure_mm_s": mm_s(speed.first_failure),
            "monotone": fmt(speed.monotone),
            **_at_trace(results, study),
            "training_budget": budget,
            **provenance,
        })  # fmt: skip
    return rows


def sweep_rows(results: EvaluationResults, provenance: Row) -> list[Row]:
    """One row per leaderboard study and sweep speed."""
    rows = []
    for study in results.main:
        for speed in results.config.sweep_speeds_m_s:
            summary = summarize(results.result(study, speed).episodes)
            rows.append({
                **_identity(study),
                "tangential_speed_mm_s": mm_s(speed),
                "rms_force_error_n": fmt(summary.rms_force_error),
                "rms_force_error_std_n": fmt(summary.rms_force_error_std),
                "peak_force_error_n": fmt(summary.peak_force_error),
                "success_rate": fmt(summary.success_rate),
                **provenance,
            })  # fmt: skip
    return rows


def preview_rows(results: EvaluationResults, provenance: Row) -> list[Row]:
    """One row per preview-study study, with the effective preview lengths of its (controller, task)."""
    rows = [
        {**_identity(s), "top_speed_mm_s": mm_s(results.speeds[s].top_speed), **_at_trace(results, s), **provenance}
        for s in results.preview
    ]
    for row in rows:
        group = [r for r in rows if _group(r) == _group(row)]
        row["effective_preview_speed"], row["effective_preview_rms"] = effective_preview(group)
        longest = max(int(r["preview_steps"]) for r in group)
        effective = max(int(row["effective_preview_speed"]), int(row["effective_preview_rms"]))
        row["has_maximum_effective_preview"] = fmt(effective < longest)
    return rows


def _group(row: Row) -> tuple[str, str, str]:
    """The (controller, task, preview model) of a preview-study row: its N_p curve."""
    return row["controller"], row["task"], row["preview_model"]


def effective_preview(group: Sequence[Row]) -> tuple[str, str]:
    """(effective N_p for tolerable speed, for rms) of one (controller, task) group (see module doc)."""
    ordered = sorted(group, key=lambda r: int(r["preview_steps"]))
    steps = [int(r["preview_steps"]) for r in ordered]
    speeds = [float(r["top_speed_mm_s"]) / MM_PER_M for r in ordered]
    rms = [float(r["rms_force_error_n"]) for r in ordered]
    by_speed = plateau_start(steps, speeds, lambda v, end: abs(v - end) <= SPEED_PLATEAU_TOLERANCE_M_S + 1e-12)
    by_rms = plateau_start(steps, rms, lambda v, end: abs(v - end) <= RMS_PLATEAU_TOLERANCE * abs(end))
    return str(by_speed), str(by_rms)


def plateau_start(steps: Sequence[int], values: Sequence[float], close: Callable[[float, float], bool]) -> int:
    """The smallest step from which on every value is ``close`` to the last one."""
    start = steps[-1]
    for step, value in zip(reversed(steps), reversed(values), strict=True):
        if not close(value, values[-1]):
            break
        start = step
    return start


def traces(results: EvaluationResults) -> dict[str, list[tuple[str, tuple[float, ...]]]]:
    """Task -> [(label, force-error trace (N) of the trace seed at the trace speed)], config order.

    The label is the controller, with " (path)" for rows of the path preview window.
    """
    config = results.config
    out: dict[str, list[tuple[str, tuple[float, ...]]]] = {}
    for study in results.main:
        episodes = results.result(study, config.trace_speed_m_s).episodes
        trace = episodes[study.seeds.index(config.trace_seed)].force_error_trace
        out.setdefault(study.setting.task, []).append((label(study), trace))
    return out


def label(study: Study) -> str:
    """The controller's name, marked " (path)" where the path preview window filled its observations."""
    s = study.setting
    return s.controller if s.preview_model == DEFAULT_PREVIEW_MODEL else f"{s.controller} ({s.preview_model})"
