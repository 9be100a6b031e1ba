"""The stiffness study: quick runs' output folder, seeds, provenance and progress; the study hash."""

import re

import matplotlib

matplotlib.use("Agg")


# --------------------------------------------------------------------------- stiffness study


def _stiffness_study(*argv):
    import argparse

    from edgefollow.evaluation import stiffness_report

    parser = argparse.ArgumentParser()
    stiffness_report.register(parser.add_subparsers())
    return stiffness_report.run(parser.parse_args(["stiffness-study", *argv]))


def test_quick_stiffness_study_goes_to_results_quick_with_seeds_provenance_and_a_full_progress_bar(
    tmp_path, monkeypatch
):
    import csv

    import tqdm
    from edgefollow.evaluation.provenance import PROVENANCE_COLUMNS
    from edgefollow.evaluation.stiffness_report import QUICK_GRID_N_M

    bars = []
    real = tqdm.tqdm

    def recording(*args, **kwargs):
        bar = real(*args, **kwargs)
        bars.append(bar)
        return bar

    monkeypatch.setattr(tqdm, "tqdm", recording)
    monkeypatch.chdir(tmp_path)
    assert _stiffness_study("--quick", "--controllers", "standard") == 0
    assert not (tmp_path / "results" / "stiffness_study.csv").exists()  # the committed study is not touched
    with (tmp_path / "results" / "quick" / "stiffness_study.csv").open(newline="") as handle:
        rows = list(csv.DictReader(handle))
    assert len(rows) == len(QUICK_GRID_N_M)
    assert all(r["seeds"] == "0" and r["n_seeds"] == "1" for r in rows)
    assert all(re.fullmatch("[0-9a-f]{64}", r["config_sha256"]) and r["git_commit"] and r["date_utc"] for r in rows)
    assert set(PROVENANCE_COLUMNS) <= set(rows[0])
    (bar,) = bars
    assert bar.total == len(QUICK_GRID_N_M) and bar.n == bar.total


def test_the_study_hash_follows_what_decides_the_numbers():
    from edgefollow.evaluation.stiffness_report import study_config, study_sha256

    base = study_sha256(study_config(("standard",), (13850.0,), (0,), True))
    assert base == study_sha256(study_config(("standard",), (13850.0,), (0,), True))
    assert base != study_sha256(study_config(("standard",), (13850.0,), (0, 1), True))
    assert base != study_sha256(study_config(("standard",), (13850.0, 30000.0), (0,), True))
