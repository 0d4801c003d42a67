"""``python -m armatura`` runs the CLI."""

from armatura.cli.main import main

main()
