"""File formats only: importers make plain data (Skeleton, Clip, a scene Asset), writers take
it back. Units, axes and angle conventions of a format are converted here and nowhere else
(docs/conventions.md).

- :mod:`~armatura.io.bvh`: BVH motion capture (``read`` / ``write``), a package.
- :mod:`~armatura.io.gltf`: glTF 2.0 and GLB (``read`` / ``write`` a scene ``Asset``), a
  package; pygltflib is its container only.
- One module per small format: :mod:`.clip_json` (sparse keyed clips), :mod:`.trace_files`
  (VR tracking traces), :mod:`.phoneme_files` (phoneme timings), :mod:`.crowd_files` (crowd
  scenes and trajectories), :mod:`.wav` (PCM audio); :mod:`.files` reads bytes and writes
  files atomically for all of them.
"""

from armatura.io import bvh

__all__ = ["bvh"]
