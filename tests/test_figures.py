"""Figures: every title fits inside its figure (a cut subtitle is unreadable in the README)."""

from __future__ import annotations

import csv
import pathlib

import pytest
from edgefollow.evaluation import figures

REPO = pathlib.Path(__file__).resolve().parents[1]


def test_the_tolerable_speed_titles_fit_in_the_figure(tmp_path: pathlib.Path, monkeypatch: pytest.MonkeyPatch) -> None:
    with (REPO / "results" / "leaderboard.csv").open(newline="") as handle:
        rows = list(csv.DictReader(handle))
    extents = []
    save = figures.save_figure

    def measuring_save(fig, path):
        renderer = fig.canvas.get_renderer()
        fig.draw(renderer)
        extents.extend((text.get_window_extent(renderer), fig.bbox) for ax in fig.axes for text in [ax.title])
        return save(fig, path)

    monkeypatch.setattr(figures, "save_figure", measuring_save)
    figures.tolerable_speed_figure(rows, tmp_path)
    assert extents
    for title, page in extents:
        assert page.x0 <= title.x0 and title.x1 <= page.x1 and title.y1 <= page.y1, (title, page)
