"""File formats: importers make plain data (Skeleton, Clip), writers take it back.

Submodules: :mod:`~armatura.io.bvh` (BVH motion capture, ``read`` / ``write``). Units, axes and
angle conventions of a format are converted here and nowhere else (docs/conventions.md).
"""

from armatura.io import bvh

__all__ = ["bvh"]
