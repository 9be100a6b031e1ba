"""edgefollow: force-controlled edge-following benchmark (Yong; Kazerooni).

Importing the package registers the Gymnasium ids ``EdgeFollow/{Straight,Step,Curved,Random}-v0``.
"""

from pathlib import Path as _Path


def _checkout_path() -> list[str] | None:
    """``__path__`` for a source checkout: this folder and the repository root, or None if installed.

    pyproject's ``package-dir`` maps the subpackages to folders beside this one (``edgefollow.envs``
    -> ``envs/``, ...). The editable install links this package from a folder of its own (setuptools'
    strict mode: a lenient install's import hook loses to a clone folder named ``edgefollow`` in the
    working directory, which Python imports as an empty namespace package). Searching the real
    folders makes every subpackage and every module added since the install importable, also when
    this package is imported from the checkout itself (Python started in the repository root).
    """
    here = _Path(__file__).resolve().parent
    root = here.parent
    if (here / "envs").is_dir() or not (root / "pyproject.toml").is_file() or not (root / "envs").is_dir():
        return None  # a regular install: the subpackages are inside this folder
    return [str(here), str(root)]


__path__ = _checkout_path() or __path__

from edgefollow.envs import ENV_IDS, PAPER_TASKS, TASK_IDS  # noqa: E402  (needs __path__)

__version__ = "0.1.0"
__all__ = ["ENV_IDS", "PAPER_TASKS", "TASK_IDS", "__version__"]
