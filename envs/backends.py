"""Simulation backends: what moves the tool and measures the contact force for one control period.

A backend's ``step`` receives the Cartesian target of the tool tip (the output of G(z), plane coordinates,
m) and a contact-force callback, and returns the tool position at the end of the period and the force the
wrist sensor reports (N, before sensor noise). :class:`~edgefollow.envs.edge_env.EdgeFollowEnv` steps the
PyBullet backend so, with the compiled law (:func:`~edgefollow.envs.step_kernel.substep_force`, evaluated
at the *actual* tool position every substep) as the callback; on the model backend it runs the whole period
in one compiled call (:func:`~edgefollow.envs.step_kernel.model_step`) and calls only the backend's
``reset`` and ``close``. :mod:`edgefollow.envs.sysid` steps either backend in free space (a zero-force callback).
Contours, observation, reward and termination are shared code (:mod:`edgefollow.envs.step_kernel`).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Protocol

from edgefollow.envs.contours import Contour

from edgefollow.validation import suggest

#: ``(x, y, vx, vy) -> (fx, fy)``: the contact force (N) on a tool at (x, y) m moving with (vx, vy) m/s.
ContactCallback = Callable[[float, float, float, float], tuple[float, float]]


class Backend(Protocol):
    """The interface every backend implements."""

    name: str

    def reset(self, contour: Contour, tool_position: tuple[float, float]) -> None:
        """Place the tool tip at ``tool_position`` (m), at rest, next to ``contour``."""

    def step(
        self, target: tuple[float, float], contact_force: ContactCallback
    ) -> tuple[tuple[float, float], tuple[float, float]]:
        """Advance one control period; return (tool position (m), sensed contact force (N))."""

    def close(self) -> None:
        """Release resources (idempotent)."""


class ModelBackend:
    """The planar model (docs/design.md §1): the tool tip is exactly where G(z) puts it; quasi-static contact.

    The sliding velocity for friction is the tool's mean velocity over the period. The env runs the model
    backend's whole period compiled (:func:`edgefollow.envs.step_kernel.model_step`) and uses this class
    only to place the tool at reset; the system identification (:mod:`edgefollow.envs.sysid`) drives its
    ``step`` as it drives PyBullet's.
    """

    name = "model"

    def __init__(self, period: float) -> None:
        self.period = period
        self._position = (0.0, 0.0)

    def reset(self, contour: Contour, tool_position: tuple[float, float]) -> None:
        """Place the tool at ``tool_position`` (m) at rest."""
        self._position = tool_position

    def step(
        self, target: tuple[float, float], contact_force: ContactCallback
    ) -> tuple[tuple[float, float], tuple[float, float]]:
        """Move to ``target`` and evaluate the contact there."""
        (x0, y0), (x, y) = self._position, target
        self._position = target
        return target, contact_force(x, y, (x - x0) / self.period, (y - y0) / self.period)

    def close(self) -> None:
        """Nothing to release."""


def make_backend(name: str, period: float, tool_radius: float, gui: bool = False) -> Backend:
    """Instantiate backend ``name`` (``"model"`` or ``"pybullet"``); ``gui``: PyBullet's window (no effect on model)."""
    if name == "model":
        return ModelBackend(period)
    if name == "pybullet":
        from edgefollow.envs.bullet import PyBulletBackend  # pybullet is imported only when asked for

        return PyBulletBackend(period=period, tool_radius=tool_radius, render=gui)
    names = ("model", "pybullet")
    raise ValueError(f"backend: expected one of {names}, got {name!r}.{suggest(name, names)}")
