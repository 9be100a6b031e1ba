"""Hyperparameter tuning: the space file's validation, the objective, the study and its usage errors."""

from __future__ import annotations

import csv
import dataclasses
import importlib.util
import pathlib

import numpy as np
import pytest
import yaml
from edgefollow.agents.config import TrainConfig, load_config
from edgefollow.evaluation.studies import tune
from edgefollow.evaluation.studies.tune_space import DEFAULT_SPACE, ObjectiveGrid, load_space, parse_space

from edgefollow.cli import main
from tests.test_agents import CONFIG_DIR, TINY, TINY_HYPERPARAMS

#: A tiny PPO config: one rollout is 4 envs x 32 steps = 128 env steps.
TINY_PPO = {**TINY, "algo": "ppo", "n_timesteps": 256, "hyperparams": TINY_HYPERPARAMS["ppo"]}
#: A space of two parameters scored on one task, two speeds and one seed.
TINY_SPACE = {
    "params": {"learning_rate": {"low": 1.0e-4, "high": 1.0e-3, "log": True}, "net_arch_width": {"choices": [8, 16]}},
    "objective": {"tasks": ["straight"], "seeds": [0], "speeds_m_s": [0.05, 0.2]},
}


#: The study's tests need Optuna (the optional extra ``.[optuna]``; CI installs it).
needs_optuna = pytest.mark.skipif(importlib.util.find_spec("optuna") is None, reason="needs the optuna extra")


def _config() -> TrainConfig:
    return TrainConfig.from_dict(TINY_PPO)


def _space(**changes: object) -> dict:
    return {**TINY_SPACE, **changes}


# ------------------------------------------------------------------ the space file
@pytest.mark.parametrize("path", sorted(CONFIG_DIR.glob("ppo*.yaml")), ids=lambda p: p.stem)
def test_the_shipped_space_loads_for_every_ppo_config(path: pathlib.Path) -> None:
    space = load_space(DEFAULT_SPACE, load_config(path))
    names = {p.name for p in space.params}
    assert names >= {"learning_rate", "ent_coef", "n_epochs", "gamma", "gae_lambda", "clip_range",
                     "action_rate_penalty", "log_std_init", "net_arch_width"}  # fmt: skip
    assert space.objective.tasks == ("straight", "step", "curved", "random") and space.objective.seeds == (0, 1, 2)
    assert space.objective.conditions  # the perturbed envs


def test_a_draw_becomes_the_config_keys_it_names() -> None:
    space = load_space(DEFAULT_SPACE, load_config(CONFIG_DIR / "ppo.yaml"))
    values = {"learning_rate": 1.0e-4, "log_std_init": -2.5, "action_rate_penalty": 0.3, "net_arch_width": 128}
    assert space.config_overrides(values) == {
        "hyperparams": {"learning_rate": 1.0e-4},
        "policy_kwargs": {"log_std_init": -2.5, "net_arch": [128, 128]},  # the config's depth, the drawn width
        "action_rate_penalty": 0.3,
    }
    trained = tune.trial_config(load_config(CONFIG_DIR / "ppo.yaml"), space.config_overrides(values), 8192)
    assert trained.hyperparams["learning_rate"] == 1.0e-4 and trained.hyperparams["n_steps"] == 64  # others kept
    assert trained.policy_kwargs == {"net_arch": [128, 128], "activation_fn": "tanh", "log_std_init": -2.5}
    assert (trained.n_timesteps, trained.torch_threads, trained.vec_env, trained.eval_freq) == (8192, 1, "batched", 0)


def test_the_objective_grid_defaults_to_the_benchmark_grid() -> None:
    space = parse_space({"params": TINY_SPACE["params"]}, _config())
    assert space.objective == ObjectiveGrid()
    assert space.objective.speeds_m_s == (0.002, 0.005, 0.020, 0.050, 0.100, 0.200)


@pytest.mark.parametrize(
    ("name", "spec", "match"),
    [
        ("learning_rat", {"low": 1.0e-4, "high": 1.0e-3}, r"learning_rat: not a key .*Did you mean 'learning_rate'\?"),
        ("gamma", {"low": 0.99, "high": 0.9}, r"gamma: expected low < high, got low=0\.99, high=0\.9"),
        ("ent_coef", {"low": 0.0, "high": 0.01, "log": True}, r"ent_coef: a log range needs low > 0"),
        ("learning_rate", {"low": "1e-5", "high": 1.0e-3}, r"learning_rate\.low: expected a number, got '1e-5'"),
        ("gamma", {"lo": 0.9, "high": 0.99}, r"gamma: unknown key 'lo' .*Did you mean 'low'\?"),
        ("clip_range", {"choices": []}, r"clip_range: expected only a non-empty list 'choices'"),
        ("net_arch_width", {"choices": [64, 0]}, r"net_arch_width\.choices: expected layer widths"),
        ("action_rate_penalty", {"low": -1.0, "high": 1.0}, r"action_rate_penalty: the value -1\.0 does not make a"),
    ],
)
def test_a_bad_parameter_is_refused_naming_it(name: str, spec: dict, match: str) -> None:
    with pytest.raises(ValueError, match=rf"^params\.{match}"):
        parse_space({"params": {name: spec}}, _config())


@pytest.mark.parametrize(
    ("changes", "match"),
    [
        ({"params": {}}, r"params: expected a mapping of parameter name -> range"),
        ({"objectiv": {}}, r"unknown key 'objectiv'.*Did you mean 'objective'\?"),
        ({"objective": {"tasks": ["curvd"]}}, r"objective\.tasks: .*Did you mean 'curved'\?"),
        ({"objective": {"seeds": [-1]}}, r"objective\.seeds: expected integers >= 0"),
        ({"objective": {"speeds_m_s": [0.0]}}, r"objective\.speeds_m_s: expected speeds > 0"),
        ({"objective_conditions": [{"friction": -1.0}]}, r"objective_conditions\[0\]: .*friction"),
        ({"objective_conditions": [{"frction": 0.2}]}, r"objective_conditions\[0\]: .*frction"),
        ({"objective_conditions": {"friction": 0.2}}, r"objective_conditions: expected a list"),
    ],
)
def test_a_bad_space_is_refused_naming_the_key(changes: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        parse_space(_space(**changes), _config())


def test_a_space_file_that_is_not_yaml_or_missing_is_refused_naming_the_file(tmp_path: pathlib.Path) -> None:
    with pytest.raises(ValueError, match=r"--space: .*nosuch\.yaml', which does not exist"):
        load_space(tmp_path / "nosuch.yaml", _config())
    (tmp_path / "bad.yaml").write_text("params: [1, 2\n")
    with pytest.raises(ValueError, match=r"--space .*bad\.yaml: expected a YAML file"):
        load_space(tmp_path / "bad.yaml", _config())


# ------------------------------------------------------------------ the objective
class FullSpeedInto:
    """A fixed policy: the largest normal velocity command, every period (unbatched: no batch identity)."""

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        return np.ones((*np.shape(observation)[:-1], 1), dtype=np.float32), state


def _standard(_run_dir: pathlib.Path, env: object) -> object:
    from edgefollow.baselines import make_controller

    return make_controller("standard", env)


@pytest.mark.parametrize(("agent", "expected"), [(_standard, 1.0), (lambda _run_dir, _env: FullSpeedInto(), 0.0)])
def test_the_objective_counts_the_completed_episodes(monkeypatch: pytest.MonkeyPatch, agent, expected: float) -> None:
    """The standard controller completes Straight at 20-50 mm/s, nominal and delayed; full speed into it never does."""
    monkeypatch.setattr(tune, "_agent", agent)
    config = TrainConfig.from_dict({**TINY_PPO, "policy_kwargs": {}})
    grid = {"tasks": ["straight"], "seeds": [0, 1], "speeds_m_s": [0.02, 0.05]}
    space = parse_space(_space(objective=grid, objective_conditions=[{"measurement_delay": 1}]), config)
    value, fractions, episodes = tune.objective_value(pathlib.Path("unused"), config, space)
    assert (value, fractions, episodes) == (expected, (expected, expected), 8)


@pytest.fixture(scope="module")
def tiny_agent(tmp_path_factory: pytest.TempPathFactory) -> pathlib.Path:
    from edgefollow.agents.train import train

    out = tmp_path_factory.mktemp("agent")
    train(tune.trial_config(_config(), {}, 256), out)
    return out


def test_a_trained_agents_objective_is_a_fraction_and_the_batched_rows_match_single_envs(
    tiny_agent: pathlib.Path,
) -> None:
    config = tune.trial_config(_config(), {}, 256)
    grid = {"tasks": ["straight", "step"], "seeds": [0, 1], "speeds_m_s": [0.005, 0.05]}
    space = parse_space(_space(objective=grid, objective_conditions=[{"friction": 0.2}]), config)
    value, fractions, episodes = tune.objective_value(tiny_agent, config, space)
    assert 0.0 <= value <= 1.0 and episodes == 16 and value == pytest.approx(np.mean(fractions))
    single = dataclasses.replace(space, objective=dataclasses.replace(space.objective, conditions=()))
    rows = [  # the nominal rows on single envs give the nominal fraction
        (task, speed, seed) for task in grid["tasks"] for speed in grid["speeds_m_s"] for seed in grid["seeds"]
    ]
    from edgefollow.evaluation.batch import EpisodeRow

    base = tune.evaluation_env_kwargs(config)
    episodes_single = tune._run_single(
        tiny_agent, [EpisodeRow(t, tuple({**base, "tangential_speed": v}.items()), s) for t, v, s in rows]
    )
    assert tune.objective_value(tiny_agent, config, single)[0] == np.mean(episodes_single) == fractions[0]


def test_the_objective_loads_the_agent_once_for_all_its_envs(
    tiny_agent: pathlib.Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import stable_baselines3

    loads = []
    load = stable_baselines3.PPO.load
    monkeypatch.setattr(stable_baselines3.PPO, "load", lambda *a, **k: loads.append(a) or load(*a, **k))
    config = tune.trial_config(_config(), {}, 256)
    grid = {"tasks": ["straight", "step"], "seeds": [0], "speeds_m_s": [0.05, 0.2]}
    space = parse_space(_space(objective=grid, objective_conditions=[{"measurement_delay": 1}]), config)
    assert tune.objective_value(tiny_agent, config, space)[2] == 8 and len(loads) == 1


# ------------------------------------------------------------------ the study
def _write_inputs(tmp_path: pathlib.Path, **config_changes: object) -> tuple[pathlib.Path, pathlib.Path]:
    config = tmp_path / f"tiny{len(config_changes)}.yaml"
    config.write_text(yaml.safe_dump({**TINY_PPO, **config_changes}))
    space = tmp_path / "space.yaml"
    space.write_text(yaml.safe_dump(TINY_SPACE))
    return config, space


def _tune(config: pathlib.Path, space: pathlib.Path, out: pathlib.Path, trials: int, timesteps: int = 128) -> int:
    argv = ["tune", "--config", str(config), "--space", str(space), "--trials", str(trials),
            "--timesteps", str(timesteps), "--out", str(out), "--seed", "3"]  # fmt: skip
    return main(argv)


def _rows(out: pathlib.Path) -> list[dict[str, str]]:
    with (out / tune.TRIALS_FILE).open() as handle:
        return list(csv.DictReader(handle))


@needs_optuna
def test_a_study_writes_its_table_and_best_and_the_same_command_continues_it(
    tmp_path: pathlib.Path, capsys: pytest.CaptureFixture[str]
) -> None:
    config, space = _write_inputs(tmp_path)
    out = tmp_path / "study"
    assert _tune(config, space, out, trials=2) == 0
    first = _rows(out)
    assert [(r["number"], r["state"]) for r in first] == [("0", "COMPLETE"), ("1", "COMPLETE")]
    assert {"learning_rate", "net_arch_width", "train_s", "objective_s", "wall_time_s"} <= set(first[0])
    assert all(0.0 <= float(r["value"]) <= 1.0 and float(r["train_s"]) > 0 for r in first)
    best = yaml.safe_load((out / tune.BEST_FILE).read_text())
    assert set(best) == {"hyperparams", "policy_kwargs"} and best["policy_kwargs"]["net_arch"] in ([8], [16])
    assert (out / tune.BEST_FILE).read_text() in capsys.readouterr().out  # printed as written
    assert _tune(config, space, out, trials=2) == 0 and _rows(out) == first  # nothing left to do
    assert _tune(config, space, out, trials=3) == 0
    again = _rows(out)
    assert again[:2] == first and again[2]["number"] == "2" and again[2]["state"] == "COMPLETE"
    assert (out / tune.STUDY_FILE).is_file() and (out / tune.TRIALS_DIR / "2" / "model.zip").is_file()


@needs_optuna
def test_an_interrupted_trial_exits_130_and_the_same_command_runs_it_again(
    tmp_path: pathlib.Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    import optuna

    config, space = _write_inputs(tmp_path)
    out = tmp_path / "study"
    assert _tune(config, space, out, trials=1) == 0
    storage = f"sqlite:///{out / tune.STUDY_FILE}"
    optuna.load_study(study_name="edgefollow-tune", storage=storage).ask()  # a trial left RUNNING by a killed run
    run_trial = tune.run_trial

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(tune, "run_trial", interrupted)
    assert _tune(config, space, out, trials=2) == 130
    assert "the same command continues the study" in capsys.readouterr().err
    monkeypatch.setattr(tune, "run_trial", run_trial)
    assert _tune(config, space, out, trials=2) == 0
    states = [(r["number"], r["state"]) for r in _rows(out)]
    assert states == [("0", "COMPLETE"), ("1", "FAIL"), ("2", "FAIL"), ("3", "COMPLETE")]


@needs_optuna
def test_a_study_of_another_config_in_the_out_folder_is_a_usage_error(
    tmp_path: pathlib.Path, capsys: pytest.CaptureFixture[str]
) -> None:
    config, space = _write_inputs(tmp_path)
    other, _ = _write_inputs(tmp_path, seed=1)
    out = tmp_path / "study"
    assert _tune(config, space, out, trials=1) == 0
    capsys.readouterr()
    assert _tune(other, space, out, trials=2) == 2
    assert "holds a study with another config" in capsys.readouterr().err
    assert _tune(config, space, out, trials=2, timesteps=256) == 2
    assert "holds a study with another timesteps (--timesteps" in capsys.readouterr().err
    assert len(_rows(out)) == 1  # untouched


@pytest.mark.parametrize(
    ("argv", "match"),
    [
        (["--config", "{dir}/nosuch.yaml"], r"--config: config: no such file"),
        (["--timesteps", "100"], r"--timesteps: expected at least n_envs x n_steps = 128 .*got 100"),
        (["--trials", "0"], r"--trials: .*expected an integer trial count >= 1, got 0"),
        (["--space", "{dir}/nosuch.yaml"], r"--space: expected a YAML space file"),
    ],
)
def test_bad_input_is_a_usage_error_without_a_traceback(
    tmp_path: pathlib.Path, capsys: pytest.CaptureFixture[str], argv: list[str], match: str
) -> None:
    config, space = _write_inputs(tmp_path)
    options = {"--config": str(config), "--space": str(space), "--trials": "1", "--timesteps": "128",
               "--out": str(tmp_path / "study")}  # fmt: skip
    options.update(zip(argv[::2], (a.format(dir=tmp_path) for a in argv[1::2]), strict=True))
    try:
        code = main(["tune", *(item for pair in options.items() for item in pair)])
    except SystemExit as exc:  # argparse's own usage errors
        code = int(exc.code or 0)
    err = capsys.readouterr().err
    assert code == 2 and "Traceback" not in err
    assert __import__("re").search(match, err), err
    assert not (tmp_path / "study" / tune.TRIALS_FILE).exists()


def test_without_optuna_the_command_says_how_to_install_it(
    tmp_path: pathlib.Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    find_spec = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "optuna" else find_spec(name, *a))
    config, space = _write_inputs(tmp_path)
    assert _tune(config, space, tmp_path / "study", trials=1) == 2
    assert 'pip install -e ".[optuna]"' in capsys.readouterr().err
