"""``armatura batch JOB 'data/**/*.bvh' --out DIR [--workers N] [--scheduler ADDRESS]``.

The job is :mod:`armatura.app.batch`; this module parses the flags, shows a progress bar on a
terminal, prints one line per failed file and the summary, and exits 1 when a file failed.
Job options: ``--to`` (output suffix), ``--target`` (retarget's character), ``--tolerance``
(reduce), ``--scale``, and ``--set key=value`` for any other option of the job.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer

from armatura.errors import ArmaturaError, ValidationError


class BatchFailed(ArmaturaError):
    """Some files of a batch failed (each is in the manifest); the CLI exits 1."""


def batch(
    job: Annotated[
        str, typer.Argument(help="convert, retarget, reduce, vr-eval or markers-solve.")
    ],
    pattern: Annotated[
        str, typer.Argument(help="Input files, a glob in quotes ('data/**/*.bvh').")
    ],
    out: Annotated[Path, typer.Option("--out", help="Output folder (created).")],
    workers: Annotated[
        int | None,
        typer.Option("--workers", help="Processes (default: CPU count; 1: this process)."),
    ] = None,
    scheduler: Annotated[
        str | None,
        typer.Option("--scheduler", help="A Dask scheduler address (tcp://host:8786)."),
    ] = None,
    to: Annotated[
        str | None, typer.Option("--to", help="Output suffix (default: the job's first).")
    ] = None,
    target: Annotated[
        Path | None, typer.Option("--target", help="retarget: the character file.")
    ] = None,
    tolerance: Annotated[
        float | None, typer.Option("--tolerance", help="reduce: world-space tolerance.")
    ] = None,
    scale: Annotated[
        float | None, typer.Option("--scale", help="convert, reduce, vr-eval: length scale.")
    ] = None,
    options: Annotated[
        list[str] | None,
        typer.Option("--set", help="Any other option of the job, key=value (repeatable)."),
    ] = None,
) -> None:
    from armatura.app.batch import batch as run_batch

    values: dict[str, str] = {}
    for item in options or ():
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise ValidationError(f"options: expected key=value, got {item!r}")
        values[key.strip().replace("-", "_")] = value
    explicit: dict[str, object] = {"target": target, "tolerance": tolerance, "scale": scale}
    values.update({k: str(v) for k, v in explicit.items() if v is not None})
    bar = _Bar()
    try:
        result = run_batch(
            job, pattern, out, suffix=to, options=values, workers=workers,
            scheduler=scheduler, progress=bar,
        )  # fmt: skip
    finally:
        bar.close()
    for line in result.failed:
        typer.echo(f"failed: {line['input']}: {line['message']}", err=True)
    if result.failed:
        raise BatchFailed(result.summary(job))
    typer.echo(result.summary(job))


class _Bar:
    """A rich progress bar on stderr, on a terminal only."""

    def __init__(self) -> None:
        from rich.console import Console

        self.console = Console(stderr=True)
        self.bar: Any = None

    def __call__(self, done: int, total: int, line: dict[str, Any]) -> None:
        from rich.progress import Progress

        if not self.console.is_terminal:
            return
        if self.bar is None:
            progress = Progress(console=self.console, transient=True)
            progress.start()
            self.bar = (progress, progress.add_task("batch", total=total))
        self.bar[0].update(self.bar[1], completed=done, description=line["input"])

    def close(self) -> None:
        if self.bar is not None:
            self.bar[0].stop()
