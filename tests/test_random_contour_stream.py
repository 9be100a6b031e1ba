"""The Random task's contours as data: every seed's pieces and the generator's position after the draw.

The digests were recorded with the Python chain builder (``ChainBuilder`` driven by ``Generator.random``
and ``Generator.uniform``); the compiled draw must reproduce them bit for bit, and leave the generator
where the Python draw left it, since the episode's draws and the sensor noise follow from the same stream.
"""

from __future__ import annotations

import hashlib
import math

import numpy as np
import pytest
from edgefollow.envs.contours import Arc, Contour, Line
from edgefollow.envs.tasks import RandomContourSpec, make_contour, random_contour
from gymnasium.utils import seeding

#: sha256[:16] of seeds 0..299 (default options), and of seeds 0..99 of each spec of :data:`SPECS`.
DIGESTS = {
    "default": "de436036a0716298",
    "free": "6eefdf930a0c589b",
    "short": "e3257caff91657d6",
}
#: Other specs: no workspace annulus (more self-intersections decide), and short pieces with tight arcs.
SPECS = {
    "free": {"workspace": None, "total_length": 0.6},
    "short": {"straight_range": (0.002, 0.01), "radius_range": (0.005, 0.03), "total_length": 0.2},
}


def _piece_values(piece: Line | Arc) -> tuple[float, ...]:
    if isinstance(piece, Arc):
        return (1.0, *piece.center, piece.radius, piece.theta0, float(piece.turn), piece.length)
    return (0.0, *piece.start, *piece.tangent, piece.length)


def stream_digest(seeds: range, options: dict) -> str:
    """The digest of the contours of ``seeds`` (the single env's generators) and of the next draw after each."""
    digest = hashlib.sha256()
    for seed in seeds:
        rng = seeding.np_random(seed)[0]
        contour = make_contour("random", rng, options)
        for piece in contour.pieces:
            digest.update(np.array(_piece_values(piece), dtype=np.float64).tobytes())
        digest.update(np.array([rng.random(), rng.standard_normal()]).tobytes())  # where the stream goes on
    return digest.hexdigest()[:16]


@pytest.mark.parametrize("name", sorted(DIGESTS))
def test_random_contours_of_the_seeds_are_unchanged(name):
    seeds, options = (range(300), {}) if name == "default" else (range(100), SPECS[name])
    assert stream_digest(seeds, options) == DIGESTS[name]


def test_a_random_contour_continues_the_stream_of_its_generator():
    """Two draws from one generator: the second starts where the first ended (no draw is skipped or repeated)."""
    rng = np.random.default_rng(5)
    first, second = random_contour(rng), random_contour(rng)
    assert isinstance(first, Contour) and [p.length for p in first.pieces] != [p.length for p in second.pieces]
    again = np.random.default_rng(5)
    random_contour(again)
    assert [p.length for p in random_contour(again).pieces] == [p.length for p in second.pieces]


def test_an_impossible_random_spec_names_its_attempts():
    spec = RandomContourSpec(workspace=(0.0, 0.0, 0.0, 0.01), max_attempts=3)
    with pytest.raises(RuntimeError, match="in 3 draws"):
        random_contour(np.random.default_rng(0), spec)
    assert math.isfinite(RandomContourSpec().total_length)


if __name__ == "__main__":
    for key in sorted(DIGESTS):
        seeds, options = (range(300), {}) if key == "default" else (range(100), SPECS[key])
        print(f'    "{key}": "{stream_digest(seeds, options)}",')
