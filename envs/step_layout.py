"""The state layout of one edge-following env for the compiled step (:mod:`edgefollow.envs.step_kernel`).

Kept apart from the kernels so that the env can name the fields without importing numba. One env's state
is three float64 arrays: ``state`` (:data:`STATE_SIZE`, the ``S_`` indices; integers such as the piece
index are stored exactly as floats), ``params`` (the episode's constants, the ``P_`` indices) and
``buffers`` (the histories, the preview window and the sensor-delay ring, at :func:`buffer_layout`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from edgefollow.envs.config import EnvConfig

# state[...]: origin (m), tool centre (m), frame normal n, closest contour point (m), the sensor reading
# (N, per axis, after noise and saturation) and its magnitude, the arc length (m) and piece of the closest
# point, v_d (m/s), K_t (N/m), the counters (periods), the noise position, the delay ring's head.
S_ORIGIN_X, S_ORIGIN_Y, S_TOOL_X, S_TOOL_Y, S_FRAME_X, S_FRAME_Y, S_POINT_X, S_POINT_Y = range(8)
S_MEASURED_X, S_MEASURED_Y, S_FORCE, S_ARC, S_HINT, S_SPEED, S_STIFFNESS = range(8, 15)
S_STEPS, S_LOW, S_SATURATED, S_NOISE_AT, S_RING_AT = range(15, 20)
#: The two ArmChannels: per axis p_c(k-1), p_c(k-2), p_c(k-3), p_a(k), p_a(k-1), p_a(k-2), v(k-1).
S_ARM = 20
ARM_SIZE = 7
STATE_SIZE = S_ARM + 2 * ARM_SIZE

# params[...]: T (s), the actuator limit (m/s), the tool radius (m), mu, the noise std (N), the sensor range
# (N), the frame's and contact-loss threshold (N), f_d (N), the preview gain K_t (N/m), the path window
# flag, the force ceiling (N), the contact-loss and saturation counts, the workspace limit radius + margin
# (m), the success arc length (m), the truncation step, N_p, h, the sensor delay (periods).
P_PERIOD, P_MAX_NORMAL_SPEED, P_RADIUS, P_FRICTION, P_NOISE_STD, P_SENSOR_RANGE, P_MIN_FORCE = range(7)
P_BIAS, P_GAIN, P_PATH, P_CEILING, P_LOSS_STEPS, P_SATURATION_STEPS, P_AWAY, P_SUCCESS_ARC = range(7, 15)
P_MAX_STEPS, P_PREVIEW, P_HISTORY, P_DELAY = range(15, 19)
PARAMS_SIZE = 19

#: Termination codes of :func:`edgefollow.envs.step_kernel.finish` (0: none), in the order the checks run.
REASONS = ("", "success", "excessive_force", "contact_loss", "saturation", "workspace")


def buffer_layout(preview_steps: int, history: int, delay: int) -> tuple[int, int, int, int, int]:
    """Offsets into ``buffers``: (errors, commands, preview, ring, size); the ring holds delay + 1 readings."""
    errors, commands = 0, history + 1
    preview = commands + history
    ring = preview + preview_steps
    return errors, commands, preview, ring, ring + 3 * (delay + 1)


def params_of(cfg: EnvConfig, success_arc_m: float = 0.0, max_steps: int = 0) -> np.ndarray:
    """The ``params`` array of an episode of ``cfg`` (the success arc length in m and the period limit given)."""
    params = np.zeros(PARAMS_SIZE)
    for index, value in (
        (P_PERIOD, cfg.period),
        (P_MAX_NORMAL_SPEED, cfg.max_normal_speed),
        (P_RADIUS, cfg.tool_radius),
        (P_FRICTION, cfg.friction),
        (P_NOISE_STD, cfg.force_noise_std),
        (P_SENSOR_RANGE, cfg.sensor_range),
        (P_MIN_FORCE, cfg.min_force),
        (P_BIAS, cfg.bias_force),
        (P_GAIN, cfg.preview_gain),
        (P_PATH, float(cfg.preview_model == "path")),
        (P_CEILING, cfg.force_ceiling),
        (P_LOSS_STEPS, cfg.contact_loss_steps),
        (P_SATURATION_STEPS, cfg.saturation_steps),
        (P_AWAY, cfg.tool_radius + cfg.workspace_margin),
        (P_SUCCESS_ARC, success_arc_m),
        (P_MAX_STEPS, max_steps),
        (P_PREVIEW, cfg.preview_steps),
        (P_HISTORY, cfg.history),
        (P_DELAY, cfg.measurement_delay),
    ):
        params[index] = value
    return params
