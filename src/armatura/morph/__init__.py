"""Morph targets (blendshapes): apply weighted deltas, make targets, bake skinned poses.

Guide: docs/skinning.md. Conventions: docs/conventions.md.
"""

from armatura.morph.blendshapes import apply_morph, bake_pose, target_from_meshes

__all__ = ["apply_morph", "bake_pose", "target_from_meshes"]
