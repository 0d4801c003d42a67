"""``armatura ik FILE --chain A:B --target x,y,z [-o OUT]``: IK on a motion file.

:func:`solve_file` samples the motion at the chosen frames (BVH: frame ``k`` at
``k * frame_time``; glTF: the ``k``-th distinct key time of the first clip, or the rest pose at
0 s when there is none), solves the chain toward the target (model space, file units) at each
of them, and writes the whole motion, sampled at every frame, with the solved joints' rotations
replaced at those frames (``.bvh``: the file's channels, or the layout ``convert`` writes for a
glTF; ``.json``: armatura-clip).
"""

from __future__ import annotations

import dataclasses
import difflib
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike

from armatura._checks import Float
from armatura.anim.clip import Channel, Clip
from armatura.anim.sample import sample
from armatura.anim.track import Track
from armatura.errors import ParseError, ValidationError
from armatura.ik.ccd import ccd
from armatura.ik.fabrik import fabrik
from armatura.ik.jacobian import dls
from armatura.ik.limits import Limits
from armatura.ik.presets import humanoid_limits
from armatura.ik.result import IKResult
from armatura.ik.two_bone import two_bone
from armatura.io import bvh, clip_json, gltf
from armatura.io.bvh.from_asset import asset_to_bvh
from armatura.scene.model import Asset
from armatura.skeleton import Pose, Skeleton

__all__ = [
    "LIMITS",
    "OUTPUTS",
    "SOLVERS",
    "IKMotion",
    "IKSolveResult",
    "load_ik_motion",
    "parse_chain",
    "pick_frames",
    "solve_file",
]

OUTPUTS = (".bvh", ".json")
SOLVERS = ("fabrik", "ccd", "dls", "two_bone")
LIMITS = ("human", "none")
_GLTF = (".gltf", ".glb")


@dataclass(frozen=True, slots=True)
class IKMotion:
    """A motion as IK sees it: the skeleton, the clip and its frame ``times`` (BVH: every
    frame; glTF: every distinct key time), and what writing it back needs."""

    skeleton: Skeleton
    clip: Clip
    times: Float
    channels: tuple[tuple[str, ...], ...] | None
    frame_time: float | None
    asset: Asset | None = None


@dataclass(frozen=True, slots=True)
class IKSolveResult:
    """What :func:`solve_file` did: the chain, the solver and limits used, the frames solved
    (indices and times) and the solver's result at each, where it wrote, and notes on what a
    glTF -> BVH write could not carry."""

    chain: tuple[str, ...]
    solver: str
    limits: str  # "none", or "human (...)" naming the joints that got a preset
    frames: np.ndarray
    times: Float
    result: IKResult
    output: Path | None
    notes: tuple[str, ...] = ()

    @property
    def reached(self) -> int:
        return int(np.sum(self.result.reached))


def load_ik_motion(file: str | os.PathLike[str]) -> IKMotion:
    """Read a .bvh, .gltf or .glb for IK (see :class:`IKMotion`)."""
    path = Path(file)
    suffix = path.suffix.lower()
    if suffix == ".bvh":
        data = bvh.read(path)
        times = np.arange(data.frame_count, dtype=np.float64) * data.frame_time
        return IKMotion(data.skeleton, data.clip, times, data.channels, data.frame_time)
    if suffix in _GLTF:
        asset = gltf.read(path)
        clip = asset.clips[0] if asset.clips else Clip(asset.name or path.stem, ())
        keys = [c.track.times for c in clip.channels if c.path != "weights"]
        times = np.unique(np.concatenate(keys)) if keys else np.zeros(1)
        times = np.asarray(times, dtype=np.float64)
        return IKMotion(asset.skeleton, clip, times, None, None, asset)
    raise ParseError(
        path, f"unsupported file type {path.suffix or '(none)'!r}; expected .bvh, .gltf or .glb"
    )


def pick_frames(frames: str | Sequence[int], count: int) -> np.ndarray:
    """``"all"``, ``"0,10,20"`` or frame indices in ``[0, count)``: sorted, without repeats."""
    if isinstance(frames, str):
        if frames.strip().lower() == "all":
            return np.arange(count)
        parts = [p.strip() for p in frames.split(",")]
        for part in parts:
            if not part.isdigit():
                raise ValidationError(
                    f"frames: expected 'all' or comma-separated frame numbers >= 0, got {part!r}"
                )
        picked = [int(p) for p in parts]
    else:
        picked = [int(f) for f in frames]
        if not picked or min(picked) < 0:
            raise ValidationError(f"frames: expected frame numbers >= 0, got {list(frames)!r}")
    for f in picked:
        if f >= count:
            raise ValidationError(
                f"frames: frame {f} is out of range (the motion has {count} frames, "
                f"0 to {count - 1})"
            )
    return np.unique(np.array(picked, dtype=np.intp))


def _joint(skeleton: Skeleton, name: str) -> int:
    if name in skeleton.names:
        return skeleton.names.index(name)
    near = difflib.get_close_matches(name, skeleton.names, n=3)
    hint = f"; did you mean {', '.join(repr(n) for n in near)}?" if near else ""
    raise ValidationError(
        f"chain: unknown joint {name!r}{hint} (`armatura info FILE` lists the joints)"
    )


def parse_chain(chain: str | Sequence[str], skeleton: Skeleton) -> list[int]:
    """``"Start:End"`` (or ``(start, end)``) to the joint indices from Start down to its
    descendant End."""
    parts = [p.strip() for p in chain.split(":")] if isinstance(chain, str) else list(chain)
    if len(parts) != 2 or not all(parts):
        raise ValidationError(f"chain: expected START:END (two joint names), got {chain!r}")
    start, end = (_joint(skeleton, p) for p in parts)
    if start == end:
        raise ValidationError(f"chain: expected two different joints, got {chain!r}")
    if start not in skeleton.ancestors(end):
        raise ValidationError(
            f"chain: {parts[1]!r} is not a descendant of {parts[0]!r} (the chain runs from a "
            "joint down to one below it)"
        )
    return skeleton.chain(start, end)


def _target(target: ArrayLike) -> Float:
    try:
        goal = np.asarray(target, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValidationError(
            f"target: expected three finite numbers x,y,z, got {target!r}"
        ) from None
    if goal.shape != (3,) or not np.all(np.isfinite(goal)):
        raise ValidationError(f"target: expected three finite numbers x,y,z, got {target!r}")
    return goal


def _human_limits(skeleton: Skeleton, chain: list[int]) -> tuple[Limits, str]:
    """The humanoid presets as per-joint Limits, and which joints of the chain got one."""
    table = humanoid_limits(skeleton)
    named = [f"{skeleton.names[j]} {table[j].kind}" for j in chain[:-1] if j in table]
    note = ", ".join(named) if named else "no joint of the chain matches a preset: free"
    return Limits.from_joints([table.get(j) for j in range(len(skeleton))]), note


def _solve(
    solver: str,
    skeleton: Skeleton,
    pose: Pose,
    chain: list[int],
    target: Float,
    limits: Limits | None,
) -> IKResult:
    if solver == "two_bone":
        if len(chain) != 3:
            names = ", ".join(skeleton.names[j] for j in chain)
            raise ValidationError(
                f"solver two_bone: expected a chain of 3 joints (root, middle, end), got "
                f"{len(chain)}: {names}"
            )
        return two_bone(skeleton, pose, chain, target, limits=limits)
    solvers: dict[str, Callable[..., IKResult]] = {"fabrik": fabrik, "ccd": ccd, "dls": dls}
    return solvers[solver](skeleton, pose, chain, target, limits=limits)


def _solved_clip(motion: IKMotion, frames: np.ndarray, chain: list[int], result: IKResult) -> Clip:
    """The motion sampled at every frame, the chain's rotations replaced at ``frames``."""
    full = sample(motion.clip, motion.skeleton, motion.times)
    rotation = full.rotation.copy()
    rotation[np.ix_(frames, np.array(chain[:-1], dtype=np.intp))] = result.rotations_local
    arrays = {"translation": full.translation, "rotation": rotation, "scale": full.scale}
    index = {n: j for j, n in enumerate(motion.skeleton.names)}
    channels = []
    animated = set()
    for c in motion.clip.channels:
        if c.path == "weights" or c.target not in index:
            channels.append(c)
            continue
        animated.add((index[c.target], c.path))
        values = arrays[c.path][:, index[c.target]]
        channels.append(Channel(c.target, c.path, Track(motion.times, values)))
    for j in chain[:-1]:
        if (j, "rotation") not in animated:
            track = Track(motion.times, rotation[:, j])
            channels.append(Channel(motion.skeleton.names[j], "rotation", track))
    return Clip(motion.clip.name, tuple(channels))


def solve_file(
    file: str | os.PathLike[str],
    *,
    chain: str | Sequence[str],
    target: ArrayLike,
    frames: str | Sequence[int] = "all",
    solver: Literal["fabrik", "ccd", "dls", "two_bone"] = "fabrik",
    limits: Literal["human", "none"] = "none",
    output: str | os.PathLike[str] | None = None,
) -> IKSolveResult:
    """Solve ``chain`` toward ``target`` at ``frames`` of ``file`` and, with ``output``
    (.bvh or .json), write the motion (see the module docstring)."""
    goal = _target(target)
    out = None if output is None else Path(output)
    if out is not None and out.suffix.lower() not in OUTPUTS:
        raise ParseError(
            out, f"unsupported output type {out.suffix or '(none)'!r}; expected .bvh or .json"
        )
    if solver not in SOLVERS:
        raise ValidationError(f"solver: expected one of {', '.join(SOLVERS)}, got {solver!r}")
    if limits not in LIMITS:
        raise ValidationError(f"limits: expected one of {', '.join(LIMITS)}, got {limits!r}")
    motion = load_ik_motion(file)
    joints = parse_chain(chain, motion.skeleton)
    picked = pick_frames(frames, len(motion.times))
    pose = sample(motion.clip, motion.skeleton, motion.times[picked])
    bounds, which = None, "none"
    if limits == "human":
        bounds, which = _human_limits(motion.skeleton, joints)
        which = f"human ({which})"
    result = _solve(solver, motion.skeleton, pose, joints, goal, bounds)
    notes: tuple[str, ...] = ()
    if out is not None:
        clip = _solved_clip(motion, picked, joints, result)
        if out.suffix.lower() == ".json":
            clip_json.write(out, clip, motion.skeleton)
        elif motion.asset is None:
            bvh.write(
                out, motion.skeleton, clip, channels=motion.channels, frame_time=motion.frame_time
            )
        else:  # glTF to BVH: the layout `armatura convert` writes
            export = asset_to_bvh(dataclasses.replace(motion.asset, clips=(clip,)))
            notes = export.notes
            bvh.write(
                out, export.skeleton, export.clip, channels=export.channels,
                frame_time=export.frame_time,
            )  # fmt: skip
    names = tuple(motion.skeleton.names[j] for j in joints)
    return IKSolveResult(names, solver, which, picked, motion.times[picked], result, out, notes)
