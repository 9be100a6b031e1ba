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
from edgefollow.envs import tasks
from edgefollow.envs.contours import Arc, ChainBuilder, Contour, Line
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


def python_random_contour(rng: np.random.Generator, spec: RandomContourSpec) -> Contour:
    """The Python reference of the compiled draw: ``ChainBuilder`` driven by the generator, then the checks."""
    cdf = tasks._choice_cdf(spec.piece_probabilities)
    for _ in range(spec.max_attempts):
        builder = ChainBuilder().line(spec.lead_in)
        length, counted = spec.lead_in, 1
        while length < spec.total_length - spec.exit_length:
            kind = int(cdf.searchsorted(rng.random(), side="right"))  # rng.choice(3, p=spec.piece_probabilities)
            sign = 1.0 if rng.random() < 0.5 else -1.0
            if kind == 1:
                radius = rng.uniform(*spec.radius_range)
                builder.arc(radius, sign * rng.uniform(*spec.arc_sweep_range))
            else:
                if kind == 2:
                    builder.corner(sign * rng.uniform(*spec.corner_range))
                builder.line(rng.uniform(*spec.straight_range))
            for piece in builder.pieces[counted:]:
                length += piece.length
            counted = len(builder.pieces)
        contour = builder.line(spec.exit_length).build("random")
        points = contour.polyline(2e-3)
        if not (tasks._polyline_self_intersects(points) or tasks._leaves(points, spec.workspace)):
            return contour
    raise RuntimeError(f"no contour in {spec.max_attempts} draws")


@pytest.mark.parametrize("name", ["default", *sorted(SPECS)])
def test_the_compiled_draw_equals_the_python_chain_builder(name):
    spec = RandomContourSpec(**({} if name == "default" else SPECS[name]))
    for seed in range(300, 700):
        compiled, reference = np.random.default_rng(seed), np.random.default_rng(seed)
        if seed % 2:  # a 32-bit draw before: the generator holds half a 64-bit output, which the draw keeps
            assert compiled.integers(7, dtype=np.uint32) == reference.integers(7, dtype=np.uint32)
        ours, theirs = random_contour(compiled, spec), python_random_contour(reference, spec)
        assert [_piece_values(p) for p in ours.pieces] == [_piece_values(p) for p in theirs.pieces], seed
        assert [type(p.turn) for p in ours.pieces if isinstance(p, Arc)] == [int] * sum(
            isinstance(p, Arc) for p in ours.pieces
        )
        assert compiled.bit_generator.state == reference.bit_generator.state, seed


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


@pytest.mark.parametrize("start", [0.01, 0.0, -0.002, 0.5])
def test_the_pool_rows_of_a_drawn_table_equal_the_pool_of_its_contour(start):
    """``random_draw.pool_rows`` (compiled) against ``ContourPool.of`` of the contour built from the same table."""
    from edgefollow.envs import random_draw
    from edgefollow.envs.kernels import ContourPool

    spec = RandomContourSpec(**SPECS["short"]) if start == 0.5 else RandomContourSpec()
    values = tasks._spec_values(spec)
    for seed in range(60):
        table = random_draw.draw_table(np.random.default_rng(seed), spec, values)
        pool = ContourPool.of([random_draw.contour_of(table)], start)
        vertices, ends, starts, hint, point, normal = random_draw.pool_rows(table, start)
        np.testing.assert_array_equal(pool.pieces[0], table)
        for ours, theirs in ((vertices, pool.vertices), (ends, pool.ends), (starts, pool.starts)):
            assert ours.tobytes() == theirs[0].tobytes(), seed  # signed zeros included
        assert (hint, starts[-1]) == (pool.start_hint[0], pool.total[0])
        assert point.tobytes() == pool.start_point[0].tobytes() and normal.tobytes() == pool.start_normal[0].tobytes()
