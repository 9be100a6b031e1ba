"""The speed–robustness frontier: one point per agent and training seed, and one per classical controller.

Robustness, x: the share of the *standard-held points* that the controller holds. A point is an (axis, value,
task) of the robustness suite (``robustness.csv``) on :data:`ROBUSTNESS_TASKS` (Curved and Step), the nominal
condition aside; the standard controller holds it when it keeps
:data:`~edgefollow.evaluation.robustness.BREAK_RATIO` of its own nominal tolerable speed there without a
low-speed failure (:func:`~edgefollow.evaluation.robustness_summary.holds`). A controller holds a point by the
same test on its own row: an agent's training seed on its row of ``robustness_seeds.csv`` (its ratio to that
seed's nominal speed), a classical controller on its row of ``robustness.csv``. A nominal speed of 0 gives no
ratio, and holds no point.

Speed, y: the geometric mean over the leaderboard's tasks present (:data:`SPEED_TASKS`, PyBullet rows) of the
controller's tolerable speed divided by FDP's (``leaderboard.csv``, the geometry preview window). A tolerable
speed of 0 (a failed low-speed check) makes ``y_tolerable`` 0. ``y_search`` is the same mean of the speed the
search reached above the low speeds (``search_speed_mm_s``), still over FDP's tolerable speed.

A point is on the frontier when no other point has both an x and a ``y_tolerable`` at least as high, one of
them higher. Everything here is a pure function of the CSV rows; :mod:`edgefollow.evaluation.frontier_report`
reads the files, writes ``frontier.csv`` and draws the figure.
"""

from __future__ import annotations

import csv
import math
import pathlib
import re
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

from edgefollow.envs.tasks import TASK_NAMES
from edgefollow.evaluation.config import CLASSICAL_CONTROLLERS, REFERENCE_CONTROLLER
from edgefollow.evaluation.leaderboard import SETTING_COLUMNS, Row
from edgefollow.evaluation.robustness import NOMINAL_LABEL, STANDARD, RobustnessConfig
from edgefollow.evaluation.robustness_summary import holds
from edgefollow.evaluation.tables import DEFAULT_PREVIEW_MODEL

#: The robustness suite's tasks the x axis counts (the suite's default tasks: Curved and Step).
ROBUSTNESS_TASKS: tuple[str, ...] = RobustnessConfig.tasks
#: The leaderboard's tasks the y axis averages over (those present for the controller).
SPEED_TASKS = TASK_NAMES
#: The backend of the leaderboard rows behind y.
SPEED_BACKEND = "pybullet"
#: A point: (task, perturbation, value) of the robustness suite.
Point = tuple[str, str, str]


class FrontierInputError(ValueError):
    """An input file that is not what the frontier reads (its message names the file and what was expected)."""


#: Columns each input must have.
LEADERBOARD_COLUMNS = (*SETTING_COLUMNS, "top_speed_mm_s", "search_speed_mm_s")
SEED_COLUMNS = ("agent", "training_seed")
ROBUSTNESS_COLUMNS = ("perturbation", "value", *SETTING_COLUMNS, "ratio_to_nominal", "low_speed_failure_mm_s")


def read_table(path: pathlib.Path, columns: Sequence[str]) -> list[Row]:
    """The rows of the CSV at ``path``; ``FrontierInputError`` if it is not a CSV with ``columns``."""
    try:
        with path.open(newline="") as handle:
            reader = csv.DictReader(handle)
            header = reader.fieldnames or []
            rows = list(reader)
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise FrontierInputError(f"{path}: expected a CSV file with columns {', '.join(columns)}; {exc}") from None
    missing = [c for c in columns if c not in header]
    if missing:
        raise FrontierInputError(
            f"{path}: expected a CSV with columns {', '.join(columns)}; missing {', '.join(missing)}"
        )
    return rows


@dataclass(frozen=True)
class FrontierPoint:
    """One controller (or one training seed of an agent) on the frontier's axes."""

    agent: str
    training_seed: str
    standard_held: int
    held: int
    speed_ratios: dict[str, float]
    search_ratios: dict[str, float]
    sources: tuple[str, ...] = field(default=())

    @property
    def x(self) -> float:
        """Share of the standard-held points held (1 when the standard holds none: nothing to fail)."""
        return self.held / self.standard_held if self.standard_held else 1.0

    @property
    def y_tolerable(self) -> float:
        """Geometric mean of the tolerable-speed ratios to FDP over the tasks present."""
        return geometric_mean(self.speed_ratios.values())

    @property
    def y_search(self) -> float:
        """Geometric mean of the search-speed ratios to FDP's tolerable speed over the tasks present."""
        return geometric_mean(self.search_ratios.values())


def geometric_mean(values: Iterable[float]) -> float:
    """The geometric mean of non-negative ``values``: 0 if one of them is 0; ``ValueError`` if there are none."""
    values = list(values)
    if not values:
        raise ValueError("geometric_mean: expected at least one value, got none")
    if min(values) <= 0.0:
        return 0.0
    return math.exp(sum(math.log(v) for v in values) / len(values))


def standard_rows(robustness: Sequence[Row], source: str) -> dict[Point, Row]:
    """The standard controller's rows of ``robustness.csv`` by point, on :data:`ROBUSTNESS_TASKS`.

    Raises:
        FrontierInputError: no standard rows, or rows of more than one setting (backend, N_p, window).
    """
    mine = [r for r in robustness if r["controller"] == STANDARD and r["task"] in ROBUSTNESS_TASKS]
    settings = {(r["backend"], r["preview_steps"], r["preview_model"]) for r in mine}
    if len(settings) != 1:
        raise FrontierInputError(
            f"{source}: expected the {STANDARD!r} controller's rows on {', '.join(ROBUSTNESS_TASKS)} at one "
            f"setting (backend, N_p, preview window), found {len(settings)}: {sorted(settings)}"
        )
    return by_point(mine)


def by_point(rows: Iterable[Row]) -> dict[Point, Row]:
    """Rows on :data:`ROBUSTNESS_TASKS` keyed by their point, the nominal condition left out."""
    return {
        (r["task"], r["perturbation"], r["value"]): r
        for r in rows
        if r["task"] in ROBUSTNESS_TASKS and r["perturbation"] != NOMINAL_LABEL
    }


def standard_held(standard: dict[Point, Row]) -> set[Point]:
    """The points where the standard controller holds."""
    return {point for point, row in standard.items() if holds(row)}


def points_held(rows: dict[Point, Row], points: set[Point]) -> tuple[int, list[Point]]:
    """(how many of ``points`` the controller's ``rows`` hold, the points it has no row at)."""
    missing = sorted(points - set(rows))
    return sum(bool(holds(rows[p])) for p in points if p in rows), missing


def fdp_speeds(leaderboard: Sequence[Row], source: str) -> dict[str, float]:
    """Task -> FDP's tolerable speed (mm/s) on the PyBullet leaderboard with the geometry window.

    Raises:
        FrontierInputError: a task of :data:`SPEED_TASKS` without an FDP row, or with a speed of 0.
    """
    reference = (REFERENCE_CONTROLLER, DEFAULT_PREVIEW_MODEL)
    mine = [r for r in leaderboard if (r["controller"], r["preview_model"]) == reference]
    rows = speed_rows(mine, source)
    speeds = {task: float(row["top_speed_mm_s"]) for task, row in rows.items()}
    lacking = [t for t in SPEED_TASKS if not speeds.get(t)]
    if lacking:
        raise FrontierInputError(
            f"{source}: expected {REFERENCE_CONTROLLER} rows ({SPEED_BACKEND}, {DEFAULT_PREVIEW_MODEL} window) with "
            f"a tolerable speed above 0 on {', '.join(SPEED_TASKS)}; missing or 0 on {', '.join(lacking)}"
        )
    return speeds


def speed_rows(rows: Iterable[Row], source: str) -> dict[str, Row]:
    """Task -> the one PyBullet row of a controller on each of :data:`SPEED_TASKS` (``FrontierInputError`` on two)."""
    out: dict[str, Row] = {}
    for row in rows:
        if row["backend"] != SPEED_BACKEND or row["task"] not in SPEED_TASKS:
            continue
        if row["task"] in out:
            raise FrontierInputError(
                f"{source}: expected one {SPEED_BACKEND} row per task of {row['controller']!r}, found two on "
                f"{row['task']} (N_p {out[row['task']]['preview_steps']} and {row['preview_steps']}, windows "
                f"{out[row['task']]['preview_model']} and {row['preview_model']})"
            )
        out[row["task"]] = row
    return out


def ratios(rows: dict[str, Row], fdp: dict[str, float]) -> tuple[dict[str, float], dict[str, float]]:
    """(task -> tolerable speed / FDP's, task -> search speed / FDP's tolerable speed), in task order.

    A row without a search speed (an empty cell) counts its tolerable speed there.
    """
    tasks = [t for t in SPEED_TASKS if t in rows]
    tolerable = {t: float(rows[t]["top_speed_mm_s"]) / fdp[t] for t in tasks}
    search = {t: float(rows[t]["search_speed_mm_s"] or rows[t]["top_speed_mm_s"]) / fdp[t] for t in tasks}
    return tolerable, search


def on_frontier(points: Sequence[FrontierPoint]) -> list[bool]:
    """Whether each point is non-dominated in (x, ``y_tolerable``), both to be maximised."""
    coordinates = [(p.x, p.y_tolerable) for p in points]
    return [not any(x2 >= x and y2 >= y and (x2, y2) != (x, y) for x2, y2 in coordinates) for x, y in coordinates]


#: A run folder's name that carries its training seed: ``.../<recipe>/seed<k>`` or ``.../<recipe>_seed<k>``.
RUN_SEED = re.compile(r"^(?:(?P<name>.+)_)?seed(?P<seed>\d+)$")


def recipe_of_run(path: str) -> tuple[str, str]:
    """(recipe, training seed) of a run folder: ``runs/no_curriculum/seed1`` -> ("no_curriculum", "1").

    ``runs/ppo_seed3`` (``edgefollow train --seeds``) -> ("ppo", "3"); another folder name is the recipe, seed "".
    """
    folder = pathlib.PurePath(path)
    match = RUN_SEED.match(folder.name)
    if match is None:
        return folder.name, ""
    return (match["name"] or folder.parent.name), match["seed"]


def recipe_seed_rows(rows: Iterable[Row]) -> list[Row]:
    """The rows of run-folder controllers (a path: "/" in the spec) as per-seed rows of their recipe.

    What ``edgefollow evaluate`` and ``edgefollow robustness`` write for ``--controllers RUN ...`` (one run per
    training seed of a recipe tried in development), labelled as the zoo's per-seed rows are (``agent``,
    ``training_seed``), so that the recipes tried get their points beside the zoo's.
    """
    out = []
    for row in rows:
        if "/" in row["controller"]:
            agent, seed = recipe_of_run(row["controller"].rstrip("/"))
            out.append({**row, "agent": agent, "training_seed": seed})
    return out


#: The key a row read by :func:`tagged` carries its file in.
SOURCE = "source_file"


def tagged(rows: Iterable[Row], source: pathlib.Path | str) -> list[Row]:
    """``rows`` with the file they come from under :data:`SOURCE` (for notes and the provenance columns)."""
    return [{**row, SOURCE: str(source)} for row in rows]


@dataclass(frozen=True)
class FrontierInputs:
    """The rows behind the frontier, each tagged with its file (:func:`tagged`).

    ``leaderboard`` and ``robustness``: the classical controllers' (FDP's and the standard's among them) rows of
    ``leaderboard.csv`` and ``robustness.csv``; ``leaderboard_seeds`` and ``robustness_seeds``: the agents'
    per-training-seed rows, from every result folder read.
    """

    leaderboard: list[Row]
    robustness: list[Row]
    leaderboard_seeds: list[Row]
    robustness_seeds: list[Row]


def frontier_points(inputs: FrontierInputs) -> tuple[list[FrontierPoint], list[str]]:
    """Every point (classical controllers, then agents by name and seed), and notes on what was skipped and why."""
    fdp = fdp_speeds(inputs.leaderboard, _files(inputs.leaderboard, "leaderboard.csv"))
    reference = standard_held(standard_rows(inputs.robustness, _files(inputs.robustness, "robustness.csv")))
    speeds = _grouped(inputs.leaderboard_seeds, inputs.leaderboard)
    robust = _grouped(inputs.robustness_seeds, inputs.robustness)
    points: list[FrontierPoint] = []
    skipped: dict[tuple[str, str], list[str]] = {}  # (agent, why) -> its training seeds skipped for that reason
    for who in sorted(set(speeds) | set(robust), key=_order):
        point, why = _point(who, speeds.get(who, []), robust.get(who, []), fdp, reference)
        if point is None:
            skipped.setdefault((who[0], why), []).append(who[1])
        else:
            points.append(point)
    notes = [f"{agent}{_seeds(seeds)}: {why}; skipped" for (agent, why), seeds in skipped.items()]
    return points, notes


def _point(
    who: tuple[str, str], speeds: list[Row], robust: list[Row], fdp: dict[str, float], reference: set[Point]
) -> tuple[FrontierPoint | None, str]:
    """The point of one controller or training seed, or None and why not."""
    if not robust or not speeds:
        have, lack = ("leaderboard", "robustness") if speeds else ("robustness", "leaderboard")
        return None, f"rows in {_files(speeds or robust, have)} but none in the {lack} inputs"
    speed = speed_rows(speeds, _files(speeds, "leaderboard"))
    if not speed:
        return None, f"no {SPEED_BACKEND} rows on {', '.join(SPEED_TASKS)} in {_files(speeds, 'leaderboard')}"
    held, missing = points_held(_points(robust), reference)
    if missing:
        return None, (f"no robustness row at {len(missing)} of the {len(reference)} standard-held points "
                      f"(e.g. {' '.join(missing[0])}) in {_files(robust, 'robustness')}")  # fmt: skip
    tolerable, search = ratios(speed, fdp)
    sources = tuple(dict.fromkeys(r[SOURCE] for r in (*speed.values(), *robust) if SOURCE in r))
    return FrontierPoint(who[0], who[1], len(reference), held, tolerable, search, sources), ""


def _seeds(seeds: list[str]) -> str:
    """`` (training seeds 0;1)`` for an agent's seeds, "" for a classical controller."""
    named = [s for s in seeds if s]
    return f" (training seed{'s' if len(named) > 1 else ''} {';'.join(named)})" if named else ""


def _grouped(seed_rows: Sequence[Row], classical: Sequence[Row]) -> dict[tuple[str, str], list[Row]]:
    """(agent, training seed) -> its rows; a classical controller's rows (geometry window) under (name, "")."""
    out: dict[tuple[str, str], list[Row]] = {}
    for row in seed_rows:
        out.setdefault((row["agent"], row["training_seed"]), []).append(row)
    for row in classical:
        if row["controller"] in CLASSICAL_CONTROLLERS and row["preview_model"] == DEFAULT_PREVIEW_MODEL:
            out.setdefault((row["controller"], ""), []).append(row)
    return out


def _points(rows: Sequence[Row]) -> dict[Point, Row]:
    """:func:`by_point` of one controller's rows; ``FrontierInputError`` if two rows share a point."""
    kept = [r for r in rows if r["task"] in ROBUSTNESS_TASKS and r["perturbation"] != NOMINAL_LABEL]
    out = by_point(kept)
    if len(out) != len(kept):
        raise FrontierInputError(
            f"{_files(rows, 'robustness')}: expected one row per point (task, perturbation, value) of "
            f"{kept[0]['controller']!r}, found rows of more than one setting (backend, N_p, window)"
        )
    return out


def _order(who: tuple[str, str]) -> tuple[int, int, str, int]:
    """Classical controllers first in their catalogue order, then agents by name and training seed."""
    name, seed = who
    if not seed:
        return 0, CLASSICAL_CONTROLLERS.index(name), name, 0
    return 1, 0, name, int(seed) if seed.isdecimal() else 0


def _files(rows: Iterable[Row], fallback: str) -> str:
    """The files ``rows`` come from, joined by ", " (``fallback`` when untagged)."""
    return ", ".join(dict.fromkeys(r.get(SOURCE, fallback) for r in rows)) or fallback
