"""The sweep file: one CSV row per finished run, appended as it finishes, safe to kill at any point.

Layout of FILE (CSV, UTF-8)::

    # pinadapt sweep v1 {"robot": ..., "n": ..., "seed": ..., "config": {...}, "kinds": {...}}
    index,completed,met,...,wall_time_s,crc32
    3,true,true,...,0.412,5f1c0a9e
    0,true,false,...,0.398,09e2b7c1

* Line 1 is a comment with the sweep's metadata as JSON (robot, N, seed, the
  whole configuration, the type of every column); line 2 the column names.
* Every row is written with one ``write`` of the whole line, then flushed and
  ``fsync``-ed, in the order runs finish (sort by ``index``).
* A row ends with the CRC-32 (hex) of the text before its last comma. A line
  that is cut short (no newline, wrong field count) or whose CRC does not
  match is not a row: :func:`read_sweep` skips it and counts it, and a resumed
  sweep rewrites the file without it (atomically) before appending.

pandas reads it with ``pandas.read_csv(FILE, skiprows=1)``.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
import zlib
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TextIO

from pinadapt._atomic import atomic_file
from pinadapt.errors import ConfigError

MAGIC = "# pinadapt sweep v1 "
CRC_COLUMN = "crc32"
KINDS = ("int", "float", "bool", "str")


@dataclass
class SweepFile:
    """What a sweep file holds.

    Attributes:
        meta: the metadata of line 1.
        columns: the column names (without the CRC column).
        rows: the valid rows by index, values typed by ``meta["kinds"]``.
        skipped: lines that were not valid rows (cut short or corrupt).
    """

    meta: dict[str, Any]
    columns: list[str]
    rows: dict[int, dict[str, Any]]
    skipped: int

    @property
    def missing(self) -> list[int]:
        """Indices below N that have no row yet (a sweep killed or interrupted before the end)."""
        return [i for i in range(int(self.meta.get("n", 0))) if i not in self.rows]

    @property
    def complete(self) -> bool:
        """True when the file holds a row for every index 0..N-1."""
        return not self.missing


def format_row(columns: list[str], kinds: Mapping[str, str], row: Mapping[str, Any]) -> str:
    """One CSV line with its CRC and the newline."""
    buf = io.StringIO()
    csv.writer(buf, lineterminator="").writerow([_cell(kinds[c], row.get(c)) for c in columns])
    text = buf.getvalue()
    return f"{text},{zlib.crc32(text.encode()):08x}\n"


def write_sweep(
    path: str | Path, meta: Mapping[str, Any], columns: list[str], rows: Iterable[Mapping[str, Any]]
) -> None:
    """Write the header and ``rows`` under a temporary name, fsync, and rename onto ``path``."""
    kinds = meta["kinds"]
    with atomic_file(path, "w", encoding="utf-8", newline="") as fh:  # unique temporary name, no symlink followed
        fh.write(MAGIC + json.dumps(meta, sort_keys=True) + "\n")
        fh.write(",".join([*columns, CRC_COLUMN]) + "\n")
        for row in rows:
            fh.write(format_row(columns, kinds, row))


class RowAppender:
    """Appends rows to a sweep file, each flushed and fsync-ed before :meth:`append` returns."""

    def __init__(self, path: str | Path, columns: list[str], kinds: Mapping[str, str]) -> None:
        self.columns = columns
        self.kinds = kinds
        flags = os.O_WRONLY | os.O_APPEND | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_CLOEXEC", 0)
        fd = os.open(path, flags)  # the file write_sweep made; a symlink planted there is refused, not followed
        self._fh: TextIO = open(fd, "a", encoding="utf-8", newline="")  # noqa: SIM115 - closed by close()

    def append(self, row: Mapping[str, Any]) -> None:
        self._fh.write(format_row(self.columns, self.kinds, row))
        self._fh.flush()
        os.fsync(self._fh.fileno())

    def close(self) -> None:
        self._fh.close()

    def __enter__(self) -> RowAppender:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def read_sweep(path: str | Path) -> SweepFile:
    """Read a sweep file; lines that are not complete, intact rows are skipped and counted.

    Raises:
        ConfigError: the file is not a pinadapt sweep file.
    """
    p = Path(path)
    with open(p, encoding="utf-8", newline="") as fh:
        text = fh.read()
    lines = text.split("\n")
    if len(lines) < 3 or not lines[0].startswith(MAGIC):
        raise ConfigError(f"{p} is not a pinadapt sweep file (its first line does not start with {MAGIC.strip()!r})")
    try:
        meta = json.loads(lines[0][len(MAGIC) :])
        kinds = meta["kinds"]
    except (json.JSONDecodeError, KeyError, TypeError) as exc:
        raise ConfigError(f"{p}: the metadata on line 1 is damaged ({exc})") from None
    columns = lines[1].split(",")
    if columns[-1:] != [CRC_COLUMN] or set(columns[:-1]) != set(kinds):
        raise ConfigError(f"{p}: the column line does not match the metadata")
    columns = columns[:-1]
    rows: dict[int, dict[str, Any]] = {}
    skipped = 0
    body, last = lines[2:-1], lines[-1]  # text after the final newline is a cut-off line
    skipped += bool(last)
    for line in body:
        row = _parse(line, columns, kinds)
        if row is None:
            skipped += 1
        else:
            rows.setdefault(int(row["index"]), row)
    return SweepFile(meta, columns, rows, skipped)


def _parse(line: str, columns: list[str], kinds: Mapping[str, str]) -> dict[str, Any] | None:
    text, _, crc = line.rpartition(",")
    if not text or crc != f"{zlib.crc32(text.encode()):08x}":
        return None
    cells = next(csv.reader([text]))
    if len(cells) != len(columns):
        return None
    try:
        return {c: _value(kinds[c], v) for c, v in zip(columns, cells, strict=True)}
    except ValueError:
        return None


def _cell(kind: str, value: Any) -> str:
    if value is None:
        return ""
    if kind == "bool":
        return "true" if value else "false"
    if kind == "float":
        return repr(float(value))
    if kind == "int":
        return str(int(value))
    return " | ".join(str(value).splitlines())  # one physical line per row


def _value(kind: str, text: str) -> Any:
    if text == "":
        return None if kind != "float" else math.nan
    if kind == "bool":
        if text not in ("true", "false"):
            raise ValueError(text)
        return text == "true"
    if kind == "float":
        return float(text)
    if kind == "int":
        return int(text)
    return text
