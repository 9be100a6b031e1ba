"""The typed configuration of an evaluation run, its YAML form and its hash (SI units: m/s).

The resolved configuration is saved beside the results (``evaluate_config.yaml``). Its
``experiment`` part and the resolved ``env`` arguments (env defaults included) decide every number in
the result files and are hashed into ``config_sha256``; the ``execution`` part (executor, workers)
only decides how fast they are produced.
"""

from __future__ import annotations

import dataclasses
import hashlib
import numbers
import pathlib
from dataclasses import dataclass, field
from typing import Any

import yaml
from edgefollow.agents.config import describe_value
from edgefollow.envs.config import MAX_TANGENTIAL_SPEED_M_S, PREVIEW_MODELS, EnvConfig
from edgefollow.envs.tasks import TASK_NAMES
from edgefollow.envs.test_split import TEST_SPLIT_NAMES, TEST_TASK

from edgefollow.validation import is_number, suggest

#: Classical controllers of the baselines registry: the paper's, Kazerooni's compliance controller, then the
#: constrained MPC on FDP's model (horizon N_p and 20).
CLASSICAL_CONTROLLERS = ("standard", "fep", "fdp", "fep_nopreview", "fdp_nopreview", "compliance", "mpc", "mpc_long")
#: The classical controllers of the default grid: the paper's three, Kazerooni's and the constrained MPC. The
#: no-preview variants of FEP and FDP are in ``--protocol full`` (the preview study has their N_p = 0 too), and
#: so is ``mpc_long`` (with the N_p = 20 window its horizon needs; at N_p = 5 it is ``mpc``).
DEFAULT_CLASSICAL = ("standard", "fep", "fdp", "compliance", "mpc")
#: Saved learned agents in the default grid, each over its five training seeds: the headline PPO (the
#: nominal recipe), ``ppo_robust`` (trained on every robustness axis and 2-500 mm/s) and ``ppo_adaptive``
#: (a residual on FDP with a long memory, a privileged critic and a widening curriculum): what the
#: randomization buys and costs, and what adaptation adds. The others (``ppo_residual``, ``sac``,
#: ``ppo_stiffness``, ``ppo_np10``, ``ppo_nopreview``, ``ppo_path``) are in ``--protocol full`` (or
#: ``--controllers ...``): five training seeds x 2 and 5 mm/s of every one would take the main command past
#: its budget on PyBullet.
DEFAULT_LEARNED = ("ppo", "ppo_robust", "ppo_adaptive")
#: Also evaluated with the path preview window (docs/design.md §2), beside the default geometry window.
PATH_CONTROLLERS = ("fep", "fdp")
#: Zoo agents trained on the path window: ``--controllers`` runs them with that window only.
PATH_AGENTS = ("ppo_path",)
#: Yong §5 tests at 15, 20 and 23 mm/s and shows traces at 20 mm/s (Figs. 5-7, 10-12, 14-16).
TRACE_SPEED_M_S = 0.020
#: Fig. 8 / 17 sweep: 10 ... 100 mm/s in 10 mm/s steps.
SWEEP_SPEEDS_M_S = tuple(round(0.010 * k, 3) for k in range(1, 11))
#: Seeds of the evaluation (every env reset is seeded with one of them).
DEFAULT_SEEDS = (0, 1, 2, 3, 4)
#: The tolerable speed needs every one of at least this many seeds to succeed.
MIN_SEEDS_FOR_TOLERABLE_SPEED = 5
#: Preview lengths of the preview study, N_p = 0 ... 20.
STUDY_PREVIEW_STEPS = tuple(range(21))
#: The preview study runs on fewer seeds to fit the 15-minute budget on the PyBullet backend.
STUDY_SEEDS = (0, 1, 2)
EXECUTORS = ("local", "ray")
#: A contour of the public test split as an evaluation task: "test:<name>" (EdgeFollow/Test-v0 with
#: ``contour_options={"name": <name>}``); ``--tasks test`` means all of them.
TEST_TASK_PREFIX = f"{TEST_TASK}:"
TEST_TASKS = tuple(f"{TEST_TASK_PREFIX}{name}" for name in TEST_SPLIT_NAMES)
#: Every task an evaluation accepts: the catalogue's, then the test split's contours.
EVAL_TASKS = (*TASK_NAMES, *TEST_TASKS)
#: Training seeds of every zoo agent in the grid (agents/zoo/<name>/seed<k>/), aggregated per row.
TRAINING_SEEDS = (0, 1, 2, 3, 4)
#: The reference of the probability of improvement: the paper's best controller.
REFERENCE_CONTROLLER = "fdp"
#: Low speeds a controller must also complete (m/s): a loop that only works fast is not "fine" at 2 mm/s.
LOW_SPEEDS_M_S = (0.002, 0.005)
#: Coarse speeds evaluated above the first failure, to find passes there (learned controllers).
PROBE_ABOVE = 3
#: Rounding slack (in grid steps) when checking that search speeds lie on the grid.
GRID_TOLERANCE = 1e-6


@dataclass(frozen=True)
class SearchGrid:
    """The tolerable-speed search grid (m/s): coarse scan from ``start`` then bisection."""

    start_m_s: float = 0.010  # first coarse speed
    coarse_step_m_s: float = 0.010  # coarse scan step
    resolution_m_s: float = 0.001  # bisection resolution (1 mm/s)
    maximum_m_s: float = MAX_TANGENTIAL_SPEED_M_S  # the cap, 500 mm/s: see MAX_TANGENTIAL_SPEED_M_S
    low_speeds_m_s: tuple[float, ...] = LOW_SPEEDS_M_S  # must pass too (a failure there: tolerable speed 0)
    probe_above: int = PROBE_ABOVE  # coarse speeds run above the first failure (non-monotone results)


@dataclass(frozen=True)
class PreviewStudy:
    """Tolerable speed and rms at the trace speed of preview controllers vs preview length N_p."""

    enabled: bool = True
    controllers: tuple[str, ...] = ("fep", "fdp")
    tasks: tuple[str, ...] = ("step", "curved")
    preview_steps: tuple[int, ...] = STUDY_PREVIEW_STEPS
    seeds: tuple[int, ...] = STUDY_SEEDS


@dataclass(frozen=True)
class EvaluateConfig:
    """Everything that decides the numbers of an evaluation run.

    Attributes:
        controllers: Registry names, SB3 ``.zip`` paths or ``module:factory`` specs.
        tasks: Task names (``edgefollow.envs.TASK_NAMES``) or test-split contours ("test:wave", :data:`TEST_TASKS`).
        backend: Env backend ("model" or "pybullet").
        preview_steps: N_p of the main (leaderboard) runs.
        preview_model: The preview window of every controller's runs ("geometry", the paper's; or "path").
        path_controllers: Controllers also run with the path window (leaderboard, sweeps, comparison),
            reported beside the default rows with ``preview_model`` = path; () for none.
        seeds: Evaluation seeds; tolerable speed requires success on all of them.
        trace_speed_m_s: Speed (m/s) of the leaderboard rms and the force-error traces.
        trace_seed: Seed whose trace is drawn.
        sweep_speeds_m_s: Speeds (m/s) of the rms-vs-speed sweep.
        search: The tolerable-speed search grid.
        preview_study: The preview-length study.
        env_options: Extra env keyword arguments for every run (e.g. ``friction``).
        training_seeds: Training seeds of the zoo agents named without a seed (``"ppo"``): each runs as
            ``"ppo@k"`` for every k, and the leaderboard row aggregates them (IQM, bootstrap interval,
            probability of improvement; :mod:`edgefollow.evaluation.statistics`). () runs the bare name
            (seed 0) as one agent. A name with a seed (``"ppo@3"``) is always one agent.
        reference_controller: The controller the probability of improvement is taken against ("fdp").
    """

    controllers: tuple[str, ...] = DEFAULT_CLASSICAL + DEFAULT_LEARNED
    tasks: tuple[str, ...] = TASK_NAMES
    backend: str = "pybullet"
    preview_steps: int = 5
    preview_model: str = "geometry"
    path_controllers: tuple[str, ...] = PATH_CONTROLLERS
    seeds: tuple[int, ...] = DEFAULT_SEEDS
    trace_speed_m_s: float = TRACE_SPEED_M_S
    trace_seed: int = 0
    sweep_speeds_m_s: tuple[float, ...] = SWEEP_SPEEDS_M_S
    search: SearchGrid = SearchGrid()
    preview_study: PreviewStudy = PreviewStudy()
    env_options: dict[str, Any] = field(default_factory=dict)
    training_seeds: tuple[int, ...] = TRAINING_SEEDS
    reference_controller: str = REFERENCE_CONTROLLER

    def validate(self) -> None:
        """Raise ``ValueError`` naming the first invalid field."""
        _names("tasks", self.tasks, EVAL_TASKS)
        _names("preview_study.tasks", self.preview_study.tasks, EVAL_TASKS)
        for name, values in (("controllers", self.controllers), ("seeds", self.seeds)):
            empty = not values and not (name == "controllers" and self.path_controllers)
            if empty or len(set(values)) != len(values):
                raise ValueError(f"{name}: expected a non-empty list without duplicates, got {list(values)}")
        if len(set(self.training_seeds)) != len(self.training_seeds):
            raise ValueError(f"training_seeds: expected a list without duplicates, got {list(self.training_seeds)}")
        for name, seeds in (
            ("seeds", self.seeds),
            ("preview_study.seeds", self.preview_study.seeds),
            ("training_seeds", self.training_seeds),
        ):
            if not all(isinstance(s, numbers.Integral) and not isinstance(s, bool) and s >= 0 for s in seeds):
                raise ValueError(f"{name}: expected non-negative integers, got {list(seeds)}")
        from edgefollow.evaluation.controllers import check_controller_spec

        if len(set(self.path_controllers)) != len(self.path_controllers):
            raise ValueError(f"path_controllers: expected a list without duplicates, got {list(self.path_controllers)}")
        if self.preview_model not in PREVIEW_MODELS:
            raise ValueError(
                f"preview_model: expected one of {PREVIEW_MODELS}, got {self.preview_model!r}."
                f"{suggest(str(self.preview_model), PREVIEW_MODELS)}"
            )
        if self.preview_model == "path" and self.path_controllers:
            raise ValueError(
                "path_controllers: the main runs already use preview_model 'path'; expected [], "
                f"got {list(self.path_controllers)}"
            )
        for spec in (*self.controllers, *self.path_controllers, *self.preview_study.controllers):
            check_controller_spec(spec)
        seeded_agents(self, (*self.controllers, *self.path_controllers, *self.preview_study.controllers))
        if self.trace_seed not in self.seeds:
            raise ValueError(f"trace_seed: expected one of seeds {list(self.seeds)}, got {self.trace_seed}")
        env_kwargs = {
            "backend": self.backend,
            "preview_steps": self.preview_steps,
            "preview_model": self.preview_model,
            **self.env_options,
        }
        for key in ("tangential_speed", "seed", "preview_steps", "preview_model", "backend"):
            if key in self.env_options:
                raise ValueError(f"env_options: {key!r} is set by the evaluation (its own field), remove it")
        search = self.search
        for speed in (self.trace_speed_m_s, *self.sweep_speeds_m_s, search.maximum_m_s, *search.low_speeds_m_s):
            EnvConfig.from_kwargs({**env_kwargs, "tangential_speed": speed})
        _check_grid(self.search)

    def to_dict(self) -> dict[str, Any]:
        """Plain-data form (lists, dicts, numbers, strings) for YAML."""
        return _plain(dataclasses.asdict(self))

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> EvaluateConfig:
        """Build from plain data; unknown keys raise ``ValueError`` with a suggestion."""
        data = dict(data)
        nested = {"search": SearchGrid, "preview_study": PreviewStudy}
        for key, kind in nested.items():
            if key in data:
                data[key] = kind(**_checked(kind, data[key], key))
        config = cls(**_checked(cls, data, "evaluate config"))
        config.validate()
        return config


def with_controllers(config: EvaluateConfig, names: tuple[str, ...]) -> EvaluateConfig:
    """``config`` restricted to the controllers ``names`` (``evaluate --controllers``).

    A name among ``config.path_controllers`` keeps its path-window runs; one that is *only* there, or an
    agent trained on the path window (:data:`PATH_AGENTS`, ``ppo_path``), runs with the path window only,
    the others with ``config.preview_model``.
    """
    path_only = (set(config.path_controllers) - set(config.controllers)) | set(PATH_AGENTS)
    return dataclasses.replace(
        config,
        controllers=tuple(n for n in names if n not in path_only),
        path_controllers=tuple(n for n in names if n in config.path_controllers or n in path_only),
    )


def expand_tasks(names: tuple[str, ...]) -> tuple[str, ...]:
    """``"test"`` -> every contour of the test split ("test:sharp_convex", ...); other names unchanged."""
    return tuple(dict.fromkeys(t for name in names for t in (TEST_TASKS if name == TEST_TASK else (name,))))


def seeded_agents(config: EvaluateConfig, specs: tuple[str, ...]) -> dict[str, tuple[str, ...]]:
    """Zoo agents of ``specs`` that run over ``config.training_seeds``: name -> ("name@k", ...).

    A spec is expanded when it is the bare name of a zoo agent (not a path, not ``module:factory``, no
    ``@seed``) and ``training_seeds`` is not empty.

    Raises:
        ValueError: the zoo lacks some of the training seeds of an agent.
    """
    if not config.training_seeds:
        return {}
    from edgefollow.agents.catalogue import zoo_agents, zoo_seeds

    present = set(zoo_agents())
    out = {}
    for spec in dict.fromkeys(specs):
        if spec in present:
            have = zoo_seeds(spec)
            missing = [k for k in config.training_seeds if k not in have]
            if missing:
                raise ValueError(
                    f"training_seeds: the zoo agent {spec!r} has seeds {list(have)}, expected all of "
                    f"{list(config.training_seeds)} (missing {missing}); train them with "
                    f"'edgefollow train --config configs/agents/{spec}.yaml --seeds ...' or pass training_seeds "
                    f"{[k for k in config.training_seeds if k in have]}"
                )
            out[spec] = tuple(f"{spec}@{k}" for k in config.training_seeds)
    return out


#: N_p of the full protocol's ``mpc_long`` stage: its horizon (baselines/registry.py), so that its preview is real.
LONG_PREVIEW_STEPS = 20
#: ``edgefollow evaluate --protocol``: the main command's grid, or everything below.
PROTOCOLS = ("default", "full")
#: The test split's evaluation: the planar model (7 contours + Random x 19 agents would take hours on
#: PyBullet), the classical controllers and the N_p = 5 agents, over their training seeds. The constrained
#: MPCs are left out: their QP per env and period costs more than the rest of the study (``--controllers mpc``).
TEST_SPLIT_CONTROLLERS = (
    "standard",
    "fep",
    "fdp",
    "compliance",
    "ppo",
    "ppo_robust",
    "ppo_adaptive",
    "ppo_residual",
    "sac",
    "ppo_stiffness",
)


@dataclass(frozen=True)
class Stage:
    """One experiment of the full protocol: its name, config and output folder (relative to ``--out``)."""

    name: str
    config: EvaluateConfig
    folder: str
    figures: bool = True


def full_protocol() -> tuple[Stage, ...]:
    """The full protocol's evaluation stages (the robustness suite follows them, evaluation/robustness.py).

    1. the leaderboard (the default grid, PyBullet) into the output folder itself;
    2. every other zoo agent on the paper's tasks at its own preview length (PyBullet), one folder each
       under ``agents/`` (N_p = 0, 10, the other PPO agents at N_p = 5, SAC; their Random speeds are in
       the test-split stage), and FEP and FDP designed without preview on the four tasks, into ``classical/``;
    3. ``mpc_long`` on the paper's tasks with a window of N_p = 20, its horizon (PyBullet), into ``mpc_np20/``;
    4. the generalization study: Random (the train split) beside every test-split contour, into
       ``test_split/`` (model backend, seeds 0-2 like the preview study: 7 contours x 3 seeds per speed).
    """
    off = PreviewStudy(enabled=False)

    def agents(name: str, folder: str, controllers: tuple[str, ...], path: tuple[str, ...], steps: int) -> Stage:
        paper = ("straight", "step", "curved")
        config = EvaluateConfig(
            controllers=controllers, path_controllers=path, tasks=paper, preview_steps=steps, preview_study=off
        )
        return Stage(f"agents, {name}", config, f"agents/{folder}", figures=False)

    return (
        Stage("leaderboard", EvaluateConfig(), "."),
        agents("N_p = 0", "nopreview", ("ppo_nopreview",), (), 0),
        agents("N_p = 10", "np10", ("ppo_np10",), (), 10),
        agents("N_p = 5", "np5", ("ppo_residual", "ppo_stiffness"), ("ppo_path",), 5),
        agents("SAC", "sac", ("sac",), (), 5),
        Stage(  # FEP and FDP designed with N_p = 0 (LQ + Kalman only), beside the leaderboard's rows
            "classical, no preview",
            EvaluateConfig(controllers=("fep_nopreview", "fdp_nopreview"), path_controllers=(), preview_study=off),
            "classical",
            figures=False,
        ),
        Stage(  # the constrained MPC with the window its horizon needs (the default grid's is N_p = 5)
            "mpc_long, N_p = 20",
            EvaluateConfig(controllers=("mpc_long",), path_controllers=(), tasks=("straight", "step", "curved"),
                           preview_steps=LONG_PREVIEW_STEPS, preview_study=off),
            "mpc_np20",
            figures=False,
        ),
        Stage(
            "test split",
            EvaluateConfig(
                controllers=TEST_SPLIT_CONTROLLERS,
                path_controllers=("fdp", "ppo_path"),
                tasks=("random", *TEST_TASKS),
                backend="model",
                seeds=STUDY_SEEDS,
                trace_seed=STUDY_SEEDS[0],
                sweep_speeds_m_s=(),
                preview_study=off,
            ),
            "test_split",
        ),
    )  # fmt: skip


def quick_config() -> EvaluateConfig:
    """The reduced grid of ``--quick`` (runs in well under a minute on the model backend)."""
    return EvaluateConfig(
        backend="model",
        controllers=("standard", "fdp"),
        path_controllers=("fdp",),
        tasks=("straight", "step"),
        seeds=(0, 1),
        sweep_speeds_m_s=(0.020, 0.060),
        search=SearchGrid(start_m_s=0.020, coarse_step_m_s=0.020, maximum_m_s=0.120),
        preview_study=PreviewStudy(controllers=("fdp",), tasks=("step",), preview_steps=(0, 5), seeds=(0,)),
    )


def resolved_env(config: EvaluateConfig) -> dict[str, Any]:
    """The env arguments every run uses (defaults included; the speed varies per run and is left out).

    Saved and hashed with the experiment, so that a change of an env default (a threshold, the
    friction) changes ``config_sha256``. ``force_ceiling_n`` is the resolved excessive-force threshold.
    """
    env = EnvConfig.from_kwargs(
        {
            "backend": config.backend,
            "preview_steps": config.preview_steps,
            "preview_model": config.preview_model,
            **config.env_options,
        }
    )
    data = _plain(dataclasses.asdict(env))
    del data["tangential_speed"]
    data["force_ceiling_n"] = env.force_ceiling
    return data


def config_yaml(config: EvaluateConfig, execution: dict[str, Any]) -> str:
    """The YAML text saved beside the results: ``experiment``, resolved ``env`` and ``execution``."""
    data = {"experiment": config.to_dict(), "env": resolved_env(config), "execution": execution}
    return yaml.safe_dump(data, sort_keys=True)


def config_sha256(config: EvaluateConfig) -> str:
    """SHA-256 of the canonical YAML of the experiment and the resolved env arguments."""
    text = yaml.safe_dump({"experiment": config.to_dict(), "env": resolved_env(config)}, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()


def load_config(path: pathlib.Path) -> EvaluateConfig:
    """Read an experiment YAML (either the bare experiment mapping or a saved ``evaluate_config.yaml``)."""
    data = yaml.safe_load(path.read_text())
    if not isinstance(data, dict):
        found = "an empty file" if data is None else f"a {type(data).__name__}"
        raise ValueError(f"{path}: expected a YAML mapping (e.g. configs/experiments/evaluate.yaml), got {found}")
    return EvaluateConfig.from_dict(data.get("experiment", data))


def _checked(kind: type, data: Any, where: str) -> dict[str, Any]:
    if not isinstance(data, dict):
        raise ValueError(f"{where}: expected a mapping, got {data!r}")
    names = [f.name for f in dataclasses.fields(kind)]
    for key in data:
        if key not in names:
            raise ValueError(f"{where}: unknown key {key!r}.{suggest(str(key), names)} Valid keys: {', '.join(names)}")
    types = {f.name: str(f.type) for f in dataclasses.fields(kind)}
    prefix = "" if kind is EvaluateConfig else f"{where}."
    for key, value in data.items():
        _check_type(prefix + key, value, types[key])
    return {k: tuple(v) if isinstance(v, list) and "tuple" in types[k] else v for k, v in data.items()}


#: What a YAML value of each field type must be: (test, description for the message).
_TYPE_CHECKS: dict[str, tuple[Any, str]] = {
    "float": (is_number, "a finite number"),
    "int": (lambda v: isinstance(v, int) and not isinstance(v, bool), "an integer"),
    "bool": (lambda v: isinstance(v, bool), "true or false"),
    "str": (lambda v: isinstance(v, str), "a string"),
    "tuple[str, ...]": (lambda v: _is_list(v) and all(isinstance(x, str) for x in v), "a list of strings"),
    "tuple[int, ...]": (
        lambda v: _is_list(v) and all(isinstance(x, int) and not isinstance(x, bool) for x in v),
        "a list of integers",
    ),
    "tuple[float, ...]": (lambda v: _is_list(v) and all(is_number(x) for x in v), "a list of finite numbers"),
    "dict[str, Any]": (lambda v: isinstance(v, dict), "a mapping"),
}


def _is_list(value: Any) -> bool:
    return isinstance(value, list | tuple)


def _check_type(name: str, value: Any, declared: str) -> None:
    """Raise ``ValueError`` if a config value is not of its field's declared type (nested configs pass)."""
    if declared in _TYPE_CHECKS:
        test, description = _TYPE_CHECKS[declared]
        if not test(value):
            raise ValueError(f"{name}: expected {description}, got {describe_value(value)}")


def _check_grid(grid: SearchGrid) -> None:
    if not (0 < grid.resolution_m_s <= grid.coarse_step_m_s and grid.start_m_s <= grid.maximum_m_s):
        raise ValueError(f"search: expected 0 < resolution <= coarse_step and start <= maximum, got {grid}")
    if not (isinstance(grid.probe_above, int) and not isinstance(grid.probe_above, bool) and grid.probe_above >= 0):
        raise ValueError(f"search.probe_above: expected an integer >= 0, got {grid.probe_above!r}")
    for speed in grid.low_speeds_m_s:
        steps = speed / grid.resolution_m_s
        if not (0 < speed < grid.start_m_s and abs(steps - round(steps)) <= GRID_TOLERANCE):
            raise ValueError(
                f"search.low_speeds_m_s: expected multiples of resolution_m_s {grid.resolution_m_s} below "
                f"start_m_s {grid.start_m_s}, got {speed}"
            )
    for name in ("start_m_s", "coarse_step_m_s", "maximum_m_s"):
        steps = getattr(grid, name) / grid.resolution_m_s
        if abs(steps - round(steps)) > GRID_TOLERANCE:
            raise ValueError(
                f"search.{name}: expected a multiple of resolution_m_s {grid.resolution_m_s}, got {getattr(grid, name)}"
            )


def _names(name: str, values: tuple[str, ...], options: tuple[str, ...]) -> None:
    for value in values:
        if value not in options:
            raise ValueError(f"{name}: expected names from {options}, got {value!r}.{suggest(str(value), options)}")


def _plain(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_plain(v) for v in value]
    return value
