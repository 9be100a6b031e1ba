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

import dataclasses
from collections import Counter
from collections.abc import Callable, Sequence

import numpy as np
from edgefollow.envs.config import EnvConfig
from edgefollow.evaluation.leaderboard import INTERVAL_COLUMNS, Row, fmt
from edgefollow.evaluation.metrics import summarize
from edgefollow.evaluation.runner import Setting
from edgefollow.evaluation.speed import SpeedResult
from edgefollow.evaluation.statistics import iqm, iqm_interval, probability_of_improvement
from edgefollow.evaluation.sweep import EvaluationResults, Study

#: The env's default preview window (docs/design.md §2); rows of another model are labelled with it.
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


#: Columns that only an agent's aggregate over training seeds fills.
AGGREGATE_ONLY = (*INTERVAL_COLUMNS, "rms_ci_low_n", "rms_ci_high_n", "training_seeds")


def failure_reason(results: EvaluationResults, study: Study, speed: SpeedResult) -> str:
    """The most common termination of the failing seeds at the speed that decided the result ("" if none).

    That speed is the failing low speed, else the first failing coarse speed.
    """
    at = speed.low_speed_failure if speed.low_speed_failure is not None else speed.first_failure
    if at is None:
        return ""
    reasons = Counter(e.termination_reason for e in results.result(study, at).episodes if not e.completed)
    return min(reasons, key=lambda r: (-reasons[r], r)) if reasons else ""


def speed_columns(results: EvaluationResults, study: Study) -> Row:
    """The tolerable-speed columns of a study's row (see :class:`~edgefollow.evaluation.speed.SpeedResult`)."""
    speed = results.speeds[study]
    return {
        "top_speed_mm_s": mm_s(speed.top_speed),
        "at_cap": fmt(speed.at_cap),
        "low_speed_failure_mm_s": mm_s(speed.low_speed_failure),
        "search_speed_mm_s": mm_s(speed.search_speed),
        "coarse_top_speed_mm_s": mm_s(speed.coarse_top_speed),
        "first_failure_mm_s": mm_s(speed.first_failure),
        "failure_reason": failure_reason(results, study, speed),
        "monotone": fmt(speed.monotone),
        "highest_pass_mm_s": mm_s(speed.highest_pass),
    }


def study_row(results: EvaluationResults, study: Study, provenance: Row) -> Row:
    """The leaderboard row of one study (one agent: a classical controller or one training seed)."""
    budget = results.result(study, results.config.trace_speed_m_s).training_budget
    return {
        **_identity(study),
        **speed_columns(results, study),
        **_at_trace(results, study),
        **dict.fromkeys(AGGREGATE_ONLY, ""),
        "training_budget": budget,
        **provenance,
    }


def leaderboard_rows(results: EvaluationResults, provenance: Row) -> list[Row]:
    """One row per leaderboard setting: a controller's study, or the aggregate of an agent's training seeds."""
    seed_of = _seed_specs(results)
    entries: dict[Study | Setting, list[Study]] = {}  # a study, or an agent's setting -> its seeds' studies
    for study in results.main:
        if study.setting.controller in seed_of:
            base = seed_of[study.setting.controller][0]
            entries.setdefault(dataclasses.replace(study.setting, controller=base), []).append(study)
        else:
            entries[study] = [study]
    singles = {key: study_row(results, key, provenance) for key in entries if isinstance(key, Study)}
    ref_name = results.config.reference_controller
    reference = {_setting_key(r): r for r in singles.values() if r["controller"] == ref_name}
    rows = []
    for key, group in entries.items():
        if isinstance(key, Study):
            rows.append(singles[key])
        else:
            seeds = [study_row(results, s, provenance) for s in group]
            trained = [seed_of[s.setting.controller][1] for s in group]
            rows.append(aggregate_row(key.controller, seeds, trained, reference, ref_name))
    return rows


def seed_rows(results: EvaluationResults, provenance: Row) -> list[Row]:
    """One row per training seed of every agent run over training seeds (``leaderboard_seeds.csv``)."""
    seed_of = _seed_specs(results)
    rows = []
    for study in results.main:
        if study.setting.controller in seed_of:
            base, seed = seed_of[study.setting.controller]
            rows.append({**study_row(results, study, provenance), "agent": base, "training_seed": str(seed)})
    return rows


def _seed_specs(results: EvaluationResults) -> dict[str, tuple[str, int]]:
    """Spec -> (agent, training seed), e.g. ``"ppo@3"`` -> ("ppo", 3), for every spec of ``results.seeded``."""
    return {spec: (base, int(spec.rpartition("@")[2])) for base, specs in results.seeded.items() for spec in specs}


def _setting_key(row: Row) -> tuple[str, ...]:
    return tuple(row.get(c, "") for c in ("task", "backend", "preview_steps", "preview_model"))


def aggregate_row(
    base: str, seeds: Sequence[Row], trained: Sequence[int], reference: dict[tuple[str, ...], Row], ref_name: str
) -> Row:
    """The leaderboard row of an agent over its training seeds (module :mod:`~edgefollow.evaluation.statistics`).

    Tolerable speed and rms at the trace speed: the IQM of the seeds' values with a 95 % bootstrap
    interval; ``rms_force_error_std_n`` is the spread (std) over the training seeds; peak: the largest;
    success rate and effort: the mean. ``at_cap``: how many seeds reached the cap ("2/5"; the IQM is then
    a lower bound). ``monotone``: no if any seed was not. The probability of improvement over the
    reference (FDP) at the same setting, if it is in the run.
    """
    first = seeds[0]
    speeds = [float(r["top_speed_mm_s"]) for r in seeds]
    rms = [float(r["rms_force_error_n"]) for r in seeds]
    speed, error = iqm_interval(speeds), iqm_interval(rms)
    capped = sum(r["at_cap"] == "yes" for r in seeds)
    lows = [float(r["low_speed_failure_mm_s"]) for r in seeds if r["low_speed_failure_mm_s"]]
    row = {
        **first,
        "controller": base,
        "training_seeds": ";".join(str(k) for k in trained),
        "top_speed_mm_s": fmt(speed.value, 1),
        "top_speed_ci_low_mm_s": fmt(speed.low, 1),
        "top_speed_ci_high_mm_s": fmt(speed.high, 1),
        "at_cap": f"{capped}/{len(seeds)}",
        "low_speed_failure_mm_s": fmt(min(lows), 0) if lows else "",
        "search_speed_mm_s": "",
        "coarse_top_speed_mm_s": "",
        "first_failure_mm_s": "",
        "failure_reason": "",
        "monotone": fmt(all(r["monotone"] == "yes" for r in seeds)),
        "highest_pass_mm_s": fmt(max(float(r["highest_pass_mm_s"]) for r in seeds), 0),
        "rms_force_error_n": fmt(error.value),
        "rms_force_error_std_n": fmt(float(np.std(rms))),
        "rms_ci_low_n": fmt(error.low),
        "rms_ci_high_n": fmt(error.high),
        "peak_force_error_n": fmt(max(float(r["peak_force_error_n"]) for r in seeds)),
        "success_rate_at_trace": fmt(float(np.mean([float(r["success_rate_at_trace"]) for r in seeds]))),
        "mean_abs_normal_velocity_m_s": fmt(
            float(np.mean([float(r["mean_abs_normal_velocity_m_s"]) for r in seeds])), 6
        ),
    }
    ref = reference.get(_setting_key(first))
    if ref is not None:
        chance = probability_of_improvement(speeds, [float(ref["top_speed_mm_s"])])
        row.update({
            "reference": ref_name,
            "prob_improvement": fmt(chance.value, 2),
            "prob_improvement_ci_low": fmt(chance.low, 2),
            "prob_improvement_ci_high": fmt(chance.high, 2),
        })  # fmt: skip
    return row


def sweep_rows(results: EvaluationResults, provenance: Row) -> list[Row]:
    """One row per leaderboard setting and sweep speed (an agent over training seeds: the IQM of their rms)."""
    rows = []
    seed_of = _seed_specs(results)
    done: set[tuple] = set()
    for study in results.main:
        base = seed_of.get(study.setting.controller, (None, 0))[0]
        if base is not None:
            setting = dataclasses.replace(study.setting, controller=base)
            if setting in done:
                continue
            done.add(setting)
            group = [
                s
                for s in results.main
                if s.setting.controller in results.seeded[base]
                and dataclasses.replace(s.setting, controller=base) == setting
            ]
        for speed in results.config.sweep_speeds_m_s:
            summary = summarize(results.result(study, speed).episodes)
            row = {
                **_identity(study),
                "tangential_speed_mm_s": mm_s(speed),
                "rms_force_error_n": fmt(summary.rms_force_error),
                "rms_force_error_std_n": fmt(summary.rms_force_error_std),
                "peak_force_error_n": fmt(summary.peak_force_error),
                "success_rate": fmt(summary.success_rate),
                "training_seeds": "",
                **provenance,
            }
            if base is not None:
                parts = [summarize(results.result(s, speed).episodes) for s in group]
                per_seed = [p.rms_force_error for p in parts]
                row.update({
                    "controller": base,
                    "training_seeds": ";".join(str(seed_of[s.setting.controller][1]) for s in group),
                    "rms_force_error_n": fmt(float(iqm(per_seed))),
                    "rms_force_error_std_n": fmt(float(np.std(per_seed))),
                    "peak_force_error_n": fmt(max(p.peak_force_error for p in parts)),
                    "success_rate": fmt(float(np.mean([p.success_rate for p in parts]))),
                })  # fmt: skip
            rows.append(row)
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
    seed_of = _seed_specs(results)
    for study in results.main:
        if seed_of.get(study.setting.controller, ("", 0))[1] != 0:
            continue  # an agent over training seeds: the trace of its seed 0, under its name
        episodes = results.result(study, config.trace_speed_m_s).episodes
        trace = episodes[study.seeds.index(config.trace_seed)].force_error_trace
        out.setdefault(study.setting.task, []).append((label(study), trace))
    return out


def label(study: Study) -> str:
    """The controller's name, marked " (path)" where the path preview window filled its observations."""
    s = study.setting
    name = s.controller.rpartition("@")[0] if s.controller.endswith("@0") else s.controller
    return name if s.preview_model == DEFAULT_PREVIEW_MODEL else f"{name} ({s.preview_model})"
