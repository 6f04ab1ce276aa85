"""``python -m pinadapt`` runs the command line."""

from pinadapt.cli import main_entry

main_entry()
