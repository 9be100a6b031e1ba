import pytest
from PIL import Image

from edgefollow.cli import main


@pytest.mark.parametrize("backend", ["model", pytest.param("pybullet", marks=pytest.mark.slow)])
def test_render_gif(tmp_path, backend, capsys):
    out = tmp_path / "run.gif"
    args = [
        "render",
        "--controller",
        "standard",
        "--task",
        "straight",
        "--backend",
        backend,
        "--speed",
        "0.03",
        "--out",
        str(out),
    ]
    assert main(args) == 0
    assert "success" in capsys.readouterr().out
    with Image.open(out) as gif:
        assert gif.n_frames > 3


def test_render_unknown_controller(tmp_path, capsys):
    out = tmp_path / "x.gif"
    assert main(["render", "--controller", "fepp", "--backend", "model", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "controller: expected one of" in err and "Did you mean 'fep'" in err
    assert not out.exists()
