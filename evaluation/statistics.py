"""Aggregate statistics of learned controllers over training seeds (Agarwal et al., NeurIPS 2021).

A learned controller is a distribution over training runs, not one agent: each training seed gives one
score per task (its tolerable speed over the evaluation seeds, or its rms force error at the trace speed),
and the leaderboard reports, per task,

* the **interquartile mean** (IQM) of the training seeds' scores: the mean of the middle 50 %
  (``scipy.stats.trim_mean(x, 0.25)``, rliable's definition; for 5 seeds the mean of the middle 3);
* its **95 % bootstrap interval**: percentile bootstrap over the training seeds (``scipy.stats.bootstrap``),
  stratified over tasks when several tasks are pooled (each task's seeds are resampled on their own,
  rliable's stratified bootstrap);
* the **probability of improvement** P(X > Y) over a reference (FDP) = the Mann-Whitney U statistic
  divided by n m: the fraction of (run of X, run of Y) pairs where X scores higher, ties counted 1/2
  (rliable's ``probability_of_improvement``), with its bootstrap interval. A classical controller is
  one deterministic "run"; its evaluation seeds are already inside its score.

rliable itself is not a dependency (it pulls arch, pandas, seaborn and absl-py); these are its
definitions on SciPy. Every interval is reproducible: the bootstrap generator is seeded
(:data:`BOOTSTRAP_SEED`).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

#: The IQM's trimmed proportion at each end (rliable: 25 %).
IQM_TRIM = 0.25
#: Bootstrap resamples and confidence level of every interval.
BOOTSTRAP_RESAMPLES = 5000
CONFIDENCE = 0.95
#: Seed of the bootstrap generator (the intervals are part of the committed results).
BOOTSTRAP_SEED = 0


@dataclass(frozen=True)
class Interval:
    """A point estimate with its bootstrap interval (low, high)."""

    value: float
    low: float
    high: float


def iqm(scores: Sequence[float] | np.ndarray, axis: int = -1) -> float | np.ndarray:
    """Interquartile mean: the mean of the middle 50 % of ``scores`` (along ``axis``)."""
    from scipy import stats  # scipy.stats is slow to import: only when a statistic is computed

    return stats.trim_mean(np.asarray(scores, dtype=float), IQM_TRIM, axis=axis)


def _check(name: str, scores: Sequence[float] | np.ndarray) -> np.ndarray:
    values = np.asarray(scores, dtype=float)
    if values.ndim != 1 or values.size == 0 or not np.all(np.isfinite(values)):
        raise ValueError(f"{name}: expected a non-empty list of finite scores, got {list(np.ravel(values))}")
    return values


def iqm_interval(*tasks: Sequence[float]) -> Interval:
    """IQM of the pooled scores of ``tasks`` (one list of per-seed scores each) with its stratified interval.

    One task: the percentile bootstrap over its seeds. Several: each task's seeds are resampled on their
    own and the IQM is taken over the pooled resample (rliable's stratified bootstrap).
    """
    samples = tuple(_check(f"scores of task {k}", t) for k, t in enumerate(tasks))
    if not samples:
        raise ValueError("iqm_interval: expected at least one task's scores, got none")
    pooled = np.concatenate(samples)
    value = float(iqm(pooled))
    if all(np.all(s == s[0]) for s in samples) or all(s.size == 1 for s in samples):
        return Interval(value, value, value)  # nothing to resample: every resample is the same

    def statistic(*resampled: np.ndarray, axis: int = -1) -> Any:
        return iqm(np.concatenate(resampled, axis=axis), axis=axis)

    low, high = _bootstrap(samples, statistic)
    return Interval(value, low, high)


def probability_of_improvement(x: Sequence[float], y: Sequence[float]) -> Interval:
    """P(X > Y) of the runs ``x`` over the runs ``y`` (ties count 1/2), with its bootstrap interval.

    ``x`` and ``y`` are resampled independently (two strata). A single ``y`` (a classical controller)
    makes it the fraction of ``x`` above it.
    """
    xs, ys = _check("x", x), _check("y", y)
    value = float(_improvement(xs, ys))
    if (np.all(xs == xs[0]) or xs.size == 1) and (np.all(ys == ys[0]) or ys.size == 1):
        return Interval(value, value, value)
    if ys.size == 1:  # one reference run: only the runs of x vary
        low, high = _bootstrap((xs,), lambda x, axis=-1: _improvement(x, np.broadcast_to(ys, (*x.shape[:-1], 1))))
    elif xs.size == 1:
        low, high = _bootstrap((ys,), lambda y, axis=-1: _improvement(np.broadcast_to(xs, (*y.shape[:-1], 1)), y))
    else:
        low, high = _bootstrap((xs, ys), _improvement)
    return Interval(value, low, high)


def _improvement(x: np.ndarray, y: np.ndarray, axis: int = -1) -> np.ndarray:
    """Mann-Whitney U / (n m) along ``axis`` (x, y: (..., n) and (..., m))."""
    x = np.moveaxis(np.asarray(x), axis, -1)[..., :, None]
    y = np.moveaxis(np.asarray(y), axis, -1)[..., None, :]
    return np.mean((x > y) + 0.5 * (x == y), axis=(-2, -1))


def _bootstrap(samples: tuple[np.ndarray, ...], statistic: Callable[..., Any]) -> tuple[float, float]:
    from scipy import stats

    result = stats.bootstrap(
        samples,
        statistic,
        n_resamples=BOOTSTRAP_RESAMPLES,
        confidence_level=CONFIDENCE,
        method="percentile",
        vectorized=True,
        paired=False,
        rng=np.random.default_rng(BOOTSTRAP_SEED),
    )
    interval = result.confidence_interval
    return float(interval.low), float(interval.high)
