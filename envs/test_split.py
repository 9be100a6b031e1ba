"""The public test split: fixed, named contours from families outside the Random generator's support.

``EdgeFollow/Random-v0`` (:class:`~edgefollow.envs.tasks.RandomContourSpec`) draws straight runs of
15–50 mm, arcs of radius 20–80 mm sweeping 20–90° and corners of 10–45°. Every contour here has at least
one feature it never draws: a corner sharper than 45°, an arc of radius below 20 mm or sweeping more than
90°, or corners closer together than its shortest straight run (15 mm). The split is versioned
(:data:`TEST_SPLIT_VERSION`); a change of any contour is a new version (the tests hash every contour).

Every contour starts at the origin heading along +x (the workpiece on the left), about 0.15–0.30 m long,
stays inside :data:`~edgefollow.envs.tasks.WORKSPACE_ANNULUS` (the PUMA 560 resets on it), has pieces at
least the default 5 mm tool radius long and no pocket that tool cannot enter
(:func:`~edgefollow.envs.contours.tool_pocket`: every concave corner's interior angle is above 90°).

``EdgeFollow/Test-v0`` runs them: ``contour_options={"name": "wave"}`` fixes one; without a name,
``reset(seed=s)`` runs contour ``s % N`` of :data:`TEST_SPLIT_NAMES` and each ``reset()`` without a seed the
next one (from contour 0 if no seed was ever given).
"""

from __future__ import annotations

import hashlib
import math
import numbers
import pathlib
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from edgefollow.envs.contours import Arc, ChainBuilder, Contour, Line, tool_pocket

#: The split's version: contours never change within a version (their hashes are tested).
TEST_SPLIT_VERSION = "v0"
#: The task name of the split (``EdgeFollow/Test-v0``).
TEST_TASK = "test"
#: m, the default tool radius every contour is checked against (EnvConfig.tool_radius).
SPLIT_TOOL_RADIUS_M = 0.005
#: m, straight lead-in (the tool starts in contact there) and exit of every contour, as Random's.
LEAD_IN_M, EXIT_M = 0.04, 0.03
#: Decimal places of the geometry (m, rad) hashed by :func:`contour_sha256`: 1 nm and 1 nrad, far below any
#: difference a controller feels and far above the last-bit differences of another platform's libm (which,
#: at 1e-12, would flip a rounding of one of the split's ~400 numbers with a probability of a few percent).
HASH_DECIMALS = 9


def _deg(angle: float) -> float:
    return math.radians(angle)


def sharp_convex() -> Contour:
    """Convex corners of 90° and 60° (Random's corners stop at 45°)."""
    b = ChainBuilder().line(0.06).corner(_deg(90.0)).line(0.05).corner(_deg(60.0)).line(0.06)
    return b.build("sharp_convex")


def sharp_concave() -> Contour:
    """Concave corners of 60° and 80° (interior angles 120° and 100°; Random's stop at 45°)."""
    b = ChainBuilder().line(0.06).corner(_deg(-60.0)).line(0.05).corner(_deg(-80.0)).line(0.06)
    return b.build("sharp_concave")


def small_radius() -> Contour:
    """Arcs of radius 10 mm (convex, 90°), 12 mm (concave, 90°) and 8 mm (convex, 60°): Random's start at 20 mm."""
    b = ChainBuilder().line(LEAD_IN_M + 0.01).arc(0.010, _deg(90.0)).line(0.04).arc(0.012, _deg(-90.0))
    return b.line(0.04).arc(0.008, _deg(60.0)).line(0.04).build("small_radius")


#: Wave: radius (m) and sweep (rad) of its arcs and number of periods (4 R sin(sweep / 2) = 46 mm long each).
WAVE_RADIUS_M, WAVE_SWEEP_RAD, WAVE_PERIODS = 0.015, _deg(100.0), 4


def wave() -> Contour:
    """A smooth periodic edge: tangent-continuous arcs of 15 mm alternating ±100° (10.7 mm crest to trough)."""
    b = ChainBuilder().line(LEAD_IN_M).arc(WAVE_RADIUS_M, WAVE_SWEEP_RAD / 2)
    for k in range(2 * WAVE_PERIODS - 1):
        b.arc(WAVE_RADIUS_M, WAVE_SWEEP_RAD * (-1.0 if k % 2 == 0 else 1.0))
    return b.arc(WAVE_RADIUS_M, WAVE_SWEEP_RAD / 2).line(EXIT_M).build("wave")


#: Zigzag: corner angle (rad), run between corners (m) and number of corners.
ZIGZAG_CORNER_RAD, ZIGZAG_RUN_M, ZIGZAG_CORNERS = _deg(40.0), 0.010, 12  # 12 runs between 13 corners


def zigzag() -> Contour:
    """Corners of ±40° (±20° first and last) 10 mm apart (Random's: 15 mm or more), convex and concave in turn."""
    b = ChainBuilder().line(LEAD_IN_M + 0.01).corner(ZIGZAG_CORNER_RAD / 2)
    for k in range(ZIGZAG_CORNERS - 1):
        b.line(ZIGZAG_RUN_M).corner(ZIGZAG_CORNER_RAD * (-1.0 if k % 2 == 0 else 1.0))
    return b.line(ZIGZAG_RUN_M).corner(ZIGZAG_CORNER_RAD / 2).line(EXIT_M + 0.01).build("zigzag")


#: Castellated edge: corner angle (rad), flank and crest/trough run (m), number of battlements.
CASTLE_CORNER_RAD, CASTLE_FLANK_M, CASTLE_RUN_M, CASTLE_PERIODS = _deg(70.0), 0.008, 0.012, 4


def castellated() -> Contour:
    """Trapezoidal battlements: corners of ±70° (convex and concave) 8–12 mm apart, four times."""
    b = ChainBuilder().line(LEAD_IN_M + 0.01)
    for _ in range(CASTLE_PERIODS):
        b.corner(CASTLE_CORNER_RAD).line(CASTLE_FLANK_M).corner(-CASTLE_CORNER_RAD).line(CASTLE_RUN_M)
        b.corner(-CASTLE_CORNER_RAD).line(CASTLE_FLANK_M).corner(CASTLE_CORNER_RAD).line(CASTLE_RUN_M)
    return b.line(EXIT_M).build("castellated")


#: Seed of the mixed contour's draw (numpy.random.default_rng) and its length target (m).
MIXED_SEED, MIXED_LENGTH_M = 17, 0.26
#: Mixed contour's ranges: sharp corners (rad), small radii (m), arc sweeps (rad), short runs (m).
MIXED_CORNER_RAD = (_deg(50.0), _deg(75.0))
MIXED_RADIUS_M = (0.008, 0.015)
MIXED_SWEEP_RAD = (_deg(30.0), _deg(120.0))
MIXED_RUN_M = (0.006, 0.014)
#: Draws of the mixed contour before giving up (the first valid one from MIXED_SEED is the contour).
MIXED_ATTEMPTS = 200


def mixed(seed: int = MIXED_SEED) -> Contour:
    """A seeded sequence mixing sharp corners, small radii and short runs, convex and concave.

    Pieces are drawn from ``numpy.random.default_rng(seed)`` (a corner then a short run, or a small arc, each
    half the time), repeated until the contour is valid (see :func:`check_split_contour`).
    """
    rng = np.random.default_rng(seed)
    for _ in range(MIXED_ATTEMPTS):
        b = ChainBuilder().line(LEAD_IN_M)
        while sum(p.length for p in b.pieces) < MIXED_LENGTH_M - EXIT_M:
            sign = 1.0 if rng.random() < 0.5 else -1.0
            if rng.random() < 0.5:
                b.corner(sign * rng.uniform(*MIXED_CORNER_RAD)).line(rng.uniform(*MIXED_RUN_M))
            else:
                b.arc(rng.uniform(*MIXED_RADIUS_M), sign * rng.uniform(*MIXED_SWEEP_RAD)).line(
                    rng.uniform(*MIXED_RUN_M)
                )
        contour = b.line(EXIT_M).build("mixed")
        if not contour_problems(contour):
            return contour
    raise RuntimeError(f"mixed: no valid contour in {MIXED_ATTEMPTS} draws from seed {seed}")


@dataclass(frozen=True)
class SplitEntry:
    """One contour of the split: its name, family, what Random never draws, its factory and seed."""

    name: str
    family: str
    out_of_distribution: str
    build: Callable[[], Contour]
    seed: int | None = None


#: The split, in order (``reset(seed=s)`` of the unnamed id runs entry ``s % len(TEST_SPLIT)``).
TEST_SPLIT: tuple[SplitEntry, ...] = (
    SplitEntry("sharp_convex", "sharp corners", "convex corners of 90° and 60° (Random: <= 45°)", sharp_convex),
    SplitEntry("sharp_concave", "sharp corners", "concave corners of 60° and 80° (Random: <= 45°)", sharp_concave),
    SplitEntry("small_radius", "small radii", "arcs of radius 8–12 mm (Random: >= 20 mm)", small_radius),
    SplitEntry(
        "wave", "smooth periodic", "4 periods of tangent 15 mm arcs sweeping 100° (Random: >= 20 mm, <= 90°)", wave
    ),
    SplitEntry("zigzag", "corner runs", "11 corners of 40° (20° at the ends), 10 mm apart (Random: >= 15 mm)", zigzag),
    SplitEntry(
        "castellated", "corner runs", "16 corners of 70°, 8–12 mm apart (Random: <= 45°, >= 15 mm)", castellated
    ),
    SplitEntry(
        "mixed",
        "mixed",
        "6 corners of 54–64°, 6 arcs of 8.8–13.8 mm sweeping 33–113°, runs of 6–14 mm",
        mixed,
        MIXED_SEED,
    ),
)
#: The contours' names, in split order.
TEST_SPLIT_NAMES = tuple(entry.name for entry in TEST_SPLIT)
_ENTRIES = {entry.name: entry for entry in TEST_SPLIT}


def split_contour(name: str = TEST_SPLIT[0].name) -> Contour:
    """The split's contour ``name`` (one of :data:`TEST_SPLIT_NAMES`).

    Raises:
        ValueError: an unknown name (with a "did you mean").
    """
    from edgefollow.validation import suggest

    if not isinstance(name, str) or name not in _ENTRIES:
        raise ValueError(
            f"name: expected a test-split contour, one of {TEST_SPLIT_NAMES}, got {name!r}."
            f"{suggest(str(name), TEST_SPLIT_NAMES)}"
        )
    return _ENTRIES[name].build()


def contour_geometry(contour: Contour) -> list[tuple]:
    """Every piece's parameters (m, rad), rounded to HASH_DECIMALS: what :func:`contour_sha256` hashes."""

    def r(values: tuple[float, ...]) -> tuple[float, ...]:
        return tuple(round(float(v), HASH_DECIMALS) + 0.0 for v in values)  # + 0.0: no negative zero

    rows: list[tuple] = []
    for p in contour.pieces:
        if isinstance(p, Line):
            rows.append(("line", *r((*p.start, *p.tangent, p.length))))
        elif isinstance(p, Arc):
            rows.append(("arc", *r((*p.center, p.radius, p.theta0, p.length)), p.turn))
    return rows


def contour_sha256(contour: Contour) -> str:
    """SHA-256 (hex) of the contour's name and rounded geometry (:func:`contour_geometry`)."""
    text = repr((contour.name, contour_geometry(contour)))
    return hashlib.sha256(text.encode()).hexdigest()


def contour_problems(contour: Contour, tool_radius: float = SPLIT_TOOL_RADIUS_M) -> list[str]:
    """Why ``contour`` cannot be in the split (empty: it can): self-intersection, workspace, pieces, pocket."""
    from edgefollow.envs.tasks import WORKSPACE_ANNULUS, _leaves, _polyline_self_intersects

    points = contour.polyline(1e-3)
    problems = []
    if _polyline_self_intersects(points):
        problems.append("it intersects itself")
    if _leaves(points, WORKSPACE_ANNULUS):
        problems.append("it leaves the workspace annulus")
    if min(p.length for p in contour.pieces) < tool_radius:
        problems.append(f"a piece is shorter than the {tool_radius * 1e3:g} mm tool radius")
    if tool_pocket(contour, tool_radius) is not None:
        problems.append("the tool cannot enter a pocket")
    return problems


def split_index(seed: Any, previous: int | None) -> int:
    """Contour of the unnamed id's next episode: ``seed % N``, or the one after ``previous`` (0 first)."""
    if isinstance(seed, numbers.Integral) and not isinstance(seed, bool):
        return int(seed) % len(TEST_SPLIT)
    return 0 if previous is None else (previous + 1) % len(TEST_SPLIT)


#: Columns of the split figure's small multiples, and its resolution (dots per inch).
FIGURE_COLUMNS, FIGURE_DPI = 4, 110


def draw_test_split(path: str | pathlib.Path = "results/figures/test_split.png") -> pathlib.Path:
    """Draw every contour of the split (small multiples, one per name, the workpiece side shaded) to ``path``.

    ``python -c "from edgefollow.envs.test_split import draw_test_split; draw_test_split()"`` (docs/protocol.md).
    """
    import matplotlib.pyplot as plt

    from edgefollow.atomic import atomic_path

    rows = math.ceil(len(TEST_SPLIT) / FIGURE_COLUMNS)
    fig, axes = plt.subplots(rows, FIGURE_COLUMNS, figsize=(3.2 * FIGURE_COLUMNS, 3.0 * rows), squeeze=False)
    for ax, entry in zip(axes.flat, TEST_SPLIT, strict=False):
        contour = entry.build()
        pts = contour.polyline(5e-4) * 1e3
        ax.plot(pts[:, 0], pts[:, 1], color="k", lw=1.5)
        normals = np.array([contour.normal(s) for s in np.linspace(0.0, contour.length, 60)])
        marks = np.array([contour.point(s) for s in np.linspace(0.0, contour.length, 60)]) * 1e3
        ax.quiver(marks[:, 0], marks[:, 1], -normals[:, 0], -normals[:, 1], color="0.6", scale=40, width=0.004)
        ax.plot(*pts[0], "o", color="tab:green", ms=5)
        ax.plot(*pts[-1], "s", color="tab:red", ms=5)
        ax.set_title(f"{entry.name} ({contour.length * 1e3:.0f} mm)", fontsize=10)
        ax.set_aspect("equal", adjustable="datalim")
        ax.tick_params(labelsize=7)
        ax.grid(alpha=0.3)
    for ax in list(axes.flat)[len(TEST_SPLIT) :]:
        ax.axis("off")
    fig.suptitle(
        f"EdgeFollow/Test-v0 ({TEST_SPLIT_VERSION}): mm, start o, end □, grey arrows point into the workpiece",
        fontsize=10,
    )
    fig.tight_layout()
    out = pathlib.Path(path)
    with atomic_path(out) as temp:  # no matplotlib version in the PNG: re-runs give identical files
        fig.savefig(temp, dpi=FIGURE_DPI, metadata={"Software": None})
    plt.close(fig)
    return out
