"""SnapshotBuffer and the playback evaluation: interpolation against scipy's Slerp and a
Catmull-Rom written out here, extrapolation's closed-form bound, hold, continuous recovery, the
buffer's bookkeeping, and the issue's figures on the shared captures."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from scipy.spatial.transform import Rotation, Slerp

from armatura.anim import sample
from armatura.app.units import read_bvh_in_meters
from armatura.errors import ValidationError
from armatura.net.channel import Channel, transmit
from armatura.net.evaluate import (
    SenderStream,
    evaluate_playback,
    jerk,
    play,
    score,
    sender_states,
)
from armatura.net.playback import SnapshotBuffer, interpolate
from armatura.net.snapshot import Snapshot
from armatura.vr.locomotion_steps import STANDING, Swing
from assets import TEST_DATA

J = 24
RATE = 30.0


def _quats(count: int, seed: int) -> np.ndarray:
    return Rotation.random(count * J, random_state=seed).as_quat().reshape(count, J, 4)


def _stream(count: int = 12, seed: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Snapshot times, roots and rotations: random rotations less than ~60 degrees apart."""
    rng = np.random.default_rng(seed)
    times = np.arange(count) / RATE
    roots = np.cumsum(rng.normal(0, 0.02, (count, 3)), axis=0)
    steps = Rotation.from_rotvec(rng.normal(0, 0.3, (count, J, 3)).reshape(-1, 3))
    rot = np.empty((count, J, 4))
    current = Rotation.random(J, random_state=seed)
    for k in range(count):
        current = steps[k * J : (k + 1) * J] * current
        rot[k] = current.as_quat()
    return times, roots, rot


def _buffer(times, roots, rot, **kwargs) -> SnapshotBuffer:
    """Every snapshot pushed at its own sender time (arrival - sent = 0: the offset is 0)."""
    buf = SnapshotBuffer(delay=0.0, **kwargs)
    for k, t in enumerate(times):
        assert buf.push(Snapshot.full(float(t), roots[k], rot[k], sequence=k), float(t))
    return buf


def _same_rotation(a: np.ndarray, b: np.ndarray, atol: float = 1e-9) -> None:
    dots = np.abs(np.sum(a * b, axis=-1))
    np.testing.assert_allclose(dots, 1.0, atol=atol)


@pytest.mark.parametrize("method", ["linear", "catmull-rom"])
def test_exact_at_snapshot_times(method: str) -> None:
    times, roots, rot = _stream()
    buf = _buffer(times, roots, rot, interpolation=method)
    for k in range(len(times)):
        out = buf.sample(float(times[k]))
        assert out is not None and out.time == times[k]
        assert buf.kind == ("interpolate" if k < len(times) - 1 else "extrapolate")
        np.testing.assert_allclose(out.positions[0], roots[k], atol=1e-12)
        _same_rotation(out.rotations, rot[k])
        assert out.sequence == k


def test_linear_halfway_is_scipy_slerp() -> None:
    times, roots, rot = _stream()
    buf = _buffer(times, roots, rot, interpolation="linear")
    for k in range(len(times) - 1):
        for u in (0.25, 0.5, 0.9):
            at = float(times[k] + u * (times[k + 1] - times[k]))
            out = buf.sample(at)
            assert out is not None
            want = np.stack([Slerp(times[k : k + 2], Rotation.from_quat(rot[k : k + 2, j]))(at)
                             .as_quat() for j in range(J)])  # fmt: skip
            _same_rotation(out.rotations, want)
            np.testing.assert_allclose(out.positions[0], roots[k] + u * (roots[k + 1] - roots[k]))


def _catmull_rom(t: np.ndarray, x: np.ndarray, at: float) -> np.ndarray:
    """Non-uniform Catmull-Rom of ``x (N, ...)`` at ``at`` (central-difference tangents, chord
    at the ends), written out: the Hermite basis on [t_k, t_k+1]."""
    k = int(np.searchsorted(t, at, side="right") - 1)
    h = t[k + 1] - t[k]
    m0 = (x[k + 1] - x[k - 1]) / (t[k + 1] - t[k - 1]) if k > 0 else (x[k + 1] - x[k]) / h
    m1 = (x[k + 2] - x[k]) / (t[k + 2] - t[k]) if k + 2 < len(t) else (x[k + 1] - x[k]) / h
    s = (at - t[k]) / h
    return ((2 * s**3 - 3 * s**2 + 1) * x[k] + (s**3 - 2 * s**2 + s) * h * m0
            + (-2 * s**3 + 3 * s**2) * x[k + 1] + (s**3 - s**2) * h * m1)  # fmt: skip


def test_catmull_rom_written_out() -> None:
    times = np.array([0.0, 0.03, 0.07, 0.1, 0.14, 0.17])  # uneven, as after a loss
    rng = np.random.default_rng(4)
    roots = rng.normal(0, 0.1, (6, 3))
    axis = np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8])
    angles = np.array([0.1, 0.4, 0.5, 0.9, 1.0, 1.6])  # about one axis: the chart is the angle
    rot = np.repeat(Rotation.from_rotvec(angles[:, None] * axis).as_quat()[:, None], J, axis=1)
    buf = _buffer(times, roots, rot, interpolation="catmull-rom")
    for at in np.linspace(0.0, 0.17, 37)[1:-1]:
        out = buf.sample(float(at))
        assert out is not None
        np.testing.assert_allclose(out.positions[0], _catmull_rom(times, roots, at), atol=1e-12)
        want = Rotation.from_rotvec(_catmull_rom(times, angles, at) * axis).as_quat()
        _same_rotation(out.rotations, np.broadcast_to(want, (J, 4)))


def test_uniform_b_spline_written_out() -> None:
    """Equal steps: the uniform cubic B-spline of the snapshots as control points, the basis
    written out, on every segment with a snapshot before and after it."""
    times = np.arange(7) / RATE
    rng = np.random.default_rng(5)
    roots = rng.normal(0, 0.1, (7, 3))
    axis = np.array([0.6, 0.0, -0.8])
    angles = np.array([0.2, 0.5, 0.4, 0.9, 1.3, 1.2, 1.8])
    rot = np.repeat(Rotation.from_rotvec(angles[:, None] * axis).as_quat()[:, None], J, axis=1)
    buf = _buffer(times, roots, rot)  # the default
    assert buf.interpolation == "b-spline"

    def basis(x: np.ndarray, k: int, s: float) -> np.ndarray:
        return ((1 - s) ** 3 * x[k - 1] + (3 * s**3 - 6 * s**2 + 4) * x[k]
                + (-3 * s**3 + 3 * s**2 + 3 * s + 1) * x[k + 1] + s**3 * x[k + 2]) / 6  # fmt: skip

    for k in range(1, 5):
        for s in (0.0, 0.3, 0.5, 0.8):
            out = buf.sample(float(times[k] + s / RATE))
            assert out is not None
            np.testing.assert_allclose(out.positions[0], basis(roots, k, s), atol=1e-12)
            want = Rotation.from_rotvec(basis(angles, k, s) * axis).as_quat()
            _same_rotation(out.rotations, np.broadcast_to(want, (J, 4)))
    # the B-spline misses a snapshot by (p_prev - 2 p + p_next) / 6 at most
    out = buf.sample(float(times[5]))
    assert out is not None
    np.testing.assert_allclose(out.positions[0] - roots[5],
                               (roots[4] - 2 * roots[5] + roots[6]) / 6, atol=1e-12)  # fmt: skip


@pytest.mark.parametrize("method", ["b-spline", "catmull-rom", "linear"])
def test_batch_interpolate_equals_buffer(method: str) -> None:
    times, roots, rot = _stream(20, seed=2)
    at = np.linspace(0.0, times[-1] + 0.3, 97)
    p, q = interpolate(times, roots[:, None], rot, at, interpolation=method,
                       max_extrapolation=0.15)  # fmt: skip
    buf = _buffer(times, roots, rot, interpolation=method)
    for k, x in enumerate(at):
        out = buf.sample(float(x))
        assert out is not None
        np.testing.assert_allclose(out.positions, p[k], atol=1e-12)
        _same_rotation(out.rotations, q[k], atol=1e-12)


def test_extrapolation_bounded_then_hold() -> None:
    times, roots, rot = _stream(6)
    horizon = 0.15
    buf = _buffer(
        times, roots, rot, max_extrapolation=horizon, recovery=0.0, interpolation="catmull-rom"
    )  # the last segment ends on the raw chord
    h = times[-1] - times[-2]
    v = (roots[-1] - roots[-2]) / h  # the chord: no later snapshot
    rel = Rotation.from_quat(rot[-1]) * Rotation.from_quat(rot[-2]).inv()
    omega = rel.as_rotvec() / h  # world-frame angular velocity of the last segment
    shown = []
    for e in (0.03, 0.1, 0.15, 0.3, 1.0):
        out = buf.sample(float(times[-1] + e))
        assert out is not None
        u = min(e / horizon, 1.0)
        eased = horizon * (u - u * u / 2)  # velocity fading linearly over the horizon
        np.testing.assert_allclose(out.positions[0], roots[-1] + v * eased, atol=1e-12)
        want = (Rotation.from_rotvec(omega * eased) * Rotation.from_quat(rot[-1])).as_quat()
        _same_rotation(out.rotations, want, atol=1e-9)
        assert buf.kind == ("extrapolate" if e <= horizon else "hold")
        bound = np.linalg.norm(v) * horizon / 2  # the stated bound, reached when held
        assert np.linalg.norm(out.positions[0] - roots[-1]) <= bound + 1e-12
        shown.append(out.positions[0])
    np.testing.assert_array_equal(shown[-1], shown[-2])  # held


def _walk_snapshot(t: float, sequence: int) -> Snapshot:
    """A root walking at 1.2 m/s with a 2 Hz bob, joints swinging at 1 Hz."""
    root = [1.2 * t, 0.9 + 0.03 * np.sin(4 * np.pi * t), 0.0]
    angles = 0.6 * np.sin(2 * np.pi * t + np.linspace(0, np.pi, J))
    rot = Rotation.from_rotvec(angles[:, None] * np.array([1.0, 0.0, 0.0])).as_quat()
    return Snapshot.full(t, root, rot, sequence=sequence)


@pytest.mark.parametrize("recovery", [0.0, 0.2])
def test_recovery_continuous_across_outage(recovery: float) -> None:
    """Snapshots at 30 Hz, 300 ms of them lost; render at 90 Hz, 100 ms behind."""
    buf = SnapshotBuffer(delay=0.1, max_extrapolation=0.15, recovery=recovery)
    send = np.arange(0, 3.0, 1 / 30)
    lost = (send > 1.0) & (send < 1.3)
    packets = [(s, k) for k, s in enumerate(send) if not lost[k]]
    steps, kinds = [], []
    last = None
    i = 0
    for now in np.arange(0.05, 3.0, 1 / 90):
        while i < len(packets) and packets[i][0] + 0.02 <= now:  # 20 ms latency
            buf.push(_walk_snapshot(packets[i][0], packets[i][1]), packets[i][0] + 0.02)
            i += 1
        out = buf.sample(float(now))
        assert out is not None
        kinds.append(buf.kind)
        if last is not None:
            steps.append(np.linalg.norm(out.positions[0] - last))
        last = out.positions[0]
    assert "hold" in kinds and "extrapolate" in kinds
    steps_cm = 100 * np.array(steps)
    natural = 100 * 1.25 / 90  # the walk's own step per frame (cm), bob included
    if recovery == 0.0:  # the pop the recovery removes
        assert steps_cm.max() > 10 * natural
    else:
        # the correction (at most the ~25 cm the held root fell behind) fades with a smoothstep
        # of slope at most 1.5 / recovery: at most 1.5 * 25 cm / (0.2 s * 90) ~ 2.1 cm per frame
        assert steps_cm.max() < natural + 1.5 * 25 / (recovery * 90) + 0.2


def test_recovery_continuous_rotations() -> None:
    buf = SnapshotBuffer(delay=0.1)
    send = np.arange(0, 2.0, 1 / 30)
    keep = ~((send > 0.6) & (send < 0.9))
    prev, worst = None, 0.0
    i, idx = 0, np.flatnonzero(keep)
    for now in np.arange(0.02, 2.0, 1 / 90):
        while i < idx.size and send[idx[i]] <= now:
            buf.push(_walk_snapshot(float(send[idx[i]]), int(idx[i])), float(send[idx[i]]))
            i += 1
        out = buf.sample(float(now))
        assert out is not None
        if prev is not None:
            angle = 2 * np.arccos(np.clip(np.abs(np.sum(out.rotations * prev, -1)), 0, 1))
            worst = max(worst, float(angle.max()))
        prev = out.rotations
    # the swing's own step is 0.6 * 2 pi / 90 = 0.042 rad per frame
    assert worst < 0.1


def test_out_of_order_duplicates_and_old() -> None:
    buf = SnapshotBuffer(delay=0.0, capacity=4)
    snap = [_walk_snapshot(k / 30, k) for k in range(8)]
    assert buf.push(snap[2], 0.0) and buf.push(snap[0], 0.01) and buf.push(snap[1], 0.02)
    np.testing.assert_allclose(buf.times, [0, 1 / 30, 2 / 30])
    assert not buf.push(snap[1], 0.03)  # a duplicate
    buf.sample(buf.clock.offset + 1.5 / 30)  # shows between 1 and 2 (and drops 0's past)
    assert not buf.push(_walk_snapshot(0.5 / 30, 9), 0.04)  # before the one shown: too old
    assert buf.push(_walk_snapshot(1.5 / 30, 10), 0.05)  # inside the interval shown: kept
    for k in range(3, 8):
        buf.push(snap[k], 0.06)
    assert len(buf.times) == 4 and buf.times[-1] == pytest.approx(7 / 30)


def test_tracked_valid_and_morph() -> None:
    pos = np.array([[0.0, 1.6, 0.0], [-0.3, 1.0, 0.2], [0.3, 1.0, 0.2]])
    ident = np.tile([0.0, 0.0, 0.0, 1.0], (3, 1))
    buf = SnapshotBuffer(delay=0.0, interpolation="linear")
    a = Snapshot.tracked(0.0, pos, ident, [True, True, True], morph=[0.0, 1.0])
    b = Snapshot.tracked(0.1, pos + 0.1, ident, [True, False, True], morph=[1.0, 0.0],
                         sequence=1)  # fmt: skip
    buf.push(a, 0.0)
    buf.push(b, 0.0)
    out = buf.sample(0.05)
    assert out is not None and out.mode == "tracked"
    np.testing.assert_array_equal(out.valid, [True, True, True])  # the older neighbour's
    np.testing.assert_allclose(out.positions[0], pos[0] + 0.05)
    np.testing.assert_allclose(out.positions[1], pos[1])  # lost at b: held at a
    np.testing.assert_allclose(out.morph, [0.5, 0.5])
    out = buf.sample(0.12)
    assert out is not None and buf.kind == "extrapolate"
    np.testing.assert_array_equal(out.valid, [True, False, True])  # the newest's


def test_empty_and_render_time_monotonic() -> None:
    buf = SnapshotBuffer()
    assert buf.sample(1.0) is None and buf.kind == "empty"
    buf.push(_walk_snapshot(0.0, 0), 5.0)
    first = buf.sample(5.5)
    back = buf.sample(5.2)
    assert first is not None and back is not None and back.time == first.time


def test_swing_is_the_newest_lifted_off_by_the_render_time() -> None:
    """Snapshots every 1/30 s, every one 50 ms late; a left step lifts off at 0.09 s, between
    the snapshots at 0.0667 s (none) and 0.1 s (which carries it): the sample carries no step
    before 0.09 s and the step from then on, learnt from the next snapshot; a stream that
    sends no swing gives None; before the first snapshot, a step of its is none yet."""
    still = np.tile([0.0, 0, 0, 1], (3, 1))
    step = Swing(0, 0.09, 0.4)
    buf, plain = SnapshotBuffer(delay=0.0), SnapshotBuffer(delay=0.0)
    for k in range(8):
        t = k / 30
        buf.push(Snapshot.tracked(t, np.zeros((3, 3)), still,
                                  swing=step if t >= 0.09 else STANDING), t + 0.05)  # fmt: skip
        plain.push(Snapshot.tracked(t, np.zeros((3, 3)), still), t + 0.05)
    for r, want in ((0.07, STANDING), (0.0899, STANDING), (0.09, step), (0.095, step),
                    (0.2, step)):  # fmt: skip
        got = buf.sample(r + 0.05)
        assert got is not None and got.time == pytest.approx(r) and got.swing == want, r
        shown = plain.sample(r + 0.05)
        assert shown is not None and shown.swing is None
    early = SnapshotBuffer(delay=0.0)
    early.push(Snapshot.tracked(1.0, np.zeros((3, 3)), still, swing=Swing(1, 0.95, 0.4)), 1.05)
    early.push(Snapshot.tracked(1.1, np.zeros((3, 3)), still, swing=Swing(1, 0.95, 0.4)), 1.15)
    got = early.sample(0.9 + 0.05)  # 0.9 s: before the first snapshot and its step
    assert got is not None and early.kind == "early" and got.swing == STANDING


def test_bad_input() -> None:
    buf = SnapshotBuffer()
    with pytest.raises(ValidationError, match="snapshot"):
        buf.push("x", 0.0)  # type: ignore[arg-type]
    buf.push(_walk_snapshot(0.0, 0), 0.0)
    with pytest.raises(ValidationError, match="mode"):
        buf.push(Snapshot.tracked(0.1, np.zeros((3, 3)), np.tile([0, 0, 0, 1.0], (3, 1))), 0.1)
    with pytest.raises(ValidationError, match="rotations"):
        buf.push(Snapshot.full(0.2, [0, 0, 0], np.tile([0, 0, 0, 1.0], (5, 1))), 0.2)
    with pytest.raises(ValidationError, match="arrival"):
        buf.push(_walk_snapshot(0.3, 3), -1.0)
    with pytest.raises(ValidationError, match="local_time"):
        buf.sample(float("nan"))
    for kwargs, word in (({"delay": -1}, "delay"), ({"capacity": 1}, "capacity"),
                         ({"recovery": "a"}, "recovery"), ({"clock": 3}, "clock"),
                         ({"max_extrapolation": float("inf")}, "max_extrapolation")):  # fmt: skip
        with pytest.raises(ValidationError, match=word):
            SnapshotBuffer(**kwargs)  # type: ignore[arg-type]
    with pytest.raises(ValidationError, match="interpolation"):
        SnapshotBuffer(interpolation="cubic")  # type: ignore[arg-type]
    with pytest.raises(ValidationError, match="times"):
        interpolate([0.0, 0.0], np.zeros((2, 1, 3)), np.tile([0, 0, 0, 1.0], (2, 1, 1)), [0.0])
    with pytest.raises(ValidationError, match="positions"):
        interpolate([0.0, 1.0], np.zeros((3, 1, 3)), np.tile([0, 0, 0, 1.0], (2, 1, 1)), [0.0])


def test_jerk_by_hand() -> None:
    t = np.arange(6) * 0.1
    x = np.zeros((6, 1, 3))
    x[:, 0, 0] = t**3  # third difference of t^3 is 6 dt^3: jerk 6
    assert jerk(x, t) == pytest.approx(6.0)


# --- the issue's figures ---------------------------------------------------------------------


def _capture(name: str):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # Boxing_Toes declares one frame fewer than it has
        data, _ = read_bvh_in_meters(TEST_DATA / "bvh" / name)
    times = np.arange(data.frame_count) * data.frame_time
    return data.skeleton, sample(data.clip, data.skeleton, times), times


ISSUE = Channel(latency=0.05, jitter=0.03, loss=0.05)


@pytest.mark.parametrize("name", ["cmu_131_01_start_walk_stop.bvh", "Boxing_Toes.bvh"])
def test_full_mode_done_when(name: str) -> None:
    """5% loss, 30 ms jitter: within 2 cm MPJPE and a jitter ratio of at most 1.5, with and
    without the codec (default precision); the naive receiver (newest snapshot, no delay) is
    worse on both figures."""
    skeleton, pose, times = _capture(name)
    plain = evaluate_playback(skeleton, pose, times, channel=ISSUE, codec=False,
                              rng=np.random.default_rng(0))  # fmt: skip
    assert plain.mpjpe_cm < 2.0 and plain.jitter_ratio <= 1.5
    assert 0.02 < plain.lost_share < 0.08 and plain.reordered_share > 0.03
    assert plain.naive_mpjpe_cm > 3 * plain.mpjpe_cm
    assert plain.naive_jitter_ratio > 3 * plain.jitter_ratio
    coded = evaluate_playback(skeleton, pose, times, channel=ISSUE, rng=np.random.default_rng(0))
    assert coded.mpjpe_cm < 2.0 and coded.jitter_ratio <= 1.5
    assert coded.mpjpe_cm > plain.mpjpe_cm  # quantisation shows


def test_linear_interpolation_is_not_enough() -> None:
    """Why the default is a spline: lerp / slerp at 30 Hz in, 90 Hz out doubles a walk's jerk
    through the codec."""
    skeleton, pose, times = _capture("cmu_131_01_start_walk_stop.bvh")
    linear = evaluate_playback(skeleton, pose, times, channel=ISSUE,
                               buffer=SnapshotBuffer(interpolation="linear"),
                               rng=np.random.default_rng(0))  # fmt: skip
    assert linear.mpjpe_cm < 2.0 and linear.jitter_ratio > 1.5


@pytest.mark.parametrize("name", ["cmu_131_01_start_walk_stop.bvh", "cmu_01_01_forward_jumps.bvh"])
def test_tracked_mode_done_when(name: str) -> None:
    """The devices and the sender's footsteps through the codec and the buffer, LiveAvatar on
    each side: the receiver's avatar against the sender's (measured 0.22 and 0.25 cm; the
    jumps were 3.25 cm when each side planned its own steps)."""
    skeleton, pose, times = _capture(name)
    got = evaluate_playback(skeleton, pose, times, mode="tracked", channel=ISSUE,
                            rng=np.random.default_rng(1))  # fmt: skip
    assert got.mpjpe_cm < 2.0 and got.jitter_ratio <= 1.5
    assert got.naive_mpjpe_cm > 3 * got.mpjpe_cm


def test_play_pushes_on_arrival_and_renders_delay_behind() -> None:
    """Every packet 50 ms late: the clock estimate is exactly 50 ms from the first, and each
    frame renders ``local - 0.05 - delay``: before the first snapshot (held), then between
    snapshots."""
    times, roots, rot = _stream(count=12)
    snaps = [Snapshot.full(float(t), roots[k], rot[k], sequence=k) for k, t in enumerate(times)]
    local = 0.05 + np.arange(0.0, 0.3, 1 / 90)
    shown = play(SnapshotBuffer(delay=0.04), snaps, times + 0.05, local)
    np.testing.assert_allclose(shown.offsets, 0.05, atol=1e-12)
    expected = local - 0.05 - 0.04
    np.testing.assert_allclose(shown.render, expected, atol=1e-12)
    assert shown.positions.shape == (local.size, 1, 3) and shown.rotations.shape == (
        local.size, J, 4)  # fmt: skip
    assert set(shown.kinds[expected < 0].tolist()) == {"early"}
    assert set(shown.kinds[expected >= 0].tolist()) == {"interpolate"}


def test_score_a_root_shift_is_its_length_everywhere() -> None:
    """A receiver that shows the sender's states with the root 1 cm off: every scored joint
    is 1 cm off in model space, the end sites left out, and the jitter is the truth's."""
    skeleton, pose, times = _capture("cmu_131_01_start_walk_stop.bvh")
    positions, rotations, valid = sender_states(skeleton, pose, times, "full")
    assert positions.shape == (times.size, 1, 3) and valid.all()
    at = times[100:160]  # capture frames: Catmull-Rom passes through them
    shifted = positions[100:160] + np.array([0.0, 0.0, 0.01])
    stream = SenderStream(skeleton, pose, "full", times, positions, rotations)
    err, ratio = score(stream, at, shifted, rotations[100:160])
    ends = sum(n.endswith("_End") for n in skeleton.names)
    assert ends > 0 and err.shape == (60, len(skeleton) - ends)
    np.testing.assert_allclose(err, 0.01, atol=1e-9)
    assert ratio == pytest.approx(1.0, abs=1e-6)


def test_evaluate_rejects() -> None:
    skeleton, pose, times = _capture("cmu_131_01_start_walk_stop.bvh")
    with pytest.raises(ValidationError, match="pose"):
        evaluate_playback(skeleton, pose[:10], times)
    with pytest.raises(ValidationError, match="mode"):
        evaluate_playback(skeleton, pose, times, mode="both")  # type: ignore[arg-type]
    with pytest.raises(ValidationError, match="drift"):
        evaluate_playback(skeleton, pose, times, drift=0.5)


def test_render_time_is_local_minus_offset_minus_delay() -> None:
    buf = SnapshotBuffer(delay=0.08)
    for k in range(10):
        buf.push(_walk_snapshot(500.0 + k / 30, k), 20.0 + k / 30 + 0.04)  # offset -480 + 40 ms
    out = buf.sample(20.2)
    assert out is not None
    assert out.time == pytest.approx(20.2 - (20.04 - 500.0) - 0.08)
    buf.reset()
    assert buf.sample(20.3) is None and buf.mode is None and buf.clock.offset is None
    assert buf.push(_walk_snapshot(0.0, 0), 21.0)  # a restarted sender is taken again


@pytest.mark.parametrize("seed", range(4))
def test_tracked_stream_with_dropouts_stays_finite(seed: int) -> None:
    """Devices that drop out, packets lost, late, reordered and duplicated: every sample is a
    valid snapshot (finite, unit quaternions) and its render time never goes back."""
    rng = np.random.default_rng(seed)
    send = np.arange(0.0, 4.0, 1 / 30)
    d = transmit(send, Channel(latency=0.03, jitter=0.05, loss=0.2, burst=3.0), rng=rng)
    order = d.order
    order = np.concatenate([order, order[rng.integers(0, order.size, 20)]])  # duplicates
    arrival = np.sort(np.concatenate([d.arrival[d.order], d.arrival[order[-20:]] + 0.01]))
    buf = SnapshotBuffer(interpolation=("b-spline", "catmull-rom", "linear", "b-spline")[seed])
    last, i = -np.inf, 0
    for now in np.arange(0.0, 4.5, 1 / 90):
        while i < order.size and arrival[i] <= now:
            k = int(order[i])
            valid = rng.random(3) > 0.3
            pos = np.array([[0.0, 1.6, 0.0], [-0.3, 1.0, 0.2], [0.3, 1.0, 0.2]]) + send[k]
            rot = Rotation.from_rotvec(rng.normal(0, 0.5, (3, 3))).as_quat()
            buf.push(Snapshot.tracked(float(send[k]), pos, rot, valid, sequence=k),
                     float(arrival[i]))  # fmt: skip
            i += 1
        out = buf.sample(float(now))
        if out is None:
            continue
        assert np.all(np.isfinite(out.positions)) and np.all(np.isfinite(out.rotations))
        np.testing.assert_allclose(np.linalg.norm(out.rotations, axis=-1), 1.0, atol=1e-9)
        assert out.time >= last
        last = out.time


def test_evaluate_any_sender_clock_and_degenerate_runs() -> None:
    """A capture whose clock starts past the codec's 17-minute timestamp wrap scores as one
    starting at 0; every packet lost, or a capture shorter than the warm-up, is an error."""
    skeleton, pose, times = _capture("cmu_131_01_start_walk_stop.bvh")
    base = evaluate_playback(skeleton, pose[:400], times[:400], rng=np.random.default_rng(3))
    late = evaluate_playback(skeleton, pose[:400], times[:400] + 5000.0,
                             rng=np.random.default_rng(3))  # fmt: skip
    assert late.mpjpe_cm == pytest.approx(base.mpjpe_cm, rel=0.05)
    assert late.jitter_ratio == pytest.approx(base.jitter_ratio, rel=0.1)
    with pytest.raises(ValidationError, match="lost"):
        evaluate_playback(skeleton, pose[:100], times[:100],
                          channel=Channel(loss=0.999999, burst=1e7))  # fmt: skip
    with pytest.raises(ValidationError, match="warmup"):
        evaluate_playback(skeleton, pose[:60], times[:60])
