"""``armatura face solve``: tracked face landmarks in; a face asset with a weights clip out.

The job, step by step (each step a library call):

1. **Landmarks** (:func:`armatura.io.landmark_files.read_landmarks`): CSV ``frame,id,x,y,z``,
   ``id`` a vertex index of the face mesh, times ``frame / fps``.
2. **The face** (:func:`face_model`): the procedural head (:func:`armatura.face.procedural_head`;
   its 52 ARKit targets are solved, the Oculus visemes, which are sums of them, stay 0) or the
   first mesh node with morph targets of a user's glTF (:func:`armatura.io.gltf.read`; vertex
   ids over its primitives in order, concatenated; every target solved unless ``targets``
   names some).
3. **Solve** (:func:`armatura.capture.face_solve.solve_face`): head pose, then bounded least
   squares in [0, 1], smoothed over time with no lag.
4. **Output**: the face asset with one clip, ``face_solve``: the mesh node's ``weights``
   (LINEAR) as lip sync writes them (:func:`armatura.face.asset.head_asset`), and for the
   procedural head the head pose on its ``head`` joint (``pose_channels``). A user's asset keeps
   its own node transforms: the pose is solved (so it does not leak into the weights) but not
   written.
"""

from __future__ import annotations

import dataclasses
import math
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from armatura._checks import Float
from armatura.anim.clip import Channel, Clip
from armatura.anim.track import Track
from armatura.app.outputs import all_or_none, check_outputs
from armatura.capture.face_solve import FaceSolve, solve_face
from armatura.errors import UnsupportedError, ValidationError
from armatura.face.arkit import ARKIT_BLENDSHAPES
from armatura.face.asset import head_asset
from armatura.face.head import procedural_head
from armatura.io import gltf
from armatura.io.landmark_files import Landmarks, read_landmarks
from armatura.math import quat
from armatura.scene.model import Asset

__all__ = ["FaceModel", "FaceSolveResult", "face_model", "run_face_solve"]

CLIP = "face_solve"


@dataclass(frozen=True, slots=True)
class FaceModel:
    """A face to solve on: ``neutral (V, 3)``, ``deltas (M, V, 3)`` of targets ``names``;
    ``solve (M,)`` marks the targets solved; ``node`` is the mesh node's joint name in
    ``asset`` (None for the procedural head, whose asset is built after the solve)."""

    name: str
    neutral: Float
    deltas: Float
    names: tuple[str, ...]
    solve: np.ndarray
    asset: Asset | None
    node: str | None


def face_model(
    face: str | os.PathLike[str] | None = None, *, targets: Sequence[str] | None = None
) -> FaceModel:
    """The face of step 2 (see the module docstring)."""
    if face is None:
        head = procedural_head()
        names = head.target_names
        chosen = np.isin(names, ARKIT_BLENDSHAPES)
        model = FaceModel(
            "the procedural head", head.positions, head.target_positions, names, chosen, None, None
        )
    else:
        asset = gltf.read(face)
        nodes = [
            (i, m)
            for i, m in enumerate(asset.node_mesh)
            if m is not None and asset.meshes[m].target_count
        ]
        if not nodes:
            raise UnsupportedError(f"{face}: no mesh has morph targets to solve for")
        node, mesh_index = nodes[0]
        mesh = asset.meshes[mesh_index]
        count = mesh.target_count
        names = mesh.target_names or tuple(f"target{k}" for k in range(count))
        neutral = np.concatenate([p.positions for p in mesh.primitives])
        deltas = np.stack(
            [
                np.concatenate([p.targets[k].positions for p in mesh.primitives])
                for k in range(count)
            ]
        )
        joint = int(np.flatnonzero(asset.node_of_joint == node)[0])
        model = FaceModel(
            f"{Path(face).name} ({mesh.name or 'mesh'})",
            neutral,
            deltas,
            names,
            np.ones(count, dtype=bool),
            asset,
            asset.skeleton.names[joint],
        )
    if targets is not None:
        unknown = [t for t in targets if t not in model.names]
        if unknown or not targets:
            shown = ", ".join(model.names[:8]) + (", ..." if len(model.names) > 8 else "")
            raise ValidationError(
                f"targets: expected names of {model.name}'s targets ({shown}), "
                f"got {', '.join(unknown) or 'none'}"
            )
        model = dataclasses.replace(model, solve=np.isin(model.names, list(targets)))
    return model


def pose_channels(times: Float, solved: FaceSolve, joint: str = "head") -> tuple[Channel, ...]:
    """The head pose as ``rotation`` and ``translation`` channels (LINEAR) of ``joint``."""
    q = quat.normalize(solved.rotation)
    sign = np.where(np.sum(q[1:] * q[:-1], axis=-1) < 0, -1.0, 1.0)  # one hemisphere: short arcs
    q = q * np.concatenate([[1.0], np.cumprod(sign)])[:, None]
    return (
        Channel(joint, "rotation", Track(times, q, "linear")),
        Channel(joint, "translation", Track(times, solved.translation, "linear")),
    )


@dataclass(frozen=True, slots=True)
class FaceSolveResult:
    """What the job did; :meth:`summary` is what the CLI prints."""

    output: Path
    source: Path
    landmarks: Landmarks
    fps: float
    face: str
    names: tuple[str, ...]
    solved: FaceSolve
    pose_written: bool

    def summary(self) -> list[str]:
        marks = self.landmarks
        frames = len(marks.frames)
        span = (marks.frames[-1] - marks.frames[0]) / self.fps
        residual = self.solved.residual * 1000.0
        unseen = [n for n, seen in zip(self.names, self.solved.observed, strict=True) if not seen]
        lines = [
            f"{self.source.name}: {frames} frames of {marks.ids.size} landmarks, "
            f"{span:.2f} s at {self.fps:g} fps",
            f"solved {len(self.names)} targets of {self.face}",
        ]
        if unseen:
            lines.append("no landmark shows (weight 0): " + ", ".join(unseen))
        lines.append(
            f"landmark residual: RMS {float(np.mean(residual)):.2f} mm per frame on average, "
            f"{float(np.max(residual)):.2f} mm at worst"
        )
        turn = np.degrees(quat.angle_between(self.solved.rotation, quat.identity()))
        lines.append(f"head pose: turned up to {float(np.max(turn)):.1f} deg" + (
            ", written to the head joint" if self.pose_written else " (not written)"
        ))  # fmt: skip
        if not self.solved.converged:
            lines.append("warning: the solver stopped short of its tolerance on some frames")
        lines.append(f"wrote {self.output}")
        return lines


def run_face_solve(
    source: str | os.PathLike[str],
    output: str | os.PathLike[str],
    *,
    face: str | os.PathLike[str] | None = None,
    fps: float = 30.0,
    smoothing: float = 0.04,
    damping: float = 1e-3,
    pose: bool = True,
    targets: Sequence[str] | None = None,
) -> FaceSolveResult:
    """Run the job (see the module docstring) and write ``output`` (.glb or .gltf)."""
    out = check_outputs(output=(output, (".glb", ".gltf")))["output"]
    if not (math.isfinite(fps) and 0.0 < fps <= 1000.0):
        raise ValidationError(f"fps: expected a frame rate in (0, 1000], got {fps:g}")
    if not (math.isfinite(smoothing) and smoothing >= 0.0):
        raise ValidationError(f"smoothing: expected a time >= 0 s, got {smoothing:g}")
    marks = read_landmarks(source)
    model = face_model(face, targets=targets)
    vertices = model.neutral.shape[0]
    if marks.ids[-1] >= vertices:
        raise ValidationError(
            f"{source}: landmark id {int(marks.ids[-1])} is not a vertex of {model.name} "
            f"({vertices} vertices: ids 0..{vertices - 1})"
        )
    times = marks.times(fps)
    chosen = np.flatnonzero(model.solve)
    solved = solve_face(
        marks.positions,
        model.neutral[marks.ids],
        model.deltas[chosen][:, marks.ids],
        times=times,
        smoothing=smoothing,
        damping=damping,
        pose=pose,
    )
    weights = np.zeros((times.size, len(model.names)))
    weights[:, chosen] = solved.weights
    times = times - times[0]  # the clip starts at its first frame
    if model.asset is None:
        asset = head_asset(procedural_head(), times, weights, name=CLIP)
        if pose:
            clip = asset.clips[0]
            asset = dataclasses.replace(
                asset, clips=(Clip(CLIP, (*clip.channels, *pose_channels(times, solved))),)
            )
    else:
        clip = Clip(CLIP, (Channel(str(model.node), "weights", Track(times, weights, "linear")),))
        others = tuple(c for c in model.asset.clips if c.name != CLIP)
        asset = dataclasses.replace(model.asset, clips=(clip, *others))
    with all_or_none(out):
        gltf.write(out, asset, report=lambda _note: None)
    return FaceSolveResult(
        out,
        Path(source),
        marks,
        fps,
        model.name,
        tuple(model.names[k] for k in chosen),
        solved,
        pose and model.asset is None,
    )
