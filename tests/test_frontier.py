"""The speed–robustness frontier: x and y on hand-computed synthetic results, its inputs' errors, the CLI.

Also the robustness suite's per-training-seed rows, which the frontier's x reads: their ratios to each
seed's own nominal speed, and their aggregate, the suite's row of the agent.
"""

import csv
import hashlib
import pathlib
import re

import pytest
from edgefollow.evaluation import frontier as fr
from edgefollow.evaluation import frontier_report as report
from edgefollow.evaluation import robustness as rb
from edgefollow.evaluation.executors import LocalExecutor
from edgefollow.evaluation.leaderboard import read_rows
from edgefollow.evaluation.metrics import EpisodeMetrics
from edgefollow.evaluation.provenance import PROVENANCE_COLUMNS
from edgefollow.evaluation.runner import JobResult
from edgefollow.evaluation.statistics import iqm

import edgefollow  # noqa: F401

REPO = pathlib.Path(__file__).resolve().parents[1]
STAMP = dict.fromkeys(PROVENANCE_COLUMNS, "x")
#: FDP's tolerable speeds (mm/s) of the synthetic leaderboard.
FDP = {"straight": 80, "step": 20, "curved": 40, "random": 10}


# ---------------------------------------------------------------- synthetic result folders
def _speed(controller, task, top, search=None, window="geometry", **extra):
    row = {"controller": controller, "task": task, "backend": "pybullet", "preview_steps": "5",
           "preview_model": window, "top_speed_mm_s": str(top),
           "search_speed_mm_s": str(top if search is None else search)}  # fmt: skip
    return {**row, **extra}


def _point(controller, task, axis, value, ratio, low="", **extra):
    row = {"perturbation": axis, "value": value, "controller": controller, "task": task, "backend": "model",
           "preview_steps": "5", "preview_model": "geometry", "ratio_to_nominal": ratio,
           "low_speed_failure_mm_s": low}  # fmt: skip
    return {**row, **extra}


def _robust(controller, ratios, **extra):
    """Nominal rows on Curved and Step, then (task, axis, value) -> ratio ("" = no ratio, "low" = low-speed failure)."""
    rows = [_point(controller, t, "nominal", "", "1.00", **extra) for t in ("curved", "step")]
    for (task, axis, value), ratio in ratios.items():
        low = "2" if ratio == "low" else ""
        rows.append(_point(controller, task, axis, value, "0.00" if low else ratio, low, **extra))
    return rows


STANDARD_POINTS = {
    ("curved", "stiffness", "60000.0000"): "0.60",  # held
    ("curved", "measurement_delay", "1"): "0.40",  # below the ratio
    ("step", "stiffness", "60000.0000"): "0.50",  # held: the ratio is inclusive
    ("step", "friction", "0.2000"): "low",  # a low-speed failure holds nothing
    ("step", "bias_force", "8.0000"): "0.70",  # held
}
HELD = {("curved", "stiffness", "60000.0000"), ("step", "stiffness", "60000.0000"), ("step", "bias_force", "8.0000")}


def _write(path: pathlib.Path, rows):
    path.parent.mkdir(parents=True, exist_ok=True)
    columns = list(dict.fromkeys(c for r in rows for c in r))
    with path.open("w", newline="") as handle:
        writer = csv.DictWriter(handle, columns)
        writer.writeheader()
        writer.writerows(rows)


def _seeded(agent, seed, rows):
    return [{"agent": agent, "training_seed": str(seed), **r, "controller": f"{agent}@{seed}"} for r in rows]


def make_results(root: pathlib.Path) -> pathlib.Path:
    """results/ with FDP, the standard, two seeds of ``ppo``, one of ``sac`` (3 tasks) and a ``ghost`` agent."""
    results = root / "results"
    leaderboard = [_speed("fdp", t, v) for t, v in FDP.items()]
    leaderboard += [_speed("fdp", t, 3 * v, window="path") for t, v in FDP.items()]  # not the reference window
    leaderboard += [_speed("standard", t, v // 2) for t, v in FDP.items()]
    leaderboard += [_speed("ppo", t, 999, training_seeds="0;1") for t in FDP]  # an aggregate: not read
    _write(results / "leaderboard.csv", leaderboard)
    fdp_points = {("curved", "stiffness", "60000.0000"): "0.30", ("step", "stiffness", "60000.0000"): "0.80",
                  ("step", "bias_force", "8.0000"): "0.60"}  # fmt: skip
    _write(results / "robustness.csv", _robust("standard", STANDARD_POINTS) + _robust("fdp", fdp_points))
    ppo0 = [_speed("", "straight", 160), _speed("", "step", 40), _speed("", "curved", 80), _speed("", "random", 10)]
    ppo1 = [_speed("", "straight", 160), _speed("", "step", 0, 30), _speed("", "curved", 80), _speed("", "random", 10)]
    _write(results / "leaderboard_seeds.csv", _seeded("ppo", 0, ppo0) + _seeded("ppo", 1, ppo1)
           + _seeded("ghost", 0, ppo0))  # fmt: skip
    held0 = {("curved", "stiffness", "60000.0000"): "0.50", ("step", "stiffness", "60000.0000"): "0.49",
             ("step", "bias_force", "8.0000"): "1.00", ("curved", "measurement_delay", "1"): "0.90"}  # fmt: skip
    held1 = {point: "0.95" for point in HELD}
    sac = {point: "0.95" for point in sorted(HELD)[:2]}  # no row at one standard-held point
    seeds = _seeded("ppo", 0, _robust("", held0)) + _seeded("ppo", 1, _robust("", held1))
    _write(results / "robustness_seeds.csv", seeds + _seeded("sac", 0, _robust("", sac)))
    sac_speeds = [_speed("", "straight", 40), _speed("", "step", 20), _speed("", "curved", 40)]
    _write(results / "agents" / "sac" / "leaderboard_seeds.csv", _seeded("sac", 0, sac_speeds))
    return results


def _inputs(root):
    results = make_results(root)
    inputs, files = report.read_inputs(results, [])
    return inputs, files


# ---------------------------------------------------------------- x, y and the frontier
def test_x_and_y_on_the_synthetic_results(tmp_path):
    inputs, _ = _inputs(tmp_path)
    points, notes = fr.frontier_points(inputs)
    got = {(p.agent, p.training_seed): p for p in points}
    assert list(got) == [("standard", ""), ("fdp", ""), ("ppo", "0"), ("ppo", "1")]
    assert [(p.held, p.standard_held) for p in got.values()] == [(3, 3), (2, 3), (2, 3), (3, 3)]
    assert got["standard", ""].x == 1.0 and got["fdp", ""].x == pytest.approx(2 / 3)
    assert got["ppo", "0"].x == pytest.approx(2 / 3)  # 0.49 at Step's stiffness is below 0.5; the delay is not counted
    assert got["standard", ""].y_tolerable == pytest.approx(0.5) and got["fdp", ""].y_tolerable == 1.0
    assert got["ppo", "0"].speed_ratios == {"straight": 2.0, "step": 2.0, "curved": 2.0, "random": 1.0}
    assert got["ppo", "0"].y_tolerable == pytest.approx(8**0.25)
    assert got["ppo", "1"].y_tolerable == 0.0  # a 0 at Step (failed low-speed check) is a 0 mean
    assert got["ppo", "1"].y_search == pytest.approx((2.0 * 1.5 * 2.0 * 1.0) ** 0.25)
    assert fr.on_frontier(points) == [True, False, True, False]
    ghost, sac = (n for n in notes if n.startswith(("ghost", "sac")))
    assert ghost.startswith("ghost (training seed 0): rows in ") and "none in the robustness inputs" in ghost
    assert sac.startswith("sac (training seed 0): no robustness row at 1 of the 3 standard-held points")


def test_an_agent_with_three_tasks_averages_over_them(tmp_path):
    inputs, _ = _inputs(tmp_path)
    rows = [r for r in inputs.robustness_seeds if r["agent"] != "sac"]
    rows += _seeded("sac", 0, _robust("", {p: "0.95" for p in HELD}))
    points, _ = fr.frontier_points(fr.FrontierInputs(inputs.leaderboard, inputs.robustness,
                                                     inputs.leaderboard_seeds, rows))  # fmt: skip
    (sac,) = [p for p in points if p.agent == "sac"]
    assert list(sac.speed_ratios) == ["straight", "step", "curved"]
    assert sac.y_tolerable == pytest.approx(0.5 ** (1 / 3)) and sac.x == 1.0


def test_the_standard_held_points_are_where_it_keeps_half_its_nominal_speed(tmp_path):
    rows = _robust("standard", STANDARD_POINTS) + [_point("standard", "straight", "stiffness", "60000.0000", "0.90")]
    assert fr.standard_held(fr.standard_rows(rows, "robustness.csv")) == HELD


def test_the_standard_at_two_settings_is_refused():
    rows = _robust("standard", STANDARD_POINTS) + _robust("standard", STANDARD_POINTS, preview_steps="0")
    with pytest.raises(fr.FrontierInputError, match=r"^robustness.csv: expected the 'standard' controller's rows"):
        fr.standard_rows(rows, "robustness.csv")


@pytest.mark.parametrize(
    ("values", "expected"), [([2.0, 8.0], 4.0), ([2.0, 0.0, 8.0], 0.0), ([3.0], 3.0), ([1.0, 1.0, 1.0, 16.0], 2.0)]
)
def test_geometric_mean(values, expected):
    assert fr.geometric_mean(values) == pytest.approx(expected)


def test_geometric_mean_of_nothing_is_refused():
    with pytest.raises(ValueError, match="expected at least one value"):
        fr.geometric_mean([])


def test_the_frontier_is_the_non_dominated_points():
    def point(x, y):
        return fr.FrontierPoint("a", "0", 4, round(4 * x), {"straight": y}, {"straight": y})

    points = [point(0.25, 2.0), point(0.5, 2.0), point(1.0, 1.0), point(0.5, 1.5), point(1.0, 1.0)]
    assert fr.on_frontier(points) == [False, True, True, False, True]


# ---------------------------------------------------------------- bad inputs
@pytest.mark.parametrize(
    ("damage", "message"),
    [
        (lambda r: (r / "robustness.csv").unlink(),
         r"results/robustness.csv: expected the classical controllers. rows there; not found"),
        (lambda r: (r / "robustness_seeds.csv").write_bytes(b"\x89PNG\r\n\x1a\n\x00\xff\xfe"),
         r"results/robustness_seeds.csv: expected a CSV file with columns agent, training_seed, perturbation"),
        (lambda r: (r / "leaderboard.csv").write_text("controller,task\nfdp,straight\n"),
         r"results/leaderboard.csv: expected a CSV with columns .*; missing backend, preview_steps"),
        (lambda r: _write(r / "leaderboard.csv", [_speed("fdp", "straight", 80)]),
         r"results/leaderboard.csv: expected fdp rows \(pybullet, geometry window\) .*; missing or 0 on step, curved"),
    ],
)  # fmt: skip
def test_bad_inputs_get_one_line_naming_the_file(tmp_path, monkeypatch, capsys, damage, message):
    from edgefollow.cli import main

    damage(make_results(tmp_path))
    monkeypatch.chdir(tmp_path)
    assert main(["frontier", "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("edgefollow frontier: ")
    assert re.search(message, err), err
    assert not (tmp_path / "out" / "frontier.csv").exists()


def test_a_results_folder_without_per_seed_files_is_refused(tmp_path, monkeypatch, capsys):
    from edgefollow.cli import main

    make_results(tmp_path)
    (tmp_path / "empty").mkdir()
    monkeypatch.chdir(tmp_path)
    assert main(["frontier", "--results", "empty", "--out", "out"]) == 2
    assert "empty: expected a folder holding leaderboard_seeds.csv and robustness_seeds.csv" in capsys.readouterr().err


# ---------------------------------------------------------------- the command
def test_the_command_writes_the_csv_and_the_figure(tmp_path, monkeypatch, capsys):
    from edgefollow.cli import main

    make_results(tmp_path)
    recipe = tmp_path / "recipe"
    _write(recipe / "leaderboard_seeds.csv", _seeded("residual", 3, [_speed("", t, v) for t, v in FDP.items()]))
    _write(recipe / "robustness_seeds.csv", _seeded("residual", 3, _robust("", {p: "0.50" for p in HELD})))
    monkeypatch.chdir(tmp_path)
    assert main(["frontier", "--results", "recipe", "--out", "out"]) == 0
    captured = capsys.readouterr()
    assert "ghost (training seed 0)" in captured.err and "sac (training seed 0)" in captured.err
    rows = read_rows(tmp_path / "out" / "frontier.csv")
    assert tuple(rows[0]) == report.FRONTIER.columns
    got = {(r["agent"], r["training_seed"]): r for r in rows}
    assert list(got) == [("standard", ""), ("fdp", ""), ("ppo", "0"), ("ppo", "1"), ("residual", "3")]
    ppo = got["ppo", "0"]
    assert (ppo["x"], ppo["standard_held_points"], ppo["points_held"]) == ("0.6667", "3", "2")
    assert (ppo["y_tolerable"], ppo["y_search"], ppo["n_tasks"]) == (f"{8**0.25:.4f}", f"{8**0.25:.4f}", "4")
    assert (ppo["ratio_step"], ppo["ratio_random"], ppo["on_frontier"]) == ("2.0000", "1.0000", "yes")
    assert got["ppo", "1"]["y_tolerable"] == "0.0000" and got["ppo", "1"]["search_ratio_step"] == "1.5000"
    assert got["residual", "3"]["x"] == "1.0000" and got["residual", "3"]["y_tolerable"] == "1.0000"
    assert got["residual", "3"]["sources"].split(";") == [
        "results/leaderboard.csv", "results/robustness.csv", "recipe/leaderboard_seeds.csv",
        "recipe/robustness_seeds.csv",
    ]  # fmt: skip
    digests = dict(part.split("=") for part in got["residual", "3"]["sources_sha256"].split(";"))
    assert (
        digests["recipe/robustness_seeds.csv"]
        == hashlib.sha256((recipe / "robustness_seeds.csv").read_bytes()).hexdigest()
    )
    assert all(r["git_commit"] and r["date_utc"] and len(r["config_sha256"]) == 64 for r in rows)
    assert (tmp_path / "out" / "figures" / "frontier.png").stat().st_size > 1000
    assert "| ppo | 0 | 0.6667 | 2 / 3 |" in captured.out


@pytest.mark.parametrize(
    ("path", "expected"),
    [
        ("runs/ablation/no_curriculum/seed1", ("no_curriculum", "1")),
        ("/abs/runs/ppo_adaptive_seed3", ("ppo_adaptive", "3")),
        ("runs/pilot_c", ("pilot_c", "")),
    ],
)
def test_a_run_folder_names_its_recipe_and_training_seed(path, expected):
    assert fr.recipe_of_run(path) == expected


def test_recipes_tried_get_points_from_their_run_folders_rows(tmp_path, monkeypatch, capsys):
    from edgefollow.cli import main

    make_results(tmp_path)
    tried = tmp_path / "tried"
    runs = ["runs/wide/seed0", "runs/wide/seed1"]
    speeds = [_speed(run, t, v * (k + 1)) for k, run in enumerate(runs) for t, v in FDP.items()]
    _write(tried / "leaderboard.csv", speeds + [_speed("fdp", t, v) for t, v in FDP.items()])
    _write(tried / "robustness.csv", _robust(runs[0], {p: "0.50" for p in HELD}) + _robust(runs[1], {}))
    monkeypatch.chdir(tmp_path)
    assert main(["frontier", "--recipes", "tried", "--out", "out"]) == 0
    got = {(r["agent"], r["training_seed"]): r for r in read_rows(tmp_path / "out" / "frontier.csv")}
    assert got["wide", "0"]["x"] == "1.0000" and got["wide", "0"]["y_tolerable"] == "1.0000"
    assert ("wide", "1") not in got and "wide (training seed 1)" in capsys.readouterr().err  # no robustness points
    assert main(["frontier", "--recipes", "nowhere", "--out", "out"]) == 2
    assert "nowhere/leaderboard.csv: expected the recipes' leaderboard.csv there" in capsys.readouterr().err


# ---------------------------------------------------------------- the suite's per-seed rows
def seed_dependent_job(job):
    """Completes below 40 mm/s (ppo@1: 20), times 0.3 above 50,000 N/m and 0.5 for seed 1 at any delay."""
    options = dict(job.setting.env_options)
    second = job.setting.controller.endswith("@1")
    limit = 0.040 * (0.5 if second else 1.0) * (0.3 if options.get("stiffness", 0) > 50000 else 1.0)
    limit *= 0.5 if second and "measurement_delay" in options else 1.0
    episodes = []
    for _seed in job.seeds:
        ok = job.tangential_speed <= limit + 1e-12
        episodes.append(EpisodeMetrics(1.0, 2.0, ok, 1.0, "success" if ok else "excessive_force", 0.001, 10, ()))
    return JobResult(job, tuple(episodes), "")


def test_per_seed_rows_hold_each_seed_against_its_own_nominal_speed_and_aggregate_to_the_suite_s_row():
    config = rb.RobustnessConfig(controllers=("standard", "ppo"), tasks=("curved",), seeds=(0,),
                                 training_seeds=(0, 1), axes=("measurement_delay",))  # fmt: skip
    with LocalExecutor(workers=1, progress=False, function=seed_dependent_job) as executor:
        results = rb.run_suite(config, executor)
    seeds = rb.suite_seed_rows(results, config, STAMP)
    assert all(set(rb.ROBUSTNESS_SEEDS.columns) <= set(r) for r in seeds)
    by = {(r["training_seed"], r["perturbation"], r["value"]): r for r in seeds}
    assert len(by) == 2 * 4 and {r["agent"] for r in seeds} == {"ppo"}
    assert by["0", "nominal", ""]["top_speed_mm_s"] == "40" and by["1", "nominal", ""]["top_speed_mm_s"] == "20"
    assert by["0", "measurement_delay", "2"]["ratio_to_nominal"] == "1.00"
    assert by["1", "measurement_delay", "2"]["top_speed_mm_s"] == "10"
    assert by["1", "measurement_delay", "2"]["ratio_to_nominal"] == "0.50"  # against its own 20, not the IQM
    aggregated = {(r["perturbation"], r["value"]): r for r in rb.suite_rows(results, config, STAMP)
                  if r["controller"] == "ppo"}  # fmt: skip
    for _seed, axis, value in by:
        tops = [float(by[k, axis, value]["top_speed_mm_s"]) for k in ("0", "1")]
        assert aggregated[axis, value]["top_speed_mm_s"] == f"{iqm(tops):.1f}"
    assert aggregated["measurement_delay", "2"]["top_speed_mm_s"] == "25.0"


def test_the_committed_per_seed_rows_aggregate_to_the_committed_suite():
    seeds = read_rows(REPO / "results" / rb.ROBUSTNESS_SEEDS.name)
    suite = {(r["perturbation"], r["value"], r["controller"], r["task"]): r
             for r in read_rows(REPO / "results" / rb.ROBUSTNESS.name)}  # fmt: skip
    groups: dict[tuple[str, ...], list[float]] = {}
    for row in seeds:
        groups.setdefault((row["perturbation"], row["value"], row["agent"], row["task"]), []).append(
            float(row["top_speed_mm_s"])
        )
    assert {key[2] for key in groups} >= {"ppo", "ppo_robust"}
    for key, tops in groups.items():
        assert len(tops) == len(suite[key]["training_seeds"].split(";"))
        assert suite[key]["top_speed_mm_s"] == f"{iqm(tops):.1f}", key
