"""Motion in and out of files for the jobs: BVH, glTF and GLB alike.

:func:`read_motion` loads a ``.bvh`` (joints, clip, channel layout, frame time) or a
``.gltf`` / ``.glb`` (the scene's skeleton and one clip, picked by name or index as
``sample`` and ``convert`` do; its frame time is the key spacing when the keys lie on a grid).
:func:`write_motion` writes a clip on that skeleton as ``.bvh`` (a BVH source keeps its channel
layout; a glTF source gets the layout ``convert`` writes), or as ``.glb`` / ``.gltf`` (a BVH
source turned +Y up when it stands along Z, in meters by the unit rule of
:mod:`armatura.app.units` or ``scale``; a glTF source
keeps its meshes and skins, in meters). Writers write a temporary file and rename it.
"""

from __future__ import annotations

import dataclasses
import os
from dataclasses import dataclass
from pathlib import Path

from armatura.anim.clip import Clip
from armatura.app.units import Units, guess_units
from armatura.errors import ParseError, ValidationError
from armatura.io import bvh, gltf
from armatura.io.bvh.from_asset import asset_to_bvh, frame_time
from armatura.scene.model import Asset
from armatura.scene.motion_asset import motion_to_asset
from armatura.scene.up_axis import detect_up, to_y_up
from armatura.skeleton.skeleton import Skeleton

__all__ = ["MOTION_SUFFIXES", "MotionFile", "check_output", "read_motion", "write_motion"]

#: What every job that reads or writes motion takes.
MOTION_SUFFIXES = (".bvh", ".glb", ".gltf")


@dataclass(frozen=True, slots=True)
class MotionFile:
    """A loaded motion: ``skeleton`` and ``clip``; ``frame_time`` (BVH's, or glTF's key
    spacing; None when the keys lie on no grid); ``bvh_data`` is the BVH as read (None for glTF),
    ``asset`` the glTF scene (None for BVH)."""

    path: Path
    skeleton: Skeleton
    clip: Clip
    frame_time: float | None
    bvh_data: bvh.Bvh | None = None
    asset: Asset | None = None

    @property
    def fps(self) -> float | None:
        """``1 / frame_time``, rounded to 6 digits (None when there is no frame time)."""
        return None if self.frame_time is None else round(1.0 / self.frame_time, 6)


def _suffix(path: Path, what: str) -> str:
    suffix = path.suffix.lower()
    if suffix not in MOTION_SUFFIXES:
        raise ParseError(
            path,
            f"unsupported {what} type {path.suffix or '(none)'!r}; expected "
            f"{', '.join(MOTION_SUFFIXES)}",
        )
    return suffix


def read_motion(
    path: str | os.PathLike[str], *, clip: str | int | None = None, scale: float = 1.0
) -> MotionFile:
    """Load ``path`` (.bvh, .gltf or .glb); ``clip`` picks a glTF clip (default: the first);
    ``scale`` multiplies BVH lengths (glTF is in meters: only 1 applies)."""
    p = Path(path)
    if _suffix(p, "file") == ".bvh":
        data = bvh.read(p, scale=scale)
        if clip is not None and str(clip) not in ("0", data.clip.name):
            raise ValidationError(
                f"clip: no clip {clip!r}; this file has one clip, 0 {data.clip.name!r}"
            )
        return MotionFile(p, data.skeleton, data.clip, data.frame_time, bvh_data=data)
    if scale != 1.0:
        raise ValidationError(f"scale: applies to BVH files; {p.name} is glTF, in meters")
    asset = gltf.read(p)
    if not asset.clips:
        raise ValidationError(f"{p}: the file has no animations; expected a clip to work on")
    _, chosen = asset.clip(clip)
    return MotionFile(p, asset.skeleton, chosen, frame_time(chosen), asset=asset)


def check_output(path: str | os.PathLike[str]) -> Path:
    """``path`` as a Path when it is a .bvh, .glb or .gltf; ValidationError otherwise."""
    p = Path(path)
    if p.suffix.lower() not in MOTION_SUFFIXES:
        raise ValidationError(
            f"{p}: unsupported output type {p.suffix or '(none)'!r}; expected "
            f"{', '.join(MOTION_SUFFIXES)}"
        )
    return p


def write_motion(
    path: str | os.PathLike[str],
    source: MotionFile,
    clip: Clip,
    *,
    fps: float,
    scale: float | None = None,
) -> tuple[Path, Units | None, tuple[str, ...]]:
    """Write ``clip`` (on ``source.skeleton``) to ``path`` (see the module docstring); BVH at
    ``fps``. Returns the path, the units applied to glTF (None for BVH) and notes on what the
    BVH layout of a glTF source could not carry."""
    out = check_output(path)
    if out.suffix.lower() == ".bvh":
        if source.asset is None:
            channels = None if source.bvh_data is None else source.bvh_data.channels
            step = source.frame_time if fps == source.fps else None  # the file's own digits
            bvh.write(out, source.skeleton, clip, channels=channels, frame_time=step or 1 / fps)
            return out, None, ()
        export = asset_to_bvh(dataclasses.replace(source.asset, clips=(clip,)), fps=fps)
        bvh.write(
            out, export.skeleton, export.clip, channels=export.channels,
            frame_time=export.frame_time,
        )  # fmt: skip
        return out, None, export.notes
    if source.asset is not None:
        if scale is not None:
            raise ValidationError(f"scale: applies to BVH input; {source.path.name} is in meters")
        gltf.write(out, dataclasses.replace(source.asset, clips=(clip,)), report=lambda _n: None)
        return out, Units(1.0, "glTF meters, unchanged"), ()
    skeleton = source.skeleton
    notes: tuple[str, ...] = ()
    if detect_up(skeleton) == "z":  # glTF is +Y up
        skeleton, turned = to_y_up(skeleton, clip)
        assert turned is not None
        clip, notes = turned, (f"{source.path.name}: Z-up rest pose turned to +Y up for glTF",)
    units = guess_units(skeleton) if scale is None else Units(float(scale), "--scale")
    gltf.write(out, motion_to_asset(skeleton, clip, scale=units.scale), report=lambda _n: None)
    return out, units, notes
