"""edgefollow: force-controlled edge-following benchmark (Yong; Kazerooni).

Importing the package registers the Gymnasium ids ``EdgeFollow/{Straight,Step,Curved,Random,Test}-v0``.
"""

import importlib.abc as _abc
import importlib.machinery as _machinery
import importlib.util as _util
import sys as _sys
from pathlib import Path as _Path

#: The subpackages whose folders lie beside this one in a checkout (pyproject's ``package-dir``; ``configs``
#: holds only the YAML configs, as package data).
_SUBPACKAGES = ("envs", "baselines", "agents", "evaluation", "configs")


class _CheckoutFinder(_abc.MetaPathFinder):
    """Finds ``edgefollow.<subpackage>`` in the checkout's own folders, and nothing else there.

    pyproject's ``package-dir`` maps the subpackages to folders beside this one (``edgefollow.envs``
    -> ``envs/``, ...). The editable install links this package from a folder of its own (setuptools'
    strict mode, ``setup.cfg``: a lenient install's import hook loses to a clone folder named
    ``edgefollow`` in the working directory, which Python imports as an empty namespace package).
    Finding the subpackages in the real folders makes every module added since the install
    importable, also when this package is imported from the checkout itself (Python started in the
    repository root); the repository's other folders (tests, benchmarks, docs) stay outside the package.
    """

    def __init__(self, root: _Path) -> None:
        self.root = root

    def find_spec(self, fullname: str, path: object = None, target: object = None) -> _machinery.ModuleSpec | None:
        """The spec of a mapped subpackage from the checkout, or None (every other name is not ours)."""
        package, _, name = fullname.partition(".")
        if package != __name__ or name not in _SUBPACKAGES:
            return None
        folder = self.root / name
        return _util.spec_from_file_location(fullname, folder / "__init__.py", submodule_search_locations=[str(folder)])


def _checkout_root() -> _Path | None:
    """The repository root of a source checkout, or None if this package is installed with its subpackages."""
    here = _Path(__file__).resolve().parent
    root = here.parent
    if (here / "envs").is_dir() or not (root / "pyproject.toml").is_file() or not (root / "envs").is_dir():
        return None  # a regular install: the subpackages are inside this folder
    return root


_root = _checkout_root()
if _root is not None and not any(isinstance(finder, _CheckoutFinder) for finder in _sys.meta_path):
    _sys.meta_path.insert(0, _CheckoutFinder(_root))

from edgefollow.envs import ENV_IDS, PAPER_TASKS, TASK_IDS  # noqa: E402  (needs the finder)

__version__ = "0.1.0"
__all__ = ["ENV_IDS", "PAPER_TASKS", "TASK_IDS", "__version__"]
