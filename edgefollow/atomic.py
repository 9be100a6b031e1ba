"""Atomic file output: every result file (CSV, YAML, Markdown, PNG, GIF, JSON) is written through here.

A writer never writes to the final path. It writes to a temporary file in the same folder (same file
system, so that the rename is atomic), the data are flushed and ``fsync``-ed, and ``os.replace`` puts
the file in place; the folder is then ``fsync``-ed so that the rename itself survives a crash. If the
writer raises (or the process is interrupted, Ctrl-C included), the temporary file is removed and the
previous file, if any, is left untouched: a reader sees the old file or the new one, never a part.

Usage::

    write_text(path, text)                       # text files (CSV, YAML, Markdown, JSON)
    with atomic_path(path) as temp:               # writers that take a path (matplotlib, Pillow, SB3)
        fig.savefig(temp)                         # the temporary name keeps the suffix (format inference)

:func:`append_line` is the one non-atomic writer: it appends a complete line to a log and fsyncs it
(the jobs cache of ``edgefollow evaluate``); readers skip a last line cut by a crash.
"""

from __future__ import annotations

import contextlib
import json
import os
import pathlib
import tempfile
from collections.abc import Iterator
from typing import Any

#: Permissions of written files before the umask (rw for everyone, as ``open`` would create them).
FILE_MODE = 0o666


@contextlib.contextmanager
def atomic_path(path: pathlib.Path | str) -> Iterator[pathlib.Path]:
    """Yield a temporary path beside ``path``; on a clean exit, fsync it and move it onto ``path``.

    Args:
        path: The final file. Its folder is created if needed.

    Yields:
        A path in the same folder ending in ``path``'s suffix (``.name.XXXX.tmp.png``), created empty;
        the body writes the whole file there.

    Raises:
        Whatever the body raises; the temporary file is then removed and ``path`` is unchanged.
    """
    final = pathlib.Path(path)
    final.parent.mkdir(parents=True, exist_ok=True)
    fd, name = tempfile.mkstemp(prefix=f".{final.name}.", suffix=f".tmp{final.suffix}", dir=final.parent)
    os.close(fd)
    temp = pathlib.Path(name)
    try:
        os.chmod(temp, FILE_MODE & ~_umask())  # mkstemp creates 0600; give the file the usual mode
        yield temp
        _fsync_file(temp)
        os.replace(temp, final)
    except BaseException:
        temp.unlink(missing_ok=True)
        raise
    _fsync_folder(final.parent)


def write_text(path: pathlib.Path | str, text: str) -> pathlib.Path:
    """Write ``text`` (UTF-8, newlines as given) to ``path`` atomically; return the path."""
    with atomic_path(path) as temp, temp.open("w", encoding="utf-8", newline="") as handle:
        handle.write(text)
    return pathlib.Path(path)


def write_bytes(path: pathlib.Path | str, data: bytes) -> pathlib.Path:
    """Write ``data`` to ``path`` atomically; return the path."""
    with atomic_path(path) as temp:
        temp.write_bytes(data)
    return pathlib.Path(path)


def write_json(path: pathlib.Path | str, data: Any) -> pathlib.Path:
    """Write ``data`` as indented JSON (with a final newline) to ``path`` atomically; return the path."""
    return write_text(path, json.dumps(data, indent=2) + "\n")


def append_line(path: pathlib.Path | str, line: str) -> None:
    """Append ``line`` (no newline inside) and a newline to ``path``, flushed and fsync-ed.

    Raises:
        ValueError: ``line`` contains a newline (it would read back as two records).
    """
    if "\n" in line:
        raise ValueError(f"line: expected a single line without newlines, got {len(line.splitlines())} lines")
    target = pathlib.Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    with target.open("a", encoding="utf-8") as handle:
        handle.write(line + "\n")
        handle.flush()
        os.fsync(handle.fileno())


def _fsync_file(path: pathlib.Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _fsync_folder(folder: pathlib.Path) -> None:
    """Persist the rename; folders cannot be opened for fsync on every platform (Windows), so best effort."""
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask
