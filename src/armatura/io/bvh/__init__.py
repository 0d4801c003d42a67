"""BVH (Biovision Hierarchy) motion capture: :func:`read` a file, :func:`write` one.

``skeleton, clip = bvh.read(path, scale=...)``; what a loaded file becomes is written in
:mod:`.reader`. Parsing: :mod:`.tokens`, :mod:`.hierarchy`, :mod:`.motion`; writing:
:mod:`.writer`; a scene as a BVH layout: :mod:`.from_asset`. User guide: docs/bvh.md.
"""

from armatura.io.bvh.reader import Bvh, read
from armatura.io.bvh.writer import write

__all__ = ["Bvh", "read", "write"]
