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
   PyBullet simulates the arm and calls the law at every substep.
3. :func:`sense`: the closest contour point and the wrist sensor (noise, saturation); then :func:`finish`:
   the sensor delay, the constraint frame n = F/|F|, the histories, the preview window (Yong eq. 2), the
   observation, the termination checks and the reward terms.

The state of one env is three float64 arrays: ``state`` (:data:`STATE_SIZE`, named by the ``S_`` indices;
integers such as the piece index are stored exactly as floats), ``buffers`` (the force-error history
e(k)..e(k-h), the command history v_n(k-1)..v_n(k-h), the preview window and the sensor-delay ring, at the
offsets :func:`buffer_layout` gives) and ``params`` (the episode's constants, ``P_`` indices). Sensor noise
comes from ``noise``, a block of standard normal draws read from ``state[S_NOISE_AT]`` on, two per reading.

Exactness: every operation is the one of the Python step this module replaced (``edge_env.py`` at 5f6802f),
in its order (``x ** 2`` as :func:`~kernels.py_square`, ``math.hypot`` as :func:`~kernels.py_hypot`,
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
from edgefollow.envs.edge_env import REWARD_EFFORT_WEIGHT, REWARD_FORCE_SCALE_N, REWARD_FORCE_WEIGHT
from edgefollow.envs.jit import machine_code, njit, njit_parallel
from edgefollow.envs.loop import G_DEN, G_GAIN, G_NUM
from edgefollow.envs.observation import FORCE_BOUND_N
from edgefollow.envs.step_layout import (
    ARM_SIZE,
    P_AWAY,
    P_BIAS,
    P_CEILING,
    P_DELAY,
    P_FRICTION,
    P_GAIN,
    P_HISTORY,
    P_LOSS_STEPS,
    P_MAX_NORMAL_SPEED,
    P_MAX_STEPS,
    P_MIN_FORCE,
    P_NOISE_STD,
    P_PATH,
    P_PERIOD,
    P_PREVIEW,
    P_RADIUS,
    P_SATURATION_STEPS,
    P_SENSOR_RANGE,
    P_SUCCESS_ARC,
    S_ARC,
    S_ARM,
    S_FORCE,
    S_FRAME_X,
    S_FRAME_Y,
    S_HINT,
    S_LOW,
    S_MEASURED_X,
    S_MEASURED_Y,
    S_NOISE_AT,
    S_ORIGIN_X,
    S_ORIGIN_Y,
    S_POINT_X,
    S_POINT_Y,
    S_RING_AT,
    S_SATURATED,
    S_SPEED,
    S_STEPS,
    S_STIFFNESS,
    S_TOOL_X,
    S_TOOL_Y,
)
from edgefollow.envs.step_layout import buffer_layout as buffer_layout_py

buffer_layout = njit(buffer_layout_py)


@njit
def error(params: np.ndarray, force: float) -> float:
    """The observed force error e = f - f_d (N), saturated at +- FORCE_BOUND_N."""
    return k.py_min(k.py_max(force - params[P_BIAS], -FORCE_BOUND_N), FORCE_BOUND_N)


@njit
def command(state: np.ndarray, params: np.ndarray, a: float) -> tuple[float, float, float]:
    """Step 1: ``(target_x, target_y, v_n)``: the tool target (m) after this period's command a in [-1, 1]."""
    v_n = a * params[P_MAX_NORMAL_SPEED]
    nx, ny = state[S_FRAME_X], state[S_FRAME_Y]
    tx, ty = -ny, nx  # t = rot90(n), Yong §2.2
    speed = state[S_SPEED]
    x, y = target(state, params, -v_n * nx + speed * tx, -v_n * ny + speed * ty)  # docs/design.md §1 step 3
    return x, y, v_n


@njit
def target(state: np.ndarray, params: np.ndarray, vx: float, vy: float) -> tuple[float, float]:
    """The tool target (m) at the end of the period under the Cartesian velocity command (vx, vy) m/s."""
    period = params[P_PERIOD]
    return state[S_ORIGIN_X] + arm(state, 0, vx, period), state[S_ORIGIN_Y] + arm(state, 1, vy, period)


@njit
def arm(state: np.ndarray, axis: int, v: float, period: float) -> float:
    """:meth:`ArmChannel.step` of ``axis``: the Tustin integrator, then G(z) (Yong eq. 15); returns p_a(k+1)."""
    at = S_ARM + ARM_SIZE * axis
    pc0, pc1, pa0, pa1, pa2, v_prev = (
        state[at],
        state[at + 1],
        state[at + 3],
        state[at + 4],
        state[at + 5],
        state[at + 6],
    )
    pc = pc0 + 0.5 * period * (v + v_prev)  # Tustin: p_c(k)
    pa = G_DEN[0] * pa0 + G_DEN[1] * pa1 + G_DEN[2] * pa2 + G_GAIN * (G_NUM[0] * pc + G_NUM[1] * pc0 + G_NUM[2] * pc1)
    state[at + 2], state[at + 1], state[at] = pc1, pc0, pc
    state[at + 5], state[at + 4], state[at + 3] = pa1, pa0, pa
    state[at + 6] = v
    return pa


@njit
def model_contact(
    pieces: np.ndarray,
    vertices: np.ndarray,
    state: np.ndarray,
    params: np.ndarray,
    x: float,
    y: float,
    scratch: np.ndarray,
) -> tuple[float, float, int]:
    """The model backend: ``(fx, fy, count)``, the contact force (N) on the tool moved to (x, y) m.

    The force is :func:`~edgefollow.envs.kernels.contact_force` at the tool's mean velocity over the period;
    ``count``: the number of its contact features, left in ``scratch``.
    """
    period = params[P_PERIOD]
    vx, vy = (x - state[S_TOOL_X]) / period, (y - state[S_TOOL_Y]) / period
    hint, radius, stiffness = int(state[S_HINT]), params[P_RADIUS], state[S_STIFFNESS]
    count = k.contact_features(pieces, vertices, x, y, hint, radius, scratch)  # = kernels.contact_force
    fx, fy, _ = k.feature_force(scratch, count, vx, vy, stiffness, params[P_FRICTION])
    return fx, fy, count


@njit
def sense(
    pieces: np.ndarray,
    starts: np.ndarray,
    state: np.ndarray,
    params: np.ndarray,
    noise: np.ndarray,
    x: float,
    y: float,
    fx: float,
    fy: float,
) -> float:
    """The tool is at (x, y) m feeling (fx, fy) N: locate it on the contour, read the sensor; returns |F| (N)."""
    state[S_TOOL_X], state[S_TOOL_Y] = x, y
    s, hint, px, py = k.closest_point(pieces, starts, x, y, int(state[S_HINT]))
    state[S_ARC], state[S_HINT], state[S_POINT_X], state[S_POINT_Y] = s, hint, px, py
    return read_sensor(state, params, noise, fx, fy)


@njit
def read_sensor(state: np.ndarray, params: np.ndarray, noise: np.ndarray, fx: float, fy: float) -> float:
    """The wrist sensor: noise (two draws from ``noise``), per-axis saturation; stores and returns the magnitude."""
    std = params[P_NOISE_STD]
    if std > 0.0:
        at = int(state[S_NOISE_AT])
        fx += std * noise[at]
        fy += std * noise[at + 1]
        state[S_NOISE_AT] = at + 2
    lim = params[P_SENSOR_RANGE]
    mx, my = k.py_min(k.py_max(fx, -lim), lim), k.py_min(k.py_max(fy, -lim), lim)
    state[S_MEASURED_X], state[S_MEASURED_Y] = mx, my
    force = k.py_hypot(mx, my)
    state[S_FORCE] = force
    return force


@njit
def update_frame(state: np.ndarray, params: np.ndarray, fx: float, fy: float) -> None:
    """:func:`~edgefollow.envs.loop.constraint_frame`: n = F/|F| (Yong §2.2), kept when |F| < min_force."""
    f = k.py_hypot(fx, fy)
    if not f < params[P_MIN_FORCE]:
        state[S_FRAME_X], state[S_FRAME_Y] = fx / f, fy / f


@njit
def delayed(state: np.ndarray, params: np.ndarray, buffers: np.ndarray) -> tuple[float, float, float]:
    """The reading the controller sees, ``measurement_delay`` periods old: ``(fx, fy, |F|)``."""
    depth = int(params[P_DELAY]) + 1
    if depth == 1:
        return state[S_MEASURED_X], state[S_MEASURED_Y], state[S_FORCE]
    ring = buffer_layout(int(params[P_PREVIEW]), int(params[P_HISTORY]), depth - 1)[3]
    head = int(state[S_RING_AT])
    at = ring + 3 * head
    buffers[at], buffers[at + 1], buffers[at + 2] = state[S_MEASURED_X], state[S_MEASURED_Y], state[S_FORCE]
    head = (head + 1) % depth
    state[S_RING_AT] = head
    at = ring + 3 * head
    return buffers[at], buffers[at + 1], buffers[at + 2]


@njit
def observe(
    pieces: np.ndarray,
    vertices: np.ndarray,
    ends: np.ndarray,
    starts: np.ndarray,
    state: np.ndarray,
    params: np.ndarray,
    buffers: np.ndarray,
    seen: float,
    scratch: np.ndarray,
    obs: np.ndarray,
    known: int = -1,
) -> None:
    """The observation (:mod:`edgefollow.envs.observation`) into ``obs`` (float32) for the reading ``seen``.

    ``known``: see :func:`~edgefollow.envs.kernels.preview_window`.
    """
    n_p, h = int(params[P_PREVIEW]), int(params[P_HISTORY])
    errors, commands, at, _, _ = buffer_layout(n_p, h, int(params[P_DELAY]))
    preview = buffers[at : at + n_p]
    k.preview_window(
        pieces,
        vertices,
        ends,
        starts,
        state[S_TOOL_X],
        state[S_TOOL_Y],
        int(state[S_HINT]),
        state[S_ARC],
        state[S_SPEED] * params[P_PERIOD],
        params[P_GAIN],
        params[P_RADIUS],
        params[P_PATH] != 0.0,
        state[S_FRAME_X],
        state[S_FRAME_Y],
        state[S_POINT_X],
        state[S_POINT_Y],
        preview,
        scratch,
        known,
    )  # Yong eq. (2); each probe searched around the piece i v_d T further on
    obs[0] = error(params, seen)
    for i in range(n_p):
        obs[1 + i] = preview[i]
    for i in range(h):
        obs[1 + n_p + i] = buffers[errors + 1 + i]
        obs[1 + n_p + h + i] = buffers[commands + i]
    obs[1 + n_p + 2 * h] = state[S_SPEED]


@njit
def finish(
    pieces: np.ndarray,
    vertices: np.ndarray,
    ends: np.ndarray,
    starts: np.ndarray,
    state: np.ndarray,
    params: np.ndarray,
    buffers: np.ndarray,
    a: float,
    v_n: float,
    force: float,
    scratch: np.ndarray,
    obs: np.ndarray,
    known: int = -1,
) -> tuple[float, float, int, bool]:
    """Step 3, after the backend and :func:`sense`: ``(reward_force, reward_effort, code, truncated)``; fills ``obs``.

    ``code`` indexes :data:`REASONS` (0: not terminated); ``truncated``: not terminated and the episode's
    period limit reached. ``known``: the number of contact features ``scratch`` holds for the tool's position
    and piece (see :func:`~edgefollow.envs.kernels.preview_window`), -1 if it holds none.
    """
    fx, fy, seen = delayed(state, params, buffers)
    update_frame(state, params, fx, fy)
    h = int(params[P_HISTORY])
    errors, commands = 0, h + 1
    for i in range(h, 0, -1):  # e(k), e(k-1), ... and v_n(k-1), ...: newest first
        buffers[errors + i] = buffers[errors + i - 1]
        if i > 1:
            buffers[commands + i - 1] = buffers[commands + i - 2]
    buffers[errors] = error(params, seen)
    if h:
        buffers[commands] = v_n
    state[S_STEPS] += 1.0
    observe(pieces, vertices, ends, starts, state, params, buffers, seen, scratch, obs, known)
    code = termination(state, params, force, a)
    reward_force = REWARD_FORCE_WEIGHT * math.exp(-k.py_square((force - params[P_BIAS]) / REWARD_FORCE_SCALE_N))
    truncated = code == 0 and state[S_STEPS] >= params[P_MAX_STEPS]
    return reward_force, REWARD_EFFORT_WEIGHT * (1.0 - a * a), code, truncated


@njit
def termination(state: np.ndarray, params: np.ndarray, force: float, a: float) -> int:
    """The first check that ends the episode (:data:`REASONS`), 0 if none; updates the counters."""
    state[S_LOW] = state[S_LOW] + 1.0 if force < params[P_MIN_FORCE] else 0.0
    state[S_SATURATED] = state[S_SATURATED] + 1.0 if abs(a) >= 1.0 else 0.0
    if state[S_ARC] >= params[P_SUCCESS_ARC]:
        return 1
    if force > params[P_CEILING]:
        return 2
    if state[S_LOW] >= params[P_LOSS_STEPS]:
        return 3
    if state[S_SATURATED] >= params[P_SATURATION_STEPS]:
        return 4
    if k.py_hypot(state[S_TOOL_X] - state[S_POINT_X], state[S_TOOL_Y] - state[S_POINT_Y]) > params[P_AWAY]:
        return 5
    return 0


@njit
def model_advance(
    pieces: np.ndarray,
    vertices: np.ndarray,
    starts: np.ndarray,
    state: np.ndarray,
    params: np.ndarray,
    noise: np.ndarray,
    vx: float,
    vy: float,
    scratch: np.ndarray,
) -> float:
    """One model-backend period under the Cartesian velocity command (vx, vy) m/s; returns the sensed |F| (N)."""
    x, y = target(state, params, vx, vy)
    fx, fy, _ = model_contact(pieces, vertices, state, params, x, y, scratch)
    return sense(pieces, starts, state, params, noise, x, y, fx, fy)


@njit
def model_step(
    pieces: np.ndarray,
    vertices: np.ndarray,
    ends: np.ndarray,
    starts: np.ndarray,
    state: np.ndarray,
    params: np.ndarray,
    buffers: np.ndarray,
    noise: np.ndarray,
    a: float,
    scratch: np.ndarray,
    obs: np.ndarray,
) -> tuple[float, float, int, bool, float, float, float, float, float]:
    """One period on the model backend; fills ``obs``.

    Returns :func:`finish`'s values, then |F| (N), v_n (m/s), the arc length (m) and the tool centre (m).
    """
    x, y, v_n = command(state, params, a)
    fx, fy, count = model_contact(pieces, vertices, state, params, x, y, scratch)
    reward_force, reward_effort, code, truncated, force, arc = backend_finish(
        pieces, vertices, ends, starts, state, params, buffers, noise, a, v_n, x, y, fx, fy, scratch, obs, count
    )
    return reward_force, reward_effort, code, truncated, force, v_n, arc, x, y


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
    """
    fx, fy, _ = k.contact_force(pieces, vertices, x, y, vx, vy, hint, radius, stiffness, friction, scratch)
    return fx, fy


@njit
def backend_finish(
    pieces: np.ndarray,
    vertices: np.ndarray,
    ends: np.ndarray,
    starts: np.ndarray,
    state: np.ndarray,
    params: np.ndarray,
    buffers: np.ndarray,
    noise: np.ndarray,
    a: float,
    v_n: float,
    x: float,
    y: float,
    fx: float,
    fy: float,
    scratch: np.ndarray,
    obs: np.ndarray,
    count: int = -1,
) -> tuple[float, float, int, bool, float, float]:
    """After the backend's period (tool at (x, y) m feeling (fx, fy) N): :func:`sense`, then :func:`finish`.

    ``count``: the number of contact features the backend left in ``scratch`` for (x, y) on the period's
    starting piece (the model backend's :func:`model_contact`), -1 if none (PyBullet); the preview reuses
    them if the tool is still on that piece. Returns :func:`finish`'s values, then |F| (N) and the arc
    length (m).
    """
    hint = state[S_HINT]
    force = sense(pieces, starts, state, params, noise, x, y, fx, fy)
    known = count if state[S_HINT] == hint else -1  # the preview's contact now: these features, if on that piece
    reward_force, reward_effort, code, truncated = finish(
        pieces, vertices, ends, starts, state, params, buffers, a, v_n, force, scratch, obs, known
    )
    return reward_force, reward_effort, code, truncated, force, state[S_ARC]


@njit
def start(
    pieces: np.ndarray,
    vertices: np.ndarray,
    ends: np.ndarray,
    starts: np.ndarray,
    state: np.ndarray,
    params: np.ndarray,
    buffers: np.ndarray,
    scratch: np.ndarray,
    obs: np.ndarray,
) -> None:
    """After the reset's reading: fill the delay ring and the histories with it; the first observation into ``obs``."""
    n_p, h, delay = int(params[P_PREVIEW]), int(params[P_HISTORY]), int(params[P_DELAY])
    errors, commands, _, ring, _ = buffer_layout(n_p, h, delay)
    for j in range(delay + 1):  # before the episode the reading was steady (docs/design.md §1)
        buffers[ring + 3 * j], buffers[ring + 3 * j + 1] = state[S_MEASURED_X], state[S_MEASURED_Y]
        buffers[ring + 3 * j + 2] = state[S_FORCE]
    state[S_RING_AT] = 0.0
    e = error(params, state[S_FORCE])
    for i in range(h + 1):
        buffers[errors + i] = e
    for i in range(h):
        buffers[commands + i] = 0.0
    observe(pieces, vertices, ends, starts, state, params, buffers, state[S_FORCE], scratch, obs)


# ------------------------------------------------------------------ batched model
#: Columns of :func:`batched_step`'s ``out``: the reward terms, the termination code, truncated, |F|, v_n.
OUT_REWARD_FORCE, OUT_REWARD_EFFORT, OUT_CODE, OUT_TRUNCATED, OUT_FORCE, OUT_V_N = range(6)
OUT_SIZE = 6
#: The parts :func:`batched_rows` runs.
ROWS_READ, ROWS_APPROACH, ROWS_FRAME, ROWS_START = range(4)


@njit_parallel
def batched_step(
    pool_pieces: np.ndarray,
    pool_vertices: np.ndarray,
    pool_ends: np.ndarray,
    pool_starts: np.ndarray,
    count: np.ndarray,
    cid: np.ndarray,
    state: np.ndarray,
    params: np.ndarray,
    buffers: np.ndarray,
    noise: np.ndarray,
    actions: np.ndarray,
    scratch: np.ndarray,
    obs: np.ndarray,
    out: np.ndarray,
) -> None:
    """:func:`model_step` of every env in parallel; ``out[i]``: env i's ``OUT_`` columns.

    Env i runs on contour ``cid[i]`` of the pool (the layouts of :class:`~edgefollow.envs.kernels.ContourPool`)
    with its rows of the state arrays, ``noise[i]`` its two draws and ``actions[i]`` its action (clipped to
    [-1, 1] as the single env clips it).
    """
    for i in numba.prange(state.shape[0]):
        c = cid[i]
        n = count[c]
        a = actions[i]
        a = -1.0 if a < -1.0 else (1.0 if a > 1.0 else a)
        state[i, S_NOISE_AT] = 0.0
        reward_force, reward_effort, code, truncated, force, v_n, _, _, _ = model_step(
            pool_pieces[c, :n],
            pool_vertices[c, : n + 1],
            pool_ends[c, :n],
            pool_starts[c, : n + 1],
            state[i],
            params[i],
            buffers[i],
            noise[i],
            a,
            scratch[i],
            obs[i],
        )
        out[i, OUT_REWARD_FORCE], out[i, OUT_REWARD_EFFORT], out[i, OUT_CODE] = reward_force, reward_effort, code
        out[i, OUT_TRUNCATED], out[i, OUT_FORCE], out[i, OUT_V_N] = truncated, force, v_n


@njit_parallel
def batched_rows(
    what: int,
    pool_pieces: np.ndarray,
    pool_vertices: np.ndarray,
    pool_ends: np.ndarray,
    pool_starts: np.ndarray,
    count: np.ndarray,
    cid: np.ndarray,
    rows: np.ndarray,
    state: np.ndarray,
    params: np.ndarray,
    buffers: np.ndarray,
    noise: np.ndarray,
    velocity: np.ndarray,
    scratch: np.ndarray,
    obs: np.ndarray,
) -> None:
    """A reset's parts for the envs ``rows`` in parallel (``noise[r]``, ``velocity[r]``: env ``rows[r]``'s).

    ``what``: :data:`ROWS_READ` the reading at rest where the env was placed; :data:`ROWS_APPROACH` one
    :func:`model_advance` period under ``velocity``; :data:`ROWS_FRAME` :func:`update_frame` from the
    reading; :data:`ROWS_START` :func:`start` (histories and the first observation).
    """
    for r in numba.prange(len(rows)):
        i = rows[r]
        c = cid[i]
        n = count[c]
        pieces, vertices, starts = pool_pieces[c, :n], pool_vertices[c, : n + 1], pool_starts[c, : n + 1]
        state[i, S_NOISE_AT] = 0.0
        if what == ROWS_READ:
            s, p = state[i], params[i]
            hint, radius, stiffness, friction = int(s[S_HINT]), p[P_RADIUS], s[S_STIFFNESS], p[P_FRICTION]
            x, y = s[S_TOOL_X], s[S_TOOL_Y]
            fx, fy, _ = k.contact_force(pieces, vertices, x, y, 0.0, 0.0, hint, radius, stiffness, friction, scratch[i])
            read_sensor(s, p, noise[r], fx, fy)
        elif what == ROWS_APPROACH:
            vx, vy = velocity[r, 0], velocity[r, 1]
            model_advance(pieces, vertices, starts, state[i], params[i], noise[r], vx, vy, scratch[i])
        elif what == ROWS_FRAME:
            update_frame(state[i], params[i], state[i, S_MEASURED_X], state[i, S_MEASURED_Y])
        else:
            start(pieces, vertices, pool_ends[c, :n], starts, state[i], params[i], buffers[i], scratch[i], obs[i])


def single_env_entries(backend: str) -> dict[str, Any]:
    """The machine-code entries (:func:`~edgefollow.envs.jit.machine_code`) of the kernels a single env calls per step.

    ``"model"``: ``model_step``; a simulating backend: ``command``, ``substep_force`` and ``backend_finish``.
    The example arguments give their types: the contour arrays, ``state``, ``params``, ``buffers``, ``noise``
    and ``scratch`` float64 (C order), ``obs`` float32, the piece hint an int, the rest floats.
    """
    table, vector, obs = np.zeros((1, 1)), np.zeros(1), np.zeros(1, dtype=np.float32)
    contour = (table, table, table, vector)
    examples: dict[str, tuple[Any, ...]] = (
        {"model_step": (*contour, vector, vector, vector, vector, 0.0, table, obs)}
        if backend == "model"
        else {
            "command": (vector, vector, 0.0),
            "backend_finish": (*contour, vector, vector, vector, vector, *(0.0,) * 6, table, obs, -1),
            "substep_force": (table, table, 0, 0.0, 0.0, 0.0, table, 0.0, 0.0, 0.0, 0.0),
        }
    )
    return {name: machine_code(globals()[name], *example) for name, example in examples.items()}
