"""System identification of the arm's closed-loop Cartesian dynamics (Yong §4: eq. (15) was identified).

The tool is held in free space (no contact); a pseudo-random binary sequence (PRBS) of Cartesian
position commands p_c(k) goes through the loop's arm dynamics G(z) and the backend (for PyBullet: IK and
joint servos), and the measured tool position p(k+1) is recorded. A model of the paper's structure,

    p(k) = a1 p(k-1) + a2 p(k-2) + a3 p(k-3) + b1 p_c(k-1) + b2 p_c(k-2) + b3 p_c(k-3),

i.e. G(z) = b1 (z^-1 + (b2/b1) z^-2 + (b3/b1) z^-3) / (1 - a1 z^-1 - a2 z^-2 - a3 z^-3) as eq. (15), is
fitted by linear least squares (ARX) on each axis. Its frequency response is compared with eq. (15).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from edgefollow.envs.backends import Backend
from edgefollow.envs.contours import straight_contour
from edgefollow.envs.loop import (
    ARM_FEEDBACK_COEFFICIENTS,
    ARM_GAIN,
    ARM_NUMERATOR_COEFFICIENTS,
    CONTROL_PERIOD_S,
    ArmChannel,
)

from edgefollow.atomic import atomic_path

#: PRBS amplitude (m) and the number of samples a level is held at least / at most.
PRBS_AMPLITUDE_M = 0.002
PRBS_HOLD_RANGE = (1, 4)
#: Stand-off (m) from the workpiece during the experiment: far enough that no contact occurs.
FREE_SPACE_STANDOFF_M = 0.05
#: Frequencies (Hz) at which the fitted model is compared with eq. (15): up to 10 Hz (Nyquist 17.9 Hz).
COMPARE_MAX_HZ = 10.0
#: Fewest control periods of an identification (the fit has 6 parameters per axis).
MIN_SAMPLES = 100
ORDER = 3


@dataclass(frozen=True)
class IdentifiedArm:
    """An identified G(z) in the structure of eq. (15), with its fit to eq. (15).

    Attributes:
        num: numerator in ascending powers of z^-1 (``num[0] == 0``: one-sample delay).
        den: denominator in ascending powers of z^-1 (``den[0] == 1``).
        per_axis: the (num, den) fitted on x and on y separately.
        max_gain_error_db: largest |20 log10 |G_id / G_eq15|| up to 10 Hz (dB).
        max_phase_error_deg: largest |arg G_id - arg G_eq15| up to 10 Hz (degrees).
    """

    num: np.ndarray
    den: np.ndarray
    per_axis: tuple[tuple[np.ndarray, np.ndarray], ...]
    max_gain_error_db: float
    max_phase_error_deg: float

    @property
    def paper_form(self) -> tuple[float, float, float, tuple[float, float, float]]:
        """(gain, b2/b1, b3/b1, (a1, a2, a3)) as printed in eq. (15)."""
        b = self.num[1:]
        a1, a2, a3 = (float(x) for x in -self.den[1:])
        return float(b[0]), float(b[1] / b[0]), float(b[2] / b[0]), (a1, a2, a3)


def eq15() -> tuple[np.ndarray, np.ndarray]:
    """Yong eq. (15) as (num, den) in ascending powers of z^-1."""
    numerator = np.array([0.0, *(ARM_GAIN * c for c in ARM_NUMERATOR_COEFFICIENTS)])
    return numerator, np.array([1.0, *(-a for a in ARM_FEEDBACK_COEFFICIENTS)])


def prbs(rng: np.random.Generator, samples: int) -> np.ndarray:
    """A random binary sequence of +-PRBS_AMPLITUDE_M with random hold lengths."""
    out, level = np.empty(samples), PRBS_AMPLITUDE_M
    k = 0
    while k < samples:
        hold = int(rng.integers(PRBS_HOLD_RANGE[0], PRBS_HOLD_RANGE[1] + 1))
        out[k : k + hold] = level
        level, k = -level, k + hold
    return out


def excite(backend: Backend, samples: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Run the free-space experiment; returns commands p_c (samples, 2) and positions p(k+1) (samples, 2)."""
    contour = straight_contour()
    px, py = contour.point(contour.length / 2)
    nx, ny = contour.normal(contour.length / 2)
    origin = (px + FREE_SPACE_STANDOFF_M * nx, py + FREE_SPACE_STANDOFF_M * ny)
    backend.reset(contour, origin)
    channels = (ArmChannel(CONTROL_PERIOD_S), ArmChannel(CONTROL_PERIOD_S))
    commands = np.stack([prbs(rng, samples), prbs(rng, samples)], axis=1)
    positions = np.empty_like(commands)
    for k, command in enumerate(commands):
        target = tuple(o + _position_step(ch, c) for o, ch, c in zip(origin, channels, command, strict=True))
        tool, _ = backend.step((target[0], target[1]), lambda x, y, vx, vy: (0.0, 0.0))
        positions[k] = (tool[0] - origin[0], tool[1] - origin[1])
    return commands, positions


def _position_step(channel: ArmChannel, p_c: float) -> float:
    """Drive G(z) with a position command directly (bypassing the Tustin integrator)."""
    a, b = ARM_FEEDBACK_COEFFICIENTS, ARM_NUMERATOR_COEFFICIENTS  # A1..A3 and (1, B2, B3) of eq. (15)
    pa = (
        a[0] * channel.pa0
        + a[1] * channel.pa1
        + a[2] * channel.pa2
        + ARM_GAIN * (b[0] * p_c + b[1] * channel.pc0 + b[2] * channel.pc1)
    )
    channel.pc1, channel.pc0 = channel.pc0, p_c
    channel.pa2, channel.pa1, channel.pa0 = channel.pa1, channel.pa0, pa
    return pa


def fit_arx(u: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Least-squares fit of eq. (15)'s structure; ``y[k]`` is the position after command ``u[k]``."""
    # Regress p(k+1) = y[k] on y[k-1..k-3] and u[k..k-2] (G's one-sample delay).
    rows = range(ORDER, len(u))
    phi = np.array([[*(y[k - i] for i in range(1, ORDER + 1)), *(u[k - j] for j in range(ORDER))] for k in rows])
    theta, *_ = np.linalg.lstsq(phi, y[ORDER:], rcond=None)
    a, b = theta[:ORDER], theta[ORDER:]
    return np.array([0.0, *b]), np.array([1.0, *(-a)])


def frequency_response(num: np.ndarray, den: np.ndarray, freqs_hz: np.ndarray) -> np.ndarray:
    """G(e^{j w T}) of a transfer function in z^-1."""
    zinv = np.exp(-2j * np.pi * freqs_hz * CONTROL_PERIOD_S)
    return np.polyval(num[::-1], zinv) / np.polyval(den[::-1], zinv)


def compare_with_eq15(num: np.ndarray, den: np.ndarray) -> tuple[float, float]:
    """Largest gain (dB) and phase (deg) difference from eq. (15) up to COMPARE_MAX_HZ."""
    freqs = np.linspace(0.05, COMPARE_MAX_HZ, 400)
    ratio = frequency_response(num, den, freqs) / frequency_response(*eq15(), freqs)
    return float(np.max(np.abs(20 * np.log10(np.abs(ratio))))), float(np.max(np.abs(np.degrees(np.angle(ratio)))))


def identify(backend: Backend, samples: int = 3000, seed: int = 0) -> IdentifiedArm:
    """Excite ``backend`` in free space and fit eq. (15)'s structure (x and y pooled)."""
    if not (isinstance(samples, int) and samples >= MIN_SAMPLES):
        raise ValueError(f"samples: expected an integer >= {MIN_SAMPLES}, got {samples!r}")
    commands, positions = excite(backend, samples, np.random.default_rng(seed))
    per_axis = tuple(fit_arx(commands[:, i], positions[:, i]) for i in range(2))
    num = np.mean([p[0] for p in per_axis], axis=0)
    den = np.mean([p[1] for p in per_axis], axis=0)
    gain_db, phase_deg = compare_with_eq15(num, den)
    return IdentifiedArm(num, den, per_axis, gain_db, phase_deg)


def bode_figure(identified: IdentifiedArm, path: str) -> None:
    """Save a Bode plot (PNG) of the identified model beside eq. (15)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    freqs = np.linspace(0.05, 1.0 / (2 * CONTROL_PERIOD_S), 500)
    fig, (ax_mag, ax_ph) = plt.subplots(2, 1, sharex=True, figsize=(6.4, 5.2))
    for label, (num, den), style in (
        ("Yong eq. (15)", eq15(), "-"),
        ("identified", (identified.num, identified.den), "--"),
    ):
        h = frequency_response(num, den, freqs)
        ax_mag.plot(freqs, 20 * np.log10(np.abs(h)), style, label=label)
        ax_ph.plot(freqs, np.degrees(np.unwrap(np.angle(h))), style, label=label)
    for ax in (ax_mag, ax_ph):
        ax.axvline(COMPARE_MAX_HZ, color="grey", linewidth=0.8)
        ax.grid(True, alpha=0.3)
    ax_mag.set_ylabel("gain (dB)")
    ax_ph.set_ylabel("phase (deg)")
    ax_ph.set_xlabel("frequency (Hz)")
    ax_mag.legend()
    ax_mag.set_title(
        f"arm dynamics G(z): max error to 10 Hz {identified.max_gain_error_db:.2f} dB, "
        f"{identified.max_phase_error_deg:.2f} deg",
        fontsize=9,
    )
    fig.tight_layout()
    with atomic_path(path) as temp:
        fig.savefig(temp, dpi=120)
    plt.close(fig)
