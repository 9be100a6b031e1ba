"""``edgefollow ablation``: which ingredient of a training recipe buys what, over several training seeds.

Usage::

    edgefollow ablation --spec configs/ablation/ppo_robust.yaml --runs DIR --out results/ablation
                        [--workers N] [--no-train] [--no-progress]

The spec (YAML) names the recipe's training config, the training seeds and the variants::

    base: configs/agents/ppo_robust.yaml    # the full recipe
    seeds: [0, 1, 2]                        # >= 3 (a warning below)
    overrides: [n_timesteps=1000000]        # optional, for every trained variant
    variants:
      full: {zoo: ppo_robust}               # the zoo's trained seeds: no training
      no_delay: {overrides: [env_kwargs.measurement_delay_range=null]}

A variant's ``overrides`` are the ``key=value`` strings of ``edgefollow train`` (``null`` removes a per-episode
draw). Each (variant, seed) trains with the ``--seeds`` machinery (:mod:`edgefollow.agents.seeds`) into
``DIR/<variant>/seed<k>`` (its output in ``train.log`` there), ``--workers`` at a time; a run with
``model.zip`` and ``summary.json`` is finished and never trained again, so an interrupted ablation resumes
(an unfinished run trains again from its start). ``--no-train`` evaluates what exists and lists the rest.

Every run is then evaluated on the batched model backend, evaluation seeds 0-4 (:class:`EvaluationPlan`):
the 2 and 5 mm/s checks and the tolerable speed (the leaderboard's search) on Straight, Step, Curved and
Random, the rms force error at 20 mm/s on Curved, and on Step and Curved the tolerable speed at 2 and 3
periods of sensor delay and at 60,000 and 100,000 N/m (the robustness suite's conditions, preview scaled by
the nominal 13,850 N/m) as a fraction of the nominal one. ``OUT/ablation.csv`` has one row per run,
``OUT/ablation.md`` one column per variant (median [min-max] over its seeds, "k/n" for the checks).
"""

from __future__ import annotations

import argparse
import dataclasses
import pathlib
import re
import shlex
import sys
import time
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from edgefollow.evaluation.studies.ablation_report import CSV_FILE, MARKDOWN_FILE, EvaluationPlan

from edgefollow.arguments import INTERRUPTED, RUN_FAILED, USAGE_ERROR, int_at_least, output_dir
from edgefollow.validation import suggest

#: Keys of a spec file.
SPEC_KEYS = ("base", "seeds", "overrides", "variants")
#: Keys of a variant: train with overrides, or take the zoo's seeds.
VARIANT_KEYS = ("overrides", "zoo")
#: Fewer training seeds than this draw a warning (an ingredient's effect needs a spread to be judged).
MIN_SEEDS = 3
#: A run folder is finished when both exist (train writes summary.json after the final model).
FINISHED_FILES = ("model.zip", "summary.json")
#: Training runs at a time and evaluation processes, by default (two; ``--workers`` sets it).
DEFAULT_WORKERS = 2
#: Finished evaluation jobs of an interrupted ablation (keyed by the runs' model hashes: never stale).
JOBS_FILE = ".ablation_jobs.jsonl"
_NAME_RE = re.compile(r"^[A-Za-z0-9_][A-Za-z0-9_.-]*$")


# ------------------------------------------------------------------ the spec
@dataclass(frozen=True)
class Variant:
    """One row of the ablation: ``overrides`` of the base config to train, or ``zoo``, an agent's trained seeds."""

    name: str
    overrides: tuple[str, ...] = ()
    zoo: str | None = None


@dataclass(frozen=True)
class Spec:
    """A checked spec file (see the module docstring); ``base`` is a path as written (relative to the cwd)."""

    base: pathlib.Path
    seeds: tuple[int, ...]
    variants: tuple[Variant, ...]
    overrides: tuple[str, ...] = ()


def load_spec(path: str | pathlib.Path) -> Spec:
    """Read and check a spec; every trained variant's config is loaded (and so checked) here.

    Raises:
        FileNotFoundError: no spec file.
        ValueError: a bad key or value, named in the message (with a "did you mean" for names).
    """
    import yaml

    path = pathlib.Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"--spec: no such file {str(path)!r}")
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        raise ValueError(f"--spec {path}: expected YAML, got a file that does not parse ({exc})") from None
    if not isinstance(data, dict):
        raise ValueError(f"--spec {path}: expected a mapping with keys {SPEC_KEYS}, got {type(data).__name__}")
    _known_keys(data, SPEC_KEYS, "spec")
    if "base" not in data:
        raise ValueError(
            "base: missing; expected the recipe's training config, e.g. base: configs/agents/ppo_robust.yaml"
        )
    base = pathlib.Path(str(data["base"]))
    if not base.is_file():
        raise ValueError(f"base: expected a training config file, got {str(base)!r}, which does not exist")
    spec = Spec(base, _seeds(data.get("seeds")), (), _strings(data.get("overrides", []), "overrides"))
    if any(key.partition("=")[0].strip() == "seed" for key in spec.overrides):
        raise ValueError("overrides: the seeds come from 'seeds'; drop seed=...")
    variants = data.get("variants")
    if not isinstance(variants, dict) or not variants:
        raise ValueError(
            f"variants: expected a mapping name -> {{overrides: [...]}} or {{zoo: NAME}}, got {variants!r}"
        )
    spec = dataclasses.replace(spec, variants=tuple(_variant(spec, str(n), v) for n, v in variants.items()))
    if len(spec.seeds) < MIN_SEEDS:
        warnings.warn(f"seeds: {list(spec.seeds)} are fewer than {MIN_SEEDS} training seeds", stacklevel=2)
    return spec


def _known_keys(data: dict[str, Any], keys: Sequence[str], where: str) -> None:
    for key in data:
        if key not in keys:
            raise ValueError(f"{where}: unknown key {key!r}.{suggest(str(key), keys)} Expected keys: {', '.join(keys)}")


def _seeds(value: Any) -> tuple[int, ...]:
    ok = isinstance(value, list) and value and all(isinstance(s, int) and not isinstance(s, bool) for s in value)
    if not ok or min(value) < 0 or len(set(value)) != len(value):
        raise ValueError(f"seeds: expected a list of distinct non-negative integers, e.g. [0, 1, 2], got {value!r}")
    return tuple(value)


def _strings(value: Any, where: str) -> tuple[str, ...]:
    if not isinstance(value, list) or not all(isinstance(item, str) for item in value):
        raise ValueError(f"{where}: expected a list of key=value strings, e.g. [n_timesteps=500000], got {value!r}")
    from edgefollow.agents.config import parse_override

    for item in value:
        try:
            parse_override(item)
        except ValueError as exc:
            raise ValueError(f"{where}: {exc}") from None
    return tuple(value)


def _variant(spec: Spec, name: str, value: Any) -> Variant:
    where = f"variants.{name}"
    if not _NAME_RE.match(name):
        raise ValueError(f"{where}: expected a folder name (letters, digits, _ . -), got {name!r}")
    if not isinstance(value, dict) or len(value) != 1:
        raise ValueError(f"{where}: expected {{overrides: [key=value, ...]}} or {{zoo: NAME}}, got {value!r}")
    _known_keys(value, VARIANT_KEYS, where)
    if "zoo" in value:
        return Variant(name, zoo=_zoo_name(spec, str(value["zoo"]), f"{where}.zoo"))
    overrides = _strings(value["overrides"], f"{where}.overrides")
    from edgefollow.agents.config import load_config

    try:
        config = load_config(spec.base, [*spec.overrides, *overrides])
    except ValueError as exc:
        raise ValueError(f"{where}.overrides: {exc}") from None
    if config == load_config(spec.base, list(spec.overrides)):
        warnings.warn(f"{where}: its overrides {list(overrides)} leave {spec.base} unchanged", stacklevel=3)
    return Variant(name, overrides=overrides)


def _zoo_name(spec: Spec, name: str, where: str) -> str:
    """A zoo agent, or one not trained yet whose config is beside the base (its runs are then missing)."""
    from edgefollow.agents.catalogue import zoo_agents

    names = zoo_agents()
    if name in names:
        _check_zoo_recipe(spec, name, where)
        return name
    if (spec.base.parent / f"{name}.yaml").is_file():
        return name
    raise ValueError(f"{where}: expected an agent of the zoo {names}, got {name!r}.{suggest(name, names)}")


#: Config keys that do not change a trained agent (or are the training seed): not compared.
NOT_RECIPE = ("seed", "progress_bar", "tensorboard", "verbose", "torch_threads", "checkpoint_freq", "eval_freq")


def _check_zoo_recipe(spec: Spec, name: str, where: str) -> None:
    """Warn if the zoo agent was trained with another config than ``base`` with the common overrides."""
    import yaml
    from edgefollow.agents.catalogue import ZOO_DIR, folder_seeds, seed_dir
    from edgefollow.agents.config import TrainConfig, load_config

    saved = seed_dir(ZOO_DIR / name, folder_seeds(ZOO_DIR / name)[0]) / "config.yaml"
    zoo = _flat(TrainConfig.from_dict(yaml.safe_load(saved.read_text()), str(saved)).to_dict())
    ours = _flat(load_config(spec.base, list(spec.overrides)).to_dict())
    keys = [k for k in dict.fromkeys([*ours, *zoo]) if k not in NOT_RECIPE and zoo.get(k) != ours.get(k)]
    differ = [f"{k}: {zoo.get(k)!r} vs {ours.get(k)!r}" for k in keys]
    if differ:
        warnings.warn(
            f"{where}: {name!r} in the zoo was trained with another config than base with overrides "
            f"(zoo vs base: {'; '.join(differ)}); its row is not the trained variants' recipe",
            stacklevel=4,
        )


def _flat(data: dict[str, Any]) -> dict[str, Any]:
    """``{"env_kwargs": {"history": 4}}`` -> ``{"env_kwargs.history": 4}`` (one level: the config's mappings)."""
    out: dict[str, Any] = {}
    for key, value in data.items():
        out.update({f"{key}.{k}": v for k, v in value.items()} if isinstance(value, dict) else {key: value})
    return out


# ------------------------------------------------------------------ runs and training
@dataclass(frozen=True)
class Run:
    """One (variant, training seed) and its run folder; ``missing`` says why it cannot be evaluated ("" if it can)."""

    variant: str
    seed: int
    folder: pathlib.Path
    missing: str = ""


def plan_runs(spec: Spec, runs_dir: pathlib.Path) -> list[Run]:
    """Every (variant, seed) of ``spec``, in spec order, with its folder and whether it exists yet."""
    from edgefollow.agents.catalogue import ZOO_DIR, folder_seeds, seed_dir

    out = []
    for variant in spec.variants:
        for seed in spec.seeds:
            if variant.zoo is not None:
                folder = seed_dir(ZOO_DIR / variant.zoo, seed)
                why = (
                    ""
                    if seed in folder_seeds(ZOO_DIR / variant.zoo)
                    else f"not in the zoo ({folder}): {_train_hint(spec, variant.zoo)}"
                )
            else:
                folder = runs_dir / variant.name / f"seed{seed}"
                why = "" if finished(folder) else f"not trained ({folder})"
            out.append(Run(variant.name, seed, folder, why))
    return out


def _train_hint(spec: Spec, name: str) -> str:
    config = spec.base.parent / f"{name}.yaml"
    return f"train it with edgefollow train --config {config} --seeds ... and export_to_zoo each run as {name!r}"


def finished(folder: pathlib.Path) -> bool:
    """True if ``folder`` holds a finished training run (:data:`FINISHED_FILES`)."""
    return all((folder / name).is_file() for name in FINISHED_FILES)


def train_missing(spec: Spec, runs: Sequence[Run], workers: int) -> list[str]:
    """Train the unfinished runs of trained variants (``workers`` at a time); returns the failures' messages."""
    from edgefollow.agents import seeds

    by_name = {v.name: v for v in spec.variants}
    jobs = []
    for name in dict.fromkeys(r.variant for r in runs if r.missing and by_name[r.variant].zoo is None):
        todo = [r for r in runs if r.variant == name and r.missing]
        folders = {r.seed: r.folder for r in todo}
        overrides = [*spec.overrides, *by_name[name].overrides]
        jobs += seeds.seed_jobs(spec.base, overrides, [r.seed for r in todo], out_of=folders.__getitem__)
    if not jobs:
        return []
    print(f"training {len(jobs)} runs, {workers} at a time; output in each run's {seeds.LOG_FILE}", flush=True)
    outcomes = seeds.train_seeds(jobs, "local", workers)
    for outcome in outcomes:
        state = "ok" if outcome.ok else "FAILED"
        print(f"  {outcome.job.out_dir}: {state}, {outcome.timesteps} steps, {outcome.wall_time_s:.0f} s")
    return [f"{o.job.out_dir}: {o.error.splitlines()[0]}" for o in outcomes if not o.ok]


# ------------------------------------------------------------------ the command
def register(subparsers: Any) -> None:
    """Add the ``ablation`` subcommand."""
    parser = subparsers.add_parser(
        "ablation",
        help="train a recipe's variants over seeds and tabulate what each ingredient buys",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--spec", required=True, type=pathlib.Path, help="the ablation's YAML spec")
    parser.add_argument("--runs", required=True, type=output_dir, help="run folders DIR/<variant>/seed<k>")
    parser.add_argument("--out", required=True, type=output_dir, help="where ablation.csv and ablation.md go")
    parser.add_argument(
        "--workers",
        type=int_at_least(1, "worker count"),
        default=DEFAULT_WORKERS,
        help=f"training runs at a time and evaluation processes (default {DEFAULT_WORKERS})",
    )
    parser.add_argument("--no-train", action="store_true", help="evaluate the finished runs only; list the others")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace, plan: EvaluationPlan | None = None) -> int:
    """Train what is missing (unless ``--no-train``), evaluate every run, write the tables; the exit code."""
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            spec = load_spec(args.spec)
    except (ValueError, FileNotFoundError) as exc:
        print(f"edgefollow ablation: {exc}", file=sys.stderr)
        return USAGE_ERROR
    for warning in caught:
        print(f"edgefollow ablation: warning: {warning.message}", file=sys.stderr)
    runs = plan_runs(spec, args.runs)
    failed: list[str] = []
    if not args.no_train:
        try:
            failed = train_missing(spec, runs, args.workers)
        except KeyboardInterrupt:
            print("edgefollow ablation: interrupted; finished runs are kept, re-run to go on", file=sys.stderr)
            return INTERRUPTED
        runs = plan_runs(spec, args.runs)
    missing = [r for r in runs if r.missing]
    if missing:
        hint = "; run without --no-train to train them" if args.no_train else ""
        print(f"missing {len(missing)} of {len(runs)} runs{hint}:", file=sys.stderr)
        for r in missing:
            print(f"  {r.variant} seed {r.seed}: {r.missing}", file=sys.stderr)
    ready = [r for r in runs if not r.missing]
    if not ready:
        print("edgefollow ablation: no finished run to evaluate", file=sys.stderr)
        return RUN_FAILED
    try:
        code = _evaluate(args, spec, ready, missing, plan or EvaluationPlan())
    except KeyboardInterrupt:
        print(f"edgefollow ablation: interrupted; finished evaluation jobs are kept in {args.out / JOBS_FILE}, "
              "re-run to go on", file=sys.stderr)  # fmt: skip
        return INTERRUPTED
    return code or (RUN_FAILED if failed else 0)


def _evaluate(args: argparse.Namespace, spec: Spec, ready: list[Run], missing: list[Run], plan: EvaluationPlan) -> int:
    from edgefollow.evaluation import executors
    from edgefollow.evaluation.provenance import provenance
    from edgefollow.evaluation.studies.ablation_report import config_sha256, evaluate_runs, markdown, write_tables

    digest = config_sha256(spec, ready, plan)
    store = executors.JobStore(args.out / JOBS_FILE, digest)
    start = time.perf_counter()
    print(f"evaluating {len(ready)} runs on the model backend, {args.workers} processes", flush=True)
    with executors.make_executor("local", args.workers, not args.no_progress, None, store, batch=True) as pool:
        rows = evaluate_runs(ready, plan, pool)
    elapsed = time.perf_counter() - start
    stamp = provenance(digest)
    rows = [{**row, **stamp} for row in rows]
    argv = ["edgefollow", "ablation", "--spec", str(args.spec), "--runs", str(args.runs), "--out", str(args.out)]
    text = markdown(rows, plan.columns(), shlex.join(argv), missing)
    write_tables(rows, plan.columns(), args.out, text)
    store.remove()
    print(text)
    print(f"evaluated {len(ready)} runs in {elapsed:.0f} s; wrote {args.out / CSV_FILE} and {args.out / MARKDOWN_FILE}")
    return 0
