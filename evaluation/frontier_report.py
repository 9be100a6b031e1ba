"""``edgefollow frontier``: the speed–robustness frontier (``evaluation/frontier.py``) into ``results/``.

Reads ``results/leaderboard.csv`` and ``results/robustness.csv`` (the classical controllers, FDP's speeds
and the standard-held points among them) and the per-training-seed rows of the agents,
``leaderboard_seeds.csv`` and ``robustness_seeds.csv``, from ``results/``, from every ``results/agents/*``
folder and from every folder given with ``--results`` (a recipe tried in development: a folder holding
both files for its agent). Writes ``frontier.csv`` (one row per classical controller and per agent's
training seed) and ``figures/frontier.png`` under ``--out`` (default ``results/``). A controller whose
rows are missing from one of the inputs is named on stderr and left out.

Examples::

    edgefollow frontier
    edgefollow frontier --results runs/residual/eval --out /tmp/frontier
"""

from __future__ import annotations

import argparse
import hashlib
import json
import pathlib
import sys
from collections.abc import Sequence
from typing import Any

from edgefollow.evaluation import frontier as fr
from edgefollow.evaluation.leaderboard import Row, Schema, fmt, render_csv
from edgefollow.evaluation.provenance import PROVENANCE_COLUMNS

from edgefollow import atomic
from edgefollow.arguments import USAGE_ERROR, output_dir

DEFAULT_RESULTS = pathlib.Path("results")
AGENTS_DIR = "agents"
#: The full protocol's folder of the classical controllers outside the default grid (FEP and FDP without preview).
CLASSICAL_DIR = "classical"
FIGURE = pathlib.Path("figures") / "frontier.png"
LEADERBOARD_FILE, LEADERBOARD_SEEDS_FILE = "leaderboard.csv", "leaderboard_seeds.csv"
ROBUSTNESS_FILE, ROBUSTNESS_SEEDS_FILE = "robustness.csv", "robustness_seeds.csv"
FRONTIER = Schema(
    "frontier.csv",
    (
        "agent",
        "training_seed",
        "x",
        "standard_held_points",
        "points_held",
        "y_tolerable",
        "y_search",
        "n_tasks",
        "tasks",
        *(f"ratio_{t}" for t in fr.SPEED_TASKS),
        *(f"search_ratio_{t}" for t in fr.SPEED_TASKS),
        "on_frontier",
        "sources",
        "sources_sha256",
        *PROVENANCE_COLUMNS,
    ),
    key=("agent", "training_seed"),
    numeric=("training_seed",),
    legacy=(),
)


def register(subparsers: Any) -> None:
    """Add the ``frontier`` subcommand."""
    p = subparsers.add_parser(
        "frontier",
        help="the speed-robustness frontier: one point per controller and agent's training seed",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument(
        "--results",
        nargs="+",
        default=[],
        type=pathlib.Path,
        metavar="DIR",
        help="more folders with leaderboard_seeds.csv and robustness_seeds.csv (recipes tried)",
    )
    p.add_argument(
        "--recipes",
        nargs="+",
        default=[],
        type=pathlib.Path,
        metavar="DIR",
        help="folders where edgefollow evaluate and robustness ran run folders (--controllers RUN ...): each run "
        "is a training seed of its recipe (RECIPE/seed<k> or RECIPE_seed<k>)",
    )
    p.add_argument("--out", type=output_dir, default=None, metavar="DIR", help="output folder (default results/)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Read the inputs, write ``frontier.csv`` and the figure; return the exit code."""
    out = args.out if args.out is not None else DEFAULT_RESULTS
    try:
        inputs, files = read_inputs(DEFAULT_RESULTS, list(args.results), list(args.recipes))
        points, notes = fr.frontier_points(inputs)
    except fr.FrontierInputError as exc:
        print(f"edgefollow frontier: {exc}", file=sys.stderr)
        return USAGE_ERROR
    for note in notes:
        print(f"edgefollow frontier: {note}", file=sys.stderr)
    rows = frontier_rows(points, files)
    atomic.write_text(out / FRONTIER.name, render_csv(FRONTIER, rows))
    figure(points, out / FIGURE)
    print(summary(rows))
    print(f"wrote {out / FRONTIER.name} and {out / FIGURE}")
    return 0


def read_inputs(
    base: pathlib.Path, extra: Sequence[pathlib.Path], recipes: Sequence[pathlib.Path] = ()
) -> tuple[fr.FrontierInputs, list[pathlib.Path]]:
    """The frontier's rows from ``base``, ``base/agents/*``, ``extra`` and ``recipes``, and every file read.

    ``base/classical/leaderboard.csv`` (the full protocol's other classical rows) is read too, if present.
    ``recipes``: folders with the ``leaderboard.csv`` and ``robustness.csv`` of run-folder controllers
    (:func:`~edgefollow.evaluation.frontier.recipe_seed_rows`).

    Raises:
        FrontierInputError: ``base`` lacks ``leaderboard.csv`` or ``robustness.csv``; a folder of ``extra``
            holds neither per-seed file; a file is not a CSV with the expected columns.
    """
    for name in (LEADERBOARD_FILE, ROBUSTNESS_FILE):
        if not (base / name).is_file():
            raise fr.FrontierInputError(f"{base / name}: expected the classical controllers' rows there; not found")
    for folder in extra:
        if not any((folder / n).is_file() for n in (LEADERBOARD_SEEDS_FILE, ROBUSTNESS_SEEDS_FILE)):
            raise fr.FrontierInputError(
                f"{folder}: expected a folder holding {LEADERBOARD_SEEDS_FILE} and {ROBUSTNESS_SEEDS_FILE}; "
                "found neither"
            )
    agents = sorted(p for p in (base / AGENTS_DIR).glob("*") if p.is_dir())
    folders = list(dict.fromkeys(p.resolve() for p in (base, *agents, *extra)))
    files: list[pathlib.Path] = [base / LEADERBOARD_FILE, base / ROBUSTNESS_FILE]

    def read(name: str, columns: Sequence[str]) -> list[Row]:
        rows: list[Row] = []
        for folder in folders:
            path = _shown(folder / name)
            if path.is_file():
                files.append(path)
                rows += fr.tagged(fr.read_table(path, columns), path)
        return rows

    def tried(name: str, columns: Sequence[str]) -> list[Row]:
        rows: list[Row] = []
        for folder in recipes:
            path = _shown(folder / name)
            if not path.is_file():
                raise fr.FrontierInputError(f"{path}: expected the recipes' {name} there (--recipes); not found")
            files.append(path)
            rows += fr.tagged(fr.recipe_seed_rows(fr.read_table(path, columns)), path)
        return rows

    leaderboard = fr.tagged(fr.read_table(files[0], fr.LEADERBOARD_COLUMNS), files[0])
    variants = _shown(base / CLASSICAL_DIR / LEADERBOARD_FILE)  # the full protocol's other classical rows
    if variants.is_file():
        files.append(variants)
        leaderboard += fr.tagged(fr.read_table(variants, fr.LEADERBOARD_COLUMNS), variants)
    inputs = fr.FrontierInputs(
        leaderboard=leaderboard,
        robustness=fr.tagged(fr.read_table(files[1], fr.ROBUSTNESS_COLUMNS), files[1]),
        leaderboard_seeds=read(LEADERBOARD_SEEDS_FILE, (*fr.SEED_COLUMNS, *fr.LEADERBOARD_COLUMNS))
        + tried(LEADERBOARD_FILE, fr.LEADERBOARD_COLUMNS),
        robustness_seeds=read(ROBUSTNESS_SEEDS_FILE, (*fr.SEED_COLUMNS, *fr.ROBUSTNESS_COLUMNS))
        + tried(ROBUSTNESS_FILE, fr.ROBUSTNESS_COLUMNS),
    )
    return inputs, files


def _shown(path: pathlib.Path) -> pathlib.Path:
    """``path`` relative to the working directory when it is below it (shorter notes, portable provenance)."""
    try:
        return path.relative_to(pathlib.Path.cwd().resolve())
    except ValueError:
        return path


def frontier_config() -> dict[str, Any]:
    """What decides the frontier's numbers besides its inputs (hashed into ``config_sha256``)."""
    from edgefollow.evaluation.robustness import BREAK_RATIO, STANDARD

    return {
        "robustness_tasks": list(fr.ROBUSTNESS_TASKS),
        "speed_tasks": list(fr.SPEED_TASKS),
        "speed_backend": fr.SPEED_BACKEND,
        "break_ratio": BREAK_RATIO,
        "standard": STANDARD,
        "reference": fr.REFERENCE_CONTROLLER,
        "preview_model": fr.DEFAULT_PREVIEW_MODEL,
    }


def frontier_rows(points: Sequence[fr.FrontierPoint], files: Sequence[pathlib.Path]) -> list[Row]:
    """One ``frontier.csv`` row per point, with the provenance columns and the sha256 of the files behind it."""
    from edgefollow.evaluation.provenance import provenance

    digests = {str(f): hashlib.sha256(f.read_bytes()).hexdigest() for f in files}
    stamp = provenance(hashlib.sha256(json.dumps(frontier_config(), sort_keys=True).encode()).hexdigest())
    rows = []
    for point, front in zip(points, fr.on_frontier(points), strict=True):
        sources = list(dict.fromkeys((*map(str, files[:2]), *point.sources)))
        rows.append({
            "agent": point.agent, "training_seed": point.training_seed, "x": fmt(point.x),
            "standard_held_points": str(point.standard_held), "points_held": str(point.held),
            "y_tolerable": fmt(point.y_tolerable), "y_search": fmt(point.y_search),
            "n_tasks": str(len(point.speed_ratios)), "tasks": ";".join(point.speed_ratios),
            **{f"ratio_{t}": fmt(v) for t, v in point.speed_ratios.items()},
            **{f"search_ratio_{t}": fmt(v) for t, v in point.search_ratios.items()},
            "on_frontier": fmt(front), "sources": ";".join(sources),
            "sources_sha256": ";".join(f"{s}={digests[s]}" for s in sources), **stamp,
        })  # fmt: skip
    return rows


def summary(rows: Sequence[Row]) -> str:
    """The frontier as a Markdown table (agent, seed, x, held, y, y_search, tasks, on the frontier)."""
    lines = ["| agent | training seed | x | held / standard-held | y tolerable | y search | tasks | frontier |",
             "|---|---:|---:|---:|---:|---:|---:|---|"]  # fmt: skip
    for r in rows:
        lines.append(f"| {r['agent']} | {r['training_seed']} | {r['x']} | {r['points_held']} / "
                     f"{r['standard_held_points']} | {r['y_tolerable']} | {r['y_search']} | {r['n_tasks']} | "
                     f"{r['on_frontier']} |")  # fmt: skip
    return "\n".join(lines)


#: Marker of each agent in turn (colours from the figures' series), of the reference controllers (black) and
#: of the other classical controllers in turn (grey).
AGENT_MARKERS = ("o", "s", "^", "D", "v", "P", "X", "h", "<", ">")
REFERENCE_MARKERS = {fr.REFERENCE_CONTROLLER: "*", "standard": "s"}
CLASSICAL_MARKERS = ("x", "+", "1", "2", "3", "4")


def figure(points: Sequence[fr.FrontierPoint], path: pathlib.Path) -> pathlib.Path:
    """Every point's y against its x, a colour and marker per agent (hollow: ``y_search``), the frontier line."""
    from edgefollow.evaluation.figures import TITLE_FONT_SIZE, plt, save_figure, series_colour

    fig, ax = plt.subplots(figsize=(8.4, 5.6))
    others = iter(CLASSICAL_MARKERS * len(points))
    for p in (p for p in points if not p.training_seed):
        if p.agent in REFERENCE_MARKERS:
            _draw(ax, [p], REFERENCE_MARKERS[p.agent], "black", p.agent)
            ax.annotate(p.agent, (p.x, p.y_tolerable), textcoords="offset points", xytext=(5, 5), fontsize=7)
        else:  # the other classical controllers: in the legend, their labels would overlap the references'
            _draw(ax, [p], next(others), "dimgrey", p.agent)
    agents = list(dict.fromkeys(p.agent for p in points if p.training_seed))
    for k, agent in enumerate(agents):
        mine = [p for p in points if p.agent == agent and p.training_seed]
        _draw(ax, mine, AGENT_MARKERS[k % len(AGENT_MARKERS)], series_colour(k), agent)
    front = sorted((p for p, on in zip(points, fr.on_frontier(points), strict=True) if on), key=lambda p: p.x)
    ax.plot([p.x for p in front], [p.y_tolerable for p in front], "-", color="black", lw=1, label="frontier")
    ax.axhline(1.0, color="grey", lw=0.6, ls="--")
    ax.set_xlim(-0.05, 1.08)
    ax.set_ylim(bottom=-0.05)
    ax.set_xlabel(
        "robustness x: share of the standard-held points held at ≥ 0.5× own nominal speed\n"
        "(robustness suite, Curved and Step, model backend; the standard holds them by definition)"
    )
    ax.set_ylabel("speed y: geometric mean over tasks of\ntolerable speed ÷ FDP's (PyBullet leaderboard)")
    ax.set_title(
        "Speed-robustness frontier: one point per training seed (filled: tolerable speed, 0 after a failed\n"
        "low-speed check; hollow: the search's speed above the low speeds); black: FDP and the standard",
        fontsize=TITLE_FONT_SIZE,
    )
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    fig.tight_layout()
    return save_figure(fig, path)


def _draw(ax: Any, points: Sequence[fr.FrontierPoint], marker: str, colour: Any, label: str | None) -> None:
    """``points`` filled at ``y_tolerable`` and, where it differs, hollow at ``y_search`` joined by a dotted line."""
    size = 11 if marker == "*" else 6
    ax.plot([p.x for p in points], [p.y_tolerable for p in points], marker, color=colour, ms=size, ls="", label=label)
    for p in points:
        if p.y_search != p.y_tolerable:
            ax.plot([p.x, p.x], [p.y_tolerable, p.y_search], ":", color=colour, lw=0.8)
            ax.plot(p.x, p.y_search, marker, mfc="none", color=colour, ms=size)
