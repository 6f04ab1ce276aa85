"""Atomic output files: a file appears complete under its name, or not at all.

Every file pinadapt writes (summary.json, timeseries.npz, figures, sweep files,
recordings, bench reports, fitted weights) goes through :func:`atomic_file`:

1. a temporary file with a unique, unpredictable name is created in the
   destination directory by :func:`tempfile.mkstemp` (``O_CREAT | O_EXCL``:
   it never opens an existing file or follows a symlink planted there);
2. the content is written, flushed and ``fsync``-ed;
3. ``os.replace`` renames it onto the destination (atomic on POSIX; a
   symlink at the destination is replaced, its target is never written).

On any error (an exception, Ctrl-C) the temporary file is removed, so no
``.part`` file is left behind. A kill -9 between steps 1 and 3 can leave one
hidden ``.NAME.*.part`` file in the directory, never a damaged ``NAME``.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import tempfile
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import IO, Any

import numpy as np

from pinadapt.errors import OutputLockedError, OutputPathError

__all__ = [
    "atomic_file",
    "atomic_write_text",
    "check_writable_dir",
    "exclusive_lock",
    "fsync_dir",
    "json_text",
    "strict_json",
]


@contextlib.contextmanager
def atomic_file(
    path: str | Path, mode: str = "wb", *, encoding: str | None = None, newline: str | None = None
) -> Iterator[IO[Any]]:
    """Open a fresh temporary file beside ``path``; on a clean exit fsync it and rename it onto ``path``.

    Args:
        path: the destination file; its directory must exist.
        mode: ``"wb"`` (binary) or ``"w"`` (text, with ``encoding`` and ``newline``).
    """
    if mode not in ("w", "wb"):
        raise ValueError(f"atomic_file: mode must be 'w' or 'wb', got {mode!r}")
    dest = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{dest.name}.", suffix=".part", dir=dest.parent or Path("."))
    try:
        if mode == "w":
            fh: IO[Any] = os.fdopen(fd, mode, encoding=encoding or "utf-8", newline=newline)
        else:
            fh = os.fdopen(fd, mode)
        with fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, 0o644 & ~_umask())
        os.replace(tmp, dest)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise
    fsync_dir(dest.parent)


def atomic_write_text(path: str | Path, text: str, *, encoding: str = "utf-8") -> Path:
    """Write ``text`` to ``path`` atomically (:func:`atomic_file`); returns the path."""
    with atomic_file(path, "w", encoding=encoding, newline="") as fh:
        fh.write(text)
    return Path(path)


def atomic_write_bytes(path: str | Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically (:func:`atomic_file`); returns the path."""
    with atomic_file(path, "wb") as fh:
        fh.write(data)
    return Path(path)


def fsync_dir(directory: str | Path) -> None:
    """fsync a directory so that a rename in it survives a power cut (best effort)."""
    with contextlib.suppress(OSError):
        fd = os.open(directory or ".", os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


def check_writable_dir(path: str | Path, what: str) -> Path:
    """The directory ``path`` exists (or its nearest existing parent is a directory) and can be written.

    Checked before any work, so that a bad ``--out`` fails at once, not after the run.

    Raises:
        OutputPathError: the path is an existing directory where a file is meant
            (``what`` ends in "file"), its parent is a file, or it is not writable.
    """
    p = Path(path).expanduser()
    base = p.absolute()
    if what.endswith("file"):  # a file to (over)write: its directory is what must be writable
        if base.is_dir():
            raise OutputPathError(f"{what} {str(path)!r} is a directory; expected a file name")
        base = base.parent
    while not base.exists():
        base = base.parent
    if not base.is_dir():
        raise OutputPathError(f"{what} {str(path)!r}: {str(base)!r} is not a directory")
    if not os.access(base, os.W_OK | os.X_OK):
        raise OutputPathError(f"{what} {str(path)!r}: the directory {str(base)!r} is not writable")
    return p


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def strict_json(value: Any) -> Any:
    """``value`` with every NaN and ±inf as None (JSON null) and numpy values as Python ones.

    Bare ``NaN`` is not JSON: strict parsers (jq, JavaScript's JSON.parse,
    Python's ``json.loads(..., parse_constant=...)``) refuse it. Every JSON
    pinadapt writes or prints goes through this, so a number that does not
    exist (a run that ended before its window) is ``null``.
    """
    if isinstance(value, bool) or value is None or isinstance(value, (str, int)):
        return value
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, np.ndarray):
        return strict_json(value.tolist())
    if isinstance(value, np.generic):
        return strict_json(value.item())
    if isinstance(value, Mapping):
        return {str(k) if not isinstance(k, (str, int, float, bool)) else k: strict_json(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [strict_json(v) for v in value]
    return value


def json_text(value: Any, *, indent: int | None = 2, sort_keys: bool = False) -> str:
    """Strict JSON text of ``value`` (:func:`strict_json`; other objects as ``str``), no trailing newline."""
    return json.dumps(strict_json(value), indent=indent, default=_default, allow_nan=False, sort_keys=sort_keys)


def _default(value: Any) -> Any:
    converted = strict_json(value)
    return str(value) if converted is value else converted


@contextlib.contextmanager
def exclusive_lock(path: str | Path, what: str) -> Iterator[Path]:
    """Hold an exclusive, non-blocking ``flock`` on the sibling lock file ``.NAME.lock`` of ``path``.

    One writer per output: a second process that asks for the same lock while
    the first holds it gets :class:`~pinadapt.errors.OutputLockedError` at
    once (it never waits and never touches the output). The lock goes with
    the process (also on kill -9); the empty lock file stays (removing it
    would race with a process that has just opened it).
    """
    import fcntl

    dest = Path(path)
    lock = dest.with_name(f".{dest.name}.lock")
    fd = os.open(lock, os.O_RDWR | os.O_CREAT | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_CLOEXEC", 0), 0o644)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise OutputLockedError(
                f"{what} {str(dest)!r} is being written by another process (it holds the lock {str(lock)!r}); "
                "wait for it to finish, or stop it first"
            ) from None
        yield lock
    finally:
        os.close(fd)
