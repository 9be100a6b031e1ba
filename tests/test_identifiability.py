"""The identifiability study: its probe, its seeded data, the 32-period history it reads."""

import math
import pathlib

import gymnasium as gym
import numpy as np
import pytest
from edgefollow.envs.observation import ObservationLayout
from edgefollow.envs.vector import EdgeFollowSB3VecEnv
from edgefollow.evaluation import identifiability as ident
from edgefollow.evaluation import identifiability_report as report

#: A study small enough for a unit test (the data's properties do not depend on its size).
TINY = ident.StudyConfig(
    periods=12, record_from=4, record_every=4, contour_pool=2, hidden=64, epochs=40, batch_size=128
)
LONGEST = max(ident.HISTORIES)


def test_probe_recovers_a_planted_signal() -> None:
    """Delay = which of 4 inputs is largest, log10 K_t linear in two inputs: held-out rows recover both."""
    rng = np.random.default_rng(0)
    x = rng.standard_normal((4000, 6))
    delay = x[:, :4].argmax(axis=1)
    log10_k = 4.0 + 0.5 * x[:, 4] - 0.3 * x[:, 5]
    train, test = slice(0, 3000), slice(3000, None)
    probe = ident.fit_probe(x[train], delay[train], log10_k[train], np.ones(3000), TINY)
    delay_hat, log10_hat = probe.predict(x[test])
    scores = ident.score(delay_hat, log10_hat, delay[test], log10_k[test], np.arange(1000))
    assert scores["delay_accuracy"] >= 0.95
    assert scores["stiffness_within_factor"] >= 0.99
    assert scores["log10_stiffness_rmse"] < 0.05


def test_probe_is_seeded() -> None:
    rng = np.random.default_rng(1)
    x = rng.standard_normal((300, 3))
    fits = [ident.fit_probe(x, (x[:, 0] > 0).astype(int), x[:, 1], np.ones(300), TINY) for _ in range(2)]
    np.testing.assert_array_equal(fits[0].predict(x)[1], fits[1].predict(x)[1])


def test_score_weights_every_episode_equally() -> None:
    """Episode 0 has three rows (two right), episode 1 one (wrong): accuracy (2/3 + 0) / 2."""
    delay_hat, delay = np.array([1, 1, 0, 2]), np.array([1, 1, 1, 3])
    within = ident.WITHIN_LOG10
    log10_hat = np.array([4.0, 4.0 + 0.99 * within, 4.0 + 1.01 * within, 3.0])
    scores = ident.score(delay_hat, log10_hat, delay, np.array([4.0, 4.0, 4.0, 3.0]), np.array([7, 7, 7, 9]))
    assert scores["delay_accuracy"] == pytest.approx(1.0 / 3.0)
    assert scores["stiffness_within_factor"] == pytest.approx(2.0 / 3.0 * 0.5 + 0.5)
    expected = math.sqrt(0.5 * ((0.99 * within) ** 2 + (1.01 * within) ** 2) / 3.0)
    assert scores["log10_stiffness_rmse"] == pytest.approx(expected)


def test_within_factor_is_half_a_factor_of_five() -> None:
    """sqrt(5) is the geometric midpoint of K_t and 5 K_t: closer to the truth than to 5x or 1/5x."""
    assert 10.0**ident.WITHIN_LOG10 == pytest.approx(math.sqrt(5.0))


def test_collection_is_seeded() -> None:
    first, again = (ident.collect(TINY, 6, seed=3, pool_seed=4) for _ in range(2))
    for name in ("obs", "episode", "period", "delay", "stiffness", "speed"):
        np.testing.assert_array_equal(getattr(first, name), getattr(again, name))
    other = ident.collect(TINY, 6, seed=5, pool_seed=4)
    assert not np.array_equal(first.stiffness, other.stiffness)


def test_collection_draws_the_study_ranges() -> None:
    data = ident.collect(TINY, 64, seed=0, pool_seed=1)
    assert set(np.unique(data.delay)) == set(range(ident.DELAY_RANGE[0], ident.DELAY_RANGE[1] + 1))
    low, high = ident.STIFFNESS_RANGE_N_M
    assert low <= data.stiffness.min() and data.stiffness.max() <= high
    assert data.obs.shape[1] == 2 + 5 + 2 * LONGEST
    assert set(np.unique(data.period)) == {4, 8, 12}


def test_history_32_env_observation_size() -> None:
    env = gym.make("EdgeFollow/Random-v0", backend="model", history=LONGEST)
    obs, _ = env.reset(seed=0)
    assert obs.shape == env.observation_space.shape == (2 + 5 + 2 * LONGEST,)
    assert env.observation_space.contains(obs)


def test_history_32_sb3_vector_env_steps() -> None:
    venv = EdgeFollowSB3VecEnv(4, "EdgeFollow/Random-v0", seed=0, history=LONGEST, measurement_delay_range=(0, 3))
    obs = venv.reset()
    assert obs.shape == (4, 2 + 5 + 2 * LONGEST)
    for _ in range(40):
        obs, _, _, _ = venv.step(np.zeros((4, 1), dtype=np.float32))
    assert np.isfinite(obs).all()
    assert all(venv.observation_space.contains(o) for o in obs)


def test_features_are_the_shorter_envs_observation() -> None:
    """The history is a shift register: cutting the 32-period history to h gives the env of history h."""
    kwargs = {"backend": "model", "tangential_speed": 0.03, "measurement_delay": 2}
    long_env = gym.make("EdgeFollow/Curved-v0", history=LONGEST, **kwargs)
    short_env = gym.make("EdgeFollow/Curved-v0", history=3, **kwargs)
    long_obs, short_obs = long_env.reset(seed=2)[0], short_env.reset(seed=2)[0]
    layout = ObservationLayout(5, LONGEST)
    actions = 0.05 * np.sin(np.arange(50))
    for a in actions:
        np.testing.assert_array_equal(ident.features(long_obs[None], layout, 3)[0], short_obs)
        long_obs = long_env.step(np.array([a], dtype=np.float32))[0]
        short_obs = short_env.step(np.array([a], dtype=np.float32))[0]


@pytest.mark.parametrize(
    ("history", "match"),
    [
        (0, r"history: expected an integer >= 1, got 0"),
        (-3, r"history: expected an integer >= 1, got -3"),
        (True, r"history: expected an integer >= 1, got True"),
        (LONGEST + 1, rf"history: expected at most the recorded env's history = {LONGEST} periods, got {LONGEST + 1}"),
    ],
)
def test_features_reject_bad_histories(history, match) -> None:
    layout = ObservationLayout(5, LONGEST)
    with pytest.raises(ValueError, match=match):
        ident.features(np.zeros((1, layout.size)), layout, history)


@pytest.mark.parametrize(
    ("value", "message"),
    [
        (str(LONGEST + 1), f"expected a history of at most {LONGEST} periods (the study's env), got {LONGEST + 1}"),
        ("0", "expected an integer history >= 1, got 0"),
        ("x", "expected an integer history >= 1, got 'x'"),
    ],
)
def test_command_rejects_bad_histories_as_usage_errors(value, message, capsys) -> None:
    from edgefollow.cli import main

    with pytest.raises(SystemExit) as exit_info:
        main(["identify", "--histories", value])
    assert exit_info.value.code == 2 and message in capsys.readouterr().err


def test_smallest_sufficient_history() -> None:
    rows = [
        {"speed_range_mm_s": "2-500", "window": "all", "history": h, "delay_accuracy": d, "stiffness_within_factor": k}
        for h, d, k in ((1, 0.5, 0.95), (4, 0.91, 0.89), (8, 0.92, 0.9), (16, 0.99, 0.99))
    ]
    assert report.smallest_sufficient(rows, "2-500") == 8
    assert report.smallest_sufficient(rows[:2], "2-500") is None


def test_results_page_shows_the_committed_table() -> None:
    """docs/results.md's tables are the committed CSV's, per speed range."""
    root = pathlib.Path(__file__).resolve().parents[1]
    rows = report.read_csv(root / "results" / report.RESULT_FILE)
    page = (root / "docs" / "results.md").read_text(encoding="utf-8")
    labels = sorted({row["speed_range_mm_s"] for row in rows})
    assert labels == sorted(ident.SPEED_RANGES)
    for label in labels:
        assert report.markdown_table(rows, label) in page
