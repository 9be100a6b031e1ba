"""Learned agents: configs, overrides, training smoke runs, resume, saved-agent policies, the zoo."""

from __future__ import annotations

import json
import pathlib

import gymnasium as gym
import numpy as np
import pytest
import torch
import yaml
from edgefollow.agents import artifacts, envs
from edgefollow.agents import train as train_module
from edgefollow.agents.catalogue import load_agent, register_learned_controllers, zoo_agents, zoo_seeds
from edgefollow.agents.config import TrainConfig, apply_overrides, load_config, parse_override
from edgefollow.agents.policies import LearnedController, load_normalizer
from edgefollow.agents.rollouts import evaluate
from edgefollow.agents.train import build_model, resume_model, train
from edgefollow.agents.wrappers import ActionRatePenalty
from stable_baselines3.common.callbacks import BaseCallback

CONFIG_DIR = pathlib.Path(__file__).resolve().parents[1] / "configs" / "agents"
ZOO_SPEED_M_S = 0.015
#: The zoo's agents (configs/agents/ and agents/zoo/): the tests that list them read this one set.
ZOO_AGENTS = {
    "ppo", "ppo_robust", "ppo_adaptive", "ppo_np10", "ppo_nopreview", "ppo_residual", "sac", "ppo_stiffness", "ppo_path"
}  # fmt: skip

TINY = {
    "env_id": "EdgeFollow/Random-v0",
    "env_kwargs": {"backend": "model", "tangential_speed_range": [0.015, 0.05], "random_pool_size": 8},
    "n_envs": 4,
    "policy_kwargs": {"net_arch": [8]},
    "eval_freq": 128,
    "n_eval_episodes": 1,
    "checkpoint_freq": 128,
    "progress_bar": False,
    "eval_env_kwargs": {"tangential_speed": 0.05},
}
TINY_HYPERPARAMS = {
    "ppo": {"n_steps": 32, "batch_size": 64, "n_epochs": 1},
    "sac": {"learning_starts": 32, "batch_size": 32, "buffer_size": 1000},
}


def tiny(algo: str = "ppo", **changes) -> TrainConfig:
    data = {**TINY, "algo": algo, "n_timesteps": 256, "hyperparams": TINY_HYPERPARAMS[algo], **changes}
    return TrainConfig.from_dict(data)


# ------------------------------------------------------------------ configs
@pytest.mark.parametrize("path", sorted(CONFIG_DIR.glob("*.yaml")), ids=lambda p: p.stem)
def test_committed_configs_load(path: pathlib.Path) -> None:
    config = load_config(path)
    assert config.algo in ("ppo", "sac")
    assert TrainConfig.from_dict(yaml.safe_load(config.to_yaml())) == config  # the saved YAML round-trips


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("n_env: 4", r"unknown key 'n_env'\. Did you mean 'n_envs'\?"),
        ("algo: ppo\nhyperparams: {n_step: 8}", r"hyperparams\.n_step: .*Did you mean 'n_steps'\?"),
        ("n_envs: four", r"n_envs: expected int, got str 'four'"),
        ("normalize: 1", r"normalize: expected bool, got int 1"),
        ("hyperparams: {learning_rate: 3e-4}", r"hyperparams\.learning_rate: .*'3e-4'.*write 3\.0e-4"),
        ("clip_obs: 1e1", r"clip_obs: expected a number, got str '1e1'.*write 1\.0e\+1"),
        ("n_timesteps: 2.0e6", r"n_timesteps: expected int, got str '2\.0e6'.*write 2\.0e\+6"),
        ("algo: ppx", r"algo: .*Did you mean 'ppo'\?"),
        ("[1, 2]", r"expected a mapping of TrainConfig fields .*, got a list"),
        ("", r"expected a mapping of TrainConfig fields .*, got an empty file"),
        ("# only a comment\n", r"got an empty file"),
        ("algo: [ppo", r"expected a YAML file, got one that does not parse"),
        ("env_kwargs: {backend: pybullet}\nn_envs: 8", r"vec_env: expected 'subproc' or 'dummy' .*~3\.1 GB"),
        ("env_kwargs: {frictoin: 0.1}", r"env_kwargs: .*Did you mean 'friction'\?"),
        ("eval_env_kwargs: {tangential_speed: -1}", r"eval_env_kwargs: tangential_speed: expected"),
        ("seed: -1", r"seed: expected an integer in \[0, \d+\], got -1"),
        ("seed: 4294967295", r"seed: expected an integer in \[0, \d+\], got 4294967295"),
    ],
)
def test_invalid_configs_raise(tmp_path: pathlib.Path, text: str, match: str) -> None:
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    with pytest.raises(ValueError, match=match):
        load_config(path)


def test_training_defaults_to_the_batched_model_backend() -> None:
    from edgefollow.agents import envs

    config = TrainConfig(n_envs=2)
    assert config.env_kwargs["backend"] == "model" and envs.use_batched(config, config.env_kwargs)
    assert TrainConfig(env_kwargs={"backend": "pybullet"}, n_envs=1).env_kwargs == {"backend": "pybullet"}
    assert TrainConfig.from_dict(yaml.safe_load(config.to_yaml())) == config  # saved with its backend


@pytest.mark.parametrize(("n_envs", "warned"), [(2, False), (3, True)])
def test_more_subprocesses_than_cpus_warn_with_the_memory_estimate(
    n_envs: int, warned: bool, monkeypatch: pytest.MonkeyPatch, caplog: pytest.LogCaptureFixture
) -> None:
    from edgefollow.agents import envs

    monkeypatch.setattr(envs.os, "cpu_count", lambda: 2)
    with caplog.at_level("WARNING", logger=envs.LOG.name):
        envs.warn_of_subprocesses(n_envs)
    assert ("3 env processes on 2 CPUs (~390 MB each, ~1.2 GB in all)" in caplog.text) == warned


def test_an_empty_config_is_a_usage_error_of_every_command(tmp_path: pathlib.Path, capsys) -> None:
    from edgefollow.cli import main

    empty = tmp_path / "blank.yaml"
    empty.write_text("")
    assert main(["train", "--config", str(empty), "--out", str(tmp_path / "run")]) == 2
    assert "got an empty file" in capsys.readouterr().err and not (tmp_path / "run").exists()
    assert main(["evaluate", "--config", str(empty), "--out", str(tmp_path / "results")]) == 2
    assert "got an empty file" in capsys.readouterr().err


def test_config_values_are_typed(tmp_path: pathlib.Path) -> None:
    path = tmp_path / "ok.yaml"
    path.write_text("n_timesteps: 2.0e+6\nhyperparams: {learning_rate: 3.0e-4, n_steps: 64.0}\n")
    config = load_config(path)
    assert config.n_timesteps == 2_000_000 and isinstance(config.n_timesteps, int)
    assert config.hyperparams == {"learning_rate": 3.0e-4, "n_steps": 64}


@pytest.mark.parametrize(
    ("item", "expected"),
    [
        ("n_envs=128", ("n_envs", 128)),
        ("hyperparams.learning_rate=1.0e-4", ("hyperparams.learning_rate", 1.0e-4)),
        ("policy_kwargs.net_arch=[8, 8]", ("policy_kwargs.net_arch", [8, 8])),
        ("residual=true", ("residual", True)),
        ("env_id=EdgeFollow/Step-v0", ("env_id", "EdgeFollow/Step-v0")),
        ("eval_env_kwargs={tangential_speed: 0.03}", ("eval_env_kwargs", {"tangential_speed": 0.03})),
        ("hyperparams.learning_rate=__import__('os')", ("hyperparams.learning_rate", "__import__('os')")),
    ],
)
def test_parse_override(item: str, expected: tuple) -> None:
    assert parse_override(item) == expected


@pytest.mark.parametrize("item", ["n_envs", "=3", "a..b=1", "x=[1,"])
def test_bad_override_raises(item: str) -> None:
    with pytest.raises(ValueError, match="override"):
        parse_override(item)


def test_overrides_apply_nested_and_are_validated(tmp_path: pathlib.Path) -> None:
    data = {"hyperparams": {"n_steps": 64}}
    assert apply_overrides(data, ["hyperparams.gamma=0.9", "seed=3"]) == {
        "hyperparams": {"n_steps": 64, "gamma": 0.9},
        "seed": 3,
    }
    assert data == {"hyperparams": {"n_steps": 64}}  # not mutated
    path = tmp_path / "c.yaml"
    path.write_text("algo: ppo\n")
    assert load_config(path, ["env_kwargs.preview_steps=10"]).env_kwargs == {"backend": "model", "preview_steps": 10}
    with pytest.raises(ValueError, match="learning_rate.*3e-4"):
        load_config(path, ["hyperparams.learning_rate=3e-4"])


# ----------------------------------------------------------------- training
@pytest.mark.parametrize("algo", ["ppo", "sac"])
def test_training_smoke_run(tmp_path: pathlib.Path, algo: str) -> None:
    result = train(tiny(algo), tmp_path)
    assert not result.interrupted and result.timesteps == 256
    for name in ("model.zip", "vecnormalize.pkl", "config.yaml", "meta.json", "summary.json"):
        assert (tmp_path / name).is_file(), name
    assert TrainConfig.from_dict(yaml.safe_load((tmp_path / "config.yaml").read_text())) == tiny(algo)
    meta = json.loads((tmp_path / "meta.json").read_text())
    assert meta["algorithm"] == algo.upper() and meta["timesteps"] == 256 and meta["git_commit"]
    assert meta["versions"]["stable-baselines3"]
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["timesteps"] == 256 and 0.0 <= summary["final_evaluation"]["success_rate"] <= 1.0
    assert (tmp_path / "checkpoints" / "rl_model_256_steps.zip").is_file()
    assert (tmp_path / "checkpoints" / "rl_model_replay_buffer_256_steps.pkl").is_file() == (algo == "sac")
    assert (tmp_path / "eval" / "evaluations.npz").is_file()


def _state(model) -> dict[str, torch.Tensor]:
    return {k: v.detach().clone() for k, v in model.policy.state_dict().items()}


def _optimizer_tensors(model) -> list[torch.Tensor]:
    policy = model.policy
    optimizers = [getattr(policy, "optimizer", None), getattr(getattr(policy, "actor", None), "optimizer", None)]
    optimizers += [
        getattr(getattr(policy, "critic", None), "optimizer", None),
        getattr(model, "ent_coef_optimizer", None),
    ]
    states = [opt.state_dict()["state"] for opt in optimizers if opt is not None]
    return [value for state in states for slot in state.values() for value in slot.values() if torch.is_tensor(value)]


@pytest.mark.parametrize("algo", ["ppo", "sac"])
def test_resume_restores_timesteps_policy_optimizer_and_statistics(tmp_path: pathlib.Path, algo: str) -> None:
    config = tiny(algo)
    model = build_model(config, envs.train_env(config), tmp_path)
    model.learn(256)
    files = artifacts.save_checkpoint(model, tmp_path / "ckpt", artifacts.CHECKPOINT_PREFIX)
    assert files.model.name == "rl_model_256_steps.zip"  # CheckpointCallback's names
    resumed = resume_model(config, files.model, tmp_path)
    assert resumed.num_timesteps == model.num_timesteps == 256
    before, after = _state(model), _state(resumed)
    assert before.keys() == after.keys() and all(torch.equal(before[k], after[k]) for k in before)
    optimizer_before, optimizer_after = _optimizer_tensors(model), _optimizer_tensors(resumed)
    assert optimizer_before and all(torch.equal(a, b) for a, b in zip(optimizer_before, optimizer_after, strict=True))
    stats, restored = model.get_vec_normalize_env().obs_rms, resumed.get_vec_normalize_env().obs_rms
    np.testing.assert_array_equal(stats.mean, restored.mean)
    np.testing.assert_array_equal(stats.var, restored.var)
    assert restored.count == stats.count and resumed.get_vec_normalize_env().training
    if algo == "sac":
        assert resumed.replay_buffer.size() == model.replay_buffer.size()


def test_resume_continues_to_the_budget(tmp_path: pathlib.Path) -> None:
    train(tiny("ppo"), tmp_path / "first")
    result = train(
        tiny("ppo", n_timesteps=384),
        tmp_path / "second",
        resume=tmp_path / "first" / "checkpoints" / "rl_model_256_steps.zip",
    )
    assert result.timesteps == 384
    assert json.loads((tmp_path / "second" / "meta.json").read_text())["resumed_from"].endswith(
        "rl_model_256_steps.zip"
    )


class _Interrupt(BaseCallback):
    def _on_step(self) -> bool:
        if self.num_timesteps >= 128:
            raise KeyboardInterrupt
        return True


def test_ctrl_c_saves_a_checkpoint(tmp_path: pathlib.Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(train_module, "callbacks", lambda config, out: _Interrupt())
    result = train(tiny("ppo"), tmp_path)
    assert result.interrupted and result.timesteps == 128
    files = artifacts.checkpoint_files(tmp_path / "checkpoints" / "interrupted_128_steps.zip")
    assert files.model.is_file() and files.vecnormalize.is_file()
    assert not (tmp_path / "model.zip").exists()


# ----------------------------------------------------------------- policies
@pytest.fixture(scope="module")
def residual_dir(tmp_path_factory: pytest.TempPathFactory) -> pathlib.Path:
    out = tmp_path_factory.mktemp("residual")
    train(tiny("ppo", residual=True, residual_scale=0.5, eval_freq=0, checkpoint_freq=0), out)
    return out


def test_learned_controller_normalizes_and_batches(residual_dir: pathlib.Path) -> None:
    controller = LearnedController(residual_dir)
    rng = np.random.default_rng(0)
    batch = rng.normal(scale=2.0, size=(3, controller.size)).astype(np.float32)
    batch[:, -1] = 0.03
    actions, state = controller.predict(batch, episode_start=np.ones(3, dtype=bool))
    assert actions.shape == (3, 1) and actions.dtype == np.float32 and state is None
    normalizer = load_normalizer(residual_dir / "vecnormalize.pkl")
    learned, _ = controller.model.predict(normalizer.normalize_obs(batch), deterministic=True)
    base = 2.058e-3 * -batch[:, 0] / 0.1  # Yong eq. (17) from rest: v_n(0) = g f_e(0), f_e = -e
    np.testing.assert_allclose(actions[:, 0], np.clip(base + 0.5 * learned[:, 0], -1, 1), rtol=1e-5, atol=1e-6)
    controller.reset()
    single = [controller.predict(obs, episode_start=np.array([True]))[0] for obs in batch]
    assert single[0].shape == (1,)
    np.testing.assert_allclose(np.stack(single), actions, rtol=1e-5, atol=1e-6)
    with pytest.raises(ValueError, match="preview_steps=5, history=4"):
        controller.predict(np.zeros(4))


def test_residual_wrapper_matches_the_inference_policy(residual_dir: pathlib.Path) -> None:
    """Rolling out the saved agent in the training wrapper gives the same applied commands."""
    config = TrainConfig.from_dict(yaml.safe_load((residual_dir / "config.yaml").read_text()))
    kwargs = {"backend": "model", "tangential_speed": 0.02, "preview_steps": 5, "force_noise_std": 0.0}
    raw = envs.raw_vec_env(config, "EdgeFollow/Curved-v0", kwargs, 2, seed=0)
    wrapped = envs.wrap(config.__class__(**{**config.to_dict(), "normalize": False}), raw, kwargs, training=False)
    controller = LearnedController(residual_dir)
    obs, starts = wrapped.reset(), np.ones(2, dtype=bool)
    for _ in range(20):
        learned, _ = controller.model.predict(controller.normalizer.normalize_obs(obs), deterministic=True)
        applied, _ = controller.predict(obs, episode_start=starts)
        obs, _, dones, _ = wrapped.step(learned)
        np.testing.assert_allclose(obs[:, 1 + 5 + 4], applied[:, 0] * 0.1, rtol=1e-5, atol=1e-8)  # v_n(k-1)
        starts = dones


def test_training_with_action_rate_penalty_evaluates(tmp_path: pathlib.Path) -> None:
    result = train(tiny("ppo", action_rate_penalty=0.5), tmp_path)
    assert result.timesteps == 256 and (tmp_path / "eval" / "evaluations.npz").is_file()


def test_action_rate_penalty_is_exact() -> None:
    config = tiny("ppo")
    kwargs = {"backend": "model", "tangential_speed": 0.02}
    raw = envs.raw_vec_env(config, "EdgeFollow/Straight-v0", kwargs, 2, seed=0)
    shaped = ActionRatePenalty(envs.raw_vec_env(config, "EdgeFollow/Straight-v0", kwargs, 2, seed=0), weight=0.5)
    raw.reset(), shaped.reset()
    previous = np.zeros((2, 1))
    for actions in ([[0.1], [-0.2]], [[0.3], [0.3]], [[2.0], [0.0]]):
        actions = np.asarray(actions, dtype=np.float32)
        _, reward, _, _ = raw.step(actions)
        _, penalized, _, _ = shaped.step(actions)
        applied = np.clip(actions, -1, 1)
        np.testing.assert_allclose(penalized, reward - 0.5 * ((applied - previous) ** 2)[:, 0], rtol=1e-6)
        previous = applied


# --------------------------------------------------------------------- zoo
@pytest.mark.parametrize("name", zoo_agents())
def test_zoo_agent_completes_straight(name: str) -> None:
    kwargs = {"tangential_speed": ZOO_SPEED_M_S, "backend": "model"}
    probe = load_agent(name)
    kwargs.update(preview_steps=probe.preview_steps, history=probe.history, preview_model=probe.preview_model)
    env = gym.make("EdgeFollow/Straight-v0", **kwargs)
    agent = load_agent(name, env)
    result = evaluate(agent, "EdgeFollow/Straight-v0", kwargs, episodes=1)
    assert result.success_rate == 1.0, result.termination_reasons
    summary = json.loads((pathlib.Path(agent.model_dir) / "summary.json").read_text())
    assert summary["timesteps"] == agent.model.num_timesteps


@pytest.mark.parametrize("name", zoo_agents())
def test_zoo_agent_rejects_a_different_window(name: str) -> None:
    probe = load_agent(name)
    env = gym.make("EdgeFollow/Straight-v0", backend="model", preview_steps=probe.preview_steps + 1)
    with pytest.raises(ValueError, match=f"trained with preview_steps={probe.preview_steps}"):
        load_agent(name, env)


@pytest.mark.parametrize("name", [n for n in zoo_agents() if load_agent(n).preview_steps > 0])
def test_zoo_agent_rejects_the_other_preview_window(name: str) -> None:
    probe = load_agent(name)
    other = "path" if probe.preview_model == "geometry" else "geometry"
    layout = {"preview_steps": probe.preview_steps, "history": probe.history}
    env = gym.make("EdgeFollow/Straight-v0", backend="model", **layout, preview_model=other)
    with pytest.raises(ValueError, match=f"trained with preview_model='{probe.preview_model}'"):
        load_agent(name, env)


def test_zoo_agents_record_their_window() -> None:
    assert load_agent("ppo").preview_model == "geometry" and load_agent("ppo_path").preview_model == "path"
    nopreview = load_agent("ppo_nopreview")  # no window: either model serves it
    for model in ("geometry", "path"):
        env = gym.make("EdgeFollow/Straight-v0", backend="model", preview_steps=0, preview_model=model)
        load_agent("ppo_nopreview", env)
    assert nopreview.preview_steps == 0


def test_register_learned_controllers() -> None:
    from edgefollow.baselines.registry import controller_names, make_controller

    registered = register_learned_controllers()
    names = set(zoo_agents()) & ZOO_AGENTS
    seeded = {f"{name}@{seed}" for name in names for seed in zoo_seeds(name)}
    assert set(registered) == names | seeded
    assert set(registered) <= set(controller_names())
    if "ppo" in registered:
        assert isinstance(
            make_controller("ppo", gym.make("EdgeFollow/Curved-v0", backend="model", preview_steps=5)),
            LearnedController,
        )


def test_make_controller_finds_the_saved_agents_by_name() -> None:
    import gymnasium as gym
    from edgefollow.agents.policies import LearnedController
    from edgefollow.baselines import make_controller

    env = gym.make("EdgeFollow/Curved-v0", backend="model")
    assert isinstance(make_controller("ppo", env), LearnedController)
    with pytest.raises(ValueError, match="Did you mean 'ppo'"):
        make_controller("ppx", env)


@pytest.mark.parametrize("override", ["env_id=EdgeFollow/Curvy-v0", "eval_env_id=Edgefollow/Curved-v0"])
def test_a_mistyped_env_id_is_a_usage_error_with_a_suggestion(override: str, capsys) -> None:
    from edgefollow.cli import main

    assert main(["train", "--config", str(CONFIG_DIR / "ppo.yaml"), override]) == 2
    err = capsys.readouterr().err
    assert "expected one of" in err and "Did you mean 'EdgeFollow/Curved-v0'" in err


def test_every_activation_name_has_its_torch_module() -> None:
    from edgefollow.agents.config import ACTIVATION_NAMES
    from edgefollow.agents.train import ACTIVATIONS

    assert tuple(ACTIVATIONS) == ACTIVATION_NAMES
