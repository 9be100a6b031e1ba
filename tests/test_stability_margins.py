"""Stability margins and verdicts of the stability command, on both sides of each limit."""

import re

import matplotlib
import pytest

matplotlib.use("Agg")


# --------------------------------------------------------------------------- stability margins


def _stability_numbers(text):
    gm = float(re.search(r"gain margin ([0-9.]+)", text).group(1))
    limit = float(re.search(r"stable up to E = ([0-9.e+]+)", text).group(1))
    return gm, limit, "-> stable" in text


@pytest.mark.parametrize("name", ["standard", "fep", "fdp", "compliance"])
@pytest.mark.parametrize("factor", [0.25, 0.9, 1.1, 6.0])
def test_stability_margin_and_verdict_agree_on_both_sides_of_the_limit(name, factor):
    from edgefollow.baselines.commands import stability_report

    nominal_gm, limit, _ = _stability_numbers(stability_report(name, 13850.0))
    stiffness = factor * limit
    gm, same_limit, stable = _stability_numbers(stability_report(name, stiffness))
    assert same_limit == pytest.approx(limit, rel=1e-5)
    assert gm == pytest.approx(1.0 / factor, rel=1e-3)
    assert stable is (factor < 1.0) and (gm > 1.0) is stable
    assert nominal_gm == pytest.approx(limit / 13850.0, rel=1e-3)


def test_fdp_at_80000_n_m_is_unstable_with_its_real_limit():
    from edgefollow.baselines.commands import stability_report

    text = stability_report("fdp", 80000.0)
    gm, limit, stable = _stability_numbers(text)
    assert not stable and "UNSTABLE" in text and "phase margin: none" in text
    assert limit == pytest.approx(30501, abs=1.0) and gm == pytest.approx(30501 / 80000, rel=1e-3)


def test_stability_accepts_compliance_and_gives_the_readme_limits():
    import argparse

    from edgefollow.baselines import commands as baseline_commands

    parser = argparse.ArgumentParser()
    baseline_commands.register(parser.add_subparsers())
    args = parser.parse_args(["stability", "--controller", "compliance"])
    text = baseline_commands.stability_report(args.controller, 13850.0)
    _, limit, stable = _stability_numbers(text)
    assert stable and limit == pytest.approx(17760, rel=1e-3)  # docs/results.md: 17,760 N/m exact
    assert float(re.search(r"up to E = ([0-9.]+) N/m \(sufficient", text).group(1)) == pytest.approx(17310, rel=1e-3)
