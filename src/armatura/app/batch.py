"""``armatura batch``: one job over every file a glob matches, serially, on a process pool or a
Dask cluster, with a manifest that makes the run resumable.

A task is one whole input file (:func:`run_task`, a plain module-level function, so it pickles
to a process pool and to Dask workers alike). Its outputs are named after the input's path
relative to the glob's root (the part of the pattern before the first wildcard), inside
``out``, with the job's suffix: ``data/a/walk.bvh`` under ``data/**/*.bvh`` goes to
``OUT/a/walk.glb``. Each output is written to a temporary name beside it and renamed
(:func:`armatura.io.files.replacing`), so an interrupted run leaves no half file under a real
name. ``OUT/manifest.jsonl`` gets one line per finished file: ``input``, ``outputs`` (relative
to ``OUT``), ``status`` (``ok`` or ``error``), ``message`` (the one-line error), ``seconds``,
plus ``job``, ``options`` and ``notes`` (warnings of the job). A later run with the same job
and options skips an input whose last line is ``ok`` and whose outputs all exist. A file that
fails is recorded and never stops the batch.

The jobs (:data:`~armatura.app.batch_jobs.JOBS`, in :mod:`armatura.app.batch_jobs`) call the
one-file jobs of :mod:`armatura.app` unchanged; adding one (``markers solve``, when it exists)
is one entry there. Options reach a job as ``{name: text}`` (``--set key=value`` and the CLI's
explicit flags), converted by the function the job declares for that name.
"""

from __future__ import annotations

import glob
import json
import os
import time
import warnings
from collections.abc import Callable, Iterable, Iterator, Mapping
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from armatura.app.batch_jobs import JOBS, Job
from armatura.errors import ArmaturaError, ArmaturaWarning, ValidationError
from armatura.io.files import replacing

__all__ = ["JOBS", "MANIFEST", "BatchResult", "Task", "batch", "plan", "run_task"]

MANIFEST = "manifest.jsonl"


@dataclass(frozen=True, slots=True)
class Task:
    """One input file of a batch and where its output goes (absolute paths: workers may run
    elsewhere on the same file system)."""

    job: str
    source: str
    name: str  # the input's path relative to the glob's root, as in the manifest
    output: str
    options: tuple[tuple[str, Any], ...]


def _options(job: Job, options: Mapping[str, str]) -> tuple[tuple[str, Any], ...]:
    out = []
    for key, text in sorted(options.items()):
        convert = job.options.get(key)
        if convert is None:
            known = ", ".join(sorted(job.options)) or "none"
            raise ValidationError(f"options: {job.name} takes no option {key!r}; it takes {known}")
        try:
            out.append((key, convert(text)))
        except ValueError as exc:
            raise ValidationError(f"options {key}={text}: {exc}") from None
    for group in job.required:
        if not any(k in options for k in group):
            names = " or ".join(f"`{k}`" for k in group)
            raise ValidationError(f"options: the {job.name} job needs {names}")
    return tuple(out)


def _root(pattern: str) -> Path:
    parts = Path(pattern).parts
    fixed = [p for p in _until_wildcard(parts)]
    if len(fixed) == len(parts):  # no wildcard: one file, its folder is the root
        return Path(*fixed).parent
    return Path(*fixed) if fixed else Path(".")


def _until_wildcard(parts: Iterable[str]) -> Iterator[str]:
    for p in parts:
        if glob.has_magic(p):
            return
        yield p


def plan(
    job: str, pattern: str, out: str | os.PathLike[str], *, suffix: str | None = None,
    options: Mapping[str, str] | None = None,
) -> list[Task]:  # fmt: skip
    """The tasks of a batch, one per file ``pattern`` matches (sorted; files inside ``out``
    left out); ValidationError for an unknown job, suffix or option, or no match."""
    spec = JOBS.get(job)
    if spec is None:
        raise ValidationError(f"job: expected one of {', '.join(JOBS)}, got {job!r}")
    suffix = spec.suffixes[0] if suffix is None else suffix.lower()
    if not suffix.startswith("."):
        suffix = "." + suffix
    if suffix not in spec.suffixes:
        raise ValidationError(f"to: {job} writes {', '.join(spec.suffixes)}, got {suffix!r}")
    values = _options(spec, options or {})
    root = Path(os.path.abspath(_root(pattern)))
    folder = Path(os.path.abspath(out))
    files = sorted(Path(os.path.abspath(p)) for p in glob.glob(pattern, recursive=True))
    files = [p for p in files if p.is_file() and not p.is_relative_to(folder)]
    if not files:
        raise ValidationError(f"pattern: no file matches {pattern!r}")
    tasks = []
    for p in files:
        name = p.relative_to(root).as_posix()
        target = folder / Path(name).with_suffix(suffix)
        tasks.append(Task(job, str(p), name, str(target), values))
    return tasks


def run_task(task: Task) -> dict[str, Any]:
    """Run one task; its manifest line. Never raises for a bad file: the error is the line's
    ``message`` (an exception that is not an ArmaturaError is a bug: its type is named)."""
    start = time.perf_counter()
    notes: list[str] = []
    target = Path(task.output)
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", ArmaturaWarning)
            with replacing(target) as temporary:
                said = JOBS[task.job].run(Path(task.source), temporary, dict(task.options))
        notes = [" ".join(str(n).split()) for n in (*said, *(w.message for w in caught))]
        status, message = "ok", ""
    except Exception as exc:  # one bad file never stops the batch
        text = " ".join(str(exc).split())
        status = "error"
        message = text if isinstance(exc, ArmaturaError) else f"{type(exc).__name__}: {text}"
    return {
        "input": task.name, "outputs": [Path(task.name).with_suffix(target.suffix).as_posix()]
        if status == "ok" else [], "status": status, "message": message,
        "seconds": round(time.perf_counter() - start, 4), "job": task.job,
        "options": _jsonable(task.options), "notes": notes,
    }  # fmt: skip


def _jsonable(options: tuple[tuple[str, Any], ...]) -> dict[str, Any]:
    return {k: v for k, v in options}


@dataclass(frozen=True, slots=True)
class BatchResult:
    """What a batch did: the manifest lines of this run, and the inputs it skipped as done."""

    out: Path
    lines: tuple[dict[str, Any], ...]
    skipped: tuple[str, ...]

    @property
    def failed(self) -> tuple[dict[str, Any], ...]:
        return tuple(line for line in self.lines if line["status"] != "ok")

    def summary(self, job: str) -> str:
        done = len(self.lines) - len(self.failed)
        total = len(self.lines) + len(self.skipped)
        return (
            f"batch {job}: {total} files: {done} done, {len(self.skipped)} skipped (done "
            f"before), {len(self.failed)} failed; manifest {self.out / MANIFEST}"
        )


def _done(folder: Path, tasks: list[Task]) -> set[str]:
    """Names of the tasks that an earlier run finished with the same job and options."""
    path = folder / MANIFEST
    if not path.exists():
        return set()
    last: dict[str, dict[str, Any]] = {}
    for raw in path.read_text(encoding="utf-8", errors="replace").splitlines():
        try:
            line = json.loads(raw)
            last[str(line["input"])] = line
        except (ValueError, KeyError, TypeError):
            continue  # a line cut short by an interrupted run
    done = set()
    for t in tasks:
        line = last.get(t.name)
        if (
            line is not None and line.get("status") == "ok" and line.get("job") == t.job
            and line.get("options") == json.loads(json.dumps(_jsonable(t.options)))
            and all((folder / o).is_file() for o in line.get("outputs", ()))
            and line.get("outputs")
        ):  # fmt: skip
            done.add(t.name)
    return done


class _Manifest:
    """``manifest.jsonl``, appended one flushed line per finished file."""

    def __init__(self, path: Path) -> None:
        self.file = path.open("a+b")
        self.file.seek(0, os.SEEK_END)
        if self.file.tell() > 0:
            self.file.seek(-1, os.SEEK_END)
            if self.file.read(1) != b"\n":  # a line cut short: start a fresh one
                self.file.write(b"\n")

    def add(self, line: dict[str, Any]) -> None:
        self.file.write((json.dumps(line, sort_keys=True) + "\n").encode("utf-8"))
        self.file.flush()
        os.fsync(self.file.fileno())

    def close(self) -> None:
        self.file.close()


Progress = Callable[[int, int, dict[str, Any]], None]


def batch(
    job: str,
    pattern: str,
    out: str | os.PathLike[str],
    *,
    suffix: str | None = None,
    options: Mapping[str, str] | None = None,
    workers: int | None = None,
    scheduler: str | None = None,
    progress: Progress | None = None,
) -> BatchResult:
    """Run ``job`` over every file ``pattern`` matches, writing into ``out`` (created).

    ``workers``: 1 runs in this process; more (default: the CPU count) on a process pool;
    ``scheduler`` (a Dask scheduler address) runs the tasks on that Dask cluster instead.
    ``progress(done, total, line)`` hears of each finished file. Outputs are the same whichever
    way it runs.
    """
    if workers is not None and (isinstance(workers, bool) or workers < 1):
        raise ValidationError(f"workers: expected a positive count, got {workers}")
    folder = Path(out)
    tasks = plan(job, pattern, folder, suffix=suffix, options=options)
    folder.mkdir(parents=True, exist_ok=True)
    done = _done(folder, tasks)
    todo = [t for t in tasks if t.name not in done]
    skipped = tuple(t.name for t in tasks if t.name in done)
    manifest = _Manifest(folder / MANIFEST)
    lines: list[dict[str, Any]] = []

    def finished(line: dict[str, Any]) -> None:
        manifest.add(line)
        lines.append(line)
        if progress is not None:
            progress(len(lines), len(todo), line)

    try:
        if not todo:
            pass
        elif scheduler is not None:
            from armatura.app import _dask

            _dask.run(scheduler, run_task, todo, finished)
        elif workers == 1 or len(todo) == 1:
            for t in todo:
                finished(run_task(t))
        else:
            count = min(workers or os.cpu_count() or 1, len(todo))
            with ProcessPoolExecutor(count) as pool:
                futures = [pool.submit(run_task, t) for t in todo]
                try:
                    for f in as_completed(futures):
                        finished(f.result())
                except BaseException:
                    pool.shutdown(wait=True, cancel_futures=True)
                    raise
    finally:
        manifest.close()
    order = {t.name: i for i, t in enumerate(tasks)}
    lines.sort(key=lambda line: order[line["input"]])
    return BatchResult(folder, tuple(lines), skipped)
