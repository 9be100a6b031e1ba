"""Printable design reports: derived gains beside Yong's Appendix A, poles, margins, root locus.

``APPENDIX_A`` holds the printed values only as the reference the derived numbers are compared
against; no design code reads it.
"""

from __future__ import annotations

import pathlib

import control
import numpy as np
from edgefollow.baselines import design, plants
from matplotlib.figure import Figure  # pyplot-free: renders with Agg, no global backend switch

from edgefollow.atomic import atomic_path
from edgefollow.validation import suggest

APPENDIX_A: dict[str, dict[str, list[float]]] = {
    "fep": {  # Yong (A.1)-(A.2)
        "Phi[:, 0]": [0.12699, 0.55246, 0.23776, 0.08278],
        "Gamma": [0.00133, 0.02893, 0.23719, 0.20959],
        "K": [1.382, 1.591, 1.010, 2.309],
        "Kp": [-0.014, -0.303, -2.365, -0.514, -0.089],
        "L": [0.470, 0.398, 0.093, 0.021],
    },
    "fdp": {  # Yong (A.3)-(A.4)
        "Phi[:, 0]": [1.2810, -0.2461, 0.0514, -0.0863],
        "Gamma": [0.00004680, 0.00101501, 0.00832209, 0.00735388],
        "K": [92.660, 86.530, 78.311, 63.038],
        "Kp": [-0.169, -3.687, -30.387, -30.913, 4.985],
        "L": [0.438, -0.032, 0.005, -0.026],
    },
}
"""Values printed in Yong's Appendix A (N_p = 5); reference for comparison only."""

PAPER_PREVIEW_STEPS: int = 5
"""N_p of the gains printed in Appendix A."""

CONTROLLERS: tuple[str, ...] = ("standard", "fep", "fdp")
"""Controllers :func:`design_report` knows."""

ROOT_LOCUS_FILE: str = "root_locus_standard.png"
"""File name of the root-locus figure of eq. (16)."""

LOCUS_GAIN_DECADES: tuple[float, float] = (-3.0, 1.5)
"""Locus gain grid, log10 of (H gain / chosen H gain)."""

LOCUS_POINTS: int = 2000
"""Number of gains on the root-locus grid."""

FIGURE_SIZE_IN: tuple[float, float] = (6.0, 6.0)
"""Root-locus figure size in inches."""

FIGURE_DPI: int = 120
"""Root-locus figure resolution in dots per inch."""

PLOT_LIMIT: float = 1.6
"""Half-width of the plotted z-plane window (dimensionless)."""


def design_report(controller: str, preview_steps: int, out_dir: pathlib.Path) -> str:
    """Text report of one controller's design, beside Appendix A where the paper prints values.

    Args:
        controller: One of ``CONTROLLERS``.
        preview_steps: N_p for "fep"/"fdp" (Appendix A prints N_p = 5); ignored for "standard".
        out_dir: Directory for figures ("standard" writes ``ROOT_LOCUS_FILE``); created if missing.

    Returns:
        The report text.

    Raises:
        ValueError: If ``controller`` is unknown or ``preview_steps`` is invalid.
    """
    if controller not in CONTROLLERS:
        raise ValueError(
            f"controller: expected one of {CONTROLLERS}, got {controller!r}.{suggest(str(controller), CONTROLLERS)}"
        )
    design.preview_shift_matrix(preview_steps)  # validates N_p for every controller
    if controller == "standard":
        out_dir = pathlib.Path(out_dir)
        out_dir.mkdir(parents=True, exist_ok=True)
        return _standard_report(out_dir / ROOT_LOCUS_FILE)
    return _preview_report(controller, preview_steps)


def loop_transfer_functions() -> dict[str, control.TransferFunction]:
    """Loop gains of the standard force loop: eq. (16) as printed and with the Tustin integrator."""
    period, stiffness = plants.CONTROL_PERIOD_S, plants.TOTAL_STIFFNESS_N_PER_M
    z = control.tf([1.0, 0.0], [1.0], period)
    lead = plants.LEAD_GAIN_M_PER_S_PER_N * (z - plants.LEAD_ZERO) / (z - plants.LEAD_POLE)  # Yong eq. (17)
    num, den = plants.arm_model()
    arm = _arm_tf(num, den, period)  # Yong eq. (15)
    return {
        "eq. (16): T/(z-1)": period / (z - 1) * stiffness * lead * arm,
        "Tustin (T/2)(z+1)/(z-1) (env)": 0.5 * period * (z + 1) / (z - 1) * stiffness * lead * arm,
    }


def _arm_tf(num: np.ndarray, den: np.ndarray, period: float) -> control.TransferFunction:
    # Ascending powers of z^-1 of equal length -> descending powers of z.
    width = max(num.size, den.size)
    return control.tf(np.pad(num, (0, width - num.size)), np.pad(den, (0, width - den.size)), period)


def _standard_report(png: pathlib.Path) -> str:
    lines = ["Standard controller: lead compensator H(z) of Yong eq. (17) in the loop of eq. (16)", ""]
    for name, loop in loop_transfer_functions().items():
        gm, pm, wcg, wcp = control.margin(loop)
        poles = control.feedback(loop, 1).poles()
        lines += [
            f"{name}:",
            f"  gain margin  {gm:.4g} ({20 * np.log10(gm):.2f} dB) at {wcg:.4g} rad/s",
            f"  phase margin {pm:.2f} deg at {wcp:.4g} rad/s",
            f"  closed-loop poles {_fmt_poles(poles)}",
        ]
    lines += ["The environment uses the Tustin integrator (docs/design.md §1).", ""]
    _plot_root_locus(png)
    lines.append(f"Root locus of eq. (16) written to {png}")
    return "\n".join(lines)


def _locus(loop: control.TransferFunction, scales: np.ndarray) -> np.ndarray:
    num, den = loop.num_array[0, 0], loop.den_array[0, 0]
    num = np.pad(num, (den.size - num.size, 0))
    return np.array([np.roots(den + s * num) for s in scales])


def _plot_root_locus(png: pathlib.Path) -> None:
    scales = np.concatenate([[0.0], np.logspace(*LOCUS_GAIN_DECADES, LOCUS_POINTS)])
    fig = Figure(figsize=FIGURE_SIZE_IN)
    ax = fig.subplots()
    theta = np.linspace(0.0, 2.0 * np.pi, LOCUS_POINTS)
    ax.plot(np.cos(theta), np.sin(theta), "k:", lw=0.8, label="unit circle")
    styles = (("C0", "o"), ("C1", "s"))
    for (name, loop), (color, marker) in zip(loop_transfer_functions().items(), styles, strict=True):
        roots = _locus(loop, scales)
        ax.plot(roots.real, roots.imag, ".", color=color, ms=1.0)
        chosen = _locus(loop, np.array([1.0]))[0]
        ax.plot(
            chosen.real,
            chosen.imag,
            marker,
            color=color,
            mfc="none",
            ms=8,
            label=f"{name}, H gain {plants.LEAD_GAIN_M_PER_S_PER_N:g}",
        )
        ax.plot(roots[0].real, roots[0].imag, "x", color=color, ms=7)
    ax.set(xlabel="Re z", ylabel="Im z", title="Root locus of Yong eq. (16), gain of H(z) varied")
    ax.set_aspect("equal")
    ax.set_xlim(-PLOT_LIMIT, PLOT_LIMIT)
    ax.set_ylim(-PLOT_LIMIT, PLOT_LIMIT)
    ax.legend(loc="lower left", fontsize=7)
    with atomic_path(png) as temp:
        fig.savefig(temp, dpi=FIGURE_DPI)


def _preview_report(controller: str, preview_steps: int) -> str:
    build = design.design_fep if controller == "fep" else design.design_fdp
    d = build(preview_steps=preview_steps)
    paper = dict(APPENDIX_A[controller])
    if preview_steps != PAPER_PREVIEW_STEPS:
        del paper["Kp"]
    derived = {"Phi[:, 0]": d.Phi[:, 0], "Gamma": d.Gamma.ravel(), "K": d.K, "Kp": d.Kp, "L": d.L}
    lines = [
        f"{controller.upper()} design: rho_c = Q/R = {d.rho:g}, N_p = {d.preview_steps}, "
        f"Kalman q/r = {d.noise_ratio:g} (process noise through Gamma)",
        "",
        f"{'entry':<14}{'derived':>14}{'paper':>14}{'difference':>14}",
    ]
    for name, values in derived.items():
        lines += _table_rows(name, np.asarray(values, dtype=float), paper.get(name))
    if "Kp" not in paper:
        lines.append(f"(Appendix A prints K_p for N_p = {PAPER_PREVIEW_STEPS} only.)")
    lines += ["", _gain_note(d.Gamma.ravel(), APPENDIX_A[controller]["Gamma"], controller == "fep"), ""]
    lines += [
        f"regulator poles eig(Phi - Gamma K): {_fmt_poles(d.regulator_poles)}",
        f"estimator poles eig(Phi - Phi L H): {_fmt_poles(d.estimator_poles)}",
    ]
    return "\n".join(lines)


def _gain_note(gamma: np.ndarray, gamma_paper: list[float], with_lead: bool) -> str:
    """Explain the Γ residual as one common factor: the rounding of the printed gains Γ is made of.

    FDP's Γ carries the gain of G (eq. 15); FEP's also the lead gain of H (eq. 17), so its factor may
    deviate by the two printed gains' relative roundings together.
    """
    factor = float(np.dot(gamma_paper, gamma) / np.dot(gamma, gamma))
    rounding = plants.ARM_GAIN_ROUNDING / plants.ARM_GAIN
    gains = "the gain of G (eq. 15)"
    if with_lead:
        rounding += plants.LEAD_GAIN_ROUNDING / plants.LEAD_GAIN_M_PER_S_PER_N
        gains = "the gains of G (eq. 15) and H (eq. 17)"
    where = "inside" if abs(factor - 1.0) <= rounding else "outside"
    return (
        f"Gamma(paper) = {factor:.6f} * Gamma(derived) (least squares): {where} the +-{rounding:.2e} "
        f"relative rounding of {gains} as printed."
    )


def _table_rows(name: str, values: np.ndarray, paper: list[float] | None) -> list[str]:
    rows = []
    for i, v in enumerate(values):
        entry = f"{name}[{i}]"
        if paper is None:
            rows.append(f"{entry:<14}{v:>14.6g}{'-':>14}{'-':>14}")
        else:
            rows.append(f"{entry:<14}{v:>14.6g}{paper[i]:>14.6g}{v - paper[i]:>14.3e}")
    return rows


def _fmt_poles(poles: np.ndarray) -> str:
    ordered = sorted(np.asarray(poles), key=lambda p: (-abs(p), p.real, p.imag))
    return (
        ", ".join(f"{p.real:.4f}{p.imag:+.4f}j" for p in ordered) + f"  (max |p| = {max(abs(p) for p in ordered):.4f})"
    )
