"""The task catalogue: the paper's contours, seeded random contours and user polylines."""

from __future__ import annotations

import functools
import inspect
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from edgefollow.envs.contours import (
    LENGTH_TOL_M,
    MAX_CONTOUR_EXTENT_M,
    Contour,
    Line,
    check_extent,
    check_reach,
    curved_contour,
    step_contour,
    straight_contour,
    tool_pocket,
)
from edgefollow.envs.test_split import TEST_TASK, split_contour

from edgefollow.validation import is_number, suggest

#: Where Random contours may go, as (cx, cy, r_min, r_max) in plane coordinates (m): an annulus around the
#: PUMA 560's base. The PyBullet backend puts the plane origin at world (0.20, -0.52) m (its
#: PLANE_ORIGIN_WORLD_M), so the base axis is at plane (-0.20, 0.52); with the tool vertical, the smallest
#: singular value of the tip Jacobian depends on the distance from that axis only and is >= 0.10 (twice the
#: backend's reset threshold MIN_SINGULAR_VALUE) from 0.375 to 0.825 m (measured; tests/test_bullet.py).
#: Without this bound about 1 % of Random contours came near a singularity and failed the PyBullet reset.
WORKSPACE_ANNULUS = (-0.20, 0.52, 0.375, 0.825)


@dataclass(frozen=True)
class RandomContourSpec:
    """Ranges of the random contour generator (SI units: m and rad)."""

    total_length: float = 0.30  # m, approximate length of the contour
    lead_in: float = 0.04  # m, straight run at the start (the tool starts in contact there)
    exit_length: float = 0.03  # m, straight run at the end
    straight_range: tuple[float, float] = (0.015, 0.05)  # m
    radius_range: tuple[float, float] = (0.02, 0.08)  # m, arcs of radius >= 20 mm
    arc_sweep_range: tuple[float, float] = (math.radians(20.0), math.radians(90.0))  # rad
    corner_range: tuple[float, float] = (math.radians(10.0), math.radians(45.0))  # rad, corners <= 45 deg
    piece_probabilities: tuple[float, float, float] = (0.3, 0.4, 0.3)  # straight, arc, corner
    max_attempts: int = 100
    #: (cx, cy, r_min, r_max) m: the annulus (centre in plane coordinates) every contour point stays in
    #: (None: anywhere); by default the PUMA 560's well-conditioned annulus.
    workspace: tuple[float, float, float, float] | None = WORKSPACE_ANNULUS

    def __post_init__(self) -> None:
        for name in ("total_length", "lead_in", "exit_length"):
            value = getattr(self, name)
            if not (is_number(value) and 0.0 < value <= MAX_CONTOUR_EXTENT_M):
                raise ValueError(
                    f"{name}: expected a positive length in m, at most {MAX_CONTOUR_EXTENT_M:g} m (the PUMA 560 "
                    f"reaches less than 1 m), got {value!r}; lengths are in metres (SI): did you type millimetres?"
                )
        for name, upper in (
            ("straight_range", MAX_CONTOUR_EXTENT_M),
            ("radius_range", MAX_CONTOUR_EXTENT_M),
            ("arc_sweep_range", math.pi),
            ("corner_range", math.pi),
        ):
            value = getattr(self, name)
            if not (_numbers(value, 2) and 0.0 < value[0] <= value[1] <= upper):
                bound = (
                    f"m, at most {upper:g} m; SI units: did you type millimetres?"
                    if upper == MAX_CONTOUR_EXTENT_M
                    else f"rad, at most {upper:.4f}"
                )
                raise ValueError(f"{name}: expected (low, high) with 0 < low <= high ({bound}), got {value!r}")
        p = self.piece_probabilities
        if not (_numbers(p, 3) and min(p) >= 0.0 and abs(sum(p) - 1.0) < 1e-8):
            raise ValueError(
                f"piece_probabilities: expected 3 non-negative numbers (straight, arc, corner) summing to 1, got {p!r}"
            )
        if not (isinstance(self.max_attempts, int) and self.max_attempts >= 1):
            raise ValueError(f"max_attempts: expected a positive integer, got {self.max_attempts!r}")
        w = self.workspace
        if w is not None and not (_numbers(w, 4) and 0.0 <= w[2] < w[3]):
            raise ValueError(f"workspace: expected None or (cx, cy, r_min, r_max) in m, 0 <= r_min < r_max, got {w!r}")


def _numbers(value: Any, count: int) -> bool:
    """A tuple or list of ``count`` finite real numbers."""
    return isinstance(value, tuple | list) and len(value) == count and all(is_number(v) for v in value)


def random_contour(rng: np.random.Generator, spec: RandomContourSpec | None = None) -> Contour:
    """A seeded smooth contour of straight runs, arcs and sharp corners, convex and concave.

    The draw is repeated (from the same generator) until the contour does not intersect itself and stays
    inside ``spec.workspace``. Compiled (:mod:`edgefollow.envs.random_draw`): a chain of pieces whose kind
    (``piece_probabilities``), turn sign and size (``Generator.uniform`` within the spec's ranges) are drawn
    piece by piece, ending with the exit run once the length reaches ``total_length - exit_length``.
    """
    from edgefollow.envs import random_draw  # numba is imported with the first contour, not with edgefollow

    spec = spec or RandomContourSpec()
    return random_draw.draw_contour(rng, spec, _spec_values(spec))


@functools.lru_cache(maxsize=64)
def _spec_values(spec: RandomContourSpec) -> np.ndarray:
    """The compiled draw's array of ``spec`` (checked specs are immutable: kept by value)."""
    from edgefollow.envs import random_draw

    values = random_draw.spec_values(spec, _choice_cdf(spec.piece_probabilities))
    values.setflags(write=False)
    return values


def _leaves(points: np.ndarray, annulus: tuple[float, float, float, float] | None) -> bool:
    """Whether a polyline leaves the annulus (cx, cy, r_min, r_max) (m); never if there is none."""
    if annulus is None:
        return False
    cx, cy, r_min, r_max = annulus
    r = np.hypot(points[:, 0] - cx, points[:, 1] - cy)
    return bool(r.min() < r_min or r.max() > r_max)


def _choice_cdf(p: tuple[float, ...]) -> np.ndarray:
    """The cumulative weights ``Generator.choice(len(p), p=p)`` searches, with its arithmetic.

    ``choice`` with weights draws one ``random()`` and returns the first index whose normalized cumulative
    weight exceeds it: the same draw and index as ``cdf.searchsorted(rng.random(), side="right")``, without
    ``choice``'s argument checks, which cost more than the draw (the spec checked ``p``).
    """
    cdf = np.asarray(p, dtype=np.float64).cumsum()
    cdf /= cdf[-1]
    return cdf


def polyline_contour(points: Any, name: str = "custom") -> Contour:
    """A user contour: a polyline in metres (shape (M, 2)), travelled from the first point to the last.

    Raises:
        ValueError: fewer than two points, wrong shape, non-finite values, a zero-length segment or a
            self-intersection.
    """
    pts, seg, lengths = _polyline_points(points)
    if _polyline_self_intersects(pts):
        raise ValueError("contour: the polyline intersects itself; an edge must be a simple curve")
    pieces = [
        Line((float(p[0]), float(p[1])), (float(d[0] / n), float(d[1] / n)), float(n))
        for p, d, n in zip(pts[:-1], seg, lengths, strict=True)
    ]
    return Contour(pieces, name)


def _polyline_points(points: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The points (M, 2), segment vectors and lengths (m) of a polyline, after the checks that cost O(M)."""
    try:
        pts = np.asarray(points, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"contour: expected an (M, 2) array of points in metres, got {points!r}") from exc
    if pts.ndim != 2 or pts.shape[1] != 2:
        raise ValueError(f"contour: expected an array of shape (M, 2) (x, y in m), got shape {pts.shape}")
    if len(pts) < 2:
        raise ValueError(f"contour: expected at least two points, got {len(pts)}")
    if not np.all(np.isfinite(pts)):
        raise ValueError("contour: expected finite coordinates, found NaN or infinity")
    seg = np.diff(pts, axis=0)
    lengths = np.hypot(seg[:, 0], seg[:, 1])
    if np.any(lengths <= LENGTH_TOL_M):
        k = int(np.argmin(lengths))
        raise ValueError(f"contour: segment {k} (points {k} and {k + 1}) has zero length; remove duplicates")
    return pts, seg, lengths


def user_contour(contour: Any, tool_radius: float, travel: float = 0.0) -> Contour:
    """A user's ``contour`` argument (a :class:`Contour` or a polyline in metres), checked for the tool.

    The contact law and the closest-point search look two pieces either side of the piece found in the
    previous period, so every piece must be at least the tool radius long (the contact's reach) and half
    the tool's ``travel`` in one period (m; the fastest tangential speed times the period).

    The contour must also lie within the arm's reach (:data:`~edgefollow.envs.contours.MAX_CONTOUR_EXTENT_M`
    from its start: a polyline typed in millimetres does not) and have no pocket the tool cannot enter
    (:func:`~edgefollow.envs.contours.tool_pocket`: a hairpin or slot narrower than the tool, a concave corner
    sharper than 90°). A polyline's checks that cost O(M) (points, reach, segment lengths) run before the
    self-intersection search, which tests every pair of segments.

    Raises:
        ValueError: an invalid polyline (see :func:`polyline_contour`), a contour beyond reach, a piece
            shorter than that, or a pocket the tool cannot enter.
    """
    shortest = max(tool_radius, 0.5 * travel)
    if isinstance(contour, Contour):
        built, what = contour, "piece"
        check_extent(built, "contour")
        _check_lengths([piece.length for piece in built.pieces], what, shortest, tool_radius, travel)
    else:
        pts, _, lengths = _polyline_points(contour)
        reach = float(np.max(np.hypot(pts[:, 0] - pts[0, 0], pts[:, 1] - pts[0, 1])))  # a line's farthest: a vertex
        check_reach(reach, "contour")
        what = "segment"
        _check_lengths(lengths, what, shortest, tool_radius, travel)
        built = polyline_contour(pts)
    pocket = tool_pocket(built, tool_radius)
    if pocket is not None:
        at, piece, other, other_piece = pocket
        raise ValueError(
            f"contour: the {tool_radius * 1e3:.2f} mm tool touching {what} {piece} (at {at * 1e3:.1f} mm along the "
            f"contour) would press into {what} {other_piece} (at {other * 1e3:.1f} mm): a hairpin or slot narrower "
            f"than the tool's {2e3 * tool_radius:.2f} mm diameter, or a concave corner sharper than 90°, which the "
            "tool cannot enter; widen it, or use a smaller tool_radius"
        )
    return built


def _check_lengths(lengths: Any, what: str, shortest: float, tool_radius: float, travel: float) -> None:
    """Raise ``ValueError`` for the first piece (segment) shorter than ``shortest`` (m)."""
    short = np.flatnonzero(np.asarray(lengths) < shortest)
    if short.size:
        k = int(short[0])
        raise ValueError(
            f"contour: {what} {k} is {lengths[k] * 1e3:.2f} mm long, expected at least "
            f"{shortest * 1e3:.2f} mm (the tool radius, {tool_radius * 1e3:.2f} mm, and half the travel in one "
            f"period, {0.5 * travel * 1e3:.2f} mm); resample the polyline more coarsely, or build curves "
            "from arcs with edgefollow.envs.contours.ChainBuilder"
        )


def _polyline_self_intersects(pts: np.ndarray) -> bool:
    """True if two non-adjacent segments of the polyline cross or touch (:func:`_segments_intersect`).

    Every pair (i, j >= i + 2) of segments is tested, compiled (:func:`edgefollow.envs.kernels.self_intersects`,
    the same arithmetic as :func:`_segments_intersect`, which the tests hold it to); a closed polyline's first
    and last segments share the closing point and are not a crossing.
    """
    from edgefollow.envs import kernels  # numba is imported with the first contour check, not with edgefollow

    points = np.ascontiguousarray(pts, dtype=np.float64)
    closed = len(points) > 1 and _close(points[0], points[-1])
    return bool(kernels.self_intersects(points, closed))


def _close(a: np.ndarray, b: np.ndarray) -> bool:
    """``np.allclose(a, b)`` of two points (its default tolerances, the same arithmetic), without its ufunc setup."""
    return all(abs(float(u) - float(v)) <= 1e-8 + 1e-5 * abs(float(v)) for u, v in zip(a, b, strict=True))


#: Relative size of a cross product below which three points count as collinear (rounding of coordinates).
COLLINEAR_TOL = 1e-12
COLLINEAR_TOL_SQUARED = COLLINEAR_TOL**2


def _segments_intersect(p: np.ndarray, q: np.ndarray, r: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Whether segments pq and rs (arrays of points, last axis x, y) cross or touch.

    Orientations within rounding of zero count as collinear, so that a straight run sampled at many points
    is not taken for a crossing; segments on one line intersect where their projections overlap.
    """

    def orient(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
        ux, uy, vx, vy = b[..., 0] - a[..., 0], b[..., 1] - a[..., 1], c[..., 0] - a[..., 0], c[..., 1] - a[..., 1]
        cross = ux * vy - uy * vx
        flat = cross * cross <= COLLINEAR_TOL_SQUARED * (ux * ux + uy * uy) * (vx * vx + vy * vy)
        return np.where(flat, 0.0, np.sign(cross))

    o1, o2 = orient(p, q, r), orient(p, q, s)
    o3, o4 = orient(r, s, p), orient(r, s, q)
    d = q - p
    along_r, along_s = ((r - p) * d).sum(axis=-1), ((s - p) * d).sum(axis=-1)  # projections, times |pq|
    overlap = np.maximum(np.minimum(along_r, along_s), 0.0) <= np.minimum(np.maximum(along_r, along_s), (d * d).sum(-1))
    collinear = (o1 == 0) & (o2 == 0) & (o3 == 0) & (o4 == 0)
    return np.where(collinear, overlap, (o1 != o2) & (o3 != o4))


TASKS: dict[str, Callable[..., Contour]] = {
    "straight": straight_contour,
    "step": step_contour,
    "curved": curved_contour,
    TEST_TASK: split_contour,
}
#: The tasks the evaluation grid and the env's ``task`` argument take (the paper's three and Random).
TASK_NAMES = ("straight", "step", "curved", "random")
#: Every task with a contour, including the public test split (``"test"``, ``EdgeFollow/Test-v0``; envs/test_split.py).
ALL_TASK_NAMES = (*TASK_NAMES, TEST_TASK)


def make_contour(task: str, rng: np.random.Generator | None = None, options: dict[str, Any] | None = None) -> Contour:
    """Build the contour of ``task`` (one of :data:`ALL_TASK_NAMES`) with factory ``options``.

    The test split's (``"test"``) option is ``name`` (one of ``TEST_SPLIT_NAMES``; its first contour without one).

    Raises:
        TypeError: an option the task's factory does not take (with a "did you mean").
        ValueError: an unknown task, an invalid option value, or a contour beyond the arm's reach.
    """
    options = dict(options or {})
    if task not in ALL_TASK_NAMES:
        raise ValueError(f"task: expected one of {ALL_TASK_NAMES}, got {task!r}.{suggest(str(task), ALL_TASK_NAMES)}")
    names = contour_option_names(task)
    for key in options:
        if key not in names:
            raise TypeError(
                f"contour_options for task {task!r}: unknown option {key!r}.{suggest(str(key), names)}"
                f" Valid options: {', '.join(names)}"
            )
    if task == "random":
        contour = random_contour(rng if rng is not None else np.random.default_rng(0), _random_spec(options))
    else:
        try:
            contour = TASKS[task](**options)
        except TypeError as exc:  # an option of the wrong type
            raise TypeError(f"contour_options for task {task!r}: {exc}") from exc
    if options:  # the defaults are within reach (tested)
        check_extent(contour, "contour_options")
    return contour


#: Checked Random specs by their options (a batch draws a contour at every reset from the same options).
_SPECS: dict[tuple[tuple[str, Any], ...], RandomContourSpec] = {}


def _random_spec(options: dict[str, Any]) -> RandomContourSpec:
    """``RandomContourSpec(**options)``, checked once per distinct hashable (immutable) options."""
    key = tuple(sorted(options.items()))
    try:
        spec = _SPECS.get(key)
    except TypeError:  # a list or other mutable value: not kept
        return RandomContourSpec(**options)
    if spec is None:
        spec = RandomContourSpec(**options)
        if len(_SPECS) >= 64:
            _SPECS.clear()
        _SPECS[key] = spec
    return spec


def contour_option_names(task: str) -> list[str]:
    """The ``contour_options`` that ``task``'s contour factory takes."""
    if task == "random":
        return list(RandomContourSpec.__dataclass_fields__)
    return list(inspect.signature(TASKS[task]).parameters)
