"""The live avatar against the offline solve, frame by frame.

References: :func:`armatura.vr.solver.solve` on the same trace (the whole trace at once,
closed over frames; the live avatar steps one frame at a time through its own state), the
shared CMU and boxing captures (their simulated traces with noise, dropouts, a frozen
headset and a reset gap), separate avatars for a batch, the rest pose, and a plain
per-step loop for the low-pass with irregular steps.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from armatura.anim import sample
from armatura.app.units import CMU_TO_METERS
from armatura.errors import ValidationError
from armatura.io import bvh
from armatura.math import quat
from armatura.motion.humanoid import humanoid_skeleton
from armatura.skeleton import Skeleton, local_to_model
from armatura.vr import LiveAvatar, calibrate_from_height
from armatura.vr.simulate import DeviceOffsets, trace_from_motion
from armatura.vr.smoothing import Smoothing, smooth_trace
from armatura.vr.solver import solve
from armatura.vr.solver_filters import smooth
from armatura.vr.trace import Trace
from assets import TEST_DATA

DATA = TEST_DATA / "bvh"
FRAMES = 360


def _capture(name: str, scale: float) -> tuple[Skeleton, np.ndarray, np.ndarray]:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        data = bvh.read(DATA / name, scale=scale)
    times = np.arange(FRAMES) / 120.0
    world = local_to_model(data.skeleton, sample(data.clip, data.skeleton, times))
    return data.skeleton, world, times


@pytest.fixture(scope="module")
def walk() -> tuple[Skeleton, np.ndarray, np.ndarray]:
    return _capture("cmu_131_01_start_walk_stop.bvh", CMU_TO_METERS)


def _live(skeleton: Skeleton, trace: Trace, **kw: object) -> tuple[np.ndarray, np.ndarray]:
    avatar = LiveAvatar(skeleton, **kw)  # type: ignore[arg-type]
    t, r = [], []
    for i in range(len(trace)):
        pose = avatar.update(trace.times[i], trace.positions[i], trace.rotations[i],
                             trace.valid[i])  # fmt: skip
        assert pose.translation.shape == (len(avatar.skeleton), 3)
        t.append(pose.translation)
        r.append(pose.rotation)
    return np.array(t), np.array(r)


def _assert_same(
    skeleton: Skeleton, trace: Trace, smoothing: Smoothing | None = None, **kw: object
) -> None:
    seen = trace if smoothing is None else smooth_trace(trace, smoothing)
    offline = solve(skeleton, seen, **kw)  # type: ignore[arg-type]
    translation, rotation = _live(skeleton, trace, smoothing=smoothing, **kw)
    np.testing.assert_allclose(translation, offline.pose.translation, rtol=0, atol=1e-9)
    np.testing.assert_allclose(rotation, offline.pose.rotation, rtol=0, atol=1e-9)


def test_live_equals_offline_on_the_walk_with_noise_and_dropouts(walk) -> None:  # type: ignore[no-untyped-def]
    skeleton, world, times = walk
    offsets = DeviceOffsets()
    trace = trace_from_motion(skeleton, world, times, offsets=offsets, noise=0.003,
                              rotation_noise=0.01, dropout=0.25, burst=0.2,
                              rng=np.random.default_rng(3))  # fmt: skip
    assert not trace.valid[:, 1:].all()
    _assert_same(skeleton, trace, offsets=offsets)


def test_live_equals_offline_on_boxing_irregular_times_and_a_reset_gap() -> None:
    skeleton, world, times = _capture("Boxing_Toes.bvh", 0.01)
    rng = np.random.default_rng(5)
    jittered = times + rng.uniform(-0.003, 0.003, times.size)  # irregular steps, still rising
    jittered[200:] += 1.5  # a gap longer than reset_gap: filters and footsteps restart
    trace = trace_from_motion(skeleton, world, times, dropout=0.1, rng=rng)
    trace = Trace(jittered, trace.positions, trace.rotations, trace.valid)
    _assert_same(skeleton, trace)


def test_live_smoothing_equals_offline_smooth_trace(walk) -> None:  # type: ignore[no-untyped-def]
    skeleton, world, times = walk
    offsets = DeviceOffsets()
    rng = np.random.default_rng(8)
    trace = trace_from_motion(skeleton, world, times, offsets=offsets, noise=0.003,
                              rotation_noise=0.01, dropout=0.2, rng=rng)  # fmt: skip
    _assert_same(skeleton, trace, Smoothing(), offsets=offsets)


def test_live_equals_offline_with_a_body_and_the_humanoid(walk) -> None:  # type: ignore[no-untyped-def]
    skeleton, world, times = walk
    trace = trace_from_motion(skeleton, world[:120], times[:120])
    body = calibrate_from_height(1.62)
    _assert_same(humanoid_skeleton(), trace, body=body)


def test_invalid_headset_frames(walk) -> None:  # type: ignore[no-untyped-def]
    skeleton, world, times = walk
    trace = trace_from_motion(skeleton, world, times)
    valid = trace.valid.copy()
    valid[:20, 0] = False  # before the first valid headset sample: the rest pose
    valid[100:130, 0] = False  # a frozen headset: the last valid body
    trace = Trace(trace.times, trace.positions, trace.rotations, valid)
    _assert_same(skeleton, trace)
    translation, rotation = _live(skeleton, trace)
    rest = skeleton.rest
    joints = len(skeleton)
    np.testing.assert_array_equal(translation[:20], np.tile(rest.translation, (20, 1, 1)))
    np.testing.assert_array_equal(rotation[:20], np.tile(rest.rotation, (20, 1, 1)))
    np.testing.assert_array_equal(rotation[100:130], np.tile(rotation[99], (30, 1, 1)))
    assert rotation.shape[1] == joints
    assert not np.allclose(rotation[130], rotation[99])


def test_batch_equals_separate_avatars(walk) -> None:  # type: ignore[no-untyped-def]
    skeleton, world, times = walk
    rng = np.random.default_rng(11)
    traces = [trace_from_motion(skeleton, world[k * 40 :], times[: FRAMES - k * 40], noise=0.002,
                                dropout=0.2, rng=rng) for k in range(3)]  # fmt: skip
    frames = min(len(t) for t in traces)
    offsets = np.array([0.0, 0.3, 7.0])  # each avatar its own clock
    batch = LiveAvatar(skeleton, count=3)
    single = [LiveAvatar(skeleton) for _ in range(3)]
    for i in range(frames):
        pose = batch.update(
            np.array([tr.times[i] + o for tr, o in zip(traces, offsets, strict=True)]),
            np.stack([tr.positions[i] for tr in traces]),
            np.stack([tr.rotations[i] for tr in traces]),
            np.stack([tr.valid[i] for tr in traces]),
        )
        assert pose.rotation.shape == (3, len(skeleton), 4)
        for k, (avatar, tr) in enumerate(zip(single, traces, strict=True)):
            one = avatar.update(tr.times[i] + offsets[k], tr.positions[i], tr.rotations[i],
                                tr.valid[i])  # fmt: skip
            np.testing.assert_allclose(pose.rotation[k], one.rotation, rtol=0, atol=1e-12)
            np.testing.assert_allclose(pose.translation[k], one.translation, rtol=0, atol=1e-12)


def test_reset_starts_over(walk) -> None:  # type: ignore[no-untyped-def]
    skeleton, world, times = walk
    trace = trace_from_motion(skeleton, world[:50], times[:50])
    avatar = LiveAvatar(skeleton)
    first = [avatar.update(trace.times[i], trace.positions[i], trace.rotations[i],
                           trace.valid[i]).rotation for i in range(50)]  # fmt: skip
    avatar.reset()
    again = [avatar.update(trace.times[i], trace.positions[i], trace.rotations[i],
                           trace.valid[i]).rotation for i in range(50)]  # fmt: skip
    np.testing.assert_array_equal(np.array(first), np.array(again))


def test_smooth_per_step_alpha_matches_a_plain_loop() -> None:
    rng = np.random.default_rng(2)
    times = np.cumsum(rng.uniform(0.004, 0.03, 400))
    times[250:] += 2.0
    x = rng.normal(size=(400, 2))
    want = np.empty_like(x)
    want[0] = x[0]
    for i in range(1, 400):
        dt = times[i] - times[i - 1]
        a = 1.0 - np.exp(-dt / 0.1)
        want[i] = x[i] if dt > 1.0 else want[i - 1] + a * (x[i] - want[i - 1])
    np.testing.assert_allclose(smooth(times, x, 0.1, 1.0), want, rtol=0, atol=1e-12)


def test_bad_inputs() -> None:
    skeleton = humanoid_skeleton()
    avatar = LiveAvatar(skeleton)
    head = np.array([0.0, 1.6, 0.0])
    positions = np.stack([head, head, head])
    rotations = np.tile(quat.identity(), (3, 1))
    valid = np.ones(3, dtype=bool)
    avatar.update(0.0, positions, rotations, valid)
    cases = [
        (
            (0.1, positions[:2], rotations, valid),
            r"positions: expected shape \(3, 3\), got \(2, 3\)",
        ),
        ((0.1, positions, rotations[:, :3], valid), r"rotations: expected shape \(3, 4\)"),
        ((0.1, positions, rotations, np.ones(3)), r"valid: expected a bool array"),
        ((0.0, positions, rotations, valid), r"time: expected a finite time after"),
        ((np.nan, positions, rotations, valid), r"time: expected a finite time after"),
        ((np.zeros(2), positions, rotations, valid), r"time: expected a number, got shape"),
    ]
    for args, message in cases:
        with pytest.raises(ValidationError, match=message):
            avatar.update(*args)
    with pytest.raises(ValidationError, match=r"count: expected None or an integer >= 1"):
        LiveAvatar(skeleton, count=0)
    with pytest.raises(ValidationError, match=r"rig: expected an AvatarRig or a Skeleton"):
        LiveAvatar("hips")  # type: ignore[arg-type]
    batch = LiveAvatar(skeleton, count=2)
    with pytest.raises(ValidationError, match=r"positions: expected shape \(2, 3, 3\)"):
        batch.update(0.0, positions, rotations, valid)
