"""The VR avatar: batch three-point solves against per-frame arm IK with ikpy.

The input is the real CMU walk (cmu_131_01, 994 frames at 120 Hz, scaled to meters), its
headset and controller trace simulated with the default device offsets
(:func:`armatura.vr.simulate.trace_from_motion`), ten copies joined with 2 s gaps (the solver
restarts its filters and footsteps at each gap), so one :func:`armatura.vr.solver.solve` call
does 9,940 avatar-frames: whole bodies, spine, arms, legs and footsteps.

No three-point full-body solver installs from PyPI (Final IK's VRIK is C# for Unity), so the
peer is what a Python user would start from: ikpy solving just the two arms (shoulder ball
joint and elbow as six revolute links, one ``inverse_kinematics`` call per arm per frame), to the
captured wrist positions relative to the captured shoulders, timed on the first 60 frames.
Its ratio is per avatar-frame, and it is the arms only, so it flatters the peer. The 90 Hz
frame budget (11.1 ms) is printed beside our time per frame.

The live avatar (:class:`armatura.vr.live.LiveAvatar`) is timed per call: the median of 1,000
``update`` calls for one avatar fed the walk frame by frame, and for 100 avatars in one batched
call, beside the offline solve's time per frame of the same walk (ratio: offline per frame over
one live update; 100 single updates over one batched call).
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Callable
from pathlib import Path

import numpy as np

from _timing import Case, Config, Row, best_of, skipped
from armatura.anim import sample
from armatura.io import bvh
from armatura.skeleton import local_to_model
from armatura.vr.live import LiveAvatar
from armatura.vr.rig import rig_from_skeleton
from armatura.vr.simulate import DeviceOffsets, trace_from_motion
from armatura.vr.solver import solve
from armatura.vr.trace import Trace

__all__ = ["cases"]

GROUP = "vr"
WALK = Path(__file__).resolve().parents[1] / "tests" / "data" / "bvh"
WALK = WALK / "cmu_131_01_start_walk_stop.bvh"
CMU_TO_METERS = 0.056444


def _capture() -> tuple[object, np.ndarray, np.ndarray]:
    data = bvh.read(WALK, scale=CMU_TO_METERS)
    times = np.arange(data.frame_count) * data.frame_time
    world = local_to_model(data.skeleton, sample(data.clip, data.skeleton, times))
    return data.skeleton, world, times


def _batch(trace: Trace, copies: int) -> Trace:
    span = float(trace.times[-1] - trace.times[0]) + 2.0
    return Trace(
        np.concatenate([trace.times + k * span for k in range(copies)]),
        np.concatenate([trace.positions] * copies),
        np.concatenate([trace.rotations] * copies),
        np.concatenate([trace.valid] * copies),
    )


def _ikpy_arms(skeleton: object, world: np.ndarray, frames: int) -> float | None:
    """Seconds per frame for ikpy to solve both arms, or None without ikpy."""
    try:
        from ikpy.chain import Chain
        from ikpy.link import OriginLink, URDFLink
    except ImportError:
        return None
    rig = rig_from_skeleton(skeleton)  # type: ignore[arg-type]
    rest = skeleton.rest.translation  # type: ignore[attr-defined]
    chains, pairs = [], []
    for limb in rig.limbs:
        links = [OriginLink()]
        for joint, origin in ((limb.upper_arm, np.zeros(3)), (limb.forearm, rest[limb.forearm])):
            for a, axis in enumerate(np.eye(3)):
                links.append(URDFLink(f"{joint}_{a}", origin_translation=origin if a == 0
                                      else np.zeros(3), origin_orientation=np.zeros(3),
                                      rotation=axis))  # fmt: skip
        links.append(URDFLink("wrist", origin_translation=rest[limb.hand],
                              origin_orientation=np.zeros(3), joint_type="fixed"))  # fmt: skip
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            chains.append(Chain(links, active_links_mask=[False, *[True] * 6, False]))
        pairs.append((limb.upper_arm, limb.hand))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        start = time.perf_counter()
        for f in range(frames):
            for chain, (shoulder, hand) in zip(chains, pairs, strict=True):
                chain.inverse_kinematics(world[f, hand, :3, 3] - world[f, shoulder, :3, 3])
        return (time.perf_counter() - start) / frames


def _solve(config: Config) -> list[Row]:
    skeleton, world, times = _capture()
    trace = trace_from_motion(skeleton, world, times, offsets=DeviceOffsets())  # type: ignore[arg-type]
    copies = 2 if config.quick else 10
    batch = _batch(trace, copies)
    rig = rig_from_skeleton(skeleton)  # type: ignore[arg-type]
    ours = best_of(lambda: solve(rig, batch, offsets=DeviceOffsets()), config, repeats=3)
    frames = len(batch.times)
    name = f"vr solve {copies} x CMU walk = {frames} avatar-frames"
    per_frame = ours.seconds / frames
    note = (f"{frames / ours.seconds:,.0f} avatar-frames/s, {1e3 * per_frame:.3f} ms per frame "
            f"(90 Hz budget 11.1 ms)")  # fmt: skip
    peer = _ikpy_arms(skeleton, world, 15 if config.quick else 60)
    if peer is None:
        return [skipped(GROUP, name, "ikpy, both arms per frame", "ikpy not installed")]
    return [
        Row(GROUP, name, "ikpy, both arms per frame", per_frame, peer, None,
            "per avatar-frame; the peer solves the arms only; " + note, (ours.runs, 1))
    ]  # fmt: skip


def _median_call(update: Callable[[int], object], calls: int) -> tuple[float, float]:
    """Median and 10th-percentile seconds of ``update(i)`` over ``calls`` calls (after 20
    warm-up calls; the percentile shows what a quiet machine gives when others share it)."""
    for i in range(20):
        update(i)
    spans = np.empty(calls)
    for i in range(calls):
        start = time.perf_counter()
        update(20 + i)
        spans[i] = time.perf_counter() - start
    return float(np.median(spans)), float(np.percentile(spans, 10))


def _live(config: Config) -> list[Row]:
    """Per-call latency of :meth:`LiveAvatar.update` (one avatar; 100 batched) beside the
    offline solve's time per frame on the same trace."""
    skeleton, world, times = _capture()
    offsets = DeviceOffsets()
    trace = trace_from_motion(skeleton, world, times, offsets=offsets)  # type: ignore[arg-type]
    frames = len(trace)
    rig = rig_from_skeleton(skeleton)  # type: ignore[arg-type]
    offline = best_of(lambda: solve(rig, trace, offsets=offsets), config, repeats=3)
    per_frame = offline.seconds / frames
    calls = 200 if config.quick else 1000
    one = LiveAvatar(rig, offsets=offsets)

    def single(i: int) -> object:
        k = i % frames
        if k == 0:
            one.reset()
        return one.update(trace.times[k], trace.positions[k], trace.rotations[k], trace.valid[k])

    count = 100
    many = LiveAvatar(rig, count=count, offsets=offsets)
    shift = np.arange(count) * 7 % frames  # each avatar at another point of the walk

    def batched(i: int) -> object:
        k = (i % (frames - 1)) + 1
        if k == 1:
            many.reset()
        at = (shift + k) % frames
        return many.update(trace.times[k], trace.positions[at], trace.rotations[at],
                           trace.valid[at])  # fmt: skip

    t_one, fast_one = _median_call(single, calls)
    t_many, fast_many = _median_call(batched, calls // 4 if config.quick else calls)
    budget = "90 Hz frame 11.1 ms; targets 1 ms (1 avatar), 5 ms (100 avatars)"
    return [
        Row(GROUP, "vr live update, 1 avatar (median per call)", "offline solve, per frame",
            t_one, per_frame, None,
            f"{1e6 * t_one:,.0f} us per update (10th percentile {1e6 * fast_one:,.0f} us); "
            f"offline {frames / offline.seconds:,.0f} "
            f"frames/s; {budget}", (calls, offline.runs)),
        Row(GROUP, f"vr live update, {count} avatars batched (median per call)",
            f"{count} single-avatar updates", t_many, count * t_one, None,
            f"{1e3 * t_many:.2f} ms per call (10th percentile {1e3 * fast_many:.2f} ms), "
            f"{1e6 * t_many / count:.1f} us per avatar; "
            f"offline {1e6 * per_frame:.1f} us per frame", (calls, calls)),
    ]  # fmt: skip


def cases(config: Config) -> list[Case]:
    return [Case(GROUP, "vr_solve", _solve), Case(GROUP, "vr_live", _live)]


if __name__ == "__main__":  # python3 bench/vr.py [--quick]: the live rows and the solve row
    import sys

    cfg = Config.make(quick="--quick" in sys.argv)
    for row in [*_live(cfg), *_solve(cfg)]:
        ratio = f"{row.ratio:.2f}x" if row.ratio is not None else "-"
        print(f"{row.name}: ours {row.ours_s} s, {row.peer} {row.peer_s} s, ratio {ratio}; "
              f"{row.note}")  # fmt: skip
