"""Tests for edgefollow.baselines.stability: Kazerooni §8 and closed-form oracles."""

from __future__ import annotations

import math

import control as ct
import numpy as np
import pytest
from edgefollow.baselines import stability as st

s = ct.tf("s")

# Kazerooni §8. The OCR prints "G(S)"; it is G(s). E = 10 is "constant for all frequencies" (N/m here).
G_PAPER = 1 / ((s / 6 + 1) * (s / 10 + 1) * (s / 200 + 1) * (s / 250 + 1) * (s / 300 + 1))
S_PAPER = 0.05 / ((s / 5 + 1) * (s / 9 + 1))
E_PAPER = 10.0

# Closed-loop poles printed in §8, as (value, with_conjugate).
PAPER_POLES = {
    0.08: [(-301.59, False), (-244.81, False), (-204.27, False), (-9.25, False), (-5.35, False)]
    + [(-7.37 + 8.4j, True)],
    1.5: [(-317.67, False), (-221.66 + 49.06j, True), (-2.48 + 29.9j, True), (-9.02, False), (-5.03, False)],
    2.6: [(-324.9, False), (-221.31 + 63.52j, True), (0.78 + 37.82j, True), (-9.01, False), (-5.02, False)],
}
POLE_TOL = 0.01  # the paper prints two decimals


def _expand(printed: list[tuple[complex, bool]]) -> np.ndarray:
    poles = [p for p, conj in printed for p in ((p, np.conj(p)) if conj else (p,))]
    return np.sort_complex(np.asarray(poles, dtype=complex))


def _static(gain: float, dt: float = 0) -> ct.TransferFunction:
    return ct.tf(gain, 1, dt)


# --- Kazerooni §8 ---------------------------------------------------------------------------------


def test_paper_small_gain_bound_027():
    h = st.small_gain_bound(G_PAPER, S_PAPER, E_PAPER)
    # Independent oracle: (27) on a dense grid with the factored magnitudes.
    w = np.logspace(-3, 4, 200_001)
    oracle = np.min(np.abs(S_PAPER(1j * w) + 1 / E_PAPER) / np.abs(G_PAPER(1j * w)))
    assert h == pytest.approx(oracle, rel=1e-7)
    # The minimum is 0.14996 (near ω = 1 rad/s, just below the DC value 0.15); the paper prints
    # "H <= 0.14", i.e. it truncates rather than rounds. Not an OCR error: 0.14 satisfies (27), 0.15 not.
    assert h == pytest.approx(0.149957, abs=1e-6)
    assert math.floor(100 * h) / 100 == 0.14
    assert np.all(0.14 * np.abs(G_PAPER(1j * w)) < np.abs(S_PAPER(1j * w) + 1 / E_PAPER))
    assert np.any(0.15 * np.abs(G_PAPER(1j * w)) > np.abs(S_PAPER(1j * w) + 1 / E_PAPER))


def test_paper_siso_inequalities_25_and_26_agree():
    h25 = st.small_gain_bound(G_PAPER, S_PAPER, E_PAPER, inequality=25)
    h26 = st.small_gain_bound(G_PAPER, S_PAPER, E_PAPER, inequality=26)
    assert h25 == pytest.approx(h26, rel=1e-12)


def test_paper_root_locus_bound():
    h = st.max_stable_gain(G_PAPER, S_PAPER, E_PAPER)
    assert round(h, 2) == 2.32  # paper: "for H <= 2.32 all the closed loop poles will be in the LHP"
    assert h == pytest.approx(2.3235, abs=1e-4)
    crossing = st.closed_loop_poles(G_PAPER, S_PAPER, E_PAPER, h)
    assert np.max(crossing.real) == pytest.approx(0.0, abs=1e-8)
    assert np.all(st.closed_loop_poles(G_PAPER, S_PAPER, E_PAPER, 0.999 * h).real < 0)
    assert np.any(st.closed_loop_poles(G_PAPER, S_PAPER, E_PAPER, 1.001 * h).real > 0)


def test_paper_small_gain_is_conservative():
    assert st.small_gain_bound(G_PAPER, S_PAPER, E_PAPER) < st.max_stable_gain(G_PAPER, S_PAPER, E_PAPER)


@pytest.mark.parametrize("h", sorted(PAPER_POLES))
def test_paper_closed_loop_poles(h):
    poles = st.closed_loop_poles(G_PAPER, S_PAPER, E_PAPER, h)
    np.testing.assert_allclose(poles, _expand(PAPER_POLES[h]), atol=POLE_TOL)


@pytest.mark.parametrize(("h", "stable"), [(0.08, True), (1.5, True), (2.6, False)])
def test_paper_stability_verdicts(h, stable):
    assert bool(np.all(st.closed_loop_poles(G_PAPER, S_PAPER, E_PAPER, h).real < 0)) is stable


def test_paper_dynamic_compensator_is_stable():
    # The OCR prints "H = 0.08/|s + 1|"; the filter meant is 0.08/(s + 1) (a transfer function).
    poles = st.closed_loop_poles(G_PAPER, S_PAPER, E_PAPER, 0.08 / (s + 1))
    assert poles.size == 8 and np.all(poles.real < 0)


def test_paper_constant_E_forms_agree():
    args = (G_PAPER, S_PAPER)
    scalar = st.small_gain_bound(*args, E_PAPER)
    assert st.small_gain_bound(*args, [[E_PAPER]]) == pytest.approx(scalar, rel=1e-12)
    assert st.small_gain_bound(*args, _static(E_PAPER)) == pytest.approx(scalar, rel=1e-12)
    assert st.small_gain_bound(ct.ss(G_PAPER), ct.ss(S_PAPER), E_PAPER) == pytest.approx(scalar, rel=1e-9)


# --- closed forms ---------------------------------------------------------------------------------

TAU_S = 0.5  # first-order time constant, s
COMPLIANCE_M_N = 0.02  # constant robot sensitivity c, m/N
TOTAL_STIFFNESS_N_PER_M = 40.0  # environment stiffness k, N/m


def test_first_order_small_gain_bound_by_hand():
    # |S + 1/E| / |G| = (c + 1/k) sqrt(1 + (ωτ)^2): minimum c + 1/k at ω = 0.
    g, c, k = 1 / (TAU_S * s + 1), COMPLIANCE_M_N, TOTAL_STIFFNESS_N_PER_M
    assert st.small_gain_bound(g, _static(c), k) == pytest.approx(c + 1 / k, rel=1e-12)
    assert st.rigid_bound(g, _static(c)) == pytest.approx(c, rel=1e-12)  # (32): min |S| / |G|


@pytest.mark.parametrize("h", [0.0, 0.1, 3.0])
def test_first_order_closed_loop_pole_by_hand(h):
    # (1 + c k)(τ s + 1) + h k = 0.
    g, c, k = 1 / (TAU_S * s + 1), COMPLIANCE_M_N, TOTAL_STIFFNESS_N_PER_M
    expected = -(1 + c * k + h * k) / (TAU_S * (1 + c * k))
    np.testing.assert_allclose(st.closed_loop_poles(g, _static(c), k, h), [expected], rtol=1e-10)


def test_first_order_never_destabilizes():
    assert st.max_stable_gain(1 / (TAU_S * s + 1), _static(COMPLIANCE_M_N), TOTAL_STIFFNESS_N_PER_M) == math.inf


def test_third_order_root_locus_by_hand():
    # (τ s + 1)^3 + h k = 0 reaches the imaginary axis at h k = 8; (27) gives 1/k; S = 0 gives (32) = 0.
    g, k = 1 / (TAU_S * s + 1) ** 3, TOTAL_STIFFNESS_N_PER_M
    assert st.max_stable_gain(g, _static(0.0), k) == pytest.approx(8 / k, rel=1e-9)
    assert st.small_gain_bound(g, _static(0.0), k) == pytest.approx(1 / k, rel=1e-12)
    assert st.rigid_bound(g, _static(0.0)) == 0.0  # Kazerooni: "If S is zero, then no H can be obtained"


def test_resonant_small_gain_bound_interior_minimum():
    # S = 0: h* = 1 / (k max|G|) = 2 ζ sqrt(1 - ζ^2) / k at the resonance peak.
    zeta, wn = 0.2, 3.0
    g = wn**2 / (s**2 + 2 * zeta * wn * s + wn**2)
    expected = 2 * zeta * math.sqrt(1 - zeta**2) / TOTAL_STIFFNESS_N_PER_M
    assert st.small_gain_bound(g, _static(0.0), TOTAL_STIFFNESS_N_PER_M) == pytest.approx(expected, rel=1e-9)


@pytest.mark.parametrize("g0", [1.0, 0.8])
def test_limiting_force_rigid_environment(g0):
    # (29): f = G r / (S + G H); (31) drops G. Check against (13) with a huge stiffness.
    g, c, h, r = g0 / (TAU_S * s + 1), COMPLIANCE_M_N, 0.05, 0.003
    exact = st.limiting_force(g, _static(c), h, r)
    assert exact == pytest.approx([g0 * r / (c + g0 * h)], rel=1e-12)
    assert st.limiting_force(g, _static(c), h, r, approximate=True) == pytest.approx([r / (c + h)], rel=1e-12)
    k = 1.0e9
    force_13 = k * g0 * r / (1 + c * k + g0 * h * k)
    assert exact[0] == pytest.approx(force_13, rel=1e-6)


def test_limiting_force_phasor():
    g, c, h, w = 1 / (TAU_S * s + 1), COMPLIANCE_M_N, 0.05, 2.0
    gj = 1 / (TAU_S * 1j * w + 1)
    expected = gj * 0.01 / (c + gj * h)
    assert st.limiting_force(g, _static(c), h, 0.01, omega=w) == pytest.approx([expected], rel=1e-12)


# --- MIMO -----------------------------------------------------------------------------------------


def _diag(a: ct.TransferFunction, b: ct.TransferFunction) -> ct.TransferFunction:
    zero = [0.0]
    return ct.tf([[a.num[0][0], zero], [zero, b.num[0][0]]], [[a.den[0][0], [1.0]], [[1.0], b.den[0][0]]])


CH2 = (1 / (TAU_S * s + 1) ** 3, 0.01 / (s + 2), TOTAL_STIFFNESS_N_PER_M)  # second channel: G, S, k


def test_mimo_diagonal_inequality_26_is_per_channel_minimum():
    g, s_, e = _diag(G_PAPER, CH2[0]), _diag(S_PAPER, CH2[1]), np.diag([E_PAPER, CH2[2]])
    channels = [st.small_gain_bound(G_PAPER, S_PAPER, E_PAPER), st.small_gain_bound(*CH2)]
    assert st.small_gain_bound(g, s_, e, inequality=26) == pytest.approx(min(channels), rel=1e-9)
    # (25) mixes channels (σ_ of one over σ̄ of another), so it can only be more conservative here.
    assert st.small_gain_bound(g, s_, e, inequality=25) <= min(channels) * (1 + 1e-12)


@pytest.mark.parametrize("inequality", [25, 26])
def test_mimo_identical_channels_equal_siso(inequality):
    g, s_ = ct.append(ct.ss(G_PAPER), ct.ss(G_PAPER)), _diag(S_PAPER, S_PAPER)  # StateSpace and TF
    siso = st.small_gain_bound(G_PAPER, S_PAPER, E_PAPER)
    assert st.small_gain_bound(g, s_, E_PAPER, inequality=inequality) == pytest.approx(siso, rel=1e-9)


def test_mimo_diagonal_root_locus_poles_and_rigid_bound():
    g, s_, e = _diag(G_PAPER, CH2[0]), _diag(S_PAPER, CH2[1]), np.diag([E_PAPER, CH2[2]])
    both = np.concatenate([st.closed_loop_poles(G_PAPER, S_PAPER, E_PAPER, 0.5), st.closed_loop_poles(*CH2, 0.5)])
    np.testing.assert_allclose(st.closed_loop_poles(g, s_, e, 0.5), np.sort_complex(both), atol=1e-8)
    per_channel = min(st.max_stable_gain(G_PAPER, S_PAPER, E_PAPER), st.max_stable_gain(*CH2))
    assert st.max_stable_gain(g, s_, e) == pytest.approx(per_channel, rel=1e-9)
    rigid = min(st.rigid_bound(G_PAPER, S_PAPER), st.rigid_bound(*CH2[:2]))
    assert st.rigid_bound(g, s_) == pytest.approx(rigid, rel=1e-9)


# --- discrete time --------------------------------------------------------------------------------

DT_S = 0.01  # sampling time, s
POLE_A = 0.6  # discrete pole of G(z) = (1 - a) / (z - a), unit DC gain


def test_discrete_first_order_closed_forms():
    g, c, k = ct.tf(1 - POLE_A, [1, -POLE_A], DT_S), COMPLIANCE_M_N, TOTAL_STIFFNESS_N_PER_M
    sd = _static(c, DT_S)
    assert st.small_gain_bound(g, sd, k) == pytest.approx(c + 1 / k, rel=1e-12)  # |G| peaks at z = 1
    # (1 + c k)(z - a) + h k (1 - a) = 0; the pole leaves the unit circle at z = -1.
    h_crit = (1 + POLE_A) * (1 + c * k) / (k * (1 - POLE_A))
    assert st.max_stable_gain(g, sd, k) == pytest.approx(h_crit, rel=1e-9)
    expected = POLE_A - 0.3 * k * (1 - POLE_A) / (1 + c * k)
    np.testing.assert_allclose(st.closed_loop_poles(g, sd, k, 0.3), [expected], rtol=1e-10)


def test_discrete_grid_ends_at_nyquist():
    w = st.frequency_grid(ct.tf(1 - POLE_A, [1, -POLE_A], DT_S))
    assert w[0] == 0.0 and w[-1] == pytest.approx(math.pi / DT_S)


@pytest.mark.parametrize("dt", [1.0e-3, 1.0e-4])
def test_discretized_paper_example_converges(dt):
    gd, sd = ct.c2d(ct.ss(G_PAPER), dt), ct.c2d(ct.ss(S_PAPER), dt)
    continuous = st.max_stable_gain(G_PAPER, S_PAPER, E_PAPER)
    assert st.small_gain_bound(gd, sd, E_PAPER) == pytest.approx(0.149957, rel=1e-3)
    # The zero-order hold adds phase lag ω T / 2, so the discrete root-locus bound is a bit lower.
    assert continuous * (1 - 50 * dt) < st.max_stable_gain(gd, sd, E_PAPER) < continuous


# --- errors ---------------------------------------------------------------------------------------

G1, S1 = 1 / (s + 1), 0.01 / (s + 1)
S_DESTAB = -0.2 / (s + 1)  # stable, but 1 + S E has a right-half-plane zero for E = 10
ERROR_CASES = [
    (st.small_gain_bound, (1.0, S1, 10.0), TypeError, "G: expected control.TransferFunction"),
    (st.small_gain_bound, (G1, ct.frd([1, 1], [1, 2]), 10.0), TypeError, "S: expected control"),
    (st.small_gain_bound, (G1, _diag(S1, S1), 10.0), ValueError, "S: expected a square 1 x 1"),
    (st.small_gain_bound, (G1, S1, np.eye(2)), ValueError, "E: expected a square 1 x 1"),
    (st.small_gain_bound, (G1, S1, [1.0, 2.0]), ValueError, "E: expected a scalar or an n x n"),
    (
        st.small_gain_bound,
        (ct.tf([[[1]], [[1]]], [[[1, 1]], [[1, 2]]]), S1, 1.0),
        ValueError,
        "G: expected a square",
    ),
    (st.small_gain_bound, (G1, ct.tf(1, [1, 0.5], 0.1), 10.0), ValueError, "mixed time bases"),
    (
        st.small_gain_bound,
        (ct.tf(1, [1, 0.5], 0.1), ct.tf(1, [1, 0.5], 0.2), 10.0),
        ValueError,
        "mixed sampling",
    ),
    (st.small_gain_bound, (s + 1, S1, 10.0), ValueError, "G is not proper"),
    (st.closed_loop_poles, (G1, S1, 10 * s + 10, 0.1), ValueError, "E is not proper"),
    (st.small_gain_bound, (1 / (s - 1), S1, 10.0), ValueError, "G must be stable"),
    (st.small_gain_bound, (1 / s, S1, 10.0), ValueError, "G must be stable"),
    (st.rigid_bound, (G1, 1 / (s - 2)), ValueError, "S must be stable"),
    (st.small_gain_bound, (G1, S1, 1 / (s - 1)), ValueError, "E must be stable"),
    (st.small_gain_bound, (G1, S_DESTAB, 10.0), ValueError, "S and E with H = 0 must be stable"),
    (st.max_stable_gain, (G1, S_DESTAB, 10.0), ValueError, "unstable at H = 0"),
    (st.small_gain_bound, (G1, S1, 0.0), ValueError, "E: expected a positive stiffness"),
    (st.max_stable_gain, (G1, S1, -5.0), ValueError, "E: expected a positive stiffness"),
    (
        st.small_gain_bound,
        (_diag(G1, G1), _diag(S1, S1), [[1, 0], [0, -1]]),
        ValueError,
        "positive semidefinite",
    ),
    (st.closed_loop_poles, (G1, _static(-0.1), 10.0, 0.0), ValueError, "algebraically ill-posed"),
    (st.limiting_force, (G1, _static(0.0), 0.0, 0.01), ValueError, "total compliance S \\+ G H is singular"),
    (st.limiting_force, (G1, S1, 0.1, [0.01, 0.02]), ValueError, r"r: expected shape \(1,\)"),
]


@pytest.mark.parametrize(("func", "args", "error", "match"), ERROR_CASES)
def test_errors(func, args, error, match):
    with pytest.raises(error, match=match):
        func(*args)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"omega": [-1.0, 1.0]}, "omega: expected"),
        ({"omega": []}, "omega: expected"),
        ({"inequality": 27}, "inequality"),
    ],
)
def test_keyword_errors(kwargs, match):
    with pytest.raises(ValueError, match=match):
        st.small_gain_bound(G1, S1, 10.0, **kwargs)


def test_max_stable_gain_with_an_integrator_equals_the_gain_margin():
    """The benchmark's loop contains the Tustin integrator (a pole at z = 1): marginal at H = 0."""
    period = 0.028
    arm = ct.tf([0.003343, 0.003343 * 20.689, 0.003343 * 157.141], [1, -0.281, -0.0349, -0.0863], period)
    tustin = ct.tf([period / 2, period / 2], [1, -1], period)
    lead = ct.tf([2.058e-3, -2.058e-3 * 0.589], [1, 0.565], period)
    zero = ct.tf([0], [1], period)
    h_star = st.max_stable_gain(tustin * arm * lead, zero, 13850.0)
    gain_margin = ct.margin(tustin * arm * lead * 13850.0)[0]
    assert h_star == pytest.approx(gain_margin, rel=1e-6)
