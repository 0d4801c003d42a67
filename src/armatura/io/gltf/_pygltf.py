"""The glTF container, and the one module that imports pygltflib.

pygltflib reads the container: the GLB chunks and the JSON document. armatura checks the GLB
header and chunk lengths itself first (a truncated chunk is a :class:`ParseError`, not a short
read), and keeps the raw JSON beside pygltflib's document: pygltflib's dataclasses coerce wrong
types silently (``"translation": "123"`` becomes ``[1.0, 2.0, 3.0]``), so every value armatura
uses is validated from the raw JSON by :mod:`armatura.io.gltf.document`, with its JSON pointer.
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


def read_container(data: bytes, path: str, *, expect_glb: bool = False) -> Container:
    """Split and parse a .gltf or .glb file's bytes (GLB is recognized by its magic).

    ``expect_glb`` (a ``.glb`` name) makes a file without the GLB magic an error.
    """
    is_glb = data[:4] == GLB_MAGIC
    if expect_glb and not is_glb:
        _glb_chunks(data, path)  # raises with the reason
    where = ""
    if is_glb:
        json_chunk, binary, length = _glb_chunks(data, path)
        text = _text(json_chunk, path, "the GLB JSON chunk")
        where = " in the GLB JSON chunk"
    else:
        text = _text(data, path, "the file")
        binary, length = None, len(data)
    failure: str | None = None
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # pygltflib warns about chunks armatura checked
            if is_glb:
                gltf = pygltflib.GLTF2.load_from_bytes(data[:length])
                blob = gltf.binary_blob() if gltf is not None else None
                binary = bytes(blob) if blob is not None else binary
            else:
                pygltflib.GLTF2.from_json(text, infer_missing=True)
    except json.JSONDecodeError as exc:
        raise _json_error(exc, path, where) from None
    except RecursionError:
        raise ParseError(path, f"JSON{where} is nested too deeply") from None
    except Exception as exc:  # the adapter boundary: pygltflib's own failures become data
        failure = f"{type(exc).__name__}: {exc}"
    try:
        document = json.loads(text)
    except json.JSONDecodeError as exc:
        raise _json_error(exc, path, where) from None
    except RecursionError:
        raise ParseError(path, f"JSON{where} is nested too deeply") from None
    except ValueError as exc:  # an integer over Python's 4,300 digits
        raise parse_failure(exc, text, path) from None
    return Container(document=document, binary=binary, is_glb=is_glb, failure=failure)
