"""Gymnasium's vector seeding on the batched backend: env i after ``reset(seed=s)`` is the single env's seed s + i."""

import gymnasium as gym
import numpy as np
import pytest
from edgefollow.envs import ENV_IDS, TEST_ENV_ID
from edgefollow.envs.edge_env import NOISE_BLOCK

from .conftest import LeadCompensator

#: Per-episode draws (speed, stiffness) and sensor noise on; short episodes so that every env auto-resets.
DRAWS = {
    "tangential_speed_range": (0.02, 0.08),
    "stiffness_range": (5000.0, 50000.0),
    "force_noise_std": 0.1,
}
#: Every per-episode draw: the log-uniform speed and the robustness axes' ranges (the delay included).
ALL_DRAWS = {
    **DRAWS,
    "tangential_speed_draw": "log-uniform",
    "friction_range": (0.0, 0.2),
    "force_noise_std_range": (0.05, 0.3),
    "bias_force_range": (8.0, 16.0),
    "measurement_delay_range": (0, 3),
}
INFO_KEYS = (
    "contact_force",
    "force_error",
    "normal_velocity_command",
    "arc_length",
    "tangential_speed",
    "stiffness",
    "friction",
    "force_noise_std",
    "bias_force",
    "measurement_delay",
)


def _kwargs(env_id: str) -> dict:
    return {"contour_options": {"name": "wave"}} if env_id == TEST_ENV_ID else {}


def _lockstep(env_id: str, kwargs: dict, seed, singles_seeds, steps: int, actions) -> int:
    """Step the vector env and one single env per row side by side; assert every number equal.

    Returns the lengths of the episodes that ended.
    """
    n = len(singles_seeds)
    vec = gym.make_vec(env_id, num_envs=n, backend="model", **kwargs)
    singles = [gym.make(env_id, backend="model", disable_env_checker=True, **kwargs) for _ in range(n)]
    obs, _ = vec.reset(seed=seed)
    single_obs = [env.reset(seed=s)[0] for env, s in zip(singles, singles_seeds, strict=True)]
    np.testing.assert_array_equal(obs, np.array(single_obs))
    lengths = []
    for _ in range(steps):
        action = actions(obs)
        obs, reward, terminated, truncated, info = vec.step(action)
        for i, env in enumerate(singles):
            o, r, term, trunc, inf = env.step(action[i])
            assert (reward[i], terminated[i], truncated[i]) == (r, term, trunc)
            assert all(info[key][i] == inf[key] for key in INFO_KEYS), i
            assert info["termination_reason"][i] == inf["termination_reason"]
            if term or trunc:
                lengths.append(env.unwrapped.steps)
                np.testing.assert_array_equal(info["final_obs"][i], o)
                o, _ = env.reset()  # the single env's next episode continues its generator
            np.testing.assert_array_equal(obs[i], o)
    return lengths


def _step_rows(model, singles, action):
    """Step a ``BatchedEdgeModel`` and its rows' single envs; assert every row's numbers equal its env's.

    Returns the model's observations, terminated and truncated flags.
    """
    obs, reward, terminated, truncated, info = model.step(action)
    for i, (env, a) in enumerate(zip(singles, np.reshape(action, (len(singles), -1)), strict=True)):
        o, r, term, trunc, inf = env.step(a)
        np.testing.assert_array_equal(obs[i], o)
        assert (reward[i], terminated[i], truncated[i]) == (r, term, trunc)
        assert all(info[key][i] == inf[key] for key in INFO_KEYS), (i, info, inf)
    return obs, terminated, truncated


@pytest.mark.parametrize("draws", [DRAWS, ALL_DRAWS], ids=["speed-stiffness", "all-draws"])
@pytest.mark.parametrize("env_id", ENV_IDS)
def test_env_i_is_the_single_env_of_seed_s_plus_i(env_id, draws):
    rng = np.random.default_rng(0)
    kwargs = {**_kwargs(env_id), **draws, "max_episode_steps": 25}
    ends = _lockstep(env_id, kwargs, 11, [11, 12, 13], 60, lambda obs: rng.uniform(-0.4, 0.4, (len(obs), 1)))
    assert len(ends) >= 6  # every env ran at least three episodes


def test_a_list_of_seeds_gives_every_env_its_seed():
    rng = np.random.default_rng(1)
    kwargs = {**DRAWS, "max_episode_steps": 20}
    ends = _lockstep("EdgeFollow/Random-v0", kwargs, [5, 0, 9], [5, 0, 9], 30, lambda o: rng.uniform(-0.3, 0.3, (3, 1)))
    assert len(ends) >= 3


def test_noise_blocks_continue_across_the_block_and_the_autoreset():
    """Episodes longer than a noise block (NOISE_BLOCK / 2 readings), ended by the time limit mid-block."""
    limit = NOISE_BLOCK // 2 + 300
    controllers = LeadCompensator(n=2)

    def actions(obs):
        return controllers(obs)

    kwargs = {"tangential_speed": 0.002, "force_noise_std": 0.3, "max_episode_steps": limit}
    ends = _lockstep("EdgeFollow/Straight-v0", kwargs, 3, [3, 4], limit + 50, actions)
    assert max(ends) > NOISE_BLOCK // 2 and len(ends) >= 2


@pytest.mark.parametrize("seed", [-1, [1, 2], [1, -2, 3], 1.5, True, "0"])
def test_seed_errors_name_the_convention(seed):
    vec = gym.make_vec("EdgeFollow/Curved-v0", num_envs=3, backend="model")
    with pytest.raises(ValueError, match=r"seed: expected"):
        vec.reset(seed=seed)


def test_the_approach_draws_its_noise_from_each_env_s_stream():
    rng = np.random.default_rng(2)
    kwargs = {**DRAWS, "start": "approach", "max_episode_steps": 30}
    ends = _lockstep("EdgeFollow/Curved-v0", kwargs, 4, [4, 5], 70, lambda o: rng.uniform(-0.3, 0.3, (2, 1)))
    assert len(ends) >= 2


def test_quick_random_auto_resets_are_the_single_envs_next_resets(monkeypatch):
    """Random rows on a config without ranges auto-reset in one compiled call (their generators stay in their
    noise streams, a contour wider than the pool widens it); a row given a config with ranges afterwards
    resets the general way, and its generator still goes on where the single env's does."""
    from edgefollow.envs.batched import BatchedEdgeModel
    from edgefollow.envs.config import EnvConfig
    from edgefollow.envs.edge_env import EdgeFollowEnv

    quick_rows, redraw = [], BatchedEdgeModel._redraw

    def spy(self, index):
        quick_rows.extend(index.tolist())
        redraw(self, index)

    monkeypatch.setattr(BatchedEdgeModel, "_redraw", spy)
    kwargs, ranged = {"max_episode_steps": 20}, {"tangential_speed_range": (0.01, 0.03), "max_episode_steps": 20}
    model = BatchedEdgeModel(3, "random", EnvConfig.from_kwargs({"backend": "model", **kwargs}))
    singles = [EdgeFollowEnv(backend="model", task="random", **kwargs) for _ in range(3)]
    model.reset(slice(None), seed=[21, 22, 23])
    first = np.array([env.reset(seed=21 + i)[0] for i, env in enumerate(singles)])
    np.testing.assert_array_equal(model.observe()[0], first)
    width, rng, obs = model.pool.pieces.shape[1], np.random.default_rng(0), model.observe()[0]
    for period in range(240):
        if period == 120:  # row 0's next episodes draw their speeds: a new single env on the same generator
            model.set_row_configs(np.array([0]), [EnvConfig.from_kwargs({"backend": "model", **ranged})])
            switched = EdgeFollowEnv(backend="model", task="random", **ranged)
            quick_before = len(quick_rows)
        obs, terminated, truncated = _step_rows(model, singles, rng.uniform(-0.4, 0.4, (3, 1)))
        done = np.flatnonzero(terminated | truncated)
        if len(done):
            if period >= 120 and 0 in done and singles[0] is not switched:
                switched.np_random, singles[0] = singles[0].unwrapped.np_random, switched
            model.reset(done)
            obs = model.observe()[0]
            np.testing.assert_array_equal(obs[done], np.array([singles[i].reset()[0] for i in done]))
    assert len(quick_rows) >= 12 and model.pool.pieces.shape[1] > width  # quick resets ran, and one widened
    assert singles[0] is switched and 0 not in quick_rows[quick_before:]
    assert len(set(model.draws.tangential_speed)) > 1


def test_rows_of_their_own_configs_are_the_single_envs_of_those_configs():
    """``row_configs``: rows that start, approach, bias and limit their episodes differently in one batch."""
    from edgefollow.envs.batched import BatchedEdgeModel
    from edgefollow.envs.config import EnvConfig

    rows = [
        {**DRAWS, "max_episode_steps": 40},
        {**DRAWS, "start": "approach", "approach_speed": 0.004},
        {"bias_force": 8.0, "tangential_speed": 0.03},
        {**DRAWS, "start": "approach", "bias_force": 6.0, "max_episode_steps": 25},
    ]
    configs = [EnvConfig.from_kwargs({"backend": "model", **row}) for row in rows]
    model = BatchedEdgeModel(len(rows), "curved", configs[0], row_configs=configs)
    model.reset(slice(None), seed=7)
    singles = [gym.make("EdgeFollow/Curved-v0", backend="model", disable_env_checker=True, **row) for row in rows]
    first = [env.reset(seed=7 + i)[0] for i, env in enumerate(singles)]
    np.testing.assert_array_equal(model.observe()[0], np.array(first))
    rng = np.random.default_rng(3)
    for _ in range(20):
        action = rng.uniform(-0.3, 0.3, len(rows))
        obs, terminated, truncated = _step_rows(model, singles, action)
    assert len({float(p) for p in model.params["bias_force"]}) == 3 and len(set(model.params["max_steps"])) >= 3


def test_rows_of_their_own_sensor_delays_are_the_single_envs_of_those_delays():
    """The batched sensor delay: rows of delays 0-3 (fixed or drawn) in one batch, each the single env's."""
    from edgefollow.envs.batched import BatchedEdgeModel
    from edgefollow.envs.config import EnvConfig

    rows = [
        {"measurement_delay": 0},
        {"measurement_delay": 2},
        {**ALL_DRAWS, "max_episode_steps": 30},
        {"measurement_delay": 3, "force_noise_std": 0.2},
    ]
    configs = [EnvConfig.from_kwargs({"backend": "model", **row}) for row in rows]
    model = BatchedEdgeModel(len(rows), "step", configs[0], row_configs=configs)
    model.reset(slice(None), seed=2)
    singles = [gym.make("EdgeFollow/Step-v0", backend="model", disable_env_checker=True, **row) for row in rows]
    np.testing.assert_array_equal(model.observe()[0], np.array([e.reset(seed=2 + i)[0] for i, e in enumerate(singles)]))
    controllers = LeadCompensator(n=len(rows))
    obs = model.observe()[0]
    for _ in range(25):
        action = controllers(obs)
        obs, terminated, truncated = _step_rows(model, singles, action)
    assert list(model.params["measurement_delay"][[0, 1, 3]]) == [0, 2, 3]


def test_rows_on_their_own_contours_are_the_single_envs_of_their_tasks():
    """``row_contours``: the paper's tasks, a test-split contour and Random rows (each drawing its own
    contour at every reset) in one batch, each the single env of its id, through an auto-reset."""
    from edgefollow.envs.batched import BatchedEdgeModel
    from edgefollow.envs.config import EnvConfig
    from edgefollow.envs.tasks import make_contour

    kwargs = {**DRAWS, "max_episode_steps": 25}
    ids = ["EdgeFollow/Straight-v0", "EdgeFollow/Step-v0", TEST_ENV_ID, "EdgeFollow/Random-v0",
           "EdgeFollow/Curved-v0", "EdgeFollow/Random-v0"]  # fmt: skip
    test = {"contour_options": {"name": "zigzag"}}
    contours = [make_contour("straight", None, {}), make_contour("step", None, {}),
                make_contour("test", None, {"name": "zigzag"}), "random", make_contour("curved", None, {}),
                "random"]  # fmt: skip
    config = EnvConfig.from_kwargs({"backend": "model", **kwargs})
    model = BatchedEdgeModel(len(ids), "straight", config, row_contours=contours)
    model.reset(slice(None), seed=[3, 4, 5, 6, 7, 8])
    singles = [gym.make(i, backend="model", disable_env_checker=True, **kwargs, **(test if i == TEST_ENV_ID else {}))
               for i in ids]  # fmt: skip
    np.testing.assert_array_equal(model.observe()[0], np.array([e.reset(seed=3 + i)[0] for i, e in enumerate(singles)]))
    controllers = LeadCompensator(n=len(ids))
    obs, ended = model.observe()[0], 0
    for _ in range(60):
        action = controllers(obs)
        obs, terminated, truncated = _step_rows(model, singles, action)
        done = np.flatnonzero(terminated | truncated)
        if len(done):  # the auto-reset: each row's next episode from its own stream, Random a new contour
            ended += len(done)
            model.reset(done)
            obs = model.observe()[0]
            np.testing.assert_array_equal(obs[done], np.array([singles[i].reset()[0] for i in done]))
    assert ended >= len(ids)
    np.testing.assert_array_equal(model.contour_length, [e.unwrapped.contour.length for e in singles])


@pytest.mark.parametrize(
    ("changes", "match"),
    [
        ({"row_contours": ["random"]}, r"row_contours: expected a sequence of 2 contours \(one per env\)"),
        ({"row_contours": ["random", "circle"]}, r"row_contours\[1\]: expected a Contour or 'random', got 'circle'"),
        ({"row_contours": ["random", "random"], "random_pool_size": 4}, r"row_contours: give either"),
    ],
)
def test_bad_row_contours_are_refused_naming_the_row(changes, match):
    from edgefollow.envs.batched import BatchedEdgeModel
    from edgefollow.envs.config import EnvConfig

    with pytest.raises(ValueError, match=match):
        BatchedEdgeModel(2, "straight", EnvConfig(backend="model"), **changes)
