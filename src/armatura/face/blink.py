"""Spontaneous blinks: stochastic onsets and an asymmetric eyelid curve.

**When.** Spontaneous blinking at rest runs at about 15-20 blinks a minute (Bentivoglio et
al. 1997, *Mov. Disord.* 12:1028: 17/min at rest, 26/min in conversation, 4.5/min reading),
and the intervals between blinks are positively skewed, most of them 2-10 s (Ponder & Kennedy
1927, *Q. J. Exp. Physiol.* 18:89; Doughty 2001, *Optom. Vis. Sci.* 78:712). Here the
inter-blink intervals are a gamma distribution of shape ``shape`` truncated to
``[min_interval, max_interval]``; its scale is solved so that the *truncated* mean equals
``mean_interval``, so the long-run blink rate is ``60 / mean_interval`` per minute whatever
the limits (no mass piles up at the limits, as plain clipping would do). The first onset is a
uniform fraction of a first interval, so a clip does not always start with a blink.

**How.** The eyelid closes fast and opens slowly (Evinger, Manning & Sibony 1991, *Invest.
Ophthalmol. Vis. Sci.* 32:387; VanderWerf et al. 2003, *J. Neurophysiol.* 89:2784: the
down-phase is a brief, ballistic movement; the up-phase lasts two to three times longer).
:func:`blink_curve` is that shape in closed form: a raised-cosine closing ramp of ``closing``
seconds (bell-shaped velocity, zero at both ends), a closed hold of ``hold`` seconds, and a
raised-cosine opening of ``opening`` seconds. A raised cosine spends 59% of its duration
between 10% and 90% of its travel (``(2 acos(0.8)) / pi``), so the defaults (``closing=0.2``,
``opening=0.3``) give a 10%-90% closing time of 118 ms and a 90%-10% opening time of 177 ms.

Both eyes blink together; ``eye_offset`` delays the right eye by a few milliseconds if wanted.
Channels are ARKit's ``eyeBlinkLeft`` and ``eyeBlinkRight``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike
from scipy import optimize, special

from armatura._checks import Float, as_float, positive
from armatura.errors import ValidationError
from armatura.face.tracks import FaceTracks, frame_times
from armatura.limits import MAX_FRAMES, check_max_frames

__all__ = ["BLINK_CHANNELS", "blink_curve", "blink_times", "blinks"]

BLINK_CHANNELS: tuple[str, str] = ("eyeBlinkLeft", "eyeBlinkRight")


def blink_curve(
    t_since_onset: ArrayLike, *, closing: float = 0.2, hold: float = 0.03, opening: float = 0.3
) -> Float:
    """Eyelid closure in ``[0, 1]`` at ``t_since_onset`` seconds after a blink starts.

    0 before the onset, a raised-cosine rise to 1 over ``closing`` s, 1 for ``hold`` s, a
    raised-cosine fall over ``opening`` s, then 0. Any shape of ``t_since_onset``.
    """
    closing = positive(closing, "closing")
    hold = positive(hold, "hold", zero=True)
    opening = positive(opening, "opening")
    t = as_float(t_since_onset, "t_since_onset")
    rise = 0.5 - 0.5 * np.cos(np.pi * np.clip(t / closing, 0.0, 1.0))
    fall = 0.5 + 0.5 * np.cos(np.pi * np.clip((t - closing - hold) / opening, 0.0, 1.0))
    return np.where(t < closing, rise, fall) * (t >= 0.0)


def _truncated_mean(scale: float, shape: float, low: float, high: float) -> float:
    """Mean of a gamma(shape, scale) truncated to [low, high]."""
    a, b = low / scale, high / scale
    if a > shape:  # upper tails are the accurate ones out there
        num = special.gammaincc(shape + 1, a) - special.gammaincc(shape + 1, b)
        den = special.gammaincc(shape, a) - special.gammaincc(shape, b)
    else:
        num = special.gammainc(shape + 1, b) - special.gammainc(shape + 1, a)
        den = special.gammainc(shape, b) - special.gammainc(shape, a)
    return float(shape * scale * num / den)


def _interval_scale(mean: float, shape: float, low: float, high: float) -> float:
    """The gamma scale whose truncation to [low, high] has mean ``mean``."""
    lo, hi = low / 200.0, 1e3 * high
    f_lo = _truncated_mean(lo, shape, low, high) - mean
    f_hi = _truncated_mean(hi, shape, low, high) - mean
    if not (np.isfinite(f_lo) and np.isfinite(f_hi) and f_lo < 0.0 < f_hi):
        top = _truncated_mean(hi, shape, low, high)
        raise ValidationError(
            f"mean_interval: expected a mean reachable by a gamma of shape {shape:g} truncated "
            f"to [{low:g}, {high:g}] s (about {low:g} to {top:.3g} s), got {mean:g}"
        )
    return float(optimize.brentq(lambda s: _truncated_mean(s, shape, low, high) - mean, lo, hi))


def blink_times(
    duration: float,
    *,
    rng: np.random.Generator,
    mean_interval: float = 4.0,
    min_interval: float = 1.0,
    max_interval: float = 12.0,
    shape: float = 3.0,
) -> Float:
    """Blink onsets in ``[0, duration)`` seconds, increasing (see the module docstring).

    Intervals are gamma(``shape``) truncated to ``[min_interval, max_interval]`` with mean
    ``mean_interval``; ``rng`` makes them reproducible.
    """
    if not isinstance(rng, np.random.Generator):
        raise ValidationError(f"rng: expected a numpy.random.Generator, got {type(rng).__name__}")
    duration = positive(duration, "duration", zero=True)
    low = positive(min_interval, "min_interval")
    high = positive(max_interval, "max_interval")
    mean = positive(mean_interval, "mean_interval")
    shape = positive(shape, "shape")
    if not low < high:
        raise ValidationError(
            f"max_interval: expected a number > min_interval ({low:g}), got {high:g}"
        )
    if not low < mean < high:
        raise ValidationError(
            f"mean_interval: expected a number between min_interval ({low:g}) and "
            f"max_interval ({high:g}), got {mean:g}"
        )
    scale = _interval_scale(mean, shape, low, high)
    count = int(np.ceil(duration / low)) + 2
    p_low = special.gammainc(shape, low / scale)
    p_high = special.gammainc(shape, high / scale)
    u = rng.uniform(p_low, p_high, size=count)
    intervals = np.clip(scale * special.gammaincinv(shape, u), low, high)
    first = rng.uniform() * intervals[0]
    onsets = first + np.concatenate([[0.0], np.cumsum(intervals[1:])])
    return onsets[onsets < duration]


def blinks(
    duration: float,
    *,
    fps: float = 30.0,
    rng: np.random.Generator,
    mean_interval: float = 4.0,
    min_interval: float = 1.0,
    max_interval: float = 12.0,
    shape: float = 3.0,
    closing: float = 0.2,
    hold: float = 0.03,
    opening: float = 0.3,
    eye_offset: float = 0.0,
    max_frames: int = MAX_FRAMES,
) -> FaceTracks:
    """``eyeBlinkLeft`` / ``eyeBlinkRight`` sampled at ``fps`` over ``duration`` seconds.

    Onsets come from :func:`blink_times`, the shape from :func:`blink_curve`; the right eye
    lags the left by ``eye_offset`` seconds (0 to 0.05). Overlapping blinks (intervals shorter
    than a blink) take the larger closure. ValidationError for more than ``max_frames`` frames
    (:mod:`armatura.limits`).
    """
    max_frames = check_max_frames(max_frames)
    eye_offset = positive(eye_offset, "eye_offset", zero=True)
    if eye_offset > 0.05:
        raise ValidationError(f"eye_offset: expected a number in [0, 0.05] s, got {eye_offset}")
    times = frame_times(duration, fps, max_frames=max_frames)
    onsets = blink_times(
        duration,
        rng=rng,
        mean_interval=mean_interval,
        min_interval=min_interval,
        max_interval=max_interval,
        shape=shape,
    )
    length = closing + hold + opening
    reach = int(np.ceil(length / min_interval)) + 1  # blinks that can still be under way
    weights = np.zeros((times.size, 2))
    for column, lag in enumerate((0.0, eye_offset)):
        starts = onsets + lag
        latest = np.searchsorted(starts, times, side="right") - 1
        for back in range(reach):  # loop over overlapping blinks, vectorized over frames
            index = latest - back
            valid = index >= 0
            since = times - starts[np.maximum(index, 0)] if starts.size else times * 0.0
            shut = blink_curve(since, closing=closing, hold=hold, opening=opening)
            weights[:, column] = np.maximum(weights[:, column], np.where(valid, shut, 0.0))
    return FaceTracks(times, BLINK_CHANNELS, weights)
