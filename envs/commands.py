"""``edgefollow sysid``: identify the arm's closed-loop Cartesian dynamics on a backend (Yong eq. 15)."""

from __future__ import annotations

import argparse
import os
from pathlib import Path

from edgefollow.envs.backends import make_backend
from edgefollow.envs.config import BACKENDS
from edgefollow.envs.loop import CONTROL_PERIOD_S
from edgefollow.envs.sysid import MIN_SAMPLES, bode_figure, eq15, identify

from edgefollow.arguments import int_at_least, output_dir, output_file

#: Tool radius (m) used for the identification scene (no contact occurs).
SYSID_TOOL_RADIUS_M = 0.005


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``sysid`` subcommand."""
    parser = subparsers.add_parser("sysid", help="identify the arm dynamics G(z) (PRBS in free space)")
    parser.add_argument("--backend", choices=BACKENDS, default="pybullet")
    parser.add_argument(
        "--samples",
        type=int_at_least(MIN_SAMPLES, "number of control periods"),
        default=3000,
        help="number of control periods (default 3000)",
    )
    parser.add_argument("--seed", type=int_at_least(0, "seed"), default=0)
    parser.add_argument(
        "--out",
        type=_bode_out,
        default=Path("results/sysid"),
        help="folder for the Bode plot (bode_<backend>.png), or the plot's own .png path",
    )
    parser.set_defaults(func=run_sysid)


def _bode_out(text: str) -> Path:
    """``--out``: a .png path is the plot itself; a path without another suffix is the folder it goes in."""
    suffix = Path(text).suffix.lower()
    if suffix == ".png":
        return output_file(".png")(text)
    if suffix and not text.endswith(("/", os.sep)):
        raise argparse.ArgumentTypeError(
            f"expected a folder or a .png file, got {text!r} (a {suffix} file); for a folder of that name, "
            f"end it with a slash: {text}/"
        )
    return output_dir(text)


def run_sysid(args: argparse.Namespace) -> int:
    """Run the experiment, print the coefficients beside eq. (15), save the Bode plot."""
    backend = make_backend(args.backend, CONTROL_PERIOD_S, SYSID_TOOL_RADIUS_M)
    try:
        identified = identify(backend, samples=args.samples, seed=args.seed)
    finally:
        backend.close()
    gain, b2, b3, a = identified.paper_form
    num, den = eq15()
    print(f"identified on backend {args.backend!r} ({args.samples} samples, seed {args.seed}):")
    print(f"  G(z) = {gain:.6f} {_polynomial((1.0, b2, b3), 1)} / {_polynomial((1.0, -a[0], -a[1], -a[2]), 0)}")
    paper_num, paper_den = [c / num[1] for c in num[1:4]], list(den[:4])
    print(f"  eq. (15): {num[1]:.6f} {_polynomial(paper_num, 1)} / {_polynomial(paper_den, 0)}")
    print(
        f"  frequency-response error up to 10 Hz: {identified.max_gain_error_db:.3f} dB, "
        f"{identified.max_phase_error_deg:.3f} deg"
    )
    path = args.out if args.out.suffix.lower() == ".png" else args.out / f"bode_{args.backend}.png"
    path.parent.mkdir(parents=True, exist_ok=True)
    bode_figure(identified, str(path))
    print(f"  Bode plot: {path}")
    return 0


def _polynomial(coefficients: tuple[float, ...] | list[float], first_power: int) -> str:
    """``(c0 z^-p + c1 z^-(p+1) ...)`` with each sign written once: ``1 - 0.0058 z^-1``, never ``- -0.0058``.

    A leading coefficient of 1 is written as ``z^-p`` (or ``1`` for p = 0), as Yong prints eq. (15).
    """
    lead, *rest = coefficients
    if lead == 1.0:
        terms = [f"z^-{first_power}" if first_power else "1"]
    else:
        terms = [f"{lead:.4f}" + (f" z^-{first_power}" if first_power else "")]
    for power, value in enumerate(rest, start=first_power + 1):
        terms.append(f"{'-' if value < 0 else '+'} {abs(value):.4f} z^-{power}")
    return "(" + " ".join(terms) + ")"
