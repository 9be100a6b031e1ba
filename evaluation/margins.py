"""Predicted against measured stability margins of every controller, learned ones included (docs/design.md §4).

Prediction. Each controller's local linear model C(z) (force error e in N -> normal command v_n in m/s)
is closed around the env's plant K_t (T/2)(z+1)/(z-1) G(z) z^-d (:mod:`edgefollow.baselines.margins`):

* the classical controllers: their designs, exactly (the same for every task);
* a stateless learned agent: the mean of its Jacobians over the steady-contact steps of a nominal
  episode at ``OPERATING_SPEED_M_S`` on the task (the straight edge, or the arc of Curved;
  :mod:`edgefollow.evaluation.linearize`). How far from linear the policy is over those steps is
  measured twice: the relative spread of its Jacobian's force-error and command taps (``jacobian_spread``,
  the norm of their standard deviation over the norm of their mean) and the spread of the critical
  stiffness predicted from each step's own Jacobian (``kcrit_spread``, (p90 - p10) / median);
* as a check of both: the closed-loop multisine frequency response on the straight edge
  (``fr_check_error``: the largest |C_measured / C_model - 1| over the excited bins from 0.56 Hz up;
  the two lowest bins carry the loop's own slow drift).

Measurement: :mod:`edgefollow.evaluation.breakpoints` (the stiffness to ±5 % by bisection, the delay in
whole periods, model backend, batched).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from edgefollow.baselines.margins import LINEAR_CONTROLLERS, LoopMargins, loop_margins
from edgefollow.envs.observation import ObservationLayout

#: Speed (m/s) of the nominal episode the operating points come from (Yong's trace speed).
OPERATING_SPEED_M_S = 0.020
#: At most this many operating points get their own critical stiffness (``kcrit_spread``).
SPREAD_POINTS = 10
#: The frequency-response check skips this many of the lowest excited bins (slow drift of the loop).
FR_SKIPPED_BINS = 2
#: Periods skipped on a piece by :func:`operating_kcrit` (a fast run's arc is short).
DIAGNOSTIC_TRANSIENT_STEPS = 10
#: The target: predicted within ±25 % of the measured critical stiffness.
STIFFNESS_TOLERANCE = 0.25


@dataclass(frozen=True)
class Prediction:
    """The linear model's margins for one controller on one task, and how linear the controller is there.

    Attributes:
        margins: the loop's margins at the design K_t (None if the linear loop is unstable there).
        operating_points: steady-contact steps averaged (0 for a design).
        jacobian_spread: ||std of the taps|| / ||mean of the taps|| over the operating points.
        kcrit_spread: (p90 - p10) / median of the per-point critical stiffness.
        saturated_fraction: share of operating points whose action is clipped at ±1 (zero Jacobian).
        fr_check_error: max |C_fr / C_model - 1| over the checked bins (straight edge), nan if not run.
    """

    margins: LoopMargins | None
    operating_points: int = 0
    jacobian_spread: float = 0.0
    kcrit_spread: float = 0.0
    saturated_fraction: float = 0.0
    fr_check_error: float = math.nan


def safe_margins(controller: Any) -> LoopMargins | None:
    """:func:`loop_margins`, or None when the linear loop is already unstable at the design K_t."""
    try:
        return loop_margins(controller)
    except ValueError:  # stiffness_limit: not stable at the design stiffness
        return None


def fr_check(policy: Any, layout: ObservationLayout, max_normal_speed: float, model: Any, **env_kwargs: Any) -> float:
    """Largest relative difference between the measured frequency response and the model C(z).

    ``model``: C(z), or a function of the analysed observations returning C(z) (a learned agent's Jacobian
    at the frequency-response run's own operating points).
    """
    from edgefollow.envs.loop import CONTROL_PERIOD_S
    from edgefollow.evaluation.linearize import frequency_response

    omega, measured, seen = frequency_response(policy, layout, max_normal_speed, **env_kwargs)
    model = model(seen) if callable(model) and not hasattr(model, "poles") else model
    predicted = np.array([complex(model(np.exp(1j * w * CONTROL_PERIOD_S))) for w in omega])
    return float(np.max(np.abs(measured / predicted - 1.0)[FR_SKIPPED_BINS:]))


def classical_prediction(name: str, check: bool = True) -> Prediction:
    """The design's margins; ``check``: with the frequency-response check in the env."""
    from edgefollow.baselines.margins import classical_controller
    from edgefollow.baselines.registry import make_controller
    from edgefollow.envs.config import EnvConfig

    model = classical_controller(name)
    error = math.nan
    if check:
        config = EnvConfig.from_kwargs({"backend": "model"})
        policy = make_controller(name, config)
        error = fr_check(
            policy, ObservationLayout(config.preview_steps, config.history), config.max_normal_speed, model
        )
    return Prediction(safe_margins(model), fr_check_error=error)


def learned_prediction(spec: str, task: str, check: bool = True) -> Prediction:
    """The mean Jacobian's margins of the zoo agent ``spec`` on ``task``, its spread, and the check."""
    from edgefollow.agents.catalogue import load_agent
    from edgefollow.baselines.margins import critical_stiffness
    from edgefollow.evaluation.linearize import jacobian_controller, jacobians, learned_actor, nominal_observations

    controller = load_agent(spec)
    actor = learned_actor(controller)
    env_kwargs = {"preview_steps": controller.preview_steps, "history": controller.history}
    if controller.preview_steps > 0:
        env_kwargs["preview_model"] = controller.preview_model
    obs, _ = nominal_observations(controller, task, OPERATING_SPEED_M_S, **env_kwargs)
    rows, actions = jacobians(actor, obs)
    live = np.abs(actions) < 1.0  # a clipped action has a zero Jacobian
    rows = rows[live] if live.any() else rows
    model = jacobian_controller(actor, rows.mean(axis=0))
    sl = actor.layout.slices
    loop_part = np.concatenate([rows[:, sl[k]] for k in ("force_error", "past_force_error", "past_command")], axis=1)
    spread = float(np.linalg.norm(loop_part.std(axis=0)) / np.linalg.norm(loop_part.mean(axis=0)))
    picks = rows[np.linspace(0, len(rows) - 1, min(SPREAD_POINTS, len(rows))).astype(int)]
    kcrit = np.array([_critical_or_zero(critical_stiffness, jacobian_controller(actor, j)) for j in picks])
    p10, p50, p90 = np.percentile(kcrit, [10, 50, 90])
    error = math.nan
    if check and task == "straight":
        fr_kwargs = {"preview_model": controller.preview_model} if controller.preview_steps > 0 else {}

        def local(seen: np.ndarray) -> Any:
            return jacobian_controller(actor, jacobians(actor, seen)[0].mean(axis=0))

        error = fr_check(controller, actor.layout, actor.max_normal_speed, local, **fr_kwargs)
    return Prediction(
        safe_margins(model),
        operating_points=len(obs),
        jacobian_spread=spread,
        kcrit_spread=float((p90 - p10) / p50) if p50 > 0 else math.inf,
        saturated_fraction=float(1.0 - live.mean()),
        fr_check_error=error,
    )


def _critical_or_zero(critical_stiffness: Any, model: Any) -> float:
    try:
        return float(critical_stiffness(model))
    except ValueError:  # unstable at the design stiffness
        return 0.0


def predict(spec: str, task: str, check: bool = True) -> Prediction:
    """The prediction for a classical controller name or a zoo agent spec ("ppo@3") on ``task``."""
    if spec in LINEAR_CONTROLLERS:
        return classical_prediction(spec, check=check and task == "straight")
    return learned_prediction(spec, task, check)


def operating_kcrit(spec: str, task: str, speed: float, stiffness: float) -> tuple[float, float]:
    """The critical stiffness of an agent's mean Jacobian in a run at ``speed`` and ``stiffness``, and its rms.

    The run: ``speed`` in m/s, ``stiffness`` in N/m (the preview at the nominal K_t); the rms force error
    (N) is over the same steady-contact steps.

    At the measured breakpoint's last holding stiffness this is the measurement that explains a miss: a
    critical stiffness above the stiffness the agent runs at means its gain fell at the states of that
    run (larger force errors, another speed), so the linear instability settles into a bounded oscillation.
    """
    from edgefollow.agents.catalogue import load_agent
    from edgefollow.baselines.margins import critical_stiffness
    from edgefollow.envs.loop import TOTAL_STIFFNESS_N_PER_M
    from edgefollow.evaluation.linearize import jacobian_controller, jacobians, learned_actor, nominal_observations

    controller = load_agent(spec)
    actor = learned_actor(controller)
    env_kwargs: dict[str, Any] = {"preview_steps": controller.preview_steps, "history": controller.history}
    if controller.preview_steps > 0:
        env_kwargs["preview_model"] = controller.preview_model
    kwargs = {**env_kwargs, "stiffness": stiffness, "preview_stiffness": TOTAL_STIFFNESS_N_PER_M}
    try:
        obs, _ = nominal_observations(controller, task, speed, transient=DIAGNOSTIC_TRANSIENT_STEPS, **kwargs)
    except ValueError:  # the run never reached steady contact on the piece
        return math.nan, math.nan
    rows, _ = jacobians(actor, obs)
    errors = actor.layout.split(obs)["force_error"][:, 0]
    return _critical_or_zero(critical_stiffness, jacobian_controller(actor, rows.mean(axis=0))), float(
        np.sqrt(np.mean(errors**2))
    )
