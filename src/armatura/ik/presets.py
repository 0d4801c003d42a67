"""Human joint limits: a preset table and a mapper from a skeleton's joint names.

**Canonical frame of the table.** Every entry of :data:`HUMAN_LIMITS` is written in a canonical
joint frame: the bone (joint to child) along ``+Y``, the flexion axis ``+X`` (a positive rotation
about ``+X`` is flexion), so a cone's ``axis`` is ``+Y``, its ``ref`` ``+X`` and its second
swing coordinate is about ``axis x ref = -Z``. Rigs whose joints are built that way (bone along
+Y, as Mixamo and many DCC rigs) can use the table as is. For other rigs
:func:`humanoid_limits` with ``axes_from_rest=True`` re-derives the axes from the rest pose,
assuming the rest pose is a **T-pose** in the model frame of ``docs/conventions.md``: +Y up,
the character facing +Z (its left side on +X), arms out along +/-X, palms down (thumbs forward),
legs down, feet forward. Per joint, ``axis`` = the rest bone direction ``d``, ``ref`` = the
flexion axis ``d x f`` with ``f`` the anatomical flexion direction in the model frame (forward
+Z for spine, neck, head, clavicle protraction, shoulder, elbow, hip; backward -Z for the knee;
down -Y for wrist, fingers, ankle plantarflexion and toes), both written in the joint's
rest-local frame.

**Signs.** The first swing coordinate (about ``ref``) and hinge angles are flexion-positive on
both sides. The second swing coordinate (about ``axis x ref``) and the twist are mirror images:
on the left side positive means adduction (towards the midline) and internal rotation, on the
right side abduction and external rotation; the ``_r`` entries are the mirrored ``_l`` ones.

Sources (active range of motion of healthy adults, degrees): American Academy of Orthopaedic
Surgeons (AAOS), *Joint Motion: Method of Measuring and Recording* (1965); Norkin & White,
*Measurement of Joint Motion: A Guide to Goniometry*, 5th ed. (2016); Kapandji, *The Physiology
of the Joints*, vols 1-3. Animation ranges are kept at or inside them where noted per joint.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from math import cos, radians, sin

import numpy as np

from armatura.errors import ValidationError
from armatura.ik.limits import JointLimit
from armatura.math import quat
from armatura.skeleton import Skeleton, local_to_model
from armatura.skeleton.bone_map import find_bone_map

__all__ = [
    "FLEXION_DIRECTION", "HUMAN_LIMITS", "ROLE_PRESETS", "SOURCES", "humanoid_limits", "preset_key",
]  # fmt: skip

_Y = (0.0, 1.0, 0.0)
_X = (1.0, 0.0, 0.0)


def _quarter_ellipses(
    a: tuple[float, float], b: tuple[float, float]
) -> tuple[tuple[float, float], ...]:
    """Convex CCW polygon (radians) through ``(a_hi, 0), (0, b_hi), (a_lo, 0), (0, b_lo)``:
    four quarter ellipses (degrees in), sampled every 22.5 degrees, joined with matching
    tangents so the polygon is convex and the pure-axis ranges are exact."""
    out = []
    for k in range(16):
        t = k * np.pi / 8
        ea = a[1] if cos(t) >= 0 else -a[0]
        eb = b[1] if sin(t) >= 0 else -b[0]
        out.append((radians(ea) * cos(t), radians(eb) * sin(t)))
    return tuple((round(x, 15), round(y, 15)) for x, y in out)


def _cone(
    kind: str,
    flexion: tuple[float, float],
    adduction: tuple[float, float],
    twist: tuple[float, float] = (0.0, 0.0),
) -> JointLimit:
    """A left-side cone joint from degree ranges (flexion, adduction, internal rotation)."""
    symmetric = flexion[0] == -flexion[1] and adduction[0] == -adduction[1]
    return JointLimit(
        kind,  # type: ignore[arg-type]
        axis=_Y,
        min_angle=radians(twist[0]),
        max_angle=radians(twist[1]),
        swing=(radians(flexion[1]), radians(adduction[1])) if symmetric else (np.pi, np.pi),
        ref=_X,
        polygon=None if symmetric else _quarter_ellipses(flexion, adduction),
    )


def _hinge(lo: float, hi: float, kind: str = "hinge") -> JointLimit:
    axis = _X if kind == "hinge" else _Y
    return JointLimit(kind, axis=axis, min_angle=radians(lo), max_angle=radians(hi))  # type: ignore[arg-type]


def _mirror(lim: JointLimit) -> JointLimit:
    """The right-side image of a left-side limit: second swing coordinate and twist negated."""
    if lim.kind in ("hinge", "free", "fixed"):
        return lim
    poly = None
    if lim.polygon is not None:
        poly = tuple((a, -b) for a, b in lim.polygon)[::-1]
    return JointLimit(lim.kind, lim.axis, -lim.max_angle, -lim.min_angle, lim.swing, lim.ref, poly)


_LEFT: dict[str, tuple[JointLimit, str]] = {
    # sternoclavicular: saddle; protraction/retraction 15 each, elevation 40 / depression 10,
    # small axial rotation (Kapandji vol 1; AAOS shoulder girdle)
    "clavicle": (_cone("saddle", (-15, 15), (-10, 40), (-15, 15)), "Kapandji vol 1, AAOS"),
    # glenohumeral: elevation from T-pose -115 (arm down and 25 across) .. +75 (165 total
    # abduction, AAOS 180 incl. scapula); horizontal flexion 130 / extension 45 (AAOS 135/45);
    # internal 70 / external 90 rotation (AAOS, Norkin & White). Left: adduction = -elevation.
    "shoulder": (_cone("ball", (-45, 130), (-75, 115), (-90, 70)), "AAOS; Norkin & White"),
    # humeroulnar hinge: 0 (straight) .. 150 flexion, no hyperextension (AAOS 0-150)
    "elbow": (_hinge(0, 150), "AAOS 0-150; Norkin & White"),
    # radioulnar pivot about the forearm: pronation 80 / supination 80 (AAOS, Norkin & White)
    "forearm_twist": (_hinge(-80, 80, "pivot"), "AAOS; Norkin & White"),
    # radiocarpal condyloid: flexion/extension 45 each (animation range inside AAOS 80/70),
    # radial/ulnar deviation 25 (AAOS 20/30)
    "wrist": (_cone("condyloid", (-45, 45), (-25, 25)), "AAOS (reduced); Kapandji vol 1"),
    # metacarpophalangeal condyloid: flexion 90, hyperextension 30 (AAOS 90/45), spread 15
    "finger_base": (_cone("condyloid", (-30, 90), (-15, 15)), "AAOS MCP; Kapandji vol 1"),
    # interphalangeal hinge: 0 .. 100 (AAOS PIP 100, DIP 90)
    "finger": (_hinge(0, 100), "AAOS PIP/DIP"),
    # hip ball: flexion 120 / extension 30, abduction 45 / adduction 30, internal 45 /
    # external 45 (AAOS; Norkin & White)
    "hip": (_cone("ball", (-30, 120), (-45, 30), (-45, 45)), "AAOS; Norkin & White"),
    # knee hinge: 0 .. 135 flexion, never backwards (AAOS 0-135; Norkin & White 0-135)
    "knee": (_hinge(0, 135), "AAOS; Norkin & White"),
    # ankle + subtalar as one saddle: plantarflexion 50 / dorsiflexion 20, inversion/eversion
    # 25 (AAOS 35/15), axial 10 (Kapandji vol 2)
    "ankle": (_cone("saddle", (-20, 50), (-25, 25), (-10, 10)), "AAOS; Kapandji vol 2"),
    # metatarsophalangeal hinge: flexion (curl down) 40 / extension 70 (AAOS great toe 45/70)
    "toes": (_hinge(-70, 40), "AAOS MTP"),
}

_MIDLINE: dict[str, tuple[JointLimit, str]] = {
    # thoracolumbar: AAOS flexion 80 / extension 25, lateral bend 35, rotation 45, shared
    # between the lower spine and the chest joints
    "spine": (_cone("ball", (-15, 45), (-20, 20), (-20, 20)), "AAOS thoracolumbar"),
    "chest": (_cone("ball", (-10, 35), (-15, 15), (-25, 25)), "AAOS thoracolumbar"),
    # cervical: AAOS flexion 45 / extension 45, lateral 45, rotation 60, shared neck / head
    "neck": (_cone("ball", (-30, 30), (-25, 25), (-35, 35)), "AAOS cervical"),
    "head": (_cone("ball", (-20, 20), (-15, 15), (-30, 30)), "AAOS cervical; Kapandji vol 3"),
}

HUMAN_LIMITS: Mapping[str, JointLimit] = {
    **{k: v[0] for k, v in _MIDLINE.items()},
    **{f"{k}_l": v[0] for k, v in _LEFT.items()},
    **{f"{k}_r": _mirror(v[0]) for k, v in _LEFT.items()},
}
"""Preset limits in the canonical frame (module doc), keyed ``spine``, ``chest``, ``neck``,
``head`` and ``<joint>_l`` / ``<joint>_r`` for clavicle, shoulder, elbow, forearm_twist, wrist,
finger_base, finger, hip, knee, ankle, toes."""

SOURCES: Mapping[str, str] = {
    **{k: v[1] for k, v in _MIDLINE.items()},
    **{f"{k}_{s}": v[1] for k, v in _LEFT.items() for s in "lr"},
}
"""Where each preset's ranges come from (see the module doc for the full references)."""

_FWD, _BACK, _DOWN = (0.0, 0.0, 1.0), (0.0, 0.0, -1.0), (0.0, -1.0, 0.0)
FLEXION_DIRECTION: Mapping[str, tuple[float, float, float]] = {
    "spine": _FWD, "chest": _FWD, "neck": _FWD, "head": _FWD, "clavicle": _FWD,
    "shoulder": _FWD, "elbow": _FWD, "forearm_twist": _FWD, "wrist": _DOWN,
    "finger_base": _DOWN, "finger": _DOWN, "hip": _FWD, "knee": _BACK, "ankle": _DOWN,
    "toes": _DOWN,
}  # fmt: skip
"""Model-space direction a bone moves towards when it flexes, in the T-pose (module doc)."""

_BASES: dict[str, str] = {
    "spine": "spine", "spine0": "spine", "spine1": "spine", "spine01": "spine",
    "lowerback": "spine", "abdomen": "spine", "spine2": "chest", "spine02": "chest",
    "spine3": "chest", "spine03": "chest", "chest": "chest", "chest2": "chest",
    "upperchest": "chest", "neck": "neck", "neck1": "neck", "neck01": "neck",
    "lowerneck": "neck", "upperneck": "neck", "head": "head",
    "collar": "clavicle", "clavicle": "clavicle", "arm": "shoulder", "uparm": "shoulder",
    "upperarm": "shoulder", "humerus": "shoulder", "forearm": "elbow", "lowerarm": "elbow",
    "elbow": "elbow", "forearmroll": "forearm_twist", "forearmtwist": "forearm_twist",
    "lowerarmtwist": "forearm_twist", "lowerarmtwist01": "forearm_twist", "hand": "wrist",
    "wrist": "wrist", "upleg": "hip", "upperleg": "hip", "thigh": "hip", "hip": "hip",
    "leg": "knee", "lowerleg": "knee", "calf": "knee", "shin": "knee", "knee": "knee",
    "foot": "ankle", "ankle": "ankle", "toebase": "toes", "toe": "toes", "toes": "toes",
    "ball": "toes", "fingers": "finger_base", "fingerbase": "finger_base",
}  # fmt: skip
_FINGER = re.compile(r"^(hand)?(thumb|index|middle|ring|pinky|little)(\d*)$")
_SIDE_PATTERNS = (
    (re.compile(r"^left", re.I), "l"),
    (re.compile(r"^right", re.I), "r"),
    (re.compile(r"^L(?=[A-Z])|^l[_ .]"), "l"),
    (re.compile(r"^R(?=[A-Z])|^r[_ .]"), "r"),
    (re.compile(r"[_ .](l|left)$", re.I), "l"),
    (re.compile(r"[_ .](r|right)$", re.I), "r"),
)


def _base(key: str) -> str | None:
    if key in _BASES:
        return _BASES[key]
    m = _FINGER.match(key)
    if m:
        return "finger_base" if m.group(3) in ("", "0", "1", "01") else "finger"
    return None


def preset_key(name: str, parent_name: str | None = None) -> str | None:
    """The :data:`HUMAN_LIMITS` key for a joint name, or None (no preset: root, end site).

    Understands CMU BVH (``LeftArm``, ``LeftForeArm``, ``LeftUpLeg``, ``LHipJoint``), the
    older CMU/Biovision names (``LeftCollar``, ``LeftShoulder``, ``LeftElbow``, ``LeftWrist``,
    ``LeftHip``, ``LeftKnee``, ``lhand``), Mixamo (``mixamorig:LeftHand``), Unreal
    (``upperarm_l``, ``calf_r``, ``spine_02``) and Unity (``LeftUpperArm``). ``Shoulder`` is
    the clavicle unless its parent is a collar/clavicle, then it is the shoulder joint.
    """
    stem = name.rsplit(":", 1)[-1]
    side = None
    for pattern, s in _SIDE_PATTERNS:
        if pattern.search(stem):
            side, stem = s, pattern.sub("", stem, count=1)
            break
    key = re.sub(r"[^a-z0-9]", "", stem.lower())
    if key.endswith("end") or not key:
        return None
    if side is None and key[:1] in ("l", "r") and _base(key[1:]) not in (None, *_MIDLINE):
        side, key = key[0], key[1:]  # 'lhand', 'rthumb'
    base = _base(key)
    if key == "shoulder":
        parent = preset_key(parent_name) if parent_name else None
        base = "shoulder" if parent and parent.startswith("clavicle") else "clavicle"
    if base == "wrist" and parent_name and (preset_key(parent_name) or "").startswith("wrist"):
        return None  # a hand joint below the wrist joint (older CMU files: LeftWrist/lhand)
    if base is None:
        return None
    if base in _MIDLINE:
        return base
    return f"{base}_{side}" if side else None


#: The :data:`HUMAN_LIMITS` key of each humanoid role of :mod:`armatura.skeleton.bone_map`.
ROLE_PRESETS: Mapping[str, str] = {
    "spine": "spine", "chest": "chest", "upperChest": "chest", "neck": "neck", "head": "head",
    **{f"{side}{part}": f"{key}_{side[0]}" for side in ("left", "right") for part, key in (
        ("Shoulder", "clavicle"), ("UpperArm", "shoulder"), ("LowerArm", "elbow"),
        ("Hand", "wrist"), ("UpperLeg", "hip"), ("LowerLeg", "knee"), ("Foot", "ankle"),
        ("Toes", "toes"))},
}  # fmt: skip


def _role_keys(skeleton: Skeleton) -> dict[int, str | None]:
    """Preset keys from the humanoid bone map (the neck's whole chain up to the head is
    ``neck``; the hips none: the pelvis moves freely); empty when the skeleton is not a
    humanoid the map can read."""
    try:
        bone_map = find_bone_map(skeleton)
    except ValidationError:
        return {}
    keys: dict[int, str | None] = {
        j: ROLE_PRESETS[role] for role, j in bone_map.roles.items() if role in ROLE_PRESETS
    }
    keys[bone_map["hips"]] = None
    neck, head = bone_map.get("neck"), bone_map["head"]
    if neck is not None and neck in skeleton.ancestors(head):
        keys.update((j, "neck") for j in skeleton.chain(neck, head)[:-1])
    return keys


def humanoid_limits(
    skeleton: Skeleton, *, names: Mapping[str, str] | None = None, axes_from_rest: bool = True
) -> dict[int, JointLimit]:
    """Preset limits for the joints of ``skeleton`` that :func:`preset_key` recognizes, and
    for the joints whose names it does not know but the humanoid bone map
    (:func:`armatura.skeleton.bone_map.find_bone_map`, by names and topology) gives a role:
    Rigify's ``spine.003`` (its upper chest) or ``spine.005`` (its neck), say. The joint the
    map calls ``hips`` takes no preset, whatever its name (Rigify calls it ``spine``).

    ``names`` maps joint names to :data:`HUMAN_LIMITS` keys and wins over both. With
    ``axes_from_rest`` each limit's axes are rebuilt from the rest pose (module doc): the twist
    axis along the rest bone direction, i.e. the mean of the children's rest offsets (the
    joint's own offset for a leaf), ``ref`` along the flexion axis. Returns ``{joint: limit}``.
    """
    overrides = dict(names or {})
    for joint_name, key in overrides.items():
        if key not in HUMAN_LIMITS:
            raise ValidationError(f"names: {joint_name!r} maps to unknown preset {key!r}")
    out: dict[int, JointLimit] = {}
    model = local_to_model(skeleton)
    roles = _role_keys(skeleton)
    for j, name in enumerate(skeleton.names):
        p = int(skeleton.parents[j])
        found = overrides.get(name)
        if found is None and not (j in roles and roles[j] is None):  # not the hips
            found = preset_key(name, skeleton.names[p] if p >= 0 else None) or roles.get(j)
        if found is None:
            continue
        lim = HUMAN_LIMITS[found]
        out[j] = _orient(skeleton, model, j, found, lim) if axes_from_rest else lim
    return out


def _orient(skeleton: Skeleton, model: np.ndarray, j: int, key: str, lim: JointLimit) -> JointLimit:
    """``lim`` with its axes from the rest bone direction and the flexion direction."""
    if lim.kind in ("free", "fixed"):
        return lim
    kids = skeleton.children(j)
    offsets = skeleton.rest.translation[kids]
    d_local = offsets.mean(axis=0) if kids.size else np.zeros(3)
    if np.linalg.norm(d_local) < 1e-9 and kids.size:
        d_local = offsets[np.argmax(np.linalg.norm(offsets, axis=1))]
    if np.linalg.norm(d_local) < 1e-9:  # leaf: continue the incoming bone
        d_local = quat.rotate(
            quat.conjugate(skeleton.rest.rotation[j]), skeleton.rest.translation[j]
        )
    if np.linalg.norm(d_local) < 1e-9:
        raise ValidationError(f"humanoid_limits: joint {skeleton.names[j]!r} has no bone direction")
    rot = model[j, :3, :3] / np.linalg.norm(model[j, :3, :3], axis=0)
    d_local = d_local / np.linalg.norm(d_local)
    d_model = rot @ d_local
    f = np.asarray(FLEXION_DIRECTION[key.removesuffix("_l").removesuffix("_r")])
    a_model = np.cross(d_model, f)
    if np.linalg.norm(a_model) < 1e-6:  # bone along the flexion direction: use lateral +X
        a_model = np.cross(d_model, np.cross((1.0, 0.0, 0.0), d_model))
    a_local = rot.T @ (a_model / np.linalg.norm(a_model))
    ax, ay, az = (float(x) for x in (a_local if lim.kind == "hinge" else d_local))
    rx, ry, rz = (float(x) for x in a_local)
    ref = None if lim.kind == "hinge" else (rx, ry, rz)
    return JointLimit(
        lim.kind, (ax, ay, az), lim.min_angle, lim.max_angle, lim.swing, ref, lim.polygon
    )
