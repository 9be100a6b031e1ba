"""One edge-following episode for both backends: its time limit, start, approach and ``info``.

:class:`~edgefollow.envs.edge_env.EdgeFollowEnv` (one env) and
:class:`~edgefollow.envs.batched.BatchedEdgeModel` (n envs) start and report their episodes through these
functions, on the record arrays of :mod:`edgefollow.envs.step_layout` (one row per env, one row for the
single env); the compiled period itself is :mod:`edgefollow.envs.step_kernel`. numba-free.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np
from edgefollow.envs.step_layout import REASONS, Termination

if TYPE_CHECKING:
    from edgefollow.envs.config import EnvConfig, EpisodeDraw
    from edgefollow.envs.contours import Contour

#: The tool starts this far (m) along the contour and succeeds this far before its end.
START_OFFSET_M = 0.005
END_MARGIN_M = 0.005
#: Extra time (s) beyond twice the nominal traversal time before truncation.
EXTRA_TIME_S = 2.0
#: ``info["termination_reason"]`` by termination code, indexable by an array of codes (a batch's).
REASON_NAMES = np.array(REASONS, dtype=object)
_SUCCESS = int(Termination.success)


class Start(NamedTuple):
    """Where episodes start: per env the contour point, outward normal and piece ``START_OFFSET_M`` along it.

    Attributes:
        point: (m, 2) the start point (m).
        normal: (m, 2) the outward edge normal there (unit).
        hint: (m,) the contour piece of the start point.
        length: (m,) the contour's length (m).
    """

    point: np.ndarray
    normal: np.ndarray
    hint: np.ndarray
    length: np.ndarray

    @classmethod
    def of(cls, contour: Contour) -> Start:
        """The start on ``contour`` (one row)."""
        return cls(
            np.array([contour.point(START_OFFSET_M)]),
            np.array([contour.normal(START_OFFSET_M)]),
            np.array([contour.index(START_OFFSET_M)]),
            np.array([contour.length]),
        )


def period_limit(config: EnvConfig, length_m: np.ndarray, speed_m_s: np.ndarray) -> np.ndarray:
    """The truncation period per env: ``max_episode_steps``, or twice the traversal time plus ``EXTRA_TIME_S``."""
    if config.max_episode_steps:
        return np.full(np.shape(speed_m_s), config.max_episode_steps, dtype=np.int64)
    return traversal_limit(length_m, speed_m_s, config.period).astype(np.int64)


# The start's formulas, on arrays (:func:`place`) or on one env's floats (compiled, the batched quick reset:
# edgefollow.envs.quick_reset), with the same arithmetic.
def traversal_limit(length_m: Any, speed_m_s: Any, period_s: float) -> Any:
    """The periods (rounded up, as floats) of twice the traversal time of ``length_m`` plus ``EXTRA_TIME_S``."""
    return np.ceil((2.0 * length_m / speed_m_s + EXTRA_TIME_S) / period_s)


def contact_gap(bias_force: Any, stiffness: Any) -> Any:
    """The gap (m, negative) of a start in contact at the bias force: the edge pressed in by f_d / K_t."""
    return -bias_force / stiffness


def start_origin(point: Any, normal: Any, offset: Any) -> Any:
    """The tool centre (m) ``offset`` (m) off the contour ``point`` along the outward ``normal``."""
    return point + normal * offset


def place(config: EnvConfig, state: np.ndarray, params: np.ndarray, start: Start, draw: EpisodeDraw) -> np.ndarray:
    """Start the episodes of the rows of ``state`` and ``params`` (record arrays); returns the origins (m, 2) m.

    The tool is at rest at ``start``, in contact at the bias force (``start="contact"``: the gap -f_d / K_t)
    or ``approach_distance`` off the edge; ``draw`` holds the episodes' draws (:meth:`EnvConfig.draw`), an
    array per field with one entry per row. The counters and the arm start at zero; ``params`` gets the
    episode's draws (friction, sensor noise, bias force and its excessive-force threshold, sensor delay),
    success arc length and period limit.
    """
    speed, stiffness, bias = draw.tangential_speed, draw.stiffness, draw.bias_force
    gap = contact_gap(bias, stiffness) if config.start == "contact" else np.full(len(state), config.approach_distance)
    origin = start_origin(start.point, start.normal, (config.tool_radius + gap)[:, None])
    state[:] = 0
    state["origin"], state["tool"], state["frame"], state["point"] = origin, origin, start.normal, start.point
    state["arc"], state["hint"], state["speed"], state["stiffness"] = START_OFFSET_M, start.hint, speed, stiffness
    params["friction"], params["force_noise_std"] = draw.friction, draw.force_noise_std
    params["measurement_delay"] = draw.measurement_delay
    params["bias_force"], params["force_ceiling"] = bias, config.ceiling_of(bias)
    params["success_arc"] = start.length - END_MARGIN_M
    params["max_steps"] = period_limit(config, start.length, speed)
    return origin


def approach(
    config: EnvConfig,
    state: np.ndarray,
    rows: np.ndarray,
    advance: Callable[[np.ndarray, np.ndarray], None],
    settle: Callable[[np.ndarray], None],
) -> None:
    """Yong §2.1 for the envs ``rows`` of ``state``: along the edge normal until the contact-force threshold.

    ``advance(rows, velocity)`` moves those envs one period under the Cartesian velocity (m/s, one row
    each) and senses; ``settle(rows)`` sets the frame of those that reached ``approach_force``, which stop.
    """
    velocity = -config.approach_speed * state["frame"][rows]
    limit = int(math.ceil(3.0 * config.approach_distance / config.approach_speed / config.period))
    for _ in range(limit):
        advance(rows, velocity)
        done = state["force"][rows] >= config.approach_force
        settle(rows[done])
        rows, velocity = rows[~done], velocity[~done]
        if len(rows) == 0:
            return
    raise RuntimeError(f"approach: no contact within {limit} periods; check approach_distance/approach_speed")


def info(
    force: Any,
    v_n: Any,
    arc: Any,
    tool: Any,
    code: Any,
    draw: EpisodeDraw,
    reward_force: Any = None,
    reward_effort: Any = None,
) -> dict[str, Any]:
    """The ``info`` of a period, of one env (floats; ``code`` an int) or of a batch (arrays, one entry per env).

    ``force``: the sensed |F| (N); ``v_n``: the normal velocity command (m/s); ``arc``: the arc length (m);
    ``tool``: the tool centre (m), an (x, y) pair or (n, 2); ``code``: the :class:`Termination` code;
    ``draw``: the episode's :class:`~edgefollow.envs.config.EpisodeDraw` (v_d m/s, K_t N/m, mu, noise std N,
    f_d N, delay periods; per env in a batch); the reward terms of a step (a reset has none). Explicit
    values rather than a :class:`~edgefollow.envs.step_layout.StepResult`: naming the single env's period is a
    noticeable part of its step (see :meth:`EdgeFollowEnv.step`); one dict literal, as inserting the reward terms
    afterwards would resize it.
    """
    speed, stiffness, friction, noise_std, bias_force, delay = draw
    found = {
        "contact_force": force,
        "force_error": force - bias_force,
        "normal_velocity_command": v_n,
        "arc_length": arc,
        "tangential_speed": speed,
        "stiffness": stiffness,
        "friction": friction,
        "force_noise_std": noise_std,
        "bias_force": bias_force,
        "measurement_delay": delay,
        "tool_position": tool,
        "is_success": code == _SUCCESS,
        "termination_reason": REASONS[code] if type(code) is int else REASON_NAMES[code],
        "reward_force": reward_force,
        "reward_effort": reward_effort,
    }
    if reward_force is None:
        del found["reward_force"], found["reward_effort"]
    return found
