"""The scene model: what a glTF file holds, as plain validated data, and how it moves.

- :mod:`.model`: :class:`Asset` (a skeleton of nodes, meshes, skins, clips), :class:`Mesh`,
  :class:`Primitive`, :class:`MorphTarget`, :class:`Skin`.
- :mod:`.evaluate`: :func:`pose_asset` (every node's local and model transforms and morph
  weights at given times) and :func:`deformed_positions` (skinned, morphed vertices).
- :mod:`.body`: a generated skinned capsule body for any skeleton.
- :mod:`.motion_asset`: :func:`motion_to_asset`, a skeleton and its clips as an Asset.

Formats live in :mod:`armatura.io` (``io.gltf.read`` makes an Asset, ``io.gltf.write`` writes
one); domain packages build their own Assets (``face.asset``, ``agents.asset``).
"""

from armatura.scene.evaluate import AssetPose, deformable_primitives, deformed_positions, pose_asset
from armatura.scene.model import Asset, Mesh, MorphTarget, Primitive, Skin

__all__ = [
    "Asset",
    "AssetPose",
    "Mesh",
    "MorphTarget",
    "Primitive",
    "Skin",
    "deformable_primitives",
    "deformed_positions",
    "pose_asset",
]
