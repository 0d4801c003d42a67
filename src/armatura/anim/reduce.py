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
_ROUNDS = 12  # tightening rounds before offending channels fall back to their original keys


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

    def decimate(self, tolerance: float) -> Index:
        """Kept key indices: top-down splits at the worst sample of every failing segment
        (all segments at once), then bottom-up removal of keys that are not needed."""
        count = self.times.size
        kept = np.arange(count) if count <= 2 else np.array([0, count - 1])
        while kept.size >= 2:
            err, seg = self.errors(kept)
            worst = np.maximum.reduceat(err, kept[:-1])
            hit = (err == worst[seg]) & (worst[seg] > tolerance)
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

    def _removable(self, kept: Index, tolerance: float) -> Index:
        """Positions in ``kept`` of interior keys that can go together: each within
        ``tolerance`` without it, no two neighbours, the cheapest preferred."""
        m = kept.size
        idx = np.arange(self.times.size)
        seg = np.minimum(np.searchsorted(kept, idx, side="right") - 1, m - 2)
        # without the segment's left key (pair s-1, s+1) and without its right key (s, s+2)
        left = self.between(idx, kept[np.maximum(seg - 1, 0)], kept[seg + 1])
        left[seg == 0] = 0.0
        right = self.between(idx, kept[seg], kept[np.minimum(seg + 2, m - 1)])
        right[(seg == m - 2) | np.isin(idx, kept)] = 0.0
        cost = np.maximum(
            np.maximum.reduceat(left, kept[:-1])[1:],
            np.maximum.reduceat(right, kept[:-1])[:-1],
        )
        pos = np.arange(1, m - 1)
        rank = np.empty(m, dtype=np.intp)
        rank[[0, m - 1]] = m  # the ends never go
        rank[pos[np.lexsort((pos, pos % 2, cost))]] = np.arange(m - 2)
        ok = cost <= tolerance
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
    over: NDArray[np.bool_],
    error: Float,
    ref: Float,
    local: dict[str, Float],
    ends: NDArray[np.intp],
) -> dict[int, float]:
    """Channels to tighten, each with the largest excess it takes part in. A channel's share
    of the error at a point is its local error times its lever arm (1 for translations); the
    main contributor of every excess, and any with a fifth of the total, are blamed."""
    share: dict[int, Float] = {}
    total = np.zeros(error.shape)
    top = np.zeros(error.shape)
    for i in candidates:
        a, path = joint[i], clip.channels[i].path
        if not over[:, a : ends[a]].any():
            continue
        lever = 1.0
        if path != "translation":
            lever = np.linalg.norm(ref[:, a : ends[a]] - ref[:, a, None, None, 0], axis=-1)
        share[i] = local[path][:, a, None, None] * lever
        total[:, a : ends[a]] += share[i]
        np.maximum(top[:, a : ends[a]], share[i], out=top[:, a : ends[a]])
    blame: dict[int, float] = {}
    for i, c in share.items():
        a = joint[i]
        span = slice(a, ends[a])
        hit = over[:, span] & (c > 0) & ((c >= top[:, span]) | (c >= 0.2 * total[:, span]))
        if hit.any():
            blame[i] = float(error[:, span][hit].max())
    if not blame:  # no local error explains it: blame every channel above an excess
        blame = {i: float(error[:, joint[i] : ends[joint[i]]].max()) for i in share}
    return blame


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
        i: tol if clip.channels[i].path == "translation" else tol / reach[joint[i]] for i in curves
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
    for round_ in range(_ROUNDS + len(curves) + 1):
        pose = sample(reduced, skeleton, check)
        error = np.linalg.norm(_points(skeleton, pose, extra) - ref, axis=-1)
        if progress is not None:
            progress("verifying", min(round_ + 1, _ROUNDS), _ROUNDS)
        if error.max(initial=0.0) <= tol:
            break
        over = error > tol
        if round_ < _ROUNDS:
            errors = _local_errors(pose, ref_pose)
            blame = _blame(set(curves) - exact, clip, joint, over, error, ref, errors, ends)
            for i, worst in blame.items():
                local[i] *= min(0.8, max(0.25, 0.9 * tol / worst))
                kept[i] = curves[i].decimate(local[i])
        else:  # fall back: every channel above an excess keeps its original keys
            exact |= {i for i in set(curves) - exact if over[:, joint[i] : ends[joint[i]]].any()}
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
