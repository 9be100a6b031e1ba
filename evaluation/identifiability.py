"""Which history length identifies the plant: probes of the sensor delay and K_t from one observation.

The question: can a policy that reads only the benchmark's observation tell the episode's sensor delay
(0-3 periods) and its total stiffness K_t (log-uniform 1,000-200,000 N/m, the robustness ranges) apart,
and how many periods of history ``h`` does it need? The study measures it with probes:

1. **Data** (:func:`collect`): FDP (``make_controller("fdp", env)``) drives the batched model backend on
   Random contours, with seeded Gaussian exploration noise on its action (std
   :attr:`StudyConfig.exploration_std` of the action range, so that the history is excited even on a
   straight run), every episode drawing its delay, stiffness and tangential speed (log-uniform); the other
   axes are nominal. The env keeps ``history = max(HISTORIES)``; the observation of an env with history h
   is the same vector with each history block cut to its first h entries (:func:`features`), because the
   history is a shift register and FDP does not read it. Observations are recorded at
   periods ``record_from + j record_every`` while the episode runs, with the episode's true delay and K_t.
2. **Probe** (:func:`fit_probe`): a small MLP (two hidden tanh layers, a 4-way delay head and a log10 K_t
   head, trained together with Adam on the cross-entropy plus the squared error of the standardized log10
   K_t, each episode weighted equally), fitted on training episodes and scored on held-out episodes of
   other seeds and other contours (:func:`score`). A linear probe cannot read K_t: the stiffness is a
   *ratio* (force change per commanded displacement), which no linear function of the observation is.
3. **Scores**, every held-out episode weighted equally: the delay accuracy (chance 25 %), the share whose
   K_t estimate lies within a factor sqrt(5) of the truth (closer to K_t than to 5 K_t or K_t / 5: telling
   5x apart) and the rms error of log10 K_t.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from edgefollow.envs.observation import ObservationLayout

#: History lengths probed (periods); the env of the study keeps the longest.
HISTORIES = (1, 2, 4, 8, 16, 32)
#: Delay classes (periods of sensor delay, both ends included): the robustness suite's 0-3.
DELAY_RANGE = (0, 3)
#: N/m, K_t drawn log-uniform per episode: the stiffness study's range.
STIFFNESS_RANGE_N_M = (1000.0, 200000.0)
#: Telling 5x apart: an estimate within a factor sqrt(5) is closer to K_t than to 5 K_t or K_t / 5.
STIFFNESS_RATIO = 5.0
WITHIN_LOG10 = 0.5 * math.log10(STIFFNESS_RATIO)
#: Speed draws (m/s, log-uniform): the robust recipe's 2-500 mm/s and the nominal training range 15-120.
SPEED_RANGES: dict[str, tuple[float, float]] = {"2-500": (0.002, 0.5), "15-120": (0.015, 0.120)}
#: Observations from this period on count as "settled" (past the start transient).
SETTLED_PERIOD = 40
#: N/m, bands of K_t scored apart (window "K <low>-<high>"): soft, around the nominal 13,850, stiff.
STIFFNESS_BANDS = ((1000.0, 10000.0), (10000.0, 40000.0), (40000.0, 200000.0))


@dataclass(frozen=True)
class StudyConfig:
    """Everything that decides the study's numbers (hashed into ``config_sha256``)."""

    speed_range_m_s: tuple[float, float] = SPEED_RANGES["2-500"]
    exploration_std: float = 0.05  # std of the Gaussian added to FDP's action a in [-1, 1] (x 0.1 m/s)
    periods: int = 160  # control periods simulated per episode (4.5 s)
    record_from: int = 4  # first period at which the observation is recorded ...
    record_every: int = 8  # ... and then every this many periods (consecutive ones repeat each other)
    train_episodes: int = 8192
    test_episodes: int = 1024
    train_seed: int = 0  # reset seeds of the training episodes: train_seed + i
    test_seed: int = 1_000_000  # of the held-out ones (disjoint from the training seeds)
    contour_pool: int = 128  # Random contours per split (the pools of the two splits are disjoint)
    hidden: int = 128  # units of each of the probe's two hidden layers
    epochs: int = 30
    batch_size: int = 256
    learning_rate: float = 3.0e-3
    probe_seed: int = 0

    def sha256(self) -> str:
        """SHA-256 of the configuration (with the env arguments it implies)."""
        text = json.dumps({"study": dataclasses.asdict(self), "env": env_kwargs(self)}, sort_keys=True, default=str)
        return hashlib.sha256(text.encode()).hexdigest()


@dataclass(frozen=True)
class Dataset:
    """Recorded observations (one row each) with their episode's truth.

    Attributes:
        obs: (M, 2 + N_p + 2 max(HISTORIES)) float32 observations.
        episode: (M,) index of each row's episode.
        period: (M,) control period at which each row was recorded.
        delay: (E,) every episode's sensor delay (periods).
        stiffness: (E,) every episode's K_t (N/m).
        speed: (E,) every episode's tangential speed (m/s).
        layout: The observation layout of ``obs``.
    """

    obs: np.ndarray
    episode: np.ndarray
    period: np.ndarray
    delay: np.ndarray
    stiffness: np.ndarray
    speed: np.ndarray
    layout: ObservationLayout


def env_kwargs(config: StudyConfig) -> dict[str, Any]:
    """The env arguments of the study (the other axes nominal)."""
    return {
        "backend": "model",
        "history": max(HISTORIES),
        "measurement_delay_range": DELAY_RANGE,
        "stiffness_range": STIFFNESS_RANGE_N_M,
        "tangential_speed_range": config.speed_range_m_s,
        "tangential_speed_draw": "log-uniform",
    }


def collect(config: StudyConfig, episodes: int, seed: int, pool_seed: int) -> Dataset:
    """Roll out FDP plus exploration noise on ``episodes`` seeded episodes (reset seeds ``seed + i``).

    The exploration noise is drawn from ``numpy.random.default_rng(seed)``; the Random contours from a pool
    of ``config.contour_pool`` seeded ``pool_seed``. Same arguments, same arrays.
    """
    from edgefollow.baselines.registry import make_controller
    from edgefollow.envs.batched import BatchedEdgeModel
    from edgefollow.envs.config import EnvConfig

    env_config = EnvConfig.from_kwargs(env_kwargs(config))
    model = BatchedEdgeModel(episodes, "random", env_config, None, config.contour_pool, pool_seed, num_threads=1)
    model.reset(slice(None), seed=seed)
    draws = model.draws
    controller = make_controller("fdp", env_config)
    rng = np.random.default_rng(seed)
    obs, alive = model.observe()[0], np.ones(episodes, dtype=bool)
    rows: list[tuple[np.ndarray, np.ndarray, int]] = []
    for k in range(1, config.periods + 1):
        action = controller.predict(obs)[0] + config.exploration_std * rng.standard_normal((episodes, 1))
        action = np.where(alive[:, None], np.clip(action, -1.0, 1.0), 0.0)  # finished rows idle
        obs, _, terminated, truncated, _ = model.step(action)
        alive &= ~(terminated | truncated)
        if k >= config.record_from and (k - config.record_from) % config.record_every == 0 and alive.any():
            at = np.flatnonzero(alive)
            rows.append((obs[at], at, k))
    if not rows:
        raise ValueError(f"periods: no episode ran {config.record_from} periods; nothing was recorded")
    return Dataset(
        obs=np.concatenate([r[0] for r in rows]).astype(np.float32),
        episode=np.concatenate([r[1] for r in rows]),
        period=np.concatenate([np.full(len(r[1]), r[2]) for r in rows]),
        delay=np.asarray(draws.measurement_delay, dtype=np.int64),
        stiffness=np.asarray(draws.stiffness, dtype=np.float64),
        speed=np.asarray(draws.tangential_speed, dtype=np.float64),
        layout=model.layout,
    )


def features(obs: np.ndarray, layout: ObservationLayout, history: int) -> np.ndarray:
    """The observation of an env with ``history`` periods: force error, preview, h past errors and commands, v_d."""
    if not (isinstance(history, int) and not isinstance(history, bool)) or history < 1:
        raise ValueError(f"history: expected an integer >= 1, got {history!r}")
    if history > layout.history:
        raise ValueError(
            f"history: expected at most the recorded env's history = {layout.history} periods, got {history}; "
            "collect with a longer env history"
        )
    parts = layout.split(obs)
    return np.concatenate(
        [
            parts["force_error"],
            parts["preview"],
            parts["past_force_error"][:, :history],
            parts["past_command"][:, :history],
            parts["tangential_speed"],
        ],
        axis=1,
    )


@dataclass
class Probe:
    """A fitted probe: input standardization, the network, the log10 K_t scaling."""

    mean: np.ndarray
    scale: np.ndarray
    network: Any
    target_mean: float
    target_scale: float

    def predict(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(delay class, log10 K_t estimate) of every row of ``x``."""
        import torch

        with torch.no_grad():
            out = self.network(torch.as_tensor((x - self.mean) / self.scale, dtype=torch.float32)).numpy()
        classes = out.shape[1] - 1
        return out[:, :classes].argmax(axis=1), out[:, classes] * self.target_scale + self.target_mean


def fit_probe(
    x: np.ndarray, delay: np.ndarray, log10_stiffness: np.ndarray, weight: np.ndarray, config: StudyConfig
) -> Probe:
    """Fit the two-headed MLP on rows ``x`` (N, d) with targets and per-row weights (seeded, one thread)."""
    import torch

    classes = DELAY_RANGE[1] - DELAY_RANGE[0] + 1
    mean, scale = x.mean(axis=0), x.std(axis=0)
    scale = np.where(scale > 0.0, scale, 1.0)  # a constant input (e.g. a straight run's preview) stays 0
    t_mean, t_scale = float(log10_stiffness.mean()), float(log10_stiffness.std() or 1.0)
    generator = torch.Generator().manual_seed(config.probe_seed)
    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # bit-for-bit repeatable (several threads may sum in another order)
    try:
        torch.manual_seed(config.probe_seed)
        net = torch.nn.Sequential(
            torch.nn.Linear(x.shape[1], config.hidden), torch.nn.Tanh(),
            torch.nn.Linear(config.hidden, config.hidden), torch.nn.Tanh(),
            torch.nn.Linear(config.hidden, classes + 1),
        )  # fmt: skip
        inputs = torch.as_tensor((x - mean) / scale, dtype=torch.float32)
        labels = torch.as_tensor(delay - DELAY_RANGE[0], dtype=torch.int64)
        targets = torch.as_tensor((log10_stiffness - t_mean) / t_scale, dtype=torch.float32)
        w = torch.as_tensor(weight / weight.mean(), dtype=torch.float32)
        _train(net, (inputs, labels, targets, w), config, generator)
    finally:
        torch.set_num_threads(threads)
    return Probe(mean, scale, net.eval(), t_mean, t_scale)


def _train(net: Any, data: tuple[Any, ...], config: StudyConfig, generator: Any) -> None:
    """Adam on the weighted cross-entropy of the delay plus the squared error of the scaled log10 K_t."""
    import torch

    inputs, labels, targets, weight = data
    optimizer = torch.optim.Adam(net.parameters(), lr=config.learning_rate)
    schedule = torch.optim.lr_scheduler.CosineAnnealingLR(optimizer, T_max=config.epochs)
    classes = net[-1].out_features - 1
    for _ in range(config.epochs):
        for batch in torch.randperm(len(inputs), generator=generator).split(config.batch_size):
            out = net(inputs[batch])
            cross_entropy = torch.nn.functional.cross_entropy(out[:, :classes], labels[batch], reduction="none")
            squared = (out[:, classes] - targets[batch]) ** 2
            loss = (weight[batch] * (cross_entropy + squared)).mean()
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
        schedule.step()


def episode_weights(episode: np.ndarray) -> np.ndarray:
    """Per-row weight 1 / (rows of its episode): every episode counts once, however long it ran."""
    counts = np.bincount(episode)
    return 1.0 / counts[episode]


def score(
    delay_hat: np.ndarray, log10_hat: np.ndarray, delay: np.ndarray, log10_true: np.ndarray, episode: np.ndarray
) -> dict[str, float]:
    """Delay accuracy, share within a factor sqrt(5) of K_t, rms log10 error; every episode weighted equally."""
    weight = episode_weights(np.unique(episode, return_inverse=True)[1])
    weight = weight / weight.sum()
    error = log10_hat - log10_true
    return {
        "delay_accuracy": float(np.sum(weight * (delay_hat == delay))),
        "stiffness_within_factor": float(np.sum(weight * (np.abs(error) < WITHIN_LOG10))),
        "log10_stiffness_rmse": float(np.sqrt(np.sum(weight * error**2))),
    }


def probe_history(train: Dataset, test: Dataset, history: int, config: StudyConfig) -> dict[str, dict[str, Any]]:
    """Fit on ``train`` with history h and score on ``test``, per window (:func:`windows`)."""
    x = features(train.obs, train.layout, history)
    probe = fit_probe(
        x,
        train.delay[train.episode],
        np.log10(train.stiffness[train.episode]),
        episode_weights(train.episode),
        config,
    )
    delay_hat, log10_hat = probe.predict(features(test.obs, test.layout, history))
    truth = (test.delay[test.episode], np.log10(test.stiffness[test.episode]))
    out = {}
    for window, rows in windows(test).items():
        scores = score(delay_hat[rows], log10_hat[rows], truth[0][rows], truth[1][rows], test.episode[rows])
        out[window] = {**scores, "episodes": len(np.unique(test.episode[rows])), "observations": int(rows.sum())}
    return out


def windows(data: Dataset) -> dict[str, np.ndarray]:
    """Row masks: "all", "settled" (periods >= SETTLED_PERIOD) and every K_t band [low, high) of STIFFNESS_BANDS."""
    stiffness = data.stiffness[data.episode]
    masks = {"all": np.ones(len(data.episode), dtype=bool), "settled": data.period >= SETTLED_PERIOD}
    for low, high in STIFFNESS_BANDS:
        masks[f"K {low:.0f}-{high:.0f}"] = (stiffness >= low) & (stiffness < high)
    return masks
