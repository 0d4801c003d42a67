"""Limbs of the three-point solver: wrist targets with tracking loss, clavicle shrug, arm and
leg two-bone IK with their poles, and the feet (steps 5-8 of :mod:`armatura.vr.solver`).

Every function works on a batch of frames (or of avatars, live) at once; the chains are solved
on a four-joint skeleton (parent frame, upper, lower, end) so that the IK's forward kinematics
stays small.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from typing import TYPE_CHECKING, NamedTuple

import numpy as np
from numpy.typing import NDArray

from armatura._checks import Float
from armatura.ik.two_bone import soft_distance
from armatura.skeleton import Skeleton
from armatura.vr import solver_math as quat
from armatura.vr.locomotion import Footsteps, plan_footsteps
from armatura.vr.rig import AvatarRig, Limb
from armatura.vr.solver_filters import blend_rotations
from armatura.vr.solver_scalar import chain_ik_one

if TYPE_CHECKING:
    from armatura.vr.solver import Clock, SolverParams

__all__ = [
    "ARM_TOLERANCE",
    "LimbGoal",
    "arm_goal",
    "blend_dropouts",
    "chain_ik",
    "chain_ik_rows",
    "clavicle_reach",
    "clavicle_swing",
    "feet_targets_of",
    "hand_targets",
    "knee_pole",
    "leg_goal",
    "pre_bend",
    "reach_twist",
    "rest_chain_of",
    "unfold",
]

ARM_TOLERANCE = 1e-4
"""``reached`` of an arm's solve: the wrist within this of its target (m)."""

_EYE = np.eye(3)
_UP = np.array([0.0, 1.0, 0.0])
_ZYX = np.array([2, 1, 0])
_FLIP = np.array([1.0, 0.0, -1.0])
_ELBOW = np.array([0.0, 0.0, 1.0])  # anatomical flexion in the rest model frame: forward
_KNEE = np.array([0.0, 0.0, -1.0])  # and back
_YZX = np.array([1, 2, 0])
_ZXY = np.array([2, 0, 1])


class Chain(NamedTuple):
    """Two-bone IK results of :func:`chain_ik`: ``rotations_local (N, 2, 4)`` of upper and
    lower, and ``reached (N,)``."""

    rotations_local: Float
    reached: NDArray[np.bool_]


def _norm(v: Float) -> Float:
    return np.sqrt((v * v).sum(axis=-1))


def _unit_or(v: Float, fallback: Float, scale: Float | float = 1.0) -> Float:
    n = _norm(v)
    bad = n <= 1e-9 * np.asarray(scale)
    return np.where(bad[..., None], fallback, v / np.where(bad, 1.0, n)[..., None])


def _cross(a: Float, b: Float) -> Float:
    return np.asarray(a[..., _YZX] * b[..., _ZXY] - a[..., _ZXY] * b[..., _YZX])


def _perpendicular(u: Float) -> Float:
    p = _cross(u, _EYE[np.argmin(np.abs(u), axis=-1)])
    return p / _norm(p)[..., None]


def _reject_unit(v: Float, u: Float) -> Float:
    return v - (v * u).sum(axis=-1, keepdims=True) * u


def chain_ik(
    parent_rotation: Float,
    parent_position: Float,
    offsets: Float,
    rotations: Float,
    target: Float,
    pole: Float,
    tolerance: float | None = None,
    soft: float = 0.0,
) -> Chain:
    """Two-bone IK of ``upper -> lower -> end`` below a parent frame (a batch at once): the
    closed form of :func:`armatura.ik.two_bone.two_bone` with a pole (the same steps: the bend
    plane toward the pole, the triangle by the law of cosines, bend then swing), written here
    for the solver's four-joint chain so that one call costs a few dozen small NumPy
    operations.

    ``parent_rotation (N, 4)``, ``parent_position (N, 3)``: the world frame of the upper
    joint's parent; ``offsets (3, 3)``: the local rest translations of upper, lower and end;
    ``rotations (3, 4)``: their local rest rotations; ``tolerance``: of ``reached`` (m;
    default 1e-6 of the reach); ``soft``: :func:`armatura.ik.two_bone.soft_distance`.

    A batch of one (a live avatar) takes the plain-float path
    (:func:`armatura.vr.solver_scalar.chain_ik_one`), unless its chain is degenerate.
    """
    if parent_rotation.shape[0] == 1 and target.ndim == 2 and pole.ndim == 2:
        one = chain_ik_one(
            tuple(parent_rotation[0].tolist()),
            tuple(parent_position[0].tolist()),
            offsets.tolist(),
            rotations.tolist(),
            tuple(target[0].tolist()),
            tuple(pole[0].tolist()),
            tolerance,
            soft,
        )
        if one is not None:
            return Chain(np.array([[one[0], one[1]]]), np.array([one[2]]))
    return chain_ik_batch(parent_rotation, parent_position, offsets, rotations, target, pole,
                          tolerance, soft)  # fmt: skip


def chain_ik_batch(
    parent_rotation: Float,
    parent_position: Float,
    offsets: Float,
    rotations: Float,
    target: Float,
    pole: Float,
    tolerance: float | Float | None = None,
    soft: float | Float = 0.0,
) -> Chain:
    """:func:`chain_ik` on NumPy arrays, for any batch; ``tolerance`` and ``soft`` may also be
    given per row ``(N,)`` (:func:`chain_ik_rows`; a NaN tolerance: that row's default)."""
    upper_model = quat.multiply(parent_rotation, rotations[0])
    a = parent_position + quat.rotate(parent_rotation, offsets[0])
    ab = quat.rotate(upper_model, offsets[1])
    lower_model = quat.multiply(upper_model, rotations[1])
    bc = quat.rotate(lower_model, offsets[2])
    len_a, len_b = _norm(ab), _norm(bc)
    reach = len_a + len_b
    ab_u = ab / len_a[..., None]
    # the bend plane: toward the pole (the current knee side carried along as the fallback,
    # computed only where needed: the same result, fewer operations per call)
    to_target = target - a
    dist = _norm(to_target)
    u = to_target / np.where(dist > 1e-9 * reach, dist, 1.0)[..., None]
    near = dist <= 1e-9 * reach
    if np.any(near):
        current = _unit_or(ab + bc, ab_u, reach)
        u = np.where(near[..., None], current, u)
    to_pole = pole - a
    across = _reject_unit(to_pole, u)
    width = _norm(across)
    v = across / np.where(width > 1e-9 * reach, width, 1.0)[..., None]
    on_axis = width <= 1e-9 * reach
    if np.any(on_axis):  # the pole on the axis: keep the current plane
        current = _unit_or(ab + bc, ab_u, reach)
        ref_side = _perpendicular(u)
        knee_now = _unit_or(_reject_unit(ab, current), ref_side, reach)
        carried = quat.rotate(quat.from_two_vectors(current, u), knee_now)
        v = np.where(on_axis[..., None], _unit_or(_reject_unit(carried, u), ref_side), v)
    # the triangle (1 - cos written as products: stable near full extension and fold)
    d_eff = np.clip(_soft_rows(dist, reach, soft), np.abs(len_a - len_b), reach)
    gap = reach - d_eff
    one_minus = (len_b - len_a + d_eff) * gap / np.maximum(2.0 * len_a * d_eff, 1e-12)
    root_angle = 2.0 * np.arcsin(np.sqrt(np.clip(0.5 * one_minus, 0.0, 1.0)))
    root_angle = np.where(d_eff > 1e-12, root_angle, 0.0)
    one_plus = gap * (reach + d_eff) / (2.0 * len_a * len_b)
    interior = np.pi - 2.0 * np.arcsin(np.sqrt(np.clip(0.5 * one_plus, 0.0, 1.0)))
    # bend the lower joint about the current bend normal, then swing the chain about the root
    b_dir = np.cos(root_angle)[..., None] * u + np.sin(root_angle)[..., None] * v
    bent = _cross(ab, bc)
    bent_norm = _norm(bent)
    straight = bent_norm <= 1e-9 * len_a * len_b
    normal = bent / np.where(straight, 1.0, bent_norm)[..., None]
    if np.any(straight):  # a straight chain: bend toward the pole's side
        normal_pref = _cross(_reject_unit(to_pole, ab_u), ab_u)
        normal_fallback = _unit_or(normal_pref, _perpendicular(ab_u), reach)
        normal = np.where(straight[..., None], normal_fallback, normal)
    interior_now = np.arctan2(bent_norm, (-ab * bc).sum(axis=-1))
    bend = quat.from_axis_angle(normal, interior_now - interior)
    # the rotation taking (AB, normal, AB x normal) onto (B' - A, v x u, ...): sum of outer
    # products of the frames' columns, in a fixed order (the same bits for any batch size)
    target_normal = _cross(v, u)
    rot = b_dir[..., :, None] * ab_u[..., None, :]
    rot = rot + target_normal[..., :, None] * normal[..., None, :]
    rot = rot + _cross(b_dir, target_normal)[..., :, None] * _cross(ab_u, normal)[..., None, :]
    swing = quat.from_matrix(rot)
    new_upper = quat.multiply(swing, upper_model)
    upper_local = quat.multiply(quat.conjugate(parent_rotation), new_upper)
    lower_new = quat.multiply(bend, lower_model)
    lower_local = quat.multiply(quat.conjugate(upper_model), lower_new)
    # where the end lands (forward kinematics of the new rotations)
    new_lower = quat.multiply(new_upper, lower_local)
    end = a + quat.rotate(new_upper, offsets[1]) + quat.rotate(new_lower, offsets[2])
    error = _norm(end - target)
    tol = 1e-6 * reach
    if tolerance is not None:
        tol = np.where(np.isnan(tolerance), tol, tolerance)
    return Chain(np.stack([upper_local, lower_local], axis=-2), error <= tol)


def clavicle_swing(rest_direction: Float, target: Float, share: float, limit: float) -> Float:
    """The shrug of a clavicle ``(T, 4)``, in its parent's rest-aligned frame.

    ``rest_direction (3,)``: clavicle to wrist at rest; ``target (T, 3)``: clavicle to the
    wrist target. ``share`` of the swing from one to the other (none at rest), gated by how
    far the hand is raised or forward, its angle limited to ``limit`` (tanh).
    """
    unit = target / np.maximum(np.linalg.norm(target, axis=-1, keepdims=True), 1e-12)
    gate = np.clip((np.maximum(unit[:, 1], unit[:, 2]) + 0.2) / 0.8, 0.0, 1.0)
    gate = gate * gate * (3.0 - 2.0 * gate)
    rotvec = quat.as_rotvec(quat.from_two_vectors(rest_direction, unit)) * (share * gate)[:, None]
    angle = np.linalg.norm(rotvec, axis=-1, keepdims=True)
    limited = limit * np.tanh(angle / limit)
    return quat.from_rotvec(rotvec * (limited / np.maximum(angle, 1e-12)))


def clavicle_reach(
    shrug: Float, rest_direction: Float, target: Float, reach: float, limit: float
) -> Float:
    """``shrug (T, 4)`` turned further toward ``target (T, 3)`` (both in the clavicle parent's
    rest-aligned frame, from the clavicle joint) where the shoulder at ``rest_direction``
    would leave the target out of the arm's ``reach``: two Newton steps on the angle about
    ``shoulder x target`` that closes the gap, the extra angle limited to ``limit``."""
    length = float(np.linalg.norm(rest_direction))
    q = shrug
    for _ in range(3):
        shoulder = quat.rotate(q, rest_direction)
        distance = np.linalg.norm(target - shoulder, axis=-1)
        gap = np.where(distance > (1.0 + 1e-9) * reach, distance - (1.0 - 1e-7) * reach, 0.0)
        if not np.any(gap > 0.0):  # in reach everywhere: the remaining steps turn by zero
            break
        axis = quat.cross(shoulder, target)
        sin = np.linalg.norm(axis, axis=-1) / np.maximum(
            length * np.linalg.norm(target, axis=-1), 1e-12)  # fmt: skip
        # d|t - s| / d(angle) = -|s| sin(angle between s and t); never past that angle
        # (turning beyond pointing at the target moves the shoulder away again): with the
        # target in line with the shoulder no turn helps, and none is made
        between = np.arctan2(np.linalg.norm(axis, axis=-1), np.sum(shoulder * target, axis=-1))
        step = np.clip(np.maximum(gap, 0.0) / np.maximum(length * sin, 1e-3), 0.0, limit)
        step = np.minimum(step, between)
        norm = np.linalg.norm(axis, axis=-1, keepdims=True)
        # shoulder and target in line: no turn about their cross product closes the gap
        step = np.where(norm[:, 0] > 1e-12, step, 0.0)
        unit = np.where(norm > 1e-12, axis / np.maximum(norm, 1e-12), [1.0, 0.0, 0.0])
        q = quat.multiply(quat.from_axis_angle(unit, step), q)
    return q


def hand_targets(
    rig: AvatarRig,
    clock: Clock,
    dev_pos: Float,
    dev_rot: Float,
    valid: NDArray[np.bool_],
    chest_pos: Float,
    chest_delta: Float,
    p0: Float,
    q0: Float,
) -> list[tuple[Float, Float]]:
    """Per side the wrist target ``(position (N, 3), rotation (N, 4))``: the controller where
    tracked, the rest arm carried by the chest where lost, blended at each change of tracking
    by ``clock.hands`` (:func:`blend_dropouts` over a whole trace)."""
    out = []
    chest = rig.spine[-1]
    for s, limb in enumerate(rig.limbs):
        rest_pos = chest_pos + quat.rotate(chest_delta, p0[limb.hand] - p0[chest])
        rest_rot = quat.multiply(chest_delta, q0[limb.hand])
        live = valid[:, s + 1, None]
        goal = (np.where(live, dev_pos[:, s + 1], rest_pos),
                np.where(live, dev_rot[:, s + 1], rest_rot))  # fmt: skip
        out.append(clock.hands(s, goal, chest_pos, chest_delta))
    return out


def blend_dropouts(
    times: Float,
    valid: NDArray[np.bool_],
    goal: tuple[Float, Float],
    chest_pos: Float,
    chest_delta: Float,
    blend: float,
) -> tuple[Float, Float]:
    """The wrist target ``(position (T, 3), rotation (T, 4))`` of one side over a whole trace:
    at each change of ``valid (T,)`` the target blends from where it was (frozen in the chest
    frame) to its new ``goal`` with a smoothstep over ``blend`` seconds, so it is continuous
    however short the dropout. Each blend starts from the previous one's last value, so the
    loop runs over tracking changes (events), each run of frames filled with numpy."""
    pos, rot = goal[0].copy(), goal[1].copy()
    if blend <= 0.0:
        return pos, rot
    inverse = quat.conjugate(chest_delta)
    change = (np.flatnonzero(valid[1:] != valid[:-1]) + 1).tolist()
    for start, stop in itertools.pairwise([*change, valid.size]):
        k = start - 1  # carry the last target in the chest frame
        local_pos = quat.rotate(inverse[k], pos[k] - chest_pos[k])
        local_rot = quat.multiply(inverse[k], rot[k])
        span = slice(start, stop)
        u = np.clip((times[span] - times[k]) / blend, 0.0, 1.0)
        u = u * u * (3.0 - 2.0 * u)
        begin_pos = chest_pos[span] + quat.rotate(chest_delta[span], local_pos)
        begin_rot = quat.multiply(chest_delta[span], local_rot)
        pos[span] = begin_pos + u[:, None] * (pos[span] - begin_pos)
        rot[span] = blend_rotations(begin_rot, rot[span], u)
    return pos, rot


def reach_twist(
    rig: AvatarRig,
    skeleton: Skeleton,
    p0: Float,
    shoulders: Float,
    hands: Float,
    heading: Float,
    gain: float,
    onset: float,
    limit: float,
    lengths: Float | None = None,
) -> Float:
    """The trunk's extra yaw ``(T,)`` (radians about +Y) that brings the shoulder of a hand near
    the end of its reach toward it: for each arm, ``gain`` times its overreach (shoulder-wrist
    distance over the forearm-and-hand reach, past ``onset``) times the forward share of that
    reach; a hand forward on the left (rest model +X) turns the trunk right, so that shoulder
    comes forward. ``p0 (J, 3)``: rest model positions; ``shoulders, hands (T, 2, 3)`` (left,
    right); ``heading (T, 4)``; limited to ``limit`` by a tanh, so it saturates smoothly."""
    lengths = skeleton.bone_lengths() if lengths is None else lengths
    across = p0[rig.left.upper_arm, 0] - p0[rig.right.upper_arm, 0]
    total = np.zeros(shoulders.shape[0])
    for s, limb in enumerate(rig.limbs):
        v = quat.rotate(quat.conjugate(heading), hands[:, s] - shoulders[:, s])
        reach = float(lengths[limb.forearm] + lengths[limb.hand])
        over = np.clip(np.linalg.norm(v, axis=-1) / reach - onset, 0.0, None)
        side = np.sign(across) * (1.0 if s == 0 else -1.0)
        total -= side * gain * over * np.clip(v[:, 2] / reach, -1.0, 1.0)
    return limit * np.tanh(total / max(limit, 1e-12))


def _reject(v: Float, axis: Float) -> Float:
    unit = axis / np.maximum(np.linalg.norm(axis, axis=-1, keepdims=True), 1e-12)
    return v - np.sum(v * unit, axis=-1, keepdims=True) * unit


class LimbGoal(NamedTuple):
    """What a limb's two-bone solve takes besides its parent's frame: the chain's local rest
    translations ``(3, 3)`` and rotations ``(3, 4)``, the end's target ``(N, 3)`` and the
    pole point ``(N, 3)``."""

    offsets: Float
    rotations: Float
    target: Float
    pole: Float


def arm_goal(
    limb: Limb,
    side: int,
    skeleton: Skeleton,
    prot: Float,
    ppos: Float,
    target: tuple[Float, Float],
    p0: Float,
    q0: Float,
    chest_delta: Float,
    params: SolverParams,
    clock: Clock,
    rest_chain: tuple[Float, Float] | None = None,
) -> LimbGoal:
    """Step 6, an arm's two-bone goal with the elbow pole of the module docstring: the chain,
    the wrist target and the pole point (solved by :func:`chain_ik` with
    :data:`ARM_TOLERANCE`); ``rest_chain``: :func:`rest_chain_of` of the arm, if precomputed."""
    joints = [limb.upper_arm, limb.forearm, limb.hand]
    t_loc, r_loc = rest_chain or rest_chain_of(skeleton, p0, q0, joints, _ELBOW)
    shoulder = ppos + quat.rotate(prot, t_loc[0])
    wrist, wrist_rot = target
    to_wrist = quat.conjugate(q0[limb.hand])
    forearm_in_wrist = quat.rotate(to_wrist, p0[limb.forearm] - p0[limb.hand])
    elbow_guess = wrist + quat.rotate(wrist_rot, forearm_in_wrist)
    upper = float(np.linalg.norm(p0[limb.forearm] - p0[limb.upper_arm]))
    axis = wrist - shoulder
    # down and back, and out as the hand rises (none with the arm hanging: the rest is exact)
    rise = quat.rotate(quat.conjugate(chest_delta), axis)[:, 1] / np.maximum(
        np.linalg.norm(axis, axis=-1), 1e-12)  # fmt: skip
    out = np.clip((rise + 1.0) / 1.2, 0.0, 1.0)
    prefer = np.zeros((wrist.shape[0], 3))
    prefer[:, 0] = (1.0 if side == 0 else -1.0) * 0.8 * out * out * (3.0 - 2.0 * out)
    prefer[:, 1], prefer[:, 2] = -0.4, -1.0
    prefer = quat.rotate(chest_delta, prefer / np.linalg.norm(prefer, axis=-1, keepdims=True))
    # trust the wrist's estimate as far as it puts the elbow at upper-arm length from the
    # shoulder (a bent wrist does not); smooth in the error, so the pole moves continuously
    miss = (np.linalg.norm(elbow_guess - shoulder, axis=-1) - upper) / (0.25 * upper)
    trust = np.exp(-(miss**2))[:, None]
    # where the arm points along that preference (a hook across the face points it at its
    # opposite) the preference says nothing about the swivel: the elbow falls toward down
    # instead, by 1 - |rejection|^2, so the pole never vanishes (a 16 cm elbow pop before)
    b = _reject(prefer, axis)
    down = quat.rotate(chest_delta, np.array([0.0, -1.0, 0.0]))
    b = b + (1.0 - np.sum(b * b, axis=-1, keepdims=True)) * _reject(down, axis)
    pole = trust * _reject(elbow_guess - shoulder, axis) + params.elbow_pole_weight * upper * b
    pole = clock.lowpass(f"elbow{side}", pole, params.elbow_time_constant)
    return LimbGoal(t_loc, r_loc, wrist, shoulder + pole)


def rest_chain_of(
    skeleton: Skeleton, p0: Float, q0: Float, joints: list[int], flexion: Float
) -> tuple[Float, Float]:
    """The local rest translations ``(3, 3)`` and :func:`pre_bend` rotations ``(3, 4)`` of an
    arm (``flexion`` :data:`_ELBOW`) or leg (:data:`_KNEE`) chain."""
    t_loc, r_loc = skeleton.rest.translation[joints], skeleton.rest.rotation[joints]
    return t_loc, pre_bend(r_loc, p0, q0, joints, flexion)


def pre_bend(
    r_loc: Float, p0: Float, q0: Float, joints: list[int], flexion: Float, angle: float = 0.2
) -> Float:
    """Rest local rotations of a chain with the middle joint bent by ``angle`` toward the
    anatomical ``flexion`` direction (rest model frame: forward for the elbow, back for the
    knee), so two-bone IK maps the anatomical hinge, not an arbitrary one, onto the bend plane
    and the upper bone's twist follows the anatomy (a straight rest chain has no plane)."""
    lower, end = joints[1], joints[2]
    bone = p0[end] - p0[lower]
    axis = np.cross(bone, flexion)
    if np.linalg.norm(axis) < 1e-9 * max(float(np.linalg.norm(bone)), 1e-12):
        return r_loc
    local_axis = quat.rotate(quat.conjugate(q0[lower]), axis)
    out = r_loc.copy()
    out[1] = quat.multiply(r_loc[1], quat.from_axis_angle(local_axis, angle))
    return out


def knee_pole(hip: Float, ankle: Float, forward: Float, heading: Float, leg_length: float) -> Float:
    """The knee's bend direction ``(N, 3)`` (unit, perpendicular to hip-to-ankle): the
    anatomical hinge. The knee turns about the leg's lateral axis, that of the foot's
    ``forward (N, 3)`` plus the pelvis's (``heading (N, 4)``) weighted by their agreement
    (the cosine, none past 90 degrees: a body turned away from a planted foot does not flip
    the knee), so it points ``axis x lateral``: forward with the ankle below the hip, up
    with the foot kicked forward, down with the leg behind, continuously (no flip as the
    ankle passes under the hip, whatever the hip-ankle distance). As the hip comes down to
    the ankle's height (a deep squat, sitting on the floor: the axis near horizontal, where
    the hinge is least defined and the knee could go through the floor) the direction turns
    up, smoothly: up weighs
    ``2 (1 - h / (leg_length / 2))^2`` for a hip ``h`` above the ankle, below half the leg."""
    # the heading is a turn about +Y: its forward is (2 w y, 0, 1 - 2 y^2)
    qy, qw = heading[:, 1], heading[:, 3]
    pelvis = np.stack([2.0 * qw * qy, np.zeros_like(qy), 1.0 - 2.0 * qy * qy], -1)
    agree = np.maximum(np.einsum("ij,ij->i", pelvis, forward), 0.0)  # none when opposite
    ahead = forward + agree[:, None] * pelvis  # horizontal, length >= 1 (forward is unit)
    ahead = ahead / np.sqrt(np.einsum("ij,ij->i", ahead, ahead))[:, None]
    lateral = ahead[:, _ZYX] * _FLIP  # up x ahead
    to_ankle = ankle - hip
    u = to_ankle / np.maximum(np.sqrt(np.einsum("ij,ij->i", to_ankle, to_ankle)), 1e-12)[:, None]
    low = np.clip(1.0 - (hip[:, 1] - ankle[:, 1]) * (2.0 / leg_length), 0.0, 1.0)
    bend = _cross(u, lateral) + 1e-3 * ahead
    bend[:, 1] += 2.0 * low * low
    bend -= np.einsum("ij,ij->i", bend, u)[:, None] * u
    width = np.sqrt(np.einsum("ij,ij->i", bend, bend))
    small = width <= 1e-9
    if np.any(small):  # the ankle on the hip, or the bend along the axis: any perpendicular
        bend = np.where(small[:, None], _perpendicular(_unit_or(u, -_UP)), bend)
        width = np.where(small, 1.0, width)
    return np.asarray(bend / width[:, None])


def unfold(hip: Float, ankle: Float, forward: Float, least: float) -> Float:
    """The ankle target ``(N, 3)`` moved along the foot's horizontal ``forward`` until it is
    ``least`` from the hip (where it is nearer): a leg folded onto itself has its knee turn
    with every millimetre of the ankle (the hips dropping onto a foot in mid-step while
    sitting down), and no knee folds past about 140 degrees. The smallest ``s >= 0`` with
    ``|ankle + s forward - hip| = least``, continuous in its inputs."""
    e = ankle - hip
    gap = least * least - (e * e).sum(axis=-1)
    if not np.any(gap > 0.0):
        return ankle
    ahead = forward.copy()
    ahead[:, 1] = 0.0
    ahead = _unit_or(ahead, np.array([0.0, 0.0, 1.0]))
    along = (e * ahead).sum(axis=-1)
    step = np.where(gap > 0.0, -along + np.sqrt(np.maximum(along * along + gap, 0.0)), 0.0)
    return ankle + step[:, None] * ahead


def leg_goal(
    limb: Limb,
    skeleton: Skeleton,
    prot: Float,
    ppos: Float,
    feet: tuple[Float, Float],
    side: int,
    p0: Float,
    q0: Float,
    rest_chain: tuple[Float, Float] | None = None,
    heading: Float | None = None,
    fold: float = 0.0,
) -> LimbGoal:
    """Step 7, a leg's two-bone goal hip-knee-ankle: the chain, the planned ankle and the pole
    point of :func:`knee_pole` (the pelvis's ``heading (N, 4)``, a turn about +Y, default the
    foot's alone; ``fold``: the ankle target kept that many leg lengths from the hip,
    :func:`unfold`). It is solved by :func:`chain_ik` with ``soft`` (``SolverParams.leg_soft``,
    :func:`armatura.ik.two_bone.soft_distance`), which eases the reach near full extension,
    where the knee's position is most sensitive to the hip-ankle distance."""
    joints = [limb.thigh, limb.shin, limb.foot]
    t_loc, r_loc = rest_chain or rest_chain_of(skeleton, p0, q0, joints, _KNEE)
    hip = ppos + quat.rotate(prot, t_loc[0])
    ankle, forward = feet[0][:, side], feet[1][:, side]
    length = float(np.linalg.norm(t_loc[1]))
    leg_length = length + float(np.linalg.norm(t_loc[2]))
    if heading is None:
        heading = quat.from_axis_angle(_UP, np.arctan2(forward[:, 0], forward[:, 2]))
    if fold > 0.0:
        ankle = unfold(hip, ankle, forward, fold * leg_length)
    bend = knee_pole(hip, ankle, forward, heading, leg_length)
    pole = 0.5 * (hip + ankle) + length * bend
    return LimbGoal(t_loc, r_loc, ankle, pole)


def feet_targets_of(
    times: Float,
    pelvis: Float,
    yaw: Float,
    ankle_offsets: Float,
    ankle_height: float,
    feet: Footsteps | None,
    params: SolverParams,
    sit: tuple[float, float] = (0.0, 0.0),
) -> tuple[Float, Float]:
    """Ankle targets ``(T, 2, 3)`` and horizontal foot forwards ``(T, 2, 3)``: ``feet`` (a
    :class:`~armatura.vr.locomotion.Footsteps`), or planned per avatar (each run of frames
    between gaps longer than ``params.reset_gap``; the planner takes one avatar a call;
    ``sit``: its ``(hip_height, least_reach)``)."""
    if feet is not None:
        return feet.positions, feet.forward
    count = times.shape[0]
    cuts = [0, *(np.flatnonzero(np.diff(times) > params.reset_gap) + 1).tolist(), count]
    positions, forward = np.empty((count, 2, 3)), np.empty((count, 2, 3))
    for a, b in itertools.pairwise(cuts):  # one call per avatar
        plan = plan_footsteps(times[a:b], pelvis[a:b], yaw[a:b], ankle_offsets=ankle_offsets,
                              ankle_height=ankle_height, floor=params.floor, hip_height=sit[0],
                              least_reach=sit[1])  # fmt: skip
        positions[a:b], forward[a:b] = plan.positions, plan.forward
    return positions, forward


def _soft_rows(dist: Float, reach: Float, soft: float | Float) -> Float:
    """:func:`~armatura.ik.two_bone.soft_distance` with ``soft`` one value or one per row
    (rows of 0 hard: the same operations, row by row, as a call with their own value)."""
    if np.ndim(soft) == 0:
        return soft_distance(dist, reach, float(soft))
    rows = np.asarray(soft)
    s = rows * reach
    safe = np.where(rows > 0.0, s, 1.0)
    h = reach - s
    eased = np.where(dist > h, h + safe * (1.0 - np.exp(-(dist - h) / safe)), dist)
    return np.where(rows > 0.0, eased, np.minimum(dist, reach))


def chain_ik_rows(
    parents: list[tuple[Float, Float]],
    goals: list[LimbGoal],
    tolerances: Sequence[float | None],
    softs: Sequence[float],
) -> list[Chain]:
    """:func:`chain_ik_batch` of several limbs (each with ``(rotation, position)`` of its
    parent frame, its goal, its ``reached`` tolerance (None: the default) and its soft reach)
    in one call: the
    rows of all stacked, each with its own chain; the same operations row by row, so the
    same results as one call per limb."""
    n = parents[0][0].shape[0]

    def rows(parts: list[Float]) -> Float:
        return np.concatenate([np.broadcast_to(x[:, None], (x.shape[0], n, x.shape[-1]))
                               for x in parts], axis=1)  # fmt: skip

    def each(values: Sequence[float | None]) -> Float:
        return np.repeat(np.asarray([np.nan if v is None else v for v in values]), n)

    both = chain_ik_batch(
        np.concatenate([r for r, _ in parents]), np.concatenate([q for _, q in parents]),
        rows([g.offsets for g in goals]), rows([g.rotations for g in goals]),
        np.concatenate([g.target for g in goals]), np.concatenate([g.pole for g in goals]),
        each(tolerances), each(softs),
    )  # fmt: skip
    rot, hit = both.rotations_local, both.reached
    return [Chain(rot[k * n : (k + 1) * n], hit[k * n : (k + 1) * n]) for k in range(len(goals))]
