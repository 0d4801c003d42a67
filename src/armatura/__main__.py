"""``python -m armatura`` runs the CLI."""

from armatura.cli import main

main()
