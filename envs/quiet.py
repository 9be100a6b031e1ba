"""Silence what native code prints straight to the process's stdout/stderr (PyBullet's banners)."""

from __future__ import annotations

import contextlib
import ctypes
import os
import sys
from collections.abc import Iterator

#: The C library, for flushing its stdio buffers (None where it cannot be loaded, e.g. not on POSIX).
try:
    _LIBC: ctypes.CDLL | None = ctypes.CDLL(None)
except (OSError, TypeError):  # pragma: no cover - platform dependent
    _LIBC = None


def _flush_native() -> None:
    if _LIBC is not None:
        _LIBC.fflush(None)


@contextlib.contextmanager
def quiet_native_output() -> Iterator[None]:
    """Send file descriptors 1 and 2 to the null device for the block (PyBullet's C ``printf`` banners).

    Python's own streams are flushed first and C's stdio buffers before restoring, so nothing printed
    before or after the block is lost or reordered; an exception in the block is still raised (and printed
    by Python, after the restore). Where a stream has no real descriptor (e.g. captured in a test), it
    is left alone.
    """
    saved: list[tuple[int, int]] = []
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        for stream in (sys.stdout, sys.stderr):
            try:
                fd = stream.fileno()
                stream.flush()
            except (AttributeError, OSError, ValueError):
                continue
            if fd in (1, 2) and all(fd != f for f, _ in saved):
                _flush_native()
                saved.append((fd, os.dup(fd)))
                os.dup2(devnull, fd)
        yield
    finally:
        _flush_native()
        for fd, copy in saved:
            os.dup2(copy, fd)
            os.close(copy)
        os.close(devnull)
