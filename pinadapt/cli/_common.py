"""What every subcommand shares: the one-line-error parser and the argparse number types.

A usage error is one line ``pinadapt: error: ...`` and exit code 2 (see
:mod:`pinadapt.cli.main` for all exit codes).
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable
from typing import NoReturn

PROG = "pinadapt"


class _Parser(argparse.ArgumentParser):
    """argparse, but a usage error is one line and exit code 2."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{PROG}: error: {message} (see '{self.prog} --help')\n")


def positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"expected a number > 0, got {text!r}")
    return value


#: Sane ranges of the numbers the subcommands take, checked by argparse before any work
#: (a value outside is a usage error, exit 2). A duration of a day, a loop at 1 MHz
#: and a joint swing of a full turn are far beyond any use of pinadapt.
MAX_T_FINAL_S = 86400.0
MAX_RATE_HZ = 1e6
MAX_AMPLITUDE_DEG = 360.0
MAX_FREQUENCY_HZ = 1e3
#: The largest ``design --dof`` (its procedure allocates O(m²) per sample: 1e9 asked for 7.45 GiB).
MAX_DOF = 100
#: The largest ``sweep --n`` (rows of one sweep file).
MAX_SWEEP_RUNS = 1_000_000


def bounded_float(high: float, unit: str) -> Callable[[str], float]:
    """argparse type: a finite number in (0, ``high``] (``unit`` names the quantity in the message)."""

    def parse(text: str) -> float:
        value = positive_float(text)
        if value > high:
            raise argparse.ArgumentTypeError(f"expected a number in (0, {high:g}] {unit}, got {text!r}")
        return value

    return parse


t_final_type = bounded_float(MAX_T_FINAL_S, "s")
rate_type = bounded_float(MAX_RATE_HZ, "Hz")


def whole_number(text: str, least: int = 1, most: int | None = None) -> int:
    """argparse type: an int >= ``least`` (default 1)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if value < least:
        raise argparse.ArgumentTypeError(f"expected a whole number >= {least}, got {text!r}")
    if most is not None and value > most:
        raise argparse.ArgumentTypeError(f"expected a whole number in [{least}, {most}], got {text!r}")
    return value


def nonnegative_float(text: str) -> float:
    """argparse type: a finite number >= 0."""
    value = finite_float(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f"expected a number >= 0, got {text!r}")
    return value


def finite_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    return value
