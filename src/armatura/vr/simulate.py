"""Simulated VR tracking: the headset and controller samples a motion-capture take would give.

:func:`trace_from_motion` takes model-space joint matrices ``(T, J, 4, 4)`` in meters (for
example ``local_to_model(skeleton, sample(clip, skeleton, times))`` of a BVH read with
``scale=CMU_TO_METERS``) and places three devices on the body:

- **headset**: at :attr:`DeviceOffsets.head` in the head joint's frame. The default
  ``(0, 0.06, 0.09)`` puts it 9 cm in front of and 6 cm above the head joint along the head's
  forward (+Z) and up (+Y) axes, where an HMD sits on the face.
- **controllers**: at :attr:`DeviceOffsets.hand` in the left wrist joint's frame, mirrored in
  X for the right wrist. The default ``(-0.03, -0.07, 0)`` is the grip held in the fist: 7 cm
  down the hand and 3 cm toward the palm, for a rest pose with identity joint frames, arms
  hanging and palms toward the body (CMU BVH and :func:`armatura.motion.humanoid
  .humanoid_skeleton`). For another rest pose, pass offsets in its wrist frame.
- **orientation**: the joint's world rotation times a fixed offset rotation
  (:attr:`DeviceOffsets.head_rotation`, :attr:`DeviceOffsets.hand_rotation`; identity by
  default; the right hand's is the mirror ``(x, -y, -z, w)`` of the left's).

The avatar solver must undo the same offsets to recover the joints from the devices
(``joint = device * inverse(offset)``); :class:`DeviceOffsets` is the shared description.

Real trackers are then imitated, in this order: **latency** (the trace at time ``t`` shows the
pose at ``t - latency``, interpolated; before the first frame the first pose is held),
Gaussian position **noise** (std ``noise`` m per axis) and rotation noise (a world-frame
rotation vector with std ``rotation_noise`` rad per axis), and **dropout** of the controllers
(the headset stays valid): each controller loses ``round(dropout * T)`` of its ``T`` frames,
in bursts of mean length ``burst`` seconds. The bursts are a uniformly random composition of
the dropped frames, placed at uniformly random gaps, so the dropped share is exact to a frame
and the mean burst length is ``burst`` to within rounding. Dropped samples are NaN and invalid.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from armatura._checks import Float, as_float
from armatura.errors import ValidationError
from armatura.math import quat
from armatura.skeleton.skeleton import Skeleton
from armatura.vr.trace import DEVICES, Trace, evaluate

__all__ = ["ROLE_NAMES", "DeviceOffsets", "find_joint", "head_and_hands", "trace_from_motion"]

#: Joint names tried for each device, in order (compared case-insensitively, after any
#: ``namespace:`` prefix such as Mixamo's ``mixamorig:``).
ROLE_NAMES: dict[str, tuple[str, ...]] = {
    "head": ("Head",),
    "left": ("LeftWrist", "LeftHand", "hand_l", "l_hand", "Left_wrist"),
    "right": ("RightWrist", "RightHand", "hand_r", "r_hand", "Right_wrist"),
}
_MIRROR = np.array([-1.0, 1.0, 1.0])
_MIRROR_QUAT = np.array([1.0, -1.0, -1.0, 1.0])


def _vector(value: ArrayLike, name: str, size: int) -> Float:
    arr = as_float(value, name).copy()
    if arr.shape != (size,) or not np.all(np.isfinite(arr)):
        raise ValidationError(f"{name}: expected {size} finite numbers, got {arr.tolist()}")
    return arr


@dataclass(frozen=True, slots=True)
class DeviceOffsets:
    """Where the devices sit relative to the joints (see the module docstring).

    ``head`` and ``hand`` are positions in meters in the head and left-wrist joint frames;
    ``head_rotation`` and ``hand_rotation`` unit quaternions (x, y, z, w) applied in those
    frames. The right controller uses the X mirror of the left's.
    """

    head: Float = field(default_factory=lambda: np.array([0.0, 0.06, 0.09]))
    hand: Float = field(default_factory=lambda: np.array([-0.03, -0.07, 0.0]))
    head_rotation: Float = field(default_factory=lambda: quat.identity())
    hand_rotation: Float = field(default_factory=lambda: quat.identity())

    def __post_init__(self) -> None:
        for name, size in (("head", 3), ("hand", 3), ("head_rotation", 4), ("hand_rotation", 4)):
            arr = _vector(getattr(self, name), name, size)
            if size == 4:
                norm = float(np.linalg.norm(arr))
                if abs(norm - 1.0) > 1e-6:
                    raise ValidationError(f"{name}: expected a unit quaternion, got norm {norm!r}")
            object.__setattr__(self, name, arr)

    @classmethod
    def zero(cls) -> DeviceOffsets:
        """No offsets: the devices are the joints."""
        return cls(np.zeros(3), np.zeros(3))

    def positions(self) -> Float:
        """Local position offsets ``(3, 3)`` in device order (head, left, right)."""
        return np.stack([self.head, self.hand, self.hand * _MIRROR])

    def rotations(self) -> Float:
        """Local rotation offsets ``(3, 4)`` in device order (head, left, right)."""
        return np.stack([self.head_rotation, self.hand_rotation, self.hand_rotation * _MIRROR_QUAT])


def find_joint(skeleton: Skeleton, role: str) -> int:
    """The index of the joint that carries device ``role`` (``head``, ``left``, ``right``).

    Tries :data:`ROLE_NAMES` in order; ValidationError listing the skeleton's joints when none
    matches.
    """
    if role not in ROLE_NAMES:
        raise ValidationError(f"role: expected one of {', '.join(DEVICES)}, got {role!r}")
    bare = [name.rsplit(":", 1)[-1].lower() for name in skeleton.names]
    for candidate in ROLE_NAMES[role]:
        if candidate.lower() in bare:
            return bare.index(candidate.lower())
    raise ValidationError(
        f"{role}: expected a joint named {' or '.join(ROLE_NAMES[role])}, got none among the "
        f"skeleton's joints {', '.join(skeleton.names)}; name it with {role}="
    )


def head_and_hands(
    skeleton: Skeleton,
    *,
    head: str | None = None,
    left: str | None = None,
    right: str | None = None,
) -> tuple[int, int, int]:
    """Indices of the head, left wrist and right wrist joints: the given names, else
    :func:`find_joint`."""
    if not isinstance(skeleton, Skeleton):
        raise ValidationError(f"skeleton: expected a Skeleton, got {type(skeleton).__name__}")
    out = []
    for role, name in zip(DEVICES, (head, left, right), strict=True):
        if name is None:
            out.append(find_joint(skeleton, role))
        elif name in skeleton.names:
            out.append(skeleton.names.index(name))
        else:
            raise ValidationError(
                f"{role}: expected a joint of the skeleton, got {name!r} (joints: "
                f"{', '.join(skeleton.names)})"
            )
    return out[0], out[1], out[2]


def _check(
    value: float, name: str, low: float, high: float = np.inf, *, open_low: bool = False
) -> float:
    v = float(value)
    if not np.isfinite(v) or v < low or v > high or (open_low and v == low):
        bound = f"({low}, {high}]" if open_low else f"[{low}, {high}]"
        raise ValidationError(f"{name}: expected a number in {bound}, got {value!r}")
    return v


def _bursts(
    count: int, share: float, burst_frames: float, rng: np.random.Generator
) -> NDArray[np.bool_]:
    """A ``(count,)`` mask with ``round(share * count)`` True frames in random bursts."""
    dropped = round(share * count)
    if dropped == 0:
        return np.zeros(count, dtype=bool)
    kept = count - dropped
    n = min(max(1, round(dropped / max(burst_frames, 1.0))), dropped, kept + 1)
    cuts = (
        np.sort(rng.choice(dropped - 1, n - 1, replace=False) + 1) if n > 1 else np.array([], int)
    )
    lengths = np.diff(np.concatenate([[0], cuts, [dropped]]))
    extra = kept - (n - 1)  # valid frames beyond the one that must separate bursts
    bars = np.sort(rng.choice(extra + n, n, replace=False))
    gaps = np.diff(np.concatenate([[-1], bars, [extra + n]])) - 1
    gaps[1:-1] += 1
    runs = np.empty(2 * n + 1, dtype=np.int64)
    runs[0::2], runs[1::2] = gaps, lengths
    flags = np.zeros(2 * n + 1, dtype=bool)
    flags[1::2] = True
    return np.repeat(flags, runs)


def trace_from_motion(
    skeleton: Skeleton,
    world: ArrayLike,
    times: ArrayLike,
    *,
    head: str | None = None,
    left: str | None = None,
    right: str | None = None,
    offsets: DeviceOffsets | None = None,
    noise: float = 0.0,
    rotation_noise: float = 0.0,
    latency: float = 0.0,
    dropout: float = 0.0,
    burst: float = 0.3,
    rng: np.random.Generator | None = None,
) -> Trace:
    """The headset and controller trace of a motion (see the module docstring).

    ``world`` are model-space joint matrices ``(T, J, 4, 4)`` in meters at ``times (T,)``;
    ``head`` / ``left`` / ``right`` name the joints (default: :func:`find_joint`);
    ``offsets`` default to ``DeviceOffsets()``. ``rng`` drives noise and dropout (a fresh
    ``np.random.default_rng()`` when None).
    """
    joints = head_and_hands(skeleton, head=head, left=left, right=right)
    offsets = DeviceOffsets() if offsets is None else offsets
    if not isinstance(offsets, DeviceOffsets):
        raise ValidationError(f"offsets: expected DeviceOffsets, got {type(offsets).__name__}")
    m = as_float(world, "world", (4, 4))
    t = as_float(times, "times")
    if t.ndim != 1 or t.size == 0:
        raise ValidationError(f"times: expected a non-empty 1-D array, got shape {t.shape}")
    if m.shape != (t.size, len(skeleton), 4, 4):
        raise ValidationError(
            f"world: expected shape ({t.size}, {len(skeleton)}, 4, 4) (times, the skeleton's "
            f"joints), got {m.shape}"
        )
    noise = _check(noise, "noise", 0.0)
    rotation_noise = _check(rotation_noise, "rotation_noise", 0.0)
    latency = _check(latency, "latency", 0.0)
    dropout = _check(dropout, "dropout", 0.0, 1.0)
    burst = _check(burst, "burst", 0.0, open_low=True)
    rng = np.random.default_rng() if rng is None else rng
    if not isinstance(rng, np.random.Generator):
        raise ValidationError(f"rng: expected a numpy Generator, got {type(rng).__name__}")

    joint = m[:, list(joints)]  # (T, 3, 4, 4)
    basis = joint[..., :3, :3]
    basis = basis / np.linalg.norm(basis, axis=-2, keepdims=True)  # drop any joint scale
    joint_rotation = quat.from_matrix(basis)
    position = joint[..., :3, 3] + quat.rotate(joint_rotation, offsets.positions())
    rotation = quat.multiply(joint_rotation, offsets.rotations())
    # one hemisphere along time (from_matrix picks w >= 0 per frame)
    flips = np.einsum("tdi,tdi->td", rotation[1:], rotation[:-1]) < 0
    rotation[1:] *= np.cumprod(np.where(flips, -1.0, 1.0), axis=0)[..., None]
    trace = Trace(t, position, rotation, np.ones((t.size, 3), dtype=bool))
    if latency > 0.0:
        position, rotation, _ = evaluate(trace, t - latency)
    if noise > 0.0:
        position = position + rng.normal(0.0, noise, position.shape)
    if rotation_noise > 0.0:
        kick = quat.from_rotvec(rng.normal(0.0, rotation_noise, position.shape))
        rotation = quat.multiply(kick, rotation)
    valid = np.ones((t.size, 3), dtype=bool)
    if dropout > 0.0:
        frames = burst * trace.fps if t.size > 1 else 1.0
        for d in (1, 2):  # the controllers; the headset stays valid
            valid[:, d] = ~_bursts(t.size, dropout, frames, rng)
        position = np.where(valid[..., None], position, np.nan)
        rotation = np.where(valid[..., None], rotation, np.nan)
    return Trace(t, position, rotation, valid)
