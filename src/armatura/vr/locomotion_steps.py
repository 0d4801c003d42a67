"""The footstep state machine of :func:`armatura.vr.locomotion.plan_footsteps`, one step at a
time: the trigger (a vectorized search for the next step), the choice of foot, the swing.

:class:`Plan` holds the arrays being filled; each function fills one step's frames with numpy.
See :mod:`armatura.vr.locomotion` for the model.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from armatura._checks import Float

if TYPE_CHECKING:
    from armatura.vr.locomotion import StepParams

__all__ = ["Plan", "choose_foot", "stance_side", "swing", "trigger"]

#: frames scanned by the first window of the next-step search (doubles until a step is found)
_SEARCH_WINDOW = 64


def _wrap(angle: Float) -> Float:
    return (angle + np.pi) % (2.0 * np.pi) - np.pi


def stance_side(
    pelvis_h: Float, sin: float, cos: float, ox: Float, prev: int, k: int, least: float = 0.005
) -> int:
    """The foot the body swayed over since the previous cue (the stance foot, which trails
    now and lifts next), or -1 when unknown. Between two double supports the pelvis sways
    toward the stance foot (Perry & Burnfield 2010): the largest sideways departure of its
    path from the chord between the cues, on the heading's x axis, signed as ``ox``."""
    if prev < 0 or k - prev < 3:
        return -1
    path = pelvis_h[prev : k + 1] - pelvis_h[prev]
    side = path[:, 0] * cos - path[:, 1] * sin
    bulge = side - np.linspace(0.0, side[-1], side.size)
    peak = float(bulge[np.argmax(np.abs(bulge))])
    if abs(peak) < least:
        return -1
    match = np.flatnonzero(np.sign(ox) == np.sign(peak))
    return int(match[0]) if match.size == 1 else -1


@dataclass(slots=True)
class Plan:
    """The plan being filled (private, mutated step by step): horizontal ankle positions,
    yaws, lifts and planted flags ``(T, 2, .)``; where each foot stands; frames
    ``[0, written[f])`` of foot ``f`` are filled; the foot that stepped last."""

    horizontal: Float
    yaw: Float
    lift: Float
    planted: NDArray[np.bool_]
    planted_at: Float
    foot_yaw: Float
    written: list[int]
    last_foot: int

    @classmethod
    def start(cls, count: int, planted_at: Float, yaw: float) -> Plan:
        return cls(
            np.empty((count, 2, 2)), np.empty((count, 2)), np.zeros((count, 2)),
            np.ones((count, 2), dtype=bool), planted_at, np.array([yaw, yaw]), [0, 0], -1,
        )  # fmt: skip


def trigger(
    t: Float,
    desired: Float,
    yaw: Float,
    cue: NDArray[np.bool_],
    walking: NDArray[np.bool_],
    plan: Plan,
    start: int,
    gate: float,
    params: StepParams,
) -> tuple[int, Float]:
    """The first frame ``>= start`` where a foot must step (-1: none) and each foot's score
    there: past a threshold after the double support (while walking, only once no cue came
    for ``cue_wait``), or at a cue past the smaller cue threshold. A vectorized search in
    doubling windows."""
    count = t.shape[0]
    d_thr, a_thr = params.distance_threshold, params.angle_threshold
    c_thr = max(params.cue_threshold, 1e-12)
    found, over = -1, np.zeros(2)
    lo, window = start, _SEARCH_WINDOW
    while lo < count and found < 0:
        hi = min(count, lo + window)
        dist = np.linalg.norm(desired[lo:hi] - plan.planted_at, axis=-1)
        turn = np.abs(_wrap(yaw[lo:hi, None] - plan.foot_yaw))
        score = np.maximum(dist / d_thr, turn / a_thr)  # (n, 2)
        near = np.maximum(dist / c_thr, turn / a_thr)
        wait = np.where(walking[lo:hi], gate + params.cue_wait, gate)
        plain = np.any(score > 1.0, axis=1) & (t[lo:hi] >= wait - 1e-12)
        cued = cue[lo:hi] & np.any(near > 1.0, axis=1)
        hits = np.flatnonzero(plain | cued)
        if hits.size:
            found = lo + int(hits[0])
            over = np.where(cued[hits[0]], near[hits[0]], score[hits[0]])
        lo, window = hi, window * 2
    return found, over


def choose_foot(over: Float, sway: int, last_foot: int) -> int:
    """The foot that steps: the one past its threshold; when both are, the stance foot the
    pelvis swayed over (a cue), else the other one than last time, else the farther one."""
    if over[0] > 1.0 and over[1] > 1.0:
        if sway >= 0:
            return sway
        return 1 - last_foot if last_foot >= 0 else int(np.argmax(over))
    return 0 if over[0] > 1.0 else 1


def swing(
    plan: Plan,
    foot: int,
    k: int,
    t: Float,
    desired: Float,
    vel: Float,
    yaw: Float,
    duration: float,
    params: StepParams,
) -> tuple[int, float]:
    """Fill the step of ``foot`` lifting off at frame ``k``: its planted frames up to the
    lift-off, then the minimum-jerk swing toward the predicted landing, lifted by
    ``step_height sin^2``. Returns the landing frame (``>= T``: after the end) and time."""
    count = t.shape[0]
    planted_at, foot_yaw = plan.planted_at, plan.foot_yaw
    plan.horizontal[plan.written[foot] : k + 1, foot] = planted_at[foot]
    plan.yaw[plan.written[foot] : k + 1, foot] = foot_yaw[foot]
    t0 = t[k]
    land = int(np.searchsorted(t, t0 + duration - 1e-12, side="left"))
    t1 = t[land] if land < count else t0 + duration
    stop = min(land, count - 1)
    seg = slice(k, stop + 1)
    u = (t[seg] - t0) / (t1 - t0)
    blend = u * u * u * (10.0 + u * (-15.0 + 6.0 * u))
    ahead = np.maximum(t1 - t[seg], 0.0)
    target = desired[seg, foot] + vel[seg] * ahead[:, None]
    plan.horizontal[seg, foot] = planted_at[foot] + blend[:, None] * (target - planted_at[foot])
    plan.yaw[seg, foot] = foot_yaw[foot] + blend * _wrap(yaw[seg] - foot_yaw[foot])
    plan.lift[seg, foot] = params.step_height * np.sin(np.pi * u) ** 2
    plan.planted[k + 1 : stop + 1, foot] = False
    if land >= count:
        plan.written[foot] = count
        return land, float(t1)
    plan.planted[land, foot] = True
    plan.lift[land, foot] = 0.0
    planted_at[foot] = plan.horizontal[land, foot]
    foot_yaw[foot] = plan.yaw[land, foot]
    plan.written[foot] = land + 1
    plan.last_foot = foot
    return land, float(t1)
