"""``armatura-clip`` JSON: clips with arbitrary key times, optionally with their skeleton.

BVH stores only uniformly sampled frames; this format keeps every track's own key times (as
:func:`armatura.anim.reduce.reduce_clip` leaves them). One document, units and axes armatura's
(docs/conventions.md), written as the clip holds them::

    {"format": "armatura-clip", "version": 1, "name": "walk",
     "skeleton": {"names": [...], "parents": [-1, 0, ...], "rest": {"translation": [[x, y, z],
                  ...], "rotation": [[x, y, z, w], ...], "scale": [[x, y, z], ...]}} or null,
     "channels": [{"target": "Hips", "path": "rotation", "interpolation": "linear",
                   "times": [t0, t1, ...], "values": [[x, y, z, w], ...]}, ...]}

``path``: ``translation`` / ``scale`` (3 numbers a key), ``rotation`` (4: x, y, z, w) or
``weights`` (W, the same for every key). ``interpolation``: ``step``, ``linear``,
``cubicspline`` (keys ``[in-tangent, value, out-tangent]`` as in glTF), ``bezier`` (with
``"handles"``, ``(K, 2, 2, d)``) or ``rotation_spline``; a linear track may carry ``"easing"``
(one name or null per segment). ``times``: seconds, strictly increasing, one per key. Numbers
are written with ``repr`` precision, so a round trip is exact; other fields are ignored.

:func:`read` validates everything and raises only ArmaturaError subclasses:
:class:`~armatura.errors.ParseError` with the file and a JSON pointer (``walk.json:/channels/3/
times/5: key 5 at 0.2 s is not after key 4 at 0.3 s``), or line and column for malformed JSON;
UnsupportedError for another version. A rotation off unit length is renormalized with an
:class:`~armatura.errors.ArmaturaWarning`. :func:`write` writes a temporary file in the same
directory and renames it over the target.
"""

from __future__ import annotations

import json
import math
import os
import warnings
from itertools import chain
from typing import Any

import numpy as np

from armatura._checks import Float
from armatura.anim.clip import PATHS, Channel, Clip
from armatura.anim.track import INTERPOLATIONS, Track
from armatura.errors import ArmaturaWarning, ParseError, UnsupportedError, ValidationError
from armatura.io.files import read_bytes, write_bytes
from armatura.skeleton.pose import Pose
from armatura.skeleton.skeleton import Skeleton

__all__ = ["FORMAT", "VERSION", "read", "write"]

FORMAT = "armatura-clip"
VERSION = 1
_WIDTH = {"translation": 3, "rotation": 4, "scale": 3}
_UNIT_TOLERANCE = 1e-6


def _dumps(value: Any) -> str:
    return json.dumps(value, allow_nan=False, ensure_ascii=False, separators=(",", ":"))


def write(path: str | os.PathLike[str], clip: Clip, skeleton: Skeleton | None = None) -> None:
    """Write ``clip`` (and ``skeleton``, or ``null``) as an ``armatura-clip`` JSON file, one
    channel per line."""
    if not isinstance(clip, Clip):
        raise ValidationError(f"clip: expected a Clip, got {type(clip).__name__}")
    if skeleton is not None and not isinstance(skeleton, Skeleton):
        raise ValidationError(f"skeleton: expected a Skeleton or None, got {skeleton!r}")
    body = None
    if skeleton is not None:
        rest = {k: getattr(skeleton.rest, k).tolist() for k in ("translation", "rotation", "scale")}
        body = {"names": list(skeleton.names), "parents": skeleton.parents.tolist(), "rest": rest}
    doc = {"format": FORMAT, "version": VERSION, "name": clip.name, "skeleton": body}
    rows = []
    for c in clip.channels:
        track = c.track
        row: dict[str, Any] = {
            "target": c.target,
            "path": c.path,
            "interpolation": track.interpolation,
        }
        row |= {"times": track.times.tolist(), "values": track.values.tolist()}
        if track.handles is not None:
            row["handles"] = track.handles.tolist()
        if track.easing is not None:
            row["easing"] = list(track.easing)
        rows.append(row)
    channels = "".join(("\n" if k == 0 else ",\n") + _dumps(r) for k, r in enumerate(rows))
    text = _dumps(doc)[:-1] + ',\n"channels":[' + channels + ("\n" if rows else "") + "]}\n"
    write_bytes(path, text.encode("utf-8"))


def _kind(value: Any) -> str:
    if isinstance(value, bool):
        return "a boolean"
    kinds = {str: "a string", int: "an integer", float: "a number", list: "an array"}
    return "null" if value is None else kinds.get(type(value), "an object")


class _Reader:
    """Typed access to the decoded document; every failure is a ParseError with a pointer."""

    def __init__(self, path: str) -> None:
        self.path = path

    def fail(self, pointer: str, message: str) -> ParseError:
        return ParseError(self.path, message, pointer=pointer or "/")

    def field(
        self, node: Any, pointer: str, name: str, kind: type | tuple[type, ...], what: str
    ) -> Any:
        """``node[name]``, which must be of ``kind`` (``what`` names it in messages)."""
        if not isinstance(node, dict):
            raise self.fail(pointer, f"expected an object, got {_kind(node)}")
        if name not in node:
            raise self.fail(pointer, f"missing field {name!r}")
        value = node[name]
        if not isinstance(value, kind) or isinstance(value, bool):
            raise self.fail(f"{pointer}/{name}", f"expected {what}, got {_kind(value)}")
        return value

    def numbers(self, value: Any, pointer: str, shape: tuple[int | None, ...]) -> Float:
        """Finite float64 array of ``shape`` (``None``: any length, the same throughout)."""
        if shape[0] == 0 and value == []:
            return np.zeros(tuple(w or 0 for w in shape))
        try:
            arr = np.array(value, dtype=np.float64)
            fits = arr.ndim == len(shape)
            fits = fits and all(w in (None, a) for a, w in zip(arr.shape, shape, strict=True))
        except (ValueError, TypeError, OverflowError):
            fits = False
        if fits:
            flat = value
            for _ in range(len(shape) - 1):
                flat = chain.from_iterable(flat)
            if set(map(type, flat)) <= {int, float} and np.all(np.isfinite(arr)):
                return arr
        self._walk(value, pointer, shape, {})
        raise self.fail(pointer, f"expected an array of shape {shape}")  # pragma: no cover

    def _walk(self, value: Any, pointer: str, shape: tuple[int | None, ...], seen: dict) -> None:
        """Raise the first thing wrong in ``value`` (the slow path of :meth:`numbers`)."""
        if not shape:
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise self.fail(pointer, f"expected a number, got {_kind(value)}")
            try:
                finite = math.isfinite(float(value))
            except OverflowError:
                finite = False
            if not finite:
                raise self.fail(pointer, f"expected a finite number, got {value!r}")
            return
        if not isinstance(value, list):
            raise self.fail(pointer, f"expected an array, got {_kind(value)}")
        depth = len(shape)
        want = shape[0] if shape[0] is not None else seen.setdefault(depth, len(value))
        if len(value) != want:
            raise self.fail(pointer, f"expected {want} entries, got {len(value)}")
        for k, item in enumerate(value):
            self._walk(item, f"{pointer}/{k}", shape[1:], seen)

    def unit(self, q: Float, pointer: str, cubic: bool) -> Float:
        """Rotations (the key values of cubicspline triplets) renormalized, with a warning."""
        keys = q[:, 1] if cubic else q
        norm = np.linalg.norm(keys, axis=-1)
        if np.any(norm < 1e-12):
            k = int(np.flatnonzero(norm < 1e-12)[0])
            raise self.fail(f"{pointer}/{k}", "expected a unit quaternion, got a zero one")
        off = np.abs(norm - 1.0) > _UNIT_TOLERANCE
        if not off.any():
            return q
        first = int(np.flatnonzero(off)[0])
        warnings.warn(
            f"{self.path}:{pointer}: {int(off.sum())} quaternion(s) not of unit length (first: "
            f"key {first}, norm {float(norm[first])!r}); renormalized",
            ArmaturaWarning,
            stacklevel=4,
        )
        out = q.copy()
        if cubic:
            out[:, 1] = keys / norm[:, None]
        else:
            out = keys / norm[:, None]
        return out

    def skeleton(self, node: dict[str, Any]) -> Skeleton:
        at = "/skeleton"
        names = self.field(node, at, "names", list, "an array of joint names")
        for j, n in enumerate(names):
            if not isinstance(n, str) or not n:
                raise self.fail(f"{at}/names/{j}", f"expected a non-empty string, got {_kind(n)}")
        count = len(names)
        parents = self.field(node, at, "parents", list, "an array of parent indices")
        if len(parents) != count:
            raise self.fail(
                f"{at}/parents", f"expected {count} entries (one per name), got {len(parents)}"
            )
        for j, p in enumerate(parents):
            if isinstance(p, bool) or not isinstance(p, int) or not -1 <= p < j:
                want = f"-1 or an index < {j} (parents come first)"
                raise self.fail(f"{at}/parents/{j}", f"expected {want}, got {p!r}")
        rest = self.field(node, at, "rest", dict, "an object")
        trs = {}
        for key, width in (("translation", 3), ("rotation", 4), ("scale", 3)):
            where = f"{at}/rest/{key}"
            raw = self.field(rest, f"{at}/rest", key, list, f"an array of {count} rows")
            trs[key] = self.numbers(raw, where, (count, width))
        trs["rotation"] = self.unit(trs["rotation"], f"{at}/rest/rotation", False)
        try:
            pose = Pose(trs["translation"], trs["rotation"], trs["scale"])
            return Skeleton(tuple(names), np.array(parents, dtype=np.int32), pose)
        except ValidationError as exc:
            raise self.fail(at, str(exc)) from None

    def channel(self, node: Any, at: str) -> Channel:
        target = self.field(node, at, "target", str, "a string")
        path = self.field(node, at, "path", str, "a string")
        if path not in PATHS:
            raise self.fail(f"{at}/path", f"expected one of {', '.join(PATHS)}, got {path!r}")
        interpolation = self.field(node, at, "interpolation", str, "a string")
        if interpolation not in INTERPOLATIONS:
            raise self.fail(
                f"{at}/interpolation",
                f"expected one of {', '.join(INTERPOLATIONS)}, got {interpolation!r}",
            )
        times = self.numbers(
            self.field(node, at, "times", list, "an array"), f"{at}/times", (None,)
        )
        if times.size == 0:
            raise self.fail(f"{at}/times", "expected at least one key")
        bad = np.flatnonzero(np.diff(times) <= 0)
        if bad.size:
            k = int(bad[0]) + 1
            raise self.fail(
                f"{at}/times/{k}",
                f"key {k} at {float(times[k])!r} s is not after key {k - 1} at "
                f"{float(times[k - 1])!r} s (times must be strictly increasing)",
            )
        raw = self.field(node, at, "values", list, "an array")
        if len(raw) != times.size:
            raise self.fail(
                f"{at}/values", f"expected {times.size} keys (one per time), got {len(raw)}"
            )
        cubic = interpolation == "cubicspline"
        width = _WIDTH.get(path)
        values = self.numbers(
            raw, f"{at}/values", (times.size, 3, width) if cubic else (times.size, width)
        )
        if values.shape[-1] == 0:
            raise self.fail(f"{at}/values/0", "expected at least one weight per key")
        if path == "rotation":
            values = self.unit(values, f"{at}/values", cubic)
        handles = easing = None
        if interpolation == "bezier":
            raw = self.field(node, at, "handles", list, "an array")
            handles = self.numbers(raw, f"{at}/handles", (times.size, 2, 2, *values.shape[1:]))
        if node.get("easing") is not None:
            easing = self.field(node, at, "easing", list, "an array of easing names or null")
            for k, name in enumerate(easing):
                if name is not None and not isinstance(name, str):
                    raise self.fail(
                        f"{at}/easing/{k}", f"expected a name or null, got {_kind(name)}"
                    )
        try:
            track = Track(times, values, interpolation, handles, easing)
            return Channel(target, path, track)
        except ValidationError as exc:  # easing names and counts, rotation_spline paths
            raise self.fail(at, str(exc)) from None


def read(path: str | os.PathLike[str]) -> tuple[Skeleton | None, Clip]:
    """Load an ``armatura-clip`` JSON file: ``(skeleton or None, clip)``.

    Raises only :class:`~armatura.errors.ArmaturaError` subclasses: ParseError for anything
    malformed (with line:col or a JSON pointer), UnsupportedError for a later version.
    """
    where = os.fspath(path)
    data = read_bytes(where, "an armatura-clip JSON file")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = data[: exc.start].count(b"\n") + 1
        col = exc.start - (data.rfind(b"\n", 0, exc.start) + 1) + 1
        raise ParseError(where, "bytes that are not UTF-8", line=line, col=col) from None
    try:
        doc = json.loads(text.removeprefix("\ufeff"))
    except json.JSONDecodeError as exc:
        raise ParseError(where, exc.msg, line=exc.lineno, col=exc.colno) from None
    except (ValueError, RecursionError) as exc:  # e.g. an integer with too many digits
        raise ParseError(where, f"cannot decode the JSON ({exc})") from None
    reader = _Reader(where)
    fmt = reader.field(doc, "", "format", str, f"the string {FORMAT!r}")
    if fmt != FORMAT:
        raise reader.fail("/format", f"expected {FORMAT!r}, got {fmt!r}")
    version = reader.field(doc, "", "version", int, "an integer")
    if version != VERSION:
        raise UnsupportedError(
            f"{where}:/version: version {version} is not supported (this reads {VERSION})"
        )
    name = reader.field(doc, "", "name", str, "a string")
    node = reader.field(doc, "", "skeleton", (dict, type(None)), "an object or null")
    skeleton = None if node is None else reader.skeleton(node)
    nodes = reader.field(doc, "", "channels", list, "an array")
    channels = []
    seen: dict[tuple[str, str], int] = {}
    for i, item in enumerate(nodes):
        c = reader.channel(item, f"/channels/{i}")
        if (c.target, c.path) in seen:
            raise reader.fail(
                f"/channels/{i}",
                f"{c.target}.{c.path} is animated twice (also /channels/{seen[c.target, c.path]})",
            )
        seen[c.target, c.path] = i
        channels.append(c)
    return skeleton, Clip(name, tuple(channels))
