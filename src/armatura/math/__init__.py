"""Rotation and transform math, pure numpy (imports only ``armatura.errors`` of ours).

Submodules: :mod:`~armatura.math.quat` (unit quaternions x, y, z, w),
:mod:`~armatura.math.euler` (Euler angles, 12 orders, intrinsic or extrinsic) and
:mod:`~armatura.math.transform` (4x4 affine matrices, TRS). Conventions: docs/conventions.md.
"""

from armatura.math import quat, transform  # euler added below when present

__all__ = ["quat", "transform"]
