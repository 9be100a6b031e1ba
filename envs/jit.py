"""``njit``: numba's compiler as the kernels use it, cached on disk, in memory if the disk cache is unusable.

numba compiles a kernel at its first call and, with ``cache=True``, stores the machine code in
``NUMBA_CACHE_DIR`` (if set) or in ``__pycache__`` beside the source, so later processes load it in
milliseconds. If the folder numba is pointed to cannot be written (or numba finds no cache folder at all),
the kernels are compiled in memory in every process instead: one warning says so, nothing fails.
A cached kernel is valid for the exact sources of ``edgefollow.envs`` it was compiled from (numba itself
checks only the kernel's own file; see :func:`_stamp_with_sources`).
No ``fastmath`` anywhere: the kernels must reproduce the Python arithmetic bit for bit.
"""

from __future__ import annotations

import hashlib
import os
import pathlib
import tempfile
import warnings
from collections.abc import Callable
from typing import Any, TypeVar, cast

import numba

F = TypeVar("F", bound=Callable[..., Any])

#: Whether kernels are cached on disk (None: not decided yet); decided once per process.
_disk_cache: bool | None = None
#: The digest of the kernel sources every cached kernel is stamped with (:func:`_stamp_with_sources`).
_digest: str | None = None

# numba's own thread pool for the prange loops, unless NUMBA_THREADING_LAYER chooses: its idle threads
# wait on a lock, where OpenMP's spin, and spinning threads slow the batched step down badly on a loaded
# machine whose cores are shared (docs/performance.md#design-measurements-behind-the-code).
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
            dispatcher = numba.njit(cache=True, parallel=parallel)(func)
        except RuntimeError as error:  # numba: "cannot cache function ...: no locator available"
            _warn_in_memory(str(error))
        else:
            _stamp_with_sources(dispatcher)
            return cast(F, dispatcher)
    return cast(F, numba.njit(parallel=parallel)(func))


def _sources_digest() -> str:
    """The sha256 of every module of ``edgefollow.envs`` (the kernels, and the constants they compile in)."""
    digest = hashlib.sha256()
    for path in sorted(pathlib.Path(__file__).parent.glob("*.py")):
        digest.update(path.name.encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()


def _stamp_with_sources(dispatcher: Any) -> None:
    """Key a kernel's disk cache on :func:`_sources_digest`, not on its own file's modification time.

    numba checks a cached kernel against its own source file only, and compiles the kernels it calls into it.
    A kernel in one file calling one in another (``step_kernel.py`` -> ``kernels.py``) would keep running
    the callee's old machine code after the callee's file changed: a stale cached step kernel once wrote
    past a scratch array that had shrunk and crashed the process. With every module's source in the
    stamp, any change to the package's kernel sources recompiles every kernel once.
    """
    global _digest
    if _digest is None:
        _digest = _sources_digest()
    cache_file = dispatcher._cache._cache_file  # numba.core.caching.IndexDataCacheFile (numba >= 0.49)
    cache_file._source_stamp = ("edgefollow", _digest)


def machine_code(kernel: Callable, *example: object) -> Callable:
    """``kernel`` compiled (or loaded from the disk cache) for the types of ``example``, as its machine-code entry.

    The entry skips numba's per-call type dispatch, a large part of a short kernel's call, and more with
    nested tuples when the caches are cold, as after a period's physics
    (docs/performance.md#design-measurements-behind-the-code). It converts each argument to the example's
    type but checks neither array ranks and dtypes nor tuple lengths (a shorter tuple is read past its end),
    so callers must pass arguments of the example's types and shapes; the example values only give the types
    (nothing is run). Where numba offers no such entry (a plain
    Python function), the callable itself.
    """
    compile_for = getattr(kernel, "compile", None)
    if compile_for is None:
        return kernel
    signature = tuple(map(numba.typeof, example))
    compile_for(signature)
    overload = kernel.overloads.get(signature)  # type: ignore[attr-defined]
    return getattr(overload, "entry_point", kernel)
