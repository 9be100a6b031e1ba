"""Multi-seed training (local and Ray) and its reproducibility; the zoo over training seeds."""

from __future__ import annotations

import contextlib
import importlib.util
import json
import pathlib

import gymnasium as gym
import numpy as np
import pytest
from edgefollow.agents import artifacts, catalogue, export, seeds
from edgefollow.agents.config import TrainConfig
from edgefollow.agents.train import TrainResult, train

from edgefollow.cli import main
from tests.test_agents import TINY as AGENTS_TINY
from tests.test_agents import ZOO_AGENTS

REPO = pathlib.Path(__file__).resolve().parents[1]
#: A tiny, fast run (2,048 env steps, an [8] network) of each algorithm, on the batched model backend:
#: test_agents' tiny config with 8 envs, without checkpoints or evaluations (they are not what is compared).
TINY = {**AGENTS_TINY, "n_envs": 8, "eval_freq": 0, "checkpoint_freq": 0, "tensorboard": False}
TINY_RUNS = {
    "ppo": {"n_timesteps": 2048, "hyperparams": {"n_steps": 32, "batch_size": 64, "n_epochs": 2}},
    "sac": {"n_timesteps": 512, "hyperparams": {"learning_starts": 64, "batch_size": 32, "buffer_size": 1000}},
}
RAY_MISSING = importlib.util.find_spec("ray") is None


def tiny_config_file(folder: pathlib.Path, algo: str = "ppo") -> pathlib.Path:
    path = folder / f"tiny_{algo}.yaml"
    path.write_text(TrainConfig.from_dict({**TINY, "algo": algo, **TINY_RUNS[algo]}).to_yaml())
    return path


def assert_same_agent(first: pathlib.Path, second: pathlib.Path) -> None:
    """Every saved tensor (parameters, optimizer state) and the VecNormalize statistics are bit-identical."""
    a, b = artifacts.saved_arrays(first), artifacts.saved_arrays(second)
    assert sorted(a) == sorted(b)
    assert any(key.startswith("policy.pth/") for key in a) and "vecnormalize/obs_rms.mean" in a
    different = [key for key in a if a[key].shape != b[key].shape or not np.array_equal(a[key], b[key])]
    assert not different, f"{len(different)} of {len(a)} arrays differ, e.g. {different[:3]}"


# ------------------------------------------------------------------ reproducible training
@pytest.fixture(scope="module")
def ppo_runs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, pathlib.Path]:
    """Seed 0 of the tiny PPO trained twice in this process and once in a worker process of the local executor."""
    root = tmp_path_factory.mktemp("ppo_runs")
    config_path = tiny_config_file(root)
    config = TrainConfig.from_dict({**TINY, "algo": "ppo", **TINY_RUNS["ppo"]})
    train(config, root / "first"), train(config, root / "second")
    jobs = seeds.seed_jobs(config_path, [], (0, 1), root / "local")
    outcomes = seeds.train_seeds(jobs, "local", workers=2)
    assert [outcome.ok for outcome in outcomes] == [True, True], [outcome.error for outcome in outcomes]
    return {"config": config_path, "first": root / "first", "second": root / "second", "local": root / "local"}


def test_the_same_config_and_seed_train_the_same_agent(ppo_runs: dict[str, pathlib.Path]) -> None:
    assert_same_agent(ppo_runs["first"], ppo_runs["second"])


def test_a_worker_process_trains_the_same_agent_and_another_seed_differs(ppo_runs: dict[str, pathlib.Path]) -> None:
    local = ppo_runs["local"] / "tiny_ppo"
    assert_same_agent(ppo_runs["first"], local / "seed0")
    a, b = artifacts.saved_arrays(local / "seed0"), artifacts.saved_arrays(local / "seed1")
    assert not np.array_equal(
        a["policy.pth/mlp_extractor.policy_net.0.weight"], b["policy.pth/mlp_extractor.policy_net.0.weight"]
    )


def test_sac_is_reproducible(tmp_path: pathlib.Path) -> None:
    config = TrainConfig.from_dict({**TINY, "algo": "sac", **TINY_RUNS["sac"]})
    train(config, tmp_path / "first"), train(config, tmp_path / "second")
    assert_same_agent(tmp_path / "first", tmp_path / "second")
    assert "pytorch_variables.pth/log_ent_coef" in artifacts.saved_arrays(tmp_path / "first")  # entropy coefficient


@pytest.mark.skipif(RAY_MISSING, reason="ray is not installed (pip install -e '.[ray]')")
def test_the_ray_executor_trains_the_same_agent_as_the_local_one(ppo_runs: dict[str, pathlib.Path]) -> None:
    root = ppo_runs["local"].parent / "ray"
    (outcome,) = seeds.train_seeds(seeds.seed_jobs(ppo_runs["config"], [], (0,), root), "ray")
    assert outcome.ok, outcome.error
    assert_same_agent(ppo_runs["local"] / "tiny_ppo" / "seed0", root / "tiny_ppo" / "seed0")


def test_meta_json_records_what_reproduces_a_run(ppo_runs: dict[str, pathlib.Path]) -> None:
    meta = json.loads((ppo_runs["local"] / "tiny_ppo" / "seed1" / "meta.json").read_text())
    assert meta["seed"] == 1 and meta["torch_threads"] == 1 and len(meta["git_commit"]) in (40, len("unknown"))
    assert {"torch", "stable-baselines3", "numpy", "gymnasium"} <= set(meta["versions"])
    out = ppo_runs["local"] / "tiny_ppo" / "seed1"
    assert meta["command"] == f"edgefollow train --config {ppo_runs['config']} seed=1 --out {out}"
    assert (out / seeds.LOG_FILE).is_file()


# ------------------------------------------------------------------ the train CLI over seeds
@pytest.mark.parametrize(
    ("text", "expected"),
    [("0-4", (0, 1, 2, 3, 4)), ("3", (3,)), ("0,2,7", (0, 2, 7)), ("7,0-2", (0, 1, 2, 7)), (" 1 - 2 ", None)],
)
def test_parse_seeds(text: str, expected: tuple[int, ...] | None) -> None:
    if expected is None:
        with pytest.raises(ValueError, match="seeds: expected"):
            seeds.parse_seeds(text)
    else:
        assert seeds.parse_seeds(text) == expected


@pytest.mark.parametrize(
    ("text", "match"),
    [("4-0", r"low <= high, got '4-0'"), ("a", r"expected seeds like 0-4"), ("-1", "non-negative"),
     ("0-2,2", r"each seed once, got \[2\]"), ("", "expected seeds like"), ("0,,1", "expected seeds like")],
)  # fmt: skip
def test_bad_seed_specs_raise(text: str, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        seeds.parse_seeds(text)


@pytest.mark.parametrize(
    ("argv", "match"),
    [
        (["--seeds", "4-0"], r"--seeds: .*low <= high"),
        (["--seeds", "0-1", "--out", "x"], r"--out: expected a single-seed run, got --seeds; use --out-root"),
        (["--seeds", "0-1", "--resume", "x"], r"--resume: expected a single-seed run"),
        (["--executor", "ray"], r"--executor: expected with --seeds"),
        (["--workers", "2"], r"--workers: expected with --seeds"),
        (["--seeds", "0-1", "--ray-address", "auto"], r"--ray-address: expected with --executor ray"),
        (["--seeds", "0-1", "seed=3"], r"seed: set by --seeds; drop the seed=\.\.\. override"),
        (["--seeds", "0-1", "n_env=3"], r"unknown key 'n_env'\. Did you mean 'n_envs'"),
    ],
)
def test_bad_train_options_are_usage_errors(argv: list[str], match: str, capsys: pytest.CaptureFixture) -> None:
    with pytest.raises(SystemExit) if argv[1] == "4-0" else contextlib.nullcontext():
        code = main(["train", "--config", str(REPO / "configs/agents/ppo.yaml"), *argv])
        assert code == 2
    assert _search(match, capsys.readouterr().err)


def test_a_missing_ray_says_how_to_install_it(monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture) -> None:
    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "ray" else real(name, *a))
    assert (
        main(["train", "--config", str(REPO / "configs/agents/ppo.yaml"), "--seeds", "0-1", "--executor", "ray"]) == 2
    )
    assert 'pip install -e ".[ray]"' in capsys.readouterr().err


def test_a_failing_seed_is_reported_and_the_others_are_trained(
    tmp_path: pathlib.Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture
) -> None:
    import edgefollow.agents.train as train_module

    def fake_train(config: TrainConfig, out: pathlib.Path, resume: object = None, command: str = "") -> TrainResult:
        if config.seed == 1:
            raise RuntimeError("diverged")
        (pathlib.Path(out) / "model.zip").write_text(command)
        return TrainResult(pathlib.Path(out), 7, 0.5, False, {"seed": config.seed})

    monkeypatch.setattr(train_module, "train", fake_train)
    argv = ["train", "--config", str(tiny_config_file(tmp_path)), "--seeds", "0-2", "--workers", "1"]
    assert main([*argv, "--out-root", str(tmp_path / "runs")]) == 1
    out, err = capsys.readouterr()
    assert "seed 0: ok" in out and "seed 1: FAILED" in out and "seed 2: ok" in out and "2 of 3 seeds" in out
    assert "RuntimeError: diverged" in err and "seeds [1] failed" in err
    assert (
        (tmp_path / "runs/tiny_ppo/seed2/model.zip")
        .read_text()
        .endswith("seed=2 --out " + str(tmp_path / "runs/tiny_ppo/seed2"))
    )


def test_single_seed_train_records_its_command(tmp_path: pathlib.Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import edgefollow.agents.train as train_module

    calls = []
    monkeypatch.setattr(train_module, "train", lambda config, out, resume=None, command=None: calls.append(
        (config.seed, pathlib.Path(out), command)) or TrainResult(pathlib.Path(out), 1, 0.1, False, {}))  # fmt: skip
    config_path = tiny_config_file(tmp_path)
    assert main(["train", "--config", str(config_path), "seed=4", "--out", str(tmp_path / "o")]) == 0
    assert main(["train", "--config", str(config_path), "--out-root", str(tmp_path / "r")]) == 0
    assert calls[0] == (4, tmp_path / "o", f"edgefollow train --config {config_path} seed=4 --out {tmp_path / 'o'}")
    assert calls[1][1] == tmp_path / "r" / "tiny_ppo" / "seed0"


# ------------------------------------------------------------------ the zoo over seeds
def test_every_zoo_config_has_seed_0_and_names_resolve() -> None:
    assert set(catalogue.zoo_agents()) == ZOO_AGENTS
    for name in catalogue.zoo_agents():
        seed0 = catalogue.ZOO_DIR / name / "seed0"
        assert catalogue.zoo_seeds(name)[0] == 0
        by_folder = catalogue.agent_dir(catalogue.ZOO_DIR / name)
        assert catalogue.agent_dir(name) == catalogue.agent_dir(f"{name}@0") == by_folder == seed0
        for seed in catalogue.zoo_seeds(name):
            folder = catalogue.ZOO_DIR / name / f"seed{seed}"
            assert catalogue.agent_dir(f"{name}@{seed}") == catalogue.agent_dir(folder) == folder
            assert TrainConfig.from_dict(_yaml(folder / "config.yaml")).seed == seed  # the folder is the seed
            meta = json.loads((folder / "meta.json").read_text())
            assert meta["seed"] == seed and "reproduce" in meta and "torch_threads" in meta


def test_unknown_seeds_and_names_raise_naming_what_exists() -> None:
    seeds_present = catalogue.zoo_seeds("ppo")
    with pytest.raises(
        FileNotFoundError, match=rf"the zoo has seeds \({seeds_present[0]},.*not seed 99; use one of 'ppo@0'"
    ):
        catalogue.load_agent("ppo@99")
    with pytest.raises(ValueError, match=r"'<name>@<seed>'.*got 'ppo@x'"):
        catalogue.load_agent("ppo@x")
    with pytest.raises(ValueError, match=r"zoo_seeds: expected an agent of the zoo .*Did you mean 'ppo'"):
        catalogue.zoo_seeds("ppx")
    from edgefollow.baselines import make_controller

    env = gym.make("EdgeFollow/Curved-v0", backend="model")
    with pytest.raises(ValueError, match=r"agent 'ppo@99': the zoo has seeds"):
        make_controller("ppo@99", env)


def test_named_seeds_are_registered_controllers() -> None:
    from edgefollow.agents.policies import LearnedController
    from edgefollow.baselines import make_controller
    from edgefollow.baselines.registry import controller_names

    catalogue.register_learned_controllers()
    env = gym.make("EdgeFollow/Curved-v0", backend="model")
    for seed in catalogue.zoo_seeds("ppo"):
        assert f"ppo@{seed}" in controller_names()
        agent = make_controller(f"ppo@{seed}", env)
        assert isinstance(agent, LearnedController) and pathlib.Path(agent.model_dir).name == f"seed{seed}"
    assert pathlib.Path(make_controller("ppo", env).model_dir) == catalogue.ZOO_DIR / "ppo" / "seed0"


def test_export_to_zoo_files_a_run_under_its_seed(tmp_path: pathlib.Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(catalogue, "ZOO_DIR", tmp_path / "zoo")
    run = tmp_path / "run"
    run.mkdir()
    (run / "model.zip").write_text("model")
    (run / "config.yaml").write_text(TrainConfig(seed=3, torch_threads=1).to_yaml())
    (run / "meta.json").write_text(json.dumps({"seed": 3}))
    with pytest.raises(ValueError, match=r"export_to_zoo\(seed=2\): expected the run's training seed 3"):
        export.export_to_zoo(run, "ppo", seed=2, sweep=False)
    target = export.export_to_zoo(run, "ppo", seed=3, sweep=False, command="edgefollow train --config c.yaml seed=3")
    assert target == tmp_path / "zoo" / "ppo" / "seed3" and catalogue.zoo_seeds("ppo") == (3,)
    meta = json.loads((target / "meta.json").read_text())
    assert meta["command"] == "edgefollow train --config c.yaml seed=3" and meta["torch_threads"] == 1
    assert meta["reproduce"] == "edgefollow train --config agents/zoo/ppo/seed3/config.yaml --out DIR"
    with pytest.raises(FileNotFoundError, match=r"holds seeds \(3,\) but no seed 0"):
        catalogue.agent_dir(tmp_path / "zoo" / "ppo")
    with pytest.raises(ValueError, match="without '@'"):
        export.export_to_zoo(run, "ppo@3", sweep=False)


def test_package_data_ships_every_zoo_file() -> None:
    import fnmatch

    tomllib = pytest.importorskip("tomllib")  # Python 3.11+

    globs = tomllib.loads((REPO / "pyproject.toml").read_text())["tool"]["setuptools"]["package-data"][
        "edgefollow.agents"
    ]
    files = [
        path.relative_to(REPO / "agents").as_posix() for path in (REPO / "agents/zoo").rglob("*") if path.is_file()
    ]
    assert files and all(any(fnmatch.fnmatch(file, glob) for glob in globs) for file in files), files
    assert sum(path.stat().st_size for path in (REPO / "agents/zoo").rglob("*") if path.is_file()) < 20e6


def _yaml(path: pathlib.Path) -> dict:
    import yaml

    return yaml.safe_load(path.read_text())


def _search(pattern: str, text: str) -> bool:
    import re

    return re.search(pattern, text) is not None


def test_the_export_summary_speeds_are_a_subset_of_the_evaluation_sweep() -> None:
    from edgefollow.evaluation.config import SWEEP_SPEEDS_M_S

    assert set(export.SUMMARY_SPEEDS_M_S) < set(SWEEP_SPEEDS_M_S)
    assert not hasattr(catalogue, "SWEEP_SPEEDS_M_S")  # one sweep, the evaluation's, goes by that name


def test_export_to_zoo_refuses_a_classical_controller_name(tmp_path: pathlib.Path) -> None:
    with pytest.raises(ValueError, match=r"expected a name that is not a classical controller .*got 'fdp'"):
        export.export_to_zoo(tmp_path, "fdp", sweep=False)
