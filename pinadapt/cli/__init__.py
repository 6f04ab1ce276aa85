"""The ``pinadapt`` command line: one module per subcommand, over keyword-only library functions.

:func:`main` (``main(argv) -> int``) is the whole command; :mod:`pinadapt.cli.main`
documents its exit codes. Each of :mod:`~pinadapt.cli.run`, :mod:`~pinadapt.cli.bounds`,
:mod:`~pinadapt.cli.design`, :mod:`~pinadapt.cli.rates`, :mod:`~pinadapt.cli.sweep`,
:mod:`~pinadapt.cli.compare` and :mod:`~pinadapt.cli.bench` adds one subcommand
(``add_parser(sub)``) and carries it out (``run(args) -> int``).
"""

from pinadapt.cli.main import get_argument_parser, main, main_entry

__all__ = ["get_argument_parser", "main", "main_entry"]
