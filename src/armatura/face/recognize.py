"""Phoneme timings from a voice recording, with CMU PocketSphinx (the ``speech`` extra).

:func:`recognize_phonemes` turns mono samples into :class:`~armatura.face.timings.Timings` of
ARPAbet phonemes, ready for lip sync:

- without ``text``, by phone recognition (PocketSphinx's allphone decoder with its US English
  phone trigram model). No transcript is needed, but the phones are a guess: expect the right
  mouth rhythm and broad classes (closures, open vowels, rounding) rather than a transcription;
- with ``text`` (the words spoken), by forced alignment against the CMU pronouncing
  dictionary: the phonemes are the transcript's, only their timing comes from the audio.

The audio is resampled to the model's 16 kHz with ``scipy.signal.resample_poly`` (the rate is
rounded to whole Hz first), scaled to a peak of 0.5 (the decoder normalizes the cepstrum, so
gain does not matter, but 16-bit quantization of a quiet recording would) and converted to
16-bit PCM. Segments come back at PocketSphinx's 100 frames per second, clipped to the
recording; ``SIL`` and filler phones (``+NSN+``, ``+SPN+``...) become ``"sil"``. All-zero
input is one silence interval without decoding (the decoder's cepstral mean normalization
invents phones in digital silence).

Sources: PocketSphinx 5 (cmusphinx.github.io), the CMU pronouncing dictionary.
"""

from __future__ import annotations

import math
import re

import numpy as np
from numpy.typing import ArrayLike
from scipy import signal

from armatura._checks import as_float
from armatura.errors import UnsupportedError, ValidationError
from armatura.face.timings import SILENCE, Timings

__all__ = ["recognize_phonemes"]

_PEAK = 0.5


def _pcm16(x: np.ndarray, rate: int, target: int) -> bytes:
    if rate != target:
        g = math.gcd(rate, target)
        x = signal.resample_poly(x, target // g, rate // g)
    peak = float(np.max(np.abs(x))) if x.size else 0.0
    if peak > 0:
        x = x * (_PEAK / peak)
    return np.round(x * 32767.0).astype("<i2").tobytes()


def recognize_phonemes(samples: ArrayLike, rate: float, *, text: str | None = None) -> Timings:
    """ARPAbet phoneme timings of mono ``samples`` at ``rate`` Hz (see the module docstring).

    ``text``: the words spoken, for forced alignment instead of free phone recognition.
    Raises :class:`~armatura.errors.UnsupportedError` when PocketSphinx is not installed.
    """
    x = as_float(samples, "samples")
    if x.ndim != 1:
        raise ValidationError(f"samples: expected shape (N,) (mono), got {x.shape}")
    if not np.all(np.isfinite(x)):
        raise ValidationError("samples: expected finite numbers, got NaN or inf")
    rate_hz = float(rate)
    if not (math.isfinite(rate_hz) and rate_hz >= 1000.0):
        raise ValidationError(f"rate: expected a sample rate >= 1000 Hz, got {rate!r}")
    words = None
    if text is not None:
        words = re.findall(r"[a-z0-9']+", str(text).lower())
        if not words:
            raise ValidationError(f"text: expected at least one word, got {text!r}")
    try:
        from armatura.face import _sphinx
    except ImportError:
        raise UnsupportedError(
            'phoneme recognition needs PocketSphinx: pip install "armatura[speech]"'
        ) from None
    duration = x.size / rate_hz
    if x.size == 0:
        return Timings((), np.zeros(0), np.zeros(0))
    if words is None and not np.any(x):  # digital silence (see the module docstring)
        return Timings((SILENCE,), np.zeros(1), np.array([duration]))
    pcm = _pcm16(x, round(rate_hz), _sphinx.RATE)
    if words is None:
        segments = _sphinx.decode_phones(pcm)
    else:
        segments = _sphinx.align_phones(pcm, words)
    fps = float(_sphinx.FRAMES_PER_SECOND)
    labels: list[str] = []
    starts: list[float] = []
    ends: list[float] = []
    for label, first, count in segments:
        start = min(first / fps, duration)
        end = min((first + count) / fps, duration)
        if end <= start or (starts and start < ends[-1]):
            continue  # empty after clipping, or a zero-length overlap from the decoder
        name = SILENCE if label.upper() == "SIL" or label.startswith("+") else label
        labels.append(name)
        starts.append(start)
        ends.append(end)
    return Timings(tuple(labels), np.array(starts), np.array(ends))
