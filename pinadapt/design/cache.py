"""The design cache: a design made once is read back the next time the same question is asked.

:func:`pinadapt.setup` spends most of its time on the offline design (the bounds, the ψ
least-squares fits, the conditioned design in z): 5-50 s of CPU for an arm, the same
every time for the same model and arguments. It keeps each result in memory for the
process and, here, on disk, keyed by

* the question: the model's content (the URDF file's or string's sha256, the locked
  joints, gravity, every body's mass), the trajectory, the design kind, the bound, the
  networks' kind, the overrides, the rate and the bound rule;
* the code that answers it: the sha256 of every source file of :mod:`pinadapt.design`,
  :mod:`pinadapt.plant`, :mod:`pinadapt.control` and :mod:`pinadapt.trajectories`
  (a changed design routine never reads an old answer), and :data:`CACHE_VERSION`.

Where: ``$PINADAPT_CACHE_DIR``, else ``$XDG_CACHE_HOME/pinadapt/designs``, else
``~/.cache/pinadapt/designs``. Off: ``PINADAPT_NO_CACHE=1`` or ``--no-cache``
(:func:`set_enabled`). A file that cannot be read is a miss, a directory that cannot be
written is skipped: the cache never makes a design fail. Files are written atomically.
"""

from __future__ import annotations

import hashlib
import os
import pickle
from functools import lru_cache
from pathlib import Path
from typing import Any

__all__ = ["CACHE_VERSION", "cache_dir", "enabled", "load", "set_enabled", "store"]

#: Bumped when the cached objects change shape.
CACHE_VERSION = 2

_ENABLED = [True]


def set_enabled(on: bool) -> None:
    """Turn the disk cache on or off for this process (``--no-cache``)."""
    _ENABLED[0] = bool(on)


def enabled() -> bool:
    """True unless ``PINADAPT_NO_CACHE`` is set (to anything but 0/empty) or :func:`set_enabled` (False)."""
    flag = os.environ.get("PINADAPT_NO_CACHE", "")
    return _ENABLED[0] and flag in ("", "0")


def cache_dir() -> Path:
    """The cache's directory (module docstring)."""
    env = os.environ.get("PINADAPT_CACHE_DIR")
    if env:
        return Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "pinadapt" / "designs"


@lru_cache(maxsize=1)
def code_digest() -> str:
    """sha256 of the source files whose code makes a design (module docstring)."""
    root = Path(__file__).resolve().parent.parent
    h = hashlib.sha256(str(CACHE_VERSION).encode())
    for sub in ("design", "plant", "control", "trajectories"):
        for path in sorted((root / sub).glob("*.py")):
            h.update(path.name.encode())
            h.update(path.read_bytes())
    return h.hexdigest()


def _path(key: Any) -> Path:
    digest = hashlib.sha256((repr(key) + code_digest()).encode()).hexdigest()
    return cache_dir() / f"{digest}.pkl"


def load(key: Any) -> Any:
    """The object stored for ``key``, or None (a miss, the cache off, or an unreadable file)."""
    if key is None or not enabled():
        return None
    try:
        with open(_path(key), "rb") as fh:
            return pickle.load(fh)
    except Exception:  # any unreadable entry is a miss, never an error
        return None


def store(key: Any, value: Any) -> bool:
    """Store ``value`` for ``key``; False when the cache is off or cannot be written."""
    if key is None or not enabled():
        return False
    try:
        from pinadapt._atomic import atomic_write_bytes

        path = _path(key)
        path.parent.mkdir(parents=True, exist_ok=True)
        atomic_write_bytes(path, pickle.dumps(value, protocol=pickle.HIGHEST_PROTOCOL))
        return True
    except Exception:  # a read-only home, a full disk, an unpicklable value: no cache, the design stands
        return False
