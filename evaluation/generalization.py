"""The generalization gap: tolerable speed on the train split (Random) beside the public test split.

The learned agents are trained on seeded Random contours; the test split (``EdgeFollow/Test-v0``,
:mod:`edgefollow.envs.test_split`) holds contours from families outside the Random generator's support.
Per controller (and preview window) and backend:

* ``train_top_speed_mm_s``: the tolerable speed on Random (an agent: the IQM over its training seeds);
* ``test_top_speed_mm_s``: the IQM over every (test contour, training seed) run, with a 95 % stratified
  bootstrap interval (contours are the strata, as tasks in rliable); a classical controller has one run
  per contour, so this is the IQM over the contours;
* ``test_min_top_speed_mm_s`` and ``hardest_contour``: the contour it follows slowest;
* ``gap`` = test / train: 1 means no loss on unseen geometry.
"""

from __future__ import annotations

from collections.abc import Sequence

from edgefollow.evaluation.config import TEST_TASK_PREFIX
from edgefollow.evaluation.leaderboard import Row, Schema, fmt
from edgefollow.evaluation.provenance import PROVENANCE_COLUMNS
from edgefollow.evaluation.statistics import iqm_interval

TRAIN_TASK = "random"
GENERALIZATION = Schema(
    "generalization.csv",
    (
        "controller",
        "backend",
        "preview_steps",
        "preview_model",
        "train_top_speed_mm_s",
        "test_top_speed_mm_s",
        "test_top_speed_ci_low_mm_s",
        "test_top_speed_ci_high_mm_s",
        "test_min_top_speed_mm_s",
        "hardest_contour",
        "gap",
        "n_test_contours",
        "training_seeds",
        *PROVENANCE_COLUMNS,
    ),
    key=("controller", "backend", "preview_steps", "preview_model"),
    numeric=("preview_steps",),
    legacy=(),
)


def _who(row: Row) -> tuple[str, str, str, str]:
    return row["controller"], row["backend"], row["preview_steps"], row["preview_model"]


def generalization_rows(leaderboard: Sequence[Row], seeds: Sequence[Row]) -> list[Row]:
    """One row per controller that has a Random row and at least one test-split row in ``leaderboard``.

    ``seeds``: the per-training-seed rows (``leaderboard_seeds.csv``) of the aggregated agents.
    """
    out = []
    for who in dict.fromkeys(_who(r) for r in leaderboard):
        mine = [r for r in leaderboard if _who(r) == who]
        train = next((r for r in mine if r["task"] == TRAIN_TASK), None)
        tests = [r for r in mine if r["task"].startswith(TEST_TASK_PREFIX)]
        if train is None or not tests:
            continue
        per_seed = [r for r in seeds if (r["agent"], *_who(r)[1:]) == who]
        if train.get("training_seeds") and per_seed:
            runs = [[float(r["top_speed_mm_s"]) for r in per_seed if r["task"] == t["task"]] for t in tests]
        else:
            runs = [[float(t["top_speed_mm_s"]) for t in tests]]  # one run per contour: one stratum
        test = iqm_interval(*[r for r in runs if r])
        hardest = min(tests, key=lambda r: float(r["top_speed_mm_s"]))
        train_speed = float(train["top_speed_mm_s"])
        out.append(
            {
                "controller": who[0],
                "backend": who[1],
                "preview_steps": who[2],
                "preview_model": who[3],
                "train_top_speed_mm_s": train["top_speed_mm_s"],
                "test_top_speed_mm_s": fmt(test.value, 1),
                "test_top_speed_ci_low_mm_s": fmt(test.low, 1),
                "test_top_speed_ci_high_mm_s": fmt(test.high, 1),
                "test_min_top_speed_mm_s": hardest["top_speed_mm_s"],
                "hardest_contour": hardest["task"].removeprefix(TEST_TASK_PREFIX),
                "gap": fmt(test.value / train_speed, 2) if train_speed > 0 else "",
                "n_test_contours": str(len(tests)),
                "training_seeds": train.get("training_seeds", ""),
                **{c: train.get(c, "") for c in PROVENANCE_COLUMNS},
            }
        )
    return out


def generalization_markdown(rows: Sequence[Row]) -> str:
    """The gap table (Markdown)."""
    header = (
        "| controller | backend | preview | Random (train split) | test split (IQM [95 % CI]) | hardest contour | "
        "test / train |\n|---|---|---|---:|---:|---|---:|"
    )
    body = [
        f"| {r['controller']} | {r['backend']} | {r['preview_model']} | {r['train_top_speed_mm_s']} | "
        f"{r['test_top_speed_mm_s']} [{r['test_top_speed_ci_low_mm_s']}, {r['test_top_speed_ci_high_mm_s']}] | "
        f"{r['hardest_contour']} ({r['test_min_top_speed_mm_s']}) | {r['gap']} |"
        for r in rows
    ]
    return "\n".join([header, *body]) + "\n"
