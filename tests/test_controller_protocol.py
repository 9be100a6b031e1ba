"""A controller that breaks the policy protocol gets one line naming it, what it returned and what is expected."""

import pathlib
import re

import numpy as np
import pytest
from edgefollow.evaluation.protocol import ControllerError, checked_actions

from edgefollow.cli import main

USER_MODULE = '''
import numpy as np


class Returns:
    """predict returns ``value(rows)``; ``acts_on_batches`` opts in to the batched runner."""

    def __init__(self, value, batched=False):
        self.value, self.acts_on_batches = value, batched

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        return self.value(len(np.atleast_2d(observation)))


def only_action(env):
    return Returns(lambda n: np.zeros(1, dtype=np.float32))


def nan(env):
    return Returns(lambda n: (np.full(1, np.nan, dtype=np.float32), None))


def nan_batched(env):
    return Returns(lambda n: (np.full((n, 1), np.nan, dtype=np.float32), None), batched=True)


def too_many(env):
    return Returns(lambda n: (np.zeros(3, dtype=np.float32), None))
'''


@pytest.fixture
def user_folder(tmp_path: pathlib.Path, monkeypatch: pytest.MonkeyPatch) -> pathlib.Path:
    (tmp_path / "user_controllers.py").write_text(USER_MODULE)
    (tmp_path / "broken_controllers.py").write_text("def factory(env)\n    return None\n")
    monkeypatch.chdir(tmp_path)
    return tmp_path


@pytest.mark.parametrize(
    "spec, message",
    [
        ("user_controllers:only_action", r"'user_controllers:only_action': predict returned an array of shape \(1,\) "
         r"\(float32\); expected the pair \(actions, state\)"),
        ("user_controllers:nan", r"'user_controllers:nan': predict returned a non-finite action \(nan\)"),
        ("user_controllers:nan_batched", r"'user_controllers:nan_batched': predict returned a non-finite action"),
        ("user_controllers:too_many", r"'user_controllers:too_many': predict returned actions of shape \(3,\); "
         r"expected \(1,\)"),
        ("broken_controllers:factory", r"'broken_controllers:factory': module 'broken_controllers' does not compile: "
         r"expected ':' at .*broken_controllers.py:1"),
    ],
)  # fmt: skip
def test_evaluate_names_the_controller_that_breaks_the_protocol(user_folder, capsys, spec, message) -> None:
    argv = ["evaluate", "--controllers", spec, "--tasks", "straight", "--backend", "model", "--seeds", "0"]
    code = main([*argv, "--out", str(user_folder / "out"), "--skip-figures", "--no-progress"])
    err = capsys.readouterr().err
    assert code in (1, 2) and "Traceback" not in err
    (line,) = [line for line in err.splitlines() if line.startswith("edgefollow evaluate:")]
    assert re.search(message, line), line


@pytest.mark.parametrize(
    "returned, rows, message",
    [
        (np.zeros(1), None, r"an array of shape \(1,\) \(float64\); expected the pair"),
        ((np.zeros((2, 1)), None), 3, r"actions of shape \(2, 1\); expected \(3, 1\)"),
        ((np.array([np.inf]), None), None, r"a non-finite action \(inf\)"),
        (("left", None), None, r"actions str 'left'; expected numbers"),
        ((np.zeros(1), None, None), None, r"a tuple of 3 items"),
    ],
)
def test_checked_actions_refuses_what_breaks_the_protocol(returned, rows, message) -> None:
    with pytest.raises(ControllerError, match=r"^controller 'mine': predict returned " + message):
        checked_actions("mine", returned, rows)


def test_checked_actions_passes_a_valid_result_through_unchanged() -> None:
    actions = np.array([[0.5], [-1.0]], dtype=np.float32)
    assert checked_actions("mine", (actions, None), 2) is actions


def test_a_missing_seed_of_a_zoo_agent_names_the_seeds_it_has(tmp_path, capsys) -> None:
    argv = ["evaluate", "--controllers", "ppo@9", "--tasks", "straight", "--backend", "model"]
    assert main([*argv, "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "the zoo has seeds (0, 1, 2, 3, 4) of 'ppo'" in err and "not seed 9" in err and "fep_nopreview" not in err


def test_a_file_that_is_not_a_zip_is_refused_once(tmp_path, capsys) -> None:
    model = tmp_path / "model.zip"
    model.write_bytes(b"not a zip archive")
    argv = ["evaluate", "--controllers", str(model), "--tasks", "straight", "--backend", "model"]
    assert main([*argv, "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.count("not a zip archive") == 1 and "wasn't a zip-file" not in err


def test_train_names_an_unknown_backend_with_a_suggestion(tmp_path, capsys) -> None:
    config = pathlib.Path(__file__).resolve().parents[1] / "configs" / "agents" / "ppo.yaml"
    assert main(["train", "--config", str(config), "env_kwargs.backend=bulet", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "env_kwargs.backend: unknown backend 'bulet'" in err and "Did you mean 'pybullet'?" in err
    assert "GB" not in err  # not the vec_env memory estimate of a PyBullet run
