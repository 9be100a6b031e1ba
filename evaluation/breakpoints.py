"""Measured breakpoints: the stiffness and the sensor delay at which a controller first breaks.

"Breaks" is the robustness suite's rule (:mod:`edgefollow.evaluation.robustness`): under the perturbation
the controller fails a low speed (2 or 5 mm/s) or its tolerable speed drops below
``BREAK_RATIO`` (0.5) times its own nominal one. With the nominal tolerable speed v_0 from the
leaderboard's search (:mod:`edgefollow.evaluation.speed`), a perturbed condition *holds* when every seed
completes the low speeds and the check speed v_c = 0.5 v_0 (rounded up to the 1 mm/s grid): under the
search's own assumption that failure is monotone in speed, that is exactly "tolerable speed >= 0.5 v_0
and no low-speed failure", at 3 speeds instead of a whole search.

* Stiffness (``stiffness``, the preview kept at the nominal K_t as in the suite): bisection in log
  stiffness between the nominal K_t (holds) and ``STIFFNESS_CEILING_N_M`` until hi/lo <= ``STIFFNESS_RATIO``,
  i.e. the geometric midpoint is within ±5 % of both ends. A controller that holds at the ceiling is
  censored (``inf``).
* Delay (``measurement_delay``): whole periods 1, 2, ... up to the env's ``MAX_MEASUREMENT_DELAY``; the
  first that breaks.

Everything runs on the planar model backend in batched episodes (:func:`~edgefollow.evaluation.batch.run_rows`):
every controller's probes of a round are one batch.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from edgefollow.envs.config import MAX_MEASUREMENT_DELAY
from edgefollow.envs.loop import TOTAL_STIFFNESS_N_PER_M
from edgefollow.evaluation.config import SearchGrid
from edgefollow.evaluation.robustness import BREAK_RATIO
from edgefollow.evaluation.speed import SpeedGrid, search_speeds

#: The stiffness bisection's upper end (N/m); holding there is reported as censored.
STIFFNESS_CEILING_N_M = 1.0e6
#: The bisection stops at hi / lo <= this: the geometric midpoint is within ±5 % of both ends.
STIFFNESS_RATIO = 1.05**2
#: Evaluation seeds of every probe (the robustness suite's).
SEEDS = (0, 1, 2)
BACKEND = "model"
#: The leaderboard's speed grid (low speeds, coarse scan, 1 mm/s bisection).
GRID = SearchGrid()


@dataclass(frozen=True, order=True)
class Key:
    """A controller on a task, with the observation layout it runs with."""

    controller: str
    task: str
    preview_steps: int = 5
    preview_model: str = "geometry"


@dataclass(frozen=True)
class Breakpoint:
    """Where one controller breaks on one task (stiffness in N/m, delay in periods, speeds in m/s).

    Attributes:
        nominal_speed: tolerable speed v_0 of the nominal env.
        check_speed: v_c = 0.5 v_0 on the 1 mm/s grid (with 2 and 5 mm/s: the speeds of every probe).
        stiffness_holds: highest stiffness probed that holds.
        stiffness_breaks: lowest stiffness probed that breaks (inf: held at the ceiling).
        stiffness_reason: termination reason of the first failing episode at ``stiffness_breaks``.
        breaking_delay: the first whole extra delay that breaks (None: held up to the env's maximum).
        delay_reason: termination reason of the first failing episode at ``breaking_delay``.
    """

    nominal_speed: float
    check_speed: float
    stiffness_holds: float
    stiffness_breaks: float
    stiffness_reason: str
    breaking_delay: int | None
    delay_reason: str

    @property
    def breaking_stiffness(self) -> float:
        """The measured critical stiffness: the geometric midpoint of the final bracket (N/m)."""
        return math.sqrt(self.stiffness_holds * self.stiffness_breaks)


def _kwargs(key: Key, speed: float, options: dict[str, Any]) -> tuple[tuple[str, Any], ...]:
    kwargs = {"backend": BACKEND, "tangential_speed": speed, "preview_steps": key.preview_steps, **options}
    if key.preview_steps > 0:
        kwargs["preview_model"] = key.preview_model
    return tuple(sorted(kwargs.items()))


def run_probes(probes: Sequence[tuple[Key, float, dict[str, Any]]]) -> list[tuple[bool, str]]:
    """(every seed completed, the first failure's reason or "") of each (key, speed m/s, env options)."""
    from edgefollow.evaluation.batch import EpisodeRow, run_rows
    from edgefollow.evaluation.controllers import load_controller

    rows = [EpisodeRow(k.task, _kwargs(k, v, o), seed, k.controller) for k, v, o in probes for seed in SEEDS]
    metrics = run_rows(rows, lambda spec, config: load_controller(str(spec), config), static=True)
    if metrics is None:
        raise ValueError("controllers: expected controllers with a batched predict (classical or zoo MLP agents)")
    out = []
    for i in range(len(probes)):
        episodes = metrics[i * len(SEEDS) : (i + 1) * len(SEEDS)]
        reasons = [e.termination_reason for e in episodes if not e.completed]
        out.append((not reasons, reasons[0] if reasons else ""))
    return out


def nominal_speeds(keys: Sequence[Key], grid: SearchGrid = GRID) -> dict[Key, float]:
    """Each key's tolerable speed (m/s) in the nominal env, by the leaderboard's search on :data:`SEEDS`."""

    def evaluate(wave: list[tuple[Key, float]]) -> list[bool]:
        return [ok for ok, _ in run_probes([(k, v, {}) for k, v in wave])]

    results = search_speeds(list(keys), SpeedGrid.from_config(grid), evaluate)
    return {key: result.top_speed for key, result in results.items()}


def check_speed(nominal: float, grid: SearchGrid = GRID) -> float:
    """v_c: ``BREAK_RATIO`` times the nominal speed, rounded up to the search grid (m/s)."""
    steps = math.ceil(BREAK_RATIO * nominal / grid.resolution_m_s - 1.0e-9)
    return round(max(steps, 1) * grid.resolution_m_s, 9)


def holds(conditions: Sequence[tuple[Key, float, dict[str, Any]]]) -> list[tuple[bool, str]]:
    """Whether each (key, v_c, env options) passes 2 mm/s, 5 mm/s and v_c on every seed (and a reason)."""
    speeds = GRID.low_speeds_m_s
    probes = [(k, v, o) for k, vc, o in conditions for v in (*speeds, vc)]
    outcomes = run_probes(probes)
    per = len(speeds) + 1
    out = []
    for i in range(len(conditions)):
        part = outcomes[i * per : (i + 1) * per]
        failed = [reason for ok, reason in part if not ok]
        out.append((not failed, failed[0] if failed else ""))
    return out


def _stiffness(k: float) -> dict[str, Any]:
    return {"stiffness": k, "preview_stiffness": TOTAL_STIFFNESS_N_PER_M}


def stiffness_brackets(checks: dict[Key, float]) -> dict[Key, tuple[float, float, str]]:
    """(holds, breaks, reason at breaks) of every key's bisection in log stiffness (N/m)."""
    state: dict[Key, tuple[float, float, str]] = {}
    top = holds([(key, checks[key], _stiffness(STIFFNESS_CEILING_N_M)) for key in checks])
    for key, (ok, reason) in zip(checks, top, strict=True):
        nominal = TOTAL_STIFFNESS_N_PER_M
        state[key] = (STIFFNESS_CEILING_N_M, math.inf, "") if ok else (nominal, STIFFNESS_CEILING_N_M, reason)
    while True:
        open_keys = [key for key, (lo, hi, _) in state.items() if hi / lo > STIFFNESS_RATIO]
        if not open_keys:
            return state
        mids = {key: math.sqrt(state[key][0] * state[key][1]) for key in open_keys}
        outcomes = holds([(key, checks[key], _stiffness(mids[key])) for key in open_keys])
        for key, (ok, reason) in zip(open_keys, outcomes, strict=True):
            lo, hi, why = state[key]
            state[key] = (mids[key], hi, why) if ok else (lo, mids[key], reason)


def breaking_delays(checks: dict[Key, float]) -> dict[Key, tuple[int | None, str]]:
    """The first whole extra sensor delay (periods) that breaks each key, and the reason (None: none did)."""
    found: dict[Key, tuple[int | None, str]] = {}
    for delay in range(1, MAX_MEASUREMENT_DELAY + 1):
        pending = [key for key in checks if key not in found]
        if not pending:
            break
        outcomes = holds([(key, checks[key], {"measurement_delay": delay}) for key in pending])
        for key, (ok, reason) in zip(pending, outcomes, strict=True):
            if not ok:
                found[key] = (delay, reason)
    return {key: found.get(key, (None, "")) for key in checks}


def measure(keys: Sequence[Key]) -> dict[Key, Breakpoint]:
    """The breakpoints of every key (a key with nominal tolerable speed 0 is left out: nothing to break)."""
    nominal = nominal_speeds(keys)
    checks = {key: check_speed(v) for key, v in nominal.items() if v > 0}
    brackets = stiffness_brackets(checks)
    delays = breaking_delays(checks)
    return {key: Breakpoint(nominal[key], checks[key], *brackets[key], *delays[key]) for key in keys if key in checks}
