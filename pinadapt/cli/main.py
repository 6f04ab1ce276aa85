"""The ``pinadapt`` command: a thin layer over the library's keyword-only functions.

``main(argv) -> int`` never raises for bad input: it prints one line
``pinadapt: error: ...`` on stderr and returns 2. Exit codes: 0 success (and,
for ``run``, spec met), 1 the run finished but the spec was not met, 2 bad
input or a failure to set the run up.
"""

from __future__ import annotations

import argparse
import importlib
import os
import re
import sys
import warnings
from collections.abc import Callable, Sequence

from pinadapt.cli._common import PROG, _Parser
from pinadapt.errors import PinadaptError

#: Modules that each add one subcommand: ``add_parser(sub)`` registers it,
#: ``run(args) -> int`` carries it out.
COMMAND_MODULES = (
    "pinadapt.cli.run",
    "pinadapt.cli.bounds",
    "pinadapt.cli.design",
    "pinadapt.cli.rates",
    "pinadapt.cli.sweep",
    "pinadapt.cli.compare",
    "pinadapt.cli.bench",
    "pinadapt.cli.robot_server",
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
    # numpy's RuntimeWarnings (overflow, invalid value) on extreme input are not the output: a result
    # reports a non-finite number itself (n/a in the report, null in JSON) and the run says why it ended
    import numpy as np

    with warnings.catch_warnings(), np.errstate(over="ignore", invalid="ignore", divide="ignore", under="ignore"):
        warnings.simplefilter("ignore", RuntimeWarning)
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
        print(one_line(f"{PROG}: error: {exc}"), file=sys.stderr)
        return 2
    except OSError as exc:
        print(one_line(f"{PROG}: error: {exc.strerror or exc}: {exc.filename or ''}".rstrip(": ")), file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"{PROG}: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:  # an internal error: one line, unless debugging
        if os.environ.get("PINADAPT_DEBUG"):
            raise
        print(
            one_line(f"{PROG}: internal error: {type(exc).__name__}: {exc}")
            + " (set PINADAPT_DEBUG=1 for a traceback)",
            file=sys.stderr,
        )
        return 1


#: The longest error line the command line prints [characters]; a longer message (e.g. a URDF's
#: entity-expanded robot name inside it) is cut in the middle, saying how much was left out.
MAX_ERROR_CHARS = 2000


def one_line(text: str, limit: int = MAX_ERROR_CHARS) -> str:
    """``text`` on one line (line breaks as spaces), cut to at most about ``limit`` characters."""
    flat = re.sub(r"\s*[\r\n\v\f]+\s*", " ", text)
    if len(flat) <= limit:
        return flat
    keep = limit // 2
    return f"{flat[:keep]} … [{len(flat) - 2 * keep} characters left out] … {flat[-keep:]}"


def main_entry() -> None:
    """Console-script entry point."""
    sys.exit(main())
