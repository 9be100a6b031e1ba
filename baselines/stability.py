"""Linear stability bounds for Kazerooni's compliant-motion architecture.

Model (Kazerooni, "On the Robot Compliant Motion Control", §5, eqs. (10)-(12))::

    y = G e - S f          (10)  G: trajectory e [m] -> end-point y [m], dimensionless
    f = E (y - x0)         (11)  E: environment stiffness, x [m] -> f [N], in N/m
    e = r - H f            (12)  H: force compensator, f [N] -> e [m], in m/N

S is the robot sensitivity (compliance) in m/N and r the input command in m. Sign convention: f > 0
pushes into the environment, so the contact force enters the robot with a minus sign in (10) and the
compensator subtracts H f from the command in (12). With x0 = 0 the loop closes to (13),
f = E (I + S E + G H E)^{-1} G r, whose poles are the roots of det(I + S E + G H E) = 0.

Systems are python-control ``TransferFunction`` or ``StateSpace`` objects on one time base; n x n MIMO
sizes are singular values of the response at s = jω or z = exp(jωT), ω in rad/s. Constant H = h·I, h in m/N.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable
from typing import Literal, TypeAlias

import control as ct
import numpy as np
import scipy.optimize
from numpy.typing import ArrayLike, NDArray

System: TypeAlias = "ct.TransferFunction | ct.StateSpace"
Operator: TypeAlias = "float | ArrayLike | ct.TransferFunction | ct.StateSpace"

POINTS_PER_DECADE = 100  # default frequency-grid density
GRID_MARGIN_DECADES = 2.0  # default grid reaches this many decades beyond the outermost corner frequency
FALLBACK_BAND_RAD_S = (1.0e-2, 1.0e2)  # grid for systems without finite nonzero corner frequencies
GAIN_SCAN_DECADES = (-3.0, 9.0)  # root-locus scan of h, relative to 1 / peak σ̄(G E)
GAIN_SCAN_POINTS_PER_DECADE = 20
SINGULAR_TOL = 1.0e-12  # relative threshold below which a singular value counts as zero
MARGINAL_TOL = 1.0e-9  # a pole within this of the stability boundary counts as marginal (e.g. an integrator)
STIFFNESS_SCAN_FACTOR = 1.0e4  # stiffness_limit scans E from the stable point up to this factor above it
STIFFNESS_SCAN_POINTS_PER_DECADE = 50


def _timebase(**systems: object) -> float:
    """Return the common sampling time (0.0 = continuous) of the python-control systems given."""
    found = {k: v.dt for k, v in systems.items() if isinstance(v, ct.LTI) and v.dt is not None}
    discrete = {k: dt for k, dt in found.items() if dt is True or dt > 0}
    if discrete and len(discrete) < len(found):
        raise ValueError(
            f"mixed time bases: discrete {sorted(discrete)} but continuous "
            f"{sorted(set(found) - set(discrete))}; expected all continuous or all discrete with one dt"
        )
    periods = {k: float(dt) for k, dt in discrete.items() if dt is not True}
    if len(set(periods.values())) > 1:
        raise ValueError(f"mixed sampling times: expected one dt, found {periods}; resample to a common dt")
    if periods:
        return next(iter(periods.values()))
    return 1.0 if discrete else 0.0  # python-control evaluates dt=True systems with T = 1 s


def _check_proper(name: str, sys: System) -> None:
    if not isinstance(sys, ct.TransferFunction):
        return
    for i, j in itertools.product(range(sys.noutputs), range(sys.ninputs)):
        num, den = (np.trim_zeros(np.atleast_1d(p[i][j]), "f") for p in (sys.num, sys.den))
        if len(num) > len(den):
            raise ValueError(
                f"{name} is not proper: element ({i}, {j}) has numerator degree {len(num) - 1} > "
                f"denominator degree {len(den) - 1}; add high-frequency roll-off poles"
            )


def _tf_to_ss(sys: ct.TransferFunction) -> ct.StateSpace:
    """Realize a transfer-function matrix element by element (python-control needs slycot for MIMO)."""
    if sys.ninputs == sys.noutputs == 1:
        return ct.ss(sys)
    parts = [ct.ss(sys[i, j]) for i in range(sys.noutputs) for j in range(sys.ninputs)]
    blocks = ct.append(*parts)  # element (i, j) is block i * ninputs + j
    fan_out = np.kron(np.ones((sys.noutputs, 1)), np.eye(sys.ninputs))  # input j -> blocks (., j)
    add = np.kron(np.eye(sys.noutputs), np.ones((1, sys.ninputs)))  # output i = sum of blocks (i, .)
    return ct.ss(blocks.A, blocks.B @ fan_out, add @ blocks.C, add @ blocks.D @ fan_out, sys.dt)


def _as_system(name: str, value: Operator, n: int | None, dt: float, *, static_ok: bool) -> ct.StateSpace:
    """Convert a system, scalar (times I_n) or n x n matrix to a square StateSpace with time base dt."""
    if isinstance(value, ct.TransferFunction | ct.StateSpace):
        _check_proper(name, value)
        sys = _tf_to_ss(value) if isinstance(value, ct.TransferFunction) else value
    elif isinstance(value, ct.LTI) or not static_ok:
        raise TypeError(
            f"{name}: expected control.TransferFunction or control.StateSpace"
            f"{', a scalar or a matrix' if static_ok else ''}, got {type(value).__name__}"
        )
    else:
        gain = np.asarray(value, dtype=float)
        if gain.ndim not in (0, 2):
            raise ValueError(f"{name}: expected a scalar or an n x n matrix, got an array of shape {gain.shape}")
        if gain.ndim == 0:
            gain = gain * np.eye(n or 1)
        sys = ct.ss(np.zeros((0, 0)), np.zeros((0, gain.shape[-1])), np.zeros((gain.shape[0], 0)), gain, dt)
    if sys.ninputs != sys.noutputs or (n is not None and sys.ninputs != n):
        raise ValueError(
            f"{name}: expected a square {n or 'n'} x {n or 'n'} operator, found {sys.noutputs} x {sys.ninputs}"
        )
    return ct.ss(sys.A, sys.B, sys.C, sys.D, dt)


def _check_stiffness(name: str, value: Operator) -> None:
    """Reject non-positive constant stiffness; E need only be positive semidefinite (Kazerooni §3)."""
    if isinstance(value, ct.LTI):
        return
    k = np.asarray(value, dtype=float)
    if k.ndim == 0 and not k > 0:
        raise ValueError(f"{name}: expected a positive stiffness in N/m, got {float(k)}")
    square = k.ndim == 2 and k.shape[0] == k.shape[1]
    if square and (not np.allclose(k, k.T) or np.min(np.linalg.eigvalsh(k + k.T)) < 0 or not np.any(k)):
        raise ValueError(
            f"{name}: expected a nonzero symmetric positive semidefinite stiffness matrix in N/m, got {k.tolist()}"
        )


def _prepare(
    G: System, S: System, **others: Operator
) -> tuple[float, ct.StateSpace, ct.StateSpace, dict[str, ct.StateSpace]]:
    """Validate G, S and the other operators; return dt, G, S and the others as StateSpace."""
    dt = _timebase(G=G, S=S, **others)
    g = _as_system("G", G, None, dt, static_ok=False)
    s = _as_system("S", S, g.ninputs, dt, static_ok=False)
    if "E" in others:
        _check_stiffness("E", others["E"])
    return dt, g, s, {k: _as_system(k, v, g.ninputs, dt, static_ok=True) for k, v in others.items()}


def _margin(poles: NDArray[np.complex128], dt: float) -> float:
    """Stability margin of a pole set: max Re p (continuous) or max |p| - 1 (discrete); < 0 is stable."""
    if poles.size == 0:
        return -math.inf
    return float(np.max(np.abs(poles)) - 1.0) if dt > 0 else float(np.max(poles.real))


def _require_stable(name: str, sys: ct.StateSpace, dt: float, why: str) -> None:
    poles = np.linalg.eigvals(sys.A) if sys.nstates else np.zeros(0, complex)
    if _margin(poles, dt) >= 0:
        region = "inside the unit circle" if dt > 0 else "in the open left half-plane"
        raise ValueError(
            f"{name} must be stable ({why}): expected all poles {region}, found {np.round(poles, 6).tolist()}"
        )


def frequency_grid(*systems: System, dt: float | None = None) -> NDArray[np.float64]:
    """Default frequency grid in rad/s for the bounds.

    Continuous time: ω = 0 (the DC limit of the open interval (0, ∞) in (25)-(33)) followed by
    ``POINTS_PER_DECADE`` log-spaced points per decade from ``GRID_MARGIN_DECADES`` decades below the
    smallest to as many decades above the largest nonzero pole or (SISO) zero magnitude |p|.
    Discrete time: poles and zeros mapped to |ln z| / T, and the grid is capped at Nyquist π / T.
    Systems without such corners use ``FALLBACK_BAND_RAD_S`` (continuous) or 1e-3 π/T to π/T.

    Args:
        *systems: python-control systems sharing one time base.
        dt: sampling time in s (0 for continuous); taken from the systems when None.

    Returns:
        Increasing array of frequencies ω in rad/s, starting at 0.
    """
    dt = _timebase(**{f"systems[{i}]": s for i, s in enumerate(systems)}) if dt is None else dt
    roots = [np.linalg.eigvals(_tf_to_ss(s).A if isinstance(s, ct.TransferFunction) else s.A) for s in systems]
    roots += [s.zeros() for s in systems if s.ninputs == s.noutputs == 1]
    z = np.concatenate([np.zeros(0, complex), *roots])
    corners = np.abs(np.log(z[np.abs(z) > 0]) / dt) if dt > 0 else np.abs(z)
    # Integrators (poles at z = 1 or s = 0, up to round-off) have no corner frequency.
    corners = corners[np.isfinite(corners) & (corners > MARGINAL_TOL / (dt if dt > 0 else 1.0))]
    nyquist = math.pi / dt if dt > 0 else math.inf
    lo, hi = FALLBACK_BAND_RAD_S if dt == 0 else (1.0e-3 * nyquist, nyquist)
    if corners.size:
        widen = 10**GRID_MARGIN_DECADES
        lo, hi = corners.min() / widen, min(corners.max() * widen, nyquist)
    lo = min(lo, hi / 10)
    count = max(int(POINTS_PER_DECADE * math.log10(hi / lo)) + 1, 2)
    return np.concatenate([[0.0], np.logspace(math.log10(lo), math.log10(hi), count)])


def _safe_ratio(num: NDArray[np.float64], den: NDArray[np.float64]) -> NDArray[np.float64]:
    """Num / den, with +inf where den vanishes."""
    return np.divide(num, den, out=np.full(np.shape(num), np.inf), where=den > 0)


def _response(sys: ct.StateSpace, omega: NDArray[np.float64], dt: float) -> NDArray[np.complex128]:
    """Frequency response stacked as (len(omega), n, n)."""
    x = np.exp(1j * omega * dt) if dt > 0 else 1j * omega
    return np.moveaxis(np.asarray(sys(x, squeeze=False), dtype=complex), -1, 0)


def _sigma(m: ArrayLike, which: Literal["max", "min"]) -> NDArray[np.float64]:
    """Largest or smallest singular value of each matrix in a (..., n, n) stack."""
    sv = np.asarray(np.linalg.svd(np.asarray(m), compute_uv=False), dtype=float)
    return sv[..., 0] if which == "max" else sv[..., -1]


def _is_singular(m: ArrayLike) -> NDArray[np.bool_]:
    """Whether each matrix in a stack is singular (σ_ <= SINGULAR_TOL σ̄) or not finite."""
    m = np.asarray(m)
    finite = np.all(np.isfinite(m), axis=(-2, -1))
    sv = np.linalg.svd(np.where(finite[..., None, None], m, 0.0), compute_uv=False)
    return ~finite | (sv[..., -1] <= SINGULAR_TOL * sv[..., 0])


def _grid_min(ratio: Callable[[NDArray[np.float64]], NDArray[np.float64]], omega: ArrayLike) -> float:
    """Minimum of ratio(ω) over the grid, refined between the neighbours of the grid minimiser."""
    w = np.asarray(omega, dtype=float).ravel()
    if w.size == 0 or np.any(w < 0) or not np.all(np.isfinite(w)):
        raise ValueError(f"omega: expected a non-empty array of finite frequencies >= 0 rad/s, got {w}")
    w = np.unique(w)
    values = ratio(w)
    k = int(np.argmin(values))
    lo, hi = w[max(k - 1, 0)], w[min(k + 1, w.size - 1)]
    if hi > lo:
        res = scipy.optimize.minimize_scalar(
            lambda v: float(ratio(np.array([v]))[0]), bounds=(lo, hi), method="bounded"
        )
        return float(min(values[k], res.fun))
    return float(values[k])


def small_gain_bound(
    G: System, S: System, E: Operator, omega: ArrayLike | None = None, *, inequality: Literal[25, 26] = 25
) -> float:
    """Largest constant compensator h (H = h·I, in m/N) that satisfies Kazerooni's small-gain bound.

    Inequality (25): σ̄(G H E) < σ_(S E + I) for all ω, so h* = min_ω σ_(S E + I) / σ̄(G E).
    Inequality (26): h* = min_ω 1 / σ̄(E (I + S E)^{-1} G). For n = 1 both reduce to (27),
    |H G| < |S + 1/E|, i.e. h* = min_ω |S + 1/E| / |G|. For n > 1 both are sufficient and neither
    dominates; for diagonal G, S, E, (26) is the per-channel minimum of (27) and (25) can be smaller.
    Both are sufficient, not necessary (see :func:`max_stable_gain`): every 0 <= h < h* is stable.

    Args:
        G: closed-loop positioning system, e -> y (m/m); must be stable.
        S: sensitivity, f -> y in m/N; must be stable.
        E: environment stiffness in N/m: positive scalar, n x n matrix or stable system.
        omega: frequencies in rad/s; defaults to :func:`frequency_grid` of G, S (and E).
        inequality: 25 (default, σ̄(G H E) < σ_(S E + I)) or 26.

    Returns:
        h* in m/N (``inf`` if G E vanishes on the grid).

    Raises:
        ValueError: also if the H = 0 contact loop is unstable (Appendix C, condition 1).
    """
    if inequality not in (25, 26):
        raise ValueError(f"inequality: expected 25 or 26, got {inequality!r}")
    dt, g, s, ops = _prepare(G, S, E=E)
    for name, sys in (("G", g), ("S", s), ("E", ops["E"]), ("S and E with H = 0", ct.feedback(ops["E"], s))):
        _require_stable(name, sys, dt, "Kazerooni (25)-(27) and App. C condition 1")

    def ratio(w: NDArray[np.float64]) -> NDArray[np.float64]:
        ident = np.eye(g.ninputs)
        gw, sw, ew = (_response(x, w, dt) for x in (g, s, ops["E"]))
        if inequality == 26:
            forward = ew @ np.linalg.solve(ident + sw @ ew, gw)  # V of eq. (9)
            return _safe_ratio(np.ones(w.shape), _sigma(forward, "max"))
        return _safe_ratio(_sigma(ident + sw @ ew, "min"), _sigma(gw @ ew, "max"))

    systems = [G, S] + ([E] if isinstance(E, ct.LTI) else [])
    return _grid_min(ratio, frequency_grid(*systems, dt=dt) if omega is None else omega)


def rigid_bound(G: System, S: System, omega: ArrayLike | None = None) -> float:
    """Largest constant h (H = h·I, m/N) that keeps a very rigid environment (E -> ∞) stable.

    Inequality (32): σ̄(H) < 1 / σ̄(S^{-1} G) for all ω, so h* = min_ω 1 / σ̄(S^{-1} G); for n = 1 this is
    min_ω |S| / |G|. With G ≈ I inside the bandwidth it becomes (33), σ̄(H) < σ_(S). A sensitivity that
    is singular at some frequency (e.g. S = 0, a perfect positioner) gives h* = 0.

    Args:
        G: closed-loop positioning system, e -> y (m/m); must be stable.
        S: sensitivity, f -> y in m/N; must be stable.
        omega: frequencies in rad/s; defaults to :func:`frequency_grid` of G and S.

    Returns:
        h* in m/N.
    """
    dt, g, s, _ = _prepare(G, S)
    for name, sys in (("G", g), ("S", s)):
        _require_stable(name, sys, dt, "Kazerooni (32) assumes stable G and S")

    def ratio(w: NDArray[np.float64]) -> NDArray[np.float64]:
        gw, sw = _response(g, w, dt), _response(s, w, dt)
        singular = _is_singular(sw)
        sw = np.where(singular[:, None, None], np.eye(g.ninputs), sw)
        return np.where(singular, 0.0, _safe_ratio(np.ones(w.shape), _sigma(np.linalg.solve(sw, gw), "max")))

    return _grid_min(ratio, frequency_grid(G, S, dt=dt) if omega is None else omega)


def closed_loop_poles(G: System, S: System, E: Operator, H: Operator) -> NDArray[np.complex128]:
    """Poles of the contact loop, the roots of det(I + S E + G H E) = 0 (Kazerooni eq. (13)).

    The loop is realized as E in feedback with S + G H, so every state of G, S, E and H appears once;
    MIMO transfer functions are realized element by element (hidden modes then show up as poles).

    Args:
        G: positioning system, e -> y (m/m).
        S: sensitivity, f -> y in m/N.
        E: environment stiffness in N/m: positive scalar, n x n matrix or system.
        H: compensator in m/N: scalar (times I), n x n matrix or system.

    Returns:
        Closed-loop poles (rad/s in continuous time, z-plane in discrete time), sorted by real part.
    """
    _, g, s, ops = _prepare(G, S, E=E, H=H)
    try:
        loop = ct.feedback(ops["E"], s + g * ops["H"], sign=-1)
    except (ValueError, np.linalg.LinAlgError) as err:
        raise ValueError(
            f"G, S, E, H: the loop is algebraically ill-posed (I + D_E (D_S + D_G D_H) singular): {err}"
        ) from err
    poles = np.linalg.eigvals(loop.A) if loop.nstates else np.zeros(0, complex)
    return np.sort_complex(poles)


def max_stable_gain(G: System, S: System, E: Operator) -> float:
    """Largest constant h (H = h·I, m/N) up to which all closed-loop poles stay stable (root locus).

    h is scanned on a log grid (``GAIN_SCAN_DECADES`` around 1 / peak σ̄(G E)) until the first unstable
    gain, then the crossing of the margin (max Re p in continuous time, max |p| - 1 in discrete time)
    through zero is located with Brent's method. Unlike (27) this is necessary and sufficient for
    constant H, but a stable window narrower than the scan step may be missed.

    Args:
        G: positioning system, e -> y (m/m).
        S: sensitivity, f -> y in m/N.
        E: environment stiffness in N/m: positive scalar, n x n matrix or system.

    Returns:
        The critical h in m/N, or ``inf`` if no gain in the scan destabilizes the loop.

    Raises:
        ValueError: the loop is already unstable at H = 0.
    """
    dt, g, _, ops = _prepare(G, S, E=E)

    def margin(h: float) -> float:
        return _margin(closed_loop_poles(G, S, E, h), dt)

    if margin(0.0) > MARGINAL_TOL:  # marginal (an integrator in G) is allowed: small h may stabilize it
        raise ValueError("G, S, E: the contact loop is unstable at H = 0; no stabilizing constant H >= 0")
    omega = frequency_grid(*[x for x in (G, S, E) if isinstance(x, ct.LTI)], dt=dt)
    omega = omega[omega > 0]  # an integrator's infinite DC gain would set the scale of the scan
    gains = _sigma(_response(g * ops["E"], omega, dt), "max")
    peak = float(np.max(gains[np.isfinite(gains)], initial=0.0))
    if peak == 0:
        return math.inf
    lo_dec, hi_dec = GAIN_SCAN_DECADES
    count = int((hi_dec - lo_dec) * GAIN_SCAN_POINTS_PER_DECADE) + 1
    previous, stable_seen = 0.0, margin(0.0) < -MARGINAL_TOL
    for h in np.logspace(lo_dec, hi_dec, count) / peak:
        if margin(h) >= 0 and stable_seen:
            return float(scipy.optimize.brentq(margin, previous, h, xtol=1e-14 * h, rtol=1e-14))
        stable_seen = stable_seen or margin(h) < 0
        previous = float(h)
    return math.inf


def stiffness_limit(radius: Callable[[float], float], stable_stiffness: float) -> float:
    """The lowest stiffness E >= ``stable_stiffness`` (N/m) at which a discrete loop becomes unstable.

    Unlike a gain margin read off the frequency response (which, for a loop that is already unstable,
    may report another crossover), this follows the closed-loop poles themselves: E is scanned upward on
    a log grid (``STIFFNESS_SCAN_POINTS_PER_DECADE``, up to ``STIFFNESS_SCAN_FACTOR`` times the start)
    to the first grid point with a pole on or outside the unit circle, and Brent's method then locates
    the crossing max |p| = 1. For a loop gain proportional to E, limit / E is the gain margin at E.

    Args:
        radius: E (N/m) -> largest closed-loop pole magnitude max |p| of the loop at stiffness E.
        stable_stiffness: A stiffness (N/m) at which the loop is stable (the design stiffness).

    Returns:
        The limit in N/m, or ``inf`` if the scan finds no unstable stiffness.

    Raises:
        ValueError: the loop is not stable at ``stable_stiffness``.
    """
    if not radius(stable_stiffness) < 1.0:
        raise ValueError(
            f"stable_stiffness: expected a stiffness at which the loop is stable, got {stable_stiffness} N/m "
            f"(max |p| = {radius(stable_stiffness):.4f})"
        )
    count = int(math.log10(STIFFNESS_SCAN_FACTOR) * STIFFNESS_SCAN_POINTS_PER_DECADE) + 1
    grid = stable_stiffness * np.geomspace(1.0, STIFFNESS_SCAN_FACTOR, count)
    for lo, hi in itertools.pairwise(grid):
        if radius(float(hi)) >= 1.0:
            crossing = scipy.optimize.brentq(lambda e: radius(e) - 1.0, float(lo), float(hi), rtol=1e-12)
            return float(crossing)
    return math.inf


def limiting_force(
    G: System, S: System, H: Operator, r: ArrayLike, *, omega: float = 0.0, approximate: bool = False
) -> NDArray[np.float64] | NDArray[np.complex128]:
    """Contact force for a very rigid environment (σ_(E) -> ∞), Kazerooni eq. (29) / (B1).

    Exact limit (29): f_∞ = (S + G H)^{-1} G r. With ``approximate=True`` the in-bandwidth
    approximation (31), f_∞ ≈ (S + H)^{-1} r, that assumes G ≈ I. The end point then stays put, (30).

    Args:
        G: positioning system, e -> y (m/m).
        S: sensitivity, f -> y in m/N.
        H: compensator in m/N: scalar (times I), n x n matrix or system.
        r: command amplitude in m, shape (n,) (a scalar for n = 1).
        omega: frequency of the command in rad/s; 0 gives the steady-state force for a step r.
        approximate: use (31) instead of (29).

    Returns:
        Force in N, shape (n,): real at omega = 0, else the complex phasor.
    """
    dt, g, s, ops = _prepare(G, S, H=H)
    n = g.ninputs
    command = np.atleast_1d(np.asarray(r, dtype=float))
    if command.shape != (n,):
        raise ValueError(f"r: expected shape ({n},) command in m, got {command.shape}")
    w = np.array([float(omega)])
    gw, sw, hw = (_response(x, w, dt)[0] for x in (g, s, ops["H"]))
    compliance, drive = (sw + hw, np.eye(n)) if approximate else (sw + gw @ hw, gw)
    if _is_singular(compliance):
        total = "S + H" if approximate else "S + G H"
        raise ValueError(f"S, H: total compliance {total} is singular at {omega} rad/s; expected invertible")
    force = np.linalg.solve(compliance, drive @ command)
    return force.real if omega == 0 else force
