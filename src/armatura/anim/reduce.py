"""Key reduction: drop keys while every joint stays within a world-space tolerance.

The error of a reduced clip, as in ozz-animation's offline optimizer, is the largest model-space
distance, over the check times, between the original and the reduced clip at every joint *and*
at a point rigidly attached one bone length beyond it (the joint's longest child offset; for a
leaf its own offset; at least 1% of the longest bone), so a small rotation error on a hip,
amplified down the leg, counts at the toes. Each track is decimated on its own key times with a
local tolerance derived from the hierarchy (an angle ``tolerance / reach`` for rotations and
scales, ``tolerance`` for translations), the whole clip is then checked in model space, and the
channels that cause an excess get tighter local tolerances and are redone. A channel that still
fails after a bounded number of rounds keeps its original track, so the result always meets
the tolerance. Guide: docs/reduce.md; conventions: docs/conventions.md.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from armatura.anim.clip import Channel, Clip
from armatura.anim.sample import sample
from armatura.anim.track import Track
from armatura.errors import ValidationError
from armatura.math import quat
from armatura.math._checks import Float, as_float
from armatura.skeleton.fk import local_to_model
from armatura.skeleton.pose import Pose
from armatura.skeleton.skeleton import Skeleton

__all__ = ["Progress", "Reduction", "reduce_clip"]

Progress = Callable[[str, int, int], None]
Index = NDArray[np.intp]
_ROUNDS = 12  # rounds of proportional tightening, then _ZERO of zero tolerance at the excess
_ZERO = 3  # times, then the channels above an excess fall back to their original keys
_GAIN, _LO, _HI = 0.9, 0.25, 0.8


@dataclass(frozen=True, slots=True)
class Reduction:
    """A reduced ``clip``: total keys (key times) before and after, the largest model-space
    error (the skeleton's length unit) and ``per_channel[(target, path)] = (before, after)``."""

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
    """One track's key times and values ``(K, d)``, with the finite-difference slopes used as
    cubic Hermite tangents (``None`` for linear)."""

    times: Float
    values: Float
    slopes: Float | None
    rotation: bool

    def between(self, i: Index, a: Index, b: Index) -> Float:
        """Error at samples ``i`` of the segment interpolant from key ``a`` to key ``b``
        (the same arithmetic as :func:`armatura.anim.interp.evaluate`)."""
        t, v = self.times, self.values
        alpha = (t[i] - t[a]) / (t[b] - t[a])
        if self.slopes is None:
            if self.rotation:
                approx = quat.slerp(v[a], v[b], alpha)
            else:
                approx = v[a] + alpha[:, None] * (v[b] - v[a])
        else:
            x = alpha[:, None]
            dt = (t[b] - t[a])[:, None]
            x2 = x * x
            x3 = x2 * x
            approx = (
                (2 * x3 - 3 * x2 + 1) * v[a]
                + (x3 - 2 * x2 + x) * (self.slopes[a] * dt)
                + (-2 * x3 + 3 * x2) * v[b]
                + (x3 - x2) * (self.slopes[b] * dt)
            )
            if self.rotation:
                approx = quat.normalize(approx)
        if self.rotation:
            return quat.angle_between(approx, v[i])
        return np.asarray(np.linalg.norm(approx - v[i], axis=-1))

    def errors(self, kept: Index) -> tuple[Float, Index]:
        """Error of every sample under the keys ``kept``, and each sample's segment."""
        idx = np.arange(self.times.size)
        seg = np.minimum(np.searchsorted(kept, idx, side="right") - 1, kept.size - 2)
        err = self.between(idx, kept[seg], kept[seg + 1])
        err[kept] = 0.0
        return err, seg

    def decimate(self, tolerance: Float) -> Index:
        """Kept key indices with every sample's error within its ``tolerance (K,)``: top-down
        splits at the worst sample of each failing segment (all at once), then bottom-up
        removal of the keys that are not needed."""
        count = self.times.size
        kept = np.arange(count) if count <= 2 else np.array([0, count - 1])
        while kept.size >= 2:
            err, seg = self.errors(kept)
            excess = err - tolerance
            worst = np.maximum.reduceat(excess, kept[:-1])[seg]
            hit = (excess == worst) & (worst > 0)
            if not hit.any():
                break
            _, first = np.unique(seg[hit], return_index=True)
            kept = np.union1d(kept, np.flatnonzero(hit)[first])
        while kept.size > 2:
            drop = self._removable(kept, tolerance)
            if drop.size == 0:
                break
            kept = np.delete(kept, drop)
        return kept

    def _removable(self, kept: Index, tolerance: Float) -> Index:
        """Positions in ``kept`` of interior keys that can go together: every sample within
        tolerance without them, no two neighbours, the cheapest first."""
        m = kept.size
        idx = np.arange(self.times.size)
        seg = np.minimum(np.searchsorted(kept, idx, side="right") - 1, m - 2)
        # without the segment's left key (pair s-1, s+1) and without its right key (s, s+2)
        left = self.between(idx, kept[np.maximum(seg - 1, 0)], kept[seg + 1]) - tolerance
        left[seg == 0] = -np.inf
        right = self.between(idx, kept[seg], kept[np.minimum(seg + 2, m - 1)]) - tolerance
        right[(seg == m - 2) | np.isin(idx, kept)] = -np.inf
        cost = np.maximum(
            np.maximum.reduceat(left, kept[:-1])[1:],
            np.maximum.reduceat(right, kept[:-1])[:-1],
        )
        pos = np.arange(1, m - 1)
        rank = np.full(m, m, dtype=np.intp)  # the ends never go
        rank[pos[np.lexsort((pos, pos % 2, cost))]] = np.arange(m - 2)
        ok = cost <= 0
        mine = rank[pos]
        prev_ok = np.concatenate(([False], ok[:-1]))
        next_ok = np.concatenate((ok[1:], [False]))
        pick = ok & ((mine < rank[pos - 1]) | ~prev_ok) & ((mine < rank[pos + 1]) | ~next_ok)
        return np.asarray(pos[pick])


def _curve(track: Track, rotation: bool, cubic: bool) -> _Curve:
    values = np.asarray(track.key_values, dtype=np.float64)
    if rotation and cubic:  # one hemisphere, so component tangents follow the short arc
        flips = np.einsum("ki,ki->k", values[1:], values[:-1]) < 0
        sign = np.where(np.cumsum(np.concatenate(([False], flips))) % 2 == 1, -1.0, 1.0)
        values = values * sign[:, None]
    slopes = None
    if cubic:
        if track.key_count >= 3:
            slopes = np.gradient(values, track.times, axis=0, edge_order=2)
        else:
            slopes = np.gradient(values, track.times, axis=0, edge_order=1)
    return _Curve(track.times, values, slopes, rotation)


def _rebuild(curve: _Curve, kept: Index) -> Track:
    times = curve.times[kept]
    if curve.slopes is None:
        return Track(times, curve.values[kept], "linear")
    slopes = curve.slopes[kept]
    return Track(times, np.stack([slopes, curve.values[kept], slopes], axis=1), "cubicspline")


def _measure_points(skeleton: Skeleton) -> tuple[Float, Float]:
    """Local offsets ``(J, 3)`` of the point measured beyond each joint, and each joint's reach
    ``(J,)``: the largest rest distance from it to a point measured in its subtree."""
    offsets = np.asarray(skeleton.rest.translation, dtype=np.float64)
    lengths = np.linalg.norm(offsets, axis=-1)
    longest = lengths.max(initial=0.0)
    eps = 0.01 * longest if longest > 0 else 0.01
    extra = offsets.copy()  # leaves: their own offset
    best = np.full(len(skeleton), -1.0)
    for j, p in enumerate(skeleton.parents):
        if p >= 0 and lengths[j] > best[p]:
            best[p], extra[p] = lengths[j], offsets[j]
    norm = np.linalg.norm(extra, axis=-1)
    short = norm < eps
    direction = np.where((norm > 0)[:, None], extra / np.maximum(norm, 1e-300)[:, None], [0, 1, 0])
    extra[short] = eps * direction[short]
    points = _points(skeleton, skeleton.rest, extra)
    ends = _subtree_ends(skeleton)
    reach = np.array(
        [
            np.linalg.norm(points[a : ends[a]] - points[a, 0], axis=-1).max()
            for a in range(len(ends))
        ]
    )
    return extra, np.maximum(reach, eps)


def _points(skeleton: Skeleton, pose: Pose, extra: Float) -> Float:
    """Model-space joint positions and measured points, ``(..., J, 2, 3)``."""
    m = local_to_model(skeleton, pose)
    joints = m[..., :3, 3]
    tips = np.einsum("...jab,jb->...ja", m[..., :3, :3], extra) + joints
    return np.stack([joints, tips], axis=-2)


def _subtree_ends(skeleton: Skeleton) -> NDArray[np.intp]:
    """``ends[j]``: one past the last joint of ``j``'s subtree (depth-first order)."""
    ends = np.arange(1, len(skeleton) + 1)
    for j in range(len(skeleton) - 1, -1, -1):
        p = skeleton.parents[j]
        if p >= 0:
            ends[p] = max(ends[p], ends[j])
    return ends


def _local_errors(a: Pose, b: Pose) -> dict[str, Float]:
    return {
        "translation": np.linalg.norm(a.translation - b.translation, axis=-1),
        "rotation": quat.angle_between(a.rotation, b.rotation),
        "scale": np.linalg.norm(a.scale - b.scale, axis=-1),
    }


def _blame(
    candidates: set[int],
    clip: Clip,
    joint: dict[int, int],
    error: Float,
    tolerance: float,
    ref: Float,
    local: dict[str, Float],
    ends: NDArray[np.intp],
) -> dict[int, Float]:
    """Per channel, the factor ``(N,)`` to scale its local tolerance by at each check time.

    A channel's share of the error at a point is its local error times its lever arm (1 for
    translations); at every excess the main contributor, and any with a fifth of the total,
    are tightened in proportion to the excess."""
    over = error > tolerance
    share: dict[int, Float] = {}
    total = np.zeros(error.shape)
    top = np.zeros(error.shape)
    for i in candidates:
        a, path = joint[i], clip.channels[i].path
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
        span = slice(joint[i], ends[joint[i]])
        hit = over[:, span] & (c > 0) & ((c >= top[:, span]) | (c >= 0.2 * total[:, span]))
        if hit.any():
            worst = np.where(hit, error[:, span], 0.0).max(axis=(1, 2))
            ratio = _GAIN * tolerance / np.maximum(worst, 1e-300)
            blame[i] = np.where(worst > 0, np.clip(ratio, _LO, _HI), 1.0)
    if not blame:  # no local error explains it: zero tolerance where any excess shows
        for i in share:
            blame[i] = np.where(over[:, joint[i] : ends[joint[i]]].any(axis=(1, 2)), 0.0, 1.0)
    return blame


def _spread(times: Float, check: Float, factor: Float) -> Float:
    """Per-key factors from per-check-time ones: each check time reaches the keys around it."""
    lo = np.clip(np.searchsorted(times, check, side="right") - 1, 0, times.size - 1)
    hi = np.where(times[lo] == check, lo, np.minimum(lo + 1, times.size - 1))
    out = np.ones(times.size)
    np.minimum.at(out, lo, factor)
    np.minimum.at(out, hi, factor)
    return out


def _check(value: object, name: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        raise ValidationError(f"{name}: expected a finite number >= 0, got {value!r}")
    number = float(value)
    if not (math.isfinite(number) and number >= 0):
        raise ValidationError(f"{name}: expected a finite number >= 0, got {number}")
    return number


def reduce_clip(
    clip: Clip,
    skeleton: Skeleton,
    *,
    tolerance: float,
    interpolation: Literal["linear", "cubicspline"] = "linear",
    times: ArrayLike | None = None,
    progress: Progress | None = None,
) -> Reduction:
    """Fewest keys (kept from the original key times, first and last always) such that the
    model-space error of every joint and of the point one bone length beyond it stays within
    ``tolerance`` (the skeleton's length unit) at the check ``times`` (default: every key time
    of the clip).

    ``interpolation='cubicspline'`` writes glTF Hermite keys ``(K, 3, d)`` whose tangents are
    finite differences of the original samples. ``weights`` channels pass through unchanged;
    single-key tracks stay as they are. ``progress(stage, done, total)`` reports the work.
    """
    tol = _check(tolerance, "tolerance")
    if interpolation not in ("linear", "cubicspline"):
        raise ValidationError(
            f"interpolation: expected 'linear' or 'cubicspline', got {interpolation!r}"
        )
    if not isinstance(clip, Clip) or not isinstance(skeleton, Skeleton):
        raise ValidationError("reduce_clip: expected a Clip and a Skeleton")
    lookup = {n: j for j, n in enumerate(skeleton.names)}
    active = [i for i, c in enumerate(clip.channels) if c.path != "weights"]
    for i in active:
        if clip.channels[i].target not in lookup:
            raise ValidationError(
                f"clip {clip.name!r}: channel target {clip.channels[i].target!r} is not a joint "
                "of the skeleton"
            )
    if times is None:
        keys = [clip.channels[i].track.times for i in active]
        check = np.unique(np.concatenate(keys)) if keys else np.zeros(1)
    else:
        raw = as_float(times, "times")
        if raw.ndim != 1 or raw.size == 0 or not np.all(np.isfinite(raw)):
            raise ValidationError(
                f"times: expected a non-empty 1-D array of finite seconds, got {raw.shape}"
            )
        check = np.unique(raw)

    cubic = interpolation == "cubicspline"
    extra, reach = _measure_points(skeleton)
    ends = _subtree_ends(skeleton)
    curves = {
        i: _curve(clip.channels[i].track, clip.channels[i].path == "rotation", cubic)
        for i in active
        if clip.channels[i].track.key_count > 1
    }
    joint = {i: lookup[clip.channels[i].target] for i in active}
    local = {
        i: np.full(
            curves[i].times.size,
            1.0 if clip.channels[i].path == "translation" else 1.0 / reach[joint[i]],
        )
        * tol
        for i in curves
    }
    kept: dict[int, Index] = {}
    exact: set[int] = set()
    for n, i in enumerate(curves):
        kept[i] = curves[i].decimate(local[i])
        if progress is not None:
            progress("decimating", n + 1, len(curves))

    ref_pose = sample(clip, skeleton, check)
    ref = _points(skeleton, ref_pose, extra)

    def build() -> Clip:
        out = list(clip.channels)
        for i in curves:
            if i not in exact:
                out[i] = Channel(out[i].target, out[i].path, _rebuild(curves[i], kept[i]))
        return Clip(clip.name, tuple(out))

    reduced = build()
    for round_ in range(_ROUNDS + _ZERO + len(curves) + 1):
        pose = sample(reduced, skeleton, check)
        error = np.linalg.norm(_points(skeleton, pose, extra) - ref, axis=-1)
        if progress is not None:
            progress("verifying", min(round_ + 1, _ROUNDS), _ROUNDS)
        if error.max(initial=0.0) <= tol:
            break
        open_ = set(curves) - exact
        if round_ < _ROUNDS:
            errors = _local_errors(pose, ref_pose)
            blame = _blame(open_, clip, joint, error, tol, ref, errors, ends)
        else:
            above = {i: (error[:, joint[i] : ends[joint[i]]] > tol).any(axis=(1, 2)) for i in open_}
            above = {i: a for i, a in above.items() if a.any()}
            if round_ < _ROUNDS + _ZERO:  # zero tolerance at the times of an excess
                blame = {i: np.where(a, 0.0, 1.0) for i, a in above.items()}
            else:  # fall back: channels above an excess keep their original keys
                exact |= set(above)
                blame = {}
        for i, factor in blame.items():
            local[i] = local[i] * _spread(curves[i].times, check, factor)
            kept[i] = curves[i].decimate(local[i])
        reduced = build()
    counts: dict[tuple[str, str], tuple[int, int]] = {
        (c.target, c.path): (c.track.key_count, r.track.key_count)
        for c, r in zip(clip.channels, reduced.channels, strict=True)
    }
    return Reduction(
        clip=reduced,
        keys_before=sum(b for b, _ in counts.values()),
        keys_after=sum(a for _, a in counts.values()),
        max_error=float(error.max(initial=0.0)) if curves else 0.0,
        per_channel=MappingProxyType(counts),
    )
