"""glTF buffers and buffer views: bytes from data: URIs, external files or the GLB BIN chunk.

Every length is checked against the bytes actually present before anything is sliced: a
buffer shorter than its ``byteLength``, a view past the end of its buffer or a missing
``.bin`` is a :class:`~armatura.errors.ParseError` naming the pointer. An external buffer is a
regular file inside the asset's own folder (after percent-decoding, ``..`` and symbolic links
are resolved), read no further than its ``byteLength``; anything else is refused unopened.
"""

from __future__ import annotations

import base64
import binascii
import re
from dataclasses import dataclass
from pathlib import Path
from urllib.parse import unquote

from armatura.errors import ParseError
from armatura.io.files import read_bytes, resolve_inside
from armatura.io.gltf.document import Ref

__all__ = ["BufferView", "load_buffers", "load_views"]

_DATA_URI = re.compile(r"data:([^,;]*)((?:;[^,;]*)*),", re.DOTALL)
_SCHEME = re.compile(r"[A-Za-z][A-Za-z0-9+.-]*:")


@dataclass(frozen=True, slots=True)
class BufferView:
    """A checked slice of a buffer: ``data`` (a zero-copy view) and the optional stride."""

    data: memoryview
    stride: int | None


def _data_uri(ref: Ref, uri: str) -> bytes:
    match = _DATA_URI.match(uri)
    if match is None:
        raise ref.error("malformed data: URI (expected data:<type>;base64,<data>)", "uri")
    if not match.group(2).endswith(";base64"):
        raise ref.error("data: URI is not base64 encoded (expected ';base64,')", "uri")
    payload = uri[match.end() :]
    try:
        return base64.b64decode(payload, validate=True)
    except (binascii.Error, ValueError) as exc:
        raise ref.error(f"data: URI holds invalid base64 ({exc})", "uri") from None


def _external(ref: Ref, uri: str, base: Path, length: int) -> bytes:
    """The first ``length`` bytes of the regular file ``uri`` names inside ``base``: a stranger's
    asset can name only files in its own folder (no absolute path, no ``..`` or symbolic link
    out of it, no other scheme, no device or FIFO)."""
    if _SCHEME.match(uri):
        raise ref.error(f"unsupported URI {uri[:60]!r}: expected a relative file path", "uri")
    name = unquote(uri)
    target = resolve_inside(base, name)
    if target is None:
        raise ref.error(
            f"buffer file {uri[:60]!r} is outside the asset's folder; a glTF file may name "
            "only files beside it",
            "uri",
        )
    try:
        return read_bytes(target, "a glTF buffer file", limit=length)
    except ParseError as exc:
        raise ref.error(f"buffer file {name!r}: {exc.message}", "uri") from None


def load_buffers(doc: Ref, base: Path, binary: bytes | None) -> list[bytes]:
    """The bytes of every buffer, each exactly ``byteLength`` long (longer data is cut)."""
    out: list[bytes] = []
    for i, ref in enumerate(doc.objects("buffers")):
        length = ref.integer("byteLength", required=True, minimum=1)
        assert length is not None
        uri = ref.string("uri")
        if uri is None:
            if binary is None or i != 0:
                raise ref.error(
                    "buffer has no uri, and only buffer 0 of a GLB file may use the BIN chunk"
                )
            data, source = binary, "the GLB BIN chunk"
        elif uri.startswith("data:"):
            data, source = _data_uri(ref, uri), "its data: URI"
        else:
            data, source = _external(ref, uri, base, length), f"{uri!r}"
        if len(data) < length:
            raise ref.error(
                f"byteLength is {length} but {source} holds only {len(data)} bytes (truncated?)"
            )
        out.append(data[:length])
    return out


def load_views(doc: Ref, buffers: list[bytes]) -> list[BufferView]:
    """Every buffer view, checked against its buffer's length."""
    out: list[BufferView] = []
    for ref in doc.objects("bufferViews"):
        b = ref.index("buffer", len(buffers), "buffers", required=True)
        assert b is not None
        offset = ref.integer("byteOffset", default=0)
        length = ref.integer("byteLength", required=True, minimum=1)
        stride = ref.integer("byteStride")
        assert offset is not None and length is not None
        if stride is not None and (stride < 4 or stride > 252 or stride % 4):
            raise ref.error(f"byteStride {stride} must be a multiple of 4 in 4..252", "byteStride")
        size = len(buffers[b])
        if offset + length > size:
            raise ref.error(
                f"bytes {offset}..{offset + length} run past the end of buffer {b} ({size} bytes)"
            )
        out.append(BufferView(memoryview(buffers[b])[offset : offset + length], stride))
    return out
