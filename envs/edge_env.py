"""The Gymnasium environment: a PUMA 560 follows an unknown workpiece edge under force control."""

from __future__ import annotations

import functools
import math
import warnings
from typing import Any

import gymnasium as gym
import numpy as np
from edgefollow.envs import episode
from edgefollow.envs import step_layout as lay
from edgefollow.envs.backends import make_backend
from edgefollow.envs.config import EnvConfig, EpisodeDraw, check_no_reset_options
from edgefollow.envs.contact import ContactLaw
from edgefollow.envs.contours import Contour
from edgefollow.envs.episode import END_MARGIN_M as END_MARGIN_M  # (re-exported: the evaluation names them here)
from edgefollow.envs.episode import EXTRA_TIME_S as EXTRA_TIME_S
from edgefollow.envs.episode import START_OFFSET_M as START_OFFSET_M
from edgefollow.envs.observation import ObservationLayout
from edgefollow.envs.step_layout import Termination, Work, buffer_layout
from edgefollow.envs.tasks import TASK_NAMES, make_contour, user_contour
from gymnasium import spaces

from edgefollow.validation import suggest

#: Sensor-noise samples drawn from the generator at a time.
NOISE_BLOCK = 4096


class _StatePair:
    """An (x, y) field of the env's compiled state (``EdgeFollowEnv._state``) as an attribute of Python floats."""

    def __init__(self, name: str, doc: str) -> None:
        self.name, self.__doc__ = name, doc

    def __get__(self, env: Any, owner: type | None = None) -> Any:
        if env is None:
            return self
        x, y = env._state[self.name].tolist()
        return x, y

    def __set__(self, env: Any, value: tuple[float, float]) -> None:
        env._state[self.name] = value


class EdgeFollowEnv(gym.Env[np.ndarray, np.ndarray]):
    r"""Force-controlled edge following (Yong, *Preview control for edge-following*, §2-5).

    ## Description
    A spherical tool tip slides along the edge of a workpiece lying on a table with constant tool
    orientation. The controller regulates the normal contact force to the bias force ``f_d`` with an
    accommodation (velocity) command along the force-estimated normal, while the tangential speed
    ``v_d`` is fed forward (Yong Fig. 2). The loop: Tustin integrator, arm dynamics G(z) of eq. (15),
    contact with total stiffness K_t = 13,850 N/m and Coulomb friction, wrist sensor with noise, and the
    constraint frame ``n = F/|F|``, ``t = rot90(n)`` estimated from the measured force (see
    :mod:`edgefollow.envs.loop`). ``step(a_k)`` applies the command of period k and returns what the
    sensor reads at the end of the period, f(k+1).

    ## Action Space
    ``Box(-1, 1, (1,), float32)``; out-of-range actions are clipped, NaN/inf raise ``ValueError``.

    | Num | Action | Min | Max | Type (Unit) |
    |-----|--------|-----|-----|-------------|
    | 0 | v_n / ``max_normal_speed`` (v_n > 0 pushes into the workpiece) | -1 | 1 | velocity (m/s, scaled) |

    ## Observation Space
    ``Box`` of size ``2 + N_p + 2h`` in physical units (:mod:`edgefollow.envs.observation`):

    | Num | Observation | Type (Unit) |
    |-----|-------------|-------------|
    | 0 | force error e(k) = f(k) - f_d | force (N) |
    | 1 .. N_p | preview x_p(k+1..k+N_p), Yong eq. (2), filled by ``preview_model`` (see :meth:`preview`) | force (N) |
    | N_p+1 .. N_p+h | past force errors e(k-1..k-h) | force (N) |
    | N_p+h+1 .. N_p+2h | past normal velocity commands v_n(k-1..k-h) | velocity (m/s) |
    | N_p+2h+1 | tangential speed v_d | velocity (m/s) |

    ## Rewards
    ``reward = reward_force + reward_effort`` in [0, 1]:
    ``reward_force = 0.9 exp(-(e / 2 N)^2)``, ``reward_effort = 0.1 (1 - a^2)``; both are in ``info``.
    Rewards are non-negative so that ending an episode early never pays.

    ## Starting State
    ``start="contact"``: at rest, in contact at the bias force, ``START_OFFSET_M`` along the contour.
    ``start="approach"`` (Yong §2.1): from ``approach_distance`` off the edge the tool approaches along the
    edge normal until the force reaches ``approach_force``; then the episode (edge following) begins.

    ## Episode End
    Terminated on contact loss (f < ``min_force`` for ``contact_loss_steps`` samples), excessive force
    (f > ``max_force``, default 2 f_d - ``min_force``: a band symmetric about f_d), actuator saturation
    (|a| = 1 for ``saturation_steps`` samples), leaving the edge by more than ``workspace_margin``, or
    success (the end of the contour, ``info["is_success"]``).
    Truncated after ``max_episode_steps`` (default: twice the nominal traversal time plus 2 s).

    ## Arguments
    ``task`` (``"straight"``, ``"step"``, ``"curved"``, ``"random"``), ``contour`` (a
    :class:`~edgefollow.envs.contours.Contour` or an (M, 2) polyline in m), and every field of
    :class:`~edgefollow.envs.config.EnvConfig` (``backend``, ``tangential_speed`` m/s, ``preview_steps``,
    ``preview_model`` (``"geometry"``, the default, or ``"path"``; docs/design.md §2),
    ``bias_force`` N, ``stiffness`` N/m, ``friction``, ``force_noise_std`` N, ``measurement_delay`` (extra
    control periods between the force reading and the controller's observation and frame; default 0; the
    reward, termination and ``info`` use the current reading), ``history``, ``start``,
    the termination thresholds, ``contour_options`` for the task's contour factory, e.g.
    ``{"corner": "convex"}``). Unknown arguments raise ``TypeError`` with a suggestion.

    ## Rendering
    ``render_mode="rgb_array"``: ``render()`` returns an (H, W, 3) uint8 image. PyBullet: a 640x480 camera
    following the tool tip from above at an angle, with the measured contact force drawn as an arrow from
    the tip (the force of the workpiece on the tool, 6 mm per N, coloured from 0 N blue through f_d to
    2 f_d red) and its value; headless (tiny renderer). Model: a top-down plot of the contour and the tool
    path coloured by the force. ``render_mode="human"``: PyBullet's GUI window, updated every step at
    real time (the camera follows the tool, the force is a line with its value); without a reachable
    display (Linux: no ``DISPLAY``) a warning, and the env runs headless. The model backend has no window:
    a warning, nothing shown. ``render()`` returns None in human mode. Rendering never changes the motion.

    ## Version History
    * v0: initial release. ``preview_model`` added with the geometry window as the default (the path window,
      formerly the only one, is ``preview_model="path"``, bit for bit).
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 35}

    def __init__(
        self, task: str = "straight", contour: Any = None, render_mode: str | None = None, **kwargs: Any
    ) -> None:
        if task not in TASK_NAMES:
            raise ValueError(f"task: expected one of {TASK_NAMES}, got {task!r}.{suggest(str(task), TASK_NAMES)}")
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise ValueError(f"render_mode: expected None, 'human' or 'rgb_array', got {render_mode!r}")
        self.config = config = EnvConfig.from_kwargs(kwargs)
        self.task, self.render_mode = task, render_mode
        self._fixed_contour = (
            None if contour is None else user_contour(contour, config.tool_radius, config.max_speed * config.period)
        )
        self.contour: Contour = self._fixed_contour or make_contour(task, None, config.contour_options)
        self.layout = ObservationLayout(config.preview_steps, config.history)
        self.observation_space = self.layout.space(
            config.preview_gain, config.max_speed, config.period, config.max_normal_speed
        )
        self.action_space = spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)
        self.law = ContactLaw(config.stiffness, config.friction, config.tool_radius)
        from edgefollow.envs import kernels, step_kernel  # numba is imported with the first env, not with edgefollow

        self._kernels, self._step_kernel = kernels, step_kernel
        self._scratch = kernels.scratch()
        # The per-step kernels without numba's type dispatch (their argument types are fixed here).
        entries = step_kernel.single_env_entries(config.backend)
        self._model_step, self._substep_force = entries.get("model_step_row"), entries.get("substep_force")
        self._command, self._backend_finish = entries.get("command_row"), entries.get("backend_finish_row")
        self._obs_size = self.layout.size
        self._buffer_size = buffer_layout(config.preview_steps, config.history, config.max_delay)[-1]
        self._noisy = config.noisy
        self._draw = EpisodeDraw(
            config.tangential_speed,
            config.stiffness,
            config.friction,
            config.force_noise_std,
            config.bias_force,
            config.measurement_delay,
        )  # until the first reset draws the episode's
        self._noise = np.zeros(0)
        self.backend = make_backend(config.backend, config.period, config.tool_radius, gui=render_mode == "human")
        if render_mode == "human" and config.backend == "model":
            warnings.warn(
                "render_mode='human': the model backend has no window, nothing is shown; use backend='pybullet' "
                "for PyBullet's GUI or render_mode='rgb_array' for the top-down picture",
                UserWarning,
                stacklevel=2,
            )
        self._model = config.backend == "model"  # the model backend's period is compiled whole (model_step)
        self._path: list[tuple[float, float, float]] = []
        self._reset_done = False

    # ------------------------------------------------------------------ reset
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict]:
        """Start an episode; the Random task draws a new contour from the seeded generator.

        ``options``: none are taken (the episode is set by the env's arguments); a non-empty dict is an
        error rather than silently ignored.
        """
        check_no_reset_options(options)
        super().reset(seed=seed)
        self._reset_done = False  # until this reset completes
        cfg = self.config
        if self._fixed_contour is None and self.task == "random":
            self.contour = make_contour("random", self.np_random, cfg.contour_options)
        self._draw = draw = cfg.draw(self.np_random)
        self.law = ContactLaw(draw.stiffness, draw.friction, cfg.tool_radius)
        self._place(draw)
        if cfg.start == "approach":
            episode.approach(cfg, self._rows[1], np.zeros(1, dtype=np.int64), self._approach_period, self._settle)
        obs = np.empty(self.layout.size, dtype=np.float32)
        self._step_kernel.start(self._arrays, self._state, self._params, self._work, obs)
        (x, y), force = self.tool, float(self._state["force"])
        self._path = [(x, y, force)]
        self._reset_done = True
        return obs, episode.info(force, 0.0, self.arc_length, (x, y), int(Termination.none), draw)

    def _place(self, draw: EpisodeDraw) -> None:
        """The episode's state (:func:`episode.place`) and the first reading, at rest (in contact or off the edge)."""
        cfg, law = self.config, self.law
        self._arrays = arrays = self._kernels.ContourArrays.of(self.contour)
        self._rows = params_row, state_row = lay.params_of(cfg), np.zeros(1, dtype=lay.STATE)
        self._params, self._state = params_row[0], state_row[0]  # views of the rows
        self._noise_at = state_row["noise_at"]  # a view: its [0] reads faster than state["noise_at"]
        start = episode.Start.of(self.contour)
        origin = episode.place(cfg, state_row, params_row, start, EpisodeDraw(*(np.array([v]) for v in draw)))
        self.max_steps = int(params_row["max_steps"][0])
        self._callback_arguments = (
            (arrays.pieces, arrays.vertices),
            (cfg.tool_radius, draw.stiffness, draw.friction, self._scratch),
        )
        self._work = Work(np.zeros(self._buffer_size), self._noise, self._scratch)
        x, y = origin[0].tolist()
        self.backend.reset(self.contour, (x, y))
        self._noise_at[0] = NOISE_BLOCK  # no draws yet: the first block is drawn at the first reading
        self._sense(law.force(self.contour, x, y, 0.0, 0.0, int(start.hint[0]))[:2])

    def _sense(self, force: tuple[float, float]) -> float:
        """The wrist sensor's reading of the true contact force ``force`` (N): noise, saturation; returns |F| (N)."""
        self._refill_noise()
        return self._step_kernel.read_sensor(self._state, self._params, self._noise, *force)

    def _approach_period(self, rows: np.ndarray, velocity: np.ndarray) -> None:
        """One approach period (:func:`episode.approach`) of this env under ``velocity[0]`` (m/s)."""
        vx, vy = velocity[0].tolist()
        self._advance(vx, vy)

    def _settle(self, rows: np.ndarray) -> None:
        """The approach's end (:func:`episode.approach`): the frame from the reading, if ``rows`` holds this env."""
        if len(rows):
            self._step_kernel.update_frame(self._state, self._params, *self._measured)

    # ------------------------------------------------------------------- step
    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict]:
        """Apply the normal velocity command of this period; return the reading at its end."""
        if not self._reset_done:
            raise RuntimeError("step: call reset() before the first step()")
        a = self._action(action)
        if self._noisy and self._noise_at[0] >= NOISE_BLOCK:
            self._refill_noise()
        obs = np.empty(self._obs_size, dtype=np.float32)
        if self._model:  # the whole period in one compiled call (step_kernel.model_step)
            params_row, state_row = self._rows
            period = self._model_step(self._arrays, state_row, params_row, self._work, a, obs)
        else:
            period = self._backend_step(a, obs)
        # StepResult's fields, unpacked: naming them (StepResult._make, then attribute reads) is a noticeable part of
        # this step (docs/performance.md#design-measurements-behind-the-code).
        reward_force, reward_effort, code, truncated, force, v_n, arc, x, y = period
        if self.render_mode is not None:
            self._path.append((x, y, force))
            if self.render_mode == "human":  # Gymnasium: human mode shows every step without a render() call
                self.render()
        info = episode.info(force, v_n, arc, (x, y), code, self._draw, reward_force, reward_effort)
        return obs, reward_force + reward_effort, code != 0, truncated, info

    def _backend_step(self, a: float, obs: np.ndarray) -> tuple:
        """The period of a simulating backend (PyBullet): a :class:`~edgefollow.envs.step_layout.StepResult`, flat."""
        params_row, state_row = self._rows
        target_x, target_y, v_n = self._command(state_row, params_row, a)
        moved = self.backend.step((target_x, target_y), self._contact_callback())
        return self._backend_finish(self._arrays, state_row, params_row, self._work, a, v_n, moved, obs)

    def _action(self, action: Any) -> float:
        if type(action) is np.ndarray and action.size == 1:  # the common case, without the ravel
            a = action.item()
            if type(a) is float and math.isfinite(a):
                return -1.0 if a < -1.0 else (1.0 if a > 1.0 else a)
        try:
            (a,) = np.ravel(action).tolist()
        except ValueError:
            raise ValueError(
                f"action: expected 1 value (normalized normal velocity), got shape {np.shape(action)}"
            ) from None
        if not isinstance(a, int | float):
            raise ValueError(f"action: expected a number, got {a!r}")
        a = float(a)
        if not math.isfinite(a):
            raise ValueError(f"action: expected a finite number, got {a}")
        return -1.0 if a < -1.0 else (1.0 if a > 1.0 else a)

    def _advance(self, vx: float, vy: float) -> float:
        """One period under the Cartesian velocity command (vx, vy) m/s (the approach); returns the sensed |F| (N)."""
        sk, state = self._step_kernel, self._state
        if self._noisy and self._noise_at[0] >= NOISE_BLOCK:
            self._refill_noise()
        if self._model:
            return sk.model_advance(self._arrays, state, self._params, self._work, vx, vy)
        return self._move(sk.target(state, self._params, vx, vy))

    def _move(self, target: tuple[float, float]) -> float:
        """The backend moves the tool toward ``target`` (m) for one period; returns the sensed |F| (N)."""
        (x, y), (fx, fy) = self.backend.step(target, self._contact_callback())
        return self._step_kernel.sense(self._arrays, self._state, self._params, self._noise, x, y, fx, fy)

    def _contact_callback(self) -> Any:
        """The backend's contact law for this period, called at every substep (PyBullet's force callback).

        The compiled :func:`step_kernel.substep_force` with the period's arguments bound; the piece hint is
        the one of the period's start.
        """
        head, tail = self._callback_arguments
        return functools.partial(self._substep_force, *head, int(self._state["hint"]), *tail)

    def _refill_noise(self) -> None:
        """A new block of standard normal draws for the sensor noise, from the episode's generator."""
        if self._noisy and self._noise_at[0] >= NOISE_BLOCK:
            self._noise = self.np_random.standard_normal(NOISE_BLOCK)
            self._work = self._work._replace(noise=self._noise)
            self._noise_at[0] = 0

    # ------------------------------------------------------------------ state
    tool = _StatePair("tool", "Tool centre (m), plane coordinates.")
    _frame = _StatePair("frame", "The constraint-frame normal n (unit).")
    _contact_point = _StatePair("point", "The closest contour point (m).")
    _measured = _StatePair("measured", "The sensor reading (N, per axis).")

    @property
    def arc_length(self) -> float:
        """Arc length (m) of the closest contour point."""
        return float(self._state["arc"])

    @property
    def _hint(self) -> int:
        return int(self._state["hint"])

    @_hint.setter
    def _hint(self, value: int) -> None:
        self._state["hint"] = value

    @property
    def speed(self) -> float:
        """The episode's tangential speed v_d (m/s)."""
        return float(self._state["speed"])

    @property
    def stiffness(self) -> float:
        """The episode's total contact stiffness K_t (N/m)."""
        return float(self._state["stiffness"])

    @property
    def steps(self) -> int:
        """Periods stepped in this episode."""
        return int(self._state["steps"])

    # ------------------------------------------------------------ observation
    def preview(self) -> list[float]:
        """x_p(k+i), i = 1..N_p (N): the anticipated force error due to the workpiece position (Yong eq. 2).

        x_p(k+i) = K_t (p(c) - p(c + i v_d T t)): how much less the workpiece would press on the tool
        after i periods of travel along the tangent t without normal correction, p being the static
        engagement of :meth:`ContactLaw.engagement` (|F| / K_t in contact, minus the gap otherwise).
        ``preview_model`` chooses t (docs/design.md §2):

        - ``"geometry"`` (the paper's reading of eq. 2, the default): t = t_e, the true edge tangent at
          the current contact (:meth:`edge_normal`, the frictionless contact normal, rotated by 90°): the
          contour's own geometry ahead, as the spherical tip would meet it. Exactly 0 on a straight
          edge, at any friction.
        - ``"path"``: t = rot90(n) of the force-estimated frame, the tool's own path under the command
          ``v = -v_n n + v_d t``; friction tilts it by atan μ, so on a straight edge it shows the drift.

        Both anticipate the second face of a concave corner or arc before the contact point reaches it
        (docs/design.md §2 compares the two windows at corners and arcs).
        """
        out = np.empty(self.config.preview_steps)
        self._step_kernel.preview_window(self._arrays, self._state, self._params, out, self._scratch)
        return out.tolist()

    def edge_normal(self) -> tuple[float, float]:
        """The true outward edge normal at the contact (unit; workpiece -> tool centre), docs/design.md §2.

        In contact: the direction of the static (frictionless) contact resultant
        (:meth:`ContactLaw.static_contact`): the face or arc normal, the rolling direction at a convex
        vertex, and at a concave corner the penetration-weighted blend of both faces' normals (continuous
        as the load passes from one face to the other). Out of contact: the direction from the closest
        contour point to the tool centre, or, if the centre is on the edge or past it, the contour's
        normal at the contact.
        """
        (x, y), (px, py), (fx, fy) = self.tool, self._contact_point, self._frame
        _, rx, ry = self.law.static_contact(self.contour, x, y, self._hint)
        if rx or ry:
            return rx, ry
        dx, dy = x - px, y - py
        d = math.hypot(dx, dy)
        if d > 0.0 and dx * fx + dy * fy > 0.0:
            return dx / d, dy / d
        return self.contour.normal(self.arc_length)

    # ----------------------------------------------------------------- render
    def render(self) -> np.ndarray | None:
        """The picture of ``render_mode`` (see Rendering in the class docstring); None in human mode or without one."""
        force = getattr(self, "_measured", None)  # None before the first reset
        if self.render_mode == "human":
            show = getattr(self.backend, "show_in_gui", None)
            if show is not None:
                show(force, self._draw.bias_force)
            return None
        if self.render_mode != "rgb_array":
            return None
        camera = getattr(self.backend, "render_rgb", None)
        if camera is not None:  # the PyBullet camera (tiny renderer, works headless)
            return camera(force=force, bias_force=self._draw.bias_force)
        from edgefollow.envs.render import top_down_image

        return top_down_image(self.contour, self._path, self._draw.bias_force)

    def close(self) -> None:
        """Release the backend."""
        self.backend.close()
