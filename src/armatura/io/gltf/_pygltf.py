"""The glTF container, and the one module that imports pygltflib.

armatura splits the GLB chunks itself (a truncated chunk is a :class:`ParseError`, not a short
read) and parses the JSON once with :mod:`json`. Every value armatura uses is validated from
that raw JSON by :mod:`armatura.io.gltf.document`, with its JSON pointer (pygltflib's
dataclasses coerce wrong types silently: ``"translation": "123"`` becomes ``[1.0, 2.0,
3.0]``). pygltflib builds the parts armatura does not read (:data:`OWN_PARTS` are the others),
and its complaint about them is an error too, raised only when armatura's own checks find
nothing.
"""

from __future__ import annotations

import json
import struct
import warnings
from dataclasses import dataclass
from typing import Any

import pygltflib

from armatura.errors import ArmaturaWarning, ParseError
from armatura.limits import parse_failure

__all__ = ["Container", "read_container"]

GLB_MAGIC = b"glTF"
CHUNK_JSON = 0x4E4F534A
CHUNK_BIN = 0x004E4942


@dataclass(frozen=True, slots=True)
class Container:
    """What the container holds: the raw JSON ``document``, the GLB ``binary`` chunk (or
    None), and ``failure``: pygltflib's complaint about the document (None when it read it),
    raised by the reader only if armatura's own checks, which name a pointer, find nothing."""

    document: Any
    binary: bytes | None
    is_glb: bool
    failure: str | None = None


def _glb_chunks(data: bytes, path: str) -> tuple[bytes, bytes | None, int]:
    """Check the GLB header and chunk table: ``(JSON chunk, BIN chunk, declared length)``."""
    if len(data) < 12:
        raise ParseError(path, f"truncated GLB: {len(data)} bytes, the GLB header needs 12")
    magic, version, length = struct.unpack_from("<4sII", data, 0)
    if magic != GLB_MAGIC:
        raise ParseError(path, f"not a GLB file: starts with {magic!r}, expected b'glTF'")
    if version != 2:
        raise ParseError(path, f"GLB container version {version}, expected 2 (glTF 2.0)")
    if length > len(data):
        raise ParseError(
            path, f"truncated GLB: the header declares {length} bytes, the file has {len(data)}"
        )
    if length < len(data):
        warnings.warn(
            f"{path}: {len(data) - length} bytes after the GLB's declared length are ignored",
            ArmaturaWarning,
            stacklevel=4,
        )
    offset, k = 12, 0
    json_chunk: bytes | None = None
    bin_chunk: bytes | None = None
    while offset < length:  # every pass advances offset by at least 8: no hang
        if offset + 8 > length:
            raise ParseError(
                path,
                f"truncated GLB: chunk {k} header at byte {offset} needs 8 bytes, "
                f"{length - offset} remain",
            )
        size, kind = struct.unpack_from("<II", data, offset)
        name = {CHUNK_JSON: "JSON", CHUNK_BIN: "BIN"}.get(kind, f"type 0x{kind:08x}")
        if offset + 8 + size > length:
            raise ParseError(
                path,
                f"truncated GLB: chunk {k} ({name}) at byte {offset} declares {size} bytes, "
                f"{length - offset - 8} remain",
            )
        if k == 0:
            if kind != CHUNK_JSON:
                raise ParseError(path, f"GLB chunk 0 is {name}, expected the JSON chunk")
            json_chunk = data[offset + 8 : offset + 8 + size]
        elif kind == CHUNK_JSON:
            raise ParseError(path, f"GLB chunk {k} is a second JSON chunk")
        elif kind == CHUNK_BIN:
            if k != 1:
                raise ParseError(path, f"GLB chunk {k} is BIN; the BIN chunk must be chunk 1")
            bin_chunk = data[offset + 8 : offset + 8 + size]
        offset += 8 + size
        k += 1
    if json_chunk is None:
        raise ParseError(path, "GLB file has no chunks, expected a JSON chunk")
    return json_chunk, bin_chunk, length


def _text(raw: bytes, path: str, where: str) -> str:
    if raw.startswith(b"\xef\xbb\xbf"):
        warnings.warn(f"{path}: ignoring a UTF-8 byte order mark", ArmaturaWarning, stacklevel=4)
        raw = raw[3:]
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ParseError(path, f"{where} is not UTF-8 text (byte {exc.start})") from None


def _json_error(exc: json.JSONDecodeError, path: str, where: str) -> ParseError:
    return ParseError(path, f"invalid JSON{where}: {exc.msg}", line=exc.lineno, col=exc.colno)


#: the top-level parts armatura reads and validates itself, pointer by pointer
#: (:mod:`armatura.io.gltf.document`); pygltflib builds the rest (materials, textures, images,
#: samplers, cameras, extensions), which armatura does not read. Building those alone keeps a
#: large node tree linear: pygltflib takes 0.6 ms a node (12 s for 20,000).
OWN_PARTS = frozenset(
    {"accessors", "animations", "buffers", "bufferViews", "meshes", "nodes", "scene", "scenes"}
    | {"skins"}
)


def _failure(document: Any, where: str, path: str) -> str | None:
    """pygltflib's complaint about the parts armatura does not read, or None."""
    if not isinstance(document, dict):
        return None  # armatura's own check names the problem
    rest = {k: v for k, v in document.items() if k not in OWN_PARTS}
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            pygltflib.GLTF2.from_dict(rest, infer_missing=True)
    except RecursionError:
        raise ParseError(path, f"JSON{where} is nested too deeply") from None
    except Exception as exc:  # the adapter boundary: pygltflib's own failures become data
        return f"{type(exc).__name__}: {exc}"
    return None


def read_container(data: bytes, path: str, *, expect_glb: bool = False) -> Container:
    """Split and parse a .gltf or .glb file's bytes (GLB is recognized by its magic).

    ``expect_glb`` (a ``.glb`` name) makes a file without the GLB magic an error.
    """
    is_glb = data[:4] == GLB_MAGIC
    if expect_glb and not is_glb:
        _glb_chunks(data, path)  # raises with the reason
    where = ""
    if is_glb:
        json_chunk, binary, _ = _glb_chunks(data, path)
        text = _text(json_chunk, path, "the GLB JSON chunk")
        where = " in the GLB JSON chunk"
    else:
        text = _text(data, path, "the file")
        binary = None
    try:
        document = json.loads(text)
    except json.JSONDecodeError as exc:
        raise _json_error(exc, path, where) from None
    except RecursionError:
        raise ParseError(path, f"JSON{where} is nested too deeply") from None
    except ValueError as exc:  # an integer over Python's 4,300 digits
        raise parse_failure(exc, text, path) from None
    failure = _failure(document, where, path)
    return Container(document=document, binary=binary, is_glb=is_glb, failure=failure)
