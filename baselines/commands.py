"""``edgefollow design`` and ``edgefollow stability``: the baselines' command-line subcommands.

``design`` prints :func:`~edgefollow.baselines.report.design_report` and saves a figure: the root
locus of eq. (16) for the standard controller, the LQ root locus (regulator poles of Φ - ΓK as ρ_c
sweeps) for FEP/FDP. ``stability`` analyses a controller's feedback loop in the env at a given
stiffness (see :func:`stability_report`). Heavy imports (python-control, matplotlib) happen in the
run functions, so ``edgefollow --help`` stays fast.
"""

from __future__ import annotations

import argparse
import pathlib
from typing import Any

from edgefollow.arguments import int_at_least, output_dir
from edgefollow.atomic import atomic_path

DESIGN_CONTROLLERS: tuple[str, ...] = ("standard", "fep", "fdp")
"""Controllers ``design`` reports on (the ones of :data:`edgefollow.baselines.report.CONTROLLERS`)."""

STABILITY_CONTROLLERS: tuple[str, ...] = ("standard", "fep", "fdp", "fep_nopreview", "fdp_nopreview", "compliance")
"""Controllers ``stability`` analyses (the built-in classical ones, Kazerooni's compliance controller included)."""

DEFAULT_DESIGN_DIR: str = "results/design"
"""Default output directory of ``design``."""

DEFAULT_PREVIEW_STEPS: int = 5
"""Default N_p of ``design`` (Appendix A)."""

RHO_LOCUS_DECADES: float = 3.0
"""The LQ root locus sweeps ρ_c over ± this many decades around the design value."""

RHO_LOCUS_POINTS: int = 49
"""Number of ρ_c values on the LQ root locus."""

CIRCLE_POINTS: int = 400
"""Points drawn on the unit circle."""

FIGURE_SIZE_IN: tuple[float, float] = (6.0, 6.0)
"""Figure size in inches."""

FIGURE_DPI: int = 120
"""Figure resolution in dots per inch."""


def register(subparsers: Any) -> None:
    """Add ``design`` and ``stability`` to the top-level CLI's subparsers."""
    design = subparsers.add_parser(
        "design", help="print a controller's design (gains vs Yong's Appendix A) and save its root locus"
    )
    design.add_argument("--controller", required=True, choices=DESIGN_CONTROLLERS)
    design.add_argument(
        "--preview-steps",
        type=int_at_least(0, "N_p"),
        default=DEFAULT_PREVIEW_STEPS,
        metavar="N",
        help=f"preview length N_p for fep/fdp (default {DEFAULT_PREVIEW_STEPS}, Appendix A)",
    )
    design.add_argument(
        "--out",
        type=output_dir,
        default=pathlib.Path(DEFAULT_DESIGN_DIR),
        metavar="DIR",
        help=f"output directory for the figure (default {DEFAULT_DESIGN_DIR}/)",
    )
    design.set_defaults(func=run_design)
    stab = subparsers.add_parser(
        "stability", help="stability margins and Kazerooni bounds of a controller's loop at a stiffness"
    )
    stab.add_argument("--controller", required=True, choices=STABILITY_CONTROLLERS)
    stab.add_argument(
        "--stiffness",
        type=_stiffness,
        default=None,
        metavar="N_PER_M",
        help="environment (total) stiffness in N/m, 100 to 1e7 as the env's (default: Yong's K_t = 13850)",
    )
    stab.set_defaults(func=run_stability)


def run_design(args: argparse.Namespace) -> int:
    """Print the design report and save the figure; returns the exit code."""
    from edgefollow.baselines.report import design_report

    out = pathlib.Path(args.out)
    print(design_report(args.controller, args.preview_steps, out))
    if args.controller != "standard":
        png = out / f"lq_root_locus_{args.controller}.png"
        _plot_lq_locus(args.controller, args.preview_steps, png)
        print(f"LQ root locus (rho_c swept) written to {png}")
    return 0


def run_stability(args: argparse.Namespace) -> int:
    """Print :func:`stability_report`; returns the exit code."""
    from edgefollow.baselines.plants import TOTAL_STIFFNESS_N_PER_M

    stiffness = TOTAL_STIFFNESS_N_PER_M if args.stiffness is None else args.stiffness
    print(stability_report(args.controller, stiffness))
    return 0


def feedback_controller(name: str) -> Any:
    """The controller's feedback part e -> v_n in (m/s)/N as a discrete python-control system.

    Preview and rebasing act on the known contour only (feedforward), so they do not move the loop's
    poles. Standard: v_n = H(z) f_e = -H(z) e (eq. 17). LQG, filter form of eqs. (13)-(14) with
    u = -K x̂: x̄(k+1) = (Φ-ΓK)(I-LH) x̄ + (Φ-ΓK) L e, u = -K(I-LH) x̄ - K L e; then FEP v_n = H(z) u,
    FDP v_n = u / K_t.
    """
    import control
    import numpy as np
    from edgefollow.baselines import design, plants

    lead = lead_tf()
    if name == "standard":
        return -lead
    build = design.design_fep if name.startswith("fep") else design.design_fdp
    d = build(0 if name.endswith("nopreview") else DEFAULT_PREVIEW_STEPS)
    closed = d.Phi - d.Gamma @ d.K[None, :]
    update = np.eye(d.Phi.shape[0]) - d.L[:, None] @ d.H
    lqg = control.ss(
        closed @ update,
        closed @ d.L[:, None],
        -d.K[None, :] @ update,
        -d.K[None, :] @ d.L[:, None],
        plants.CONTROL_PERIOD_S,
    )
    return lead * lqg if name.startswith("fep") else lqg / plants.TOTAL_STIFFNESS_N_PER_M


def stability_report(name: str, stiffness: float) -> str:
    """Margins of a controller's loop in the env at ``stiffness`` and Kazerooni's bounds.

    The env's plant from v_n (m/s) to e (N) is P(z) = E (T/2)(z+1)/(z-1) G(z) (docs/design.md §1), E the
    total stiffness in N/m; the loop gain is -C(z) P(z) with C of :func:`feedback_controller`. Since
    P ∝ E, the gain margin at E is E_max / E, E_max the stiffness at which the closed-loop poles leave
    the unit circle (:func:`~edgefollow.baselines.stability.stiffness_limit`, from the stable design
    stiffness): above 1 the loop is stable and E may grow by that factor, below 1 it is unstable and E
    lies that factor beyond the limit. Kazerooni's bounds are stated for his architecture with the arm
    G(z) of eq. (15) as positioning system, S = 0 (K_t already includes the arm's compliance) and a
    constant compensator h in m/N: (27) small-gain bound and the root-locus limit. Yong's accommodation
    law is an integrating compensator, H = (T/2)(z+1)/(z-1) H(z), which (27) can never certify
    (|H| -> inf as ω -> 0; the bound is only sufficient); its exact poles come from Kazerooni's eq. (13).
    The compliance controller is Kazerooni's own loop (:func:`_compliance_report`).
    """
    if name == "compliance":
        return _compliance_report(stiffness)
    import control
    import numpy as np
    from edgefollow.baselines import plants, stability

    unit = -feedback_controller(name) * integrator_tf() * arm_tf()  # the loop gain at E = 1 N/m

    def loop(e: float) -> Any:
        return unit * e

    def radius(e: float) -> float:
        return float(np.max(np.abs(control.feedback(loop(e), 1).poles())))

    limit = stability.stiffness_limit(radius, plants.TOTAL_STIFFNESS_N_PER_M)
    period = plants.CONTROL_PERIOD_S
    header = f"{name}: loop -C(z) E (T/2)(z+1)/(z-1) G(z) at E = {stiffness:.6g} N/m (T = {period} s)"
    margins = _margin_lines(radius(stiffness), stiffness, limit, float(control.margin(loop(stiffness))[1]))
    return "\n".join([header, *margins, *_kazerooni_lines(name, stiffness)])


def _margin_lines(radius: float, stiffness: float, limit: float, phase_margin: float | None) -> list[str]:
    """Pole radius, gain margin E_max / E and phase margin, worded the same on both sides of the limit."""
    stable = radius < 1.0
    gm = limit / stiffness
    if stable:
        verdict = f"stable up to E = {limit:.6g} N/m: E may grow by {gm:.4g}x (stiffness scale {gm:.4g})"
    else:
        verdict = f"stable up to E = {limit:.6g} N/m only: E is {1.0 / gm:.4g}x beyond it (stiffness scale {gm:.4g})"
    lines = [
        f"  closed-loop poles: max |p| = {radius:.4f} -> {'stable' if stable else 'UNSTABLE'}",
        f"  gain margin {gm:.4g} {'>' if stable else '<'} 1: {verdict}",
    ]
    if stable and phase_margin is not None:
        lines.append(f"  phase margin {phase_margin:.2f} deg")
    else:
        lines.append("  phase margin: none (the closed loop is unstable; margins of an unstable loop mean nothing)")
    return lines


def _compliance_report(stiffness: float) -> str:
    """Kazerooni's loop 1 + E G'(z) H(z) = 0 of the compliance controller at ``stiffness``, and bound (27)."""
    import control
    import numpy as np
    from edgefollow.baselines import compliance, plants, stability

    h = compliance.BOUND_FRACTION * compliance.compliance_bounds(plants.TOTAL_STIFFNESS_N_PER_M)[0]
    g, zero = compliance.positioning_system(), control.tf([0.0], [1.0], plants.CONTROL_PERIOD_S)
    compensator = compliance.compliance_compensator(h, compliance.INTEGRAL_TIME_S)

    def radius(e: float) -> float:
        return float(np.max(np.abs(stability.closed_loop_poles(g, zero, e, compensator))))

    limit = stability.stiffness_limit(radius, plants.TOTAL_STIFFNESS_N_PER_M)
    h27, h_max = compliance.compliance_bounds(stiffness)
    # (27) for the constant part h: |h G'| < 1/E, so the bound on h is proportional to 1/E
    limit27 = stiffness * h27 / h
    pm = float(control.margin(g * compensator * stiffness)[1])
    lines = [
        f"compliance: Kazerooni's loop 1 + E G'(z) H(z) = 0 at E = {stiffness:.6g} N/m "
        f"(T = {plants.CONTROL_PERIOD_S} s),",
        f"  G' = T_in(z) G(z), H = h (1 + (T/T_i) z/(z-1)), h = {h:.4e} m/N "
        f"({compliance.BOUND_FRACTION} x bound (27) at {plants.TOTAL_STIFFNESS_N_PER_M:.6g} N/m), "
        f"T_i = {compliance.INTEGRAL_TIME_S} s",
        *_margin_lines(radius(stiffness), stiffness, limit, pm),
        f"  small-gain bound (27) at this E: h < {h27:.4e} m/N ({'met' if h < h27 else 'not met'}); "
        f"root-locus limit: h < {h_max:.4e} m/N",
        f"  (27) certifies the constant part h up to E = {limit27:.6g} N/m (sufficient; exact limit above)",
    ]
    return "\n".join(lines)


def _kazerooni_lines(name: str, stiffness: float) -> list[str]:
    """Kazerooni (27) and root-locus bounds for G = G(z), S = 0, E = stiffness; eq. (13) poles."""
    import control
    import numpy as np
    from edgefollow.baselines import plants, stability

    arm, sensitivity = arm_tf(), control.tf([0.0], [1.0], plants.CONTROL_PERIOD_S)
    h27 = stability.small_gain_bound(arm, sensitivity, stiffness, inequality=25)
    h_max = stability.max_stable_gain(arm, sensitivity, stiffness)
    lines = [
        "Kazerooni, G = arm G(z) (eq. 15), S = 0, E = stiffness, constant compensator H = h:",
        f"  small-gain bound (27): h < {h27:.4e} m/N;  root-locus limit: h < {h_max:.4e} m/N",
    ]
    if name == "standard":
        compensator = integrator_tf() * lead_tf()
        k_poles = stability.closed_loop_poles(arm, sensitivity, stiffness, compensator)
        lines += [
            "  accommodation compensator H = (T/2)(z+1)/(z-1) H(z): (27) fails as ω -> 0 (integrator);",
            f"  Kazerooni eq. (13) poles: max |p| = {np.max(np.abs(k_poles)):.4f} (same loop as above)",
        ]
    return lines


def arm_tf() -> Any:
    """G(z) of Yong eq. (15) as a discrete python-control ``TransferFunction`` (m/m)."""
    import control
    from edgefollow.baselines import plants

    num, den = plants.arm_model()  # equal lengths in z^-1 = descending powers of z
    return control.tf(num, den, plants.CONTROL_PERIOD_S)


def integrator_tf() -> Any:
    """The accommodation integrator (T/2)(z+1)/(z-1), Tustin (Yong §2.2), (m/s) -> m."""
    import control
    from edgefollow.baselines import plants

    period = plants.CONTROL_PERIOD_S
    return control.tf([0.5 * period, 0.5 * period], [1.0, -1.0], period)  # Tustin (T/2)(z+1)/(z-1)


def lead_tf() -> Any:
    """H(z) of Yong eq. (17), N -> m/s."""
    import control
    from edgefollow.baselines import plants

    gain = plants.LEAD_GAIN_M_PER_S_PER_N
    return control.tf([gain, -gain * plants.LEAD_ZERO], [1.0, -plants.LEAD_POLE], plants.CONTROL_PERIOD_S)


def _plot_lq_locus(name: str, preview_steps: int, png: pathlib.Path) -> None:
    """Regulator poles eig(Φ - ΓK) as ρ_c sweeps; the design's poles (ρ_c of §4.2) marked."""
    import numpy as np
    from edgefollow.baselines import design
    from matplotlib.figure import Figure

    build = design.design_fep if name == "fep" else design.design_fdp
    chosen = build(preview_steps)
    rhos = chosen.rho * np.logspace(-RHO_LOCUS_DECADES, RHO_LOCUS_DECADES, RHO_LOCUS_POINTS)
    plant = _plant(name)
    gains = [design.preview_gains(plant, rho, 0)[0] for rho in rhos]  # K does not depend on N_p
    locus = np.array([np.linalg.eigvals(plant.Phi - plant.Gamma @ k[None, :]) for k in gains])
    fig = Figure(figsize=FIGURE_SIZE_IN)
    ax = fig.subplots()
    theta = np.linspace(0.0, 2.0 * np.pi, CIRCLE_POINTS)
    ax.plot(np.cos(theta), np.sin(theta), "k:", lw=0.8, label="unit circle")
    ax.plot(locus.real, locus.imag, ".", color="C0", ms=2.0)
    reg = chosen.regulator_poles
    ax.plot(reg.real, reg.imag, "o", mfc="none", color="C1", label=f"regulator, rho_c = {chosen.rho:g}")
    est = chosen.estimator_poles
    ax.plot(est.real, est.imag, "x", color="C2", label="Kalman estimator")
    ax.set(xlabel="Re z", ylabel="Im z", title=f"{name.upper()}: LQ root locus, rho_c swept")
    ax.set_aspect("equal")
    ax.legend(loc="lower left", fontsize=7)
    with atomic_path(png) as temp:
        fig.savefig(temp, dpi=FIGURE_DPI)


def _plant(name: str) -> Any:
    from edgefollow.baselines import plants

    return plants.fep_plant() if name == "fep" else plants.fdp_plant()


def _stiffness(text: str) -> float:
    """An argparse type: a stiffness in N/m within the env's range (``STIFFNESS_RANGE_N_M``)."""
    from edgefollow.envs.config import STIFFNESS_RANGE_N_M

    low, high = STIFFNESS_RANGE_N_M
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive stiffness in N/m, got {text!r}") from None
    if not (value > 0.0 and value < float("inf")):
        raise argparse.ArgumentTypeError(f"expected a positive finite stiffness in N/m, got {value}")
    if not low <= value <= high:
        raise argparse.ArgumentTypeError(f"expected a stiffness in [{low:g}, {high:g}] N/m (the env's), got {value:g}")
    return value
