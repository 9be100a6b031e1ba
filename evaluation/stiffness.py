"""Environment-stiffness robustness study (Kazerooni §5-8, docs/design.md §4): bounds vs simulation.

Every controller is designed for Yong's K_t = 13,850 N/m; the environment's total stiffness E is swept
from soft to rigid (the preview keeps its nominal scale K_t, ``preview_stiffness``, as a real look-ahead
would). Two results per (controller, E):

* the **prediction** of the linear theory: for the paper's controllers the loop gain is proportional
  to E, so the loop is stable for a gain scale c below the gain margin GM(E) of
  ``-C(z) E (T/2)(z+1)/(z-1) G(z)`` (:func:`edgefollow.baselines.commands.stability_report`); for the
  compliance controller the exact root-locus limit of Kazerooni's characteristic equation
  1 + E G'(z) c H(z) = 0 and the sufficient small-gain bound (27) |c h G'| < 1/E;
* the **simulation**: whether the controller completes the straight edge at 20 mm/s on every seed (an
  unstable loop diverges into contact loss, excessive force or saturation). The tolerable speed against
  the stiffness is the ``stiffness`` axis of the robustness suite (:mod:`edgefollow.evaluation.robustness`,
  the same grid), not a second copy here.

The stability map repeats the simulation for gain scales c (the controller's output scaled by c; for
the compliance controller h itself) and marks where the exact and the sufficient bounds lie.
Learned controllers have no linear model: only their simulation is reported (``ppo`` trained at
13,850 N/m, ``ppo_stiffness`` with the stiffness drawn per episode).
"""

from __future__ import annotations

import pickle
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np
from edgefollow.baselines.policies import batch_identity, is_stateless
from edgefollow.envs.loop import TOTAL_STIFFNESS_N_PER_M

#: Environment stiffnesses of the sweep (N/m), soft to rigid.
STIFFNESS_GRID_N_M = (1000.0, 2000.0, 5000.0, 13850.0, 30000.0, 43000.0, 60000.0, 100000.0, 200000.0)
#: Gain scales c of the stability map (dimensionless).
GAIN_SCALES = (0.25, 0.5, 1.0, 1.5, 2.0, 3.0, 4.0)
STUDY_CONTROLLERS = ("standard", "fep", "fdp", "compliance", "mpc", "ppo", "ppo_stiffness")
MAP_CONTROLLERS = ("standard", "fdp", "compliance")
LINEAR_CONTROLLERS = ("standard", "fep", "fdp", "fep_nopreview", "fdp_nopreview")
STUDY_SPEED_M_S = 0.020  # m/s, the speed of the stability check (Yong's trace speed)
STUDY_SEEDS = (0, 1, 2)
STUDY_BACKEND = "model"  # the loop's stability does not depend on the arm model (docs/protocol.md)


@dataclass(frozen=True)
class Prediction:
    """Linear-theory limits on the gain scale c at one stiffness (None where no linear model exists)."""

    exact: float | None  # c below which the closed loop is stable (gain margin / root locus)
    sufficient: float | None  # c satisfying Kazerooni's small-gain bound (27) (compliance only)


def predict(controller: str, stiffness: float) -> Prediction:
    """The linear prediction for ``controller`` at environment stiffness ``stiffness`` (N/m)."""
    import control
    from edgefollow.baselines.commands import arm_tf, feedback_controller, integrator_tf

    if controller in LINEAR_CONTROLLERS:
        # The loop gain is proportional to E: GM(E) = GM(E0) E0 / E, with GM taken at the stable nominal
        # loop (python-control's margin of an unstable loop may report another crossover).
        nominal = -feedback_controller(controller) * integrator_tf() * arm_tf() * TOTAL_STIFFNESS_N_PER_M
        return Prediction(float(control.margin(nominal)[0]) * TOTAL_STIFFNESS_N_PER_M / stiffness, None)
    if controller == "compliance":
        return _compliance_prediction(stiffness)
    return Prediction(None, None)


def _compliance_prediction(stiffness: float) -> Prediction:
    """Exact scale limit (closed-loop poles of c H(z)) and the (27) limit for the default design."""
    import control
    from edgefollow.baselines.compliance import (
        BOUND_FRACTION,
        INTEGRAL_TIME_S,
        compliance_bounds,
        compliance_compensator,
        positioning_system,
    )
    from edgefollow.baselines.plants import CONTROL_PERIOD_S
    from edgefollow.baselines.stability import closed_loop_poles
    from scipy.optimize import brentq

    h = BOUND_FRACTION * compliance_bounds(TOTAL_STIFFNESS_N_PER_M)[0]
    plant, zero = positioning_system(), control.tf([0.0], [1.0], CONTROL_PERIOD_S)

    def margin(scale: float) -> float:
        poles = closed_loop_poles(plant, zero, stiffness, compliance_compensator(scale * h, INTEGRAL_TIME_S))
        return float(np.max(np.abs(poles)) - 1.0)

    scales = np.geomspace(1e-3, 1e3, 200)
    unstable = [s for s in scales if margin(s) >= 0.0]
    exact = float(brentq(margin, scales[scales < unstable[0]][-1], unstable[0])) if unstable else np.inf
    return Prediction(exact, compliance_bounds(stiffness)[0] / h)


class ScaledPolicy:
    """A policy whose normal velocity command is multiplied by ``scale`` (the loop gain scale c)."""

    def __init__(self, policy: Any, scale: float) -> None:
        self.policy, self.scale = policy, scale

    def predict(self, observation: Any, state: Any = None, episode_start: Any = None, deterministic: bool = True):
        """The wrapped policy's action times ``scale``, clipped to the action space."""
        action, state = self.policy.predict(observation, state, episode_start, deterministic)
        return np.clip(np.asarray(action) * self.scale, -1.0, 1.0).astype(np.float32), state

    @property
    def acts_on_batches(self) -> bool:
        """As the wrapped policy (the scaling is row by row)."""
        return bool(getattr(self.policy, "acts_on_batches", False))

    @property
    def stateless(self) -> bool:
        """As the wrapped policy."""
        return is_stateless(self.policy)

    def batch_identity(self) -> bytes:
        """The wrapped policy's, with the scale."""
        return pickle.dumps(("scaled", self.scale, batch_identity(self.policy)))


def make_policy(controller: str, env: gym.Env, scale: float = 1.0) -> Any:
    """The controller for ``env``, its gain scaled by ``scale`` (compliance: h itself)."""
    from edgefollow.evaluation.controllers import load_controller

    if controller == "compliance" and scale != 1.0:
        from edgefollow.baselines.compliance import BOUND_FRACTION, ComplianceController

        return ComplianceController(env, bound_fraction=scale * BOUND_FRACTION, check_stability=False)
    policy = load_controller(controller, env)
    return policy if scale == 1.0 else ScaledPolicy(policy, scale)


def completes(
    controller: str, stiffness: float, speed: float, seeds: tuple[int, ...], scale: float = 1.0, task: str = "straight"
) -> tuple[bool, float]:
    """Whether the controller completes ``task`` on every seed, and the mean rms force error (N)."""
    from edgefollow.envs import ENV_ID_OF_TASK
    from edgefollow.evaluation.runner import run_episode

    env = gym.make(
        ENV_ID_OF_TASK[task],
        backend=STUDY_BACKEND,
        tangential_speed=speed,
        stiffness=stiffness,
        preview_stiffness=TOTAL_STIFFNESS_N_PER_M,
        disable_env_checker=True,
    )
    try:
        policy = make_policy(controller, env, scale)
        episodes = [run_episode(env, policy, seed) for seed in seeds]
    finally:
        env.close()
    return all(e.completed for e in episodes), float(np.mean([e.rms_force_error for e in episodes]))


#: A simulated point: (controller, stiffness N/m, speed m/s, seeds, gain scale, task).
Point = tuple[str, float, float, tuple[int, ...], float, str]


def completes_all(points: list[Point], batch: bool = True) -> list[tuple[bool, float]]:
    """:func:`completes` of every point; ``batch``: each controller's points as batched episodes.

    The batched rows (:func:`edgefollow.evaluation.batch.run_rows`) give the single envs' episodes; a
    controller without a batched ``predict`` runs :func:`completes` point by point.
    """
    out: dict[int, tuple[bool, float]] = {}
    by_controller: dict[str, list[int]] = {}
    for index, point in enumerate(points):
        by_controller.setdefault(point[0], []).append(index)
    for controller, indices in by_controller.items():
        episodes = _batched_points(controller, [points[i] for i in indices]) if batch else None
        for i, result in zip(indices, episodes or [completes(*points[i]) for i in indices], strict=True):
            out[i] = result
    return [out[i] for i in range(len(points))]


def _batched_points(controller: str, points: list[Point]) -> list[tuple[bool, float]] | None:
    """The points of one controller in batched rows (None: its controller has no batched ``predict``)."""
    from edgefollow.evaluation.batch import EpisodeRow, run_rows

    rows = [
        EpisodeRow(task, _study_kwargs(stiffness, speed), seed, scale)
        for _, stiffness, speed, seeds, scale, task in points
        for seed in seeds
    ]
    metrics = run_rows(rows, lambda scale, env: make_policy(controller, env, float(scale)))
    if metrics is None:
        return None
    results, at = [], 0
    for point in points:
        episodes = metrics[at : at + len(point[3])]
        at += len(point[3])
        results.append((all(e.completed for e in episodes), float(np.mean([e.rms_force_error for e in episodes]))))
    return results


def _study_kwargs(stiffness: float, speed: float) -> tuple[tuple[str, Any], ...]:
    """The env kwargs of :func:`completes` (the preview at its nominal scale)."""
    return (
        ("backend", STUDY_BACKEND),
        ("tangential_speed", speed),
        ("stiffness", stiffness),
        ("preview_stiffness", TOTAL_STIFFNESS_N_PER_M),
    )
