"""How well a receiver shows a remote user: the sender's truth against the receiver's pose.

:func:`evaluate_playback` plays a captured motion (a skeleton and its local poses over time)
through the whole path of one remote avatar, as a game would:

1. the sender samples its state at ``send_rate`` (30 Hz) on its own clock: in ``"full"`` mode
   the root position and every joint's local rotation (the capture interpolated through
   its frames, Catmull-Rom), in ``"tracked"`` mode the headset and controllers
   (:func:`armatura.vr.simulate.trace_from_motion` with the default
   :class:`~armatura.vr.simulate.DeviceOffsets`, interpolated) and the footstep its own
   :class:`~armatura.vr.live.LiveAvatar` was taking (:func:`sender_swings`: the sender's
   avatar solved at the capture's frames);
2. with ``codec=True`` each :class:`~armatura.net.snapshot.Snapshot` is encoded and decoded
   (:class:`~armatura.net.codec.Encoder` / :class:`~armatura.net.codec.Decoder`, keyframes:
   there is no return path for acks), so the figures include quantisation and millisecond
   timestamps;
3. :func:`~armatura.net.channel.transmit` drops and delays the packets (seeded); the receiver's
   clock reads ``offset + (1 + drift) t`` at sender time ``t``;
4. the receiver renders at ``render_rate`` (90 Hz) on its clock: it pushes every packet that
   has arrived into a :class:`~armatura.net.playback.SnapshotBuffer`, samples it, and (tracked)
   runs :class:`~armatura.vr.live.LiveAvatar` on the devices it got, its legs taking the
   sender's steps;
5. the truth at the same render times ``r_k`` (the sender's instants the receiver shows): the
   capture interpolated at ``r_k`` (full), or LiveAvatar on the true devices at ``r_k``
   taking the sender's steps (tracked: the sender's avatar at the instants the receiver
   shows, its footsteps decided at the sender's own frames).

Figures, over the frames after ``warmup`` seconds of the receiver's first packet whose render
time lies within the capture, joints without the ``*_End`` leaves (as
:mod:`armatura.vr.evaluate`):

- **MPJPE** (cm): mean over frames and joints of ``|x_received - x_truth|`` in model space, at
  the render time: the playback delay (and the least latency) is excluded by construction.
- **Jitter ratio**: :func:`jerk` of the received joints over that of the truth at the same
  render times (the definition of :mod:`armatura.vr.evaluate`); 1 is as smooth as the truth.
- **Naive**: a receiver that shows the newest snapshot it has received (by sender time), no
  delay, no interpolation, scored against the truth at its own render time
  ``local - offset`` (the clock estimate, no delay).
- The share of lost packets, of packets arriving after a later-sent one, and of the frames the
  buffer interpolated, extrapolated and held.

Its steps serve any receiver's timeline (``armatura net simulate`` plays back the streams a
real relay delivered): :func:`sender_states` and :func:`sender_swings` (what the sender
samples), :func:`play` (the receiver's push-and-sample loop) and :func:`score` (MPJPE and
jitter against the truth).

Swings travel as arrays ``(K, 3)``: the foot (-2: none sent, the receiver plans its own
steps; -1: none; 0 left, 1 right), the lift-off time and the duration (s).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from armatura._checks import Float, as_float, positive
from armatura.errors import ValidationError
from armatura.net.channel import Channel, transmit
from armatura.net.codec import TIME_WRAP, Decoder, Encoder, Precision
from armatura.net.interpolation import Interpolation, interpolate
from armatura.net.playback import SnapshotBuffer
from armatura.net.snapshot import Mode, Snapshot
from armatura.skeleton import Pose, Skeleton, local_to_model
from armatura.vr.evaluate import jerk
from armatura.vr.live import LiveAvatar
from armatura.vr.locomotion_steps import Swing
from armatura.vr.rig import rig_from_skeleton
from armatura.vr.simulate import DeviceOffsets, trace_from_motion

__all__ = [
    "PlaybackFigures",
    "Played",
    "SenderStream",
    "evaluate_playback",
    "jerk",
    "play",
    "score",
    "sender_states",
    "sender_swings",
    "swing_at",
]

CAPTURE: Interpolation = "catmull-rom"
"""How the capture is sampled between its frames (sender and truth): through every frame."""


@dataclass(frozen=True, slots=True)
class PlaybackFigures:
    """What :func:`evaluate_playback` measured (module docstring). Lengths in cm, shares in
    [0, 1]."""

    mode: Mode
    frames: int
    mpjpe_cm: float
    jitter_ratio: float
    max_error_cm: float
    naive_mpjpe_cm: float
    naive_jitter_ratio: float
    lost_share: float
    reordered_share: float
    interpolated_share: float
    extrapolated_share: float
    held_share: float
    offset_error_ms: float

    def as_row(self) -> str:
        """One line: the figures that say the most."""
        return (
            f"{self.mode:7s} MPJPE {self.mpjpe_cm:5.2f} cm  jitter {self.jitter_ratio:4.2f}  "
            f"naive {self.naive_mpjpe_cm:5.2f} cm / {self.naive_jitter_ratio:5.2f}  "
            f"lost {100 * self.lost_share:4.1f}%  "
            f"extrapolated {100 * self.extrapolated_share:4.1f}%  "
            f"held {100 * self.held_share:4.1f}%"
        )


def sender_states(
    skeleton: Skeleton, pose: Pose, times: Float, mode: Mode
) -> tuple[Float, Float, NDArray[np.bool_]]:
    """The sender's state at each frame of the capture ``pose (T,)`` at ``times (T,)``:
    ``(positions, rotations, valid)``, in ``"full"`` mode the root position ``(T, 1, 3)`` and
    every joint's local rotation ``(T, J, 4)`` (all valid), in ``"tracked"`` mode the headset
    and controllers (:func:`~armatura.vr.simulate.trace_from_motion` with the default
    :class:`~armatura.vr.simulate.DeviceOffsets`)."""
    if mode == "full":
        valid = np.ones(pose.rotation.shape[:2], dtype=bool)
        return pose.translation[:, :1].copy(), pose.rotation.copy(), valid
    trace = trace_from_motion(skeleton, local_to_model(skeleton, pose), times,
                              offsets=DeviceOffsets())  # fmt: skip
    return trace.positions, trace.rotations, trace.valid


def sender_swings(
    skeleton: Skeleton, times: Float, positions: Float, rotations: Float, valid: NDArray[np.bool_]
) -> Float:
    """The footstep ``(T, 3)`` (module docstring) the sender's
    :class:`~armatura.vr.live.LiveAvatar` (on ``skeleton``'s rig, the default
    :class:`~armatura.vr.simulate.DeviceOffsets`) is taking after each frame of its devices
    ``positions (T, 3, 3)``, ``rotations (T, 3, 4)``, ``valid (T, 3)`` at ``times (T,)``."""
    avatar = LiveAvatar(rig_from_skeleton(skeleton), offsets=DeviceOffsets())
    out = np.empty((times.size, 3))
    for k, (t, p, q, v) in enumerate(zip(times.tolist(), positions, rotations, valid,
                                         strict=True)):  # fmt: skip
        avatar.update(t, p, q, v)
        out[k] = avatar.swing
    return out


def swing_at(times: Float, swings: Float, at: Float) -> Float:
    """The swings ``(K, 3)`` a sender whose frames at ``times (T,)`` took ``swings (T, 3)``
    reports at ``at (K,)``: its last frame's at or before each (none before its first)."""
    k = np.searchsorted(times, at + 1e-9, side="right") - 1
    out = swings[np.maximum(k, 0)].copy()
    out[k < 0] = (-1.0, 0.0, 0.0)
    return out


def _swing(row: Float) -> Swing | None:
    foot = int(row[0])
    return None if foot < -1 else Swing(foot, float(row[1]), float(row[2]))


@dataclass(frozen=True, slots=True)
class SenderStream:
    """What a sender streams, the truth a receiver is scored against: the capture's
    ``skeleton`` and local ``pose`` in ``mode``, and the sender's states at the capture's
    ``times (T,)``: ``positions (T, P, 3)``, ``rotations (T, R, 4)`` (:func:`sender_states`)
    and, tracked, ``swings (T, 3)`` (:func:`sender_swings`; None: none sent)."""

    skeleton: Skeleton
    pose: Pose
    mode: Mode
    times: Float
    positions: Float
    rotations: Float
    swings: Float | None = None


def _joints(
    stream: SenderStream,
    times: Float,
    positions: Float,
    rotations: Float,
    swings: Float | None = None,
) -> tuple[Float, NDArray[np.bool_]]:
    """Model-space joint positions ``(K, J, 3)`` of received (or true) states of ``stream``'s
    avatar at ``times``, and which of those joints are scored (not the ``*_End`` leaves);
    tracked: the legs take the ``swings (K, 3)`` (default: their own steps)."""
    skeleton, pose = stream.skeleton, stream.pose
    if stream.mode == "full":
        shape = (times.size, *pose.translation.shape[1:])
        translation = np.broadcast_to(pose.translation[:1], shape).copy()
        translation[:, 0] = positions[:, 0]
        scale = np.broadcast_to(pose.scale[:1], translation.shape)
        model, names = local_to_model(skeleton, Pose(translation, rotations, scale)), skeleton.names
    else:
        rig = rig_from_skeleton(skeleton)
        avatar = LiveAvatar(rig, offsets=DeviceOffsets())
        valid = np.ones(3, dtype=bool)
        steps = [None] * times.size if swings is None else [_swing(w) for w in swings]
        frames = [avatar.update(t, p, q, valid, swing=w) for t, p, q, w
                  in zip(times, positions, rotations, steps, strict=True)]  # fmt: skip
        live = Pose(np.stack([f.translation for f in frames]),
                    np.stack([f.rotation for f in frames]),
                    np.stack([f.scale for f in frames]))  # fmt: skip
        model, names = local_to_model(avatar.skeleton, live), avatar.skeleton.names
    return model[..., :3, 3], np.array([not n.endswith("_End") for n in names])


@dataclass(frozen=True, slots=True)
class Played:
    """What :func:`play` showed, one row per render frame: ``positions (K, P, 3)``,
    ``rotations (K, R, 4)``, the render time ``render (K,)`` (sender's clock, s), what the
    buffer did ``kinds (K,)``, its clock estimate ``offsets (K,)`` (s) after that frame's
    pushes, and the swings ``(K, 3)`` (module docstring)."""

    positions: Float
    rotations: Float
    render: Float
    kinds: NDArray[np.str_]
    offsets: Float
    swings: Float


def play(
    buffer: SnapshotBuffer, snapshots: Sequence[Snapshot], arrivals: Float, local: Float
) -> Played:
    """A receiver's loop: at each render time ``local (K,)`` (its clock, s) push every
    snapshot that has arrived by then (``snapshots[i]`` at ``arrivals[i]``, non-decreasing)
    into ``buffer``, then sample it. ``local[0]`` must not be before ``arrivals[0]``."""
    positions, rotations, render, kinds, offsets = [], [], [], [], []
    swings: list[tuple[float, float, float]] = []
    k = 0
    for now in local.tolist():
        while k < len(snapshots) and arrivals[k] <= now:
            buffer.push(snapshots[k], float(arrivals[k]))
            k += 1
        out = buffer.sample(now)
        if out is None:  # not reached for a fresh buffer: the first packet has arrived
            raise ValidationError("buffer: expected a fresh SnapshotBuffer")
        positions.append(out.positions)
        rotations.append(out.rotations)
        render.append(out.time)
        kinds.append(buffer.kind)
        offsets.append(float(buffer.clock.offset or 0.0))
        w = out.swing
        swings.append((-2.0, 0.0, 0.0) if w is None else (float(w.foot), float(w.start),
                                                            float(w.duration)))  # fmt: skip
    return Played(np.stack(positions), np.stack(rotations), np.asarray(render),
                  np.asarray(kinds), np.asarray(offsets),
                  np.asarray(swings, dtype=np.float64).reshape(-1, 3))  # fmt: skip


def score(
    stream: SenderStream,
    at: Float,
    shown_positions: Float,
    shown_rotations: Float,
    *,
    stamps: Float | None = None,
    shown_swings: Float | None = None,
) -> tuple[Float, float]:
    """A receiver that showed ``shown_positions (K, P, 3)``, ``shown_rotations (K, R, 4)`` at
    the sender's instants ``at (K,)``, against the truth: ``stream``'s states interpolated at
    ``at`` (:data:`CAPTURE`; its swings, tracked, taken at ``at``). Returns the model-space
    joint errors ``(K, J)`` (m, the ``*_End`` leaves left out) and the jitter ratio
    (:func:`jerk` over ``at``, the received over the truth's). ``stamps`` (default ``at``):
    the strictly increasing times the tracked solver is run at; ``shown_swings (K, 3)`` the
    receiver's (default: either plans its own steps)."""
    when = at if stamps is None else stamps
    t = stream.times
    truth_states = interpolate(t, stream.positions, stream.rotations, at, interpolation=CAPTURE)
    truth_swings = None if stream.swings is None else swing_at(t, stream.swings, at)
    truth, joints = _joints(stream, when, *truth_states, truth_swings)
    got, _ = _joints(stream, when, shown_positions, shown_rotations, shown_swings)
    err = np.linalg.norm(got - truth, axis=-1)[:, joints]
    base = jerk(truth[:, joints], at)
    return err, jerk(got[:, joints], at) / max(base, 1e-12)


def evaluate_playback(
    skeleton: Skeleton,
    pose: Pose,
    times: Float,
    *,
    mode: Mode = "full",
    channel: Channel | None = None,
    send_rate: float = 30.0,
    render_rate: float = 90.0,
    buffer: SnapshotBuffer | None = None,
    offset: float = 4321.5,
    drift: float = 50e-6,
    warmup: float = 1.0,
    codec: bool = True,
    precision: Precision | None = None,
    rng: np.random.Generator | None = None,
) -> PlaybackFigures:
    """Send the capture ``pose (T, J, .)`` (local, meters) at ``times (T,)`` of ``skeleton``
    through ``channel`` (default: 50 ms latency, 30 ms jitter, 5% loss) and score the receiver
    (module docstring). ``buffer`` is a fresh :class:`SnapshotBuffer` with the receiver's
    settings (default: the defaults); ``offset`` (s) and ``drift`` (s/s) its clock."""
    t = as_float(times, "times").reshape(-1)
    if not isinstance(pose, Pose) or pose.shape != (t.size,) or pose.joint_count != len(skeleton):
        raise ValidationError(
            f"pose: expected a Pose of shape ({t.size},) over {len(skeleton)} joints (one per "
            f"time), got {getattr(pose, 'shape', type(pose).__name__)}"
        )
    if t.size < 2 or not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
        raise ValidationError("times: expected at least 2 finite, strictly increasing seconds")
    if mode not in ("full", "tracked"):
        raise ValidationError(f"mode: expected 'full' or 'tracked', got {mode!r}")
    send_rate = positive(send_rate, "send_rate")
    render_rate = positive(render_rate, "render_rate")
    warmup = positive(warmup, "warmup", zero=True)
    channel = Channel(latency=0.05, jitter=0.03, loss=0.05) if channel is None else channel
    buffer = SnapshotBuffer() if buffer is None else buffer
    rng = np.random.default_rng(0) if rng is None else rng
    if not math.isfinite(offset) or not math.isfinite(drift) or abs(drift) >= 0.01:
        raise ValidationError(
            f"offset, drift: expected finite seconds and |drift| < 0.01, got {offset}, {drift}"
        )

    positions, rotations, valid = sender_states(skeleton, pose, t, mode)
    swings = sender_swings(skeleton, t, positions, rotations, valid) if mode == "tracked" else None
    sent = np.arange(t[0], t[-1], 1.0 / send_rate)
    sent_p, sent_q = interpolate(t, positions, rotations, sent, interpolation=CAPTURE)
    sent_w = [None] * sent.size if swings is None else [_swing(w) for w in
                                                         swing_at(t, swings, sent)]  # fmt: skip
    snaps = [Snapshot(mode, float(s), p, q, sequence=k, swing=w) for k, (s, p, q, w)
             in enumerate(zip(sent, sent_p, sent_q, sent_w, strict=True))]  # fmt: skip
    delivery = transmit(sent, channel, rng=rng)
    order = delivery.order
    if order.size == 0:
        raise ValidationError(f"channel: every one of the {sent.size} packets was lost")
    local_arrival = offset + (1.0 + drift) * delivery.arrival[order]
    received = [snaps[i] for i in order.tolist()]
    encoder = Encoder(precision)
    if codec:  # decoded in arrival order, as they come in
        packets, decoder = [encoder.encode(s) for s in snaps], Decoder()
        wrap = TIME_WRAP / 1000.0  # the wire's timestamps wrap (s)
        for j, i in enumerate(order.tolist()):
            snap = decoder.decode(packets[i])
            if abs(snap.time - snaps[i].time) > 1.0:  # the wire's 2**20 ms wrap: sender's frame
                wraps = round((snaps[i].time - snap.time) / wrap) * wrap
                snap = dataclasses.replace(snap, time=snap.time + wraps)
            received[j] = snap

    first = float(local_arrival[0])
    local = first + np.arange(0.0, (t[-1] - t[0]) + 1.0, 1.0 / render_rate)
    shown = play(buffer, received, local_arrival, local)
    # the naive receiver: the newest snapshot (by sender time) received by each frame, i.e.
    # the last arrival that was later than every one before it
    got_time = np.array([s.time for s in received])
    later = np.concatenate([[True], got_time[1:] > np.maximum.accumulate(got_time)[:-1]])
    newest = np.maximum.accumulate(np.where(later, np.arange(got_time.size), 0))[
        np.searchsorted(local_arrival, local, side="right") - 1
    ]
    naive_p = np.stack([s.positions for s in received])[newest]
    naive_q = np.stack([s.rotations for s in received])[newest]
    naive_w = np.array([(-2.0, 0.0, 0.0) if s.swing is None else s.swing
                        for s in received])[newest]  # fmt: skip
    r = shown.render
    nr = local - shown.offsets
    keep = (local >= first + warmup) & (r >= t[0]) & (r <= t[-1])
    if keep.sum() < 4:
        raise ValidationError(
            f"times: expected a capture longer than the warmup ({warmup} s) and the delay, got "
            f"{t[-1] - t[0]:.3f} s ({int(keep.sum())} frames to score)"
        )
    nkeep = keep & (nr <= t[-1])
    stream = SenderStream(skeleton, pose, mode, t, positions, rotations, swings)
    err, ratio = score(stream, r[keep], shown.positions[keep], shown.rotations[keep],
                       shown_swings=None if swings is None else shown.swings[keep])  # fmt: skip
    nerr, nratio = score(stream, nr[nkeep], naive_p[nkeep], naive_q[nkeep],
                         shown_swings=None if swings is None else naive_w[nkeep])  # fmt: skip
    kind = shown.kinds[keep]
    latency_offset = offset + channel.latency  # the estimate's target at t = 0
    true_offset = latency_offset + drift * (float(local[-1]) - offset) / (1.0 + drift)
    return PlaybackFigures(
        mode=mode,
        frames=int(keep.sum()),
        mpjpe_cm=100.0 * float(err.mean()),
        jitter_ratio=ratio,
        max_error_cm=100.0 * float(err.max()),
        naive_mpjpe_cm=100.0 * float(nerr.mean()),
        naive_jitter_ratio=nratio,
        lost_share=float(delivery.lost.mean()),
        reordered_share=float(np.mean(np.diff(order) < 0)) if order.size > 1 else 0.0,
        interpolated_share=float(np.mean(kind == "interpolate")),
        extrapolated_share=float(np.mean(kind == "extrapolate")),
        held_share=float(np.mean(kind == "hold")),
        offset_error_ms=1000.0 * (float(buffer.clock.offset or 0.0) - true_offset),
    )
