"""Classical baselines: plant models, LQ preview + Kalman design, stability bounds, policies.

``import edgefollow.baselines`` stays light (NumPy, SciPy, python-control; no torch, no SB3, no
matplotlib): reports and the CLI live in :mod:`~edgefollow.baselines.report` and
:mod:`~edgefollow.baselines.commands`, imported on demand.
"""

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
