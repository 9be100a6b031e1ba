"""One control period of the edge-following loop, compiled (numba): the step every backend shares.

:class:`~edgefollow.envs.edge_env.EdgeFollowEnv` (both backends) and
:class:`~edgefollow.envs.batched.BatchedEdgeModel` (one env per ``numba.prange`` iteration) run these
functions; they are the loop of docs/design.md §1 written once:

1. :func:`command`: the normal velocity command v_n = a * max_normal_speed and the Cartesian command
   ``v = -v_n n + v_d t`` in the force-estimated frame (t = rot90(n), Yong §2.2), through the Tustin
   integrator and G(z) of Yong eq. (15) on each axis (:class:`~edgefollow.envs.loop.ArmChannel`): the
   tool-tip target.
2. The backend moves the tool: on the model backend (:func:`model_step`) the tool is exactly at the target
   and the contact law of :mod:`edgefollow.envs.kernels` is evaluated there at the period's mean velocity;
   PyBullet simulates the arm and calls the law at every substep (:func:`substep_force`).
3. :func:`sense`: the closest contour point and the wrist sensor (noise, saturation); then :func:`finish`:
   the sensor delay, the constraint frame n = F/|F|, the histories, the preview window (Yong eq. 2), the
   observation, the termination checks and the reward terms, returned as a
   :class:`~edgefollow.envs.step_layout.StepResult`.

One env is ``state`` and ``params``, records of :mod:`edgefollow.envs.step_layout` (``STATE``, ``PARAMS``),
its :class:`~edgefollow.envs.step_layout.Work` arrays and the read-only
:class:`~edgefollow.envs.kernels.ContourArrays` of its contour. The batched backend holds (n,) record
arrays and passes ``state[i]``. An env held in Python passes its records as one-row arrays to the per-step
entries :func:`model_step_row`, :func:`command_row` and :func:`backend_finish_row`: numba unboxes a
one-row array several times faster than a record scalar (``numpy.void``). These entries return the
:class:`~edgefollow.envs.step_layout.StepResult` as a plain tuple in its field order (the one flat result):
numba boxes a NamedTuple by calling its class, several times slower than a tuple, and naming it in Python
is a noticeable part of the env's step (``EdgeFollowEnv.step``;
docs/performance.md#design-measurements-behind-the-code).

Exactness: every operation is the one of the Python step this module replaced (the env's step before it was
compiled), in its order (``x ** 2`` as :func:`~kernels.py_square`, ``math.hypot`` as :func:`~kernels.py_hypot`,
``min``/``max`` as :func:`~kernels.py_min`/``py_max``); no ``fastmath``. ``tests/test_kernel_hashes.py``
holds the trace hashes recorded before the kernels existed; :class:`~edgefollow.envs.loop.ArmChannel` and
:func:`~edgefollow.envs.loop.constraint_frame` stay as the references :func:`arm` and :func:`update_frame`
are tested against (``tests/test_kernels.py``).
"""

from __future__ import annotations

import math
from typing import Any

import numba
import numpy as np
from edgefollow.envs import kernels as k
from edgefollow.envs.jit import machine_code, njit, njit_parallel
from edgefollow.envs.kernels import ContourArrays, PooledContours
from edgefollow.envs.loop import ARM_FEEDBACK_COEFFICIENTS, ARM_GAIN, ARM_NUMERATOR_COEFFICIENTS
from edgefollow.envs.observation import FORCE_BOUND_N
from edgefollow.envs.step_layout import (
    PARAMS,
    REWARD_EFFORT_WEIGHT,
    REWARD_FORCE_SCALE_N,
    REWARD_FORCE_WEIGHT,
    STATE,
    StepResult,
    Termination,
    Work,
)
from edgefollow.envs.step_layout import buffer_layout as buffer_layout_py

buffer_layout = njit(buffer_layout_py)
#: Termination codes as the kernels return them (plain integers; ``Termination(code)`` names them).
_NONE, _SUCCESS, _EXCESSIVE_FORCE = int(Termination.none), int(Termination.success), int(Termination.excessive_force)
_CONTACT_LOSS, _SATURATION, _WORKSPACE = (
    int(Termination.contact_loss),
    int(Termination.saturation),
    int(Termination.workspace),
)


@njit
def error(params: Any, force: float) -> float:
    """The observed force error e = f - f_d (N), saturated at +- FORCE_BOUND_N."""
    return k.py_min(k.py_max(force - params.bias_force, -FORCE_BOUND_N), FORCE_BOUND_N)


@njit
def command(state: Any, params: Any, a: float) -> tuple[float, float, float]:
    """Step 1: ``(target_x, target_y, v_n)``: the tool target (m) after this period's command a in [-1, 1]."""
    v_n = a * params.max_normal_speed
    nx, ny = state.frame[0], state.frame[1]
    tx, ty = -ny, nx  # t = rot90(n), Yong §2.2
    speed = state.speed
    x, y = target(state, params, -v_n * nx + speed * tx, -v_n * ny + speed * ty)  # docs/design.md §1 step 3
    return x, y, v_n


@njit
def target(state: Any, params: Any, vx: float, vy: float) -> tuple[float, float]:
    """The tool target (m) at the end of the period under the Cartesian velocity command (vx, vy) m/s."""
    period = params.period
    return state.origin[0] + arm(state, 0, vx, period), state.origin[1] + arm(state, 1, vy, period)


@njit
def arm(state: Any, axis: int, v: float, period: float) -> float:
    """:meth:`ArmChannel.step` of ``axis``: the Tustin integrator, then G(z) (Yong eq. 15); returns p_a(k+1)."""
    slots = state.arm[axis]
    pc0, pc1, pa0, pa1, pa2, v_prev = slots[0], slots[1], slots[3], slots[4], slots[5], slots[6]
    pc = pc0 + 0.5 * period * (v + v_prev)  # Tustin: p_c(k)
    a, b = ARM_FEEDBACK_COEFFICIENTS, ARM_NUMERATOR_COEFFICIENTS  # A1..A3 and (1, B2, B3) of eq. (15)
    pa = a[0] * pa0 + a[1] * pa1 + a[2] * pa2 + ARM_GAIN * (b[0] * pc + b[1] * pc0 + b[2] * pc1)
    slots[2], slots[1], slots[0] = pc1, pc0, pc
    slots[5], slots[4], slots[3] = pa1, pa0, pa
    slots[6] = v
    return pa


@njit
def model_contact(
    contour: ContourArrays, state: Any, params: Any, x: float, y: float, scratch: np.ndarray
) -> tuple[float, float, int]:
    """The model backend: ``(fx, fy, count)``, the contact force (N) on the tool moved to (x, y) m.

    The force is :func:`~edgefollow.envs.kernels.contact_force` at the tool's mean velocity over the period;
    ``count``: the number of its contact features, left in ``scratch``.
    """
    period = params.period
    vx, vy = (x - state.tool[0]) / period, (y - state.tool[1]) / period
    count = k.contact_features(contour.pieces, contour.vertices, x, y, state.hint, params.tool_radius, scratch)
    fx, fy, _ = k.feature_force(scratch, count, vx, vy, state.stiffness, params.friction)  # = kernels.contact_force
    return fx, fy, count


@njit
def sense(
    contour: ContourArrays, state: Any, params: Any, noise: np.ndarray, x: float, y: float, fx: float, fy: float
) -> float:
    """The tool is at (x, y) m feeling (fx, fy) N: locate it on the contour, read the sensor; returns |F| (N)."""
    state.tool[0], state.tool[1] = x, y
    s, hint, px, py = k.closest_point(contour.pieces, contour.starts, x, y, state.hint)
    state.arc, state.hint, state.point[0], state.point[1] = s, hint, px, py
    return read_sensor(state, params, noise, fx, fy)


@njit
def read_sensor(state: Any, params: Any, noise: np.ndarray, fx: float, fy: float) -> float:
    """The wrist sensor: noise (two draws from ``noise``), per-axis saturation; stores and returns the magnitude."""
    std = params.force_noise_std
    if std > 0.0:
        at = state.noise_at
        fx += std * noise[at]
        fy += std * noise[at + 1]
        state.noise_at = at + 2
    lim = params.sensor_range
    mx, my = k.py_min(k.py_max(fx, -lim), lim), k.py_min(k.py_max(fy, -lim), lim)
    state.measured[0], state.measured[1] = mx, my
    force = k.py_hypot(mx, my)
    state.force = force
    return force


@njit
def update_frame(state: Any, params: Any, fx: float, fy: float) -> None:
    """:func:`~edgefollow.envs.loop.constraint_frame`: n = F/|F| (Yong §2.2), kept when |F| < min_force."""
    f = k.py_hypot(fx, fy)
    if not f < params.min_force:
        state.frame[0], state.frame[1] = fx / f, fy / f


@njit
def delayed(state: Any, params: Any, buffers: np.ndarray) -> tuple[float, float, float]:
    """The reading the controller sees, ``measurement_delay`` periods old: ``(fx, fy, |F|)``."""
    depth = params.measurement_delay + 1
    if depth == 1:
        return state.measured[0], state.measured[1], state.force
    ring = buffer_layout(params.preview_steps, params.history, depth - 1)[3]
    head = state.ring_at
    at = ring + 3 * head
    buffers[at], buffers[at + 1], buffers[at + 2] = state.measured[0], state.measured[1], state.force
    head = (head + 1) % depth
    state.ring_at = head
    at = ring + 3 * head
    return buffers[at], buffers[at + 1], buffers[at + 2]


@njit
def preview_window(
    contour: ContourArrays, state: Any, params: Any, out: np.ndarray, scratch: np.ndarray, known: int = -1
) -> None:
    """``EdgeFollowEnv.preview``: ``out[i - 1] = K_t (p(c) - p(c + i v_d T t))``, i = 1..len(out) (Yong eq. 2).

    p is the static engagement (:func:`~edgefollow.envs.kernels.static_contact`), c the tool centre at
    ``state.arc`` on piece ``state.hint``, t = rot90(n): n the force frame with ``params.path_preview``, else the
    true edge normal (the static resultant's direction; out of contact the direction from the closest
    point to the tool if that is on the frame's side, else the contour normal). ``scratch``: a
    :func:`~edgefollow.envs.kernels.scratch` array; ``known`` >= 0: it already holds that many features,
    the contact features at the tool with this hint (the period's contact force found them), else -1.
    """
    pieces, vertices, ends, starts = contour.pieces, contour.vertices, contour.ends, contour.starts
    x, y, hint, s, radius = state.tool[0], state.tool[1], state.hint, state.arc, params.tool_radius
    step = state.speed * params.period
    if known >= 0:
        now, rx, ry = k.static_of_features(pieces, ends, x, y, hint, radius, scratch, known)
    else:
        now, rx, ry = k.static_contact(pieces, vertices, ends, x, y, hint, radius, scratch)
    frame_x, frame_y = state.frame[0], state.frame[1]
    if params.path_preview:
        nx, ny = frame_x, frame_y
    elif rx != 0.0 or ry != 0.0:
        nx, ny = rx, ry
    else:
        dx, dy = x - state.point[0], y - state.point[1]
        d = k.py_hypot(dx, dy)
        if d > 0.0 and dx * frame_x + dy * frame_y > 0.0:
            nx, ny = dx / d, dy / d
        else:
            nx, ny = k.edge_normal_at(pieces, starts, s)
    last = len(starts) - 2  # indices_ahead, inlined: each probe searched around the piece i step further on
    walk, probe_hint = step >= 0.0 and 0 <= hint <= last and starts[hint] <= s, hint
    gain = params.preview_gain
    for i in range(1, len(out) + 1):
        if walk:
            while probe_hint < last and starts[probe_hint + 1] <= s + i * step:
                probe_hint += 1
        else:
            probe_hint = k.index(starts, s + i * step)
        probe = k.static_contact(
            pieces, vertices, ends, x - i * step * ny, y + i * step * nx, probe_hint, radius, scratch
        )
        out[i - 1] = gain * (now - probe[0])


@njit
def observe(
    contour: ContourArrays, state: Any, params: Any, work: Work, seen: float, obs: np.ndarray, known: int = -1
) -> None:
    """The observation (:mod:`edgefollow.envs.observation`) into ``obs`` (float32) for the reading ``seen``.

    ``known``: see :func:`preview_window`.
    """
    n_p, h, buffers = params.preview_steps, params.history, work.buffers
    errors, commands, at, _, _ = buffer_layout(n_p, h, params.measurement_delay)
    preview = buffers[at : at + n_p]
    preview_window(contour, state, params, preview, work.scratch, known)  # Yong eq. (2)
    obs[0] = error(params, seen)
    for i in range(n_p):
        obs[1 + i] = preview[i]
    for i in range(h):
        obs[1 + n_p + i] = buffers[errors + 1 + i]
        obs[1 + n_p + h + i] = buffers[commands + i]
    obs[1 + n_p + 2 * h] = state.speed


@njit
def finish(
    contour: ContourArrays, state: Any, params: Any, work: Work, a: float, v_n: float, obs: np.ndarray, known: int
) -> StepResult:
    """Step 3, after the backend and :func:`sense`: the period's :class:`StepResult`; fills ``obs``.

    ``code``: a :class:`Termination` (0: not terminated); ``truncated``: not terminated and the episode's
    period limit reached. ``known``: the number of contact features ``work.scratch`` holds for the tool's
    position and piece (see :func:`preview_window`), -1 if it holds none.
    """
    buffers, force = work.buffers, state.force
    fx, fy, seen = delayed(state, params, buffers)
    update_frame(state, params, fx, fy)
    h = params.history
    errors, commands = 0, h + 1
    for i in range(h, 0, -1):  # e(k), e(k-1), ... and v_n(k-1), ...: newest first
        buffers[errors + i] = buffers[errors + i - 1]
        if i > 1:
            buffers[commands + i - 1] = buffers[commands + i - 2]
    buffers[errors] = error(params, seen)
    if h:
        buffers[commands] = v_n
    state.steps += 1
    observe(contour, state, params, work, seen, obs, known)
    code = termination(state, params, force, a)
    reward_force = REWARD_FORCE_WEIGHT * math.exp(-k.py_square((force - params.bias_force) / REWARD_FORCE_SCALE_N))
    truncated = code == _NONE and state.steps >= params.max_steps
    reward_effort = REWARD_EFFORT_WEIGHT * (1.0 - a * a)
    return StepResult(reward_force, reward_effort, code, truncated, force, v_n, state.arc, state.tool[0], state.tool[1])


@njit
def termination(state: Any, params: Any, force: float, a: float) -> int:
    """The first check that ends the episode (a :class:`Termination` code, 0 if none); updates the counters."""
    state.low = state.low + 1 if force < params.min_force else 0
    state.saturated = state.saturated + 1 if abs(a) >= 1.0 else 0
    if state.arc >= params.success_arc:
        return _SUCCESS
    if force > params.force_ceiling:
        return _EXCESSIVE_FORCE
    if state.low >= params.contact_loss_steps:
        return _CONTACT_LOSS
    if state.saturated >= params.saturation_steps:
        return _SATURATION
    if k.py_hypot(state.tool[0] - state.point[0], state.tool[1] - state.point[1]) > params.workspace_limit:
        return _WORKSPACE
    return _NONE


@njit
def model_advance(contour: ContourArrays, state: Any, params: Any, work: Work, vx: float, vy: float) -> float:
    """One model-backend period under the Cartesian velocity command (vx, vy) m/s; returns the sensed |F| (N)."""
    x, y = target(state, params, vx, vy)
    fx, fy, _ = model_contact(contour, state, params, x, y, work.scratch)
    return sense(contour, state, params, work.noise, x, y, fx, fy)


@njit
def model_step(contour: ContourArrays, state: Any, params: Any, work: Work, a: float, obs: np.ndarray) -> StepResult:
    """One period on the model backend: the command, the contact law at the target, the sensor, :func:`finish`.

    The preview reuses the period's contact features if the tool is still on the period's starting piece.
    """
    x, y, v_n = command(state, params, a)
    fx, fy, count = model_contact(contour, state, params, x, y, work.scratch)
    hint = state.hint
    sense(contour, state, params, work.noise, x, y, fx, fy)
    known = count if state.hint == hint else -1  # the preview's contact now: these features, if on that piece
    return finish(contour, state, params, work, a, v_n, obs, known)


@njit
def backend_finish(
    contour: ContourArrays,
    state: Any,
    params: Any,
    work: Work,
    a: float,
    v_n: float,
    moved: tuple[tuple[float, float], tuple[float, float]],
    obs: np.ndarray,
) -> StepResult:
    """After a simulating backend's period: :func:`sense` of ``moved`` = ((x, y) m, (fx, fy) N), :func:`finish`.

    The substeps' contact features are not at the final position, so the preview queries the contact anew.
    """
    (x, y), (fx, fy) = moved
    sense(contour, state, params, work.noise, x, y, fx, fy)
    return finish(contour, state, params, work, a, v_n, obs, -1)


@njit
def substep_force(
    pieces: np.ndarray,
    vertices: np.ndarray,
    hint: int,
    radius: float,
    stiffness: float,
    friction: float,
    scratch: np.ndarray,
    x: float,
    y: float,
    vx: float,
    vy: float,
) -> tuple[float, float]:
    """A simulating backend's contact callback: the force (N) on the tool at (x, y) m moving with (vx, vy) m/s.

    :func:`~edgefollow.envs.kernels.contact_force` with the period's arguments first, so that
    ``functools.partial`` binds them once per period and PyBullet's substep loop calls it with the tip state.
    Flat arguments: PyBullet calls it at every substep, and each call unboxes what the partial binds, which
    is cheaper for flat scalars and arrays than for the :class:`ContourArrays` NamedTuple and a (radius,
    stiffness, friction) tuple (docs/performance.md#design-measurements-behind-the-code).
    """
    count = k.contact_features(pieces, vertices, x, y, hint, radius, scratch)
    fx, fy, _ = k.feature_force(scratch, count, vx, vy, stiffness, friction)
    return fx, fy


@njit
def start(contour: ContourArrays, state: Any, params: Any, work: Work, obs: np.ndarray) -> None:
    """After the reset's reading: fill the delay ring and the histories with it; the first observation into ``obs``."""
    n_p, h, delay, buffers = params.preview_steps, params.history, params.measurement_delay, work.buffers
    errors, commands, _, ring, _ = buffer_layout(n_p, h, delay)
    for j in range(delay + 1):  # before the episode the reading was steady (docs/design.md §1)
        buffers[ring + 3 * j], buffers[ring + 3 * j + 1] = state.measured[0], state.measured[1]
        buffers[ring + 3 * j + 2] = state.force
    state.ring_at = 0
    e = error(params, state.force)
    for i in range(h + 1):
        buffers[errors + i] = e
    for i in range(h):
        buffers[commands + i] = 0.0
    observe(contour, state, params, work, state.force, obs)


# ------------------------------------------------------------------ one env held in Python
@njit
def model_step_row(
    contour: ContourArrays, state: np.ndarray, params: np.ndarray, work: Work, a: float, obs: np.ndarray
) -> tuple:
    """:func:`model_step` of the env whose ``state`` and ``params`` are one-row record arrays (a plain tuple)."""
    return model_step(contour, state[0], params[0], work, a, obs)[:]


@njit
def command_row(state: np.ndarray, params: np.ndarray, a: float) -> tuple[float, float, float]:
    """:func:`command` of the env whose ``state`` and ``params`` are one-row record arrays."""
    return command(state[0], params[0], a)


@njit
def backend_finish_row(
    contour: ContourArrays,
    state: np.ndarray,
    params: np.ndarray,
    work: Work,
    a: float,
    v_n: float,
    moved: tuple[tuple[float, float], tuple[float, float]],
    obs: np.ndarray,
) -> tuple:
    """:func:`backend_finish` of the env whose ``state`` and ``params`` are one-row record arrays (a plain tuple)."""
    return backend_finish(contour, state[0], params[0], work, a, v_n, moved, obs)[:]


# ------------------------------------------------------------------ batched model
#: The parts :func:`batched_rows` runs.
ROWS_READ, ROWS_APPROACH, ROWS_FRAME, ROWS_START, ROWS_READ_START = range(5)


@njit
def env_work(work: Work, i: int, draws: int) -> Work:
    """Env i's rows of the batched work arrays, its noise row ``draws``."""
    return Work(work.buffers[i], work.noise[draws], work.scratch[i])


@njit
def step_env(
    contours: PooledContours,
    state: np.ndarray,
    params: np.ndarray,
    work: Work,
    actions: np.ndarray,
    obs: np.ndarray,
    out: np.ndarray,
    i: int,
) -> None:
    """:func:`model_step` of env i of the batch; ``out[i]``: its :class:`StepResult` (a ``STEP_RESULT`` record).

    Env i runs on its contour of the pool (:func:`~edgefollow.envs.kernels.pooled_contour`) with its rows of
    the (n,) record arrays and of ``work`` (``work.noise[i]`` its two draws) and ``actions[i]`` its action
    (clipped to [-1, 1] as the single env clips it).
    """
    a = actions[i]
    a = -1.0 if a < -1.0 else (1.0 if a > 1.0 else a)
    env = state[i]
    env.noise_at = 0
    period = model_step(k.pooled_contour(contours, i), env, params[i], env_work(work, i, i), a, obs[i])
    result = out[i]
    result.reward_force, result.reward_effort, result.code = period.reward_force, period.reward_effort, period.code
    result.truncated, result.force, result.v_n = period.truncated, period.force, period.v_n
    result.arc, result.x, result.y = period.arc, period.x, period.y


@njit_parallel
def batched_step(
    contours: PooledContours,
    state: np.ndarray,
    params: np.ndarray,
    work: Work,
    actions: np.ndarray,
    obs: np.ndarray,
    out: np.ndarray,
) -> None:
    """:func:`step_env` of every env in parallel (``numba.prange`` on numba's threads)."""
    for i in numba.prange(state.shape[0]):
        step_env(contours, state, params, work, actions, obs, out, i)


@njit
def batched_step_serial(
    contours: PooledContours,
    state: np.ndarray,
    params: np.ndarray,
    work: Work,
    actions: np.ndarray,
    obs: np.ndarray,
    out: np.ndarray,
) -> None:
    """:func:`step_env` of every env in turn: a small batch's step without the parallel loop's launch.

    Launching :func:`batched_step`'s parallel region costs, whatever the thread count, as much as many
    periods of one env (docs/performance.md#design-measurements-behind-the-code); the same envs' numbers
    either way (the same :func:`step_env`).
    """
    for i in range(state.shape[0]):
        step_env(contours, state, params, work, actions, obs, out, i)


@njit
def row_part(
    what: int,
    contours: PooledContours,
    rows: np.ndarray,
    state: np.ndarray,
    params: np.ndarray,
    work: Work,
    velocity: np.ndarray,
    obs: np.ndarray,
    r: int,
) -> None:
    """A reset's part ``what`` for the env ``rows[r]`` (``work.noise[r]``, ``velocity[r]``: its own).

    ``what``: :data:`ROWS_READ` the reading at rest where the env was placed; :data:`ROWS_APPROACH` one
    :func:`model_advance` period under ``velocity``; :data:`ROWS_FRAME` :func:`update_frame` from the
    reading; :data:`ROWS_START` :func:`start` (histories and the first observation); :data:`ROWS_READ_START`
    the reading, then the start (an episode without an approach).
    """
    i = rows[r]
    contour, env, p, w = k.pooled_contour(contours, i), state[i], params[i], env_work(work, i, r)
    env.noise_at = 0
    if what == ROWS_READ or what == ROWS_READ_START:
        x, y = env.tool[0], env.tool[1]
        law = (p.tool_radius, env.stiffness, p.friction)
        fx, fy, _ = k.contact_force(contour, x, y, 0.0, 0.0, env.hint, law, w.scratch)
        read_sensor(env, p, w.noise, fx, fy)
    elif what == ROWS_APPROACH:
        model_advance(contour, env, p, w, velocity[r, 0], velocity[r, 1])
    elif what == ROWS_FRAME:
        update_frame(env, p, env.measured[0], env.measured[1])
    if what == ROWS_START or what == ROWS_READ_START:
        start(contour, env, p, w, obs[i])  # (reads no noise)


@njit_parallel
def batched_rows(
    what: int,
    contours: PooledContours,
    rows: np.ndarray,
    state: np.ndarray,
    params: np.ndarray,
    work: Work,
    velocity: np.ndarray,
    obs: np.ndarray,
) -> None:
    """:func:`row_part` ``what`` for the envs ``rows`` in parallel (``numba.prange`` on numba's threads)."""
    for r in numba.prange(len(rows)):
        row_part(what, contours, rows, state, params, work, velocity, obs, r)


@njit
def batched_rows_serial(
    what: int,
    contours: PooledContours,
    rows: np.ndarray,
    state: np.ndarray,
    params: np.ndarray,
    work: Work,
    velocity: np.ndarray,
    obs: np.ndarray,
) -> None:
    """:func:`row_part` ``what`` for the envs ``rows`` in turn (an auto-reset's few rows).

    No parallel launch, as :func:`batched_step_serial`; the same rows' numbers either way.
    """
    for r in range(len(rows)):
        row_part(what, contours, rows, state, params, work, velocity, obs, r)


def single_env_entries(backend: str) -> dict[str, Any]:
    """The machine-code entries (:func:`~edgefollow.envs.jit.machine_code`) of the kernels a single env calls per step.

    ``"model"``: ``model_step_row``; a simulating backend: ``command_row``, ``substep_force`` and
    ``backend_finish_row``. The example arguments give their types: the contour arrays, ``buffers``,
    ``noise`` and ``scratch`` float64 (C order), ``state`` and ``params`` one-row record arrays, ``obs``
    float32, the piece hint an int, the rest floats.
    """
    table, vector, obs = np.zeros((1, 1)), np.zeros(1), np.zeros(1, dtype=np.float32)
    contour, work = ContourArrays(table, table, table, vector), Work(vector, vector, table)
    state, params = np.zeros(1, dtype=STATE), np.zeros(1, dtype=PARAMS)
    examples: dict[str, tuple[Any, ...]] = (
        {"model_step_row": (contour, state, params, work, 0.0, obs)}
        if backend == "model"
        else {
            "command_row": (state, params, 0.0),
            "backend_finish_row": (contour, state, params, work, 0.0, 0.0, ((0.0, 0.0), (0.0, 0.0)), obs),
            "substep_force": (table, table, 0, 0.0, 0.0, 0.0, table, 0.0, 0.0, 0.0, 0.0),
        }
    )
    return {name: machine_code(globals()[name], *example) for name, example in examples.items()}
