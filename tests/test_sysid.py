import numpy as np
import pytest
from edgefollow.baselines.design import design_fep
from edgefollow.envs.backends import ModelBackend
from edgefollow.envs.loop import CONTROL_PERIOD_S
from edgefollow.envs.sysid import compare_with_eq15, eq15, fit_arx, identify

from edgefollow.cli import main


def test_identification_on_the_model_backend_recovers_eq15():
    identified = identify(ModelBackend(CONTROL_PERIOD_S), samples=400, seed=1)
    num, den = eq15()
    np.testing.assert_allclose(identified.num, num, rtol=1e-8, atol=1e-12)
    np.testing.assert_allclose(identified.den, den, rtol=1e-8, atol=1e-12)
    assert identified.max_gain_error_db < 1e-6 and identified.max_phase_error_deg < 1e-6


def test_fit_arx_on_a_known_system_with_noise():
    rng = np.random.default_rng(0)
    num, den = eq15()
    u = rng.choice([-1.0, 1.0], size=5000) * 1e-3
    y = np.zeros_like(u)
    for k in range(len(u)):  # y[k] = p(k+1)
        y[k] = sum(-den[i] * y[k - i] for i in range(1, 4) if k - i >= 0) + sum(
            num[j + 1] * u[k - j] for j in range(3) if k - j >= 0
        )
    fitted = fit_arx(u, y + rng.normal(0, 1e-9, size=y.shape))
    gain_db, phase_deg = compare_with_eq15(*fitted)
    assert gain_db < 0.01 and phase_deg < 0.1


def test_a_detuned_model_shows_its_error():
    num, den = eq15()
    gain_db, _ = compare_with_eq15(num * 1.12, den)
    assert gain_db == pytest.approx(20 * np.log10(1.12), rel=1e-9)


def test_design_from_the_identified_model():
    identified = identify(ModelBackend(CONTROL_PERIOD_S), samples=400)
    design = design_fep(plant=(identified.num, identified.den))
    reference = design_fep()
    np.testing.assert_allclose(design.K, reference.K, rtol=1e-6)


def test_sysid_cli(tmp_path, capsys):
    assert main(["sysid", "--backend", "model", "--samples", "300", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "0.003343 (z^-1 + 20.6890 z^-2 + 157.1410 z^-3)" in out
    assert (tmp_path / "bode_model.png").stat().st_size > 1000


def test_sysid_cli_writes_a_png_path_as_the_plot(tmp_path, capsys):
    out = tmp_path / "plots" / "arm.png"
    assert main(["sysid", "--backend", "model", "--samples", "300", "--out", str(out)]) == 0
    assert out.is_file() and out.stat().st_size > 1000


def test_bad_samples():
    with pytest.raises(ValueError, match="samples"):
        identify(ModelBackend(CONTROL_PERIOD_S), samples=5)
