"""glTF animations to :class:`~armatura.anim.clip.Clip` objects bound to the asset's joints.

Checked, each with its pointer: sampler inputs are FLOAT scalars, non-negative and strictly
increasing; outputs have the type of the channel's path and ``count = keys`` (``x 3`` for
CUBICSPLINE, ``x morph targets`` for weights); channel targets and paths are valid and no
(node, path) is animated twice. A channel without ``target.node`` is skipped with a warning
(the specification says to ignore it).

STEP and LINEAR rotation keys are normalized (LINEAR is then a slerp on the short arc, the
specification's formula); CUBICSPLINE rotations keep their raw values and tangents and are
normalized after interpolation, as the specification says.
"""

from __future__ import annotations

import warnings

import numpy as np

from armatura.anim.clip import Channel, ChannelPath, Clip
from armatura.anim.track import Interpolation, Track
from armatura.errors import ArmaturaWarning, ValidationError
from armatura.io.gltf.accessors import FLOAT, FLOAT_OR_NORMALIZED, Accessors
from armatura.io.gltf.document import Ref
from armatura.math import quat

__all__ = ["read_clips"]

INTERPOLATIONS: dict[str, Interpolation] = {
    "STEP": "step",
    "LINEAR": "linear",
    "CUBICSPLINE": "cubicspline",
}
#: path -> (accessor type, allowed component kinds, value shape per key)
OUTPUTS = {
    "translation": ("VEC3", FLOAT),
    "rotation": ("VEC4", FLOAT_OR_NORMALIZED),
    "scale": ("VEC3", FLOAT),
    "weights": ("SCALAR", FLOAT_OR_NORMALIZED),
}
UNIT_TOLERANCE = 1e-3


def _times(acc: Accessors, sampler: Ref) -> np.ndarray:
    index = sampler.index("input", len(acc), "accessors", required=True)
    assert index is not None
    times = acc.read(index, sampler, "input", types=("SCALAR",), kinds=FLOAT)
    where = sampler.member("input")
    if times[0] < 0.0:
        raise where.error(f"key 0 is at {float(times[0])!r} s; key times must be >= 0")
    step = np.diff(times)
    if np.any(step <= 0.0):
        k = int(np.flatnonzero(step <= 0.0)[0]) + 1
        raise where.error(
            f"key {k} at {float(times[k])!r} s is not after key {k - 1} at "
            f"{float(times[k - 1])!r} s (key times must increase strictly)"
        )
    return times


def _interpolation(sampler: Ref) -> Interpolation:
    name = sampler.string("interpolation", default="LINEAR")
    if name not in INTERPOLATIONS:
        raise sampler.error(
            f"interpolation {name!r} is not one of {', '.join(INTERPOLATIONS)}", "interpolation"
        )
    return INTERPOLATIONS[name]


def _values(
    acc: Accessors,
    sampler: Ref,
    path: str,
    keys: int,
    mode: Interpolation,
    targets: int,
) -> np.ndarray:
    """The output accessor as ``(K, ...)`` values (``(K, 3, ...)`` for cubicspline)."""
    index = sampler.index("output", len(acc), "accessors", required=True)
    assert index is not None
    kind, kinds = OUTPUTS[path]
    raw = acc.read(index, sampler, "output", types=(kind,), kinds=kinds)
    per_key = 3 if mode == "cubicspline" else 1
    width = targets if path == "weights" else 1
    expected = keys * per_key * width
    if raw.shape[0] != expected:
        detail = f"{keys} keys"
        if per_key == 3:
            detail += " x 3 for CUBICSPLINE"
        if path == "weights":
            detail += f" x {targets} morph targets"
        raise sampler.error(
            f"accessor {index} has count {raw.shape[0]}, expected {expected} ({detail})", "output"
        )
    element = (targets,) if path == "weights" else raw.shape[1:]
    shape = (keys, 3, *element) if per_key == 3 else (keys, *element)
    values = raw.reshape(shape)
    if path == "rotation" and mode != "cubicspline":
        norm = np.linalg.norm(values, axis=-1)
        if np.any(norm < 1e-12):
            k = int(np.flatnonzero(norm < 1e-12)[0])
            raise sampler.error(f"key {k} is the zero quaternion", "output")
        off = np.abs(norm - 1.0) > UNIT_TOLERANCE
        if np.any(off) and acc.info(index).component == 5126:
            warnings.warn(
                f"{sampler.file}:{sampler.pointer}/output: {int(off.sum())} rotation keys "
                "were not unit quaternions and were normalized",
                ArmaturaWarning,
                stacklevel=5,
            )
        values = quat.normalize(values)
    return values


def _clip(acc: Accessors, animation: Ref, joint_names: list[str], target_counts: list[int]) -> Clip:
    samplers = animation.objects("samplers", required=True)
    checked = [(_times(acc, s), _interpolation(s)) for s in samplers]
    channels: list[Channel] = []
    seen: dict[tuple[int, str], int] = {}
    for c, ref in enumerate(animation.objects("channels", required=True)):
        s = ref.index("sampler", len(samplers), "samplers", required=True, owner="the animation")
        target = ref.obj("target", required=True)
        assert s is not None and target is not None
        path = target.string("path", required=True)
        if path not in OUTPUTS:
            raise target.error(f"path {path!r} is not one of {', '.join(OUTPUTS)}", "path")
        node = target.index("node", len(joint_names), "nodes")
        if node is None:
            warnings.warn(
                f"{ref.file}:{ref.pointer}/target: channel without a node is ignored",
                ArmaturaWarning,
                stacklevel=4,
            )
            continue
        if (node, path) in seen:
            raise ref.error(f"node {node} {path} is already animated by channel {seen[node, path]}")
        seen[node, path] = c
        if path == "weights" and target_counts[node] == 0:
            raise target.error(
                f"node {node} has no mesh with morph targets; it has no weights to animate",
                "node",
            )
        times, mode = checked[s]
        values = _values(acc, samplers[s], path, times.size, mode, target_counts[node])
        try:
            track = Track(times, values, mode)
            channels.append(Channel(joint_names[node], _path(path), track))
        except ValidationError as exc:  # not expected after the checks above
            raise samplers[s].error(str(exc)) from None
    return Clip(animation.string("name") or "", tuple(channels))


def _path(path: str) -> ChannelPath:
    if path == "translation":
        return "translation"
    if path == "rotation":
        return "rotation"
    if path == "scale":
        return "scale"
    return "weights"


def read_clips(
    doc: Ref, acc: Accessors, joint_names: list[str], target_counts: list[int]
) -> list[Clip]:
    """Every animation as a clip; channels target ``joint_names[node]``.

    ``target_counts[node]`` is the number of morph targets of the node's mesh (0 for none).
    """
    return [_clip(acc, a, joint_names, target_counts) for a in doc.objects("animations")]
