"""The sysid command's printed models: each sign printed once."""

import matplotlib

matplotlib.use("Agg")


# --------------------------------------------------------------------------- sysid printing


def test_sysid_prints_each_sign_once(monkeypatch, capsys, tmp_path):
    import argparse
    from types import SimpleNamespace

    from edgefollow.envs import commands as envs_commands

    identified = SimpleNamespace(
        paper_form=(0.003343, 20.7, -0.4, (0.281, 0.0349, -0.0058)), max_gain_error_db=0.1, max_phase_error_deg=0.2
    )
    monkeypatch.setattr(envs_commands, "identify", lambda backend, samples, seed: identified)
    monkeypatch.setattr(envs_commands, "bode_figure", lambda identified, path: None)
    args = argparse.Namespace(backend="model", samples=500, seed=0, out=tmp_path)
    assert envs_commands.run_sysid(args) == 0
    out = capsys.readouterr().out
    assert "- -" not in out and "+ -" not in out
    assert "(z^-1 + 20.7000 z^-2 - 0.4000 z^-3) / (1 - 0.2810 z^-1 - 0.0349 z^-2 + 0.0058 z^-3)" in out
    assert "(1 - 0.2810 z^-1 - 0.0349 z^-2 - 0.0863 z^-3)" in out  # eq. (15) as Yong prints it
