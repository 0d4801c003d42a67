"""Evaluate a loaded glTF :class:`~armatura.scene.model.Asset`: node transforms, morph
weights and deformed (skinned or morphed) vertices at any times, as glTF 2.0 defines them.

- :func:`pose_asset`: sample a clip (or the rest pose) at times ``(...)`` into every node's
  local TRS and model matrix, in glTF node index order, plus the morph weights of every node
  whose mesh has targets. Times clamp to each channel's keys (glTF); nodes the clip does not
  animate keep their node TRS (a ``matrix`` node its decomposition). A model matrix is the
  product of local matrices up the hierarchy; the scene adds nothing, so model space is what
  glTF calls world space.
- Morph weights: the clip's ``weights`` channel of the node, else ``node.weights``, else
  ``mesh.weights`` (zeros when the mesh has none).
- :func:`deformed_positions`: model-space positions of a primitive's vertices. A skinned node
  (``skin`` and JOINTS_n / WEIGHTS_n) is placed by its joints alone,
  ``sum_i w_i (jointModel_i @ IBM_i) @ (POSITION + sum_m weight_m target_m)``; the node's
  own transform is ignored, as the specification says. A morphed node without a skin is
  ``nodeModel @ (POSITION + sum_m ...)``. Weights that do not sum to 1 are normalized
  (:func:`armatura.skin.normalize_weights` warns), as the specification asks of clients.

Conventions: docs/conventions.md; the file format side: docs/gltf.md.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from armatura._checks import Float, as_float
from armatura.anim.clip import Clip
from armatura.anim.sample import sample, sample_weights
from armatura.errors import ArmaturaWarning, ValidationError
from armatura.math import transform
from armatura.morph import apply_morph
from armatura.scene.model import Asset, Primitive
from armatura.skeleton.fk import local_to_model
from armatura.skeleton.pose import Pose
from armatura.skin import normalize_weights, palette, skin_lbs

__all__ = ["AssetPose", "deformable_primitives", "deformed_positions", "pose_asset"]


@dataclass(frozen=True, slots=True)
class AssetPose:
    """An asset posed at ``times`` (any shape ``S``), every array in glTF node index order.

    ``local``: TRS of every node ``(*S, N, .)``; ``model``: model-space matrices
    ``(*S, N, 4, 4)``;
    ``morph_weights``: ``{node: (*S, M)}`` for every node whose mesh has ``M > 0`` targets.
    """

    times: Float
    local: Pose
    model: Float
    morph_weights: dict[int, Float]


def pose_asset(asset: Asset, times: ArrayLike, *, clip: Clip | None = None) -> AssetPose:
    """Sample ``clip`` (one of ``asset.clips``; None: the rest pose) at ``times`` seconds."""
    t = as_float(times, "times")
    if not np.all(np.isfinite(t)):
        raise ValidationError("times: expected finite seconds, got NaN or inf")
    skeleton = asset.skeleton
    if clip is None:
        pose = skeleton.rest.broadcast_to(t.shape)
    else:
        pose = sample(clip, skeleton, t)
    model = local_to_model(skeleton, pose)
    order = asset.joint_of_node  # glTF node -> skeleton joint
    local = Pose(
        pose.translation[..., order, :], pose.rotation[..., order, :], pose.scale[..., order, :]
    )
    animated = sample_weights(clip, t) if clip is not None else {}
    weights: dict[int, Float] = {}
    for node, mesh in enumerate(asset.node_mesh):
        if mesh is None or asset.meshes[mesh].target_count == 0:
            continue
        count = asset.meshes[mesh].target_count
        name = skeleton.names[order[node]]
        node_weights = asset.node_weights[node]
        if name in animated:
            w = animated[name]
        elif node_weights is not None:
            w = np.asarray(node_weights, dtype=np.float64)
        else:
            w = asset.meshes[mesh].weights
        weights[node] = np.broadcast_to(w, (*t.shape, count)).copy()
    return AssetPose(t, local, model[..., order, :, :], weights)


def _is_skinned(asset: Asset, node: int, prim: Primitive) -> bool:
    return asset.node_skin[node] is not None and prim.joints is not None


def deformable_primitives(asset: Asset) -> tuple[tuple[int, int], ...]:
    """``(node, primitive)`` of every skinned or morphed primitive a node draws, in order."""
    out = []
    for node, mesh in enumerate(asset.node_mesh):
        if mesh is None:
            continue
        for p, prim in enumerate(asset.meshes[mesh].primitives):
            if prim.targets or _is_skinned(asset, node, prim):
                out.append((node, p))
    return tuple(out)


def _vertex_indices(vertices: ArrayLike | None, count: int) -> NDArray[np.intp]:
    if vertices is None:
        return np.arange(count)
    idx = np.asarray(vertices)
    if idx.ndim != 1 or not (np.issubdtype(idx.dtype, np.integer) or idx.size == 0):
        raise ValidationError(f"vertices: expected a 1-D array of indices, got {idx.shape}")
    idx = idx.astype(np.intp)
    if idx.size and (idx.min() < 0 or idx.max() >= count):
        raise ValidationError(f"vertices: expected indices in 0..{count - 1}, got {idx.tolist()}")
    return idx


def _skin_weights(weights: Float) -> Float:
    """Rows normalized to sum 1 (warning when they did not); rows without weight stay 0."""
    sums = weights.sum(axis=-1)
    empty = sums == 0.0
    if not np.any(empty):
        return normalize_weights(weights)
    warnings.warn(
        f"weights: {int(empty.sum())} vertices have no joint weight; they skin to the origin",
        ArmaturaWarning,
        stacklevel=3,
    )
    out = np.zeros_like(weights)
    if not np.all(empty):
        out[~empty] = normalize_weights(weights[~empty])
    return out


def deformed_positions(
    asset: Asset,
    posed: AssetPose,
    node: int,
    primitive: int = 0,
    *,
    vertices: ArrayLike | None = None,
) -> Float:
    """Model-space positions ``(*S, n, 3)`` of primitive ``primitive`` of ``node``'s mesh.

    ``vertices`` selects vertex indices (default: all, ``0..V-1``). Morph targets apply
    first, then skinning (skinned nodes) or the node's model matrix (all others).
    """
    if not 0 <= node < asset.node_count:
        raise ValidationError(f"node: expected 0..{asset.node_count - 1}, got {node}")
    mesh_index = asset.node_mesh[node]
    if mesh_index is None:
        raise ValidationError(f"node: node {node} has no mesh")
    mesh = asset.meshes[mesh_index]
    if not 0 <= primitive < len(mesh.primitives):
        raise ValidationError(
            f"primitive: mesh {mesh_index} has {len(mesh.primitives)} primitives, got {primitive}"
        )
    prim = mesh.primitives[primitive]
    idx = _vertex_indices(vertices, prim.vertex_count)
    positions = prim.positions[idx]
    if prim.targets:
        deltas = np.stack([target.positions[idx] for target in prim.targets])
        positions = apply_morph(positions, deltas, posed.morph_weights[node])
    if _is_skinned(asset, node, prim):
        skin_index = asset.node_skin[node]
        assert skin_index is not None and prim.joints is not None and prim.weights is not None
        skin = asset.skins[skin_index]
        matrices = palette(posed.model[..., skin.joints, :, :], skin.inverse_bind)
        weights = _skin_weights(prim.weights[idx])
        out = skin_lbs(positions, prim.joints[idx], weights, matrices)
    else:
        model = posed.model[..., node, :, :]
        out = transform.transform_points(model[..., None, :, :], positions)
    shape = (*posed.times.shape, idx.size, 3)
    return np.broadcast_to(out, shape).copy()
