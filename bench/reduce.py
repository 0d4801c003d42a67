"""Key reduction: ``reduce_clip`` on the CMU walk at 1 mm and 1 cm, against uniform subsampling.

No common Python library reduces keys under a world-space tolerance (``scipy.signal.decimate``
filters and resamples; it does not choose keys), so the peer is the simplest thing that gives the
same guarantee: keep every N-th frame (and the last one), fitted the same way (linear, or cubic
Hermite with the same finite-difference tangents), with the largest N whose model-space error,
measured exactly as ``reduce_clip`` measures it (every joint and a point one bone length beyond
it, at every frame), stays within the tolerance. The timed peer is that search; the note gives
both key counts and compression ratios, which is the comparison that matters.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np

from _timing import Case, Config, Row, best_of
from armatura.anim import Channel, Clip, sample
from armatura.anim.reduce import _curve, _measure_points, _points, _subtree_ends, reduce_clip
from armatura.io import bvh
from armatura.skeleton import Skeleton

__all__ = ["cases"]

GROUP = "reduce"
WALK = Path(__file__).resolve().parents[1] / "tests" / "data" / "bvh"
WALK = WALK / "cmu_131_01_start_walk_stop.bvh"
CMU_TO_METERS = 0.056444
TOLERANCES = (1e-3, 1e-2)  # meters


def _uniform(clip: Clip, step: int, cubic: bool) -> Clip:
    """Every ``step``-th key of every track, and the last one."""
    channels = []
    for c in clip.channels:
        count = c.track.key_count
        kept = np.union1d(np.arange(0, count, step), [count - 1])
        track = _curve(c.track, c.path == "rotation", cubic).track(kept)
        channels.append(Channel(c.target, c.path, track))
    return Clip(clip.name, tuple(channels))


def _error(skeleton: Skeleton, reference: np.ndarray, clip: Clip, t: np.ndarray) -> float:
    extra, _ = _measure_points(skeleton, _subtree_ends(skeleton))
    points = _points(skeleton, sample(clip, skeleton, t), extra)
    return float(np.linalg.norm(points - reference, axis=-1).max())


def _every_nth(
    skeleton: Skeleton, clip: Clip, cubic: bool, tolerance: float
) -> tuple[int, int, float]:
    """``(N, keys, error)`` for the largest N whose uniform subsampling meets the tolerance."""
    t = np.unique(np.concatenate([c.track.times for c in clip.channels]))
    extra, _ = _measure_points(skeleton, _subtree_ends(skeleton))
    reference = _points(skeleton, sample(clip, skeleton, t), extra)
    best = (1, sum(c.track.key_count for c in clip.channels), 0.0)
    for step in range(2, t.size):
        candidate = _uniform(clip, step, cubic)
        error = _error(skeleton, reference, candidate, t)
        if error > tolerance:
            break
        best = (step, sum(c.track.key_count for c in candidate.channels), error)
    return best


def _case(interpolation: str, tolerance: float) -> Callable[[Config], list[Row]]:
    def run(config: Config) -> list[Row]:
        name = f"reduce_clip CMU walk {tolerance * 1e3:g} mm {interpolation}"
        if not WALK.exists():
            return [Row(GROUP, name, "uniform every N-th frame", None, None, None, "no data")]
        data = bvh.read(WALK, scale=CMU_TO_METERS)
        skeleton, clip = data.skeleton, data.clip
        ours = best_of(
            lambda: reduce_clip(clip, skeleton, tolerance=tolerance, interpolation=interpolation),
            config,
        )
        cubic = interpolation == "cubicspline"
        peer = best_of(lambda: _every_nth(skeleton, clip, cubic, tolerance), config)
        result = ours.result
        step, keys, error = peer.result
        before = result.keys_before
        # and uniform subsampling at about our compression, for its error
        same = max(1, round(result.ratio))
        t = np.unique(np.concatenate([c.track.times for c in clip.channels]))
        extra, _ = _measure_points(skeleton, _subtree_ends(skeleton))
        reference = _points(skeleton, sample(clip, skeleton, t), extra)
        same_error = _error(skeleton, reference, _uniform(clip, same, cubic), t)
        note = (
            f"keys {before} -> {result.keys_after} ({result.ratio:.2f}x, max err "
            f"{result.max_error * 1e3:.3f} mm) vs every {_ordinal(step)} frame {keys} "
            f"({before / keys:.2f}x, max err {error * 1e3:.3f} mm): "
            f"{keys / result.keys_after:.2f}x fewer keys; every {_ordinal(same)} frame errs "
            f"{same_error * 1e3:.1f} mm"
        )
        return [
            Row(
                GROUP,
                f"{name} ({data.frame_count} fr, {len(clip.channels)} ch)",
                f"uniform every {_ordinal(step)} frame",
                ours.seconds,
                peer.seconds,
                None,
                note,
                (ours.runs, peer.runs),
            )
        ]

    return run


def _ordinal(n: int) -> str:
    suffix = "th" if 10 <= n % 100 <= 20 else {1: "st", 2: "nd", 3: "rd"}.get(n % 10, "th")
    return f"{n}{suffix}" if n != 1 else "1st (all)"


def cases(config: Config) -> list[Case]:
    tolerances = TOLERANCES[:1] if config.quick else TOLERANCES
    return [
        Case(
            GROUP, f"reduce_{interpolation}_{tolerance * 1e3:g}mm", _case(interpolation, tolerance)
        )
        for tolerance in tolerances
        for interpolation in ("linear", "cubicspline")
    ]
