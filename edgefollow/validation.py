"""Small checks shared by every layer's argument validation (envs, baselines, agents, evaluation)."""

from __future__ import annotations

import difflib
import math
from collections.abc import Sequence
from typing import Any


def is_number(value: Any) -> bool:
    """A finite real number (int or float, not bool)."""
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)


def suggest(name: str, options: Sequence[str]) -> str:
    """A " Did you mean ...?" suffix for an unknown name (empty if nothing is close); case is ignored."""
    folded = {option.lower(): option for option in reversed(list(options))}  # the first of equal foldings
    close = difflib.get_close_matches(str(name).lower(), list(folded), n=1)
    return f" Did you mean {folded[close[0]]!r}?" if close else ""
