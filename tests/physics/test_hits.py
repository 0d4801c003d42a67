"""Hit tests: one capsule against distances, points and normals worked out by hand; misses;
segments; a ray from inside; and the posed CMU walker against a brute-force march along each
ray (a per-ray loop in the test: dense samples of the distance to the capsules, then bisection)."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from armatura.anim import sample
from armatura.app.units import read_bvh_in_meters
from armatura.errors import ValidationError
from armatura.physics import ragdoll_from_skeleton
from armatura.physics.hits import capsules_world, hit_test, ray_capsule, segment_test
from armatura.skeleton import local_to_model
from assets import TEST_DATA

WALK = TEST_DATA / "bvh" / "cmu_131_01_start_walk_stop.bvh"
# one capsule: axis from (0, -1, 0) to (0, 1, 0), radius 0.5
A, B, R = np.array([[0.0, -1.0, 0.0]]), np.array([[0.0, 1.0, 0.0]]), np.array([0.5])


def test_ray_capsule_side_cap_and_oblique_by_hand() -> None:
    origins = [[0, 0.3, -5], [0, 5, 0], [0, -4, 0], [-3, 0.2, -3]]
    directions = [[0, 0, 1], [0, -1, 0], [0, 2, 0], [1, 0, 1]]
    t = ray_capsule(origins, directions, A, B, R)[:, 0]
    # side: z from -5 to -0.5; top cap: y from 5 to 1.5; bottom cap from -4 to -1.5
    # oblique, in the plane y = 0.2: the line x = z through (-3, -3) meets the circle of radius
    # 0.5 at (-0.5 / sqrt 2, -0.5 / sqrt 2): distance 3 sqrt 2 - 0.5
    assert t == pytest.approx([4.5, 3.5, 2.5, 3 * math.sqrt(2) - 0.5], abs=1e-12)


def test_ray_capsule_on_the_cap_off_axis() -> None:
    # down the line x = 0.3: the top sphere at height 1 + sqrt(0.25 - 0.09) = 1.4
    t = ray_capsule([[0.3, 3.0, 0.0]], [[0.0, -1.0, 0.0]], A, B, R)[0, 0]
    assert t == pytest.approx(3.0 - 1.4, abs=1e-12)


def test_ray_capsule_zero_length_is_a_sphere() -> None:
    # a sphere of radius 0.5 at (0, 1, 0): from (0.3, 1, -5) along +Z it meets z = -0.4
    centre = np.array([[0.0, 1.0, 0.0]])
    t = ray_capsule([[0.3, 1.0, -5.0], [0.6, 1.0, -5.0]], [[0, 0, 1]] * 2, centre, centre, R)
    assert t[0, 0] == pytest.approx(5.0 - 0.4, abs=1e-12) and np.isinf(t[1, 0])


def test_ray_capsule_misses() -> None:
    origins = [[0, 0, -5], [0.6, 5, 0], [0, 1.6, -5], [0, 0, -5], [0, 2, -5]]
    directions = [[0, 0, -1], [0, -1, 0], [0, 0, 1], [1, 0, 0], [0, 0.1, 1]]
    # pointing away; parallel to the axis 0.6 off it; above the top sphere; passing aside;
    # rising over the top
    assert np.all(np.isinf(ray_capsule(origins, directions, A, B, R)))


def test_ray_from_inside_is_at_zero() -> None:
    assert ray_capsule([[0.1, 0.9, 0.0]], [[1.0, 0.0, 0.0]], A, B, R)[0, 0] == 0.0


def test_segment_vs_capsule() -> None:
    skeleton = read_bvh_in_meters(WALK)[0].skeleton
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        spec = ragdoll_from_skeleton(skeleton)
    pose = skeleton.rest
    a, b = capsules_world(spec, pose)
    k = spec.body_names.index("LeftKnee")  # the shin
    mid = (a[k] + b[k]) / 2
    across = np.cross(b[k] - a[k], [0.0, 0.0, 1.0])
    across /= np.linalg.norm(across)
    far = mid + 0.3 * across
    # a segment from 30 cm off the axis towards it hits at 30 cm - r; one that stops short misses
    reach = 0.3 - spec.radius[k]
    got = segment_test(spec, pose, [far, far], [mid, far - (reach - 0.01) * across])
    assert got.hit.tolist() == [True, False]
    assert got.body[0] == k and got.joint[0] == skeleton.index("LeftKnee")
    assert got.distance[0] == pytest.approx(reach, abs=1e-12)
    assert got.normal[0] == pytest.approx(across, abs=1e-12)
    assert got.point[0] == pytest.approx(mid + spec.radius[k] * across, abs=1e-12)
    assert got.body[1] == -1 and np.isinf(got.distance[1]) and np.all(np.isnan(got.point[1]))
    frame = local_to_model(skeleton, pose)[spec.body_joint[k]]
    back = frame[:3, :3] @ got.local[0] + frame[:3, 3]
    assert back == pytest.approx(got.point[0], abs=1e-12)


def _distance_to_capsules(points: np.ndarray, a: np.ndarray, b: np.ndarray, r: np.ndarray):
    u = b - a
    s = np.clip(np.einsum("pci,ci->pc", points[:, None] - a, u) / np.einsum("ci,ci->c", u, u), 0, 1)
    near = a + s[..., None] * u
    return np.linalg.norm(points[:, None] - near, axis=-1) - r


def test_posed_walker_against_a_march_along_each_ray() -> None:
    data = read_bvh_in_meters(WALK)[0]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        spec = ragdoll_from_skeleton(data.skeleton)
    pose = sample(data.clip, data.skeleton, np.array([5.0]))[0]
    a, b = capsules_world(spec, pose)
    rng = np.random.default_rng(7)
    count = 100
    centre = local_to_model(data.skeleton, pose)[0, :3, 3]
    aim = a[rng.integers(0, spec.body_count, count)] + rng.normal(0, 0.08, (count, 3))
    origin = centre + rng.normal(0, 1.0, (count, 3)) * [1.5, 0.8, 1.5]
    origin += 2.0 * (origin - centre) / np.linalg.norm(origin - centre, axis=-1, keepdims=True)
    direction = aim - origin
    got = hit_test(spec, pose, origin, direction, max_distance=6.0)
    unit = direction / np.linalg.norm(direction, axis=-1, keepdims=True)
    steps = np.linspace(0.0, 6.0, 15001)  # 0.4 mm apart
    checked = hits = 0
    for k in range(count):  # the brute force: one ray at a time
        gap = _distance_to_capsules(origin[k] + steps[:, None] * unit[k], a, b, spec.radius)
        nearest = gap.min(axis=1)
        if np.min(np.abs(nearest)) < 1e-3 and nearest.min() > -1e-3:
            continue  # grazing: the samples cannot say
        checked += 1
        inside = np.flatnonzero(nearest <= 0)
        if not inside.size:
            assert not got.hit[k], (k, got.distance[k], got.body[k], nearest.min())
            continue
        lo, hi = steps[inside[0] - 1], steps[inside[0]]
        for _ in range(60):
            mid = (lo + hi) / 2
            if (
                _distance_to_capsules((origin[k] + mid * unit[k])[None], a, b, spec.radius).min()
                <= 0
            ):
                hi = mid
            else:
                lo = mid
        body = int(np.argmin(gap[inside[0]]))
        hits += 1
        assert got.hit[k] and got.distance[k] == pytest.approx(hi, abs=1e-9)
        assert got.body[k] == body
        assert got.joint[k] == spec.body_joint[body]
        p = origin[k] + hi * unit[k]
        assert got.point[k] == pytest.approx(p, abs=1e-8)
        e = 1e-6 * np.eye(3)  # the normal: the gradient of the distance to that capsule
        grad = (
            _distance_to_capsules(
                p + e, a[body : body + 1], b[body : body + 1], spec.radius[body : body + 1]
            )
            - _distance_to_capsules(
                p - e, a[body : body + 1], b[body : body + 1], spec.radius[body : body + 1]
            )
        )[:, 0] / 2e-6
        assert got.normal[k] == pytest.approx(grad, abs=1e-6)
    assert checked > 80 and 30 < hits < checked


def test_bad_rays() -> None:
    with pytest.raises(ValidationError, match="direction: expected non-zero"):
        ray_capsule([[0, 0, 0]], [[0, 0, 0]], A, B, R)
    with pytest.raises(ValidationError, match=r"origin: expected shape \(\.\.\., 3\)"):
        ray_capsule([[0, 0]], [[0, 0, 1]], A, B, R)
    with pytest.raises(ValidationError, match="finite"):
        ray_capsule([[0, 0, np.nan]], [[0, 0, 1]], A, B, R)
    skeleton = read_bvh_in_meters(WALK)[0].skeleton
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        spec = ragdoll_from_skeleton(skeleton)
    with pytest.raises(ValidationError, match="one pose"):
        hit_test(spec, skeleton.rest.broadcast_to((2,)), [[0, 0, 0]], [[0, 0, 1]])
    with pytest.raises(ValidationError, match="max_distance"):
        hit_test(spec, skeleton.rest, [[0, 0, 0]], [[0, 0, 1]], max_distance=-1.0)


def test_many_rays_in_blocks_and_against_mujoco_mj_ray() -> None:
    mujoco = pytest.importorskip("mujoco")
    from armatura.physics import export_mjcf
    from armatura.physics.coords import from_coordinates, quaternion_starts, to_coordinates
    from armatura.physics.hits import BLOCK

    data = read_bvh_in_meters(WALK)[0]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        spec = ragdoll_from_skeleton(data.skeleton)
    taken = sample(data.clip, data.skeleton, np.array([5.0]))[0]
    pose = from_coordinates(spec, taken, to_coordinates(spec, taken))  # as the joints take it
    a, b = capsules_world(spec, pose)
    rng = np.random.default_rng(3)
    count = 2 * BLOCK + 300
    centre = local_to_model(data.skeleton, pose)[0, :3, 3]
    origin = centre + rng.normal(0, 1.0, (count, 3)) * [2.0, 0.5, 2.0] + [0, 0.2, 0]
    aim = a[rng.integers(0, spec.body_count, count)] + rng.normal(0, 0.1, (count, 3))
    got = hit_test(spec, pose, origin, aim - origin)
    pieces = [slice(0, 7), slice(7, BLOCK + 9), slice(BLOCK + 9, count)]
    table = ray_capsule(origin, aim - origin, a, b, spec.radius)
    for piece in pieces:  # the same numbers whatever the blocks
        part = ray_capsule(origin[piece], (aim - origin)[piece], a, b, spec.radius)
        assert np.array_equal(part, table[piece])
    # MuJoCo's own ray cast on the ragdoll's model in the same pose (the floor left out)
    model = mujoco.MjModel.from_xml_string(export_mjcf(spec, pose))
    state = mujoco.MjData(model)
    q = to_coordinates(spec, pose)
    for start in quaternion_starts(spec):  # MuJoCo's quaternions are w, x, y, z
        q[start : start + 4] = np.roll(q[start : start + 4], 1)
    state.qpos[: len(q)] = q
    mujoco.mj_forward(model, state)
    unit = (aim - origin) / np.linalg.norm(aim - origin, axis=-1, keepdims=True)
    geom = np.zeros(1, dtype=np.int32)
    theirs = np.empty(count)
    inside = np.min(table, axis=1) == 0
    for k in range(count):
        theirs[k] = mujoco.mj_ray(model, state, origin[k], unit[k], None, True, 0, geom)
        if theirs[k] >= 0 and not inside[k]:
            assert model.geom_bodyid[geom[0]] - 1 == got.body[k]
    outside = ~inside
    assert np.array_equal((theirs >= 0)[outside], got.hit[outside])
    found = outside & (theirs >= 0)
    assert found.sum() > count // 4
    # within 0.02 mm: the MJCF text keeps fewer digits than armatura's arrays
    assert np.abs(theirs[found] - got.distance[found]).max() < 2e-5


def test_hit_test_keeps_the_rays_batch_shape() -> None:
    skeleton = read_bvh_in_meters(WALK)[0].skeleton
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        spec = ragdoll_from_skeleton(skeleton)
    rng = np.random.default_rng(5)
    centre = local_to_model(skeleton, skeleton.rest)[0, :3, 3]
    direction = centre + rng.normal(0, 0.3, (2, 5, 3)) - [0.0, 0.0, 3.0]
    origin = np.array([0.0, 0.0, 3.0])  # one origin for all ten rays
    got = hit_test(spec, skeleton.rest, origin, direction)
    flat = hit_test(spec, skeleton.rest, np.tile(origin, (10, 1)), direction.reshape(10, 3))
    assert got.hit.shape == (2, 5) and got.point.shape == (2, 5, 3)
    assert np.array_equal(got.body.ravel(), flat.body)
    assert np.array_equal(got.distance.ravel(), flat.distance)
    one = hit_test(spec, skeleton.rest, origin, direction[0, 0])
    assert one.hit.shape == () and one.distance == flat.distance[0]
    with pytest.raises(ValidationError, match="expected shapes that broadcast"):
        hit_test(spec, skeleton.rest, np.zeros((3, 3)), np.ones((2, 3)))
