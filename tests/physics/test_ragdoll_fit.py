"""Capsule radii fitted to a skinned mesh: a mesh of sleeves of known radius around the bones."""

from __future__ import annotations

import numpy as np
import pytest

from armatura.motion import humanoid_skeleton
from armatura.physics import ragdoll_from_skeleton
from armatura.physics.fit import fitted_radii, ragdoll_from_asset
from armatura.scene.model import Asset, Mesh, Primitive, Skin
from armatura.skeleton import local_to_model

RADIUS = 0.04


def _sleeved() -> tuple[Asset, list[str]]:
    """The humanoid with a sleeve of radius RADIUS round the middle of every capsule longer
    than 5 cm, each sleeve skinned wholly to its body's joint (model space = bind pose)."""
    skeleton = humanoid_skeleton()
    spec = ragdoll_from_skeleton(skeleton)
    model = local_to_model(skeleton)
    positions, joints, sleeved = [], [], []
    for b, j in enumerate(spec.body_joint):
        a, z = (model[j, :3, :3] @ spec.capsule[b].T + model[j, :3, 3:4]).T
        axis = z - a
        if np.linalg.norm(axis) < 0.05:
            continue
        u = np.cross(axis, [0.3, 0.5, 0.7])
        u /= np.linalg.norm(u)
        v = np.cross(axis / np.linalg.norm(axis), u)
        angle = np.linspace(0, 2 * np.pi, 16, endpoint=False)
        ring = RADIUS * (np.cos(angle)[:, None] * u + np.sin(angle)[:, None] * v)
        for s in (0.2, 0.4, 0.6, 0.8):
            positions.append(a + s * axis + ring)
            joints.append(np.full(16, j))
        sleeved.append(spec.body_names[b])
    count = sum(len(p) for p in positions)
    zeros = np.zeros((count, 3), dtype=np.int32)
    prim = Primitive(
        positions=np.concatenate(positions),
        joints=np.column_stack([np.concatenate(joints), zeros]),
        weights=np.column_stack([np.ones(count), np.zeros((count, 3))]),
    )
    n = len(skeleton)
    asset = Asset(
        name="sleeved",
        skeleton=skeleton,
        node_of_joint=np.arange(n),
        meshes=(Mesh("body", (prim,)),),
        skins=(Skin("skin", np.arange(n), np.linalg.inv(model)),),
        node_mesh=(0, *([None] * (n - 1))),
        node_skin=(0, *([None] * (n - 1))),
    )
    return asset, sleeved


def test_fitted_radii_find_the_sleeves() -> None:
    asset, sleeved = _sleeved()
    radii = fitted_radii(asset)
    assert sorted(radii) == sorted(sleeved)
    assert np.allclose(list(radii.values()), RADIUS, atol=1e-9)


def test_ragdoll_from_asset_uses_them() -> None:
    asset, sleeved = _sleeved()
    spec = ragdoll_from_asset(asset, total_mass=60.0)
    table = ragdoll_from_skeleton(asset.skeleton, total_mass=60.0)
    for b, name in enumerate(spec.body_names):
        expected = RADIUS if name in sleeved else table.radius[b]
        assert spec.radius[b] == pytest.approx(expected)
    assert spec.total_mass == pytest.approx(60.0)
    assert not np.allclose(spec.mass, table.mass)  # volumes changed, masses follow
