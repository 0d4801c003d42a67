"""The joint pass of the three-point solver (steps 4-7 of :mod:`armatura.vr.solver`).

Joints are posed parents first: each gets its prescribed world rotation (torso, clavicles,
wrists, feet) or its arm or leg chain solve (:mod:`armatura.vr.solver_limbs`) below its
parent's solved frame, carried down one joint at a time (forward kinematics). The
loop runs over joints; every step works on all frames at once.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, NamedTuple

import numpy as np
from numpy.typing import NDArray

from armatura._checks import Float
from armatura.skeleton import Skeleton
from armatura.vr import solver_math as quat
from armatura.vr.rig import AvatarRig
from armatura.vr.solver_limbs import (
    ARM_TOLERANCE,
    LimbGoal,
    arm_goal,
    chain_ik_rows,
    clavicle_reach,
    clavicle_swing,
    leg_goal,
)
from armatura.vr.solver_one import pose_joints_one

if TYPE_CHECKING:
    from armatura.vr.solver import Clock, SolverParams

__all__ = [
    "Goals",
    "clavicle_rotation",
    "placed_joints",
    "pose_joints",
    "posed_joints",
    "yaw_of",
    "yaw_quat",
]

_Y = np.array([0.0, 1.0, 0.0])


def yaw_of(v: Float) -> Float:
    return np.arctan2(v[..., 0], v[..., 2])


def yaw_quat(yaw: Float) -> Float:
    return quat.from_axis_angle(_Y, yaw)


class Goals(NamedTuple):
    """What steps 4-8 hand to the joint loop: the torso's world deltas, the pelvis and chest
    positions, the wrist targets (tracking loss blended), the feet and the arms' reach."""

    deltas: dict[int, Float]
    pelvis: Float
    chest: Float
    hands: list[tuple[Float, Float]]
    feet: tuple[Float, Float]
    reach: list[float]
    chains: dict[int, tuple[Float, Float]] | None = None
    joints: tuple[list[int], set[int]] | None = None


def clavicle_rotation(
    rig: AvatarRig,
    s: int,
    j: int,
    p: int,
    parent: tuple[Float, Float],
    goals: Goals,
    rest: tuple[Float, Float, Float],
    params: SolverParams,
) -> Float:
    """Step 5: the world rotation of clavicle ``j`` of side ``s`` below its parent's frame."""
    prot, ppos = parent
    p0, q0, t_loc = rest
    limb = rig.limbs[s]
    parent_delta = quat.multiply(prot, quat.conjugate(q0[p]))
    here = ppos + quat.rotate(prot, t_loc[j])
    to_hand = quat.rotate(quat.conjugate(parent_delta), goals.hands[s][0] - here)
    shrug = clavicle_swing(p0[limb.hand] - p0[j], to_hand, params.clavicle_share,
                           params.clavicle_limit)  # fmt: skip
    shrug = clavicle_reach(shrug, p0[limb.upper_arm] - p0[j], to_hand, goals.reach[s],
                           params.clavicle_limit)  # fmt: skip
    return quat.multiply(parent_delta, quat.multiply(shrug, q0[j]))


def posed_joints(rig: AvatarRig, skeleton: Skeleton) -> list[int]:
    """The joints the pass must visit, parents first: those with a role and their ancestors
    (the others, fingers, toes and end sites, keep their rest local rotations, and no role
    reads their frames)."""
    roles = {rig.pelvis, *rig.spine, *rig.neck, rig.head}
    for limb in rig.limbs:
        roles |= {limb.upper_arm, limb.forearm, limb.hand, limb.thigh, limb.shin, limb.foot}
        if limb.clavicle >= 0:
            roles.add(limb.clavicle)
    need = set(roles)
    for j in roles:
        need.update(int(a) for a in skeleton.ancestors(j))
    return sorted(need)


def placed_joints(rig: AvatarRig, skeleton: Skeleton) -> set[int]:
    """The joints whose world position the pass reads: the parents of the clavicles, upper
    arms and thighs (their solves start from the parent's frame) and those parents' ancestors."""
    starts = [j for x in rig.limbs for j in (x.clavicle, x.upper_arm, x.thigh) if j >= 0]
    need: set[int] = set()
    for j in starts:
        p = int(skeleton.parents[j])
        if p >= 0:
            need.add(p)
            need.update(int(a) for a in skeleton.ancestors(p))
    return need


def pose_joints(
    rig: AvatarRig,
    skeleton: Skeleton,
    goals: Goals,
    rest: tuple[Float, Float, Float],
    params: SolverParams,
    clock: Clock,
) -> tuple[Float, NDArray[np.bool_]]:
    """Steps 4-7 of :func:`armatura.vr.solver.solve` joint by joint (parents first): the
    local rotations ``(T, J, 4)`` that give each joint its prescribed world rotation or its
    chain solve below its parent's solved frame (carried down by
    forward kinematics), and the hands' ``reached``. A batch of one (a live avatar) takes
    the plain-float pass (:func:`armatura.vr.solver_one.pose_joints_one`)."""
    p0, q0, t_loc = rest
    count = goals.pelvis.shape[0]
    if count == 1:
        return pose_joints_one(rig, skeleton, goals, rest, params, clock)
    r_loc = skeleton.rest.rotation
    chest = rig.spine[-1]
    deltas = goals.deltas
    world_rot = np.empty((count, len(skeleton), 4))
    world_pos = np.zeros((count, len(skeleton), 3))  # only the joints in `placed` are set
    local = np.broadcast_to(r_loc, (count, *r_loc.shape)).copy()
    reached = np.ones((count, 2), dtype=bool)
    side_of = {limb.upper_arm: s for s, limb in enumerate(rig.limbs)}
    thigh_of = {limb.thigh: s for s, limb in enumerate(rig.limbs)}
    clavicle_of = {limb.clavicle: s for s, limb in enumerate(rig.limbs) if limb.clavicle >= 0}
    hand_of = {limb.hand: s for s, limb in enumerate(rig.limbs)}
    foot_of = {limb.foot: s for s, limb in enumerate(rig.limbs)}
    solved: dict[int, Float] = {}  # local rotations fixed by a chain solve
    order, placed = goals.joints or (posed_joints(rig, skeleton), placed_joints(rig, skeleton))
    order = by_depth(skeleton, order, {limb.thigh for limb in rig.limbs})
    parents = skeleton.parents
    done: set[int] = set()

    def arm_of(s: int) -> LimbGoal:
        limb = rig.limbs[s]
        p = int(parents[limb.upper_arm])
        rest_chain = None if goals.chains is None else goals.chains[limb.upper_arm]
        return arm_goal(limb, s, skeleton, world_rot[:, p], world_pos[:, p], goals.hands[s],
                        p0, q0, deltas[chest], params, clock, rest_chain)  # fmt: skip

    def leg_of(s: int) -> LimbGoal:
        limb = rig.limbs[s]
        p = int(parents[limb.thigh])
        rest_chain = None if goals.chains is None else goals.chains[limb.thigh]
        return leg_goal(limb, skeleton, world_rot[:, p], world_pos[:, p], goals.feet, s, p0,
                        q0, rest_chain, deltas[rig.pelvis], params.fold_reach)  # fmt: skip

    arm_tops = [x.upper_arm for x in rig.limbs]
    leg_tops = [x.thigh for x in rig.limbs]

    def solve_limbs() -> None:
        """Steps 6 and 7: every arm and leg whose parent is posed and which is not solved yet,
        in one two-bone call (a symmetric rig: all four at the first upper arm)."""
        todo = [(x, True) for x, j in enumerate(arm_tops) if parents[j] in done and j not in solved]
        todo += [
            (x, False) for x, j in enumerate(leg_tops) if parents[j] in done and j not in solved
        ]
        frames, wanted, softs = [], [], []
        tols: list[float | None] = []
        for x, is_arm in todo:
            p = int(parents[arm_tops[x] if is_arm else leg_tops[x]])
            frames.append((world_rot[:, p], world_pos[:, p]))
            goal = arm_of(x) if is_arm else leg_of(x)
            wanted.append(goal)
            tols.append(ARM_TOLERANCE if is_arm else None)  # legs: the default (unused)
            softs.append(0.0 if is_arm else params.leg_soft)
        for (x, is_arm), result in zip(todo, chain_ik_rows(frames, wanted, tols, softs),
                                       strict=True):  # fmt: skip
            limb = rig.limbs[x]
            upper, lower = (limb.upper_arm, limb.forearm) if is_arm else (limb.thigh, limb.shin)
            solved[upper], solved[lower] = result.rotations_local.transpose(1, 0, 2)
            if is_arm:
                reached[:, x] = result.reached

    for j in order:
        p = int(parents[j])
        if p < 0:
            prot, ppos = quat.identity(count), np.zeros((count, 3))
        else:
            prot, ppos = world_rot[:, p], world_pos[:, p]
        want: Float | None = None  # world rotation, if this joint's is prescribed
        if j in deltas:
            want = quat.multiply(deltas[j], q0[j])
        elif j in clavicle_of:
            want = clavicle_rotation(rig, clavicle_of[j], j, p, (prot, ppos), goals, rest, params)
        elif j in hand_of:
            want = goals.hands[hand_of[j]][1]
        elif j in foot_of:
            fwd = goals.feet[1][:, foot_of[j]]
            want = quat.multiply(yaw_quat(yaw_of(fwd)), q0[j])
        if (j in side_of or j in thigh_of) and j not in solved:  # steps 6 and 7
            solve_limbs()
        if j in solved:
            local[:, j] = solved[j]
            world_rot[:, j] = quat.multiply(prot, local[:, j])  # joint_to_model, lean
        elif want is not None:
            local[:, j] = quat.multiply(quat.conjugate(prot), want)
            world_rot[:, j] = want  # prot * local, to rounding
        else:
            world_rot[:, j] = quat.multiply(prot, local[:, j])
        if j in placed:
            world_pos[:, j] = ppos + quat.rotate(prot, t_loc[j])
        if j == rig.pelvis:
            world_pos[:, j] = goals.pelvis
        done.add(j)
    return local, reached


def by_depth(skeleton: Skeleton, joints: list[int], last: set[int]) -> list[int]:
    """``joints`` (parents first, each one's ancestors among them) with the subtrees of
    ``last`` (the legs) after the others, each part by depth in the tree, then index: still
    parents first, and the limbs of both sides posed before any of them is solved, so that
    one two-bone call solves all four."""
    depth: dict[int, tuple[int, int]] = {}
    for j in joints:
        p = int(skeleton.parents[j])
        late, d = depth[p] if p >= 0 else (0, -1)
        depth[j] = (1 if j in last else late, d + 1)
    return sorted(joints, key=lambda j: (*depth[j], j))
