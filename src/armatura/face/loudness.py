"""Jaw opening from the loudness of a voice recording: lip sync without a transcript.

The cheapest lip sync that reads as speech opens the jaw with the voice's loudness (the
"amplitude lip sync" of game engines and VTuber tools). :func:`jaw_from_loudness` computes it
in five vectorized steps:

1. **Speech band**: a 4th-order Butterworth band-pass (default 300-3000 Hz, the telephone band
   that carries most of the speech energy; zero-phase with ``scipy.signal.sosfiltfilt``, so no
   delay) removes rumble, breath pops and hiss. ``band=None`` skips it.
2. **Envelope**: the mean square over a ``window`` centred on each frame time, in dB (0 dB: a
   square wave of amplitude 1; a full-scale sine is -3 dB), from per-window sums
   (``np.add.reduceat``), with no loop over samples or frames.
3. **Noise gate and normalization**: frames quieter than ``gate_db`` (absolute, dB of the mean
   square) are silence; the reference level is the ``percentile`` of the frames above the
   gate, so the result does not depend on the recording's gain; a level ``range_db`` below the
   reference maps to a closed jaw, the reference and above to ``1``, linearly in dB between.
4. **Attack and release**: the jaw starts opening ``attack`` seconds (to open fully) ahead of a
   rise, because the articulators move before the sound starts, and closes at most at
   ``release`` seconds per full closing after it falls. This is a grey-scale dilation by an
   asymmetric cone, done exactly with two running maxima (``np.maximum.accumulate``): the
   result never goes below the gated level and never moves faster than those rates.
5. The result is one ARKit channel, ``"jawOpen"``, on :func:`~armatura.face.tracks.frame_times`
   of the recording at ``fps``. No viseme channel is written: loudness does not tell an ``aa``
   from an ``oh``; combine it with a phoneme-driven track for mouth shapes.

Samples are any finite floats (a WAV's [-1, 1] or not); only ratios matter above the gate.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike
from scipy import signal

from armatura._checks import Float, as_float, positive
from armatura.errors import ValidationError
from armatura.face.tracks import FaceTracks, frame_times
from armatura.limits import MAX_FRAMES, check_max_frames

__all__ = ["SPEECH_BAND", "jaw_from_loudness"]

#: The default band-pass of :func:`jaw_from_loudness`, Hz (the telephone band).
SPEECH_BAND = (300.0, 3000.0)


def _band_pass(x: Float, rate: float, band: tuple[float, float]) -> Float:
    low, high = (float(b) for b in band)
    if not (np.isfinite(low) and np.isfinite(high) and 0 < low < high):
        raise ValidationError(f"band: expected (low, high) Hz with 0 < low < high, got {band!r}")
    high = min(high, 0.45 * rate)  # keep the upper edge below Nyquist for low sample rates
    if low >= high:
        raise ValidationError(
            f"band: the low edge {low:g} Hz is not below 0.45 x the sample rate ({rate:g} Hz)"
        )
    sos = signal.butter(4, [low, high], btype="bandpass", fs=rate, output="sos")
    if x.size < 2:
        return np.zeros_like(x)
    padlen = min(3 * (2 * len(sos) + 1), x.size - 1)
    return np.asarray(signal.sosfiltfilt(sos, x, padlen=padlen), dtype=np.float64)


def _level_db(x: Float, rate: float, times: Float, window: float) -> Float:
    """dB of the mean square over ``[t - window/2, t + window/2)`` at each time (-inf if none)."""
    half = 0.5 * window * rate
    starts = np.clip(np.round(times * rate - half), 0, x.size).astype(np.int64)
    ends = np.clip(np.round(times * rate + half), 0, x.size).astype(np.int64)
    ends = np.maximum(ends, np.minimum(starts + 1, x.size))  # at least one sample if any
    squares = np.append(x * x, 0.0)  # reduceat needs indices < len
    bounds = np.stack([starts, ends], axis=1).reshape(-1)
    sums = np.add.reduceat(squares, bounds)[::2]
    count = ends - starts
    mean = np.where(count > 0, sums / np.maximum(count, 1), 0.0)
    with np.errstate(divide="ignore"):
        return 10.0 * np.log10(mean)


def _dilate(y: Float, up: float, down: float) -> Float:
    """max over j of ``y[j] - slope * |k - j|``: ``up`` per frame before a rise (looking ahead),
    ``down`` per frame after a fall (an exact one-sided cone each way)."""
    k = np.arange(y.size, dtype=np.float64)
    out = y.copy()
    if np.isfinite(down):
        out = np.maximum(out, np.maximum.accumulate(y + down * k) - down * k)
    if np.isfinite(up):
        ahead = np.maximum.accumulate((y - up * k)[::-1])[::-1] + up * k
        out = np.maximum(out, ahead)
    return out


def jaw_from_loudness(
    samples: ArrayLike,
    rate: float,
    *,
    fps: float = 30.0,
    window: float = 0.04,
    band: tuple[float, float] | None = SPEECH_BAND,
    gate_db: float = -60.0,
    range_db: float = 30.0,
    percentile: float = 95.0,
    attack: float = 0.05,
    release: float = 0.1,
    max_frames: int = MAX_FRAMES,
) -> FaceTracks:
    """``"jawOpen"`` in [0, 1] at ``fps`` from the loudness of mono ``samples`` at ``rate`` Hz.

    ``window``: seconds of audio per frame's RMS. ``band``: band-pass edges in Hz, or None.
    ``gate_db``: absolute level (dB of the mean square) below which a frame is silent.
    ``range_db``: dB below the reference level (the ``percentile`` of the non-silent frames)
    at which the jaw is closed. ``attack`` / ``release``: seconds for a full opening ahead of a
    rise / a full closing after a fall (0: follow the level exactly). ValidationError for more
    than ``max_frames`` frames (:mod:`armatura.limits`). See the module docstring.
    """
    max_frames = check_max_frames(max_frames)
    x = as_float(samples, "samples")
    if x.ndim != 1:
        raise ValidationError(f"samples: expected shape (N,) (mono), got {x.shape}")
    if not np.all(np.isfinite(x)):
        raise ValidationError("samples: expected finite numbers, got NaN or inf")
    rate = positive(rate, "rate")
    fps = positive(fps, "fps")
    window = positive(window, "window")
    range_db = positive(range_db, "range_db")
    attack = positive(attack, "attack", zero=True)
    release = positive(release, "release", zero=True)
    if not np.isfinite(float(gate_db)):
        raise ValidationError(f"gate_db: expected a finite number, got {gate_db!r}")
    if not 0.0 < float(percentile) <= 100.0:
        raise ValidationError(f"percentile: expected a number in (0, 100], got {percentile!r}")
    times = frame_times(x.size / rate, fps, max_frames=max_frames)
    if band is not None:
        x = _band_pass(x, rate, band)
    level = _level_db(x, rate, times, window)
    voiced = level > float(gate_db)
    open_ = np.zeros(times.size)
    if voiced.any():
        reference = float(np.percentile(level[voiced], float(percentile)))
        open_ = np.where(voiced, np.clip(1.0 + (level - reference) / range_db, 0.0, 1.0), 0.0)
        up = 1.0 / (attack * fps) if attack > 0 else np.inf
        down = 1.0 / (release * fps) if release > 0 else np.inf
        open_ = np.clip(_dilate(open_, up, down), 0.0, 1.0)
    return FaceTracks(times, ("jawOpen",), open_[:, None])
