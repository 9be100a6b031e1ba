"""Learned controllers: SB3 training from typed YAML configs, wrappers, saved agents (the zoo).

Public API (imported lazily, so ``import edgefollow.agents`` does not load torch)::

    from edgefollow.agents import TrainConfig, load_config, train, LearnedController, load_agent
    from edgefollow.agents import register_learned_controllers  # "ppo", "ppo@3", "sac", ... in make_controller
    from edgefollow.agents import zoo_seeds, export_to_zoo, train_seeds  # training seeds
"""

from __future__ import annotations

import importlib
from typing import Any

#: Public name -> defining module.
_EXPORTS = {
    "TrainConfig": "edgefollow.agents.config",
    "load_config": "edgefollow.agents.config",
    "apply_overrides": "edgefollow.agents.config",
    "train": "edgefollow.agents.train",
    "TrainResult": "edgefollow.agents.train",
    "LearnedController": "edgefollow.agents.policies",
    "ResidualVecEnv": "edgefollow.agents.wrappers",
    "load_agent": "edgefollow.agents.catalogue",
    "register_learned_controllers": "edgefollow.agents.catalogue",
    "zoo_agents": "edgefollow.agents.catalogue",
    "zoo_seeds": "edgefollow.agents.catalogue",
    "export_to_zoo": "edgefollow.agents.export",
    "train_seeds": "edgefollow.agents.seeds",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    if name not in _EXPORTS:
        raise AttributeError(f"module 'edgefollow.agents' has no attribute {name!r}")
    return getattr(importlib.import_module(_EXPORTS[name]), name)
