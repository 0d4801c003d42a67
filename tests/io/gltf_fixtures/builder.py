"""Write small glTF files from scratch (struct / numpy bytes), for the reader tests.

Independent of armatura's writer: a :class:`Builder` appends arrays to one binary buffer (each
view 4-byte aligned) and records the JSON by hand. :func:`small` is the valid file the broken
variants start from: a two-joint skin with morph targets and a three-channel animation.
"""

from __future__ import annotations

import base64
import copy
import json
import struct
from pathlib import Path
from typing import Any

import numpy as np

DTYPES = {5120: "<i1", 5121: "<u1", 5122: "<i2", 5123: "<u2", 5125: "<u4", 5126: "<f4"}
SIZES = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT2": 4, "MAT3": 9, "MAT4": 16}


class Builder:
    """A glTF document and its one binary buffer, built up accessor by accessor."""

    def __init__(self) -> None:
        self.doc: dict[str, Any] = {
            "asset": {"version": "2.0", "generator": "armatura tests"},
            "buffers": [],
            "bufferViews": [],
            "accessors": [],
        }
        self.bin = bytearray()

    def view(self, payload: bytes, stride: int | None = None) -> int:
        while len(self.bin) % 4:
            self.bin.append(0)
        view: dict[str, Any] = {
            "buffer": 0,
            "byteOffset": len(self.bin),
            "byteLength": len(payload),
        }
        if stride is not None:
            view["byteStride"] = stride
        self.bin.extend(payload)
        self.doc["bufferViews"].append(view)
        return len(self.doc["bufferViews"]) - 1

    def accessor(
        self,
        values: Any,
        component: int,
        kind: str,
        *,
        normalized: bool = False,
        view: int | None = None,
        offset: int = 0,
        count: int | None = None,
    ) -> int:
        """An accessor over ``values`` (tightly packed, column-major for matrices)."""
        arr = np.asarray(values)
        view_given = view
        if view is None:
            view = self.view(arr.astype(DTYPES[component]).tobytes())
        acc: dict[str, Any] = {
            "bufferView": view,
            "componentType": component,
            "count": count if count is not None else arr.size // SIZES[kind],
            "type": kind,
        }
        if view_given is None and arr.size:  # bounds, as the validator wants them
            flat = arr.astype(DTYPES[component]).reshape(acc["count"], -1).astype(float)
            cast = float if component == 5126 else int
            acc["min"] = [cast(v) for v in flat.min(axis=0)]
            acc["max"] = [cast(v) for v in flat.max(axis=0)]
        if offset:
            acc["byteOffset"] = offset
        if normalized:
            acc["normalized"] = True
        self.doc["accessors"].append(acc)
        return len(self.doc["accessors"]) - 1

    def floats(self, values: Any, kind: str) -> int:
        return self.accessor(np.asarray(values, dtype=np.float32), 5126, kind)

    def finish(self) -> tuple[dict[str, Any], bytes]:
        doc = copy.deepcopy(self.doc)
        doc["buffers"] = [{"byteLength": len(self.bin)}]
        return doc, bytes(self.bin)


def write_gltf(path: Path, doc: dict[str, Any], payload: bytes, *, embed: bool = False) -> Path:
    """``path`` (.gltf) with the buffer beside it as ``<stem>.bin``, or embedded as data: URI."""
    doc = copy.deepcopy(doc)
    if doc.get("buffers"):
        if embed:
            uri = "data:application/octet-stream;base64," + base64.b64encode(payload).decode()
        else:
            uri = path.stem + ".bin"
            (path.parent / uri).write_bytes(payload)
        doc["buffers"][0].setdefault("uri", uri)
    path.write_text(json.dumps(doc, indent=1))
    return path


def glb_bytes(doc: dict[str, Any], payload: bytes) -> bytes:
    """A GLB container: header, JSON chunk (space padded), BIN chunk (zero padded)."""
    text = json.dumps(doc).encode()
    text += b" " * (-len(text) % 4)
    body = struct.pack("<II", len(text), 0x4E4F534A) + text
    if payload:
        data = payload + b"\0" * (-len(payload) % 4)
        body += struct.pack("<II", len(data), 0x004E4942) + data
    return struct.pack("<4sII", b"glTF", 2, 12 + len(body)) + body


def small() -> tuple[dict[str, Any], bytes]:
    """The valid base file.

    Nodes: 0 ``mesh`` (skinned, mesh 0, skin 0), 1 ``root`` (translation) -> 2 ``tip``
    (rotation). Mesh 0: 4 vertices with NORMAL, JOINTS_0 / WEIGHTS_0, indices and 2 morph
    targets, default weights [0.25, 0.5]. Skin 0: joints [1, 2] with inverse bind matrices.
    Animation 0 ``wave``: sampler 0 LINEAR translation of node 1, sampler 1 STEP rotation of
    node 2, sampler 2 CUBICSPLINE weights of node 0 (accessors in that order after the mesh).
    """
    b = Builder()
    positions = [[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]]
    pos = b.floats(positions, "VEC3")
    nrm = b.floats([[0, 0, 1]] * 4, "VEC3")
    joints = b.accessor(np.array([[0, 0, 0, 0]] + [[0, 1, 0, 0]] * 3, dtype=np.uint8), 5121, "VEC4")
    weights = b.floats([[1, 0, 0, 0], [0.5, 0.5, 0, 0], [0, 1, 0, 0], [0.25, 0.75, 0, 0]], "VEC4")
    indices = b.accessor(np.array([0, 1, 2, 2, 1, 3], dtype=np.uint16), 5123, "SCALAR")
    t0 = b.floats([[0, 0, 0.5]] * 4, "VEC3")
    t1 = b.floats([[0, 0.5, 0]] * 4, "VEC3")
    ibm = np.stack([np.eye(4), np.eye(4)])
    ibm[1, 1, 3] = -1.0  # joint 1 (node 2) sits at y = 1 in the bind pose
    ibm_acc = b.floats(ibm.transpose(0, 2, 1), "MAT4")  # column-major
    times = b.floats([0.0, 1.0, 2.0], "SCALAR")
    trans = b.floats([[0, 0, 0], [1, 0, 0], [1, 1, 0]], "VEC3")
    rots = b.floats([[0, 0, 0, 1], [0, 0, 0.7071068, 0.7071068], [0, 0, 1, 0]], "VEC4")
    cubic = b.floats(np.tile([[0, 0], [0, 1], [0, 0]], (3, 1, 1)), "SCALAR")
    b.doc.update(
        {
            "scene": 0,
            "scenes": [{"nodes": [0, 1]}],
            "nodes": [
                {"name": "mesh", "mesh": 0, "skin": 0},
                {"name": "root", "children": [2], "translation": [0.0, 0.0, 0.0]},
                {"name": "tip", "translation": [0.0, 1.0, 0.0]},
            ],
            "meshes": [
                {
                    "name": "quad",
                    "weights": [0.25, 0.5],
                    "primitives": [
                        {
                            "attributes": {
                                "POSITION": pos,
                                "NORMAL": nrm,
                                "JOINTS_0": joints,
                                "WEIGHTS_0": weights,
                            },
                            "indices": indices,
                            "targets": [{"POSITION": t0}, {"POSITION": t1}],
                        }
                    ],
                }
            ],
            "skins": [{"joints": [1, 2], "inverseBindMatrices": ibm_acc}],
            "animations": [
                {
                    "name": "wave",
                    "samplers": [
                        {"input": times, "output": trans, "interpolation": "LINEAR"},
                        {"input": times, "output": rots, "interpolation": "STEP"},
                        {"input": times, "output": cubic, "interpolation": "CUBICSPLINE"},
                    ],
                    "channels": [
                        {"sampler": 0, "target": {"node": 1, "path": "translation"}},
                        {"sampler": 1, "target": {"node": 2, "path": "rotation"}},
                        {"sampler": 2, "target": {"node": 0, "path": "weights"}},
                    ],
                }
            ],
        }
    )
    return b.finish()


def slide(b: Builder, node: int = 0, to: tuple[float, float, float] = (1.0, 0.0, 0.0)) -> Any:
    """Add a 2-key LINEAR translation clip of ``node`` (from the origin at 0 s to ``to`` at 1 s)
    to ``b``'s accessors; returns the animation's JSON, named ``"slide"``."""
    times = b.floats([0.0, 1.0], "SCALAR")
    values = b.floats([[0.0, 0.0, 0.0], list(to)], "VEC3")
    return {
        "name": "slide",
        "samplers": [{"input": times, "output": values}],
        "channels": [{"sampler": 0, "target": {"node": node, "path": "translation"}}],
    }
