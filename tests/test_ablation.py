"""The ablation of a training recipe: its spec, resumable training, evaluation and tables."""

from __future__ import annotations

import csv
import dataclasses
import pathlib

import pytest
import yaml
from edgefollow.agents import seeds
from edgefollow.evaluation.config import SearchGrid
from edgefollow.evaluation.studies import ablation, ablation_report

from edgefollow.cli import build_parser
from tests.test_training_seeds import TINY, TINY_RUNS

REPO = pathlib.Path(__file__).resolve().parents[1]
BASE = REPO / "configs" / "agents" / "ppo_robust.yaml"
#: The recipe of the zoo's ppo (a spec with {zoo: ppo} on this base warns of no other recipe).
PPO = REPO / "configs" / "agents" / "ppo.yaml"
#: The committed ablation of the robust recipe (configs/agents/ holds training configs only).
SPEC = REPO / "configs" / "ablation" / "ppo_robust.yaml"


def write_spec(folder: pathlib.Path, text: str) -> pathlib.Path:
    path = folder / "spec.yaml"
    path.write_text(text)
    return path


def spec_text(
    variants: str = "  a: {overrides: [n_envs=64]}\n", seeds_: str = "[0, 1, 2]", base: str = str(BASE)
) -> str:
    return f"base: {base}\nseeds: {seeds_}\nvariants:\n{variants}"


def args(*argv: str) -> object:
    return build_parser(("ablation",)).parse_args(["ablation", *argv])


# ------------------------------------------------------------------ spec
def test_committed_spec_loads() -> None:
    spec = ablation.load_spec(SPEC)
    names = [v.name for v in spec.variants]
    assert names == ["full", "nominal_speeds", "no_delay", "no_physics", "uniform_speed"]
    assert spec.variants[0].zoo == "ppo_robust" and len(spec.seeds) >= ablation.MIN_SEEDS


def test_null_overrides_remove_the_draws() -> None:
    from edgefollow.agents.config import load_config
    from edgefollow.agents.policies import config_of_env_kwargs

    spec = ablation.load_spec(SPEC)
    physics = next(v for v in spec.variants if v.name == "no_physics")
    env = config_of_env_kwargs(load_config(spec.base, [*spec.overrides, *physics.overrides]).env_kwargs)
    assert env.tangential_speed_range == [0.002, 0.5]
    for name in ("stiffness_range", "friction_range", "force_noise_std_range", "bias_force_range"):
        assert getattr(env, name) is None
    assert env.measurement_delay_range is None


@pytest.mark.parametrize(
    ("text", "match"),
    [
        (spec_text() + "seed: [0]\n", r"spec: unknown key 'seed'\. Did you mean 'seeds'\?"),
        ("seeds: [0, 1, 2]\nvariants: {a: {zoo: ppo}}\n", r"base: missing"),
        (spec_text(base="configs/agents/nope.yaml"), r"base: expected a training config file, got 'configs/"),
        (spec_text(seeds_="[0, 0, 1]"), r"seeds: expected a list of distinct non-negative integers"),
        (
            spec_text("  a: {overide: [n_envs=64]}\n"),
            r"variants\.a: unknown key 'overide'\. Did you mean 'overrides'\?",
        ),
        (spec_text("  a: {overrides: [n_envs=64], zoo: ppo}\n"), r"variants\.a: expected \{overrides"),
        (spec_text("  a: {overrides: [n_env=64]}\n"), r"variants\.a\.overrides: .*unknown key 'n_env'.*'n_envs'"),
        (spec_text("  a: {overrides: [n_envs]}\n"), r"variants\.a\.overrides: override: expected key=value"),
        (
            spec_text("  a: {overrides: ['env_kwargs.friction_range=[0.3, 0.1]']}\n"),
            r"variants\.a\.overrides: env_kwargs",
        ),
        (spec_text("  a: {zoo: ppoo}\n"), r"variants\.a\.zoo: expected an agent of the zoo .*Did you mean 'ppo'\?"),
        (spec_text("  a/b: {zoo: ppo}\n"), r"variants\.a/b: expected a folder name"),
        (spec_text("  {}\n").replace("variants:\n  {}", "variants: {}"), r"variants: expected a mapping"),
    ],
)
def test_bad_specs_name_the_key(tmp_path: pathlib.Path, text: str, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        ablation.load_spec(write_spec(tmp_path, text))


def test_few_seeds_and_unchanged_variants_warn(tmp_path: pathlib.Path) -> None:
    text = spec_text("  same: {overrides: [env_kwargs.tangential_speed_draw=log-uniform]}\n", seeds_="[0]")
    with pytest.warns(UserWarning) as caught:
        ablation.load_spec(write_spec(tmp_path, text))
    messages = " | ".join(str(w.message) for w in caught)
    assert "variants.same: its overrides" in messages and "fewer than 3 training seeds" in messages


def test_a_zoo_agent_of_another_recipe_warns(tmp_path: pathlib.Path) -> None:
    from edgefollow.agents.config import load_config

    budget = load_config(BASE).n_timesteps  # the recipe's own, against ppo's 1.0 M
    with pytest.warns(UserWarning, match=rf"variants\.z\.zoo: 'ppo' .*n_timesteps: 1000000 vs {budget}") as caught:
        ablation.load_spec(write_spec(tmp_path, spec_text("  z: {zoo: ppo}\n")))
    assert "env_kwargs.measurement_delay_range: None vs [0, 3]" in str(caught[0].message)


def test_a_zoo_agent_not_trained_yet_is_missing(tmp_path: pathlib.Path) -> None:
    base = tmp_path / "mine_base.yaml"
    base.write_text(PPO.read_text())
    (tmp_path / "mine.yaml").write_text(PPO.read_text())  # its config beside the base: to be trained, then exported
    spec = ablation.load_spec(write_spec(tmp_path, spec_text("  full: {zoo: mine}\n  z: {zoo: ppo}\n", base=str(base))))
    runs = ablation.plan_runs(spec, tmp_path / "runs")
    assert [bool(r.missing) for r in runs] == [True] * 3 + [False] * 3
    assert runs[0].missing.startswith("not in the zoo") and runs[3].folder.name == "seed0"


# ------------------------------------------------------------------ training
def test_finished_runs_are_not_trained_again(tmp_path: pathlib.Path, monkeypatch: pytest.MonkeyPatch) -> None:
    variants = "  a: {overrides: [n_envs=64]}\n  z: {zoo: ppo}\n"
    spec = ablation.load_spec(write_spec(tmp_path, spec_text(variants, base=str(PPO))))
    runs_dir = tmp_path / "runs"
    done = runs_dir / "a" / "seed1"
    done.mkdir(parents=True)
    for name in ablation.FINISHED_FILES:
        (done / name).write_text("x")
    (runs_dir / "a" / "seed2").mkdir()
    (runs_dir / "a" / "seed2" / "model.zip").write_text("x")  # no summary.json: stopped before its end
    trained: list[seeds.SeedJob] = []
    monkeypatch.setattr(seeds, "train_seeds", lambda jobs, *a: trained.extend(jobs) or [])
    ablation.train_missing(spec, ablation.plan_runs(spec, runs_dir), workers=2)
    assert [(job.seed, job.out_dir) for job in trained] == [
        (0, str(runs_dir / "a" / "seed0")),
        (2, str(runs_dir / "a" / "seed2")),
    ]
    assert "n_envs=64 seed=0 --out" in trained[0].command
    assert yaml.safe_load(trained[0].config_yaml)["n_envs"] == 64


def test_no_train_lists_what_is_missing(tmp_path: pathlib.Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = write_spec(tmp_path, spec_text())
    code = ablation.run(
        args("--spec", str(path), "--runs", str(tmp_path / "r"), "--out", str(tmp_path / "o"), "--no-train")
    )
    err = capsys.readouterr().err
    assert code == ablation.RUN_FAILED
    assert "missing 3 of 3 runs; run without --no-train to train them" in err
    assert f"a seed 1: not trained ({tmp_path / 'r' / 'a' / 'seed1'})" in err
    assert "no finished run to evaluate" in err and not (tmp_path / "o" / ablation_report.CSV_FILE).exists()


def test_an_interrupted_evaluation_says_how_to_go_on(
    tmp_path: pathlib.Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    def interrupt(*_: object) -> None:
        raise KeyboardInterrupt

    monkeypatch.setattr(ablation_report, "evaluate_runs", interrupt)
    path = write_spec(tmp_path, spec_text("  z: {zoo: ppo}\n", seeds_="[0, 1, 2]", base=str(PPO)))
    argv = ("--spec", str(path), "--runs", str(tmp_path / "r"), "--out", str(tmp_path / "o"), "--workers", "1")
    assert ablation.run(args(*argv, "--no-progress")) == ablation.INTERRUPTED
    assert f"interrupted; finished evaluation jobs are kept in {tmp_path / 'o' / ablation.JOBS_FILE}" in (
        capsys.readouterr().err
    )


def test_a_bad_spec_is_a_usage_error(tmp_path: pathlib.Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = write_spec(tmp_path, spec_text("  a: {zoo: sacc}\n"))
    code = ablation.run(args("--spec", str(path), "--runs", str(tmp_path / "r"), "--out", str(tmp_path / "o")))
    assert code == ablation.USAGE_ERROR
    assert "edgefollow ablation: variants.a.zoo: expected an agent of the zoo" in capsys.readouterr().err


# ------------------------------------------------------------------ tables
def rows_of(variant: str, values: list[tuple[str, str, str]]) -> list[dict[str, str]]:
    return [
        {"variant": variant, "training_seed": str(k), "step_pass_2mm_s": p, "step_top_speed_mm_s": v,
         "curved_ratio_stiffness_60000": r, "curved_rms_20mm_s_n": "0.3"}
        for k, (p, v, r) in enumerate(values)
    ]  # fmt: skip


def test_aggregate_gives_median_range_and_pass_counts() -> None:
    rows = rows_of("a", [("yes", "40", "0.50"), ("no", "0", ""), ("yes", "90", "0.80")])
    rows += rows_of("b", [("no", "10", "")])
    columns = ("step_pass_2mm_s", "step_top_speed_mm_s", "curved_ratio_stiffness_60000", "curved_rms_20mm_s_n")
    cells = ablation_report.aggregate(rows, columns)
    assert cells["a"] == {
        "training seeds": "0, 1, 2",
        "step_pass_2mm_s": "2/3",
        "step_top_speed_mm_s": "40 [0–90]",
        "curved_ratio_stiffness_60000": "0.65 [0.50–0.80] (1 n/a)",
        "curved_rms_20mm_s_n": "0.300 [0.300–0.300]",
    }
    assert cells["b"]["step_pass_2mm_s"] == "0/1" and cells["b"]["curved_ratio_stiffness_60000"] == "n/a"
    text = ablation_report.markdown(rows, columns, "edgefollow ablation --spec S")
    assert "| step: passes 2 mm/s (seeds) | 2/3 | 0/1 |" in text
    assert "| curved: × nominal speed at stiffness 60000 N/m |" in text and "Reproduce: `edgefollow ablation" in text


def test_a_plan_needs_the_nominal_runs_of_its_measures() -> None:
    with pytest.raises(ValueError, match=r"rms_task: expected tasks among tasks \('step',\), got \('curved',\)"):
        ablation_report.evaluate_runs([], ablation_report.EvaluationPlan(tasks=("step",), robustness_tasks=()), None)


def test_plan_columns() -> None:
    columns = ablation_report.EvaluationPlan().columns()
    assert columns[:2] == ("straight_pass_2mm_s", "straight_pass_5mm_s") and "random_top_speed_mm_s" in columns
    assert "curved_rms_20mm_s_n" in columns and columns[-1] == "curved_ratio_stiffness_100000"
    assert "step_ratio_measurement_delay_3" in columns and len(columns) == 8 + 4 + 1 + 8


# ------------------------------------------------------------------ end to end
#: A reduced evaluation: one seed, Step and Curved, the 5 mm/s check, speeds up to 40 mm/s, two perturbations.
SMALL = ablation_report.EvaluationPlan(
    tasks=("step", "curved"),
    robustness_tasks=("curved",),
    perturbations=(("measurement_delay", 2), ("stiffness", 60000.0)),
    seeds=(0,),
    search=SearchGrid(start_m_s=0.020, coarse_step_m_s=0.020, maximum_m_s=0.040, low_speeds_m_s=(0.005,)),
)


def test_a_zoo_run_is_evaluated_on_the_plan() -> None:
    from edgefollow.agents.catalogue import ZOO_DIR
    from edgefollow.evaluation.executors import LocalExecutor

    plan = dataclasses.replace(SMALL, tasks=("straight",), robustness_tasks=("straight",), rms_task="straight")
    run = ablation.Run("ppo", 0, ZOO_DIR / "ppo" / "seed0")
    with LocalExecutor(1, progress=False, batch=True) as executor:
        (row,) = ablation_report.evaluate_runs([run], plan, executor)
    assert set(row) == {*ablation_report.ID_COLUMNS, *plan.columns()}
    # ppo follows Straight from 2 to 269 mm/s (results/leaderboard_seeds.csv): it passes 5 and reaches the cap
    assert (row["straight_pass_5mm_s"], row["straight_top_speed_mm_s"]) == ("yes", "40")
    assert row["training_timesteps"] == "1007616" and 0 < float(row["straight_rms_20mm_s_n"]) < 1
    for column in ("straight_ratio_measurement_delay_2", "straight_ratio_stiffness_60000"):
        assert 0 <= float(row[column]) <= 1


@pytest.mark.slow
def test_ablation_trains_evaluates_and_resumes(tmp_path: pathlib.Path, capsys: pytest.CaptureFixture[str]) -> None:
    base = tmp_path / "tiny.yaml"
    base.write_text(yaml.safe_dump({**TINY, "algo": "ppo", **TINY_RUNS["ppo"], "env_kwargs": {
        **TINY["env_kwargs"], "history": 4, "friction_range": [0.0, 0.2]}}))  # fmt: skip
    variants = "  full: {overrides: []}\n  no_friction: {overrides: [env_kwargs.friction_range=null]}\n"
    path = write_spec(tmp_path, spec_text(variants, seeds_="[0]", base=str(base)))
    argv = ("--spec", str(path), "--runs", str(tmp_path / "runs"), "--out", str(tmp_path / "out"), "--no-progress")
    assert ablation.run(args(*argv), plan=SMALL) == 0
    out = capsys.readouterr().out
    assert "training 2 runs, 2 at a time" in out
    with open(tmp_path / "out" / ablation_report.CSV_FILE) as handle:
        rows = list(csv.DictReader(handle))
    assert [(r["variant"], r["training_seed"]) for r in rows] == [("full", "0"), ("no_friction", "0")]
    for row in rows:
        assert row["step_pass_5mm_s"] in ("yes", "no") and row["training_timesteps"] == "2048"
        assert int(row["curved_top_speed_mm_s"]) in range(0, 41) and row["git_commit"] and row["config_sha256"]
        assert float(row["curved_rms_20mm_s_n"]) > 0
        ratio = row["curved_ratio_measurement_delay_2"]
        assert ratio == "" if row["curved_top_speed_mm_s"] == "0" else float(ratio) >= 0
    assert (tmp_path / "runs" / "no_friction" / "seed0" / seeds.LOG_FILE).is_file()
    assert "| measure | full | no_friction |" in (tmp_path / "out" / ablation_report.MARKDOWN_FILE).read_text()
    assert ablation.run(args(*argv), plan=SMALL) == 0  # resumed: nothing left to train
    assert "training" not in capsys.readouterr().out.split("evaluating")[0]
