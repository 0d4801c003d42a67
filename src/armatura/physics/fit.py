"""Capsule radii fitted to a skinned mesh: the ragdoll of a character as it is drawn.

:func:`fitted_radii` poses the asset at rest, gives every skinned vertex to the body of the
joint that weighs it most (a finger's vertex to the hand, whose body carries the fingers) and
takes, per body, the median distance of its vertices from its capsule's axis segment (at
least :data:`MIN_VERTICES` vertices; a body with fewer keeps the table's radius). The median
keeps a sleeve's radius where a few vertices of a cuff or a collar stand off the bone. The
result, joint name -> radius, goes to :func:`~armatura.physics.rig.ragdoll_from_skeleton`
as ``radii=``; :func:`ragdoll_from_asset` does both.
"""

from __future__ import annotations

import numpy as np

from armatura.physics.ragdoll_spec import RagdollSpec
from armatura.physics.rig import ragdoll_from_skeleton
from armatura.scene.evaluate import deformable_primitives, deformed_positions, pose_asset
from armatura.scene.model import Asset
from armatura.skeleton import local_to_model
from armatura.skeleton.bone_map import BoneMap

__all__ = ["MIN_VERTICES", "fitted_radii", "ragdoll_from_asset"]

#: Fewest vertices a body needs for its radius to be fitted.
MIN_VERTICES = 8


def _segment_distance(points: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance of ``points (N, 3)`` from the segment ``ab``."""
    d = b - a
    length2 = float(d @ d)
    t = np.clip((points - a) @ d / length2, 0.0, 1.0) if length2 > 1e-18 else np.zeros(len(points))
    return np.linalg.norm(points - (a + t[:, None] * d), axis=-1)


def fitted_radii(asset: Asset, spec: RagdollSpec | None = None) -> dict[str, float]:
    """Joint name -> capsule radius (m) of each body of ``spec`` (default: the table ragdoll
    of ``asset.skeleton``) that enough skinned vertices weigh (module doc)."""
    spec = spec or ragdoll_from_skeleton(asset.skeleton)
    posed = pose_asset(asset, np.array(0.0))
    body_of = spec.body_of()
    joint_of_node = asset.joint_of_node
    model = local_to_model(spec.skeleton)[spec.body_joint]
    ends = np.einsum("bij,bkj->bki", model[:, :3, :3], spec.capsule) + model[:, None, :3, 3]
    found: list[list[np.ndarray]] = [[] for _ in range(spec.body_count)]
    for node, p in deformable_primitives(asset):
        skin_index = asset.node_skin[node]
        prim = asset.meshes[asset.node_mesh[node]].primitives[p]  # type: ignore[index]
        if skin_index is None or prim.joints is None or prim.weights is None:
            continue
        positions = deformed_positions(asset, posed, node, p)
        strongest = prim.joints[np.arange(prim.vertex_count), np.argmax(prim.weights, axis=1)]
        joints = joint_of_node[asset.skins[skin_index].joints[strongest]]
        bodies = body_of[joints]
        for b in np.unique(bodies[bodies >= 0]):
            found[int(b)].append(positions[bodies == b])
    out: dict[str, float] = {}
    for b in range(spec.body_count):
        if not found[b]:
            continue
        points = np.concatenate(found[b])
        if len(points) < MIN_VERTICES:
            continue
        radius = float(np.median(_segment_distance(points, ends[b, 0], ends[b, 1])))
        if radius > 1e-4:
            out[spec.body_names[b]] = radius
    return out


def ragdoll_from_asset(
    asset: Asset, *, total_mass: float = 75.0, bone_map: BoneMap | None = None
) -> RagdollSpec:
    """:func:`~armatura.physics.rig.ragdoll_from_skeleton` of ``asset.skeleton`` with its
    radii fitted to the asset's skinned meshes (the table's where a body has no vertices)."""
    table = ragdoll_from_skeleton(asset.skeleton, total_mass=total_mass, bone_map=bone_map)
    radii = fitted_radii(asset, table)
    if not radii:
        return table
    return ragdoll_from_skeleton(
        asset.skeleton, total_mass=total_mass, bone_map=bone_map, radii=radii
    )
