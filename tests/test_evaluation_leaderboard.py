import csv
import os
import re

import pytest
from edgefollow.evaluation import leaderboard as lb
from edgefollow.evaluation.leaderboard import COMPARISON, LEADERBOARD, PREVIEW_STUDY, SWEEP
from edgefollow.evaluation.provenance import PROVENANCE_COLUMNS, package_versions, provenance

from edgefollow import atomic

REQUIRED_LEADERBOARD = (
    "controller", "task", "backend", "preview_steps", "preview_model", "top_speed_mm_s", "rms_force_error_n",
    "rms_force_error_std_n", "peak_force_error_n", "n_seeds", "seeds", "training_budget",
    "config_sha256", "git_commit", "package_versions", "date_utc",
)  # fmt: skip
REQUIRED_SWEEP = (
    "controller", "task", "backend", "tangential_speed_mm_s", "rms_force_error_n", "peak_force_error_n",
    "success_rate",
)  # fmt: skip


@pytest.mark.parametrize(("schema", "required"), [(LEADERBOARD, REQUIRED_LEADERBOARD), (SWEEP, REQUIRED_SWEEP)])
def test_schema_has_the_required_columns(schema, required):
    assert set(required) <= set(schema.columns)
    assert len(set(schema.columns)) == len(schema.columns)
    assert set(schema.key) <= set(schema.columns)


@pytest.mark.parametrize("schema", [LEADERBOARD, SWEEP, PREVIEW_STUDY])
def test_result_tables_carry_provenance(schema):
    assert set(PROVENANCE_COLUMNS) <= set(schema.columns)


def row(controller="fdp", task="step", speed="59", rms="1.7157", **extra):
    base = {"controller": controller, "task": task, "backend": "model", "preview_steps": "5"}
    base["preview_model"] = "geometry"
    return {**base, "top_speed_mm_s": speed, "rms_force_error_n": rms, **extra}


def test_upsert_replaces_rows_of_the_same_key(tmp_path):
    path = tmp_path / "leaderboard.csv"
    lb.upsert(path, LEADERBOARD, [row(), row("standard", "curved", "28")])
    lb.upsert(path, LEADERBOARD, [row(speed="60"), row("fep", "step", "51")])
    rows = lb.read_rows(path)
    assert [(r["controller"], r["task"], r["top_speed_mm_s"]) for r in rows] == [
        ("standard", "curved", "28"),
        ("fep", "step", "51"),
        ("fdp", "step", "60"),
    ]
    assert list(rows[0]) == list(LEADERBOARD.columns)


def test_rows_sort_in_canonical_then_numeric_order(tmp_path):
    path = tmp_path / "sweep.csv"
    rows = [
        {**row("ppo", "random"), "tangential_speed_mm_s": "100"},
        {**row("standard", "curved"), "tangential_speed_mm_s": "100"},
        {**row("standard", "curved"), "tangential_speed_mm_s": "20"},
        {**row("standard", "straight"), "tangential_speed_mm_s": "20"},
    ]
    out = lb.upsert(path, SWEEP, rows)
    order = [(r["controller"], r["task"], r["tangential_speed_mm_s"]) for r in out]
    assert order == [
        ("standard", "straight", "20"),
        ("standard", "curved", "20"),
        ("standard", "curved", "100"),
        ("ppo", "random", "100"),
    ]


def test_crash_mid_write_leaves_the_old_file_intact(tmp_path, monkeypatch):
    path = tmp_path / "leaderboard.csv"
    lb.upsert(path, LEADERBOARD, [row()])
    before = path.read_bytes()

    def crash(fd):
        raise OSError("disk full (simulated)")

    monkeypatch.setattr(atomic.os, "fsync", crash)
    with pytest.raises(OSError, match="simulated"):
        lb.upsert(path, LEADERBOARD, [row(speed="99")])
    assert path.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["leaderboard.csv"]  # no temp file left


def test_crash_before_replace_leaves_the_old_file_intact(tmp_path, monkeypatch):
    path = tmp_path / "table.csv"
    lb.write_atomic(path, "old\n")
    monkeypatch.setattr(atomic.os, "replace", lambda *a: (_ for _ in ()).throw(KeyboardInterrupt()))
    with pytest.raises(KeyboardInterrupt):
        lb.write_atomic(path, "new\n")
    assert path.read_text() == "old\n" and len(list(tmp_path.iterdir())) == 1


def test_atomic_write_creates_a_normally_readable_file(tmp_path):
    path = tmp_path / "sub" / "file.csv"
    lb.write_atomic(path, "a,b\n")
    umask = os.umask(0)
    os.umask(umask)
    assert path.stat().st_mode & 0o777 == 0o666 & ~umask


@pytest.mark.parametrize(
    ("value", "text"), [(1.23456, "1.2346"), (0.0, "0.0000"), (True, "yes"), (False, "no"), (None, ""), (5, "5")]
)
def test_fixed_float_formatting(value, text):
    assert lb.fmt(value) == text


def test_markdown_table():
    text = lb.markdown_table([row(training_budget="1|2")], columns=(("controller", "ctrl"), ("top_speed_mm_s", "v")))
    assert text == "| ctrl | v |\n|---|---:|\n| fdp | 59 |\n"
    full = lb.markdown_table([row(), row("standard")])
    lines = full.splitlines()
    assert len(lines) == 4 and all(line.startswith("|") and line.endswith("|") for line in lines)
    cells = [len(re.findall(r"(?<!\\)\|", line)) for line in lines]
    assert len(set(cells)) == 1  # escaped pipes in titles or values do not split cells
    assert "\\|" in lb.markdown_table([row(training_budget="a|b")])


def test_leaderboard_markdown_reads_the_csv(tmp_path):
    path = tmp_path / "leaderboard.csv"
    lb.upsert(path, LEADERBOARD, [row()])
    assert "| fdp | step | model | 5 | geometry | 59 |  |  |  | 1.7157 |" in lb.leaderboard_markdown(path)


def test_paper_comparison():
    rows = lb.paper_comparison([row("standard", "straight", "46"), row("fdp", "curved", "62"), row("ppo", "step")])
    assert [(r["controller"], r["task"], r["paper_top_speed_mm_s"], r["difference_mm_s"]) for r in rows] == [
        ("standard", "straight", "62", "-16"),
        ("fdp", "curved", "32", "30"),
    ]
    assert set(rows[0]) == set(COMPARISON.columns)


def test_paper_values_are_yongs():
    speeds = lb.PAPER_TOP_SPEEDS_MM_S
    assert [speeds[(c, "straight")] for c in ("standard", "fep", "fdp")] == [62, 72, 93]
    assert [speeds[(c, "step")] for c in ("standard", "fep", "fdp")] == [23, 28, 32]
    assert [speeds[(c, "curved")] for c in ("standard", "fep", "fdp")] == [24, 29, 32]


def test_provenance_columns():
    stamp = provenance("abc")
    assert set(stamp) == set(PROVENANCE_COLUMNS) and stamp["config_sha256"] == "abc"
    assert stamp["date_utc"].endswith("+00:00")
    assert "numpy=" in package_versions() and package_versions(("no-such-dist",)) == "no-such-dist=absent"


def test_render_csv_quotes_and_orders(tmp_path):
    text = lb.render_csv(COMPARISON, [{"controller": "a,b", "unknown": "x"}])
    parsed = list(csv.DictReader(text.splitlines()))
    assert parsed[0]["controller"] == "a,b" and "unknown" not in parsed[0]


def test_rows_written_before_the_preview_model_column_are_read_as_the_path_window(tmp_path):
    path = tmp_path / "leaderboard.csv"
    old = row()
    del old["preview_model"]
    lb.write_atomic(path, lb.render_csv(lb.Schema("x", tuple(old), tuple(old)), [old]))
    assert "preview_model" not in path.read_text()
    rows = lb.upsert(path, LEADERBOARD, [row(speed="61")])
    assert [(r["preview_model"], r["top_speed_mm_s"]) for r in rows] == [("geometry", "61"), ("path", "59")]
    assert lb.paper_comparison(rows)[0]["preview_model"] == "geometry"


@pytest.mark.parametrize(
    ("cells", "shown"),
    [
        ({"top_speed_mm_s": "62", "at_cap": "no", "monotone": "yes"}, "62"),
        ({"top_speed_mm_s": "500", "at_cap": "yes", "monotone": "yes"}, "≥ 500"),
        (
            {
                "top_speed_mm_s": "0",
                "at_cap": "no",
                "low_speed_failure_mm_s": "2",
                "search_speed_mm_s": "60",
                "monotone": "no",
                "highest_pass_mm_s": "60",
            },
            "0 (fails at 2; 60 above it); passes at 60",
        ),
        ({"top_speed_mm_s": "85", "at_cap": "no", "monotone": "no", "highest_pass_mm_s": "110"}, "85; passes at 110"),
        (
            {
                "top_speed_mm_s": "131.7",
                "at_cap": "0/5",
                "monotone": "yes",
                "top_speed_ci_low_mm_s": "118.0",
                "top_speed_ci_high_mm_s": "140.0",
                "training_seeds": "0;1;2;3;4",
            },
            "131.7 [118.0, 140.0]",
        ),
        (
            {
                "top_speed_mm_s": "420.0",
                "at_cap": "2/5",
                "monotone": "yes",
                "top_speed_ci_low_mm_s": "300.0",
                "top_speed_ci_high_mm_s": "500.0",
                "training_seeds": "0;1;2;3;4",
            },
            "≥ 420.0 [300.0, 500.0]",
        ),
    ],
)
def test_the_speed_cell_says_what_is_censored_failed_or_not_monotone(cells, shown):
    assert lb.speed_cell(cells) == shown


def test_results_changes_do_not_make_the_source_dirty(tmp_path):
    """A regenerated results/ (or a later stage of --protocol full) keeps the plain commit; code changes do not."""
    import subprocess

    from edgefollow import gitinfo

    def git(*args):
        subprocess.run(["git", *args], cwd=tmp_path, check=True, capture_output=True)

    git("init", "-q")
    (tmp_path / "results").mkdir()
    (tmp_path / "results" / "leaderboard.csv").write_text("a\n")
    (tmp_path / "code.py").write_text("x = 1\n")
    git("add", ".")
    git("-c", "user.email=a@b", "-c", "user.name=a", "commit", "-qm", "c")
    assert not gitinfo.source_dirty(tmp_path)
    (tmp_path / "results" / "leaderboard.csv").write_text("b\n")
    assert not gitinfo.source_dirty(tmp_path / "results")
    (tmp_path / "code.py").write_text("x = 2\n")
    assert gitinfo.source_dirty(tmp_path)
    commit = gitinfo.head(tmp_path)
    assert provenance_commit(tmp_path) == f"{commit}-dirty"


def provenance_commit(path):
    from edgefollow.evaluation.provenance import git_commit

    return git_commit(path)


def test_limit_columns_come_from_the_limits_or_stay_empty():
    """limit_mm_s is the task's limit, limit_share the tolerable speed over it; no limits: both empty."""
    filled = lb.with_limits([row()], {"step": 475.0})[0]
    assert (filled["limit_mm_s"], filled["limit_share"]) == ("475", f"{59 / 475:.3f}")
    empty = lb.with_limits([row()], None)[0]
    assert (empty["limit_mm_s"], empty["limit_share"]) == ("", "")
    assert lb.with_limits([row()], {"curved": 488.0})[0]["limit_mm_s"] == ""
