"""The ablation's evaluation and tables (``edgefollow ablation``, :mod:`edgefollow.evaluation.studies.ablation`).

:func:`evaluate_runs` measures every run folder as a controller on the batched model backend with the
leaderboard's speed search (:func:`edgefollow.evaluation.sweep.run_studies`) and the robustness suite's
conditions and rows (:mod:`edgefollow.evaluation.robustness`, the values of :class:`EvaluationPlan` only);
:func:`aggregate` and :func:`markdown` give ``ablation.md``'s one column per variant, :func:`write_tables`
writes ``ablation.csv`` (one row per run, the repository's provenance columns) and ``ablation.md`` atomically.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import pathlib
import statistics
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from edgefollow.evaluation.config import SearchGrid
    from edgefollow.evaluation.studies.ablation import Run, Spec

CSV_FILE, MARKDOWN_FILE = "ablation.csv", "ablation.md"
Row = dict[str, str]


@dataclass(frozen=True)
class EvaluationPlan:
    """What each run is measured on (model backend; speeds in m/s, stiffness in N/m, delay in periods)."""

    tasks: tuple[str, ...] = ("straight", "step", "curved", "random")
    robustness_tasks: tuple[str, ...] = ("step", "curved")
    perturbations: tuple[tuple[str, float], ...] = (
        ("measurement_delay", 2),
        ("measurement_delay", 3),
        ("stiffness", 60000.0),
        ("stiffness", 100000.0),
    )
    seeds: tuple[int, ...] = (0, 1, 2, 3, 4)
    rms_task: str = "curved"
    search: SearchGrid | None = None  # None: the leaderboard's (2 and 5 mm/s checks, 1 mm/s up to 500 mm/s)

    def validate(self) -> None:
        """Raise ``ValueError`` unless the rms task and the perturbed tasks have their nominal runs (``tasks``)."""
        for name, tasks in (("rms_task", (self.rms_task,)), ("robustness_tasks", self.robustness_tasks)):
            if not set(tasks) <= set(self.tasks):
                raise ValueError(f"{name}: expected tasks among tasks {self.tasks}, got {tasks}")

    def grid(self) -> SearchGrid:
        """The tolerable-speed search grid."""
        from edgefollow.evaluation.config import SearchGrid

        return self.search or SearchGrid()

    def columns(self) -> tuple[str, ...]:
        """The measure columns of a run's row, in table order."""
        low = [round(v * 1000) for v in self.grid().low_speeds_m_s]
        out = [f"{t}_pass_{mm}mm_s" for t in self.tasks for mm in low]
        out += [f"{t}_top_speed_mm_s" for t in self.tasks]
        out.append(f"{self.rms_task}_rms_20mm_s_n")
        out += [f"{t}_ratio_{a}_{v:g}" for t in self.robustness_tasks for a, v in self.perturbations]
        return tuple(out)


#: Identity and provenance of a row, around the measures.
ID_COLUMNS = ("variant", "training_seed", "run_dir", "training_timesteps", "eval_seeds")


def evaluate_runs(runs: Sequence[Run], plan: EvaluationPlan, executor: Any) -> list[Row]:
    """One row (``ID_COLUMNS`` and ``plan.columns()``, no provenance) per run, in order."""
    from edgefollow.evaluation.robustness import suite_rows
    from edgefollow.evaluation.sweep import run_studies

    plan.validate()
    suite = suite_config(runs, plan)
    suite.validate()
    chosen = _conditions(suite, plan)
    nominal, studies = _studies(runs, plan, suite, chosen)
    config = dataclasses.replace(suite.evaluate_config(), tasks=plan.tasks)
    results = run_studies(config, studies, (), {}, executor)
    table = {_point(r): r for r in suite_rows(results, suite, {})}
    return [_row(run, plan, chosen, results, nominal, table) for run in runs]


def _conditions(suite: Any, plan: EvaluationPlan) -> list[tuple[str, Any, tuple[tuple[str, Any], ...]]]:
    """The suite's (axis, value, env options) of the plan's perturbations (companions included)."""
    from edgefollow.evaluation.robustness import NOMINAL_LABEL, conditions

    wanted = {(a, float(v)) for a, v in plan.perturbations}
    chosen = [(a, v, o) for a, v, o in conditions(suite) if a != NOMINAL_LABEL and (a, float(v)) in wanted]
    if len(chosen) != len(wanted):
        raise ValueError(f"perturbations: expected values of the robustness suite's axes, got {plan.perturbations}")
    return chosen


def _studies(runs: Sequence[Run], plan: EvaluationPlan, suite: Any, chosen: list) -> tuple[dict, tuple]:
    """(nominal study by (controller, task), every study): the plan's tasks, then the perturbed ones."""
    from edgefollow.evaluation.controllers import with_agent_options
    from edgefollow.evaluation.robustness import agent_layout
    from edgefollow.evaluation.runner import Setting
    from edgefollow.evaluation.sweep import Study

    nominal, studies = {}, []
    for spec in (_spec(r) for r in runs):
        steps, window = agent_layout(spec, suite.classical_preview_steps)
        for task in plan.tasks:
            own = with_agent_options(spec, ())
            nominal[spec, task] = Study(Setting(spec, task, suite.backend, steps, own, window), plan.seeds)
            studies.append(nominal[spec, task])
        for _, _, options in chosen:
            for task in plan.robustness_tasks:
                own = with_agent_options(spec, options)
                studies.append(Study(Setting(spec, task, suite.backend, steps, own, window), plan.seeds))
    return nominal, tuple(dict.fromkeys(studies))


def _row(run: Run, plan: EvaluationPlan, chosen: list, results: Any, nominal: dict, table: dict) -> Row:
    """A run's row: the low-speed checks and speeds, the rms, the perturbed speed ratios."""
    from edgefollow.evaluation.metrics import all_completed
    from edgefollow.evaluation.robustness import NOMINAL_LABEL

    spec = _spec(run)
    row = {"variant": run.variant, "training_seed": str(run.seed), "run_dir": str(run.folder),
           "training_timesteps": _timesteps(run.folder), "eval_seeds": ";".join(map(str, plan.seeds))}  # fmt: skip
    for task in plan.tasks:
        for speed in plan.grid().low_speeds_m_s:
            passed = all_completed(results.result(nominal[spec, task], speed).episodes)
            row[f"{task}_pass_{round(speed * 1000)}mm_s"] = "yes" if passed else "no"
        row[f"{task}_top_speed_mm_s"] = table[spec, task, NOMINAL_LABEL, None]["top_speed_mm_s"]
    row[f"{plan.rms_task}_rms_20mm_s_n"] = table[spec, plan.rms_task, NOMINAL_LABEL, None]["rms_force_error_n"]
    for axis, value, _ in chosen:
        for task in plan.robustness_tasks:
            ratio = table[spec, task, axis, float(value)].get("ratio_to_nominal", "")
            row[f"{task}_ratio_{axis}_{float(value):g}"] = ratio
    return row


def _spec(run: Run) -> str:
    """A run's controller spec: its folder's absolute path (the suite reads an agent's layout from it)."""
    return str(run.folder.resolve())


def _point(row: Row) -> tuple[str, str, str, float | None]:
    return row["controller"], row["task"], row["perturbation"], float(row["value"]) if row["value"] else None


def suite_config(runs: Sequence[Run], plan: EvaluationPlan) -> Any:
    """The robustness suite's config of ``runs`` (run folders as controllers), for its conditions and rows."""
    from edgefollow.evaluation.robustness import RobustnessConfig

    return RobustnessConfig(
        controllers=tuple(_spec(r) for r in runs),
        tasks=plan.robustness_tasks,
        backend="model",
        seeds=plan.seeds,
        training_seeds=(),
        axes=tuple(dict.fromkeys(a for a, _ in plan.perturbations)),
        search=plan.grid(),
    )


def _timesteps(folder: pathlib.Path) -> str:
    try:
        return str(json.loads((folder / "summary.json").read_text())["timesteps"])
    except (OSError, ValueError, KeyError):
        return ""


def config_sha256(spec: Spec, runs: Sequence[Run], plan: EvaluationPlan) -> str:
    """SHA-256 of the spec, the plan and every run's model file: what decides the numbers."""
    models = {str(r.folder): hashlib.sha256((r.folder / "model.zip").read_bytes()).hexdigest() for r in runs}
    data = {"spec": dataclasses.asdict(spec), "plan": dataclasses.asdict(plan), "models": models}
    return hashlib.sha256(json.dumps(data, sort_keys=True, default=repr).encode()).hexdigest()


# ------------------------------------------------------------------ tables
def aggregate(rows: Sequence[Row], columns: Sequence[str]) -> dict[str, dict[str, str]]:
    """Variant -> column -> its cell over the variant's seeds: "k/n" for pass checks, else "median [min-max]"."""
    out: dict[str, dict[str, str]] = {}
    for variant in dict.fromkeys(r["variant"] for r in rows):
        mine = [r for r in rows if r["variant"] == variant]
        cells = {"training seeds": ", ".join(r["training_seed"] for r in mine)}
        for column in columns:
            values = [r.get(column, "") for r in mine]
            if "_pass_" in column:
                cells[column] = f"{sum(v == 'yes' for v in values)}/{len(values)}"
                continue
            numbers = [float(v) for v in values if v != ""]
            digits = 0 if column.endswith("mm_s") else 3 if column.endswith("_n") else 2
            if not numbers:
                cells[column] = "n/a"
            elif len(numbers) == 1:
                cells[column] = f"{numbers[0]:.{digits}f}"
            else:
                median, low, high = statistics.median(numbers), min(numbers), max(numbers)
                cells[column] = f"{median:.{digits}f} [{low:.{digits}f}–{high:.{digits}f}]"
            if numbers and len(numbers) < len(values):
                cells[column] += f" ({len(values) - len(numbers)} n/a)"
        out[variant] = cells
    return out


def label(column: str) -> str:
    """A measure column's label in the Markdown table."""
    task, _, rest = column.partition("_")
    if rest.startswith("pass_"):
        return f"{task}: passes {rest[5:].replace('mm_s', ' mm/s')} (seeds)"
    if rest == "top_speed_mm_s":
        return f"{task}: tolerable speed (mm/s)"
    if rest == "rms_20mm_s_n":
        return f"{task}: rms force error at 20 mm/s (N)"
    axis, _, value = rest.removeprefix("ratio_").rpartition("_")
    unit = {"measurement_delay": "periods", "stiffness": "N/m"}.get(axis, "")
    return f"{task}: × nominal speed at {axis} {value} {unit}".rstrip()


def markdown(rows: Sequence[Row], columns: Sequence[str], command: str, missing: Sequence[Run] = ()) -> str:
    """``ablation.md``: one column per variant, one line per measure, then what is missing and the command."""
    cells = aggregate(rows, columns)
    variants = list(cells)
    lines = [
        "# Ablation\n",
        "Per variant over its training seeds: median [min–max]; checks: seeds that pass / seeds evaluated. "
        "Model backend, evaluation seeds " + (rows[0].get("eval_seeds", "").replace(";", ", ") if rows else "") + ".\n",
        "| measure | " + " | ".join(variants) + " |",
        "|---|" + "---:|" * len(variants),
    ]
    for column in ("training seeds", *columns):
        name = column if column == "training seeds" else label(column)
        lines.append(f"| {name} | " + " | ".join(cells[v][column] for v in variants) + " |")
    if any("n/a" in cells[v][c] for v in variants for c in columns):
        lines += ["", "n/a: no ratio, the run's nominal tolerable speed is 0 (it fails a low speed or every speed)."]
    if missing:
        lines += ["", "Missing (not in the table): " + "; ".join(f"{r.variant} seed {r.seed}, {r.missing}"
                                                                 for r in missing) + "."]  # fmt: skip
    lines += ["", f"Reproduce: `{command}`", ""]
    return "\n".join(lines)


def write_tables(rows: Sequence[Row], columns: Sequence[str], out: pathlib.Path, text: str) -> None:
    """``ablation.csv`` (identity, measures, provenance) and ``ablation.md``, atomically."""
    from edgefollow.evaluation.leaderboard import Schema, render_csv
    from edgefollow.evaluation.provenance import PROVENANCE_COLUMNS

    from edgefollow import atomic

    schema = Schema(CSV_FILE, (*ID_COLUMNS, *columns, *PROVENANCE_COLUMNS), key=("variant", "training_seed"))
    out.mkdir(parents=True, exist_ok=True)
    atomic.write_text(out / CSV_FILE, render_csv(schema, rows))
    atomic.write_text(out / MARKDOWN_FILE, text)
