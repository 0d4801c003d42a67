"""Key reduction: drop keys while every joint stays within a model-space tolerance.

As in ozz-animation's optimizer, the error is measured in model space at every joint and at a
point one bone length beyond it (so a small hip rotation error, amplified down the leg, counts
at the toes), against the original clip at the check times. Each track is decimated on its own
key times with a local tolerance from the hierarchy (``tolerance / reach`` radians for rotation
and scale, ``tolerance`` for translation); the whole clip is then checked, and the channels that
cause an excess get tighter local tolerances at those times and more keys, round after round;
what still fails keeps its original track, so the result always meets the tolerance.
Guide: docs/reduce.md; conventions: docs/conventions.md.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from armatura._checks import Float, as_float
from armatura.anim.clip import Channel, Clip
from armatura.anim.interp import evaluate
from armatura.anim.sample import sample
from armatura.anim.track import Track
from armatura.errors import ValidationError
from armatura.math import quat
from armatura.skeleton.fk import local_to_model
from armatura.skeleton.pose import Pose
from armatura.skeleton.skeleton import Skeleton

__all__ = ["Progress", "Reduction", "reduce_clip"]

Progress = Callable[[str, int, int], None]
Index = NDArray[np.intp]
# rounds of proportional tightening, then rounds of zero tolerance at the times of an excess;
# after those, the channels above an excess keep their original track
_ROUNDS, _ZERO = 12, 3


@dataclass(frozen=True, slots=True)
class Reduction:
    """The reduced ``clip``, its key (time) counts, the largest model-space error found (in
    the skeleton's length unit) and ``per_channel[(target, path)] = (before, after)``."""

    clip: Clip
    keys_before: int
    keys_after: int
    max_error: float
    per_channel: Mapping[tuple[str, str], tuple[int, int]]

    @property
    def ratio(self) -> float:
        """``keys_before / keys_after`` (1 for an empty clip)."""
        return self.keys_before / self.keys_after if self.keys_after else 1.0


@dataclass(frozen=True, slots=True)
class _Curve:
    """A track's key times and values ``(K, d)``; ``slopes`` are the finite-difference
    tangents of a cubic Hermite fit (``None``: linear, slerp for rotations)."""

    times: Float
    values: Float
    slopes: Float | None
    rotation: bool

    def errors(self, kept: Index, at: Index) -> Float:
        """Error at keys ``at`` when only the keys ``kept`` remain (evaluated as sampling
        does); zero at the kept keys."""
        approx = evaluate(self.track(kept), self.times[at], rotation=self.rotation)
        if self.rotation:
            err = quat.angle_between(approx, self.values[at])
        else:
            err = np.linalg.norm(approx - self.values[at], axis=-1)
        return np.where(np.isin(at, kept), 0.0, err)

    def refine(self, kept: Index, tolerance: Float) -> Index:
        """``kept`` plus keys until every key is within its ``tolerance (K,)``: each round
        splits every failing segment at its worst key (Ramer-Douglas-Peucker, all segments at
        once) and re-evaluates only the split ones. At most ``K`` rounds."""
        keys = np.arange(self.times.size)
        err = self.errors(kept, keys)
        while True:
            seg = np.minimum(np.searchsorted(kept, keys, side="right") - 1, kept.size - 2)
            excess = err - tolerance
            worst = np.maximum.reduceat(excess, kept[:-1])[seg]
            hit = (excess == worst) & (worst > 0)
            if not hit.any():
                return kept
            split, first = np.unique(seg[hit], return_index=True)
            kept = np.union1d(kept, np.flatnonzero(hit)[first])
            redo = np.flatnonzero(np.isin(seg, split))
            err[redo] = self.errors(kept, redo)

    def track(self, kept: Index) -> Track:
        if self.slopes is None:
            return Track(self.times[kept], self.values[kept], "linear")
        m = self.slopes[kept]
        return Track(self.times[kept], np.stack([m, self.values[kept], m], 1), "cubicspline")


def _curve(track: Track, rotation: bool, cubic: bool) -> _Curve:
    values = np.asarray(track.key_values, dtype=np.float64)
    if rotation and cubic:  # one hemisphere, so component tangents follow the short arc
        flips = np.einsum("ki,ki->k", values[1:], values[:-1]) < 0
        odd = np.cumsum(np.concatenate(([False], flips))) % 2 == 1
        values = np.where(odd[:, None], -values, values)
    slopes = np.gradient(values, track.times, axis=0) if cubic else None
    return _Curve(track.times, values, slopes, rotation)


def _subtree_ends(skeleton: Skeleton) -> Index:
    """``ends[j]``: one past the last joint of ``j``'s subtree (depth-first order)."""
    ends = np.arange(1, len(skeleton) + 1)
    for j in range(len(skeleton) - 1, -1, -1):
        p = skeleton.parents[j]
        if p >= 0:
            ends[p] = max(ends[p], ends[j])
    return ends


def _points(skeleton: Skeleton, pose: Pose, extra: Float) -> Float:
    """Model-space joint positions and the points ``extra`` beyond them, ``(..., J, 2, 3)``."""
    m = local_to_model(skeleton, pose)
    joints = m[..., :3, 3]
    tips = np.einsum("...jab,jb->...ja", m[..., :3, :3], extra) + joints
    return np.stack([joints, tips], axis=-2)


def _measure_points(skeleton: Skeleton, ends: Index) -> tuple[Float, Float]:
    """Local offsets ``(J, 3)`` of the point measured beyond each joint (its longest child
    offset; a leaf's own offset; at least 1% of the longest offset, +Y when there is none) and
    each joint's reach ``(J,)``: the largest rest distance to a point measured in its subtree."""
    offsets = np.asarray(skeleton.rest.translation, dtype=np.float64)
    lengths = np.linalg.norm(offsets, axis=-1)
    eps = 0.01 * (lengths.max(initial=0.0) or 1.0)
    extra = offsets.copy()
    best = np.full(len(skeleton), -1.0)
    for j, p in enumerate(skeleton.parents):
        if p >= 0 and lengths[j] > best[p]:
            best[p], extra[p] = lengths[j], offsets[j]
    norm = np.linalg.norm(extra, axis=-1, keepdims=True)
    unit = np.where(norm > 0, extra / np.maximum(norm, 1e-300), [0.0, 1.0, 0.0])
    extra = np.where(norm < eps, eps * unit, extra)
    rest = _points(skeleton, skeleton.rest, extra)
    reach = [
        np.linalg.norm(rest[a : ends[a]] - rest[a, 0], axis=-1).max() for a in range(len(ends))
    ]
    return extra, np.maximum(np.asarray(reach), eps)


def _local_errors(pose: Pose, ref_pose: Pose) -> dict[str, Float]:
    """Per path, each joint's local error ``(N, J)``: distance, or angle for rotations."""
    return {
        "translation": np.linalg.norm(pose.translation - ref_pose.translation, axis=-1),
        "rotation": quat.angle_between(pose.rotation, ref_pose.rotation),
        "scale": np.linalg.norm(pose.scale - ref_pose.scale, axis=-1),
    }


def _blame(
    channels: dict[int, tuple[int, str]],
    error: Float,
    tolerance: float,
    ref: Float,
    pose: Pose,
    ref_pose: Pose,
    ends: Index,
) -> dict[int, Float]:
    """Per channel ``i: (joint, path)``, factors ``(N,)`` for its local tolerance at each check
    time: at every excess, the main contributor and any with a fifth of the total (local error
    times lever arm; 1 for translations) are tightened in proportion to the excess."""
    size = error.shape[0]
    rows = np.flatnonzero((error > tolerance).any(axis=(1, 2)))  # only the times of an excess
    error, ref, pose, ref_pose = error[rows], ref[rows], pose[rows], ref_pose[rows]
    over = error > tolerance
    local = _local_errors(pose, ref_pose)
    share: dict[int, Float] = {}
    total, top = np.zeros(error.shape), np.zeros(error.shape)
    for i, (a, path) in channels.items():
        span = slice(a, ends[a])
        if not over[:, span].any():
            continue
        lever = 1.0
        if path != "translation":
            lever = np.linalg.norm(ref[:, span] - ref[:, a, None, None, 0], axis=-1)
        share[i] = local[path][:, a, None, None] * lever
        total[:, span] += share[i]
        np.maximum(top[:, span], share[i], out=top[:, span])
    blame: dict[int, Float] = {}
    for i, c in share.items():
        span = slice(channels[i][0], ends[channels[i][0]])
        hit = over[:, span] & (c > 0) & ((c >= top[:, span]) | (c >= 0.2 * total[:, span]))
        if hit.any():
            worst = np.where(hit, error[:, span], 0.0).max(axis=(1, 2))
            ratio = np.clip(0.9 * tolerance / np.maximum(worst, 1e-300), 0.25, 0.8)
            blame[i] = np.ones(size)
            blame[i][rows] = np.where(worst > 0, ratio, 1.0)
    return blame


def _spread(times: Float, check: Float, factor: Float) -> Float:
    """Per-key factors from per-check-time ones: each check time reaches the keys around it."""
    lo = np.clip(np.searchsorted(times, check, side="right") - 1, 0, times.size - 1)
    hi = np.where(times[lo] == check, lo, np.minimum(lo + 1, times.size - 1))
    out = np.ones(times.size)
    np.minimum.at(out, lo, factor)
    np.minimum.at(out, hi, factor)
    return out


def _check_times(clip: Clip, times: ArrayLike | None) -> Float:
    if times is None:
        keys = [c.track.times for c in clip.channels if c.path != "weights"]
        return np.unique(np.concatenate(keys)) if keys else np.zeros(1)
    raw = as_float(times, "times")
    if raw.ndim != 1 or raw.size == 0 or not np.all(np.isfinite(raw)):
        raise ValidationError(f"times: expected a non-empty 1-D array of finite seconds, got {raw}")
    return np.unique(raw)


def reduce_clip(
    clip: Clip,
    skeleton: Skeleton,
    *,
    tolerance: float,
    interpolation: Literal["linear", "cubicspline"] = "linear",
    times: ArrayLike | None = None,
    progress: Progress | None = None,
) -> Reduction:
    """Fewest keys (a subset of each track's key times, first and last always kept) such that
    the model-space error of every joint, and of a point one bone length beyond it, stays
    within ``tolerance`` (the skeleton's length unit) at the check ``times`` (default: every
    key time of the clip).

    ``interpolation='cubicspline'`` writes glTF Hermite keys ``(K, 3, d)`` whose tangents are
    finite differences of the original samples. ``weights`` channels pass through unchanged;
    single-key tracks stay as they are. ``progress(stage, done, total)`` reports the work.
    """
    if isinstance(tolerance, bool) or not isinstance(tolerance, int | float | np.number):
        raise ValidationError(f"tolerance: expected a number >= 0, got {tolerance!r}")
    tol = float(tolerance)
    if not (math.isfinite(tol) and tol >= 0):
        raise ValidationError(f"tolerance: expected a finite number >= 0, got {tol}")
    if interpolation not in ("linear", "cubicspline"):
        raise ValidationError(
            f"interpolation: expected linear or cubicspline, got {interpolation!r}"
        )
    if not isinstance(clip, Clip) or not isinstance(skeleton, Skeleton):
        raise ValidationError("reduce_clip: expected a Clip and a Skeleton")
    lookup = {n: j for j, n in enumerate(skeleton.names)}
    channels: dict[int, tuple[int, str]] = {}
    for i, c in enumerate(clip.channels):
        if c.path != "weights" and c.target not in lookup:
            raise ValidationError(f"clip {clip.name!r}: target {c.target!r} is not a joint")
        if c.path != "weights" and c.track.key_count > 1:
            channels[i] = (lookup[c.target], c.path)
    check = _check_times(clip, times)

    ends = _subtree_ends(skeleton)
    extra, reach = _measure_points(skeleton, ends)
    cubic = interpolation == "cubicspline"
    curves = {
        i: _curve(clip.channels[i].track, p == "rotation", cubic) for i, (_, p) in channels.items()
    }
    lever = {i: 1.0 if p == "translation" else reach[a] for i, (a, p) in channels.items()}
    local = {i: np.full(curves[i].times.size, tol / lever[i]) for i in curves}
    kept: dict[int, Index] = {}
    for n, i in enumerate(curves):
        kept[i] = curves[i].refine(np.array([0, curves[i].times.size - 1]), local[i])
        if progress is not None:
            progress("decimating", n + 1, len(curves))
    exact: set[int] = set()

    def build() -> Clip:
        out = list(clip.channels)
        for i in set(curves) - exact:
            out[i] = Channel(out[i].target, out[i].path, curves[i].track(kept[i]))
        return Clip(clip.name, tuple(out))

    ref_pose = sample(clip, skeleton, check)
    ref = _points(skeleton, ref_pose, extra)
    reduced = build()
    # each round past _ROUNDS + _ZERO makes at least one more channel exact, so the last passes
    for round_ in range(_ROUNDS + _ZERO + len(curves) + 1):
        pose = sample(reduced, skeleton, check)
        error = np.linalg.norm(_points(skeleton, pose, extra) - ref, axis=-1)
        if progress is not None:
            progress("verifying", min(round_ + 1, _ROUNDS), _ROUNDS)
        if error.max(initial=0.0) <= tol:
            break
        candidates = {i: channels[i] for i in set(curves) - exact}
        blame: dict[int, Float] = {}
        if round_ < _ROUNDS:
            blame = _blame(candidates, error, tol, ref, pose, ref_pose, ends)
        if not blame:  # every channel above an excess; those that differ there, if any
            local_error = _local_errors(pose, ref_pose)
            above, differ = {}, {}
            for i, (a, path) in candidates.items():
                hit = (error[:, a : ends[a]] > tol).any(axis=(1, 2))
                if hit.any():
                    above[i] = hit
                    if (local_error[path][hit, a] * lever[i] > 1e-3 * tol).any():
                        differ[i] = hit
            if round_ < _ROUNDS + _ZERO:  # zero tolerance at the times of an excess
                blame = {i: np.where(hit, 0.0, 1.0) for i, hit in (differ or above).items()}
            else:  # what still fails keeps its original track
                exact |= set(differ or above)
        for i, factor in blame.items():
            local[i] = local[i] * _spread(curves[i].times, check, factor)
            kept[i] = curves[i].refine(kept[i], local[i])
        reduced = build()
    counts: dict[tuple[str, str], tuple[int, int]] = {
        (c.target, c.path): (c.track.key_count, r.track.key_count)
        for c, r in zip(clip.channels, reduced.channels, strict=True)
    }
    return Reduction(
        clip=reduced,
        keys_before=sum(b for b, _ in counts.values()),
        keys_after=sum(a for _, a in counts.values()),
        max_error=float(error.max(initial=0.0)),
        per_channel=MappingProxyType(counts),
    )
