"""``armatura ragdoll``: let a motion's figure go as a passive ragdoll; write the fall.

Load (a BVH in meters by :func:`armatura.app.units.read_bvh_in_meters`, or glTF / GLB), build
the ragdoll (:func:`armatura.physics.ragdoll_from_skeleton`; a glTF character's capsule radii
fitted to its skinned mesh, :func:`armatura.physics.fit.fitted_radii`), simulate from the pose and
velocity at ``--at`` (:func:`armatura.physics.passive_ragdoll`), write the baked clip (.glb /
.gltf, or .bvh in meters) and a preview, or write the MuJoCo model (``--export``, MJCF). Every
output path is checked before the simulation runs and all of them are written or none.

A push is ``JOINT:FX,FY,FZ@TIME``: a force (newtons, model frame, +Y up) on the body that
carries ``JOINT``, at the joint, for :data:`PUSH_SECONDS` from ``TIME`` seconds after release.

``active=True`` runs the active ragdoll instead (:func:`armatura.physics.active_ragdoll`: joint
servos and body pins follow the motion from ``--at``; ``--duration`` past the motion's end holds
its last pose). A hit is ``JOINT:IX,IY,IZ@TIME`` (active only): an impulse (N s, model frame) on
the middle of the capsule of the body that carries ``JOINT``, ``TIME`` seconds after the start;
that part goes limp and recovers (:class:`armatura.physics.Drive`). The report says how closely
the motion was followed (mean joint-angle error, the root's largest distance).
"""

from __future__ import annotations

import math
import os
import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from armatura.anim.clip import Clip
from armatura.anim.sample import sample
from armatura.app.motion_file import read_motion
from armatura.app.outputs import PREVIEW_SUFFIXES, all_or_none, check_outputs
from armatura.app.units import read_bvh_in_meters
from armatura.errors import ValidationError
from armatura.io import bvh, gltf
from armatura.io.files import replacing
from armatura.physics import Push, export_mjcf, passive_ragdoll, ragdoll_from_skeleton
from armatura.physics.active import ActiveResult, Hit, active_ragdoll, tracking_error
from armatura.physics.fit import fitted_radii
from armatura.physics.passive import PassiveResult, settle_time
from armatura.physics.ragdoll_spec import RagdollSpec
from armatura.render.preview import write_preview
from armatura.scene.model import Asset
from armatura.scene.motion_asset import motion_to_asset
from armatura.skeleton import Skeleton
from armatura.skeleton.fk import local_to_model

__all__ = ["PUSH_SECONDS", "RagdollReport", "parse_hit", "parse_push", "run_ragdoll"]

#: How long a ``--push`` force is held (s): a shove, not a blow.
PUSH_SECONDS = 0.1
_PUSH = re.compile(r"^(?P<joint>[^:@]+):(?P<force>[^@]+)@(?P<time>.+)$")


@dataclass(frozen=True, slots=True)
class RagdollReport:
    """What the job did: the files it wrote, the figure's ``bodies`` and ``joints`` (as MuJoCo
        counts them: the free root, each ball, each hinge), the ``timestep`` (s), ``settled`` (s
        after release when the kinetic energy fell under 1% of its peak for good; None if it
        never did), the lowest capsule point (m) and ``notes`` (the start lifted out of the
        floor, joints moved into their ranges); for the active ragdoll, ``joint_error`` (rad,
    the mean joint-angle error from the motion as the ragdoll can take it) and ``root_error``
    (m, the root's largest distance from the motion's)."""

    written: tuple[Path, ...]
    bodies: int
    joints: int
    timestep: float | None = None
    settled: float | None = None
    lowest: float | None = None
    notes: tuple[str, ...] = field(default=())
    joint_error: float | None = None
    root_error: float | None = None


def _parse(
    text: str, skeleton: Skeleton, label: str, what: str, noun: str
) -> tuple[str, tuple[float, float, float], float]:
    m = _PUSH.match(text.strip())
    if m is None:
        raise ValidationError(f"{label}: expected JOINT:{what}@TIME, got {text!r}")
    joint = m.group("joint").strip()
    if joint not in skeleton.names:
        near = ", ".join(skeleton.names[:8]) + (", ..." if len(skeleton.names) > 8 else "")
        raise ValidationError(f"{label} {text!r}: no joint {joint!r}; joints are: {near}")
    try:
        vector = tuple(float(x) for x in m.group("force").split(","))
        time = float(m.group("time"))
    except ValueError:
        raise ValidationError(
            f"{label}: expected JOINT:{what}@TIME (numbers), got {text!r}"
        ) from None
    if len(vector) != 3:
        raise ValidationError(f"{label} {text!r}: expected three {noun} components {what}")
    if not all(math.isfinite(x) for x in (*vector, time)):
        raise ValidationError(f"{label} {text!r}: expected finite numbers, got NaN or inf")
    if time < 0:
        raise ValidationError(f"{label} {text!r}: expected a time >= 0 s after release")
    return joint, (vector[0], vector[1], vector[2]), time


def parse_push(text: str, skeleton: Skeleton) -> tuple[str, tuple[float, float, float], float]:
    """``"LeftHand:0,0,300@0.5"`` -> ``("LeftHand", (0, 0, 300), 0.5)``; ValidationError for
    an unknown joint, a malformed force or time, or a number that is not finite."""
    joint, force, time = _parse(text, skeleton, "push", "FX,FY,FZ", "force")
    return joint, force, time


def parse_hit(text: str, skeleton: Skeleton) -> tuple[str, tuple[float, float, float], float]:
    """``"LeftElbow:0,0,5@1"`` -> ``("LeftElbow", (0, 0, 5), 1.0)`` (an impulse, N s), with
    the errors of :func:`parse_push`."""
    return _parse(text, skeleton, "hit", "IX,IY,IZ", "impulse")


def _hits(spec: RagdollSpec, texts: Sequence[str]) -> list[Hit]:
    body_of = spec.body_of()
    out = []
    for text in texts:
        joint, impulse, time = parse_hit(text, spec.skeleton)
        b = int(body_of[spec.skeleton.index(joint)])
        if b < 0:
            raise ValidationError(f"hit {text!r}: joint {joint!r} is not part of the ragdoll")
        middle = spec.capsule[b].mean(axis=0)
        out.append(Hit(b, (middle[0], middle[1], middle[2]), impulse, time))
    return out


def _pushes(spec: RagdollSpec, texts: Sequence[str]) -> list[Push]:
    skeleton = spec.skeleton
    model = local_to_model(skeleton)
    body_of = spec.body_of()
    out = []
    for text in texts:
        joint, force, time = parse_push(text, skeleton)
        j = skeleton.index(joint)
        b = int(body_of[j])
        if b < 0:
            raise ValidationError(f"push {text!r}: joint {joint!r} is not part of the ragdoll")
        point = (np.linalg.inv(model[spec.body_joint[b]]) @ model[j])[:3, 3]
        out.append(Push(b, (point[0], point[1], point[2]), force, time, PUSH_SECONDS))
    return out


def _load(path: Path) -> tuple[Skeleton, Clip, float, Asset | None, list[str]]:
    notes: list[str] = []
    if path.suffix.lower() == ".bvh":
        data, _units = read_bvh_in_meters(path, notes=notes)
        return data.skeleton, data.clip, data.frame_time, None, notes
    motion = read_motion(path)
    return motion.skeleton, motion.clip, motion.frame_time or 1.0 / 30.0, motion.asset, notes


def run_ragdoll(
    path: str | os.PathLike[str],
    *,
    at: float | None = None,
    duration: float = 5.0,
    pushes: Sequence[str] = (),
    active: bool = False,
    hits: Sequence[str] = (),
    output: str | os.PathLike[str] | None = None,
    preview: str | os.PathLike[str] | None = None,
    export: str | os.PathLike[str] | None = None,
    mass: float = 75.0,
    progress: Callable[[int, int], None] | None = None,
) -> RagdollReport:
    """Run the job (module doc): ``output`` (.glb, .gltf or .bvh) needs ``at``; ``export``
    (.xml) writes the MuJoCo model of the ragdoll at ``at`` (the first frame if None);
    ``active`` follows the motion with servos and pins, ``hits`` knock it (active only)."""
    source = Path(path)
    if output is None and export is None:
        raise ValidationError("ragdoll: expected -o OUT.glb|.bvh or --export MODEL.xml")
    if preview is not None and output is None:
        raise ValidationError("preview: needs -o OUT (the motion it shows)")
    if output is not None and at is None:
        raise ValidationError("at: expected --at T (seconds into the motion) with -o")
    if hits and not active:
        raise ValidationError("hit: needs --active (a hit knocks the active ragdoll's muscles)")
    paths = check_outputs(
        output=(output, (".glb", ".gltf", ".bvh")),
        preview=(preview, PREVIEW_SUFFIXES),
        export=(export, (".xml",)),
    )
    if at is not None and not math.isfinite(at):
        raise ValidationError(f"at: expected a finite time in seconds, got {at}")
    skeleton, clip, frame_time, asset, notes = _load(source)
    spec = ragdoll_from_skeleton(skeleton, total_mass=mass)
    if asset is not None and asset.skins:
        fitted = fitted_radii(asset, spec)
        if fitted:
            spec = ragdoll_from_skeleton(skeleton, total_mass=mass, radii=fitted)
            notes.append(f"capsule radii of {len(fitted)} bodies fitted to the skinned mesh")
    joints = int(spec.hinge_body.size) + sum(k in ("free", "ball") for k in spec.joint_type)
    fps = round(1.0 / frame_time, 6)
    written: list[Path] = []
    with all_or_none(*paths.values()):
        if export is not None:
            start = sample(clip, skeleton, np.array([clip.start if at is None else at]))[0]
            with replacing(paths["export"]) as tmp:
                tmp.write_text(export_mjcf(spec, start))
            written.append(paths["export"])
        if output is None:
            return RagdollReport(tuple(written), spec.body_count, joints, notes=tuple(notes))
        assert at is not None
        fitted_errors: tuple[float, float] | None = None
        if active:
            followed = active_ragdoll(
                spec, clip, at, duration=duration, fps=fps, pushes=_pushes(spec, pushes),
                hits=_hits(spec, hits),
            )  # fmt: skip
            angle, root = tracking_error(spec, followed)
            fitted_errors = (float(angle.mean()), float(root.max()))
            result: ActiveResult | PassiveResult = followed
        else:
            result = passive_ragdoll(
                spec, clip, at, duration=duration, fps=fps, pushes=_pushes(spec, pushes)
            )
        if result.lifted > 0:
            notes.append(
                f"the pose at {at:g} s reaches {100 * result.lifted:.1f} cm into the floor: lifted"
            )
        if result.clamped:
            notes.append(f"{result.clamped} joint(s) moved into their ranges at the start")
        if result.capped:
            notes.append(f"{result.capped} start velocities slowed to the ragdoll's top speed")
        out = paths["output"]
        if out.suffix.lower() == ".bvh":
            bvh.write(out, skeleton, result.clip, frame_time=frame_time)
        else:
            gltf.write(out, motion_to_asset(skeleton, result.clip), report=lambda _note: None)
        written.append(out)
        if preview is not None:
            world = local_to_model(skeleton, sample(result.clip, skeleton, result.times))
            step = max(1, round(fps / 30.0))
            write_preview(
                preview, world[::step, :, :3, 3], skeleton.parents, fps=fps / step,
                names=skeleton.names, progress=progress,
            )  # fmt: skip
            written.append(paths["preview"])
    return RagdollReport(
        tuple(written),
        spec.body_count,
        joints,
        timestep=result.timestep,
        settled=None if active else settle_time(result.times, result.kinetic),
        lowest=float(result.lowest.min()),
        notes=tuple(notes),
        joint_error=None if fitted_errors is None else fitted_errors[0],
        root_error=None if fitted_errors is None else fitted_errors[1],
    )
