"""Tests for armatura.face.head: topology, orientation, skin, morph targets of the procedural head.

References: edge counting (closed 2-manifold), the divergence theorem (signed volume) against the
sphere's closed form and scipy's convex hull, normals recomputed here face by face in a plain
loop, mirror correspondence found by a k-d tree, viseme sums recomputed from OCULUS_ARKIT.
"""

from __future__ import annotations

import dataclasses
from collections import Counter

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial import ConvexHull, cKDTree

from armatura.errors import ValidationError
from armatura.face.arkit import ARKIT_BLENDSHAPES, mirror_name
from armatura.face.head import REGIONS, Head, procedural_head
from armatura.face.visemes import OCULUS_ARKIT, VISEME_SETS

MIRROR = np.array([-1.0, 1.0, 1.0])


@pytest.fixture(scope="module")
def head() -> Head:
    return procedural_head()


def target(head: Head, name: str) -> np.ndarray:
    return head.target_positions[head.target_names.index(name)]


def eyeball(head: Head, k: int) -> np.ndarray:
    return np.flatnonzero(head.joints[:, 0] == k + 1)


def skin_vertices(head: Head) -> np.ndarray:
    return np.flatnonzero(head.joints[:, 0] == 0)


def signed_volume(p: np.ndarray, tri: np.ndarray) -> float:
    """Divergence theorem: sum of signed tetrahedra (origin, a, b, c)."""
    a, b, c = p[tri[:, 0]], p[tri[:, 1]], p[tri[:, 2]]
    return float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0)


def loop_area_xy(points: np.ndarray) -> float:
    x, y = points[:, 0], points[:, 1]
    return 0.5 * abs(float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))))


def mirror_map(head: Head) -> tuple[np.ndarray, np.ndarray]:
    distance, index = cKDTree(head.positions).query(head.positions * MIRROR)
    return distance, index


# --- mesh ---------------------------------------------------------------------------------------


def test_counts_and_names(head: Head) -> None:
    v = head.positions.shape[0]
    assert 3000 <= v <= 8000
    assert head.indices.dtype == np.int32 and head.indices.ndim == 1
    assert head.indices.size % 3 == 0
    assert head.target_names[:52] == ARKIT_BLENDSHAPES
    assert Counter(head.target_names[:52]) == Counter(ARKIT_BLENDSHAPES)
    assert head.target_names[52:] == tuple("viseme_" + n for n in VISEME_SETS["oculus"])
    assert head.target_positions.shape == head.target_normals.shape == (67, v, 3)
    assert set(np.unique(head.region)) <= set(range(len(REGIONS)))


def test_closed_except_the_eye_rims(head: Head) -> None:
    tri = head.triangles
    edges = np.sort(np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]]), axis=1)
    count = Counter(map(tuple, edges.tolist()))
    assert max(count.values()) == 2
    boundary = {e for e, n in count.items() if n == 1}
    rims = set()
    for loop in head.eye_loops:
        rims |= {
            tuple(sorted(e)) for e in zip(loop.tolist(), np.roll(loop, -1).tolist(), strict=True)
        }
    assert boundary == rims


def test_mouth_loop_is_a_closed_edge_loop(head: Head) -> None:
    tri = head.triangles
    edges = {tuple(sorted(e)) for e in np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]]]).tolist()}
    edges |= {tuple(sorted(e)) for e in tri[:, [2, 0]].tolist()}
    loop = head.mouth_loop.tolist()
    assert all(tuple(sorted(e)) in edges for e in zip(loop, loop[1:] + loop[:1], strict=True))


def test_orientation_is_consistent(head: Head) -> None:
    tri = head.triangles
    directed = np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]])
    assert len({tuple(e) for e in directed.tolist()}) == len(directed)  # each used once


def test_no_degenerate_triangles(head: Head) -> None:
    p, tri = head.positions, head.triangles
    area = 0.5 * np.linalg.norm(
        np.cross(p[tri[:, 1]] - p[tri[:, 0]], p[tri[:, 2]] - p[tri[:, 0]]), axis=1
    )
    assert area.min() > 1e-8  # 0.01 mm^2
    assert len(np.unique(tri, axis=1)[0]) == 3 and np.all(tri[:, 0] != tri[:, 1])
    assert np.all(tri[:, 1] != tri[:, 2]) and np.all(tri[:, 0] != tri[:, 2])


def test_skin_volume_outward_against_the_convex_hull(head: Head) -> None:
    p, tri = head.positions, head.triangles
    skin = np.isin(tri, skin_vertices(head)).all(axis=1)
    caps = []  # close the eye rims with fans to their centroids
    extra = []
    for k, loop in enumerate(head.eye_loops):
        centre = len(p) + k
        extra.append(p[loop].mean(axis=0))
        caps.append(np.stack([loop, np.roll(loop, -1), np.full(len(loop), centre)], axis=1))
    pts = np.concatenate([p, extra])
    closed = np.concatenate([tri[skin], *caps])
    if signed_volume(pts, closed[: len(tri[skin])]) < 0:  # orient the caps like the rims
        pytest.fail("skin winds inward")
    volume = signed_volume(pts, np.concatenate([tri[skin], *(c[:, ::-1] for c in caps)]))
    hull = ConvexHull(p[skin_vertices(head)]).volume
    assert 0.8 * hull < volume <= hull
    low, high = p[skin_vertices(head)].min(axis=0), p[skin_vertices(head)].max(axis=0)
    a, b, c = 0.5 * (high - low)
    assert 0.45 < volume / (4.0 / 3.0 * np.pi * a * b * c) < 1.0  # skull + neck inside the box


@pytest.mark.parametrize("k", [0, 1])
def test_eyeball_is_a_closed_outward_sphere(head: Head, k: int) -> None:
    ids = eyeball(head, k)
    tri = head.triangles[np.isin(head.triangles, ids).all(axis=1)]
    centre = head.joint_translations[k + 1]
    radius = np.linalg.norm(head.positions[ids] - centre, axis=1)
    assert np.ptp(radius) < 1e-12
    volume = signed_volume(head.positions - centre, tri)
    exact = 4.0 / 3.0 * np.pi * radius[0] ** 3
    assert 0.95 * exact < volume < exact  # an inscribed polyhedron
    p = head.positions
    normal = np.cross(p[tri[:, 1]] - p[tri[:, 0]], p[tri[:, 2]] - p[tri[:, 0]])
    outward = p[tri].mean(axis=1) - centre
    assert np.all(np.einsum("ij,ij->i", normal, outward) > 0.0)


def test_iris_and_pupil_face_forward(head: Head) -> None:
    for k in (0, 1):
        ids = eyeball(head, k)
        rel = head.positions[ids] - head.joint_translations[k + 1]
        pupil = head.region[ids] == REGIONS.index("pupil")
        iris = head.region[ids] == REGIONS.index("iris")
        assert pupil.any() and iris.any()
        assert rel[pupil, 2].min() > rel[iris, 2].min() > 0.0


def face_normals_loop(p: np.ndarray, tri: np.ndarray) -> np.ndarray:
    out = np.zeros_like(p)
    for a, b, c in tri.tolist():
        n = np.cross(p[b] - p[a], p[c] - p[a])
        out[a] += n
        out[b] += n
        out[c] += n
    return out / np.linalg.norm(out, axis=1, keepdims=True)


def test_normals_unit_and_agree_with_faces(head: Head) -> None:
    assert np.allclose(np.linalg.norm(head.normals, axis=1), 1.0)
    assert np.allclose(head.normals, face_normals_loop(head.positions, head.triangles), atol=1e-9)
    for k in (0, 1):
        ids = eyeball(head, k)
        radial = head.positions[ids] - head.joint_translations[k + 1]
        radial /= np.linalg.norm(radial, axis=1, keepdims=True)
        assert np.einsum("ij,ij->i", radial, head.normals[ids]).min() > np.cos(np.radians(10))


def test_target_normals_are_applied_normals_minus_rest(head: Head) -> None:
    for name in ("jawOpen", "mouthSmileLeft", "viseme_oh"):
        m = head.target_names.index(name)
        moved = face_normals_loop(head.positions + head.target_positions[m], head.triangles)
        assert np.allclose(head.normals + head.target_normals[m], moved, atol=1e-9)


def test_skin_weights(head: Head) -> None:
    assert head.joint_names == ("head", "eyeLeft", "eyeRight")
    assert head.joint_parents == (-1, 0, 0)
    assert np.allclose(head.weights.sum(axis=1), 1.0)
    assert np.all(head.weights[:, 0] == 1.0)
    assert np.allclose(head.joint_translations[0], 0.0)
    left, right = head.joint_translations[1], head.joint_translations[2]
    assert left[0] > 0.02 and np.allclose(left * MIRROR, right)
    for k in (0, 1):  # every vertex on eyeball k's sphere follows joint k + 1, and no other
        near = np.linalg.norm(head.positions - head.joint_translations[k + 1], axis=1) < 0.0126
        assert np.all(head.joints[near, 0] == k + 1)
        assert np.all(head.region[eyeball(head, k)] >= REGIONS.index("eye_white"))


def test_dimensions_and_facing(head: Head) -> None:
    p = head.positions[skin_vertices(head)]
    assert abs(p[:, 1].min()) < 1e-9  # the neck base is the head joint's origin
    assert 0.22 < p[:, 1].max() < 0.27
    nose = p[np.argmax(p[:, 2])]
    assert abs(nose[0]) < 1e-9 and 0.09 < nose[1] < 0.13  # the nose leads, facing +Z
    chin = head.positions[chin_vertex(head)]
    assert 0.19 < p[:, 1].max() - chin[1] < 0.24  # chin to crown


def test_mesh_is_mirror_symmetric(head: Head) -> None:
    distance, index = mirror_map(head)
    assert distance.max() < 1e-9
    assert np.array_equal(index[index], np.arange(len(index)))


def test_deterministic() -> None:
    a, b = procedural_head(resolution=48), procedural_head(resolution=48)
    assert np.array_equal(a.positions, b.positions)
    assert np.array_equal(a.target_positions, b.target_positions)


# --- targets ------------------------------------------------------------------------------------


def test_every_target_moves_the_skin_and_never_the_eyes(head: Head) -> None:
    eyes = np.concatenate([eyeball(head, 0), eyeball(head, 1)])
    for m, name in enumerate(head.target_names):
        delta = np.linalg.norm(head.target_positions[m], axis=1)
        assert np.all(delta[eyes] == 0.0) and np.all(head.target_normals[m, eyes] == 0.0), name
        if name != "viseme_sil":
            assert delta.max() > 5e-4, name  # half a millimetre at least
    assert np.all(target(head, "viseme_sil") == 0.0)


def test_left_targets_move_the_left_side(head: Head) -> None:
    x = head.positions[:, 0]
    for name in ARKIT_BLENDSHAPES:
        if not name.endswith("Left"):
            continue
        delta = target(head, name)
        size = np.linalg.norm(delta, axis=1)
        if name in ("jawLeft", "mouthLeft"):  # the whole jaw / mouth moves towards +X
            assert delta[size > 1e-6, 0].mean() > 1e-3, name
        else:
            assert (size * x).sum() / size.sum() > 0.004, name
            assert size[x > 0].sum() > 0.8 * size.sum(), name


def test_right_targets_mirror_left_ones(head: Head) -> None:
    _, index = mirror_map(head)
    for name in ARKIT_BLENDSHAPES:
        other = mirror_name(name)
        expected = target(head, other)[index] * MIRROR  # delta at v = mirrored delta at mirror(v)
        assert np.allclose(target(head, name), expected, atol=1e-12), name


def chin_vertex(head: Head) -> int:
    p = head.positions
    front = (
        (np.abs(p[:, 0]) < 1e-9) & (p[:, 1] > 0.035) & (p[:, 1] < 0.06) & (head.joints[:, 0] == 0)
    )
    ids = np.flatnonzero(front)
    return int(ids[np.argmax(p[ids, 2])])


def test_jaw_open_drops_the_chin_and_opens_the_mouth(head: Head) -> None:
    delta = target(head, "jawOpen")
    chin = chin_vertex(head)
    assert -0.05 < delta[chin, 1] < -0.015  # a few centimetres down
    assert delta[chin, 2] < 0.0  # and back: a rotation about the hinge
    rest = loop_area_xy(head.positions[head.mouth_loop])
    opened = loop_area_xy((head.positions + delta)[head.mouth_loop])
    assert opened > 2e-4 and opened > 5.0 * rest  # cm^2 of opening from a parted slit
    loop = head.mouth_loop
    lower = loop[len(loop) // 2 + 1 :]  # the lower lip rim turns rigidly with the jaw
    before = np.linalg.norm(head.positions[lower, None] - head.positions[None, lower], axis=-1)
    moved = head.positions[lower] + delta[lower]
    after = np.linalg.norm(moved[:, None] - moved[None], axis=-1)
    assert np.allclose(before, after, atol=1e-9)


def test_mouth_close_keeps_lips_together_with_jaw_open(head: Head) -> None:
    both = head.positions + target(head, "jawOpen") + target(head, "mouthClose")
    opened = loop_area_xy((head.positions + target(head, "jawOpen"))[head.mouth_loop])
    assert loop_area_xy(both[head.mouth_loop]) < 0.25 * opened


@pytest.mark.parametrize("k, name", [(0, "eyeBlinkLeft"), (1, "eyeBlinkRight")])
def test_blink_closes_the_lid_over_the_eyeball(head: Head, k: int, name: str) -> None:
    loop = head.eye_loops[k]
    half = len(loop) // 2
    upper, lower = loop[1:half], loop[half + 1 :][::-1]  # same columns, corner to corner
    centre = head.joint_translations[k + 1]
    closed = head.positions + target(head, name)
    assert np.all(head.positions[upper, 1] > centre[1])
    assert np.all(closed[upper, 1] < centre[1])  # the lid passes the eye centre's height
    assert np.linalg.norm(closed[upper] - closed[lower], axis=1).max() < 1.5e-3  # rims meet
    radius = np.linalg.norm(head.positions[eyeball(head, k)] - centre, axis=1).max()
    assert np.linalg.norm(closed[upper] - centre, axis=1).min() > radius  # in front of the eye
    assert loop_area_xy(closed[loop]) < 0.05 * loop_area_xy(head.positions[loop])


@settings(max_examples=20, deadline=None)
@given(t=st.floats(0.0, 1.0), look=st.floats(0.0, 1.0))
def test_lids_never_enter_the_eyeballs(t: float, look: float) -> None:
    head = HEAD
    weights = {"eyeBlinkLeft": t, "eyeBlinkRight": t, "eyeLookDownLeft": look}
    pos = head.positions + sum(w * target(head, n) for n, w in weights.items())
    skin = skin_vertices(head)
    for k in (0, 1):
        centre = head.joint_translations[k + 1]
        radius = np.linalg.norm(head.positions[eyeball(head, k)] - centre, axis=1).max()
        assert np.linalg.norm(pos[skin] - centre, axis=1).min() > radius


HEAD = procedural_head()


def test_smile_pulls_the_corner_up_and_back(head: Head) -> None:
    corner = head.mouth_loop[np.argmax(head.positions[head.mouth_loop, 0])]
    delta = target(head, "mouthSmileLeft")[corner]
    assert delta[1] > 2e-3 and delta[2] < -1e-3 and delta[0] > 0.0


def test_pucker_pushes_lips_forward_and_narrows(head: Head) -> None:
    loop = head.mouth_loop
    delta = target(head, "mouthPucker")[loop]
    assert delta[:, 2].mean() > 4e-3
    moved = head.positions[loop] + delta
    assert np.ptp(moved[:, 0]) < 0.85 * np.ptp(head.positions[loop, 0])


def test_brow_inner_up_raises_the_inner_brows(head: Head) -> None:
    p = head.positions
    eye_y = head.joint_translations[1, 1]
    inner = (np.abs(p[:, 0]) < 0.02) & (p[:, 1] > eye_y + 0.012) & (p[:, 2] > 0.05)
    assert target(head, "browInnerUp")[inner, 1].max() > 3e-3


def test_tongue_out_moves_the_tongue_forward(head: Head) -> None:
    tongue = head.region == REGIONS.index("tongue")
    delta = target(head, "tongueOut")
    assert delta[tongue, 2].max() > 0.02
    assert np.all(delta[~tongue] == 0.0)


def test_viseme_targets_are_arkit_sums(head: Head) -> None:
    for viseme in VISEME_SETS["oculus"]:
        expected = np.zeros_like(head.positions)
        for name, weight in OCULUS_ARKIT[viseme].items():
            expected += weight * head.target_positions[list(ARKIT_BLENDSHAPES).index(name)]
        assert np.allclose(target(head, "viseme_" + viseme), expected, atol=1e-15), viseme


# --- validation ---------------------------------------------------------------------------------


@pytest.mark.parametrize("resolution", [31, 33, 162, 0, True, 64.0, "64"])
def test_bad_resolution(resolution: object) -> None:
    with pytest.raises(ValidationError, match="resolution: expected an even integer"):
        procedural_head(resolution=resolution)  # type: ignore[arg-type]


def test_smallest_resolution_builds() -> None:
    small = procedural_head(resolution=32)
    assert small.positions.shape[0] < HEAD.positions.shape[0]
    assert np.all(np.isfinite(small.target_positions))


def test_head_rejects_bad_shapes(head: Head) -> None:
    with pytest.raises(ValidationError, match=r"head.normals: expected shape"):
        dataclasses.replace(head, normals=head.normals[:-1])
    with pytest.raises(ValidationError, match=r"head.indices: expected vertex ids"):
        dataclasses.replace(head, indices=head.indices + len(head.positions))
    with pytest.raises(ValidationError, match=r"head.target_names: expected unique"):
        names = ("jawOpen",) * len(head.target_names)
        dataclasses.replace(head, target_names=names)
