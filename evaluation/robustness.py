"""The robustness suite: every controller under one perturbation at a time of the env's physics and sensing.

Every controller is designed (classical) or trained (learned) for the nominal env: K_t = 13,850 N/m,
μ = 0.07, sensor noise 0.1 N, no extra sensor delay, f_d = 12 N. The suite changes one of them at a time
(:data:`AXES`), none of which the controller was designed or trained for (``ppo_stiffness`` saw random
stiffness in training: it is the one exception, and says so in its name):

* ``stiffness`` 1,000-200,000 N/m, the stiffness study's grid (``evaluation/stiffness.py``; its linear
  predictions and stability map stay there, the simulated tolerable speeds are this axis). The preview
  keeps its nominal scale (``preview_stiffness`` = 13,850 N/m): a controller's look-ahead assumes the
  stiffness it was designed for;
* ``friction`` μ = 0-0.2;
* ``force_noise_std`` 2 and 3 times the default 0.1 N;
* ``measurement_delay`` one to three extra control periods between the reading and the controller (the
  third is one beyond the two a wrist sensor's filter and bus add: how far past the standard controller
  an agent holds);
* ``bias_force`` 8-16 N (the excessive-force band follows it: 2 f_d - min_force).

Each (controller, task, perturbation) gets the leaderboard's tolerable-speed search (low speeds,
coarse scan, bisection, probes above the failure; :mod:`edgefollow.evaluation.speed`) and the rms force
error at 20 mm/s, with the failure reason. A learned agent named without a seed runs over its training
seeds and is aggregated as on the leaderboard (IQM, 95 % interval). The default runs on the model backend
(the planar loop: 14 controllers x 23 conditions would take hours on PyBullet) on Curved and Step (the
concave corner, where learned agents fail at low speed) with seeds 0-2. A zoo agent of :data:`LEARNED`
whose folder is absent (``ppo_robust`` before it is trained) is left out of the default controllers, with a
warning naming it.

What the table says (where each controller breaks, whether it holds wherever the standard controller
holds) is :mod:`edgefollow.evaluation.robustness_summary`'s.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import pathlib
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from edgefollow.envs.config import EnvConfig
from edgefollow.envs.loop import TOTAL_STIFFNESS_N_PER_M
from edgefollow.evaluation.config import (
    CLASSICAL_CONTROLLERS,
    REFERENCE_CONTROLLER,
    TRACE_SPEED_M_S,
    EvaluateConfig,
    SearchGrid,
    seeded_agents,
)
from edgefollow.evaluation.controllers import with_agent_options, without_agent_options
from edgefollow.evaluation.leaderboard import SETTING_COLUMNS, Row, Schema, fmt
from edgefollow.evaluation.provenance import PROVENANCE_COLUMNS
from edgefollow.evaluation.runner import Setting
from edgefollow.evaluation.stiffness import STIFFNESS_GRID_N_M
from edgefollow.evaluation.sweep import EvaluationResults, Study, run_studies

#: The nominal env every perturbation starts from.
NOMINAL = EnvConfig()


@dataclass(frozen=True)
class Axis:
    """One perturbed env argument: its values (the nominal one excluded), unit and fixed companions."""

    name: str
    values: tuple[float, ...]
    unit: str
    companions: tuple[tuple[str, Any], ...] = ()

    @property
    def nominal(self) -> Any:
        """The env default of this argument."""
        return getattr(NOMINAL, self.name)


AXES = (
    Axis(
        "stiffness",
        tuple(k for k in STIFFNESS_GRID_N_M if k != TOTAL_STIFFNESS_N_PER_M),
        "N/m",
        (("preview_stiffness", TOTAL_STIFFNESS_N_PER_M),),
    ),
    Axis("friction", (0.0, 0.035, 0.14, 0.2), ""),
    Axis("force_noise_std", (0.2, 0.3), "N"),
    Axis("measurement_delay", (1, 2, 3), "periods"),
    Axis("bias_force", (8.0, 10.0, 14.0, 16.0), "N"),
)
AXIS_NAMES = tuple(a.name for a in AXES)
#: The learned agents of the suite (each with the preview length and window it was trained for); the
#: default controllers leave out those the zoo does not hold (:func:`default_controllers`).
LEARNED = (
    "ppo", "ppo_robust", "ppo_adaptive", "ppo_residual", "sac", "ppo_stiffness", "ppo_np10", "ppo_nopreview", "ppo_path"
)  # fmt: skip
#: The constrained MPCs solve a QP per env and period, far slower in a batch than the suite's other
#: controllers (their 80,000 episodes alone take longer than the rest together): ``--controllers mpc`` runs them.
SLOW_CONTROLLERS = ("mpc", "mpc_long")
CONTROLLERS = (*(c for c in CLASSICAL_CONTROLLERS if c not in SLOW_CONTROLLERS), *LEARNED)
#: The controller the others are held against (``against_the_standard``): Yong's standard LQ preview loop.
STANDARD = "standard"
#: Below this fraction of its nominal tolerable speed a controller counts as broken by a perturbation.
BREAK_RATIO = 0.5
#: The nominal condition's label in the table.
NOMINAL_LABEL = "nominal"


def default_controllers() -> tuple[str, ...]:
    """:data:`CONTROLLERS` without the :data:`LEARNED` agents absent from the zoo (a warning names them)."""
    from edgefollow.agents.catalogue import ZOO_DIR, zoo_agents

    present = set(zoo_agents())
    absent = [name for name in LEARNED if name not in present]
    if absent:
        warnings.warn(
            f"robustness: the zoo ({ZOO_DIR}) has no {', '.join(absent)}; the suite runs without them",
            stacklevel=3,
        )
    return tuple(c for c in CONTROLLERS if c not in absent)


@dataclass(frozen=True)
class RobustnessConfig:
    """Everything that decides the suite's numbers (hashed into its rows' ``config_sha256``)."""

    controllers: tuple[str, ...] = field(default_factory=default_controllers)
    tasks: tuple[str, ...] = ("curved", "step")
    backend: str = "model"
    seeds: tuple[int, ...] = (0, 1, 2)
    training_seeds: tuple[int, ...] = (0, 1, 2, 3, 4)
    axes: tuple[str, ...] = AXIS_NAMES
    search: SearchGrid = SearchGrid()
    trace_speed_m_s: float = TRACE_SPEED_M_S
    reference_controller: str = REFERENCE_CONTROLLER
    classical_preview_steps: int = 5
    extra: dict[str, Any] = field(default_factory=dict)

    def validate(self) -> None:
        """Raise ``ValueError`` naming the first invalid field (controllers, tasks, axes, seeds)."""
        from edgefollow.validation import suggest

        for name in self.axes:
            if name not in AXIS_NAMES:
                raise ValueError(
                    f"axes: expected names from {AXIS_NAMES}, got {name!r}.{suggest(str(name), AXIS_NAMES)}"
                )
        self.evaluate_config().validate()

    def evaluate_config(self) -> EvaluateConfig:
        """The leaderboard config whose speeds (search, trace) and statistics the suite uses."""
        return EvaluateConfig(
            controllers=self.controllers,
            path_controllers=(),
            tasks=self.tasks,
            backend=self.backend,
            seeds=self.seeds,
            trace_seed=self.seeds[0] if self.seeds else 0,
            trace_speed_m_s=self.trace_speed_m_s,
            sweep_speeds_m_s=(),
            search=self.search,
            training_seeds=self.training_seeds,
            reference_controller=self.reference_controller,
        )

    def to_dict(self) -> dict[str, Any]:
        """Plain data (for the hash and the saved config)."""
        data = dataclasses.asdict(self)
        data["axis_values"] = {a.name: list(a.values) for a in AXES if a.name in self.axes}
        data["nominal_env"] = dataclasses.asdict(EnvConfig.from_kwargs({"backend": self.backend}))
        return data


def config_sha256(config: RobustnessConfig) -> str:
    """SHA-256 of the canonical JSON of the suite's config (axes' values and the nominal env included)."""
    return hashlib.sha256(json.dumps(config.to_dict(), sort_keys=True, default=repr).encode()).hexdigest()


def conditions(config: RobustnessConfig) -> list[tuple[str, Any, tuple[tuple[str, Any], ...]]]:
    """(axis, value, env options) of every condition: the nominal one first, then each axis's values."""
    out: list[tuple[str, Any, tuple[tuple[str, Any], ...]]] = [(NOMINAL_LABEL, "", ())]
    for axis in AXES:
        if axis.name in config.axes:
            for value in axis.values:
                out.append((axis.name, value, tuple(sorted(((axis.name, value), *axis.companions)))))
    return out


def agent_layout(spec: str, default_steps: int) -> tuple[int, str]:
    """(N_p, preview window) a controller runs with: a zoo agent's own, else ``default_steps`` and geometry.

    Read from the agent's ``config.yaml`` only: loading the network here (torch) before the executor
    starts its worker processes leaves them a copy of torch's OpenMP pool that deadlocks.
    """
    import yaml
    from edgefollow.agents.catalogue import ZOO_DIR, agent_dir
    from edgefollow.agents.config import TrainConfig
    from edgefollow.agents.policies import CONFIG_FILE, inference_env_config, observation_layout

    base = spec.partition("@")[0]
    if not ((ZOO_DIR / base).is_dir() or pathlib.Path(spec).exists()):  # a zoo name, a run folder or a .zip
        return default_steps, NOMINAL.preview_model
    config = TrainConfig.from_dict(yaml.safe_load((agent_dir(spec) / CONFIG_FILE).read_text()), CONFIG_FILE)
    return observation_layout(config)[0], inference_env_config(config).preview_model


def suite_studies(config: RobustnessConfig, seeded: dict[str, tuple[str, ...]]) -> tuple[Study, ...]:
    """Every (condition, controller, task[, training seed]) study, in that order."""
    layouts = {c: agent_layout(c, config.classical_preview_steps) for c in config.controllers}
    out = []
    for _, _, options in conditions(config):
        for controller in config.controllers:
            steps, model = layouts[controller]
            for task in config.tasks:
                for spec in seeded.get(controller, (controller,)):
                    own = with_agent_options(controller, options)
                    out.append(Study(Setting(spec, task, config.backend, steps, own, model), config.seeds))
    return tuple(out)


def run_suite(config: RobustnessConfig, executor: Any) -> EvaluationResults:
    """Run every study of the suite on ``executor``."""
    config.validate()
    evaluate = config.evaluate_config()
    seeded = seeded_agents(evaluate, config.controllers)
    return run_studies(evaluate, suite_studies(config, seeded), (), seeded, executor)


ROBUSTNESS = Schema(
    "robustness.csv",
    (
        "perturbation",
        "value",
        "unit",
        *SETTING_COLUMNS,
        "top_speed_mm_s",
        "top_speed_ci_low_mm_s",
        "top_speed_ci_high_mm_s",
        "nominal_top_speed_mm_s",
        "ratio_to_nominal",
        "at_cap",
        "low_speed_failure_mm_s",
        "failure_reason",
        "monotone",
        "highest_pass_mm_s",
        "rms_force_error_n",
        "success_rate_at_trace",
        "trace_speed_mm_s",
        "n_seeds",
        "seeds",
        "training_seeds",
        *PROVENANCE_COLUMNS,
    ),
    key=("perturbation", "value", *SETTING_COLUMNS),
    numeric=("value", "preview_steps"),
    legacy=(),
)


#: The aggregate-only columns (an interval over training seeds) a seed's row leaves out.
SEED_DROPPED = ("top_speed_ci_low_mm_s", "top_speed_ci_high_mm_s")
#: One row per training seed of the agents aggregated in ``robustness.csv`` (``agent`` = its zoo name,
#: ``controller`` the seed's spec, ``ratio_to_nominal`` against that seed's own nominal speed, and what the
#: scan above the low speeds found, ``search_speed_mm_s``, as in ``leaderboard_seeds.csv``).
ROBUSTNESS_SEEDS = Schema(
    "robustness_seeds.csv",
    (
        "agent",
        "training_seed",
        *(
            name
            for c in ROBUSTNESS.columns
            if c not in SEED_DROPPED
            for name in ((c, "search_speed_mm_s") if c == "low_speed_failure_mm_s" else (c,))
        ),
    ),
    key=("agent", "training_seed", "perturbation", "value", *SETTING_COLUMNS),
    numeric=("training_seed", "value", "preview_steps"),
    legacy=(),
)


def suite_rows(results: EvaluationResults, config: RobustnessConfig, provenance: Row) -> list[Row]:
    """One row per (condition, controller, task): the leaderboard's row (aggregated over training seeds)."""
    from edgefollow.evaluation.tables import leaderboard_rows

    return _condition_rows(results, config, lambda part: leaderboard_rows(part, provenance))


def suite_seed_rows(results: EvaluationResults, config: RobustnessConfig, provenance: Row) -> list[Row]:
    """One row per (condition, agent, training seed, task) of the agents run over training seeds.

    The per-seed rows that :func:`suite_rows` aggregates, each with its ratio to the same seed's nominal speed.
    """
    from edgefollow.evaluation.tables import seed_rows

    return _condition_rows(results, config, lambda part: seed_rows(part, provenance))


def _condition_rows(
    results: EvaluationResults, config: RobustnessConfig, make_rows: Callable[[EvaluationResults], list[Row]]
) -> list[Row]:
    """``make_rows`` of each condition's studies, labelled with the condition and their ratio to nominal."""
    label = {options: (axis, value) for axis, value, options in conditions(config)}
    rows: list[Row] = []
    for options in label:
        ours = tuple(s for s in results.main if without_agent_options(s.setting.env_options) == options)
        part = dataclasses.replace(results, main=ours)
        for row in make_rows(part):
            axis, value = label[options]
            unit = next((a.unit for a in AXES if a.name == axis), "")
            rows.append({**row, "perturbation": axis, "value": fmt(value) if value != "" else "", "unit": unit})
    nominal = {setting_key(r): r for r in rows if r["perturbation"] == NOMINAL_LABEL}
    for row in rows:
        base = nominal.get(setting_key(row))
        if base is not None:
            row["nominal_top_speed_mm_s"] = base["top_speed_mm_s"]
            reference = float(base["top_speed_mm_s"])
            row["ratio_to_nominal"] = fmt(float(row["top_speed_mm_s"]) / reference, 2) if reference > 0 else ""
    return rows


def setting_key(row: Row) -> tuple[str, ...]:
    """The setting columns of a row (controller, task, backend, preview steps and window)."""
    return tuple(row[c] for c in SETTING_COLUMNS)
