"""A deliberately naive glTF reference, written from the specification for the tests.

Nothing here uses armatura: raw JSON via ``json``, GLB chunks and accessor elements via
``struct`` one element at a time, node matrices by recursion up the parents, interpolation by
a linear scan for the key, skinning per vertex. Slow and plain on purpose, so that the tests
compare armatura against an implementation that shares none of its code.
"""

from __future__ import annotations

import base64
import json
import math
import struct
from pathlib import Path
from typing import Any

import numpy as np

FORMATS = {5120: "b", 5121: "B", 5122: "h", 5123: "H", 5125: "I", 5126: "f"}
SIZES = {5120: 1, 5121: 1, 5122: 2, 5123: 2, 5125: 4, 5126: 4}
COMPONENTS = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT4": 16}


class Raw:
    """The JSON and buffers of a .gltf / .glb file, read without armatura."""

    def __init__(self, path: Path) -> None:
        data = path.read_bytes()
        binary = b""
        if data[:4] == b"glTF":
            (json_len,) = struct.unpack_from("<I", data, 12)
            self.json: dict[str, Any] = json.loads(data[20 : 20 + json_len])
            rest = 20 + json_len
            if rest < len(data):
                (bin_len,) = struct.unpack_from("<I", data, rest)
                binary = data[rest + 8 : rest + 8 + bin_len]
        else:
            self.json = json.loads(data)
        self.buffers = []
        for buf in self.json.get("buffers", []):
            uri = buf.get("uri")
            if uri is None:
                self.buffers.append(binary)
            elif uri.startswith("data:"):
                self.buffers.append(base64.b64decode(uri.split(",", 1)[1]))
            else:
                self.buffers.append((path.parent / uri).read_bytes())

    def accessor(self, index: int) -> list[list[float]]:
        """Elements as lists of numbers (matrices column-major, as stored)."""
        acc = self.json["accessors"][index]
        view = self.json["bufferViews"][acc["bufferView"]]
        buf = self.buffers[view["buffer"]]
        n = COMPONENTS[acc["type"]]
        size = SIZES[acc["componentType"]]
        stride = view.get("byteStride", n * size)
        start = view.get("byteOffset", 0) + acc.get("byteOffset", 0)
        fmt = "<" + FORMATS[acc["componentType"]] * n
        out = []
        for k in range(acc["count"]):
            values = list(struct.unpack_from(fmt, buf, start + k * stride))
            if acc.get("normalized"):
                values = [_unnormalize(v, acc["componentType"]) for v in values]
            out.append(values)
        return out

    def scalars(self, index: int) -> list[float]:
        return [v[0] for v in self.accessor(index)]


def _unnormalize(c: float, component: int) -> float:
    return {
        5120: lambda: max(c / 127.0, -1.0),
        5121: lambda: c / 255.0,
        5122: lambda: max(c / 32767.0, -1.0),
        5123: lambda: c / 65535.0,
    }[component]()


# ---------------------------------------------------------------------------------- math


def quat_matrix(q: list[float]) -> np.ndarray:
    x, y, z, w = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def trs_matrix(t: list[float], r: list[float], s: list[float]) -> np.ndarray:
    m = np.eye(4)
    m[:3, :3] = quat_matrix(r) @ np.diag(s)
    m[:3, 3] = t
    return m


def node_local(node: dict[str, Any]) -> np.ndarray:
    if "matrix" in node:
        return np.array(node["matrix"], dtype=float).reshape(4, 4).T
    return trs_matrix(
        node.get("translation", [0, 0, 0]),
        node.get("rotation", [0, 0, 0, 1]),
        node.get("scale", [1, 1, 1]),
    )


def slerp(a: list[float], b: list[float], t: float) -> list[float]:
    """The specification's slerp (short arc)."""
    d = sum(x * y for x, y in zip(a, b, strict=True))
    if d < 0:
        b = [-x for x in b]
        d = -d
    if d > 0.9999999:
        out = [x + t * (y - x) for x, y in zip(a, b, strict=True)]
    else:
        theta = math.acos(d)
        wa = math.sin((1 - t) * theta) / math.sin(theta)
        wb = math.sin(t * theta) / math.sin(theta)
        out = [wa * x + wb * y for x, y in zip(a, b, strict=True)]
    n = math.sqrt(sum(x * x for x in out))
    return [x / n for x in out]


def interpolate(
    times: list[float], values: list[list[float]], mode: str, t: float, *, rotation: bool
) -> list[float]:
    """glTF 2.0 Appendix C: clamp outside the keys, STEP, LINEAR (slerp), CUBICSPLINE."""
    cubic = mode == "CUBICSPLINE"

    def value(k: int) -> list[float]:
        return values[3 * k + 1] if cubic else values[k]

    if t <= times[0]:
        return _unit(value(0)) if rotation else value(0)
    if t >= times[-1]:
        return _unit(value(len(times) - 1)) if rotation else value(len(times) - 1)
    k = 0
    while times[k + 1] <= t:
        k += 1
    td = times[k + 1] - times[k]
    u = (t - times[k]) / td
    if mode == "STEP":
        return _unit(values[k]) if rotation else values[k]
    if mode == "LINEAR":
        a, b = values[k], values[k + 1]
        if rotation:
            return slerp(_unit(a), _unit(b), u)
        return [x + u * (y - x) for x, y in zip(a, b, strict=True)]
    v0, b0 = values[3 * k + 1], values[3 * k + 2]
    v1, a1 = values[3 * k + 4], values[3 * k + 3]
    out = [
        (2 * u**3 - 3 * u**2 + 1) * p0
        + td * (u**3 - 2 * u**2 + u) * m0
        + (-2 * u**3 + 3 * u**2) * p1
        + td * (u**3 - u**2) * m1
        for p0, m0, p1, m1 in zip(v0, b0, v1, a1, strict=True)
    ]
    return _unit(out) if rotation else out


def _unit(q: list[float]) -> list[float]:
    n = math.sqrt(sum(x * x for x in q))
    return [x / n for x in q]


# ---------------------------------------------------------------------------------- scene


class Scene:
    """Node transforms of a raw asset at one time of one animation (or the rest pose)."""

    def __init__(self, raw: Raw, animation: int | None, t: float) -> None:
        self.raw = raw
        nodes = raw.json.get("nodes", [])
        self.parent = [-1] * len(nodes)
        for i, node in enumerate(nodes):
            for c in node.get("children", []):
                self.parent[c] = i
        self.trs = [
            [
                list(n.get("translation", [0, 0, 0])),
                _unit(list(n.get("rotation", [0, 0, 0, 1]))),  # the spec: unit quaternions
                list(n.get("scale", [1, 1, 1])),
            ]
            for n in nodes
        ]
        self.rest = [[list(v) for v in trs] for trs in self.trs]
        self.weights: dict[int, list[float]] = {}
        if animation is None:
            return
        anim = raw.json["animations"][animation]
        for channel in anim["channels"]:
            sampler = anim["samplers"][channel["sampler"]]
            node, path = channel["target"]["node"], channel["target"]["path"]
            times = raw.scalars(sampler["input"])
            values = raw.accessor(sampler["output"])
            mode = sampler.get("interpolation", "LINEAR")
            if path == "weights":
                m = len(values) // len(times) // (3 if mode == "CUBICSPLINE" else 1)
                flat = [v[0] for v in values]
                values = [flat[i : i + m] for i in range(0, len(flat), m)]
                self.weights[node] = interpolate(times, values, mode, t, rotation=False)
            else:
                slot = ["translation", "rotation", "scale"].index(path)
                self.trs[node][slot] = interpolate(
                    times, values, mode, t, rotation=path == "rotation"
                )

    def local(self, i: int) -> np.ndarray:
        node = self.raw.json["nodes"][i]
        if "matrix" in node and self.trs[i] == self.rest[i]:
            return node_local(node)
        return trs_matrix(*self.trs[i])

    def world(self, i: int) -> np.ndarray:
        m = self.local(i)
        p = self.parent[i]
        return m if p < 0 else self.world(p) @ m

    def morph_weights(self, i: int) -> list[float]:
        if i in self.weights:
            return self.weights[i]
        node = self.raw.json["nodes"][i]
        mesh = self.raw.json["meshes"][node["mesh"]]
        m = len(mesh["primitives"][0].get("targets", []))
        return node.get("weights", mesh.get("weights", [0.0] * m))

    def vertices(self, node: int, primitive: int) -> np.ndarray:
        """World positions of every vertex, one at a time (morph, then skin or node world)."""
        raw = self.raw
        n = raw.json["nodes"][node]
        prim = raw.json["meshes"][n["mesh"]]["primitives"][primitive]
        attrs = prim["attributes"]
        positions = raw.accessor(attrs["POSITION"])
        targets = [raw.accessor(tg["POSITION"]) for tg in prim.get("targets", [])]
        weights = self.morph_weights(node) if targets else []
        sets = [
            (raw.accessor(attrs[f"JOINTS_{s}"]), raw.accessor(attrs[f"WEIGHTS_{s}"]))
            for s in range(4)
            if f"JOINTS_{s}" in attrs
        ]
        skinned = "skin" in n and sets
        if skinned:
            skin = raw.json["skins"][n["skin"]]
            ibms = raw.accessor(skin["inverseBindMatrices"])
            palette = [
                self.world(j) @ np.array(ibms[k]).reshape(4, 4).T
                for k, j in enumerate(skin["joints"])
            ]
        out = []
        for v, p in enumerate(positions):
            q = np.array(p, dtype=float)
            for w, target in zip(weights, targets, strict=True):
                q = q + w * np.array(target[v])
            h = np.append(q, 1.0)
            if skinned:
                pairs = [(j, w) for js, ws in sets for j, w in zip(js[v], ws[v], strict=True)]
                total = sum(w for _, w in pairs)
                m = sum(w / total * palette[int(j)] for j, w in pairs)
                out.append((m @ h)[:3])
            else:
                out.append((self.world(node) @ h)[:3])
        return np.array(out)
