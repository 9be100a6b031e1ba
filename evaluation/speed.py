"""Tolerable tangential speed: the search procedure (Yong §5, docs/design.md §3).

Definition. The tolerable speed of a controller on a task is the highest tangential speed v_d, on a
grid of ``resolution`` (1 mm/s) up to ``maximum`` (500 mm/s), at which the controller completes the
contour on *every* seed of the fixed evaluation seed set (default seeds 0-4, each env reset seeded
explicitly) without a termination: no contact loss, no excessive force, no actuator saturation, no
leaving the workspace, and no time-out. The thresholds are the env's (documented) defaults. A
controller must also complete every one of the ``low`` speeds (2 and 5 mm/s): one that fails there
has tolerable speed 0, whatever it does above, and the failure is reported (``low_speed_failure``).

Procedure.

1. Low speeds: every speed of ``low`` is run (they are not skipped when a higher speed passes).
2. Coarse scan: v = ``start``, ``start + coarse_step``, ... (10, 20, ... mm/s; ``maximum`` is always
   the last point) until the first speed at which some seed fails. If none fails, the tolerable speed
   is ``maximum`` and the result is *censored*: ``at_cap`` (written "≥ 500" in tables and figures).
3. Bisection at ``resolution`` inside the bracket (last passing coarse speed, first failing one);
   below ``start`` the lower end is 0 (a speed that trivially "passes"). With lo passing and hi failing,
   test mid = (lo + hi) // 2 and keep the half that still has a passing lower end and failing upper end,
   until hi - lo = 1 grid step; the tolerable speed is lo (0 if even one step fails).
4. Probe above the failure: the ``probe_above`` coarse speeds after the first failing one are run too.
   A learned controller is not always monotone in speed; a pass there is reported (``highest_pass``,
   ``monotone`` = False) rather than hidden.

The bisection assumes that, inside the bracket, failure is monotone in speed (once it fails at v, it
fails above v). Every evaluated speed is kept; ``monotone`` reports whether the evaluated results are
consistent with that assumption (no pass above a failure, the low speeds included); the coarse result
is reported beside the refined one. Results already known (e.g. from the rms sweep, which uses
coarse-grid speeds) are reused.

Speeds are integer multiples of ``resolution`` internally (grid index k, v = k * resolution in m/s) so
that the search never compares floats.
"""

from __future__ import annotations

from collections.abc import Callable, Hashable, Mapping, Sequence
from dataclasses import dataclass
from typing import TypeVar

from edgefollow.evaluation.config import SearchGrid

Key = TypeVar("Key", bound=Hashable)
#: Significant digits kept when turning a grid index into a speed (m/s); grid speeds are exact mm/s.
SPEED_DECIMALS = 9


@dataclass(frozen=True)
class SpeedGrid:
    """Integer view of a :class:`SearchGrid`: speeds are ``index * resolution`` (m/s)."""

    start: int
    step: int
    maximum: int
    resolution: float
    low: tuple[int, ...] = ()
    probe_above: int = 0

    @classmethod
    def from_config(cls, grid: SearchGrid) -> SpeedGrid:
        """Grid indices of ``grid`` (its speeds must be multiples of the resolution)."""
        return cls(
            start=_index(grid.start_m_s, grid.resolution_m_s, "start_m_s"),
            step=_index(grid.coarse_step_m_s, grid.resolution_m_s, "coarse_step_m_s"),
            maximum=_index(grid.maximum_m_s, grid.resolution_m_s, "maximum_m_s"),
            resolution=grid.resolution_m_s,
            low=tuple(sorted(_index(v, grid.resolution_m_s, "low_speeds_m_s") for v in grid.low_speeds_m_s)),
            probe_above=grid.probe_above,
        )

    def speed(self, index: int) -> float:
        """Speed (m/s) of grid ``index``."""
        return round(index * self.resolution, SPEED_DECIMALS)

    def index(self, speed: float) -> int | None:
        """Grid index of ``speed`` (m/s), or None if it is not on the grid."""
        k = round(speed / self.resolution)
        return k if 0 < k <= self.maximum and abs(self.speed(k) - speed) < self.resolution * 1e-6 else None

    def coarse(self) -> list[int]:
        """Coarse-scan indices, ``maximum`` last."""
        points = list(range(self.start, self.maximum + 1, self.step))
        return points if points[-1] == self.maximum else [*points, self.maximum]


@dataclass(frozen=True)
class SpeedResult:
    """Outcome of one search (speeds in m/s).

    Attributes:
        top_speed: The tolerable speed: after bisection, 0 if nothing passed or a low speed failed.
        coarse_top_speed: Last passing coarse speed (0 if the first failed).
        first_failure: First failing coarse speed (None if every coarse speed passed).
        monotone: False if some evaluated speed passed above a failing one.
        evaluated: (speed, passed) of every evaluated grid speed, ascending.
        low_speed_failure: The lowest failing low speed (None if all passed, or none was run).
        search_speed: The coarse scan's and bisection's result alone (= ``top_speed`` unless a low
            speed failed).
        at_cap: Every coarse speed passed: the tolerable speed is at least the cap (censored).
        highest_pass: The highest evaluated speed that passed (above ``top_speed`` if not monotone).
    """

    top_speed: float
    coarse_top_speed: float
    first_failure: float | None
    monotone: bool
    evaluated: tuple[tuple[float, bool], ...]
    low_speed_failure: float | None = None
    search_speed: float | None = None
    at_cap: bool = False
    highest_pass: float = 0.0


def next_index(grid: SpeedGrid, known: Mapping[int, bool]) -> int | None:
    """The next grid index to evaluate given ``known`` (index -> passed), or None when done."""
    for k in grid.low:
        if k not in known:
            return k
    lo, hi = 0, None
    coarse = grid.coarse()
    for k in coarse:
        if k not in known:
            return k
        if not known[k]:
            hi = k
            break
        lo = k
    if hi is None:
        return None
    bracket = hi
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if mid not in known:
            return mid
        lo, hi = (mid, hi) if known[mid] else (lo, mid)
    for k in [c for c in coarse if c > bracket][: grid.probe_above]:
        if k not in known:
            return k
    return None


def pending_indices(grid: SpeedGrid, known: Mapping[int, bool]) -> list[int]:
    """The grid indices the search evaluates next that do not depend on each other's outcome.

    The missing low speeds together; else :func:`next_index` and, once the coarse scan has failed, the
    probes above the failure not yet known (they are run whatever the bisection finds). Evaluating them in
    one round leaves every result as :func:`next_index` alone would (the same speeds in fewer rounds).
    """
    low = [k for k in grid.low if k not in known]
    if low:
        return low
    k = next_index(grid, known)
    if k is None:
        return []
    coarse = grid.coarse()
    failed = None
    for c in coarse:
        if c not in known:
            break
        if not known[c]:
            failed = c
            break
    probes = [] if failed is None else [c for c in coarse if c > failed][: grid.probe_above]
    return [k, *(c for c in probes if c not in known and c != k)]


def search_result(grid: SpeedGrid, known: Mapping[int, bool]) -> SpeedResult:
    """Summarize a finished search (``next_index`` returned None)."""
    if next_index(grid, known) is not None:
        raise ValueError("search_result: the search is not finished; call next_index until it returns None")
    coarse = grid.coarse()
    first_fail = min((k for k in coarse if k in known and not known[k]), default=None)
    passing_coarse = [k for k in coarse if k in known and known[k] and (first_fail is None or k < first_fail)]
    coarse_top = max(passing_coarse, default=0)
    top = coarse_top if first_fail is None else _bisected(coarse_top, first_fail, known)
    lowest_fail = min((k for k, ok in known.items() if not ok), default=None)
    monotone = lowest_fail is None or not any(ok and k > lowest_fail for k, ok in known.items())
    low_fail = min((k for k in grid.low if not known[k]), default=None)
    return SpeedResult(
        top_speed=grid.speed(0 if low_fail is not None else top),
        coarse_top_speed=grid.speed(coarse_top),
        first_failure=None if first_fail is None else grid.speed(first_fail),
        monotone=monotone,
        evaluated=tuple((grid.speed(k), known[k]) for k in sorted(known)),
        low_speed_failure=None if low_fail is None else grid.speed(low_fail),
        search_speed=grid.speed(top),
        at_cap=low_fail is None and first_fail is None,
        highest_pass=grid.speed(max((k for k, ok in known.items() if ok), default=0)),
    )


def _bisected(lo: int, hi: int, known: Mapping[int, bool]) -> int:
    while hi - lo > 1:
        mid = (lo + hi) // 2
        lo, hi = (mid, hi) if known[mid] else (lo, mid)
    return lo


def search_speeds(
    keys: Sequence[Key],
    grid: SpeedGrid,
    evaluate: Callable[[list[tuple[Key, float]]], Sequence[bool]],
    known: Mapping[Key, Mapping[int, bool]] | None = None,
    grid_of: Mapping[Key, SpeedGrid] | None = None,
) -> dict[Key, SpeedResult]:
    """Run the searches of all ``keys`` together, one wave of evaluations per round.

    A round evaluates every key's :func:`pending_indices` (its next speed and the probes above a failure),
    so that the batched evaluation runs them as one batch.

    Args:
        keys: What is searched (e.g. (controller, task) settings).
        grid: The speed grid.
        evaluate: Called with a wave of (key, speed in m/s); returns, in order, whether every seed
            completed at that speed. The waves let an executor run all searches in parallel.
        known: Results already available per key (grid index -> passed), e.g. from the sweep.
        grid_of: A key's own grid where it differs from ``grid`` (same resolution; e.g. without low speeds).

    Returns:
        The result of every key.
    """
    grids = {key: (grid_of or {}).get(key, grid) for key in keys}
    state = {key: dict(known.get(key, {})) if known else {} for key in keys}
    while True:
        wave = [(key, k) for key in keys for k in pending_indices(grids[key], state[key])]
        if not wave:
            return {key: search_result(grids[key], state[key]) for key in keys}
        outcomes = evaluate([(key, grid.speed(k)) for key, k in wave])
        for (key, k), passed in zip(wave, outcomes, strict=True):
            state[key][k] = bool(passed)


def _index(speed: float, resolution: float, name: str) -> int:
    k = round(speed / resolution)
    if k < 1 or abs(k * resolution - speed) > resolution * 1e-6:
        raise ValueError(f"search.{name}: expected a positive multiple of resolution {resolution} m/s, got {speed}")
    return k
