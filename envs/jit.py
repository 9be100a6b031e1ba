"""``njit``: numba's compiler as the kernels use it, cached on disk, in memory if the disk cache is unusable.

numba compiles a kernel at its first call and, with ``cache=True``, stores the machine code in
``NUMBA_CACHE_DIR`` (if set) or in ``__pycache__`` beside the source, so later processes load it in
milliseconds. If the folder numba is pointed to cannot be written (or numba finds no cache folder at all),
the kernels are compiled in memory in every process instead: one warning says so, nothing fails.
No ``fastmath`` anywhere: the kernels must reproduce the Python arithmetic bit for bit.
"""

from __future__ import annotations

import os
import tempfile
import warnings
from collections.abc import Callable
from typing import Any, TypeVar, cast

import numba

F = TypeVar("F", bound=Callable[..., Any])

#: Whether kernels are cached on disk (None: not decided yet); decided once per process.
_disk_cache: bool | None = None

# numba's own thread pool for the prange loops, unless NUMBA_THREADING_LAYER chooses: its idle threads
# wait on a lock, where OpenMP's spin. On this shared 2-core machine, under load, OpenMP made the batched
# step (1,024 envs, 2 threads) 8x slower (27.8 ms against 3.3 ms with one thread); numba's pool: 3.6 ms.
if "NUMBA_THREADING_LAYER" not in os.environ:
    vars(numba.config)["THREADING_LAYER"] = "workqueue"  # (numba reads it when it starts its threads)


def _warn_in_memory(reason: str) -> None:
    global _disk_cache
    if _disk_cache is not False:
        warnings.warn(
            f"numba's disk cache is unusable ({reason}); the edgefollow kernels are compiled in memory in this "
            "process (a few seconds at the first step). Point NUMBA_CACHE_DIR to a writable folder to cache them.",
            RuntimeWarning,
            stacklevel=3,
        )
    _disk_cache = False


def _writable(folder: str) -> bool:
    try:
        os.makedirs(folder, exist_ok=True)
        with tempfile.TemporaryFile(dir=folder):
            return True
    except OSError:
        return False


def njit(func: F) -> F:
    """``numba.njit(cache=True)(func)``, or ``numba.njit(func)`` with one warning if caching is impossible."""
    return _compile(func, parallel=False)


def njit_parallel(func: F) -> F:
    """:func:`njit` with ``parallel=True``: its ``numba.prange`` loops run on ``numba.get_num_threads()`` threads."""
    return _compile(func, parallel=True)


def _compile(func: F, parallel: bool) -> F:
    global _disk_cache
    if _disk_cache is None:
        folder = os.environ.get("NUMBA_CACHE_DIR")
        if folder and not _writable(folder):
            _warn_in_memory(f"NUMBA_CACHE_DIR={folder!r} cannot be written")
        else:
            _disk_cache = True
    if _disk_cache:
        try:
            return cast(F, numba.njit(cache=True, parallel=parallel)(func))
        except RuntimeError as error:  # numba: "cannot cache function ...: no locator available"
            _warn_in_memory(str(error))
    return cast(F, numba.njit(parallel=parallel)(func))
