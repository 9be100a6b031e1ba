import argparse
import csv
import dataclasses
import importlib.util
import pathlib

import numpy as np
import pytest
import yaml
from edgefollow.evaluation import commands
from edgefollow.evaluation.config import (
    EvaluateConfig,
    PreviewStudy,
    SearchGrid,
    config_sha256,
    load_config,
    quick_config,
)
from edgefollow.evaluation.executors import LocalExecutor, make_executor
from edgefollow.evaluation.outputs import write_results
from edgefollow.evaluation.provenance import PROVENANCE_COLUMNS
from edgefollow.evaluation.sweep import run_evaluation

from edgefollow.cli import main

from .conftest import LeadCompensator

CONFIGS = pathlib.Path(__file__).resolve().parents[1] / "configs" / "experiments"
TABLES = ("leaderboard.csv", "speed_sweep.csv", "preview_study.csv", "paper_comparison.csv")


class LeadPolicy:
    """Yong's standard lead compensator as an SB3-style policy (stand-in independent of baselines/)."""

    def __init__(self, env):
        self.scale = env.unwrapped.config.max_normal_speed
        self.lead = LeadCompensator(self.scale)

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        if episode_start is not None and np.any(episode_start):
            self.lead = LeadCompensator(self.scale)
        return self.lead(observation)[0].astype(np.float32), state


def lead_policy(env):
    return LeadPolicy(env)


LEAD_SPEC = f"{__name__}:lead_policy"
TINY = EvaluateConfig(
    controllers=(LEAD_SPEC,),
    path_controllers=(),
    tasks=("step",),
    seeds=(0, 1),
    sweep_speeds_m_s=(0.020, 0.040),
    search=SearchGrid(start_m_s=0.020, coarse_step_m_s=0.020, maximum_m_s=0.080),
    preview_study=PreviewStudy(controllers=(LEAD_SPEC,), tasks=("curved",), preview_steps=(0, 3), seeds=(0,)),
)


def strip_provenance(path):
    with path.open(newline="") as handle:
        return [{k: v for k, v in r.items() if k not in PROVENANCE_COLUMNS} for r in csv.DictReader(handle)]


def test_quick_cli_end_to_end(tmp_path, capsys):
    code = main(["evaluate", "--quick", "--out", str(tmp_path), "--workers", "2", "--no-progress"])
    assert code == 0
    for name in (*TABLES, "leaderboard.md", "evaluate_config.yaml"):
        assert (tmp_path / name).is_file(), name
    rows = strip_provenance(tmp_path / "leaderboard.csv")
    assert {(r["controller"], r["task"]) for r in rows} == {
        (c, t) for c in ("standard", "fdp") for t in ("straight", "step")
    }
    assert all(int(r["top_speed_mm_s"]) > 0 and r["n_seeds"] == "2" for r in rows)
    figures = sorted(p.name for p in (tmp_path / "figures").iterdir())
    assert "tolerable_speed.png" in figures and "traces_step.png" in figures and "preview_study.png" in figures
    saved = load_config(tmp_path / "evaluate_config.yaml")
    assert saved == quick_config()
    first = {r["config_sha256"] for r in csv.DictReader((tmp_path / "leaderboard.csv").open())}
    assert first == {config_sha256(saved)}
    assert "| controller |" in capsys.readouterr().out


def test_results_do_not_depend_on_workers_and_rerun_replaces_rows(tmp_path):
    for workers, out in ((1, tmp_path / "a"), (2, tmp_path / "b"), (2, tmp_path / "b")):
        with LocalExecutor(workers=workers, progress=False) as executor:
            results = run_evaluation(TINY, executor)
        write_results(results, out, {"workers": workers}, draw_figures=False)
    for name in TABLES:
        assert strip_provenance(tmp_path / "a" / name) == strip_provenance(tmp_path / "b" / name), name
    sweep = strip_provenance(tmp_path / "b" / "speed_sweep.csv")
    assert len(sweep) == 2  # two speeds, no duplicates after the re-run
    assert (tmp_path / "a" / "leaderboard.csv").read_text().count(LEAD_SPEC) == 1


def test_config_round_trip_and_hash():
    config = EvaluateConfig()
    assert EvaluateConfig.from_dict(config.to_dict()) == config
    assert config_sha256(config) == config_sha256(EvaluateConfig.from_dict(config.to_dict()))
    assert config_sha256(config) != config_sha256(dataclasses.replace(config, seeds=(0, 1, 2, 3, 5)))
    yaml.safe_load(yaml.safe_dump(config.to_dict()))  # plain data only


@pytest.mark.parametrize(
    ("name", "expected"), [("evaluate.yaml", EvaluateConfig()), ("evaluate_quick.yaml", quick_config())]
)
def test_experiment_yaml_matches_the_defaults(name, expected):
    assert load_config(CONFIGS / name) == expected


def test_test_split_yaml_is_the_full_protocols_stage():
    from edgefollow.evaluation.config import full_protocol

    (stage,) = [s for s in full_protocol() if s.folder == "test_split"]
    assert load_config(CONFIGS / "test_split.yaml") == stage.config


@pytest.mark.parametrize(
    ("data", "match"),
    [
        ({"controlers": ["fdp"]}, "Did you mean 'controllers'"),
        ({"tasks": ["stright"]}, "Did you mean 'straight'"),
        ({"seeds": [0, 0]}, "duplicates"),
        ({"seeds": [-1, 0], "trace_seed": 0}, "seeds: expected non-negative integers"),
        ({"seeds": [0, 1.5], "trace_seed": 0}, "seeds: expected a list of integers, got list"),
        ({"seeds": "0-4"}, "seeds: expected a list of integers, got str '0-4'"),
        ({"trace_speed_m_s": "2e-2"}, r"trace_speed_m_s: expected a finite number.*write 2\.0e-2"),
        ({"search": {"maximum_m_s": "abc"}}, "search.maximum_m_s: expected a finite number, got str 'abc'"),
        ({"preview_study": {"enabled": "yes"}}, "preview_study.enabled: expected true or false"),
        ({"controllers": "fdp"}, "controllers: expected a list of strings, got str 'fdp'"),
        ({"env_options": [1]}, "env_options: expected a mapping"),
        ({"preview_study": {"seeds": [-3]}}, "preview_study.seeds: expected non-negative integers"),
        ({"trace_seed": 9}, "trace_seed"),
        ({"search": {"start_m_s": 0.0105}}, "multiple of resolution"),
        ({"search": {"maximum_m_s": 0.6}}, "tangential speed"),
        ({"env_options": {"frction": 0.1}}, "Did you mean 'friction'"),
        ({"env_options": {"tangential_speed": 0.1}}, "set by the evaluation"),
        ({"preview_study": {"enabled": True, "sedes": [0]}}, "Did you mean 'seeds'"),
    ],
)
def test_bad_configs_raise(data, match):
    with pytest.raises((ValueError, TypeError), match=match):
        EvaluateConfig.from_dict(data)


@pytest.mark.parametrize(("text", "seeds"), [("0-4", (0, 1, 2, 3, 4)), ("0,2,5", (0, 2, 5)), ("1-2,7", (1, 2, 7))])
def test_parse_seeds(text, seeds):
    assert commands.parse_seeds(text) == seeds


@pytest.mark.parametrize(
    ("text", "match"),
    [("3-1", "low <= high"), ("3-", "non-negative seeds"), ("-1", "non-negative seeds"), (",", "at least one")],
)
def test_parse_seeds_rejects(text, match):
    with pytest.raises(ValueError, match=match):
        commands.parse_seeds(text)


def test_cli_options_override_the_defaults():
    parser = argparse.ArgumentParser()
    commands.register(parser.add_subparsers())
    args = parser.parse_args(
        [
            "evaluate",
            "--controllers",
            "standard,fdp",
            "ppo",
            "--tasks",
            "curved",
            "--seeds",
            "3-7",
            "--no-preview-study",
        ]
    )
    config = commands.build_config(args)
    assert config.controllers == ("standard", "fdp", "ppo") and config.tasks == ("curved",)
    assert config.seeds == (3, 4, 5, 6, 7) and config.trace_seed == 3 and not config.preview_study.enabled


@pytest.mark.parametrize(
    "argv",
    [
        ["--tasks", "stright"],
        ["--seeds", "a-b"],
        ["--seeds", "0,0"],
        ["--controllers", "fepp"],  # checked before any job runs
        ["--controllers", "./no_such_agent.zip"],
        ["--controllers", "./tests"],  # a folder that is not an agent's
        ["--controllers", "math:no_such_factory"],
    ],
)
def test_cli_reports_bad_arguments(argv, capsys, tmp_path):
    assert main(["evaluate", "--out", str(tmp_path), *argv]) == commands.USAGE_ERROR
    assert "edgefollow evaluate:" in capsys.readouterr().err


def test_unknown_executor_and_missing_ray():
    with pytest.raises(ValueError, match="Did you mean 'local'"):
        make_executor("locl")
    if importlib.util.find_spec("ray") is None:
        with pytest.raises(ImportError, match="pip install"):
            make_executor("ray")


@pytest.mark.skipif(importlib.util.find_spec("ray") is None, reason="ray is not installed")
def test_ray_executor_gives_the_local_results(tmp_path):
    config = dataclasses.replace(TINY, preview_study=PreviewStudy(enabled=False))
    with make_executor("ray", progress=False) as executor:
        ray_results = run_evaluation(config, executor)
    with LocalExecutor(workers=1, progress=False) as executor:
        local_results = run_evaluation(config, executor)
    assert ray_results.jobs == local_results.jobs


def test_env_defaults_are_saved_and_hashed():
    from edgefollow.evaluation import config as config_module

    text = yaml.safe_load(config_module.config_yaml(EvaluateConfig(), {"workers": None}))
    assert set(text) == {"experiment", "env", "execution"}
    assert text["env"]["min_force"] == 1.0 and "force_ceiling_n" in text["env"]
    before = config_sha256(EvaluateConfig())
    changed = EvaluateConfig(env_options={"friction": 0.2})
    assert config_sha256(changed) != before


def test_with_controllers_keeps_the_path_runs_of_the_named_controllers():
    from edgefollow.evaluation.config import with_controllers

    config = EvaluateConfig()
    assert config.path_controllers == ("fep", "fdp")
    picked = with_controllers(config, ("standard", "fdp", "ppo_path"))  # ppo_path: trained on the path window
    assert (picked.controllers, picked.path_controllers) == (("standard", "fdp"), ("fdp", "ppo_path"))
    only = with_controllers(config, ("ppo_path",))
    assert (only.controllers, only.path_controllers) == ((), ("ppo_path",))
    only.validate()
    none = with_controllers(config, ("standard",))
    assert none.path_controllers == ()


def test_preview_model_and_path_controllers_are_checked():
    with pytest.raises(ValueError, match="preview_model: expected one of .*Did you mean 'path'"):
        EvaluateConfig(preview_model="pat").validate()
    with pytest.raises(ValueError, match="path_controllers: the main runs already use preview_model 'path'"):
        EvaluateConfig(preview_model="path").validate()
    with pytest.raises(ValueError, match="env_options: 'preview_model' is set by the evaluation"):
        EvaluateConfig(env_options={"preview_model": "path"}).validate()


def test_the_default_grid_runs_every_controller_with_geometry_and_two_also_with_path():
    from edgefollow.evaluation.sweep import studies

    main, preview = studies(EvaluateConfig(), seeded={})
    models = {(s.setting.controller, s.setting.preview_model) for s in main}
    assert {c for c, m in models if m == "geometry"} == set(EvaluateConfig().controllers)
    assert {c for c, m in models if m == "path"} == {"fep", "fdp"}
    assert {s.setting.preview_model for s in preview} == {"geometry"}
    # a zoo agent over training seeds runs once per seed, under "name@k"
    main, _ = studies(EvaluateConfig(), seeded={"ppo": ("ppo@0", "ppo@1")})
    assert {s.setting.controller for s in main if s.setting.controller.startswith("ppo@")} == {"ppo@0", "ppo@1"}
    assert "ppo" not in {s.setting.controller for s in main}


def test_saved_models_are_checked_with_the_window_they_will_see(monkeypatch):
    from edgefollow.evaluation import commands
    from edgefollow.evaluation.config import with_controllers

    seen = []
    monkeypatch.setattr(commands, "check_saved_model", lambda spec, n_p, options, model: seen.append((spec, model)))
    commands.check_saved_models(with_controllers(EvaluateConfig(), ("ppo", "ppo_path")))
    assert ("ppo", "geometry") in seen and ("ppo_path", "path") in seen and ("ppo_path", "geometry") not in seen
