"""``armatura retarget SRC --to TARGET -o OUT``: a capture onto another character, from files.

:func:`run_retarget` reads the source motion (BVH in meters by :mod:`armatura.app.units`, or
glTF), finds both bone maps (or reads them from ``[roles]`` TOML files), retargets every frame
of the source with its contacts planted (:func:`armatura.capture.transfer.transfer`) and
writes the target: a glTF target keeps its meshes and skins, a BVH target's skeleton goes to
BVH (at the source's frame rate) or to glTF with a generated body. ``anonymous=True`` takes
the neutral body (:func:`armatura.capture.anonymous.neutral_body`) as the target. It reports
the figures: foot skating of source and target (m/s, ground the lowest toe), the round-trip
height-normalised MSE, and for the anonymous body the gait features kept. A failed run
leaves no file (:func:`armatura.app.outputs.all_or_none`).
"""

from __future__ import annotations

import dataclasses
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from armatura._checks import check_suffix
from armatura.anim.clip import Clip
from armatura.anim.record import record
from armatura.anim.sample import sample
from armatura.app.outputs import all_or_none, check_outputs
from armatura.app.units import read_bvh_in_meters
from armatura.capture.anonymous import neutral_body
from armatura.capture.gait_features import foot_strikes, gait_features, kept
from armatura.capture.metrics import round_trip_error
from armatura.capture.retarget import retarget_map
from armatura.capture.transfer import transfer
from armatura.errors import ValidationError
from armatura.io import bvh, gltf
from armatura.io.bone_map_file import read_bone_map
from armatura.io.bvh.from_asset import frame_time
from armatura.motion.skating import clip_foot_skating, toe_joints
from armatura.scene.model import Asset
from armatura.scene.motion_asset import motion_to_asset
from armatura.skeleton import Skeleton, local_to_model
from armatura.skeleton.bone_map import BoneMap, find_bone_map

__all__ = ["RetargetResult", "run_retarget"]

_MOTIONS = (".glb", ".gltf", ".bvh")


@dataclass(frozen=True, slots=True)
class RetargetResult:
    """What :func:`run_retarget` did: the output, the target's label, frames, the root scale,
    contact frames per role, the figures, and the gait features kept (anonymous runs)."""

    output: Path
    target: str
    frames: int
    scale: float
    contacts: dict[str, int]
    skating_source: float
    skating_target: float
    round_trip: float
    gait_kept: dict[str, float] | None


def _load(path: Path, what: str) -> tuple[Skeleton, Clip | None, Asset | None, float | None]:
    """``(skeleton, clip, glTF asset or None, frame time or None)`` of a motion file."""
    check_suffix(path, _MOTIONS, what)
    if path.suffix.lower() == ".bvh":
        data = read_bvh_in_meters(path)[0]
        return data.skeleton, data.clip, None, data.frame_time
    asset = gltf.read(path)
    clip = asset.clips[0] if asset.clips else None
    return asset.skeleton, clip, asset, frame_time(clip) if clip is not None else None


def _bones(skeleton: Skeleton, path: Path, mapping: Path | None) -> BoneMap:
    roles = read_bone_map(mapping, skeleton.names) if mapping is not None else None
    try:
        return find_bone_map(skeleton, roles)
    except ValidationError as exc:  # say whose joints these are
        raise ValidationError(f"{path}: {exc}") from None


def _skating(skeleton: Skeleton, clip: Clip) -> float:
    if not toe_joints(skeleton):
        return float("nan")
    return clip_foot_skating(skeleton, clip, ground="lowest")


def run_retarget(
    source: str | os.PathLike[str],
    output: str | os.PathLike[str],
    *,
    to: str | os.PathLike[str] | None = None,
    anonymous: bool = False,
    bone_map: str | os.PathLike[str] | None = None,
    source_map: str | os.PathLike[str] | None = None,
    contacts: bool = True,
    fps: float | None = None,
) -> RetargetResult:
    """Retarget ``source`` onto ``to`` (or the neutral body with ``anonymous``) and write
    ``output`` (.glb, .gltf or .bvh); ``bone_map`` / ``source_map`` name the roles of the
    target's / source's joints; ``fps`` the sampling rate (default: the source BVH's frame rate or
    the glTF clip's key spacing, else 30)."""
    if (to is None) == (not anonymous):
        raise ValidationError("target: give `to` (a .glb, .gltf or .bvh character) or `anonymous`")
    if anonymous and bone_map is not None:
        raise ValidationError("`bone_map` names the target's roles; the anonymous body has its own")
    out = check_outputs(output=(output, _MOTIONS))["output"]
    src_path = Path(source)
    src_skeleton, src_clip, _, step = _load(src_path, "source")
    if src_clip is None:
        raise ValidationError(f"{src_path}: the file has no animations; expected a motion")
    src_bones = _bones(src_skeleton, src_path, Path(source_map) if source_map else None)
    asset: Asset | None = None
    if anonymous:
        tgt_skeleton, label, tgt_path = neutral_body(), "anonymous neutral body", None
    else:
        tgt_path = Path(to)  # type: ignore[arg-type]
        tgt_skeleton, _, asset, _ = _load(tgt_path, "to")
        label = tgt_path.name
    tgt_bones = _bones(
        tgt_skeleton, tgt_path or Path("neutral"), Path(bone_map) if bone_map else None
    )
    rate = fps if fps is not None else (1.0 / step if step else 30.0)
    if not (np.isfinite(rate) and rate > 0):
        raise ValidationError(f"fps: expected a positive number, got {rate}")
    clip: Clip = src_clip
    count = int(np.floor((clip.end - clip.start) * rate + 1e-6)) + 1
    times = clip.start + np.arange(count) / rate
    pose = sample(clip, src_skeleton, times)
    mapping = retarget_map(src_bones, tgt_bones)
    moved = transfer(mapping, pose, times, contacts=contacts)
    result_clip = record("retarget", tgt_skeleton, times, moved.pose)
    gait = None
    if anonymous:  # measured at the source's foot strikes, and each on its own
        here = local_to_model(src_skeleton, pose)[..., :3, 3]
        there = local_to_model(tgt_skeleton, moved.pose)[..., :3, 3]
        events = foot_strikes(src_bones, here, times)
        before = gait_features(src_bones, here, times, strikes=events)
        gait = kept(before, gait_features(tgt_bones, there, times, strikes=events))
        alone = gait_features(tgt_bones, there, times)
        gait["cadence_detected"] = alone.cadence / before.cadence
    with all_or_none(out):
        if out.suffix.lower() == ".bvh":
            bvh.write(out, tgt_skeleton, result_clip, frame_time=1.0 / rate)
        elif asset is not None:  # a glTF character keeps its meshes and skins
            gltf.write(
                out, dataclasses.replace(asset, clips=(result_clip,)), report=lambda _n: None
            )
        else:
            gltf.write(out, motion_to_asset(tgt_skeleton, result_clip), report=lambda _n: None)
    return RetargetResult(
        out, label, int(times.size), mapping.scale,
        {r: int(m.sum()) for r, m in moved.contacts.items()},
        _skating(src_skeleton, clip), _skating(tgt_skeleton, result_clip),
        round_trip_error(mapping, pose), gait,
    )  # fmt: skip
