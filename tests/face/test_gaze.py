"""Eye aiming and conversational gaze, checked with scipy's Rotation and the main sequence."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from armatura.errors import ValidationError
from armatura.face.gaze import EyeLimits, Gaze, gaze, look_at

EYES = np.array([[0.032, 0.0, 0.0], [-0.032, 0.0, 0.0]])  # left (+X), right
LIMITS = EyeLimits()


def _forward(q: np.ndarray) -> np.ndarray:
    return Rotation.from_quat(q.reshape(-1, 4)).apply([0.0, 0.0, 1.0]).reshape(*q.shape[:-1], 3)


def _angle(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    a, b = np.broadcast_arrays(np.asarray(a, float), np.asarray(b, float))
    cross = np.linalg.norm(np.cross(a, b), axis=-1)
    return np.degrees(np.arctan2(cross, np.sum(a * b, axis=-1)))  # accurate for tiny angles


def _within_limits(q: np.ndarray, limits: EyeLimits = LIMITS) -> None:
    # intrinsic Y then X then Z: yaw about up, pitch about right (positive looks down), no roll
    yaw, pitch, roll = Rotation.from_quat(q.reshape(-1, 4)).as_euler("YXZ").T
    eps = 1e-9
    assert np.all(np.abs(yaw) <= limits.horizontal + eps)
    assert np.all(pitch >= -limits.up - eps) and np.all(pitch <= limits.down + eps)
    assert np.allclose(roll, 0.0, atol=1e-9)


def test_look_at_straight_ahead_is_identity() -> None:
    q = look_at(EYES, EYES + np.array([0.0, 0.0, 2.0]))
    assert np.allclose(q, [0.0, 0.0, 0.0, 1.0], atol=1e-12)


def test_look_at_target_on_the_eye_is_identity() -> None:
    assert np.allclose(look_at([1.0, 2.0, 3.0], [1.0, 2.0, 3.0]), [0, 0, 0, 1])


@given(st.floats(-0.6, 0.6), st.floats(-0.4, 0.35), st.floats(0.3, 5.0), st.sampled_from([0, 1]))
def test_look_at_aims_forward_at_target(yaw: float, elevation: float, r: float, eye: int) -> None:
    direction = np.array(
        [np.sin(yaw) * np.cos(elevation), np.sin(elevation), np.cos(yaw) * np.cos(elevation)]
    )
    target = EYES[eye] + r * direction
    q = look_at(EYES[eye], target)
    assert _angle(_forward(q), direction) < 1e-6
    assert np.linalg.norm(q) == pytest.approx(1.0)


@given(st.lists(st.floats(-10.0, 10.0), min_size=3, max_size=3))
def test_look_at_never_exceeds_limits(target: list[float]) -> None:
    _within_limits(look_at([0.0, 0.0, 0.0], target))


def test_target_behind_head_is_clamped_not_flipped() -> None:
    q = look_at([0.0, 0.0, 0.0], [0.5, 0.0, -2.0])  # behind, a little to the left (+X)
    f = _forward(q)
    yaw, pitch, _ = Rotation.from_quat(q).as_euler("YXZ")
    assert yaw == pytest.approx(LIMITS.horizontal)
    assert pitch == pytest.approx(0.0, abs=1e-12)
    assert f[2] > 0 and f[0] > 0
    right = look_at([0.0, 0.0, 0.0], [-0.5, -3.0, -2.0])  # behind, right, far below
    yaw, pitch, _ = Rotation.from_quat(right).as_euler("YXZ")
    assert yaw == pytest.approx(-LIMITS.horizontal) and pitch == pytest.approx(LIMITS.down)


def test_look_at_broadcasts() -> None:
    targets = np.random.default_rng(0).normal(size=(4, 1, 3)) + np.array([0.0, 0.0, 3.0])
    q = look_at(EYES, targets)
    assert q.shape == (4, 2, 4)
    assert np.allclose(q[2, 1], look_at(EYES[1], targets[2, 0]))


def test_look_at_head_rotation() -> None:
    head = Rotation.from_euler("YX", [0.7, -0.2]).as_quat()
    local = np.array([0.1, 0.05, 1.5])  # target in head space
    eye_world = Rotation.from_quat(head).apply(EYES[0])
    target_world = Rotation.from_quat(head).apply(local)
    q = look_at(eye_world, target_world, head_rotation=head)
    assert np.allclose(q, look_at(EYES[0], local), atol=1e-12)


def test_look_at_custom_axes() -> None:
    target = np.array([2.0, 0.3, -0.4])
    q = look_at([0.0, 0.0, 0.0], target, forward=(1.0, 0.0, 0.0), up=(0.0, 1.0, 0.0))
    f = Rotation.from_quat(q).apply([1.0, 0.0, 0.0])
    assert _angle(f, target) < 1e-6


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"forward": (0.0, 0.0, 0.0)}, "forward"),
        ({"up": (0.0, 0.0, 2.0)}, "parallel"),
        ({"forward": np.zeros((2, 3)) + 1}, "forward"),
        ({"limits": (1.0, 1.0, 1.0)}, "EyeLimits"),
        ({"head_rotation": (0.0, 0.0, 1.0)}, "head_rotation"),
    ],
)
def test_look_at_rejects(kwargs: dict[str, object], match: str) -> None:
    with pytest.raises(ValidationError, match=match):
        look_at([0.0, 0.0, 0.0], [0.0, 0.0, 1.0], **kwargs)  # type: ignore[arg-type]


def test_look_at_rejects_bad_points() -> None:
    with pytest.raises(ValidationError, match="targets"):
        look_at([0.0, 0.0, 0.0], [0.0, 1.0])
    with pytest.raises(ValidationError, match="finite"):
        look_at([0.0, 0.0, 0.0], [0.0, np.nan, 1.0])
    with pytest.raises(ValidationError, match="broadcast"):
        look_at(np.zeros((2, 3)), np.ones((3, 3)))


@pytest.mark.parametrize("field", ["horizontal", "up", "down"])
def test_eye_limits_rejects(field: str) -> None:
    with pytest.raises(ValidationError, match=field):
        EyeLimits(**{field: -0.1})
    with pytest.raises(ValidationError, match=field):
        EyeLimits(**{field: 2.0})


def _run(
    contact: float, seed: int, duration: float = 300.0, fps: float = 30.0, **kw: object
) -> Gaze:
    times = np.arange(0.0, duration, 1.0 / fps)
    target = kw.pop("target", [0.0, 0.0, 1.5])
    return gaze(times, eye_positions=EYES, target=target, contact=contact,
                rng=np.random.default_rng(seed), **kw)  # type: ignore[arg-type]  # fmt: skip


@pytest.mark.parametrize("contact", [0.2, 0.5, 0.8])
def test_contact_share_matches(contact: float) -> None:
    for seed in range(3):
        share = float(np.mean(_run(contact, seed).contact))
        assert share == pytest.approx(contact, abs=0.05)


def test_contact_extremes() -> None:
    never, always = _run(0.0, 1, duration=60.0), _run(1.0, 1, duration=60.0)
    assert not never.contact.any()
    assert always.contact.all()
    assert _angle(_forward(always.left), [0.0, 0.0, 1.5] - EYES[0]).max() < 1e-6


def test_eyes_on_moving_target_during_contact() -> None:
    times = np.arange(0.0, 120.0, 1.0 / 30.0)
    target = np.stack([0.3 * np.sin(0.5 * times), 0.1 * np.cos(0.3 * times), 1.2 + 0 * times], -1)
    g = gaze(times, eye_positions=EYES, target=target, contact=0.6, rng=np.random.default_rng(2))
    on = g.contact
    assert on.mean() > 0.4
    for eye, q in enumerate((g.left, g.right)):
        assert _angle(_forward(q[on]), target[on] - EYES[eye]).max() < 0.5


def test_eyes_converge_on_fixation_points() -> None:
    g = _run(0.5, 3, duration=120.0)
    index = np.searchsorted(g.fixation_starts, g.times, side="right") - 1
    arrived = g.times >= g.fixation_starts[index] + g.saccade_durations[index]
    point = g.fixation_points[index]
    away = arrived & ~g.fixation_contact[index]
    assert away.mean() > 0.3
    for eye, q in enumerate((g.left, g.right)):
        assert _angle(_forward(q[arrived]), point[arrived] - EYES[eye]).max() < 0.5
        # aversions look 8-20 deg away from the target (the eye's own angle differs a little)
        off = _angle(_forward(q[away]), [0.0, 0.0, 1.5] - EYES[eye])
        assert off.min() > 7.0 and off.max() < 21.0
    # sideways or down, never up: the aversion points lie at or below the target's height
    assert np.all(g.fixation_points[~g.fixation_contact][:, 1] <= 1e-9)


def test_gaze_never_exceeds_limits() -> None:
    limits = EyeLimits(horizontal=np.radians(15.0), up=np.radians(10.0), down=np.radians(12.0))
    g = _run(0.5, 4, duration=120.0, target=[0.4, 0.2, 1.0], limits=limits)
    _within_limits(g.left, limits)
    _within_limits(g.right, limits)


def test_saccades_follow_main_sequence() -> None:
    g = _run(0.5, 5, duration=30.0, fps=1000.0)
    moving = np.zeros(g.times.size, bool)
    for q in (g.left, g.right):
        f = _forward(q)
        moving[1:] |= _angle(f[1:], f[:-1]) > 1e-9
    edges = np.flatnonzero(np.diff(moving.astype(int)))
    starts, ends = edges[::2] + 1, edges[1::2] + 1  # first moving frame, first still frame
    assert starts.size >= 10
    for a, b in zip(starts, ends, strict=False):
        amplitude = max(
            _angle(_forward(q[a - 1]), _forward(q[b])) for q in (g.left, g.right)
        )  # degrees
        # frame k moves when start < t_k < end + 1 ms: about duration / 1 ms + 1 frames
        measured = (b - a - 1) * 1e-3
        assert measured == pytest.approx(0.021 + 0.0022 * amplitude, abs=1.5e-3)
        assert 0.025 <= measured <= 0.1
        # a bell-shaped velocity: the fastest frame is near the middle of the saccade
        speed = _angle(_forward(g.left[a:b]), _forward(g.left[a - 1 : b - 1]))
        assert abs(int(np.argmax(speed)) - (b - a) / 2) <= 0.15 * (b - a) + 1


def test_gaze_seeds_reproduce() -> None:
    a, b, c = _run(0.6, 7, duration=30.0), _run(0.6, 7, duration=30.0), _run(0.6, 8, duration=30.0)
    assert np.array_equal(a.left, b.left) and np.array_equal(a.contact, b.contact)
    assert not np.array_equal(a.left, c.left)


def test_gaze_single_frame() -> None:
    g = gaze([0.0], eye_positions=EYES, target=[0, 0, 1], contact=1.0, rng=np.random.default_rng())
    assert g.left.shape == (1, 4) and g.contact.tolist() == [True]


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"eye_positions": np.zeros((3, 3))}, "eye_positions"),
        ({"target": np.zeros((5, 3))}, "target"),
        ({"target": [0.0, 1.0]}, "target"),
        ({"contact": 1.5}, "contact"),
        ({"contact": float("nan")}, "contact"),
        ({"times": [0.0, 1.0, 0.5]}, "increasing"),
        ({"times": []}, "non-empty"),
        ({"times": np.zeros((2, 2))}, "times"),
        ({"rng": 3}, "rng"),
        ({"min_fixation": 0.1}, "min_fixation"),
        ({"contact_bout": 0.2}, "contact_bout"),
        ({"aversion_fixation": 0.0}, "aversion_fixation"),
        ({"shape": 0.0}, "shape"),
        ({"aversion": (0.0, 0.2)}, "aversion"),
        ({"aversion": (0.3, 0.2)}, "aversion"),
        ({"limits": {"up": 0.1}}, "EyeLimits"),
    ],
)
def test_gaze_rejects(kwargs: dict[str, object], match: str) -> None:
    args: dict[str, object] = {
        "times": np.linspace(0.0, 1.0, 4),
        "eye_positions": EYES,
        "target": [0.0, 0.0, 1.0],
        "rng": np.random.default_rng(0),
        **kwargs,
    }
    times = args.pop("times")
    with pytest.raises(ValidationError, match=match):
        gaze(times, **args)  # type: ignore[arg-type]


def test_gaze_dataclass_rejects_mismatched_shapes() -> None:
    g = _run(0.5, 0, duration=5.0)
    with pytest.raises(ValidationError, match="left"):
        Gaze(g.times, g.left[:-1], g.right, g.contact, g.fixation_starts, g.fixation_points,
             g.fixation_contact, g.saccade_durations, g.saccade_amplitudes)  # fmt: skip
    with pytest.raises(ValidationError, match="fixation_points"):
        Gaze(g.times, g.left, g.right, g.contact, g.fixation_starts, g.fixation_points[:, :2],
             g.fixation_contact, g.saccade_durations, g.saccade_amplitudes)  # fmt: skip
