"""Joint limits: projection laws, per-kind semantics, against closed forms, scipy and grids."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation
from tests.strategies import unit_quats

from armatura.errors import ValidationError
from armatura.ik.limits import JointLimit, Limits, project, violation
from armatura.math import quat

ALL = [
    JointLimit("free"),
    JointLimit("fixed"),
    JointLimit("hinge", axis=(0, 0, 1), min_angle=-0.5, max_angle=1.0),
    JointLimit("pivot", axis=(0, 1, 0), min_angle=-1.2, max_angle=1.2),
    JointLimit(
        "ball", axis=(0, 1, 0), min_angle=-0.3, max_angle=0.4, swing=(0.5, 1.0), ref=(1, 0, 0)
    ),
    JointLimit("saddle", axis=(1, 0, 0), min_angle=-0.1, max_angle=0.1, swing=(0.2, 0.6)),
    JointLimit("condyloid", axis=(0, 0, 1), swing=(0.7, 0.3)),
    JointLimit("plane", axis=(1, 2, 3), swing=(0.1, 0.1)),
    JointLimit("ball", axis=(0, 1, 0), polygon=((0, -0.5), (1, 0), (0, 1.2), (-0.4, 0))),
    JointLimit("ball", axis=(1, 1, 0), swing=(0.0, 0.5)),
    JointLimit("hinge", axis=(1, 0, 0), min_angle=2.5, max_angle=3.0),
]
LIMITS = Limits.from_joints(ALL)


@settings(max_examples=60, deadline=None)
@given(unit_quats(batch=(3, len(ALL))), st.booleans())
def test_projection_is_allowed_and_idempotent(q: np.ndarray, with_rest: bool) -> None:
    rest = Rotation.random(len(ALL), random_state=7).as_quat() if with_rest else None
    p = project(q, LIMITS, rest=rest)
    assert p.shape == q.shape
    np.testing.assert_allclose(np.linalg.norm(p, axis=-1), 1.0, atol=1e-12)
    assert violation(p, LIMITS, rest=rest).max() <= 1e-9
    assert quat.angle_between(project(p, LIMITS, rest=rest), p).max() <= 1e-9


def test_violation_is_zero_inside_and_positive_outside() -> None:
    q = Rotation.random((500), random_state=1).as_quat().reshape(50, 10, 4)
    lim = Limits.from_joints(ALL[:10])
    v = violation(q, lim)
    assert v.shape == (50, 10)
    assert np.all(v[:, 0] == 0.0)  # free
    np.testing.assert_allclose(v[:, 1], quat.angle_between(q[:, 1], quat.identity()))  # fixed
    inside = np.all(project(q, lim) == q, axis=-1)
    assert np.all((v[:, 2:] == 0.0) == inside[:, 2:])
    assert np.mean(v[:, 2:] > 0.0) > 0.9  # random rotations are mostly outside


def test_allowed_rotations_come_back_unchanged() -> None:
    q = np.stack(
        [
            Rotation.random(random_state=3).as_quat(),
            quat.identity(),
            quat.from_axis_angle([0, 0, 1], 0.7),
            quat.from_axis_angle([0, 1, 0], -1.0),
            quat.multiply(quat.from_rotvec([0.2, 0, 0.3]), quat.from_axis_angle([0, 1, 0], 0.3)),
            quat.from_rotvec([0, 0.1, 0.1]),
            quat.from_rotvec([0.1, 0.1, 0.0]),
            quat.identity(),
            quat.from_rotvec([0.1, 0, 0.1]),
            quat.from_rotvec(np.array([0, 0, 0.4])),
            quat.from_axis_angle([1, 0, 0], 2.8),
        ]
    )
    np.testing.assert_allclose(
        project(q, LIMITS)[[0, 2, 3, 4, 5, 6, 8, 10]], q[[0, 2, 3, 4, 5, 6, 8, 10]], atol=1e-15
    )
    assert violation(q, LIMITS)[[0, 1, 2, 3, 4, 5, 6, 7, 8, 10]].max() <= 1e-12


def test_hinge_keeps_only_its_axis_and_clamps() -> None:
    lim = Limits.from_joints([JointLimit("hinge", axis=(0, 0, 1), min_angle=-0.5, max_angle=1.0)])
    rng = np.random.default_rng(0)
    angles = rng.uniform(-np.pi, np.pi, 400)
    other = rng.normal(size=(400, 3)) * 0.3
    other[:, 2] = 0.0
    # rotation about z composed with an off-axis part: the twist about z keeps the angle
    q = quat.multiply(quat.from_rotvec(other), quat.from_axis_angle([0, 0, 1], angles))
    p = project(q[:, None], lim)[:, 0]
    axis, angle = quat.as_axis_angle(p)
    signed = np.where(axis[:, 2] < 0, -angle, angle)
    np.testing.assert_allclose(np.abs(axis[angle > 1e-9][:, 2]), 1.0, atol=1e-12)
    assert np.all((signed >= -0.5 - 1e-12) & (signed <= 1.0 + 1e-12))
    # exact closest: brute force over the allowed range
    grid = quat.from_axis_angle([0, 0, 1], np.linspace(-0.5, 1.0, 3001))
    best = quat.angle_between(q[:, None], grid[None]).min(axis=1)
    assert np.all(quat.angle_between(q, p) <= best + 1e-9)


def test_hinge_clamps_to_nearer_end_round_the_circle() -> None:
    lim = Limits.from_joints([JointLimit("hinge", axis=(0, 0, 1), min_angle=0.0, max_angle=2.6)])
    q = quat.from_axis_angle([0, 0, 1], np.array([-0.3, -2.9, 3.0]))
    p = project(q[:, None], lim)[:, 0]
    expected = quat.from_axis_angle([0, 0, 1], np.array([0.0, 2.6, 2.6]))
    np.testing.assert_allclose(quat.angle_between(p, expected), 0.0, atol=1e-12)


def test_ellipse_respected_and_closest_in_swing_space() -> None:
    sa, sb = 0.4, 0.9
    lim = Limits.from_joints(
        [JointLimit("condyloid", axis=(0, 1, 0), ref=(1, 0, 0), swing=(sa, sb))]
    )
    perp = np.cross([0, 1, 0], [1, 0, 0])
    rng = np.random.default_rng(2)
    pts = rng.uniform(-2.5, 2.5, (300, 2))
    pts = pts[np.linalg.norm(pts, axis=1) < 3.1]  # swing vectors are unique below pi
    q = quat.from_rotvec(pts[:, :1] * [1, 0, 0] + pts[:, 1:] * perp)
    p = project(q[:, None], lim)[:, 0]
    rv = quat.as_rotvec(p)
    got = np.stack([rv @ [1, 0, 0], rv @ perp], axis=-1)
    assert np.all((got[:, 0] / sa) ** 2 + (got[:, 1] / sb) ** 2 <= 1 + 1e-12)
    np.testing.assert_allclose(rv[:, 1], 0.0, atol=1e-12)  # no twist
    t = np.linspace(0, 2 * np.pi, 200001)
    boundary = np.stack([sa * np.cos(t), sb * np.sin(t)], axis=-1)
    outside = (pts[:, 0] / sa) ** 2 + (pts[:, 1] / sb) ** 2 > 1
    for point, proj in zip(pts[outside], got[outside], strict=True):
        best = np.min(np.linalg.norm(boundary - point, axis=1))
        assert np.linalg.norm(proj - point) <= best + 1e-6


def test_polygon_cone_respected() -> None:
    poly = ((0.0, -0.5), (1.0, 0.0), (0.0, 1.2), (-0.4, 0.0))
    lim = Limits.from_joints([JointLimit("ball", axis=(0, 0, 1), ref=(1, 0, 0), polygon=poly)])
    perp = np.cross([0, 0, 1], [1, 0, 0])
    rng = np.random.default_rng(3)
    pts = rng.uniform(-2, 2, (500, 2))
    q = quat.from_rotvec(pts[:, :1] * [1, 0, 0] + pts[:, 1:] * perp)
    p = project(q[:, None], lim)[:, 0]
    rv = quat.as_rotvec(p)
    got = np.stack([rv @ [1, 0, 0], rv @ perp], axis=-1)
    v = np.asarray(poly)
    edges = np.roll(v, -1, axis=0) - v
    rel = got[:, None, :] - v[None]
    cross = edges[None, :, 0] * rel[..., 1] - edges[None, :, 1] * rel[..., 0]
    assert np.all(cross >= -1e-12)


def test_twist_range_via_swing_twist() -> None:
    lim = Limits.from_joints(
        [JointLimit("ball", axis=(0, 1, 0), min_angle=-0.2, max_angle=0.5, swing=(1.0, 1.0))]
    )
    twist = np.array([-1.0, 0.0, 0.3, 1.5])
    swing = quat.from_rotvec([0.3, 0.0, -0.2])
    q = quat.multiply(swing, quat.from_axis_angle([0, 1, 0], twist))
    p = project(q[:, None], lim)[:, 0]
    s, t = quat.swing_twist(p, [0, 1, 0])
    got = 2 * np.arctan2(t[:, 1], t[:, 3])
    np.testing.assert_allclose(got, [-0.2, 0.0, 0.3, 0.5], atol=1e-12)
    np.testing.assert_allclose(quat.angle_between(s, swing), 0.0, atol=1e-12)


def test_condyloid_forces_zero_twist_and_saddle_keeps_range() -> None:
    q = quat.multiply(quat.from_rotvec([0.1, 0, 0]), quat.from_axis_angle([0, 1, 0], 0.3))
    cond = Limits.from_joints([JointLimit("condyloid", axis=(0, 1, 0), swing=(0.5, 0.5))])
    saddle = Limits.from_joints(
        [JointLimit("saddle", axis=(0, 1, 0), min_angle=-0.1, max_angle=0.1, swing=(0.5, 0.5))]
    )
    _, t0 = quat.swing_twist(project(q[None], cond)[0], [0, 1, 0])
    _, t1 = quat.swing_twist(project(q[None], saddle)[0], [0, 1, 0])
    np.testing.assert_allclose(2 * np.arctan2(t0[1], t0[3]), 0.0, atol=1e-12)
    np.testing.assert_allclose(2 * np.arctan2(t1[1], t1[3]), 0.1, atol=1e-12)


def test_fixed_and_free_with_rest() -> None:
    rest = quat.from_axis_angle([[1, 0, 0], [0, 1, 0]], [0.4, -0.7])
    lim = Limits.from_joints([JointLimit("fixed"), None])
    q = Rotation.random(2, random_state=5).as_quat()
    p = project(q, lim, rest=rest)
    np.testing.assert_allclose(quat.angle_between(p[0], rest[0]), 0.0, atol=1e-12)
    np.testing.assert_array_equal(p[1], q[1])


def test_rest_frame_limits_apply_to_the_delta() -> None:
    rest = quat.from_axis_angle([0, 0, 1], 1.0)
    lim = Limits.from_joints([JointLimit("hinge", axis=(1, 0, 0), min_angle=0.0, max_angle=0.5)])
    q = quat.multiply(rest, quat.from_axis_angle([1, 0, 0], 0.9))
    p = project(q[None], lim, rest=rest[None])[0]
    expected = quat.multiply(rest, quat.from_axis_angle([1, 0, 0], 0.5))
    np.testing.assert_allclose(quat.angle_between(p, expected), 0.0, atol=1e-12)


def test_batch_shapes_broadcast() -> None:
    q = Rotation.random(2 * 3 * len(ALL), random_state=9).as_quat().reshape(2, 3, len(ALL), 4)
    assert project(q, LIMITS).shape == q.shape
    assert violation(q, LIMITS).shape == (2, 3, len(ALL))


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"kind": "knee"}, "kind"),
        ({"kind": "hinge", "axis": (0, 0, 0)}, "axis"),
        ({"kind": "hinge", "min_angle": 1.0, "max_angle": 0.0}, "min_angle"),
        ({"kind": "ball", "swing": (-0.1, 0.2)}, "swing"),
        ({"kind": "ball", "axis": (0, 1, 0), "ref": (0, 2, 0)}, "ref"),
        ({"kind": "ball", "polygon": ((0, 0), (1, 0))}, "polygon"),
        ({"kind": "ball", "polygon": ((0, 0), (0, 1), (1, 0))}, "counter-clockwise"),
    ],
)
def test_joint_limit_rejects_bad_input(kwargs: dict[str, object], match: str) -> None:
    with pytest.raises(ValidationError, match=match):
        JointLimit(**kwargs)  # type: ignore[arg-type]


def test_project_rejects_bad_input() -> None:
    with pytest.raises(ValidationError, match="rotations"):
        project(np.zeros((3, 4)), LIMITS)
    with pytest.raises(ValidationError, match="limits"):
        project(np.zeros((1, 4)), [JointLimit("free")])  # type: ignore[arg-type]
    with pytest.raises(ValidationError, match="rest"):
        project(quat.identity(len(ALL)), LIMITS, rest=np.zeros((2, 4)))
    with pytest.raises(ValidationError, match="finite"):
        project(np.full((len(ALL), 4), np.nan), LIMITS)
    with pytest.raises(ValidationError, match="JointLimit"):
        Limits.from_joints(["ball"])  # type: ignore[list-item]


def test_limits_select_and_len() -> None:
    assert len(LIMITS) == len(ALL)
    sub = LIMITS.select([2, 4])
    assert sub.joints == (ALL[2], ALL[4])
    assert sub == Limits.from_joints([ALL[2], ALL[4]])
