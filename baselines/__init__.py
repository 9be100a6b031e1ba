"""Classical baselines: plant models, LQ preview + Kalman design, stability bounds, policies.

``import edgefollow.baselines`` is light: the public names below are imported from their modules on
first use (PEP 562), and python-control (slow to import, with scipy.signal and matplotlib.pyplot) only
when a design or an analysis is computed, so that the CLI's usage errors stay fast. Reports and the
CLI live in :mod:`~edgefollow.baselines.report` and :mod:`~edgefollow.baselines.commands`.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # the real names for type checkers; at run time __getattr__ imports them
    from edgefollow.baselines.design import PreviewDesign, design_fdp, design_fep
    from edgefollow.baselines.policies import Policy, PreviewController, StandardController
    from edgefollow.baselines.registry import (
        CONTROLLER_NAMES,
        CONTROLLERS,
        controller_names,
        discover_learned_controllers,
        make_controller,
        register_controller,
    )
    from edgefollow.baselines.stability import (
        closed_loop_poles,
        limiting_force,
        max_stable_gain,
        rigid_bound,
        small_gain_bound,
    )

#: Public name -> defining module.
_EXPORTS = {
    "PreviewDesign": "edgefollow.baselines.design",
    "design_fdp": "edgefollow.baselines.design",
    "design_fep": "edgefollow.baselines.design",
    "Policy": "edgefollow.baselines.policies",
    "PreviewController": "edgefollow.baselines.policies",
    "StandardController": "edgefollow.baselines.policies",
    "CONTROLLER_NAMES": "edgefollow.baselines.registry",
    "CONTROLLERS": "edgefollow.baselines.registry",
    "controller_names": "edgefollow.baselines.registry",
    "discover_learned_controllers": "edgefollow.baselines.registry",
    "make_controller": "edgefollow.baselines.registry",
    "register_controller": "edgefollow.baselines.registry",
    "closed_loop_poles": "edgefollow.baselines.stability",
    "limiting_force": "edgefollow.baselines.stability",
    "max_stable_gain": "edgefollow.baselines.stability",
    "rigid_bound": "edgefollow.baselines.stability",
    "small_gain_bound": "edgefollow.baselines.stability",
}

__all__ = [
    "CONTROLLERS",
    "CONTROLLER_NAMES",
    "Policy",
    "PreviewController",
    "PreviewDesign",
    "StandardController",
    "closed_loop_poles",
    "controller_names",
    "discover_learned_controllers",
    "design_fdp",
    "design_fep",
    "limiting_force",
    "make_controller",
    "max_stable_gain",
    "register_controller",
    "rigid_bound",
    "small_gain_bound",
]


def __getattr__(name: str) -> Any:
    if name not in _EXPORTS:
        raise AttributeError(f"module 'edgefollow.baselines' has no attribute {name!r}")
    value = getattr(importlib.import_module(_EXPORTS[name]), name)
    globals()[name] = value  # later look-ups skip __getattr__
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *_EXPORTS})
