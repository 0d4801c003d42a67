"""Skinning: skinning matrices, linear blend and dual-quaternion skinning, skin weights.

- :func:`palette`: ``joint_model @ inverse_bind`` per joint and frame (glTF).
- :func:`skin_lbs`: linear blend skinning, all vertices and frames in one call.
- :func:`skin_dqs`: dual-quaternion skinning (Kavan et al. 2007), volume-preserving twists.
- :func:`normalize_weights`, :func:`limit_influences`, :func:`automatic_weights`.

Guide: docs/skinning.md. Conventions: docs/conventions.md.
"""

from armatura.skin.dqs import skin_dqs
from armatura.skin.lbs import palette, skin_lbs
from armatura.skin.weights import automatic_weights, limit_influences, normalize_weights

__all__ = [
    "automatic_weights",
    "limit_influences",
    "normalize_weights",
    "palette",
    "skin_dqs",
    "skin_lbs",
]
