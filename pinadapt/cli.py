"""The ``pinadapt`` command: a thin layer over the library's keyword-only functions.

``main(argv) -> int`` never raises for bad input: it prints one line
``pinadapt: error: ...`` on stderr and returns 2. Exit codes: 0 success (and,
for ``run``, spec met), 1 the run finished but the spec was not met, 2 bad
input or a failure to set the run up.
"""

from __future__ import annotations

import argparse
import importlib
import math
import os
import sys
from collections.abc import Callable, Sequence
from typing import NoReturn

from pinadapt.errors import PinadaptError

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


def whole_number(text: str, least: int = 1) -> int:
    """argparse type: an int >= ``least`` (default 1)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if value < least:
        raise argparse.ArgumentTypeError(f"expected a whole number >= {least}, got {text!r}")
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


#: Modules that each add one subcommand: ``add_parser(sub)`` registers it,
#: ``run(args) -> int`` carries it out.
COMMAND_MODULES = (
    "pinadapt.cli_run",
    "pinadapt.cli_bounds",
    "pinadapt.cli_design",
    "pinadapt.cli_rates",
    "pinadapt.cli_sweep",
    "pinadapt.cli_compare",
    "pinadapt.cli_bench",
)


def get_argument_parser() -> argparse.ArgumentParser:
    """The parser of the ``pinadapt`` command (for docs and tests)."""
    parser = _Parser(prog=PROG, description="Robust adaptive control of robot arms with unknown dynamics.")
    sub = parser.add_subparsers(dest="command", parser_class=_Parser, metavar="COMMAND")
    sub.required = True
    for name in COMMAND_MODULES:
        module = importlib.import_module(name)
        module.add_parser(sub)
    return parser


def _dispatch(args: argparse.Namespace) -> int:
    handler: Callable[[argparse.Namespace], int] = args.handler
    return handler(args)


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit code (0, 1 or 2, see the module docstring)."""
    parser = get_argument_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse: --help (0) or a usage error (2)
        return int(exc.code or 0)
    try:
        return _dispatch(args)
    except PinadaptError as exc:
        print(f"{PROG}: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"{PROG}: error: {exc.strerror or exc}: {exc.filename or ''}".rstrip(": "), file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"{PROG}: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:  # an internal error: one line, unless debugging
        if os.environ.get("PINADAPT_DEBUG"):
            raise
        print(
            f"{PROG}: internal error: {type(exc).__name__}: {exc} (set PINADAPT_DEBUG=1 for a traceback)",
            file=sys.stderr,
        )
        return 1


def main_entry() -> None:
    """Console-script entry point."""
    sys.exit(main())
