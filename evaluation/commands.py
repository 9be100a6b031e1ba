"""``edgefollow evaluate``: leaderboard, rms-vs-speed sweeps, tolerable speeds, preview study, figures.

Examples::

    edgefollow evaluate                       # the full default grid into results/
    edgefollow evaluate --quick               # reduced grid into results/quick/ (< 1 min)
    edgefollow evaluate --controllers standard fdp agents/zoo/ppo --tasks step curved
    edgefollow evaluate --executor ray --no-preview-study

An interrupted run (Ctrl-C) keeps its finished jobs in the output folder (``.evaluate_jobs.jsonl``);
the same command resumes from them (``--no-resume`` starts afresh). The output folder holds one
experiment: a run whose experiment differs from the one recorded in ``<out>/evaluate_config.yaml``
(e.g. ``--controllers standard --tasks straight``) writes to ``<out>/runs/<config hash>/`` instead, so
that the tables, figures and recorded config of a folder always describe the same results.
"""

from __future__ import annotations

import argparse
import dataclasses
import pathlib
import sys
import time
from typing import Any

import yaml
from edgefollow.envs.config import BACKENDS
from edgefollow.envs.tasks import TASK_NAMES
from edgefollow.evaluation.config import (
    EXECUTORS,
    MIN_SEEDS_FOR_TOLERABLE_SPEED,
    PROTOCOLS,
    TRACE_SPEED_M_S,
    EvaluateConfig,
    config_sha256,
    expand_tasks,
    load_config,
    quick_config,
    with_controllers,
)
from edgefollow.evaluation.protocol import ControllerError

from edgefollow.arguments import INTERRUPTED, RUN_FAILED, USAGE_ERROR, int_at_least, output_dir

DEFAULT_OUT = pathlib.Path("results")
QUICK_OUT = DEFAULT_OUT / "quick"
#: Subfolder of an output folder for runs of another experiment than the one recorded there.
RUNS_DIR = "runs"
#: Hex digits of the config hash that name such a run's folder.
RUN_HASH_CHARS = 12
#: Episodes per speed point (controller runs x tasks x seeds) above which a run asks for ``--yes``: the default
#: grid has 260, and each speed point of 5,000 PyBullet episodes takes hours on a few cores.
MAX_EPISODES_WITHOUT_YES = 5000
#: Characters of a loader's error kept in the message about a bad saved model.
MAX_DETAIL_CHARS = 400


def register(subparsers: Any) -> None:
    """Add the ``evaluate`` subcommand."""
    p = subparsers.add_parser(
        "evaluate",
        help="evaluate controllers: leaderboard, sweeps, figures",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--config", type=pathlib.Path, help="experiment YAML (e.g. configs/experiments/evaluate.yaml)")
    p.add_argument(
        "--controllers",
        nargs="+",
        metavar="SPEC",
        help="registry names (zoo agents included), run folders or .zip paths (checkpoints too), or module:factory "
        "(the module is looked up in the working directory first); comma or space separated",
    )
    p.add_argument(
        "--tasks",
        nargs="+",
        metavar="TASK",
        help=f"tasks from {', '.join(TASK_NAMES)}, test (every contour of the test split) or test:<contour>",
    )
    p.add_argument("--backend", choices=BACKENDS, help="env backend (default: pybullet; with --quick: model)")
    p.add_argument("--seeds", help="evaluation seeds, e.g. 0-4 or 0,1,2 (default 0-4)")
    p.add_argument("--preview-steps", type=int, help="N_p of the leaderboard runs (default 5)")
    p.add_argument("--quick", action="store_true", help="reduced grid in under a minute (default out: results/quick)")
    p.add_argument(
        "--preview-study",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="run the preview-length study (default: on, off when --controllers names the controllers)",
    )
    add_execution_options(p)
    p.add_argument(
        "--out",
        type=output_dir,
        help="output directory (default results/, with --quick results/quick/); another experiment than the "
        "one recorded there goes to <out>/runs/<config hash>/",
    )
    p.add_argument(
        "--resume",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="take the finished jobs of an interrupted run of the same config from the output folder (default: on)",
    )
    p.add_argument(
        "--protocol",
        choices=PROTOCOLS,
        default="default",
        help="default: the grid above; full: the leaderboard, every zoo agent, the test split and the robustness "
        "suite into --out (default results/), one experiment folder each",
    )
    p.add_argument(
        "--yes",
        action="store_true",
        help=f"run even above {MAX_EPISODES_WITHOUT_YES:,} episodes per speed point (controllers x tasks x seeds)",
    )
    add_output_options(p)
    p.set_defaults(func=run)


@dataclasses.dataclass(frozen=True)
class Execution:
    """Where a command's jobs run and what it writes besides its tables (evaluate and robustness).

    Attributes:
        executor: ``"local"`` (processes) or ``"ray"``.
        workers: Local worker processes; None: ``os.cpu_count()``.
        ray_address: A running Ray cluster's address; None: start one locally.
        progress: Show a progress bar.
        figures: Draw the figures.
        resume: Take the finished jobs of an interrupted run from the output folder.
        batch: Run the model backend's jobs as batched vector envs (``--no-batch``: one env per episode).
    """

    executor: str = "local"
    workers: int | None = None
    ray_address: str | None = None
    progress: bool = True
    figures: bool = True
    resume: bool = True
    batch: bool = True

    @classmethod
    def from_args(cls, args: argparse.Namespace) -> Execution:
        """The options of :func:`add_execution_options`, :func:`add_output_options` and ``--resume``."""
        return cls(
            executor=args.executor,
            workers=args.workers,
            ray_address=args.ray_address,
            progress=not args.no_progress,
            figures=not args.skip_figures,
            resume=args.resume,
            batch=not args.no_batch,
        )


def add_execution_options(p: argparse.ArgumentParser) -> None:
    """``--executor``, ``--ray-address``, ``--workers``, ``--no-batch``: where and how the jobs run."""
    p.add_argument("--executor", choices=EXECUTORS, default="local", help="local processes or Ray")
    p.add_argument("--ray-address", help="address of a running Ray cluster (default: start one locally)")
    p.add_argument(
        "--workers",
        type=int_at_least(1, "number of worker processes"),
        help="local worker processes (default: os.cpu_count())",
    )
    p.add_argument(
        "--no-batch",
        action="store_true",
        help="model backend: one env per episode instead of batched vector envs (the same results, 3-7x the CPU)",
    )


def add_output_options(p: argparse.ArgumentParser) -> None:
    """``--skip-figures`` and ``--no-progress`` (evaluate and robustness)."""
    p.add_argument("--skip-figures", action="store_true", help="write the tables only")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def parse_seeds(text: str) -> tuple[int, ...]:
    """``"0-4"`` -> (0, 1, 2, 3, 4); ``"0,2,5"`` -> (0, 2, 5); ranges and lists combine."""
    seeds: list[int] = []
    for part in filter(None, text.replace(" ", "").split(",")):
        lo, dash, hi = part.partition("-")
        if not (lo.isdecimal() and (hi.isdecimal() if dash else True)):
            raise ValueError(f"--seeds: expected non-negative seeds or ranges, e.g. 0-4 or 0,1,2, got {text!r}")
        first, last = int(lo), int(hi or lo)
        if last < first:
            raise ValueError(f"--seeds: expected ranges low-high with low <= high, got {part!r} in {text!r}")
        seeds.extend(range(first, last + 1))
    if not seeds:
        raise ValueError(f"--seeds: expected at least one seed, e.g. 0-4 or 0,1,2, got {text!r}")
    return tuple(seeds)


def _names(option: str, values: list[str] | None) -> tuple[str, ...] | None:
    if values is None:
        return None
    names = tuple(n.strip() for v in values for n in v.split(",") if n.strip())
    if not names:
        raise ValueError(f"{option}: expected at least one name (comma or space separated), got {' '.join(values)!r}")
    return names


def read_config(path: pathlib.Path) -> EvaluateConfig:
    """``load_config`` with errors that name ``--config``, the file and, for YAML errors, the line."""
    try:
        return load_config(path)
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        raise ValueError(f"--config {path}: expected valid YAML, got a syntax error{where}: {exc.problem}") from None
    except yaml.YAMLError as exc:
        raise ValueError(f"--config {path}: expected valid YAML, got {exc}") from None
    except UnicodeDecodeError as exc:
        raise ValueError(
            f"--config {path}: expected a UTF-8 text YAML file, got bytes that are not text "
            f"(byte {exc.start}: {exc.reason})"
        ) from None
    except OSError as exc:
        raise ValueError(f"--config {path}: expected a readable YAML file, got {exc.strerror or exc}") from None
    except (ValueError, TypeError) as exc:
        message = str(exc)
        raise ValueError(message if message.startswith(str(path)) else f"--config {path}: {message}") from None


def build_config(args: argparse.Namespace) -> EvaluateConfig:
    """The experiment configuration: defaults (or ``--quick``, or ``--config``) plus the given options."""
    config = read_config(args.config) if args.config else (quick_config() if args.quick else EvaluateConfig())
    controllers = _names("--controllers", args.controllers)
    if controllers is not None:  # the named controllers keep their path-window runs (config.with_controllers)
        config = with_controllers(config, controllers)
    changes: dict[str, Any] = {
        "tasks": expand_tasks(tasks) if (tasks := _names("--tasks", args.tasks)) else None,
        "backend": args.backend,
        "seeds": parse_seeds(args.seeds) if args.seeds is not None else None,
        "preview_steps": args.preview_steps,
    }
    changes = {k: v for k, v in changes.items() if v is not None}
    if "seeds" in changes and config.trace_seed not in changes["seeds"]:
        changes["trace_seed"] = changes["seeds"][0]
    preview_study = args.preview_study if args.preview_study is not None else (None if controllers is None else False)
    if preview_study is not None:  # a run that names its controllers is about them: no FEP/FDP study unless asked
        changes["preview_study"] = dataclasses.replace(config.preview_study, enabled=preview_study)
    config = dataclasses.replace(config, **changes)
    config.validate()
    if not config.tasks:
        raise ValueError(f"tasks: expected at least one task from {TASK_NAMES}, got none")
    return config


def output_folder(base: pathlib.Path, config: EvaluateConfig) -> pathlib.Path:
    """Where this run writes: ``base``, unless ``base`` records another experiment (then ``base/runs/<hash>``).

    A folder's tables, figures and ``evaluate_config.yaml`` describe one experiment. A run of another
    one (a subset of controllers or tasks, other seeds) goes to its own folder instead of redrawing
    ``base``'s figures and rewriting its recorded config for part of its rows.

    Raises:
        ValueError: ``base`` records a config that cannot be read.
    """
    from edgefollow.evaluation.outputs import CONFIG_FILE

    recorded = base / CONFIG_FILE
    if not recorded.is_file():
        return base
    try:
        previous = load_config(recorded)
    except (ValueError, TypeError, OSError, yaml.YAMLError) as exc:
        raise ValueError(
            f"--out {base}: expected its {CONFIG_FILE} to be a readable evaluate config, got {exc}; "
            "remove the file or choose another --out"
        ) from None
    if previous == config:
        return base
    before, now = previous.to_dict(), config.to_dict()
    changed = ", ".join(key for key in now if now[key] != before.get(key))
    folder = base / RUNS_DIR / config_sha256(config)[:RUN_HASH_CHARS]
    print(
        f"note: this experiment differs from the one recorded in {recorded} ({changed}); "
        f"writing to {folder}/ so that {base}/ keeps describing one experiment",
        file=sys.stderr,
    )
    return folder


def check_saved_model(
    spec: str, preview_steps: int, env_options: tuple[tuple[str, Any], ...] = (), preview_model: str = "geometry"
) -> None:
    """Load a saved-model spec once before any job (no-op for other specs), so a bad file fails at once.

    The env is the one the spec's jobs use (its preview length and window), so an agent is checked
    against the observation it will see.

    Raises:
        ValueError: the file cannot be loaded (empty or truncated zip, not a model, wrong layout).
    """
    from edgefollow.evaluation.controllers import is_model_path, load_controller, with_agent_options
    from edgefollow.evaluation.runner import Setting, make_env

    if not is_model_path(spec):
        return
    own = with_agent_options(spec, env_options)
    env = make_env(Setting(spec, "straight", "model", preview_steps, own, preview_model), TRACE_SPEED_M_S)
    try:
        load_controller(spec, env)
    except Exception as exc:  # noqa: BLE001 - a broken file fails in many ways; all are a bad argument
        detail = str(exc).removeprefix(f"controller {spec}: ")
        if len(detail) > MAX_DETAIL_CHARS:
            detail = detail[:MAX_DETAIL_CHARS] + " ..."
        message = f"controller {spec!r}: expected a loadable saved model, got one that fails: {detail}"
        raise ValueError(message) from None
    finally:
        env.close()


def check_saved_models(config: EvaluateConfig) -> None:
    """:func:`check_saved_model` for every controller of ``config`` (main grid, path-window runs, preview study)."""
    options = tuple(sorted(config.env_options.items()))
    for spec in config.controllers:
        check_saved_model(spec, config.preview_steps, options, config.preview_model)
    for spec in config.path_controllers:
        check_saved_model(spec, config.preview_steps, options, "path")
    study = config.preview_study
    if study.enabled:
        for spec in dict.fromkeys(study.controllers):
            if spec not in config.controllers:
                check_saved_model(spec, study.preview_steps[0], options, config.preview_model)


#: Options that choose an experiment, which the full protocol fixes itself.
EXPERIMENT_OPTIONS = ("config", "controllers", "tasks", "backend", "seeds", "preview_steps", "quick", "preview_study")


def run(args: argparse.Namespace) -> int:
    """Run the evaluation described by ``args``; return the exit code (130 when interrupted)."""
    if args.protocol == "full":
        return run_full_protocol(args)
    store = None
    try:
        try:
            config = build_config(args)
            announce_size(config, args.yes)
            out = output_folder(args.out or (QUICK_OUT if args.quick else DEFAULT_OUT), config)
            check_saved_models(config)
        except (ValueError, TypeError, OSError) as exc:
            print(f"edgefollow evaluate: {exc}", file=sys.stderr)
            return USAGE_ERROR
        from edgefollow.evaluation.executors import JOBS_FILE, JobStore

        execution = Execution.from_args(args)
        store = JobStore(out / JOBS_FILE, config_sha256(config), resume=execution.resume)
        return _evaluate(config, out, store, execution)
    except KeyboardInterrupt:
        kept = (
            f"{len(store.saved)} finished jobs kept in {store.path}; the same command resumes from them"
            if store is not None and store.saved
            else "no job had finished"
        )
        print(f"edgefollow evaluate: interrupted; {kept}", file=sys.stderr)
        return INTERRUPTED


def announce_size(config: EvaluateConfig, yes: bool) -> None:
    """Print the run's size before it starts; raise ``ValueError`` above the limit unless ``yes``.

    The size is the episodes per speed point: controller runs (a zoo agent once per training seed) x
    tasks x seeds. The sweep runs that many at each of its speeds, and each speed search as many per
    probed speed (about 10 to 60 speeds).
    """
    from edgefollow.evaluation.config import seeded_agents

    seeded = seeded_agents(config, (*config.controllers, *config.path_controllers))
    runs = sum(len(seeded.get(spec, (spec,))) for spec in (*config.controllers, *config.path_controllers))
    episodes = runs * len(config.tasks) * len(config.seeds)
    print(
        f"note: {runs} controller runs x {len(config.tasks)} tasks x {len(config.seeds)} seeds = {episodes:,} "
        f"episodes per speed point ({len(config.sweep_speeds_m_s)} sweep speeds, then the speed search)",
        file=sys.stderr,
    )
    if episodes > MAX_EPISODES_WITHOUT_YES and not yes:
        raise ValueError(
            f"--seeds/--controllers/--tasks: expected at most {MAX_EPISODES_WITHOUT_YES:,} episodes per speed point "
            f"without --yes, got {episodes:,} ({len(config.seeds):,} seeds); pass --yes to run it, or fewer seeds"
        )


def _evaluate(config: EvaluateConfig, out: pathlib.Path, store: Any, execution: Execution) -> int:
    if len(config.seeds) < MIN_SEEDS_FOR_TOLERABLE_SPEED:
        print(
            f"note: {len(config.seeds)} seeds; the benchmark's tolerable speed uses at least "
            f"{MIN_SEEDS_FOR_TOLERABLE_SPEED}",
            file=sys.stderr,
        )
    if store.resumed:
        print(f"resuming: {store.resumed} finished jobs from {store.path}", file=sys.stderr)
    from edgefollow.evaluation import executors
    from edgefollow.evaluation.outputs import write_results
    from edgefollow.evaluation.sweep import run_evaluation

    where = {"executor": execution.executor, "workers": execution.workers, "ray_address": execution.ray_address}
    start = time.perf_counter()
    try:
        with executors.make_executor(
            execution.executor, execution.workers, execution.progress, execution.ray_address, store, execution.batch
        ) as executor:
            results = run_evaluation(config, executor)
    except ImportError as exc:
        print(f"edgefollow evaluate: {exc}", file=sys.stderr)
        return USAGE_ERROR
    except ControllerError as exc:  # finished jobs stay in the store: the same command resumes after the fix
        print(f"edgefollow evaluate: {exc}", file=sys.stderr)
        return RUN_FAILED
    elapsed = time.perf_counter() - start
    written = write_results(results, out, where, draw_figures=execution.figures)
    store.remove()
    episodes = sum(len(job.seeds) for job in results.jobs)
    print((out / "leaderboard.md").read_text())
    print(
        f"{episodes} episodes ({results.env_steps} env steps) in {len(results.jobs)} jobs: {elapsed:.1f} s; "
        f"{time.perf_counter() - start:.1f} s with output; wrote {len(written)} files to {out}/"
    )
    return 0


def run_full_protocol(args: argparse.Namespace) -> int:
    """``--protocol full``: every stage of the full protocol, then the robustness suite.

    The stages are :func:`~edgefollow.evaluation.config.full_protocol`'s, each into its own folder under
    ``--out``; the suite is :func:`~edgefollow.evaluation.robustness_report.default_config`'s, into ``--out``
    itself. The wall time of each is printed.
    """
    given = [
        f"--{name.replace('_', '-')}" for name in EXPERIMENT_OPTIONS if getattr(args, name, None) not in (None, False)
    ]
    if given:
        print(
            f"edgefollow evaluate: --protocol full fixes its own experiments; expected none of {', '.join(given)}",
            file=sys.stderr,
        )
        return USAGE_ERROR
    from edgefollow.evaluation import robustness_report
    from edgefollow.evaluation.config import full_protocol
    from edgefollow.evaluation.executors import JOBS_FILE, JobStore

    base: pathlib.Path = args.out or DEFAULT_OUT
    execution = Execution.from_args(args)
    times = []
    for number, stage in enumerate(full_protocol(), 1):
        out = output_folder(base / stage.folder, stage.config)
        print(f"== stage {number}: {stage.name} -> {out}/", file=sys.stderr)
        start = time.perf_counter()
        try:
            check_saved_models(stage.config)
            stage.config.validate()
        except (ValueError, TypeError, OSError) as exc:
            print(f"edgefollow evaluate: stage {stage.name!r}: {exc}", file=sys.stderr)
            return USAGE_ERROR
        store = JobStore(out / JOBS_FILE, config_sha256(stage.config), resume=execution.resume)
        staged = dataclasses.replace(execution, figures=execution.figures and stage.figures)
        try:
            code = _evaluate(stage.config, out, store, staged)
        except KeyboardInterrupt:
            print(
                f"edgefollow evaluate: interrupted in stage {stage.name!r}; the same command resumes", file=sys.stderr
            )
            return INTERRUPTED
        if code:
            return code
        times.append((stage.name, time.perf_counter() - start))
    start = time.perf_counter()
    print(f"== stage {len(times) + 1}: robustness suite -> {base}/", file=sys.stderr)
    code = robustness_report.run_config(robustness_report.default_config(), base, execution)
    if code:
        return code
    times.append(("robustness suite", time.perf_counter() - start))
    for name, seconds in times:
        print(f"{name}: {seconds / 60:.1f} min")
    print(f"full protocol: {sum(t for _, t in times) / 60:.1f} min")
    return 0
