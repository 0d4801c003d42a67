"""An :class:`~armatura.scene.model.Asset` as a BVH layout (part of :mod:`armatura.app.convert`).

Joints: ``joints_from="skin"`` (the default when the asset has a skin) takes the first skin's
joints and the nodes between them and their closest common root; ``"nodes"`` takes every node.
The BVH parent of a joint is its nearest chosen ancestor. Whatever sits above the chosen root
(an armature node, a scene scale) is folded in: each joint's world transform is sampled from
the whole node tree, and the BVH reproduces the joints' world positions exactly:

- rotations: the joint's world rotation relative to its BVH parent's (scale and shear taken
  out), as ``Zrotation Yrotation Xrotation``; roots add ``Xposition Yposition Zposition``;
- offsets: the rest distance to the parent in the parent's rotated frame, times ``scale``;
  a joint whose distance changes over the clip (translation or scale keys) gets position
  channels as well;
- leaves that no channel animates become End Sites;
- frames every ``1 / fps`` s from time 0 (glTF plays clips from 0) to the clip's end; without
  ``fps``, the key spacing when every key lies on one grid, else 30 fps.

BVH has no scale, morph weights, meshes or second clip: those are dropped, each with a note.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

import numpy as np

from armatura.anim.clip import Channel, Clip
from armatura.anim.sample import sample
from armatura.anim.track import Track
from armatura.errors import ValidationError
from armatura.io.bvh.writer import JOINT_CHANNELS, ROOT_CHANNELS
from armatura.math import quat, transform
from armatura.scene.model import Asset
from armatura.skeleton.fk import local_to_model
from armatura.skeleton.pose import Pose
from armatura.skeleton.skeleton import Skeleton

__all__ = ["BvhExport", "asset_to_bvh", "bvh_name", "frame_time"]

_POSITION = ("Xposition", "Yposition", "Zposition")
_RATES = (24, 25, 30, 50, 60, 100, 120, 240)  # frame rates tried for off-grid keys
_MOVES = 2e-7  # a joint's offset varying by more than this gets position channels


@dataclass(frozen=True, slots=True)
class BvhExport:
    """What :func:`armatura.io.bvh.write` takes, and the notes on what was not carried."""

    skeleton: Skeleton
    clip: Clip
    channels: tuple[tuple[str, ...], ...]
    frame_time: float
    notes: tuple[str, ...]


def bvh_name(name: str) -> str:
    """``name`` with whitespace and braces (which BVH names cannot hold) replaced by ``_``."""
    return re.sub(r"[\s{}]", "_", name) or "_"


def frame_time(clip: Clip | None) -> float | None:
    """The frame time of a grid from 0 that holds every key time of ``clip`` (to 1 % of a
    step, after float32 rounding): the key spacing itself, else the coarsest of 24, 25, 30,
    50, 60, 100, 120 or 240 fps that fits; None when none does or there are under two keys."""
    if clip is None or not clip.channels:
        return None
    times = np.unique(np.concatenate([c.track.times for c in clip.channels]))
    steps = np.diff(times)
    if steps.size == 0 or steps.max() < 1e-3:
        return None
    candidates = [float(np.median(steps)), float(steps.min())] + [1.0 / r for r in _RATES]
    for guess in candidates:
        if guess < 1e-3:
            continue
        k = np.round(times / guess)
        step = float(k @ times / (k @ k))  # least squares through 0
        if np.max(np.abs(times - k * step)) <= 0.01 * step:
            return float(f"{step:.7g}")
    return None


def _chosen(asset: Asset, joints_from: str | None, notes: list[str]) -> list[int]:
    """Skeleton indices of the BVH joints, in (depth-first) skeleton order."""
    source = joints_from or ("skin" if asset.skins else "nodes")
    if source == "nodes":
        return list(range(asset.node_count))
    if source != "skin":
        raise ValidationError(f"joints_from: expected skin or nodes, got {source!r}")
    if not asset.skins:
        raise ValidationError("joints_from skin: the asset has no skin; use `joints_from` nodes")
    if len(asset.skins) > 1:
        notes.append(f"joints of skin 0 {asset.skins[0].name!r} only (the asset has more skins)")
    parents = asset.skeleton.parents
    joints = [int(asset.joint_of_node[n]) for n in asset.skins[0].joints]

    def path(j: int) -> list[int]:
        out = [j]
        while parents[out[-1]] >= 0:
            out.append(int(parents[out[-1]]))
        return out[::-1]

    paths = [path(j) for j in joints]
    depth = 0
    while all(len(p) > depth for p in paths) and len({p[depth] for p in paths}) == 1:
        depth += 1
    chosen = {j for p in paths for j in p[max(depth - 1, 0) :]}
    return sorted(chosen)


def asset_to_bvh(
    asset: Asset,
    *,
    clip: str | int | None = None,
    joints_from: str | None = None,
    scale: float = 1.0,
    fps: float | None = None,
) -> BvhExport:
    """A BVH layout of ``asset``'s joints and one clip (see the module docstring)."""
    if not isinstance(asset, Asset):
        raise ValidationError(f"asset: expected an Asset, got {type(asset).__name__}")
    notes: list[str] = []
    picked = asset.clip(clip)[1] if asset.clips or clip is not None else None
    if picked is not None and len(asset.clips) > 1:
        rest = [c.name for c in asset.clips if c is not picked]
        notes.append(f"clips not written (BVH holds one; --clip picks): {', '.join(rest)}")
    if picked is None:
        notes.append("no animation: one frame of the rest pose")
    grid = frame_time(picked)
    step = (grid or 1.0 / 30.0) if fps is None else 1.0 / float(fps)
    if not (math.isfinite(step) and step > 0):
        raise ValidationError(f"fps: expected a positive frame rate, got {fps}")
    if picked is not None:
        if fps is None and grid is None and picked.end > 0:
            notes.append("keys are not on one frame grid: sampled at 30 fps (--fps to change)")
        curved = [c for c in picked.channels if c.track.interpolation != "linear" or c.track.easing]
        if curved:
            modes = ", ".join(sorted({c.track.interpolation for c in curved}))
            notes.append(
                f"{len(curved)} track(s) ({modes}) sampled at {1.0 / step:.6g} fps; BVH frames "
                "interpolate linearly"
            )
    end = picked.end if picked is not None else 0.0
    count = math.floor(end / step + 0.01) + 1
    times = np.asarray(np.arange(count) * step, dtype=np.float64)
    chosen = _chosen(asset, joints_from, notes)
    skeleton = asset.skeleton
    where = {j: i for i, j in enumerate(chosen)}
    parent = np.full(len(chosen), -1, dtype=np.int32)
    for i, j in enumerate(chosen):
        p = int(skeleton.parents[j])
        while p >= 0 and p not in where:
            p = int(skeleton.parents[p])
        parent[i] = where.get(p, -1)

    def local(world: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        position, rotation, scales = transform.to_trs(world[..., chosen, :, :])
        position = position * scale
        up = np.maximum(parent, 0)
        inverse = quat.conjugate(rotation[..., up, :])
        rot = np.where((parent < 0)[:, None], rotation, quat.multiply(inverse, rotation))
        offset = quat.rotate(inverse, position - position[..., up, :])
        trans = np.where((parent < 0)[:, None], position, offset)
        return trans, quat.normalize(rot), scales

    rest_trans, _, rest_scale = local(local_to_model(skeleton)[None])
    pose = (
        sample(picked, skeleton, times)
        if picked is not None
        else skeleton.rest.broadcast_to((count,))
    )
    trans, rot, scales = local(local_to_model(skeleton, pose))
    moves = np.max(np.abs(trans - rest_trans), axis=0).max(axis=-1) > _MOVES
    names = _names([skeleton.names[j] for j in chosen], notes)
    animated = {c.target for c in picked.channels} if picked is not None else set()
    leaf = np.ones(len(chosen), dtype=bool)
    leaf[parent[parent >= 0]] = False
    channels: list[tuple[str, ...]] = []
    out: list[Channel] = []
    for i, j in enumerate(chosen):
        root = parent[i] < 0
        if leaf[i] and not root and not moves[i] and skeleton.names[j] not in animated:
            channels.append(())
            continue
        layout = ROOT_CHANNELS if root else (_POSITION if moves[i] else ()) + JOINT_CHANNELS
        channels.append(layout)
        if root or moves[i]:
            out.append(Channel(names[i], "translation", Track(times, trans[:, i])))
        out.append(Channel(names[i], "rotation", Track(times, rot[:, i])))
    _dropped(asset, picked, chosen, rest_scale, scales, notes)
    bvh_skeleton = Skeleton(tuple(names), parent, Pose.from_arrays(rest_trans[0]))
    name = picked.name if picked is not None else asset.name or "rest"
    return BvhExport(bvh_skeleton, Clip(name, tuple(out)), tuple(channels), step, tuple(notes))


def _names(names: list[str], notes: list[str]) -> list[str]:
    out: list[str] = []
    taken: set[str] = set()
    for n in names:
        new = bvh_name(n)
        while new in taken:
            new += "_"
        taken.add(new)
        out.append(new)
    renamed = [f"{a!r} -> {b!r}" for a, b in zip(names, out, strict=True) if a != b]
    if renamed:
        notes.append(f"renamed for BVH: {', '.join(renamed[:4])}{', ...' * (len(renamed) > 4)}")
    return out


def _dropped(
    asset: Asset,
    clip: Clip | None,
    chosen: list[int],
    rest_scale: np.ndarray,
    scales: np.ndarray,
    notes: list[str],
) -> None:
    """Notes on what the BVH does not carry."""
    kept = {asset.skeleton.names[j] for j in chosen}
    ancestors = {asset.skeleton.names[a] for j in chosen for a in asset.skeleton.ancestors(j)}
    channels = clip.channels if clip is not None else ()
    scaled = [
        c.target
        for c in channels
        if c.path == "scale" and np.any(np.abs(c.track.values - 1.0) > 1e-6)
    ]
    if scaled:
        notes.append(
            f"scale keys not carried (BVH has no scale) on {len(scaled)} node(s): "
            f"{', '.join(scaled[:4])}{', ...' * (len(scaled) > 4)}; joint positions keep "
            "their effect"
        )
    elif np.any(np.abs(np.concatenate([rest_scale, scales]) - 1.0) > 1e-6):
        notes.append("node scale folded into the joint offsets (BVH has no scale)")
    weights = [c.target for c in channels if c.path == "weights"]
    if weights:
        notes.append(f"morph weights not carried ({len(weights)} channel(s))")
    outside = sorted({c.target for c in channels if c.path != "weights"} - kept - ancestors)
    if outside:
        notes.append(
            f"animation of {len(outside)} node(s) outside the joints not carried: "
            f"{', '.join(outside[:4])}{', ...' * (len(outside) > 4)}"
        )
    if asset.meshes:
        notes.append("meshes, skin weights and morph targets not carried (BVH holds joints only)")
