"""Plant derivation, LQ preview and Kalman design against Yong's Appendix A and closed-form oracles."""

from __future__ import annotations

import pathlib

import control
import numpy as np
import pytest
from edgefollow.baselines import design, plants
from edgefollow.baselines.report import APPENDIX_A, CONTROLLERS, ROOT_LOCUS_FILE, design_report

from tests import helpers

GAIN_TOL = 1e-3  # Appendix A prints K, K_p, L to three decimals
# Known deviation: eq. (15) prints the gain of G to 4 digits; (A.3)'s Γ implies 0.0033427, i.e.
# Γ (and K ∝ 1/Γ for FDP's cheap control) are off by ~9e-5 relative. See plants.py docstring.
GAMMA_RTOL = 2e-4
FDP_K_TOL_FROM_EQ15 = 5e-3
COST_STEPS = 400  # closed-loop poles |p| < 0.66: 0.66**400 ~ 1e-72
PREVIEW_STEPS_SWEEP = range(0, 21)

PLANTS = {"fep": plants.fep_plant, "fdp": plants.fdp_plant}
DESIGNS = {"fep": design.design_fep, "fdp": design.design_fdp}
PHI_ATOL = {"fep": 0.5e-5, "fdp": 0.5e-4}  # half a unit of the last printed digit
GAMMA_ATOL = {"fep": 0.5e-5, "fdp": 0.5e-8}


def _printed_plant(name: str) -> plants.PlantModel:
    """(A.1)/(A.3) exactly as printed, to test the design step on its own."""
    phi = np.zeros((4, 4))
    phi[:, 0] = APPENDIX_A[name]["Phi[:, 0]"]
    phi[:-1, 1:] = np.eye(3)
    gamma = np.array(APPENDIX_A[name]["Gamma"]).reshape(4, 1)
    h = np.eye(1, 4)
    ss = control.ss(phi, gamma, h, 0.0, plants.CONTROL_PERIOD_S)
    return plants.PlantModel(Phi=phi, Gamma=gamma, H=h, period=plants.CONTROL_PERIOD_S, ss=ss)


@pytest.mark.parametrize("name", PLANTS)
def test_phi_and_h_equal_appendix_a_to_printed_digits(name: str) -> None:
    plant = PLANTS[name]()
    np.testing.assert_allclose(plant.Phi[:, 0], APPENDIX_A[name]["Phi[:, 0]"], rtol=0, atol=PHI_ATOL[name])
    np.testing.assert_array_equal(plant.Phi[:, 1:], np.vstack([np.eye(3), np.zeros((1, 3))]))
    np.testing.assert_array_equal(plant.H, [[1.0, 0.0, 0.0, 0.0]])
    assert plant.order == 4  # FEP: H's zero cancelled G's pole 0.589


@pytest.mark.parametrize("name", PLANTS)
def test_gamma_equals_appendix_a_up_to_the_rounded_gain_of_g(name: str) -> None:
    gamma = PLANTS[name]().Gamma.ravel()
    np.testing.assert_allclose(gamma, APPENDIX_A[name]["Gamma"], rtol=GAMMA_RTOL, atol=GAMMA_ATOL[name])


def test_fdp_gamma_implies_a_gain_of_g_inside_the_rounding_interval() -> None:
    gamma = plants.fdp_plant().Gamma.ravel()
    implied = plants.ARM_GAIN * np.dot(APPENDIX_A["fdp"]["Gamma"], gamma) / np.dot(gamma, gamma)
    assert abs(implied - plants.ARM_GAIN) <= plants.ARM_GAIN_ROUNDING
    arm = (implied * plants.ARM_NUMERATOR / plants.ARM_GAIN, plants.ARM_DENOMINATOR)
    d = design.design_fdp(plant=plants.fdp_plant(G=arm))
    np.testing.assert_allclose(d.K, APPENDIX_A["fdp"]["K"], atol=GAIN_TOL)
    np.testing.assert_allclose(d.Kp, APPENDIX_A["fdp"]["Kp"], atol=GAIN_TOL)


def test_fep_gains_derived_from_eq15_equal_appendix_a() -> None:
    d = design.design_fep()
    for key, value in {"K": d.K, "Kp": d.Kp, "L": d.L}.items():
        np.testing.assert_allclose(value, APPENDIX_A["fep"][key], atol=GAIN_TOL, err_msg=key)


def test_fdp_gains_derived_from_eq15_equal_appendix_a() -> None:
    d = design.design_fdp()
    np.testing.assert_allclose(d.K, APPENDIX_A["fdp"]["K"], atol=FDP_K_TOL_FROM_EQ15)
    np.testing.assert_allclose(d.Kp, APPENDIX_A["fdp"]["Kp"], atol=FDP_K_TOL_FROM_EQ15)
    np.testing.assert_allclose(d.L, APPENDIX_A["fdp"]["L"], atol=GAIN_TOL)


@pytest.mark.parametrize("name", PLANTS)
def test_gains_from_printed_plant_equal_appendix_a(name: str) -> None:
    d = DESIGNS[name](plant=_printed_plant(name))
    for key, value in {"K": d.K, "Kp": d.Kp, "L": d.L}.items():
        np.testing.assert_allclose(value, APPENDIX_A[name][key], atol=GAIN_TOL, err_msg=key)


@pytest.mark.parametrize(("name", "ratio"), [("fep", design.FEP_NOISE_RATIO), ("fdp", design.FDP_NOISE_RATIO)])
def test_documented_noise_ratio_is_the_fit_to_appendix_a(name: str, ratio: float) -> None:
    fitted = design.fit_noise_ratio(PLANTS[name](), APPENDIX_A[name]["L"])
    np.testing.assert_allclose(fitted, ratio, rtol=1e-3)


@pytest.mark.parametrize("name", DESIGNS)
def test_no_preview_equals_dlqr(name: str) -> None:
    d = DESIGNS[name](preview_steps=0)
    k_ref, s_ref, _ = control.dlqr(d.Phi, d.Gamma, d.rho * d.H.T @ d.H, design.CONTROL_WEIGHT)
    np.testing.assert_allclose(d.K, np.ravel(k_ref), rtol=1e-10)
    np.testing.assert_allclose(d.S11, s_ref, rtol=1e-10)
    assert d.Kp.shape == (0,)


@pytest.mark.parametrize("name", DESIGNS)
def test_riccati_blocks_satisfy_eq10(name: str) -> None:
    d = DESIGNS[name]()
    a, b, c = helpers.augmented_system(PLANTS[name](), d.preview_steps)
    n = d.Phi.shape[0]
    s = np.zeros_like(a)
    s[:n, :n], s[:n, n:] = d.S11, d.S12
    s[n:, :n] = d.S12.T
    gain = np.linalg.solve(b.T @ s @ b + design.CONTROL_WEIGHT, b.T @ s @ a)
    rhs = a.T @ s @ a - a.T @ s @ b @ gain + d.rho * c.T @ c  # Yong eq. (10)
    np.testing.assert_allclose(rhs[:n, :], s[:n, :], atol=1e-9 * np.abs(d.S11).max())
    np.testing.assert_allclose(gain.ravel(), np.concatenate([d.K, [0.0], d.Kp]), rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("name", DESIGNS)
def test_measured_cost_equals_riccati_prediction(name: str) -> None:
    d = DESIGNS[name](preview_steps=0)
    x0 = np.array([1.0, -0.5, 0.25, 2.0])
    x, cost = x0.copy(), 0.0
    for _ in range(COST_STEPS):
        u = -d.K @ x
        cost += d.rho * float((d.H @ x)[0]) ** 2 + design.CONTROL_WEIGHT * u**2
        x = d.Phi @ x + d.Gamma.ravel() * u
    np.testing.assert_allclose(cost, x0 @ d.S11 @ x0, rtol=1e-6)


def _preview_cost(d: design.PreviewDesign, x_p: np.ndarray, use_preview: bool) -> float:
    x, cost = np.zeros(d.Phi.shape[0]), 0.0
    for k in range(x_p.size - d.preview_steps - 1):
        window = x_p[k + 1 : k + 1 + d.preview_steps]
        u = -d.K @ x - (d.Kp @ window if use_preview else 0.0)
        cost += d.rho * (float((d.H @ x)[0]) - x_p[k]) ** 2 + design.CONTROL_WEIGHT * u**2
        x = d.Phi @ x + d.Gamma.ravel() * u
    return cost


@pytest.mark.parametrize("name", DESIGNS)
def test_preview_lowers_the_cost_of_a_known_step(name: str) -> None:
    d = DESIGNS[name]()
    x_p = np.where(np.arange(120) >= 20, 1.0, 0.0)  # 1 N step in the anticipated force error
    assert _preview_cost(d, x_p, use_preview=True) < _preview_cost(d, x_p, use_preview=False)


@pytest.mark.parametrize("name", DESIGNS)
@pytest.mark.parametrize("steps", PREVIEW_STEPS_SWEEP)
def test_closed_loop_poles_inside_unit_circle(name: str, steps: int) -> None:
    d = DESIGNS[name](preview_steps=steps)
    assert d.Kp.shape == (steps,) and np.all(np.isfinite(d.Kp))
    assert np.max(np.abs(d.closed_loop_poles)) < 1.0


def test_identified_plant_as_transfer_function_equals_default() -> None:
    num_z = plants.ARM_NUMERATOR[1:]
    arm = control.tf(num_z, plants.ARM_DENOMINATOR, plants.CONTROL_PERIOD_S)
    np.testing.assert_allclose(plants.fep_plant(G=arm).Gamma, plants.fep_plant().Gamma, rtol=1e-12)
    np.testing.assert_allclose(plants.fdp_plant(G=arm).Phi, plants.fdp_plant().Phi, rtol=1e-12)


UNSTABLE_ARM = ([0.0, 1.0], [1.0, -1.2])
BAD_PLANT_INPUTS = [
    ({"G": control.tf([1.0], [1.0, 1.0])}, "discrete-time"),
    ({"G": control.tf([1.0], [1.0, 0.5], 0.01)}, "dt = 0.028"),
    ({"G": control.tf([1.0, 0.0], [1.0, 0.5], plants.CONTROL_PERIOD_S)}, "strictly proper"),
    ({"G": UNSTABLE_ARM}, "stable"),
    ({"G": ([0.0, np.nan], [1.0, 0.5])}, "finite"),
    ({"G": (np.ones((2, 2)), [1.0, 0.5])}, "1-D"),
    ({"G": "G(z)"}, "TransferFunction or a"),
    ({"stiffness": -1.0}, "stiffness"),
]


@pytest.mark.parametrize(("kwargs", "match"), BAD_PLANT_INPUTS)
def test_bad_plant_inputs_raise(kwargs: dict[str, object], match: str) -> None:
    with pytest.raises(ValueError, match=match):
        plants.fep_plant(**kwargs)  # type: ignore[arg-type]


BAD_DESIGN_INPUTS = [
    ({"rho": 0.0}, "rho"),
    ({"rho": -3.0}, "rho"),
    ({"rho": float("nan")}, "rho"),
    ({"preview_steps": -1}, "preview_steps"),
    ({"preview_steps": 2.5}, "preview_steps"),
    ({"preview_steps": True}, "preview_steps"),
    ({"plant": "fep"}, "PlantModel"),
    ({"plant": UNSTABLE_ARM}, "stable"),
    ({"plant": ([0.0, 1.0, 2.0], [[1.0, 0.5]])}, "1-D"),
    ({"noise_ratio": 0.0}, "noise_ratio"),
]


@pytest.mark.parametrize("name", DESIGNS)
@pytest.mark.parametrize(("kwargs", "match"), BAD_DESIGN_INPUTS)
def test_bad_design_inputs_raise(name: str, kwargs: dict[str, object], match: str) -> None:
    with pytest.raises(ValueError, match=match):
        DESIGNS[name](**kwargs)  # type: ignore[arg-type]


def test_report_rejects_unknown_controller(tmp_path: pathlib.Path) -> None:
    with pytest.raises(ValueError, match=r"expected one of .*Did you mean 'fdp'"):
        design_report("fdpp", 5, tmp_path)


@pytest.mark.parametrize("controller", CONTROLLERS)
def test_report_lists_every_gain(controller: str, tmp_path: pathlib.Path) -> None:
    text = design_report(controller, 5, tmp_path)
    if controller == "standard":
        assert (tmp_path / ROOT_LOCUS_FILE).stat().st_size > 0
        assert "gain margin" in text and "phase margin" in text and "Tustin" in text
        return
    d = DESIGNS[controller]()
    for key, values in {"K": d.K, "Kp": d.Kp, "L": d.L}.items():
        for i, v in enumerate(values):
            assert f"{key}[{i}]" in text and f"{v:.6g}" in text
            assert f"{APPENDIX_A[controller][key][i]:.6g}" in text
