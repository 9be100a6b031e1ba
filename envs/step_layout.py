"""The named, typed state of one edge-following env for the compiled step (:mod:`edgefollow.envs.step_kernel`).

Kept apart from the kernels so that the envs can name the fields without importing numba. One env's
state is two NumPy records and one float64 array:

- ``state`` (:data:`STATE`, fields :data:`STATE_FIELDS`): what changes every period;
- ``params`` (:data:`PARAMS`, fields :data:`PARAMS_FIELDS`): the episode's constants;
- ``buffers``: the histories, the preview window and the sensor-delay ring, at :func:`buffer_layout`
  (their lengths depend on the config, so they are not record fields).

numba reads a record field as a load at a constant offset, as it read the former arrays' constant indices;
integers (the piece, the counters, N_p, h, the delay) are int64 fields, flags booleans. One period's
results are a :class:`StepResult`; its termination code a :class:`Termination`. The reward constants live
here too: the kernels compile them in, and the envs name them in ``info``.
"""

from __future__ import annotations

import enum
import typing
from collections.abc import Callable
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np

if TYPE_CHECKING:
    from edgefollow.envs.config import EnvConfig

#: Reward weights (dimensionless, sum 1) and the force-error scale (N) of the regulation term.
REWARD_FORCE_WEIGHT = 0.9
REWARD_EFFORT_WEIGHT = 0.1
REWARD_FORCE_SCALE_N = 2.0
#: The two ArmChannels' slots per axis: p_c(k-1), p_c(k-2), p_c(k-3), p_a(k), p_a(k-1), p_a(k-2), v(k-1).
ARM_SIZE = 7


class Field(NamedTuple):
    """One field of a record: its name, NumPy type, shape (() for a scalar) and meaning (with its unit)."""

    name: str
    dtype: type
    shape: tuple[int, ...]
    doc: str


STATE_FIELDS = (
    Field("origin", np.float64, (2,), "the tool target's integration origin (m), the start position"),
    Field("tool", np.float64, (2,), "the tool centre (m)"),
    Field("frame", np.float64, (2,), "the constraint-frame normal n (unit)"),
    Field("point", np.float64, (2,), "the closest contour point (m)"),
    Field("measured", np.float64, (2,), "the sensor reading after noise and saturation (N, per axis)"),
    Field("force", np.float64, (), "the magnitude of the sensor reading (N)"),
    Field("arc", np.float64, (), "the arc length of the closest point (m)"),
    Field("hint", np.int64, (), "the contour piece of the closest point"),
    Field("speed", np.float64, (), "the tangential speed v_d (m/s)"),
    Field("stiffness", np.float64, (), "the total contact stiffness K_t (N/m)"),
    Field("steps", np.int64, (), "periods stepped in the episode"),
    Field("low", np.int64, (), "consecutive periods below min_force"),
    Field("saturated", np.int64, (), "consecutive periods with |a| = 1"),
    Field("noise_at", np.int64, (), "the next unread draw of the noise block"),
    Field("ring_at", np.int64, (), "the head of the sensor-delay ring"),
    Field("arm", np.float64, (2, ARM_SIZE), "per axis the ArmChannel's slots (ARM_SIZE): m, m, m, m, m, m, m/s"),
)


class ParamsField(NamedTuple):
    """A :class:`Field` of ``params`` and how an :class:`EnvConfig` gives it (None: set per episode)."""

    field: Field
    of: Callable[[EnvConfig], Any] | None


PARAMS_FIELDS = (
    ParamsField(Field("period", np.float64, (), "the control period T (s)"), lambda c: c.period),
    ParamsField(Field("max_normal_speed", np.float64, (), "the actuator limit (m/s)"), lambda c: c.max_normal_speed),
    ParamsField(Field("tool_radius", np.float64, (), "the tool radius (m)"), lambda c: c.tool_radius),
    ParamsField(Field("friction", np.float64, (), "the friction coefficient mu"), lambda c: c.friction),
    ParamsField(Field("force_noise_std", np.float64, (), "the sensor noise std (N)"), lambda c: c.force_noise_std),
    ParamsField(Field("sensor_range", np.float64, (), "the sensor's range (N)"), lambda c: c.sensor_range),
    ParamsField(Field("min_force", np.float64, (), "the frame and contact-loss threshold (N)"), lambda c: c.min_force),
    ParamsField(Field("bias_force", np.float64, (), "the bias force f_d (N)"), lambda c: c.bias_force),
    ParamsField(Field("preview_gain", np.float64, (), "the preview gain K_t (N/m)"), lambda c: c.preview_gain),
    ParamsField(Field("path_preview", np.bool_, (), "the path preview window"), lambda c: c.preview_model == "path"),
    ParamsField(Field("force_ceiling", np.float64, (), "the excessive-force threshold (N)"), lambda c: c.force_ceiling),
    ParamsField(Field("contact_loss_steps", np.int64, (), "the contact-loss count"), lambda c: c.contact_loss_steps),
    ParamsField(Field("saturation_steps", np.int64, (), "the saturation count"), lambda c: c.saturation_steps),
    ParamsField(
        Field("workspace_limit", np.float64, (), "the workspace limit: tool radius + margin (m)"),
        lambda c: c.tool_radius + c.workspace_margin,
    ),
    ParamsField(Field("success_arc", np.float64, (), "the arc length of success (m)"), None),
    ParamsField(Field("max_steps", np.int64, (), "the truncation period"), None),
    ParamsField(Field("preview_steps", np.int64, (), "N_p, the preview steps"), lambda c: c.preview_steps),
    ParamsField(Field("history", np.int64, (), "h, the history length"), lambda c: c.history),
    ParamsField(Field("measurement_delay", np.int64, (), "the sensor delay (periods)"), lambda c: c.measurement_delay),
)


def record_dtype(fields: tuple[Field, ...]) -> np.dtype:
    """The NumPy record dtype of ``fields`` (packed, in their order)."""
    return np.dtype([(f.name, f.dtype, f.shape) for f in fields], align=True)


#: One env's state record (:data:`STATE_FIELDS`).
STATE = record_dtype(STATE_FIELDS)
#: One episode's constants (:data:`PARAMS_FIELDS`).
PARAMS = record_dtype(tuple(p.field for p in PARAMS_FIELDS))


class Termination(enum.IntEnum):
    """Why an episode ended, in the order the checks run; a member's name is ``info["termination_reason"]``.

    ``none`` (0): not terminated, whose reason is the empty string.
    """

    none = 0
    success = 1
    excessive_force = 2
    contact_loss = 3
    saturation = 4
    workspace = 5


#: ``info["termination_reason"]`` by :class:`Termination` code.
REASONS = tuple("" if code is Termination.none else code.name for code in Termination)


class StepResult(NamedTuple):
    """One period's results (returned by the step kernels)."""

    reward_force: float
    reward_effort: float
    code: int  # a Termination
    truncated: bool
    force: float  # the sensed |F| (N)
    v_n: float  # the normal velocity command (m/s)
    arc: float  # the arc length (m)
    x: float  # the tool centre (m)
    y: float


#: :class:`StepResult` as a record (the batched step's results, one per env).
STEP_RESULT = np.dtype([(name, np.dtype(kind)) for name, kind in typing.get_type_hints(StepResult).items()], align=True)


def buffer_layout(preview_steps: int, history: int, delay: int) -> tuple[int, int, int, int, int]:
    """Offsets into ``buffers``: (errors, commands, preview, ring, size); the ring holds delay + 1 readings."""
    errors, commands = 0, history + 1
    preview = commands + history
    ring = preview + preview_steps
    return errors, commands, preview, ring, ring + 3 * (delay + 1)


def params_of(cfg: EnvConfig, rows: int = 1) -> np.ndarray:
    """``rows`` :data:`PARAMS` records of ``cfg`` (``success_arc`` and ``max_steps`` 0: set per episode)."""
    params = np.zeros(rows, dtype=PARAMS)
    for p in PARAMS_FIELDS:
        if p.of is not None:
            params[p.field.name] = p.of(cfg)
    return params


class Work(NamedTuple):
    """One env's work arrays the step kernels write (float64; rows of the batched arrays in the batched backend).

    Attributes:
        buffers: the histories, preview window and delay ring (:func:`buffer_layout`).
        noise: standard normal draws, read from ``state.noise_at`` on, two per sensor reading.
        scratch: a contact query's feature rows (:func:`edgefollow.envs.kernels.scratch`).
    """

    buffers: np.ndarray
    noise: np.ndarray
    scratch: np.ndarray
