"""glTF 2.0 (``.gltf`` and ``.glb``): :func:`read` a file into a :class:`~armatura.scene.Asset`,
:func:`write` an Asset back. pygltflib serves as the container only (:mod:`._pygltf`).

Reading: :mod:`.reader` (the entry point), :mod:`.document` (pointer-aware JSON access),
:mod:`.buffers`, :mod:`.accessors`, :mod:`.nodes`, :mod:`.meshes`, :mod:`.animation`.
Writing: :mod:`.writer` (the entry point), :mod:`.mesh_json`, :mod:`.packing` (accessors,
buffer views, GLB), :mod:`.bake` (tracks glTF cannot hold, resampled). User guide: docs/gltf.md.
"""

from armatura.io.gltf.reader import IGNORABLE_EXTENSIONS, read
from armatura.io.gltf.writer import VERTEX_COLOR_MATERIAL, Encoded, encode, write

__all__ = ["IGNORABLE_EXTENSIONS", "VERTEX_COLOR_MATERIAL", "Encoded", "encode", "read", "write"]
