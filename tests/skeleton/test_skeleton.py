"""Skeleton validation, lookups, and the depth-first builder."""

from __future__ import annotations

import numpy as np
import pytest

from armatura.errors import ValidationError
from armatura.skeleton import Pose, Skeleton, build, local_to_model


def chain_skeleton() -> Skeleton:
    #      0 root
    #      ├─ 1 spine ─ 2 head
    #      └─ 3 leg ─ 4 foot ─ 5 toe
    offsets = [[0, 1, 0], [0, 0.5, 0], [0, 0.4, 0], [0.1, -0.1, 0], [0, -0.5, 0], [0, 0, 0.2]]
    return Skeleton.from_offsets(
        ["root", "spine", "head", "leg", "foot", "toe"], [-1, 0, 1, 0, 3, 4], offsets
    )


def test_lookups() -> None:
    s = chain_skeleton()
    assert s.index("foot") == 4
    assert s.resolve(-1) == 5
    assert s.chain("root", "toe") == [0, 3, 4, 5]
    assert s.chain(3, 5) == [3, 4, 5]
    assert s.subtree("leg") == range(3, 6)
    assert s.subtree("spine") == range(1, 3)
    assert s.ancestors("toe") == [4, 3, 0]
    assert list(s.children("root")) == [1, 3]
    assert list(s.depths()) == [0, 1, 2, 1, 2, 3]
    np.testing.assert_allclose(s.bone_lengths(), [0, 0.5, 0.4, np.hypot(0.1, 0.1), 0.5, 0.2])


def test_chain_not_descendant() -> None:
    with pytest.raises(ValidationError, match="not a descendant"):
        chain_skeleton().chain("spine", "toe")


def test_unknown_name() -> None:
    with pytest.raises(ValidationError, match="'nose' not found"):
        chain_skeleton().index("nose")


def test_parent_after_child_rejected() -> None:
    with pytest.raises(ValidationError, match=r"joint 1 'b' has parent 2"):
        Skeleton.from_offsets(["a", "b", "c"], [-1, 2, 0], np.zeros((3, 3)))


def test_not_depth_first_rejected() -> None:
    # breadth-first order satisfies parents[j] < j but splits subtrees
    with pytest.raises(ValidationError, match="depth-first"):
        Skeleton.from_offsets(list("abcde"), [-1, 0, 0, 1, 2], np.zeros((5, 3)))
    # a later child of an earlier subtree
    with pytest.raises(ValidationError, match="depth-first"):
        Skeleton.from_offsets(list("abcd"), [-1, 0, 0, 1], np.zeros((4, 3)))


def test_duplicate_names_rejected() -> None:
    with pytest.raises(ValidationError, match="'a' appears twice"):
        Skeleton.from_offsets(["a", "b", "a"], [-1, 0, 1], np.zeros((3, 3)))


def test_parent_count_mismatch() -> None:
    with pytest.raises(ValidationError, match="expected 3 entries"):
        Skeleton.from_offsets(["a", "b", "c"], [-1, 0], np.zeros((3, 3)))


def test_rest_pose_shape() -> None:
    with pytest.raises(ValidationError, match="rest"):
        Skeleton(("a", "b"), np.array([-1, 0]), Pose.identity(3))
    with pytest.raises(ValidationError, match="rest"):
        Skeleton(("a",), np.array([-1]), Pose.identity(1, (2,)))


def test_multiple_roots() -> None:
    s = Skeleton.from_offsets(["a", "b", "c"], [-1, 0, -1], np.eye(3))
    assert list(s.roots) == [0, 2]
    assert s.subtree("a") == range(0, 2)


def test_build_reorders_depth_first() -> None:
    names = ["foot", "root", "leg", "head", "spine"]
    parents = ["leg", None, "root", "spine", "root"]
    offsets = np.array([[0, -0.5, 0], [0, 1, 0], [0.1, 0, 0], [0, 0.4, 0], [0, 0.5, 0]])
    skel, order = build(names, parents, Pose.from_arrays(offsets))
    assert skel.names == ("root", "leg", "foot", "spine", "head")
    assert [names[o] for o in order] == list(skel.names)
    np.testing.assert_array_equal(skel.parents, [-1, 0, 1, 0, 3])
    np.testing.assert_allclose(skel.rest.translation, offsets[order])
    # world positions are the same as walking the unordered tree by hand
    pos = local_to_model(skel)[:, :3, 3]
    np.testing.assert_allclose(pos[skel.index("foot")], [0.1, 0.5, 0])
    np.testing.assert_allclose(pos[skel.index("head")], [0, 1.9, 0])


def test_build_cycle_rejected() -> None:
    with pytest.raises(ValidationError, match="cycle"):
        build(["a", "b", "c"], [-1, 2, 1])


def test_build_unknown_parent() -> None:
    with pytest.raises(ValidationError, match="unknown parent 'x'"):
        build(["a", "b"], [None, "x"])
