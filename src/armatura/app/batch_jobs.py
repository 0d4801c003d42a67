"""The jobs of ``armatura batch`` (:data:`JOBS`): each one-file job of :mod:`armatura.app`,
called unchanged, with the output types it writes and the options it takes.

A :class:`Job` is ``run(source, target, options) -> notes``: it writes ``target`` (a temporary
path the batch renames) and returns one-line notes for the manifest. ``options`` reach it as
Python values, turned from the text of ``--set key=value`` by the function the job declares
for each name. Adding a job is one entry in :data:`JOBS` (``markers-solve`` was the last).
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from armatura.io.files import write_bytes

__all__ = ["JOBS", "Job", "Runner"]

Runner = Callable[[Path, Path, Mapping[str, Any]], tuple[str, ...]]  # -> the job's notes


def _convert(source: Path, target: Path, options: Mapping[str, Any]) -> tuple[str, ...]:
    from armatura.app.convert import convert

    done = convert(source, target, **options)
    return (f"units: {done.units}", *done.notes)


def _retarget(source: Path, target: Path, options: Mapping[str, Any]) -> tuple[str, ...]:
    from armatura.app.retarget import run_retarget

    given = dict(options)
    character = given.pop("target", None)
    done = run_retarget(source, target, to=character, **given)
    return (f"root scaled x{done.scale:.4f}, round trip MSE / height^2 {done.round_trip:.3g}",)


def _reduce(source: Path, target: Path, options: Mapping[str, Any]) -> tuple[str, ...]:
    from armatura.app.reduce import reduce_file

    return (reduce_file(source, target, **options).summary(),)


def _vr_eval(source: Path, target: Path, options: Mapping[str, Any]) -> tuple[str, ...]:
    from armatura.app.vr import run_eval

    result, _ = run_eval(source, **options)
    figures = result.as_json()  # timings vary run to run: kept out so outputs are reproducible
    figures.pop("avatar_frames_per_s", None)
    baseline = figures.get("baseline")
    if isinstance(baseline, dict):
        baseline.pop("avatar_frames_per_s", None)
    text = json.dumps(figures, indent=1, sort_keys=True) + "\n"
    write_bytes(target, text.encode("utf-8"))
    return (f"MPJPE {result.mpjpe_cm:.2f} cm, {result.frames} frames",)


def _markers_solve(source: Path, target: Path, options: Mapping[str, Any]) -> tuple[str, ...]:
    from armatura.app.markers import run_solve

    given = dict(options)
    done = run_solve(source, given.pop("skeleton"), target, **given)
    return (
        f"{done.frames} frames, skeleton x{done.scale:.4f}, marker residuals max "
        f"{done.max * 100:.2f} cm RMS {done.rms * 100:.2f} cm, {done.rejected} rejected",
    )


def _bool(text: str) -> bool:
    lowered = text.strip().lower()
    if lowered in ("1", "true", "yes", "on"):
        return True
    if lowered in ("0", "false", "no", "off"):
        return False
    raise ValueError(f"expected true or false, got {text!r}")


def _path(text: str) -> str:
    return os.path.abspath(text)  # workers may run in another folder


@dataclass(frozen=True, slots=True)
class Job:
    """One batch job: ``run(source, target, options)`` writes ``target``; ``suffixes`` are the
    outputs it can write (the first is the default); ``options`` the names it takes, with the
    function that turns their text into a value; ``required`` groups of names of which each
    batch must give one (checked before anything runs)."""

    name: str
    run: Runner
    suffixes: tuple[str, ...]
    options: Mapping[str, Callable[[str], Any]] = field(default_factory=dict)
    required: tuple[tuple[str, ...], ...] = ()


JOBS: dict[str, Job] = {
    job.name: job
    for job in (
        Job(
            "convert",
            _convert,
            (".glb", ".gltf", ".bvh"),
            {
                "scale": float,
                "clip": str,
                "joints_from": str,
                "fps": float,
                "body": _bool,
                "up": str,
                "positions": str,
            },
        ),
        Job(
            "retarget",
            _retarget,
            (".glb", ".gltf", ".bvh"),
            {
                "target": _path,
                "anonymous": _bool,
                "bone_map": _path,
                "source_map": _path,
                "contacts": _bool,
                "fps": float,
            },
            required=(("target", "anonymous"),),
        ),
        Job(
            "reduce",
            _reduce,
            (".bvh", ".json"),
            {
                "tolerance": float,
                "scale": float,
                "interpolation": str,
                "clip": str,
            },
            required=(("tolerance",),),
        ),
        Job(
            "vr-eval",
            _vr_eval,
            (".json",),
            {
                "scale": float,
                "noise": float,
                "latency": float,
                "dropout": float,
                "seed": int,
            },
        ),
        Job(
            "markers-solve",
            _markers_solve,
            (".bvh",),
            {"skeleton": _path, "limits": _bool, "reject": float},
            required=(("skeleton",),),
        ),
    )
}
