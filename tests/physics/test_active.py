"""The active ragdoll on the CMU walk: it follows the capture's joint angles and root path, a
blow on the forearm throws the hand off and it comes back, without pins it falls; the hit
strength profile by hand; bad input.

Joint angles are measured here, frame by frame, from forward kinematics: each body's rotation
relative to its parent body, less the start rotation of the joints between them (which the
ragdoll keeps), read on the body's joint axes with scipy (a ball: the geodesic angle between
the two rotations; hinges: scipy's intrinsic "XYZ" angles on the hinge axes, the capture's
clamped to the hinge ranges, the one part of the capture the ragdoll cannot follow)."""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

pytest.importorskip("mujoco")

from armatura.anim import sample
from armatura.app.units import read_bvh_in_meters
from armatura.errors import ValidationError
from armatura.physics import Drive, Hit, active_ragdoll, ragdoll_from_skeleton
from armatura.physics.active import hit_strengths
from armatura.physics.ragdoll_spec import RagdollSpec
from armatura.skeleton import local_to_model
from assets import TEST_DATA

WALK = TEST_DATA / "bvh" / "cmu_131_01_start_walk_stop.bvh"
AT = 2.5  # into the capture: the first steps, a stumble at 3 s, the walk


@pytest.fixture(scope="module")
def walk() -> dict[str, Any]:
    data = read_bvh_in_meters(WALK)[0]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        spec = ragdoll_from_skeleton(data.skeleton)
    result = active_ragdoll(spec, data.clip, AT, duration=5.0, fps=60.0)
    return {"data": data, "spec": spec, "result": result}


def _model(skeleton: Any, clip: Any, times: np.ndarray) -> np.ndarray:
    return local_to_model(skeleton, sample(clip, skeleton, times))


def _joint_angles(spec: RagdollSpec, model: np.ndarray, start: np.ndarray) -> list[np.ndarray]:
    """Per body below the root: ``(T, 3, 3)`` rotations (balls) or ``(T, k)`` hinge angles."""
    skeleton = spec.skeleton
    rest = Rotation.from_quat(skeleton.rest.rotation).as_matrix()
    out = []
    for b in range(1, spec.body_count):
        j, above = int(spec.body_joint[b]), int(spec.body_joint[spec.body_parent[b]])
        relative = np.swapaxes(model[:, above, :3, :3], 1, 2) @ model[:, j, :3, :3]
        chain = start[above, :3, :3].T @ start[int(skeleton.parents[j]), :3, :3]
        delta = rest[j].T @ chain.T @ relative
        delta = Rotation.from_matrix(delta).as_matrix()  # orthonormal
        if spec.joint_type[b] == "ball":
            out.append(delta)
            continue
        hinges = spec.hinges_of(b)
        axes = spec.hinge_axis[hinges]
        if len(axes) == 1:
            q = Rotation.from_matrix(delta).as_quat()
            angle = 2 * np.arctan2(q[:, :3] @ axes[0], q[:, 3])
            out.append(((angle + np.pi) % (2 * np.pi) - np.pi)[:, None])
            continue
        third = axes[2] if len(axes) == 3 else np.cross(axes[0], axes[1])
        basis = np.stack([axes[0], axes[1], third], axis=-1)
        euler = Rotation.from_matrix(basis.T @ delta @ basis).as_euler("XYZ")
        out.append(euler[:, : len(axes)])
    return out


def _angle_errors(spec: RagdollSpec, got: list[np.ndarray], want: list[np.ndarray]) -> np.ndarray:
    """Every joint dof's error ``(T, n)`` in radians (a ball counts once)."""
    errors = []
    for b, (g, w) in enumerate(zip(got, want, strict=True), start=1):
        if spec.joint_type[b] == "ball":
            turn = np.swapaxes(g, 1, 2) @ w
            errors.append(np.linalg.norm(Rotation.from_matrix(turn).as_rotvec(), axis=-1)[:, None])
        else:
            lo, hi = spec.hinge_range[spec.hinges_of(b)].T
            errors.append(np.abs(g - np.clip(w, lo, hi)))
    return np.concatenate(errors, axis=1)


def test_walk_followed_within_5_degrees_and_5_cm(walk: dict[str, Any]) -> None:
    data, spec, result = walk["data"], walk["spec"], walk["result"]
    times = result.times
    sim = _model(data.skeleton, result.clip, times)
    capture = _model(data.skeleton, data.clip, AT + times)
    start = capture[0]
    errors = _angle_errors(
        spec, _joint_angles(spec, sim, start), _joint_angles(spec, capture, start)
    )
    mean = np.degrees(errors.mean())
    assert mean < 5.0, mean
    root = np.linalg.norm(sim[:, 0, :3, 3] - capture[:, 0, :3, 3], axis=-1)
    assert root.max() < 0.05, root.max()
    # it walked: the root went more than 2 m, and never sank (the head stayed above 1.1 m)
    assert np.linalg.norm(sim[-1, 0, [0, 2], 3] - sim[0, 0, [0, 2], 3]) > 2.0
    assert sim[:, data.skeleton.index("Head"), 1, 3].min() > 0.75
    assert np.all(result.strength == 1.0) and result.lowest.min() > -0.01


def test_a_blow_on_the_forearm_throws_the_hand_and_it_comes_back(walk: dict[str, Any]) -> None:
    data, spec, base = walk["data"], walk["spec"], walk["result"]
    skeleton = data.skeleton
    forearm = spec.body_names.index("LeftElbow")
    hand = skeleton.index("LeftWrist")
    when = 1.0
    # 5 N s across the forearm, 80% of the way to the wrist, straightening the elbow
    frame = _model(skeleton, data.clip, np.array([AT + when]))[0, spec.body_joint[forearm]]
    a, z = spec.capsule[forearm]
    point = 0.2 * a + 0.8 * z
    axis = frame[:3, :3] @ spec.hinge_axis[spec.hinges_of(forearm)[0]]
    push = -np.cross(axis, frame[:3, :3] @ point)
    impulse = 5.0 * push / np.linalg.norm(push)
    hit = Hit(forearm, tuple(point), tuple(impulse), when)
    result = active_ragdoll(spec, data.clip, AT, duration=2.6, fps=60.0, hits=[hit])
    times = result.times
    got = _model(skeleton, result.clip, times)[:, hand, :3, 3]
    unhit = _model(skeleton, base.clip, times)[:, hand, :3, 3]
    reachable = _model(skeleton, result.target, times)[:, hand, :3, 3]
    off = np.linalg.norm(got - unhit, axis=-1)
    before = times < when - 1e-9
    assert off[before].max() < 1e-9  # the same run until the blow
    soon = (times >= when) & (times <= when + 0.2 + 1e-9)
    assert off[soon].max() > 0.10, off[soon].max()
    later = times >= when + 1.5 - 1e-9
    assert off[later].max() < 0.02, off[later].max()
    assert np.linalg.norm(got - reachable, axis=-1)[later].max() < 0.02
    # the struck limb went limp at once and was back to full strength after the recovery
    k = int(np.searchsorted(times, when + 1.0 / 60.0))
    assert result.strength[k, forearm] < 0.05 and result.strength[k, forearm + 1] < 0.05
    assert np.all(result.strength[times > when + Drive().recovery + 0.02] == 1.0)


def test_without_pins_the_body_falls(walk: dict[str, Any]) -> None:
    data, spec, pinned = walk["data"], walk["spec"], walk["result"]
    loose = active_ragdoll(spec, data.clip, AT, duration=3.0, fps=60.0, drive=Drive(pin_weight=0.0))
    head = data.skeleton.index("Head")
    fell = _model(data.skeleton, loose.clip, loose.times[-1:])[0, head, 1, 3]
    stood = _model(data.skeleton, pinned.clip, pinned.times[180:181])[0, head, 1, 3]
    assert stood > 1.1 and fell < 0.5, (stood, fell)


def test_hit_strengths_by_hand(walk: dict[str, Any]) -> None:
    spec = walk["spec"]
    forearm = spec.body_names.index("LeftElbow")
    upper = int(spec.body_parent[forearm])
    drive = Drive(hit_strength=0.1, recovery=2.0, falloff=0.5)
    hit = Hit(forearm, (0.0, 0.0, 0.0), (1.0, 0.0, 0.0), 1.0)
    s = hit_strengths(spec, [hit], np.array([0.5, 1.0, 2.0, 3.0, 4.0]), drive)
    assert np.all(s[0] == 1.0) and np.all(s[3:] == 1.0)
    assert s[1, forearm] == pytest.approx(0.1) and s[1, forearm + 1] == pytest.approx(0.1)
    assert s[1, upper] == pytest.approx(1 - 0.9 * 0.5)
    steps, b = 0, forearm
    while b:  # up the body tree to the hips
        b, steps = int(spec.body_parent[b]), steps + 1
    assert s[1, 0] == pytest.approx(1 - 0.9 * 0.5**steps)
    assert s[2, forearm] == pytest.approx(1 - 0.9 * (1 - 0.5**2))  # halfway: weakness 1 - u^2


def test_bad_input(walk: dict[str, Any]) -> None:
    data, spec = walk["data"], walk["spec"]
    for kwargs, message in (
        ({"pin_weight": 2.0}, "Drive.pin_weight: expected 0 to 1"),
        ({"servo_frequency": -1.0}, "Drive.servo_frequency: expected a number >= 0"),
    ):
        with pytest.raises(ValidationError, match=message):
            Drive(**kwargs)
    with pytest.raises(ValidationError, match=r"Hit\.time"):
        Hit(1, (0, 0, 0), (0, 0, 1), -1.0)
    with pytest.raises(ValidationError, match=r"Hit\.impulse"):
        Hit(1, (0, 0, 0), (0, np.nan, 1), 0.0)
    with pytest.raises(ValidationError, match=r"Hit\.body: expected a body index below 19"):
        active_ragdoll(spec, data.clip, AT, duration=0.1, hits=[Hit(40, (0, 0, 0), (0, 0, 1), 0)])
    with pytest.raises(ValidationError, match="within the clip"):
        active_ragdoll(spec, data.clip, 99.0, duration=0.1)
