"""WAV audio for lip sync: mono float64 samples in [-1, 1] and the sample rate.

A WAV file is a RIFF container: ``"RIFF" size "WAVE"`` then chunks ``id (4 bytes) size (u32
little-endian) payload`` padded to an even length. :func:`read_wav` walks the chunks itself (the
stdlib ``wave`` module of Python 3.11 reads only integer PCM) and decodes

- ``WAVE_FORMAT_PCM`` (1): 8-bit unsigned (offset 128), 16-, 24- and 32-bit signed
  little-endian integers, scaled by ``2**(bits - 1)``;
- ``WAVE_FORMAT_IEEE_FLOAT`` (3): 32- and 64-bit floats, as stored;
- ``WAVE_FORMAT_EXTENSIBLE`` (0xFFFE) whose sub-format GUID is PCM or IEEE float (samples are
  left-justified in their container, so the container width sets the scale).

Channels are averaged to mono. Float samples beyond [-1, 1] are clipped with an
:class:`~armatura.errors.ArmaturaWarning`; a data chunk that does not end on a whole frame
loses its partial frame with a warning. A data size of ``0xFFFFFFFF`` (written by streaming
encoders that cannot seek back) means "to the end of the file". Broken files (not RIFF/WAVE,
truncated chunks, no ``fmt`` or ``data`` chunk, zero channels or rate, non-finite floats) raise
:class:`~armatura.errors.ParseError` naming the file; well-formed files in a format this reader
does not decode (ADPCM, mu-law, big-endian RIFX, RF64) raise
:class:`~armatura.errors.UnsupportedError`.

Sources: Microsoft's "Multimedia Programming Interface and Data Specifications 1.0" (RIFF,
WAVE fmt chunk) and the WAVEFORMATEXTENSIBLE documentation (KSDATAFORMAT_SUBTYPE GUIDs).
"""

from __future__ import annotations

import os
import struct
import warnings

import numpy as np

from armatura._checks import Float
from armatura.errors import ArmaturaWarning, ParseError, UnsupportedError
from armatura.io.files import read_bytes

__all__ = ["read_wav"]

PCM, IEEE_FLOAT, EXTENSIBLE = 0x0001, 0x0003, 0xFFFE
_GUID_TAIL = b"\x00\x00\x00\x00\x10\x00\x80\x00\x00\xaa\x00\x38\x9b\x71"
_NAMES = {0x0002: "Microsoft ADPCM", 0x0006: "A-law", 0x0007: "mu-law", 0x0011: "IMA ADPCM",
          0x0055: "MPEG layer 3", 0x0050: "MPEG"}  # fmt: skip
_STREAMING = 0xFFFFFFFF


def _chunks(data: bytes, path: str) -> dict[bytes, bytes]:
    """The first chunk of each id after the RIFF/WAVE header."""
    if len(data) < 12:
        raise ParseError(path, f"not a WAV file: {len(data)} bytes, shorter than a RIFF header")
    magic, _size, form = struct.unpack("<4sI4s", data[:12])
    if magic in (b"RIFX", b"RF64") and form == b"WAVE":
        raise UnsupportedError(f"{path}: {magic.decode()} WAV files are not supported")
    if magic != b"RIFF" or form != b"WAVE":
        raise ParseError(path, f"not a WAV file: starts with {data[:4]!r}, {data[8:12]!r}")
    found: dict[bytes, bytes] = {}
    pos = 12
    while pos + 8 <= len(data):
        ident, size = struct.unpack("<4sI", data[pos : pos + 8])
        start = pos + 8
        if ident == b"data" and size == _STREAMING:
            size = len(data) - start
        if start + size > len(data):
            raise ParseError(
                path,
                f"truncated: chunk {ident!r} at byte {pos} declares {size} bytes, "
                f"{len(data) - start} present",
            )
        found.setdefault(ident, data[start : start + size])
        pos = start + size + (size & 1)
    return found


def read_wav(path: str | os.PathLike[str]) -> tuple[Float, float]:
    """``(samples (N,), rate)``: the file's audio mixed to mono, float64 in [-1, 1], and its
    sample rate in Hz."""
    name = os.fspath(path)
    found = _chunks(read_bytes(path, "a WAV file"), name)
    if b"fmt " not in found:
        raise ParseError(name, "no 'fmt ' chunk")
    if b"data" not in found:
        raise ParseError(name, "no 'data' chunk")
    fmt, payload = found[b"fmt "], found[b"data"]
    if len(fmt) < 16:
        raise ParseError(name, f"'fmt ' chunk of {len(fmt)} bytes, expected at least 16")
    tag, channels, rate, _byte_rate, _align, bits = struct.unpack("<HHIIHH", fmt[:16])
    if tag == EXTENSIBLE:
        if len(fmt) < 40:
            raise ParseError(name, f"WAVE_FORMAT_EXTENSIBLE 'fmt ' chunk of {len(fmt)} bytes, "
                             "expected 40")  # fmt: skip
        sub, tail = struct.unpack("<H14s", fmt[24:40])
        if tail != _GUID_TAIL:
            raise UnsupportedError(f"{name}: WAVE_FORMAT_EXTENSIBLE with an unknown sub-format")
        tag = sub
    if tag not in (PCM, IEEE_FLOAT):
        kind = _NAMES.get(tag, "an unknown encoding")
        raise UnsupportedError(
            f"{name}: WAVE format 0x{tag:04x} ({kind}) is not supported; convert to PCM first"
        )
    if channels == 0:
        raise ParseError(name, "zero channels")
    if rate == 0:
        raise ParseError(name, "sample rate 0 Hz")
    widths = {PCM: (8, 16, 24, 32), IEEE_FLOAT: (32, 64)}[tag]
    if bits not in widths:
        kind = "PCM" if tag == PCM else "float"
        raise UnsupportedError(f"{name}: {bits}-bit {kind} samples are not supported")
    width = bits // 8
    frame = width * channels
    whole = len(payload) - len(payload) % frame
    if whole != len(payload):
        warnings.warn(
            f"{name}: data chunk of {len(payload)} bytes ends inside a frame of {frame} bytes; "
            "the partial frame is dropped",
            ArmaturaWarning,
            stacklevel=2,
        )
    raw = np.frombuffer(payload, dtype=np.uint8, count=whole)
    samples = _decode(raw, tag, width).reshape(-1, channels)
    if tag == IEEE_FLOAT:
        if not np.all(np.isfinite(samples)):
            raise ParseError(name, "non-finite (NaN or infinite) float samples")
        if np.any(np.abs(samples) > 1.0):
            warnings.warn(
                f"{name}: float samples beyond [-1, 1] (peak {np.abs(samples).max():g}); clipped",
                ArmaturaWarning,
                stacklevel=2,
            )
            samples = np.clip(samples, -1.0, 1.0)
    return samples.mean(axis=1), float(rate)


def _decode(raw: np.ndarray, tag: int, width: int) -> Float:
    """Little-endian samples of ``width`` bytes as float64 (integers scaled to [-1, 1))."""
    if tag == IEEE_FLOAT:
        return raw.view("<f4" if width == 4 else "<f8").astype(np.float64)
    if width == 1:
        return (raw.astype(np.float64) - 128.0) / 128.0
    if width == 3:
        b = raw.reshape(-1, 3).astype(np.int32)
        value = b[:, 0] | (b[:, 1] << 8) | (b[:, 2] << 16)
        return ((value ^ 0x800000) - 0x800000) / float(1 << 23)
    dtype = "<i2" if width == 2 else "<i4"
    return raw.view(dtype).astype(np.float64) / float(1 << (8 * width - 1))
