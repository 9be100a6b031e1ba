"""The controller catalogue: ``make_controller(name, env, **kwargs)`` and ``register_controller``.

Built-in (classical) controllers, Yong §4:

| name | controller | design |
|---|---|---|
| ``standard`` | lead compensator H(z), eq. (17) | root locus (fixed, :mod:`plants`) |
| ``fep`` | LQ preview + Kalman, u through H(z) (FEP) | ρ_c = 45.7, N_p = env's ``preview_steps`` |
| ``fdp`` | LQ preview + Kalman, u = K_t v_n (FDP) | ρ_c = 17,370, N_p = env's ``preview_steps`` |
| ``fep_nopreview`` / ``fdp_nopreview`` | the same with N_p = 0 (window ignored) | LQ + Kalman only |
| ``compliance`` | Kazerooni's compliance controller | :mod:`compliance` |
| ``mpc`` | constrained MPC on FDP's model, Kalman filter and window | FDP's cost, horizon N = N_p, OSQP |
| ``mpc_long`` | the same with horizon 20 (preview: min(20, env's N_p)) | :mod:`mpc` |

Preview designs are computed at construction. N_p defaults to the env's ``preview_steps``; a
requested ``preview_steps`` larger than the env's window is reduced to the env's (with a warning),
since the controller can only use what the observation holds. Other packages add controllers (e.g.
learned agents, "ppo") with :func:`register_controller`; a factory is called as ``factory(env, **kwargs)``.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from typing import Any

from edgefollow.baselines.design import (
    FDP_NOISE_RATIO,
    FDP_WEIGHT_RATIO,
    FEP_NOISE_RATIO,
    FEP_WEIGHT_RATIO,
    design_fdp,
    design_fep,
)
from edgefollow.baselines.policies import Policy, PreviewController, StandardController, env_config

from edgefollow.validation import suggest

LONG_HORIZON_STEPS: int = 20
"""Horizon and preview N of ``mpc_long`` (periods); its preview is capped by the env's window."""

ControllerFactory = Callable[..., Policy]
"""``factory(env, **kwargs) -> Policy``."""


def _standard(env: Any) -> Policy:
    return StandardController(env)


def _preview_steps(env: Any, preview_steps: int | None) -> int:
    available = env_config(env).preview_steps
    if preview_steps is None:
        return available
    if preview_steps > available:
        warnings.warn(
            f"preview_steps: the env's window holds N_p = {available} < {preview_steps} requested; "
            f"designing for N_p = {available}",
            stacklevel=3,
        )
        return available
    return preview_steps


def _fep(
    env: Any,
    preview_steps: int | None = None,
    rebase: bool = True,
    rho: float = FEP_WEIGHT_RATIO,
    noise_ratio: float = FEP_NOISE_RATIO,
) -> Policy:
    design = design_fep(_preview_steps(env, preview_steps), rho=rho, noise_ratio=noise_ratio)
    return PreviewController(env, design, "fep", rebase=rebase)


def _fdp(
    env: Any,
    preview_steps: int | None = None,
    rebase: bool = True,
    rho: float = FDP_WEIGHT_RATIO,
    noise_ratio: float = FDP_NOISE_RATIO,
) -> Policy:
    design = design_fdp(_preview_steps(env, preview_steps), rho=rho, noise_ratio=noise_ratio)
    return PreviewController(env, design, "fdp", rebase=rebase)


def _fep_nopreview(env: Any, rho: float = FEP_WEIGHT_RATIO, noise_ratio: float = FEP_NOISE_RATIO) -> Policy:
    return PreviewController(env, design_fep(0, rho=rho, noise_ratio=noise_ratio), "fep")


def _fdp_nopreview(env: Any, rho: float = FDP_WEIGHT_RATIO, noise_ratio: float = FDP_NOISE_RATIO) -> Policy:
    return PreviewController(env, design_fdp(0, rho=rho, noise_ratio=noise_ratio), "fdp")


def _mpc(env: Any, horizon: int | None = None, preview_steps: int | None = None, **kwargs: Any) -> Policy:
    from edgefollow.baselines.mpc import MPCController  # OSQP is imported when a QP is built

    steps = _preview_steps(env, preview_steps)
    design = design_fdp(steps)
    return MPCController(env, design, max(steps, 1) if horizon is None else horizon, **kwargs)


def _mpc_long(env: Any, **kwargs: Any) -> Policy:
    steps = min(LONG_HORIZON_STEPS, env_config(env).preview_steps)  # the window the observation holds
    return _mpc(env, horizon=LONG_HORIZON_STEPS, preview_steps=steps, **kwargs)


def _compliance(env: Any, **kwargs: Any) -> Policy:
    from edgefollow.baselines.compliance import ComplianceController

    return ComplianceController(env, **kwargs)


CONTROLLERS: dict[str, ControllerFactory] = {
    "standard": _standard,
    "fep": _fep,
    "fdp": _fdp,
    "fep_nopreview": _fep_nopreview,
    "fdp_nopreview": _fdp_nopreview,
    "compliance": _compliance,
    "mpc": _mpc,
    "mpc_long": _mpc_long,
}
"""Name -> factory; extended by :func:`register_controller`."""

CONTROLLER_NAMES: tuple[str, ...] = tuple(CONTROLLERS)
"""The built-in classical controllers (:func:`controller_names` also lists registered ones)."""


def controller_names() -> tuple[str, ...]:
    """Every controller name currently registered, built-in first."""
    return tuple(CONTROLLERS)


def register_controller(name: str, factory: ControllerFactory, *, overwrite: bool = False) -> None:
    """Add a controller to the catalogue.

    Args:
        name: The name used by :func:`make_controller` (e.g. "ppo").
        factory: ``factory(env, **kwargs)`` returning a policy with SB3's ``predict``.
        overwrite: Replace an existing entry instead of raising.

    Raises:
        ValueError: If ``name`` is empty or taken (and not ``overwrite``), or ``factory`` is not callable.
    """
    if not isinstance(name, str) or not name:
        raise ValueError(f"name: expected a non-empty string, got {name!r}")
    if not callable(factory):
        raise ValueError(f"factory: expected a callable factory(env, **kwargs), got {type(factory).__name__}")
    if name in CONTROLLERS and not overwrite:
        raise ValueError(f"name: controller {name!r} is already registered; pass overwrite=True to replace it")
    CONTROLLERS[name] = factory


def make_controller(name: str, env: Any, **kwargs: Any) -> Policy:
    """Build the controller ``name`` for ``env`` (designs are computed here, for the env's N_p).

    Args:
        name: One of :func:`controller_names`.
        env: The env, vector env or ``EnvConfig`` whose static configuration the controller reads.
        **kwargs: Passed to the factory (preview controllers: ``preview_steps``, ``rebase``, ``rho``,
            ``noise_ratio``; the no-preview ones: ``rho``, ``noise_ratio``). Unknown ones raise TypeError.

    Returns:
        The policy.

    Raises:
        ValueError: If ``name`` is unknown (with a "did you mean"; for a saved agent's unknown training
            seed, ``"ppo@9"``, naming the seeds present).
    """
    if not isinstance(name, str):
        found = f"{type(name).__name__} {name!r}"
        raise ValueError(f"name: expected a controller name (a string such as 'fdp'), got {found}")
    if name not in CONTROLLERS:
        discover_learned_controllers()
    if name not in CONTROLLERS:
        check_learned_seed(name)
        raise ValueError(unknown_controller(name))
    return CONTROLLERS[name](env, **kwargs)


def unknown_controller(name: str, alternatives: str = "") -> str:
    """The error for a controller name the registry does not know: the names (each agent once), a "did you mean".

    ``alternatives``: the other accepted forms, named in the message (e.g. "a saved model path").
    """
    names = controller_names()
    listed = tuple(dict.fromkeys(known.partition("@")[0] for known in names))
    seeds = " (a saved agent's training seed k: '<name>@k', e.g. 'ppo@3')" if len(listed) < len(names) else ""
    other = f", {alternatives}" if alternatives else ""
    return f"controller: expected one of {', '.join(listed)}{seeds}{other}; got {name!r}.{suggest(name, names)}"


#: The entry-point group through which installed packages add controllers: each entry point names a
#: function that registers them (the zoo's: ``edgefollow.agents.catalogue:register_learned_controllers``).
PLUGIN_GROUP = "edgefollow.controllers"
#: Checks that raise a more precise error than "unknown controller" for a name (see :func:`register_name_check`).
NAME_CHECKS: list[Callable[[str], None]] = []


def discover_learned_controllers() -> None:
    """Let every installed plugin (entry points of :data:`PLUGIN_GROUP`) register its controllers.

    Learned agents live in a layer above this one (:mod:`edgefollow.agents`), so the catalogue never
    imports them: the agents package declares its registration as an entry point, called here only
    when a name is not yet known.
    """
    from importlib.metadata import entry_points

    for point in entry_points(group=PLUGIN_GROUP):
        point.load()()


def register_name_check(check: Callable[[str], None]) -> None:
    """Add ``check(name)``, run on a name no controller has, to raise a plugin's own error (e.g. a missing seed)."""
    if check not in NAME_CHECKS:
        NAME_CHECKS.append(check)


def check_learned_seed(name: str) -> None:
    """Run the plugins' checks on an unknown ``name`` (the zoo's names the seeds it has for ``"<agent>@<k>"``)."""
    for check in NAME_CHECKS:
        check(name)
