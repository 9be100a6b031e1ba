"""The robustness suite: every controller under one perturbation at a time of the env's physics and sensing.

Every controller is designed (classical) or trained (learned) for the nominal env: K_t = 13,850 N/m,
μ = 0.07, sensor noise 0.1 N, no extra sensor delay, f_d = 12 N. The suite changes one of them at a time
(:data:`AXES`), none of which the controller was designed or trained for (``ppo_stiffness`` saw random
stiffness in training: it is the one exception, and says so in its name):

* ``stiffness`` 1,000-200,000 N/m, the stiffness study's grid (``evaluation/stiffness.py``; its linear
  predictions and stability map stay there, the simulated tolerable speeds are this axis). The preview
  keeps its nominal scale (``preview_stiffness`` = 13,850 N/m): a controller's look-ahead assumes the
  stiffness it was designed for;
* ``friction`` μ = 0-0.2;
* ``force_noise_std`` 2 and 3 times the default 0.1 N;
* ``measurement_delay`` one and two extra control periods between the reading and the controller;
* ``bias_force`` 8-16 N (the excessive-force band follows it: 2 f_d - min_force).

Each (controller, task, perturbation) gets the leaderboard's tolerable-speed search (low speeds,
coarse scan, bisection, probes above the failure; :mod:`edgefollow.evaluation.speed`) and the rms force
error at 20 mm/s, with the failure reason. A learned agent named without a seed runs over its training
seeds and is aggregated as on the leaderboard (IQM, 95 % interval). The default runs on the model backend
(the planar loop: 13 controllers x 22 conditions would take hours on PyBullet) on Curved with seeds 0-2.

``where_it_breaks`` turns the table into "where each controller breaks": per controller and axis, the
perturbation that lowers its tolerable speed most and the ratio to its nominal speed; an entry below
:data:`BREAK_RATIO` (or a low-speed failure) counts as broken.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import pathlib
from dataclasses import dataclass, field
from typing import Any

from edgefollow.envs.config import EnvConfig
from edgefollow.envs.loop import STIFFNESS_N_M
from edgefollow.evaluation.config import (
    CLASSICAL_CONTROLLERS,
    REFERENCE_CONTROLLER,
    TRACE_SPEED_M_S,
    EvaluateConfig,
    SearchGrid,
    seeded_agents,
)
from edgefollow.evaluation.leaderboard import SETTING_COLUMNS, Row, Schema, fmt
from edgefollow.evaluation.provenance import PROVENANCE_COLUMNS
from edgefollow.evaluation.runner import Setting
from edgefollow.evaluation.stiffness import STIFFNESS_GRID_N_M
from edgefollow.evaluation.sweep import EvaluationResults, Study, run_studies

#: The nominal env every perturbation starts from.
NOMINAL = EnvConfig()


@dataclass(frozen=True)
class Axis:
    """One perturbed env argument: its values (the nominal one excluded), unit and fixed companions."""

    name: str
    values: tuple[float, ...]
    unit: str
    companions: tuple[tuple[str, Any], ...] = ()

    @property
    def nominal(self) -> Any:
        """The env default of this argument."""
        return getattr(NOMINAL, self.name)


AXES = (
    Axis(
        "stiffness",
        tuple(k for k in STIFFNESS_GRID_N_M if k != STIFFNESS_N_M),
        "N/m",
        (("preview_stiffness", STIFFNESS_N_M),),
    ),
    Axis("friction", (0.0, 0.035, 0.14, 0.2), ""),
    Axis("force_noise_std", (0.2, 0.3), "N"),
    Axis("measurement_delay", (1, 2), "periods"),
    Axis("bias_force", (8.0, 10.0, 14.0, 16.0), "N"),
)
AXIS_NAMES = tuple(a.name for a in AXES)
#: The learned agents of the suite (each with the preview length and window it was trained for).
LEARNED = ("ppo", "ppo_residual", "sac", "ppo_stiffness", "ppo_np10", "ppo_nopreview", "ppo_path")
CONTROLLERS = (*CLASSICAL_CONTROLLERS, *LEARNED)
#: Below this fraction of its nominal tolerable speed a controller counts as broken by a perturbation.
BREAK_RATIO = 0.5
#: The nominal condition's label in the table.
NOMINAL_LABEL = "nominal"


@dataclass(frozen=True)
class RobustnessConfig:
    """Everything that decides the suite's numbers (hashed into its rows' ``config_sha256``)."""

    controllers: tuple[str, ...] = CONTROLLERS
    tasks: tuple[str, ...] = ("curved",)
    backend: str = "model"
    seeds: tuple[int, ...] = (0, 1, 2)
    training_seeds: tuple[int, ...] = (0, 1, 2, 3, 4)
    axes: tuple[str, ...] = AXIS_NAMES
    search: SearchGrid = SearchGrid()
    trace_speed_m_s: float = TRACE_SPEED_M_S
    reference_controller: str = REFERENCE_CONTROLLER
    classical_preview_steps: int = 5
    extra: dict[str, Any] = field(default_factory=dict)

    def validate(self) -> None:
        """Raise ``ValueError`` naming the first invalid field (controllers, tasks, axes, seeds)."""
        from edgefollow.validation import suggest

        for name in self.axes:
            if name not in AXIS_NAMES:
                raise ValueError(
                    f"axes: expected names from {AXIS_NAMES}, got {name!r}.{suggest(str(name), AXIS_NAMES)}"
                )
        self.evaluate_config().validate()

    def evaluate_config(self) -> EvaluateConfig:
        """The leaderboard config whose speeds (search, trace) and statistics the suite uses."""
        return EvaluateConfig(
            controllers=self.controllers,
            path_controllers=(),
            tasks=self.tasks,
            backend=self.backend,
            seeds=self.seeds,
            trace_seed=self.seeds[0] if self.seeds else 0,
            trace_speed_m_s=self.trace_speed_m_s,
            sweep_speeds_m_s=(),
            search=self.search,
            training_seeds=self.training_seeds,
            reference_controller=self.reference_controller,
        )

    def to_dict(self) -> dict[str, Any]:
        """Plain data (for the hash and the saved config)."""
        data = dataclasses.asdict(self)
        data["axis_values"] = {a.name: list(a.values) for a in AXES if a.name in self.axes}
        data["nominal_env"] = dataclasses.asdict(EnvConfig.from_kwargs({"backend": self.backend}))
        return data


def config_sha256(config: RobustnessConfig) -> str:
    """SHA-256 of the canonical JSON of the suite's config (axes' values and the nominal env included)."""
    return hashlib.sha256(json.dumps(config.to_dict(), sort_keys=True, default=repr).encode()).hexdigest()


def conditions(config: RobustnessConfig) -> list[tuple[str, Any, tuple[tuple[str, Any], ...]]]:
    """(axis, value, env options) of every condition: the nominal one first, then each axis's values."""
    out: list[tuple[str, Any, tuple[tuple[str, Any], ...]]] = [(NOMINAL_LABEL, "", ())]
    for axis in AXES:
        if axis.name in config.axes:
            for value in axis.values:
                out.append((axis.name, value, tuple(sorted(((axis.name, value), *axis.companions)))))
    return out


def agent_layout(spec: str, default_steps: int) -> tuple[int, str]:
    """(N_p, preview window) a controller runs with: a zoo agent's own, else ``default_steps`` and geometry.

    Read from the agent's ``config.yaml`` only: loading the network here (torch) before the executor
    starts its worker processes leaves them a copy of torch's OpenMP pool that deadlocks.
    """
    import yaml
    from edgefollow.agents.config import TrainConfig
    from edgefollow.agents.policies import CONFIG_FILE, inference_env_config, observation_layout
    from edgefollow.agents.zoo import ZOO_DIR, agent_dir

    base = spec.partition("@")[0]
    if not (ZOO_DIR / base).is_dir():
        return default_steps, NOMINAL.preview_model
    config = TrainConfig.from_dict(yaml.safe_load((agent_dir(spec) / CONFIG_FILE).read_text()), CONFIG_FILE)
    return observation_layout(config)[0], inference_env_config(config).preview_model


def suite_studies(config: RobustnessConfig, seeded: dict[str, tuple[str, ...]]) -> tuple[Study, ...]:
    """Every (condition, controller, task[, training seed]) study, in that order."""
    layouts = {c: agent_layout(c, config.classical_preview_steps) for c in config.controllers}
    out = []
    for _, _, options in conditions(config):
        for controller in config.controllers:
            steps, model = layouts[controller]
            for task in config.tasks:
                for spec in seeded.get(controller, (controller,)):
                    out.append(Study(Setting(spec, task, config.backend, steps, options, model), config.seeds))
    return tuple(out)


def run_suite(config: RobustnessConfig, executor: Any) -> EvaluationResults:
    """Run every study of the suite on ``executor``."""
    config.validate()
    evaluate = config.evaluate_config()
    seeded = seeded_agents(evaluate, config.controllers)
    return run_studies(evaluate, suite_studies(config, seeded), (), seeded, executor)


ROBUSTNESS = Schema(
    "robustness.csv",
    (
        "perturbation",
        "value",
        "unit",
        *SETTING_COLUMNS,
        "top_speed_mm_s",
        "top_speed_ci_low_mm_s",
        "top_speed_ci_high_mm_s",
        "nominal_top_speed_mm_s",
        "ratio_to_nominal",
        "at_cap",
        "low_speed_failure_mm_s",
        "failure_reason",
        "monotone",
        "highest_pass_mm_s",
        "rms_force_error_n",
        "success_rate_at_trace",
        "trace_speed_mm_s",
        "n_seeds",
        "seeds",
        "training_seeds",
        *PROVENANCE_COLUMNS,
    ),
    key=("perturbation", "value", *SETTING_COLUMNS),
    numeric=("value", "preview_steps"),
    legacy=(),
)


def suite_rows(results: EvaluationResults, config: RobustnessConfig, provenance: Row) -> list[Row]:
    """One row per (condition, controller, task): the leaderboard's row (aggregated over training seeds)."""
    from edgefollow.evaluation.tables import leaderboard_rows

    label = {options: (axis, value) for axis, value, options in conditions(config)}
    rows: list[Row] = []
    for options in label:
        part = dataclasses.replace(results, main=tuple(s for s in results.main if s.setting.env_options == options))
        for row in leaderboard_rows(part, provenance):
            axis, value = label[options]
            unit = next((a.unit for a in AXES if a.name == axis), "")
            rows.append({**row, "perturbation": axis, "value": fmt(value) if value != "" else "", "unit": unit})
    nominal = {_who(r): r for r in rows if r["perturbation"] == NOMINAL_LABEL}
    for row in rows:
        base = nominal.get(_who(row))
        if base is not None:
            row["nominal_top_speed_mm_s"] = base["top_speed_mm_s"]
            reference = float(base["top_speed_mm_s"])
            row["ratio_to_nominal"] = fmt(float(row["top_speed_mm_s"]) / reference, 2) if reference > 0 else ""
    return rows


def _who(row: Row) -> tuple[str, ...]:
    return tuple(row[c] for c in SETTING_COLUMNS)


def where_it_breaks(rows: list[Row]) -> list[Row]:
    """Per (controller, task): for every axis the harshest value and its speed ratio; "broken" below the ratio."""
    out: list[Row] = []
    for who in dict.fromkeys(_who(r) for r in rows):
        mine = [r for r in rows if _who(r) == who]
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
