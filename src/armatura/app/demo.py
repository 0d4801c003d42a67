"""The main job, ``armatura demo``: bundled motion capture in, moving previews out."""

from __future__ import annotations

import math
import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from armatura.anim.sample import sample
from armatura.app.bundled import bundled_motion
from armatura.app.convert import bvh_to_asset
from armatura.app.outputs import all_or_none, check_output_folder, creating_folder
from armatura.app.units import CMU_TO_METERS
from armatura.errors import ValidationError
from armatura.io import bvh, gltf
from armatura.io.files import write_bytes
from armatura.render.preview import write_preview
from armatura.skeleton.fk import local_to_model

__all__ = ["DemoResult", "bundled_motion", "run_demo"]


Progress = Callable[[str, int, int], None]
_SUFFIXES = (".bvh", ".gif", ".mp4", ".glb")  # walk.bvh, walk.gif, ...


@dataclass(frozen=True, slots=True)
class DemoResult:
    gif: Path
    mp4: Path
    glb: Path
    frames: int
    fps: float
    source: str
    bvh: Path | None = None  # the bundled walk, copied for ``armatura info walk.bvh``


def run_demo(
    out_dir: str | os.PathLike[str] = "armatura-demo",
    *,
    fps: float = 30.0,
    size: tuple[int, int] = (480, 480),
    progress: Progress | None = None,
) -> DemoResult:
    """Load the bundled walk in meters, sample it at ``fps`` and write ``walk.gif`` and
    ``walk.mp4`` previews, ``walk.glb`` (the motion on a generated skinned body, for any
    glTF viewer or Blender) and ``walk.bvh`` (the bundled capture itself, to try the other
    commands on)."""
    if not (math.isfinite(fps) and 0.0 < fps <= 240.0):
        raise ValidationError(f"fps: expected a frame rate in (0, 240], got {fps:g}")
    out = check_output_folder(out_dir, "", tuple(f"walk{s}" for s in _SUFFIXES))
    source = bundled_motion()
    data = bvh.read(source, scale=CMU_TO_METERS)
    clip, skeleton = data.clip, data.skeleton
    times = np.arange(clip.start, clip.end + 1e-9, 1.0 / fps)
    positions = local_to_model(skeleton, sample(clip, skeleton, times))[..., :3, 3]
    with creating_folder(out), all_or_none(*(out / f"walk{s}" for s in _SUFFIXES)):
        return _write(out, source, data, positions, fps=fps, size=size, progress=progress)


def _write(
    out: Path,
    source: Path,
    data: bvh.Bvh,
    positions: np.ndarray,
    *,
    fps: float,
    size: tuple[int, int],
    progress: Progress | None,
) -> DemoResult:
    """The demo's four files in ``out`` (see :func:`run_demo`)."""
    skeleton = data.skeleton
    copy = write_bytes(out / "walk.bvh", source.read_bytes())  # never half a file over a good one
    paths = []
    for suffix in (".gif", ".mp4"):
        target = out / f"walk{suffix}"

        def tick(done: int, total: int, _name: str = target.name) -> None:
            if progress is not None:
                progress(_name, done, total)

        paths.append(
            write_preview(
                target,
                positions,
                skeleton.parents,
                fps=fps,
                size=size,
                title="CMU 131_01 start-walk-stop",
                names=skeleton.names,
                progress=tick,
            )
        )
    notes: list[str] = []  # what glTF cannot carry as is; the demo's motion bakes nothing
    glb = gltf.write(out / "walk.glb", bvh_to_asset(data), report=notes.append)
    return DemoResult(paths[0], paths[1], glb, len(positions), fps, source.name, copy)
