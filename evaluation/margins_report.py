"""``edgefollow margins``: predicted against measured critical stiffness and delay, CSV and figure.

One row per (controller, training seed, task) in ``results/margins.csv``: the linear model's margins
(:mod:`edgefollow.evaluation.margins`), the measured breakpoints (:mod:`edgefollow.evaluation.breakpoints`,
model backend), their ratio, and the provenance columns. The figure ``results/figures/margins.png`` puts
predicted against measured critical stiffness and breaking delay, one point per row. ``--quick`` (the
standard controller and ``ppo@0`` on Curved) writes to ``results/quick/``, never over ``results/``.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import pathlib
from typing import Any

from edgefollow.evaluation.leaderboard import Schema, fmt, upsert
from edgefollow.evaluation.provenance import PROVENANCE_COLUMNS

from edgefollow.arguments import output_dir

#: Controllers of the default run: the classical designs, then every training seed of the stateless agents.
CLASSICAL = ("standard", "fep", "fdp", "fep_nopreview", "fdp_nopreview")
LEARNED = ("ppo", "ppo_robust", "ppo_nopreview", "ppo_np10", "ppo_stiffness", "ppo_path", "sac")
TASKS = ("straight", "curved")
QUICK_CONTROLLERS = ("standard", "ppo@0")
QUICK_TASKS = ("curved",)
DEFAULT_OUT = pathlib.Path("results")
QUICK_OUT = DEFAULT_OUT / "quick"
FIGURE = pathlib.Path("figures") / "margins.png"
COLUMNS = (
    "controller",
    "agent",
    "training_seed",
    "task",
    "predicted_critical_stiffness_n_m",
    "measured_critical_stiffness_n_m",
    "measured_holds_n_m",
    "measured_breaks_n_m",
    "stiffness_ratio",
    "within_25_percent",
    "stiffness_failure_reason",
    "predicted_breaking_delay_periods",
    "measured_breaking_delay_periods",
    "delay_exact",
    "delay_failure_reason",
    "predicted_gain_margin",
    "predicted_phase_margin_deg",
    "predicted_delay_margin_periods",
    "disk_margin",
    "disk_gain_margin",
    "operating_points",
    "jacobian_spread",
    "kcrit_spread",
    "saturated_fraction",
    "fr_check_error",
    "kcrit_at_check_speed_n_m",
    "kcrit_at_holds_n_m",
    "rms_force_error_at_holds_n",
    "nominal_top_speed_mm_s",
    "check_speed_mm_s",
    "backend",
    "seeds",
    *PROVENANCE_COLUMNS,
)
MARGINS = Schema("margins.csv", COLUMNS, ("controller", "task"), (), legacy=())


def register(subparsers: Any) -> None:
    """Add ``margins`` to the top-level CLI's subparsers."""
    p = subparsers.add_parser("margins", help="predicted against measured stability margins of every controller")
    p.add_argument("--controllers", nargs="+", default=None, metavar="NAME", help="default: classical + zoo seeds")
    p.add_argument("--tasks", nargs="+", default=None, choices=TASKS, help="default: straight curved")
    p.add_argument("--quick", action="store_true", help="standard and ppo@0 on Curved, into results/quick/")
    p.add_argument("--out", type=output_dir, default=None, metavar="DIR", help="default results/")
    p.set_defaults(func=run)


def default_controllers() -> tuple[str, ...]:
    """The classical designs and ``name@k`` for every training seed of the :data:`LEARNED` agents in the zoo."""
    from edgefollow.agents.catalogue import zoo_agents, zoo_seeds

    present = set(zoo_agents())
    return (*CLASSICAL, *(f"{n}@{k}" for n in LEARNED if n in present for k in zoo_seeds(n)))


def run(args: argparse.Namespace) -> int:
    """Predict, measure, write the CSV and the figure; returns the exit code."""
    controllers = QUICK_CONTROLLERS if args.quick else tuple(args.controllers or default_controllers())
    tasks = QUICK_TASKS if args.quick else tuple(args.tasks or TASKS)
    out = pathlib.Path(args.out) if args.out is not None else (QUICK_OUT if args.quick else DEFAULT_OUT)
    rows = margin_rows(controllers, tasks)
    merged = upsert(out / MARGINS.name, MARGINS, rows)
    figure(merged, out / FIGURE)
    print(summary(rows))
    print(f"wrote {out / MARGINS.name} and {out / FIGURE}")
    return 0


def run_config(controllers: tuple[str, ...], tasks: tuple[str, ...]) -> dict[str, Any]:
    """Everything that decides the numbers (hashed into ``config_sha256``)."""
    from edgefollow.evaluation import breakpoints, linearize, margins

    constants = (breakpoints.STIFFNESS_CEILING_N_M, breakpoints.STIFFNESS_RATIO, breakpoints.SEEDS)
    probe = (linearize.MULTISINE_BINS, linearize.MULTISINE_AMPLITUDE_N, linearize.TRANSIENT_STEPS)
    return {
        "controllers": list(controllers),
        "tasks": list(tasks),
        "backend": breakpoints.BACKEND,
        "breakpoints": list(constants),
        "linearize": list(probe),
        "operating_speed_m_s": margins.OPERATING_SPEED_M_S,
    }


def margin_rows(controllers: tuple[str, ...], tasks: tuple[str, ...]) -> list[dict[str, Any]]:
    """One row per (controller, task): prediction, measurement, ratio, provenance."""
    from edgefollow.evaluation import breakpoints
    from edgefollow.evaluation.margins import predict
    from edgefollow.evaluation.provenance import provenance
    from edgefollow.evaluation.robustness import agent_layout

    keys = [breakpoints.Key(c, t, *agent_layout(c, 5)) for c in controllers for t in tasks]
    measured = breakpoints.measure(keys)
    config = run_config(controllers, tasks)
    prov = provenance(hashlib.sha256(json.dumps(config, sort_keys=True).encode()).hexdigest())
    rows = []
    for key in keys:
        row = _row(key, predict(key.controller, key.task), measured.get(key))
        rows.append({**row, "seeds": ";".join(map(str, breakpoints.SEEDS)), "backend": breakpoints.BACKEND, **prov})
    return rows


def _row(key: Any, prediction: Any, point: Any) -> dict[str, Any]:
    agent, _, seed = key.controller.partition("@")
    m = prediction.margins
    predicted = m.critical_stiffness_n_m if m is not None else 0.0
    row: dict[str, Any] = {
        "controller": key.controller,
        "agent": agent,
        "training_seed": seed,
        "task": key.task,
        "predicted_critical_stiffness_n_m": fmt(predicted, 0),
        "predicted_breaking_delay_periods": m.breaking_delay_periods if m is not None else 0,
        "predicted_gain_margin": fmt(m.gain_margin, 3) if m is not None else "",
        "predicted_phase_margin_deg": fmt(m.phase_margin_deg, 2) if m is not None else "",
        "predicted_delay_margin_periods": fmt(m.delay_margin_periods, 3) if m is not None else "",
        "disk_margin": fmt(m.disk_margin, 3) if m is not None else "",
        "disk_gain_margin": fmt(m.disk_gain_margin, 3) if m is not None else "",
        "operating_points": prediction.operating_points,
        "jacobian_spread": fmt(prediction.jacobian_spread, 3),
        "kcrit_spread": fmt(prediction.kcrit_spread, 3),
        "saturated_fraction": fmt(prediction.saturated_fraction, 3),
        "fr_check_error": "" if math.isnan(prediction.fr_check_error) else fmt(prediction.fr_check_error, 3),
    }
    if point is None:  # nominal tolerable speed 0: nothing to break
        return row
    measured = point.breaking_stiffness
    ratio = predicted / measured if math.isfinite(measured) else 0.0
    delay = point.breaking_delay
    return {
        **row,
        "measured_critical_stiffness_n_m": fmt(measured, 0) if math.isfinite(measured) else "inf",
        "measured_holds_n_m": fmt(point.stiffness_holds, 0),
        "measured_breaks_n_m": fmt(point.stiffness_breaks, 0) if math.isfinite(point.stiffness_breaks) else "inf",
        "stiffness_ratio": fmt(ratio, 3),
        "within_25_percent": fmt(abs(ratio - 1.0) <= 0.25),
        "stiffness_failure_reason": point.stiffness_reason,
        "measured_breaking_delay_periods": "" if delay is None else delay,
        "delay_exact": fmt(delay is not None and m is not None and delay == m.breaking_delay_periods),
        "delay_failure_reason": point.delay_reason,
        "nominal_top_speed_mm_s": fmt(point.nominal_speed * 1e3, 0),
        "check_speed_mm_s": fmt(point.check_speed * 1e3, 0),
        **(_diagnosis(key, point) if seed else {}),
    }


def _diagnosis(key: Any, point: Any) -> dict[str, Any]:
    """The agent's Jacobian at the check speed: at the nominal stiffness and at the last one that held."""
    from edgefollow.envs.loop import TOTAL_STIFFNESS_N_PER_M
    from edgefollow.evaluation.margins import operating_kcrit

    nominal, _ = operating_kcrit(key.controller, key.task, point.check_speed, TOTAL_STIFFNESS_N_PER_M)
    held, rms = operating_kcrit(key.controller, key.task, point.check_speed, point.stiffness_holds)
    return {
        "kcrit_at_check_speed_n_m": "" if math.isnan(nominal) else fmt(nominal, 0),
        "kcrit_at_holds_n_m": "" if math.isnan(held) else fmt(held, 0),
        "rms_force_error_at_holds_n": "" if math.isnan(rms) else fmt(rms, 3),
    }


def summary(rows: list[dict[str, Any]]) -> str:
    """A plain table of the rows: predicted, measured, ratio, delays."""
    lines = [f"{'controller':<18}{'task':<10}{'K pred':>9}{'K meas':>9}{'ratio':>7}{'d pred':>7}{'d meas':>7}"]
    for r in rows:
        lines.append(
            f"{r['controller']:<18}{r['task']:<10}{r['predicted_critical_stiffness_n_m']:>9}"
            f"{r.get('measured_critical_stiffness_n_m', ''):>9}{r.get('stiffness_ratio', ''):>7}"
            f"{r['predicted_breaking_delay_periods']:>7}{r.get('measured_breaking_delay_periods', ''):>7}"
        )
    return "\n".join(lines)


def figure(rows: list[dict[str, Any]], path: pathlib.Path) -> None:
    """Predicted against measured critical stiffness (log-log, ±25 % band) and breaking delay."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    from edgefollow.atomic import atomic_path

    fig = Figure(figsize=(10.0, 4.6))
    ax_k, ax_d = fig.subplots(1, 2)
    markers = {"straight": "o", "curved": "s"}
    agents = sorted({r["agent"] for r in rows})
    palette = matplotlib.colormaps["tab20"]
    colours = {a: palette(i % palette.N) for i, a in enumerate(agents)}
    for r in rows:
        meas, pred = r.get("measured_critical_stiffness_n_m", ""), float(r["predicted_critical_stiffness_n_m"] or 0)
        style = {"marker": markers.get(r["task"], "o"), "color": colours[r["agent"]], "ls": "none", "ms": 5}
        if meas not in ("", "inf") and pred > 0:
            ax_k.plot(float(meas), pred, **style)
        d_meas, d_pred = r.get("measured_breaking_delay_periods", ""), r["predicted_breaking_delay_periods"]
        if d_meas != "":
            jitter = 0.5 * (agents.index(r["agent"]) - len(agents) / 2) / max(len(agents), 1)
            ax_d.plot(int(d_meas) + jitter, int(d_pred) + jitter, **style)
    lims = [1.0e4, 1.0e5]
    ax_k.plot(lims, lims, "k-", lw=0.8)
    ax_k.fill_between(lims, [0.75 * v for v in lims], [1.25 * v for v in lims], color="grey", alpha=0.2, lw=0)
    ax_k.set(xscale="log", yscale="log", xlim=lims, ylim=lims, xlabel="measured breaking stiffness (N/m)")
    ax_k.set(ylabel="predicted critical stiffness (N/m)", title="stiffness: one point per controller, seed, task")
    ax_d.plot([0, 8], [0, 8], "k-", lw=0.8)
    ax_d.set(xlabel="measured breaking delay (periods)", ylabel="predicted breaking delay (periods)")
    ax_d.set(title="sensor delay", xlim=(-0.5, 8), ylim=(-0.5, 8))
    for a in agents:
        ax_d.plot([], [], "o", color=colours[a], label=a)
    for t, mk in markers.items():
        ax_d.plot([], [], mk, color="k", mfc="none", label=t)
    ax_d.legend(fontsize=6, loc="lower right", ncol=2)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(path) as temp:
        fig.savefig(temp, dpi=120)
