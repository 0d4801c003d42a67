"""The ``armatura`` command line: one module per command group; no logic of its own.

The CLI needs the ``cli`` extra (typer, rich, and the preview renderer); without it the entry
point says so in one line instead of a traceback.
"""

from __future__ import annotations

import sys


def main(argv: list[str] | None = None) -> None:
    """Entry point of the ``armatura`` script."""
    try:
        from armatura.cli.main import main as run
    except ModuleNotFoundError as exc:  # pragma: no cover - depends on the installed extras
        if exc.name in {"typer", "rich", "matplotlib", "imageio"}:
            sys.stderr.write(
                f"armatura: error: the command line needs {exc.name}: pip install 'armatura[cli]'\n"
            )
            sys.exit(1)
        raise
    run(argv)
