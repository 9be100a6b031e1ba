"""The ``edgefollow design`` and ``edgefollow stability`` subcommands."""

from __future__ import annotations

import pathlib
import re

import control
import numpy as np
import pytest
from edgefollow.baselines import design_fdp, design_fep
from edgefollow.baselines.commands import (
    STABILITY_CONTROLLERS,
    arm_tf,
    feedback_controller,
    integrator_tf,
    stability_report,
)
from edgefollow.baselines.plants import TOTAL_STIFFNESS_N_PER_M
from edgefollow.baselines.report import ROOT_LOCUS_FILE

from edgefollow.cli import main

PAPER_K = {"fep": "1.38181", "fdp": "92.6563"}  # derived K[0] as printed by the report (A.2)/(A.4)
STANDARD_GAIN_MARGIN = 3.145  # Tustin loop of eq. (16), see report.loop_transfer_functions


@pytest.mark.parametrize("controller", ["fep", "fdp"])
def test_design_prints_the_gains_and_saves_the_lq_locus(controller: str, tmp_path: pathlib.Path, capsys) -> None:
    assert main(["design", "--controller", controller, "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "K[0]" in out and PAPER_K[controller] in out
    assert "Kp[4]" in out and "L[3]" in out
    assert (tmp_path / f"lq_root_locus_{controller}.png").stat().st_size > 0


def test_design_preview_steps_changes_the_window(tmp_path: pathlib.Path, capsys) -> None:
    assert main(["design", "--controller", "fep", "--preview-steps", "2", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "N_p = 2" in out and "Kp[1]" in out and "Kp[2]" not in out


def test_design_standard_saves_the_root_locus(tmp_path: pathlib.Path, capsys) -> None:
    assert main(["design", "--controller", "standard", "--out", str(tmp_path / "new")]) == 0
    assert "gain margin" in capsys.readouterr().out
    assert (tmp_path / "new" / ROOT_LOCUS_FILE).stat().st_size > 0


@pytest.mark.parametrize("controller", STABILITY_CONTROLLERS)
def test_stability_prints_margins_and_bounds(controller: str, capsys) -> None:
    assert main(["stability", "--controller", controller]) == 0
    out = capsys.readouterr().out
    assert "gain margin" in out and "small-gain bound (27)" in out and "-> stable" in out


def test_stability_margin_scales_with_stiffness(capsys) -> None:
    main(["stability", "--controller", "standard"])
    nominal = capsys.readouterr().out
    gm = float(re.search(r"gain margin ([0-9.]+)", nominal).group(1))
    assert gm == pytest.approx(STANDARD_GAIN_MARGIN, abs=1e-3)
    limit = float(re.search(r"stable up to E = ([0-9.e+]+)", nominal).group(1))
    assert limit == pytest.approx(gm * TOTAL_STIFFNESS_N_PER_M, rel=1e-3)
    main(["stability", "--controller", "standard", "--stiffness", str(1.2 * limit)])
    assert "UNSTABLE" in capsys.readouterr().out


@pytest.mark.parametrize(("name", "build"), [("fep", design_fep), ("fdp", design_fdp)])
def test_lqg_loop_poles_are_regulator_and_estimator_poles(name: str, build) -> None:
    # FEP: the env's Tustin·K_t·H·G equals the design plant (H's zero cancels G's pole), so by
    # separation the loop's poles contain eig(Φ-ΓK) and eig(Φ-ΦLH).
    loop = -feedback_controller(name) * integrator_tf() * arm_tf() * TOTAL_STIFFNESS_N_PER_M
    poles = control.feedback(loop, 1).poles()
    for expected in build().closed_loop_poles:
        assert np.min(np.abs(poles - expected)) < 1e-3  # H zero 0.5890 vs G pole 0.58901
    assert "stable" in stability_report(name, TOTAL_STIFFNESS_N_PER_M)


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["design", "--controller", "fepp"], "invalid choice: 'fepp'"),
        (["design"], "--controller"),
        (["design", "--controller", "fep", "--preview-steps", "-1"], "expected an integer N_p >= 0, got -1"),
        (["design", "--controller", "fep", "--preview-steps", "two"], "expected an integer N_p >= 0"),
        (["stability", "--controller", "fep", "--stiffness", "abc"], "expected a positive stiffness in N/m"),
        (["stability", "--controller", "fep", "--stiffness", "-5"], "expected a positive finite stiffness"),
        (["stability", "--controller", "fdp", "--stiffness", "1e300"], "expected a stiffness in [100, 1e+07] N/m"),
        (["stability", "--controller", "fdp", "--stiffness", "50"], "the env's), got 50"),
        (["stability", "--controller", "ppo_typo"], "invalid choice"),
    ],
)
def test_bad_arguments_exit_with_a_clear_message(argv: list[str], message: str, capsys) -> None:
    with pytest.raises(SystemExit) as exit_info:
        main(argv)
    assert exit_info.value.code == 2
    assert message in capsys.readouterr().err
