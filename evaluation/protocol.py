"""The controller protocol, checked from the runner's side: every ``predict`` result is what SB3's is.

A controller's ``predict(observation, state, episode_start, deterministic)`` must return the pair
``(actions, state)``, with one finite action in [-1, 1] per observation row: shape ``(1,)`` for one
observation ``(obs_dim,)``, ``(n_envs, 1)`` for a batch ``(n_envs, obs_dim)``. A controller that breaks
it gets one :class:`ControllerError` naming the controller, what it returned and what is expected,
instead of an error deep inside the env or the executor.
"""

from __future__ import annotations

from typing import Any

import numpy as np


class ControllerError(ValueError):
    """A controller broke the policy protocol; the message names it (one line)."""


def _describe(value: Any) -> str:
    if isinstance(value, np.ndarray):
        return f"an array of shape {value.shape} ({value.dtype})"
    if isinstance(value, tuple | list):
        return f"a {type(value).__name__} of {len(value)} items"
    return f"{type(value).__name__} {value!r}"[:120]


def checked_actions(name: str, returned: Any, rows: int | None) -> Any:
    """The actions of a ``predict`` result, as returned, once checked: (1,) (``rows`` None) or (rows, 1) values.

    Args:
        name: The controller's spec, named in the error.
        returned: What ``predict`` returned.
        rows: The batch's row count, or None for a single observation.

    Raises:
        ControllerError: not an ``(actions, state)`` pair, the wrong number of actions, or a non-finite one.
    """
    expected = "(1,)" if rows is None else f"({rows}, 1)"
    if not isinstance(returned, tuple | list) or len(returned) != 2:
        raise ControllerError(
            f"controller {name!r}: predict returned {_describe(returned)}; expected the pair (actions, state), "
            f"actions of shape {expected}, as stable-baselines3's predict returns"
        )
    try:
        actions = np.asarray(returned[0], dtype=np.float64)
    except (TypeError, ValueError):
        found = _describe(returned[0])
        raise ControllerError(
            f"controller {name!r}: predict returned actions {found}; expected numbers, shape {expected}"
        ) from None
    if actions.size != (1 if rows is None else rows):
        raise ControllerError(
            f"controller {name!r}: predict returned actions of shape {actions.shape}; expected {expected} "
            "(one action per observation row)"
        )
    if not np.isfinite(actions).all():
        bad = actions[~np.isfinite(actions)].ravel()[0]
        raise ControllerError(f"controller {name!r}: predict returned a non-finite action ({bad}); expected finite "
                              "actions in [-1, 1]")  # fmt: skip
    return returned[0]
