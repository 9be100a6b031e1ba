"""``edgefollow stiffness-study``: run the stiffness study, write its CSVs and figures (docs/design.md §4).

Rows carry their seeds and the provenance columns of the leaderboard (``config_sha256`` of the study's
settings and the resolved env arguments, git commit, package versions, date). ``--quick`` (three
stiffnesses, one seed, no map) writes to ``results/quick/`` as ``evaluate --quick`` does, never over the
committed ``results/``.
"""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
import json
import pathlib
import sys
from typing import Any

import numpy as np
from edgefollow.envs.loop import CONTROL_PERIOD_S, TOTAL_STIFFNESS_N_PER_M
from edgefollow.evaluation.commands import USAGE_ERROR
from edgefollow.evaluation.controllers import check_registered_name
from edgefollow.evaluation.leaderboard import Schema, fmt, upsert
from edgefollow.evaluation.provenance import PROVENANCE_COLUMNS
from edgefollow.evaluation.stiffness import (
    GAIN_SCALES,
    MAP_CONTROLLERS,
    STIFFNESS_GRID_N_M,
    STUDY_BACKEND,
    STUDY_CONTROLLERS,
    STUDY_SEEDS,
    STUDY_SPEED_M_S,
    completes_all,
    predict,
)

from edgefollow.arguments import output_dir

STUDY_COLUMNS = (
    "controller",
    "stiffness_n_m",
    "predicted_gain_margin",
    "predicted_stable",
    "sufficient_bound_scale",
    "stable_in_simulation",
    "rms_force_error_n",
    "n_seeds",
    "seeds",
    *PROVENANCE_COLUMNS,
)
MAP_COLUMNS = (
    "controller",
    "stiffness_n_m",
    "gain_scale",
    "stable_in_simulation",
    "predicted_stable",
    "within_sufficient_bound",
    "seeds",
    *PROVENANCE_COLUMNS,
)
QUICK_GRID_N_M = (1000.0, 13850.0, 200000.0)
DEFAULT_OUT = pathlib.Path("results")
QUICK_OUT = DEFAULT_OUT / "quick"
#: Seeds of the stability map (one episode per point).
MAP_SEEDS = (0,)
STUDY = Schema("stiffness_study.csv", STUDY_COLUMNS, ("controller", "stiffness_n_m"), ("stiffness_n_m",))
MAP = Schema(
    "stability_map.csv", MAP_COLUMNS, ("controller", "stiffness_n_m", "gain_scale"), ("stiffness_n_m", "gain_scale")
)


def study_rows(
    controllers: tuple[str, ...],
    grid: tuple[float, ...],
    seeds: tuple[int, ...],
    bar: Any = None,
    batch: bool = True,
) -> list[dict[str, Any]]:
    """One row per (controller, stiffness): prediction, simulated stability and rms (speeds: the robustness suite).

    ``bar``: a tqdm bar advanced by one per row (None: no progress); ``batch``: batched episodes
    (:func:`~edgefollow.evaluation.stiffness.completes_all`, the same numbers).
    """
    points = [(c, k, STUDY_SPEED_M_S, seeds, 1.0, "straight") for c in controllers for k in grid]
    rows = []
    for (controller, stiffness, *_), (stable, rms) in zip(points, completes_all(points, batch), strict=True):
        pred = predict(controller, stiffness)
        rows.append(
            {
                "controller": controller,
                "stiffness_n_m": stiffness,
                "predicted_gain_margin": pred.exact,
                "predicted_stable": None if pred.exact is None else pred.exact > 1.0,
                "sufficient_bound_scale": pred.sufficient,
                "stable_in_simulation": stable,
                "rms_force_error_n": rms,
                "n_seeds": len(seeds),
                "seeds": _seeds(seeds),
            }
        )
        if bar is not None:
            bar.update(1)
    return rows


def map_rows(
    controllers: tuple[str, ...],
    grid: tuple[float, ...],
    scales: tuple[float, ...],
    bar: Any = None,
    batch: bool = True,
) -> list[dict[str, Any]]:
    """Stability map: simulated stability on seed 0 vs the exact and sufficient linear limits (``bar``: per point)."""
    points = [
        (c, k, STUDY_SPEED_M_S, MAP_SEEDS, c_scale, "straight") for c in controllers for k in grid for c_scale in scales
    ]
    rows = []
    for (controller, stiffness, _, _, scale, _), (stable, _) in zip(points, completes_all(points, batch), strict=True):
        pred = predict(controller, stiffness)
        rows.append(
            {
                "controller": controller,
                "stiffness_n_m": stiffness,
                "gain_scale": scale,
                "stable_in_simulation": stable,
                "predicted_stable": bool(pred.exact and scale < pred.exact),
                "within_sufficient_bound": None if pred.sufficient is None else scale < pred.sufficient,
                "seeds": _seeds(MAP_SEEDS),
            }
        )
        if bar is not None:
            bar.update(1)
    return rows


def _seeds(seeds: tuple[int, ...]) -> str:
    return ";".join(str(seed) for seed in seeds)


def study_config(controllers: tuple[str, ...], grid: tuple[float, ...], seeds: tuple[int, ...], quick: bool) -> dict:
    """Everything that decides the study's numbers, resolved env arguments included (hashed into the rows)."""
    from edgefollow.envs.config import EnvConfig
    from edgefollow.envs.loop import TOTAL_STIFFNESS_N_PER_M as NOMINAL

    env = dataclasses.asdict(EnvConfig.from_kwargs({"backend": STUDY_BACKEND, "preview_stiffness": NOMINAL}))
    for varied in ("tangential_speed", "stiffness"):  # set per run by the study
        env.pop(varied, None)
    return {
        "controllers": list(controllers),
        "stiffness_grid_n_m": list(grid),
        "seeds": list(seeds),
        "speed_m_s": STUDY_SPEED_M_S,
        "backend": STUDY_BACKEND,
        "map": None if quick else {"controllers": list(MAP_CONTROLLERS), "gain_scales": list(GAIN_SCALES)},
        "env": env,
    }


def study_sha256(config: dict) -> str:
    """SHA-256 of the canonical JSON of :func:`study_config`."""
    return hashlib.sha256(json.dumps(config, sort_keys=True, default=repr).encode()).hexdigest()


def merge(out: pathlib.Path, schema: Schema, rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Upsert ``rows`` into ``out/<schema.name>`` (same key replaces); return every row, parsed back."""
    merged = upsert(out / schema.name, schema, [{c: fmt(row.get(c)) for c in schema.columns} for row in rows])
    return [{c: _parse(v) for c, v in row.items()} for row in merged]


def _parse(text: str) -> Any:
    if text in ("yes", "no"):
        return text == "yes"
    try:
        return float(text)
    except ValueError:
        return text or None


def figure_bounds(path: pathlib.Path) -> None:
    """Kazerooni Fig. 5 for the benchmark's loop: |h G'(e^{jwT})| against |S + 1/E| = 1/E (S = 0)."""
    from edgefollow.baselines.compliance import BOUND_FRACTION, compliance_bounds, positioning_system
    from edgefollow.evaluation.figures import plt, save_figure

    h = BOUND_FRACTION * compliance_bounds(TOTAL_STIFFNESS_N_PER_M)[0]
    omega = np.geomspace(0.1, 0.9 * np.pi / CONTROL_PERIOD_S, 400)  # G' has a zero at Nyquist (z = -1)
    response = np.abs(positioning_system()(np.exp(1j * omega * CONTROL_PERIOD_S))) * h
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    ax.loglog(omega, response, color="black", label=f"|h G'| (compliance, h = {h:.2e} m/N)")
    for stiffness in STIFFNESS_GRID_N_M:
        color = "tab:blue" if stiffness <= TOTAL_STIFFNESS_N_PER_M else "tab:red"
        ax.axhline(1.0 / stiffness, linewidth=0.8, color=color)
        if stiffness in (1000.0, 13850.0, 30000.0, 200000.0):
            ax.text(omega[0], 1.08 / stiffness, f"1/E, E = {stiffness:,.0f} N/m", fontsize=6)
    ax.set_ylim(1.0e-6, 2.0e-3)
    ax.set_xlabel("frequency (rad/s)")
    ax.set_ylabel("magnitude (m/N)")
    ax.set_title("Kazerooni (27): stable if |h G'| < |S + 1/E| at every frequency (S = 0)", fontsize=9)
    ax.legend(fontsize=7, loc="lower left")
    fig.tight_layout()
    save_figure(fig, path)


def figure_map(rows: list[dict[str, Any]], path: pathlib.Path) -> None:
    """Stability map: stiffness x gain scale, simulation markers, exact and sufficient bound curves."""
    from edgefollow.evaluation.figures import plt, save_figure

    controllers = sorted({r["controller"] for r in rows}, key=MAP_CONTROLLERS.index)
    fig, axes = plt.subplots(1, len(controllers), figsize=(4.2 * len(controllers), 3.8), sharey=True)
    for ax, controller in zip(np.atleast_1d(axes), controllers, strict=True):
        mine = [r for r in rows if r["controller"] == controller]
        for stable, marker, color in ((True, "o", "tab:green"), (False, "x", "tab:red")):
            pts = [(r["stiffness_n_m"], r["gain_scale"]) for r in mine if r["stable_in_simulation"] is stable]
            if pts:
                ax.scatter(
                    *zip(*pts, strict=True),
                    marker=marker,
                    color=color,
                    label="completes in simulation" if stable else "fails in simulation",
                )
        grid = np.geomspace(min(STIFFNESS_GRID_N_M), max(STIFFNESS_GRID_N_M), 40)
        preds = [predict(controller, e) for e in grid]
        ax.plot(grid, [p.exact for p in preds], color="black", label="exact linear limit")
        if preds[0].sufficient is not None:
            ax.plot(grid, [p.sufficient for p in preds], "--", color="grey", label="sufficient bound (27)")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_ylim(0.2, 5.0)
        ax.set_title(controller)
        ax.set_xlabel("environment stiffness E (N/m)")
    np.atleast_1d(axes)[0].set_ylabel("controller gain scale c")
    np.atleast_1d(axes)[0].legend(fontsize=7)
    fig.tight_layout()
    save_figure(fig, path)


def register(subparsers: Any) -> None:
    """Add the ``stiffness-study`` subcommand."""
    parser = subparsers.add_parser("stiffness-study", help="environment-stiffness robustness study (Kazerooni)")
    parser.add_argument(
        "--out", type=output_dir, help=f"output directory (default {DEFAULT_OUT}/, with --quick {QUICK_OUT}/)"
    )
    parser.add_argument("--controllers", nargs="+", default=list(STUDY_CONTROLLERS))
    parser.add_argument(
        "--quick", action="store_true", help=f"only E = {QUICK_GRID_N_M} N/m, one seed, no map (into {QUICK_OUT}/)"
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.add_argument(
        "--no-batch", action="store_true", help="one env per episode instead of batched vector envs (same results)"
    )
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run the study and write stiffness_study.csv, stability_map.csv and two figures under ``--out``."""
    from edgefollow.evaluation.provenance import provenance
    from tqdm import tqdm

    try:
        for name in args.controllers:
            check_registered_name(name)
    except ValueError as exc:
        print(f"edgefollow stiffness-study: {exc}", file=sys.stderr)
        return USAGE_ERROR
    controllers = tuple(args.controllers)
    grid, seeds = (QUICK_GRID_N_M, (0,)) if args.quick else (STIFFNESS_GRID_N_M, STUDY_SEEDS)
    out = args.out or (QUICK_OUT if args.quick else DEFAULT_OUT)
    stamp = provenance(study_sha256(study_config(controllers, grid, seeds, args.quick)))
    mapped = () if args.quick else tuple(c for c in MAP_CONTROLLERS if c in controllers)
    points = len(controllers) * len(grid) + len(mapped) * len(grid) * len(GAIN_SCALES)
    figures = out / "figures"
    with tqdm(total=points, unit="point", desc="stiffness study", disable=args.no_progress, dynamic_ncols=True) as bar:
        batch = not args.no_batch
        rows = [{**row, **stamp} for row in study_rows(controllers, grid, seeds, bar, batch)]
        stability = [{**row, **stamp} for row in map_rows(mapped, grid, GAIN_SCALES, bar, batch)] if mapped else []
    merge(out, STUDY, rows)
    figure_bounds(figures / "stiffness_bounds_fig5.png")
    if stability:
        figure_map(merge(out, MAP, stability), figures / "stability_map.png")
    for row in rows:
        print(", ".join(f"{c}={fmt(row[c])}" for c in STUDY_COLUMNS[: STUDY_COLUMNS.index("n_seeds")]))
    print(f"wrote {STUDY.name}{' and ' + MAP.name if stability else ''} and the figures to {out}/")
    return 0
