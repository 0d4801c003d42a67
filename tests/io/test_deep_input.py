"""Deep but valid input loads in linear time: a 20,000-node glTF parent chain, a 100,000-joint
BVH chain (and siblings), through the readers and the ``info`` / ``sample`` commands.

No timing assertions: these check that deep files load, give the right skeleton (an
independent closed form: the last joint of a chain of translations sits at the summed
offsets) and that nothing recurses per level. ``bench/deep.py`` prints the times.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from gltf_fixtures.builder import Builder, slide, write_gltf

from armatura.io import bvh, gltf
from armatura.skeleton.fk import local_to_model
from cli_run import run_cli

__all__ = ["bvh_chain", "bvh_siblings", "gltf_chain"]


def _offset(j: int) -> tuple[float, float, float]:
    """A small, joint-dependent offset (exact in binary: multiples of 1/8)."""
    return (float(j % 3) / 8, 1.0, float(j % 5) / 8)


def gltf_chain(path: Path, n: int, *, animated: bool = True) -> Path:
    """A ``.gltf`` of ``n`` nodes, each the child of the previous, node ``j`` translated by
    ``_offset(j)``; with ``animated`` a 2-key root translation clip in a ``data:`` buffer."""
    nodes: list[dict[str, object]] = []
    for j in range(n):
        node: dict[str, object] = {"name": f"n{j}", "translation": list(_offset(j))}
        if j + 1 < n:
            node["children"] = [j + 1]
        nodes.append(node)
    b = Builder()
    animations = [slide(b)] if animated else []
    doc, payload = b.finish()
    doc.update(scene=0, scenes=[{"nodes": [0]}], nodes=nodes)
    if animated:
        doc["animations"] = animations
    else:
        del doc["buffers"], doc["bufferViews"], doc["accessors"]
    return write_gltf(path, doc, payload, embed=True)


def _bvh(path: Path, n: int, chain: bool) -> Path:
    lines = ["HIERARCHY", "ROOT j0", "{", "OFFSET 0 0 0"]
    lines.append("CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation")
    for j in range(1, n):
        x, y, z = _offset(j)
        lines += [
            f"JOINT j{j}",
            "{",
            f"OFFSET {x} {y} {z}",
            "CHANNELS 3 Zrotation Xrotation Yrotation",
        ]
        if not chain:
            lines.append("}")
    lines += ["}"] * (n if chain else 1)
    lines += ["MOTION", "Frames: 2", "Frame Time: 0.5"]
    zeros = " ".join(["0"] * (3 * (n - 1)))
    lines += [f"0 0 0 0 0 0 {zeros}", f"1 0 0 0 0 0 {zeros}"]
    path.write_text("\n".join(lines) + "\n")
    return path


def bvh_chain(path: Path, n: int) -> Path:
    """A BVH of ``n`` joints nested in a chain (no End Site), 2 frames."""
    return _bvh(path, n, chain=True)


def bvh_siblings(path: Path, n: int) -> Path:
    """A BVH of a root and ``n - 1`` sibling joints under it, 2 frames."""
    return _bvh(path, n, chain=False)


def _summed_offsets(n: int) -> np.ndarray:
    """Model position of the last joint of the chain: the sum of every joint's offset."""
    j = np.arange(n)
    return np.array([np.sum(j % 3) / 8, float(n), np.sum(j % 5) / 8])


def test_gltf_chain_of_20000_nodes(tmp_path: Path) -> None:
    n = 20_000
    asset = gltf.read(gltf_chain(tmp_path / "chain.gltf", n))
    sk = asset.skeleton
    assert len(sk) == n
    assert sk.parents.tolist() == list(range(-1, n - 1))
    assert sk.names == tuple(f"n{j}" for j in range(n))
    model = local_to_model(sk, sk.rest)
    np.testing.assert_allclose(model[-1, :3, 3], _summed_offsets(n))
    assert asset.clips[0].name == "slide"


def test_gltf_chain_listed_leaf_first(tmp_path: Path) -> None:
    """Parents after their children in file order: reordered depth-first (the reader) and
    printed as a tree (``info``), neither pass by pass."""
    n = 3_000
    nodes = [{"name": f"n{j}"} for j in range(n)]
    for j in range(1, n):  # node j is the parent of node j - 1; node n - 1 is the root
        nodes[j]["children"] = [j - 1]
    doc = {"asset": {"version": "2.0"}, "nodes": nodes}
    path = tmp_path / "reversed.gltf"
    path.write_text(json.dumps(doc))
    asset = gltf.read(path)
    assert asset.skeleton.parents.tolist() == list(range(-1, n - 1))
    assert asset.skeleton.names == tuple(f"n{j}" for j in reversed(range(n)))
    assert asset.node_of_joint.tolist() == list(reversed(range(n)))
    info = run_cli("info", str(path))
    assert info.returncode == 0, info.stderr
    lines = info.stdout.splitlines()
    assert lines[1].endswith(f"{n - 1} n{n - 1}")
    assert lines[-5].lstrip().startswith("0 n0 (depth 2999, parent 1)")


def test_bvh_chain_of_100000_joints(tmp_path: Path) -> None:
    n = 100_000
    data = bvh.read(bvh_chain(tmp_path / "chain.bvh", n))
    sk = data.skeleton
    assert len(sk) == n
    assert sk.parents.tolist() == list(range(-1, n - 1))
    assert sk.names == tuple(f"j{j}" for j in range(n))
    assert data.frame_count == 2
    offsets = np.array([(0.0, 0.0, 0.0)] + [_offset(j) for j in range(1, n)])
    np.testing.assert_allclose(sk.rest.translation, offsets)
    model = local_to_model(sk, sk.rest)
    expected = _summed_offsets(n) - np.array(_offset(0))
    np.testing.assert_allclose(model[-1, :3, 3], expected)


def test_bvh_siblings_of_20000_joints(tmp_path: Path) -> None:
    n = 20_000
    data = bvh.read(bvh_siblings(tmp_path / "flat.bvh", n))
    assert data.skeleton.parents.tolist() == [-1] + [0] * (n - 1)
    assert data.skeleton.names[-1] == f"j{n - 1}"


def test_info_and_sample_on_a_deep_node_chain(tmp_path: Path) -> None:
    # 5,000 levels: far past the printed tree's depth; the 20,000-node read is tested above
    n = 5_000
    path = gltf_chain(tmp_path / "chain.gltf", n)
    info = run_cli("info", str(path))
    assert info.returncode == 0, info.stderr
    assert f"nodes: {n}" in info.stdout
    assert f"n{n - 1}" in info.stdout
    sampled = run_cli("sample", str(path), "--at", "0")
    assert sampled.returncode == 0, sampled.stderr
    nodes = json.loads(sampled.stdout)["samples"][0]["nodes"]
    assert [node["parent"] for node in nodes] == list(range(-1, n - 1))
    assert nodes[-1]["name"] == f"n{n - 1}"
    # at t = 0 the clip puts the root at the origin: the root's own offset drops out
    expected = _summed_offsets(n) - np.array(_offset(0))
    np.testing.assert_allclose(nodes[-1]["world_matrix"][12:15], expected)


def test_info_on_a_deep_bvh_chain(tmp_path: Path) -> None:
    path = bvh_chain(tmp_path / "chain.bvh", 5_000)
    info = run_cli("info", str(path))
    assert info.returncode == 0, info.stderr
    assert "joints: 5000" in info.stdout
    assert "j4999" in info.stdout
