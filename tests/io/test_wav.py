"""WAV reading, against numpy-generated signals and scipy.io.wavfile as the independent reader.

Integer files are written with the stdlib ``wave`` module, float and EXTENSIBLE files by hand
from the RIFF layout (Microsoft's WAVE specification), so no writer of ours is involved.
"""

from __future__ import annotations

import struct
import wave
from pathlib import Path

import numpy as np
import pytest
from scipy.io import wavfile

from armatura.errors import ArmaturaWarning, ParseError, UnsupportedError
from armatura.io.wav import read_wav

RATE = 8000
GUID_TAIL = b"\x00\x00\x00\x00\x10\x00\x80\x00\x00\xaa\x00\x38\x9b\x71"


def signal(channels: int = 1, n: int = 400) -> np.ndarray:
    """A two-tone test signal in [-0.9, 0.9], (n, channels)."""
    t = np.arange(n) / RATE
    cols = [0.6 * np.sin(2 * np.pi * 440 * (c + 1) * t) + 0.3 * np.cos(2 * np.pi * 97 * t)
            for c in range(channels)]  # fmt: skip
    return np.stack(cols, axis=1)


def integers(x: np.ndarray, width: int) -> np.ndarray:
    scale = 2.0 ** (8 * width - 1)
    q = np.clip(np.round(x * scale), -scale, scale - 1).astype(np.int64)
    return q + 128 if width == 1 else q


def write_wave(path: Path, x: np.ndarray, width: int) -> Path:
    q = integers(x, width)
    if width == 1:
        raw = q.astype(np.uint8).tobytes()
    elif width == 3:
        b = (q & 0xFFFFFF).astype("<u4").view(np.uint8).reshape(-1, 4)[:, :3]
        raw = b.tobytes()
    else:
        raw = q.astype(f"<i{width}").tobytes()
    with wave.open(str(path), "wb") as w:
        w.setnchannels(x.shape[1])
        w.setsampwidth(width)
        w.setframerate(RATE)
        w.writeframes(raw)
    return path


def riff(fmt: bytes, data: bytes, extra: bytes = b"") -> bytes:
    body = b"WAVE" + b"fmt " + struct.pack("<I", len(fmt)) + fmt + extra
    body += b"data" + struct.pack("<I", len(data)) + data + b"\x00" * (len(data) & 1)
    return b"RIFF" + struct.pack("<I", len(body)) + body


def fmt_chunk(tag: int, channels: int, bits: int, rate: int = RATE) -> bytes:
    align = channels * bits // 8
    return struct.pack("<HHIIHH", tag, channels, rate, rate * align, align, bits)


def extensible(sub: int, channels: int, bits: int, tail: bytes = GUID_TAIL) -> bytes:
    base = fmt_chunk(0xFFFE, channels, bits)
    return base + struct.pack("<HHI", 22, bits, 0x3) + struct.pack("<H", sub) + tail


@pytest.mark.parametrize("width", [1, 2, 3, 4])
@pytest.mark.parametrize("channels", [1, 2])
def test_pcm_against_reference_and_scipy(tmp_path: Path, width: int, channels: int) -> None:
    x = signal(channels)
    path = write_wave(tmp_path / "a.wav", x, width)
    samples, rate = read_wav(path)
    assert rate == RATE and samples.shape == (x.shape[0],)
    # the reference: the stored integers, scaled by hand, averaged over channels
    q = integers(x, width) - (128 if width == 1 else 0)
    np.testing.assert_allclose(samples, (q / 2.0 ** (8 * width - 1)).mean(axis=1), atol=1e-15)
    np.testing.assert_allclose(samples, x.mean(axis=1), atol=2.0 ** (1 - 8 * width))
    scipy_rate, ref = wavfile.read(path)
    ref = np.asarray(ref, dtype=np.float64).reshape(len(ref), -1)
    if width == 1:
        ref = (ref - 128) / 128
    elif width == 3:  # scipy returns 24-bit samples left-justified in int32
        ref = ref / 2.0**31
    else:
        ref = ref / 2.0 ** (8 * width - 1)
    assert scipy_rate == rate
    np.testing.assert_allclose(samples, ref.mean(axis=1), atol=1e-15)


@pytest.mark.parametrize("bits", [32, 64])
def test_float_against_scipy(tmp_path: Path, bits: int) -> None:
    x = signal(2).astype(f"<f{bits // 8}")
    path = tmp_path / "f.wav"
    path.write_bytes(riff(fmt_chunk(3, 2, bits), x.tobytes()))
    samples, _rate = read_wav(path)
    np.testing.assert_array_equal(samples, x.astype(np.float64).mean(axis=1))
    _r, ref = wavfile.read(path)
    np.testing.assert_array_equal(samples, ref.astype(np.float64).mean(axis=1))


@pytest.mark.parametrize(("sub", "bits"), [(1, 16), (1, 24), (3, 32)])
def test_extensible(tmp_path: Path, sub: int, bits: int) -> None:
    x = signal(2)
    if sub == 3:
        raw, expect = x.astype("<f4").tobytes(), x.astype("<f4").astype(np.float64)
    else:
        plain = write_wave(tmp_path / "p.wav", x, bits // 8)
        with wave.open(str(plain), "rb") as w:
            raw = w.readframes(w.getnframes())
        expect = read_wav(plain)[0][:, None]
    path = tmp_path / "x.wav"
    path.write_bytes(
        riff(extensible(sub, 2, bits), raw, extra=b"LIST" + struct.pack("<I", 3) + b"abc\x00")
    )
    samples, rate = read_wav(path)
    np.testing.assert_allclose(samples, expect.mean(axis=1), atol=1e-15)
    scipy_rate, ref = wavfile.read(path)
    assert scipy_rate == rate and ref.shape[0] == samples.size


def test_empty_data_chunk(tmp_path: Path) -> None:
    path = tmp_path / "e.wav"
    path.write_bytes(riff(fmt_chunk(1, 1, 16), b""))
    samples, rate = read_wav(path)
    assert samples.shape == (0,) and rate == RATE


def test_streaming_data_size(tmp_path: Path) -> None:
    data = np.array([0, 16384, -16384], dtype="<i2").tobytes()
    blob = bytearray(riff(fmt_chunk(1, 1, 16), data))
    blob[40:44] = struct.pack("<I", 0xFFFFFFFF)
    path = tmp_path / "s.wav"
    path.write_bytes(bytes(blob))
    np.testing.assert_array_equal(read_wav(path)[0], [0, 0.5, -0.5])


def test_partial_frame_warns(tmp_path: Path) -> None:
    path = tmp_path / "p.wav"
    path.write_bytes(riff(fmt_chunk(1, 2, 16), b"\x00\x40\x00\x40\x00"))
    with pytest.warns(ArmaturaWarning, match="partial frame"):
        samples, _rate = read_wav(path)
    np.testing.assert_array_equal(samples, [0.5])


def test_float_beyond_one_clipped(tmp_path: Path) -> None:
    path = tmp_path / "c.wav"
    path.write_bytes(riff(fmt_chunk(3, 1, 32), np.array([0.5, 2.0, -3.0], "<f4").tobytes()))
    with pytest.warns(ArmaturaWarning, match="clipped"):
        samples, _rate = read_wav(path)
    np.testing.assert_array_equal(samples, [0.5, 1.0, -1.0])


def test_float_nan(tmp_path: Path) -> None:
    path = tmp_path / "n.wav"
    path.write_bytes(riff(fmt_chunk(3, 1, 32), np.array([0.5, np.nan], "<f4").tobytes()))
    with pytest.raises(ParseError, match="non-finite"):
        read_wav(path)


def test_not_riff(tmp_path: Path) -> None:
    path = tmp_path / "a.wav"
    path.write_bytes(b"ID3\x03" + b"\x00" * 60)
    with pytest.raises(ParseError, match=r"a\.wav: not a WAV file"):
        read_wav(path)


def test_too_short(tmp_path: Path) -> None:
    path = tmp_path / "a.wav"
    path.write_bytes(b"RIFF")
    with pytest.raises(ParseError, match="shorter than a RIFF header"):
        read_wav(path)


def test_truncated(tmp_path: Path) -> None:
    path = tmp_path / "t.wav"
    path.write_bytes(riff(fmt_chunk(1, 1, 16), b"\x00\x01" * 100)[:-50])
    with pytest.raises(ParseError, match=r"t\.wav: truncated: chunk b'data'.*200 bytes, 150"):
        read_wav(path)


def test_compressed(tmp_path: Path) -> None:
    path = tmp_path / "adpcm.wav"
    path.write_bytes(riff(fmt_chunk(2, 1, 4), b"\x00" * 32))
    with pytest.raises(UnsupportedError, match=r"adpcm\.wav: WAVE format 0x0002 \(Microsoft ADPCM"):
        read_wav(path)


def test_extensible_unknown_subformat(tmp_path: Path) -> None:
    path = tmp_path / "x.wav"
    path.write_bytes(riff(extensible(1, 1, 16, tail=b"\x01" * 14), b"\x00\x00"))
    with pytest.raises(UnsupportedError, match="unknown sub-format"):
        read_wav(path)


def test_rifx(tmp_path: Path) -> None:
    path = tmp_path / "b.wav"
    path.write_bytes(b"RIFX" + riff(fmt_chunk(1, 1, 16), b"")[4:])
    with pytest.raises(UnsupportedError, match="RIFX"):
        read_wav(path)


def test_zero_channels(tmp_path: Path) -> None:
    path = tmp_path / "z.wav"
    path.write_bytes(riff(struct.pack("<HHIIHH", 1, 0, RATE, 0, 0, 16), b""))
    with pytest.raises(ParseError, match=r"z\.wav: zero channels"):
        read_wav(path)


def test_zero_rate(tmp_path: Path) -> None:
    path = tmp_path / "z.wav"
    path.write_bytes(riff(fmt_chunk(1, 1, 16, rate=0), b""))
    with pytest.raises(ParseError, match="sample rate 0"):
        read_wav(path)


def test_unsupported_bits(tmp_path: Path) -> None:
    path = tmp_path / "b.wav"
    path.write_bytes(riff(fmt_chunk(1, 1, 12), b"\x00\x00"))
    with pytest.raises(UnsupportedError, match="12-bit PCM"):
        read_wav(path)


def test_no_data_chunk(tmp_path: Path) -> None:
    path = tmp_path / "n.wav"
    fmt = fmt_chunk(1, 1, 16)
    body = b"WAVE" + b"fmt " + struct.pack("<I", len(fmt)) + fmt
    path.write_bytes(b"RIFF" + struct.pack("<I", len(body)) + body)
    with pytest.raises(ParseError, match="no 'data' chunk"):
        read_wav(path)


def test_no_fmt_chunk(tmp_path: Path) -> None:
    path = tmp_path / "n.wav"
    body = b"WAVE" + b"data" + struct.pack("<I", 2) + b"\x00\x00"
    path.write_bytes(b"RIFF" + struct.pack("<I", len(body)) + body)
    with pytest.raises(ParseError, match="no 'fmt ' chunk"):
        read_wav(path)


def test_short_fmt_chunk(tmp_path: Path) -> None:
    path = tmp_path / "n.wav"
    path.write_bytes(riff(b"\x01\x00\x01\x00", b""))
    with pytest.raises(ParseError, match="'fmt ' chunk of 4 bytes"):
        read_wav(path)


def test_missing_file(tmp_path: Path) -> None:
    with pytest.raises(ParseError, match="no such file"):
        read_wav(tmp_path / "none.wav")
