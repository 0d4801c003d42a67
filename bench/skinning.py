"""Skinning throughput: ``armatura.skin.skin_lbs`` / ``skin_dqs`` against plain numpy.

No installed library skins a mesh to compare with (trimesh, pytransform3d, bvhio and
spatial-transform have no skinning; pygltflib only holds the accessors), so the peers are
the numpy a user would write: the blended ``(F, V, 4, 4)`` matrices by ``einsum`` over the
gathered palette, a per-influence matmul loop, ``np.linalg.inv`` for the normal matrices and a
per-influence dual-quaternion blend. The rig is a random 31-joint skeleton with ``V`` vertices
scattered around its bones, weighted by ``automatic_weights`` (4 influences), posed over ``F``
frames of moderate random joint rotations (10,000 x 100 full, 2,000 x 20 quick).

Ours runs under each engine (``[numba]``, ``[numpy]``; the SMPL-sized case also on one thread,
into a reused buffer (``out=``) and with float32 output); the notes give the floors of the
output measured in the same run (``_kernel_rows``): writing and copying an output-sized
array, and the case's multiply-adds at the machine's matrix product rate (LBS: 16 per vertex,
frame and coordinate).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from _kernel_rows import ENGINES, engine_rows, floor_rows, floors, timed_engines
from _timing import Case, Config, Peer, Row, best_of, max_abs
from armatura.math import quat, transform
from armatura.skeleton import Pose, Skeleton, local_to_model
from armatura.skin import automatic_weights, palette, skin_dqs, skin_lbs

__all__ = ["cases"]

GROUP = "skinning"
JOINTS = 31
Float = NDArray[np.float64]
NOTE = "no skinning peer installed; plain numpy"


def _rig(
    config: Config, size: tuple[int, int, int] | None = None
) -> tuple[Float, NDArray[np.int32], Float, Float, Float]:
    """``(positions, joints, weights, palette (F, J, 4, 4), normals)``.

    ``size`` is ``(vertices, frames, joints)``; by default 10,000 x 100 x 31 (quick: 2,000 x 20).
    """
    rng = config.rng()
    vertices, frames = (2_000, 20) if config.quick else (10_000, 100)
    joint_count = JOINTS
    if size is not None:
        vertices, frames, joint_count = size
    parents = [-1]
    for j in range(1, joint_count):  # the previous joint or, now and then, one of its ancestors
        chain = [j - 1]
        while parents[chain[-1]] >= 0:
            chain.append(parents[chain[-1]])
        parents.append(j - 1 if rng.uniform() < 0.8 else int(rng.choice(chain)))
    offsets = rng.normal(scale=0.2, size=(joint_count, 3))
    skeleton = Skeleton.from_offsets([f"j{j}" for j in range(joint_count)], parents, offsets)
    rest = local_to_model(skeleton)
    joint_positions = rest[:, :3, 3]
    bone = rng.integers(1, joint_count, vertices)
    t = rng.uniform(size=(vertices, 1))
    a, b = joint_positions[skeleton.parents[bone]], joint_positions[bone]
    positions = a + t * (b - a) + rng.normal(scale=0.04, size=(vertices, 3))
    joints, weights = automatic_weights(positions, joint_positions, skeleton.parents)
    rotation = quat.from_rotvec(rng.normal(scale=0.4, size=(frames, joint_count, 3)))
    translation = np.broadcast_to(skeleton.rest.translation, (frames, joint_count, 3))
    world = local_to_model(skeleton, Pose.from_arrays(translation, rotation))
    normals = rng.normal(size=(vertices, 3))
    return positions, joints, weights, palette(world, transform.inverse(rest)), normals


def numpy_einsum_lbs(p: Float, joints: NDArray[np.int32], w: Float, pal: Float) -> Float:
    """Blended matrices ``(F, V, 4, 4)`` from the gathered palette ``(F, V, I, 4, 4)``."""
    blended = np.einsum("vi,fvipq->fvpq", w, pal[:, joints])
    return np.einsum("fvab,vb->fva", blended[..., :3, :3], p) + blended[..., :3, 3]


def numpy_slot_lbs(p: Float, joints: NDArray[np.int32], w: Float, pal: Float) -> Float:
    """One matmul per influence slot, weighted and summed."""
    out = np.zeros((pal.shape[0], p.shape[0], 3))
    for i in range(joints.shape[1]):
        m = pal[:, joints[:, i]]  # (F, V, 4, 4)
        moved = (m[..., :3, :3] @ p[:, :, None])[..., 0] + m[..., :3, 3]
        out += w[:, i, None] * moved
    return out


def numpy_lbs_normals(
    p: Float, n: Float, joints: NDArray[np.int32], w: Float, pal: Float
) -> tuple[Float, Float]:
    """Blended matrices, then ``inv(A).T @ n`` per vertex and frame, renormalized."""
    blended = np.einsum("vi,fvipq->fvpq", w, pal[:, joints])
    out = np.einsum("fvab,vb->fva", blended[..., :3, :3], p) + blended[..., :3, 3]
    normal = np.einsum("fvba,vb->fva", np.linalg.inv(blended[..., :3, :3]), n)
    return out, normal / np.linalg.norm(normal, axis=-1, keepdims=True)


def numpy_dqs(p: Float, joints: NDArray[np.int32], w: Float, pal: Float) -> Float:
    """Per-influence dual quaternions, flipped into the heaviest influence's hemisphere."""
    real = quat.from_matrix(pal[..., :3, :3])  # (F, J, 4)
    pure = np.concatenate([pal[..., :3, 3], np.zeros((*pal.shape[:2], 1))], axis=-1)
    dual = 0.5 * quat.multiply(pure, real)
    pivot = real[:, joints[np.arange(len(joints)), np.argmax(w, axis=1)]]  # (F, V, 4)
    b_real = np.zeros((pal.shape[0], len(p), 4))
    b_dual = np.zeros_like(b_real)
    for i in range(joints.shape[1]):
        r, d = real[:, joints[:, i]], dual[:, joints[:, i]]
        s = np.where(np.sum(r * pivot, axis=-1, keepdims=True) < 0, -1.0, 1.0) * w[:, i, None]
        b_real += s * r
        b_dual += s * d
    length = np.linalg.norm(b_real, axis=-1, keepdims=True)
    b_real, b_dual = b_real / length, b_dual / length
    conj = b_real * [-1.0, -1.0, -1.0, 1.0]
    translation = 2.0 * quat.multiply(b_dual, conj)[..., :3]
    return quat.rotate(b_real, p) + translation


def _madds(p: Float, j: NDArray[np.int32], pal: Float) -> float:
    """LBS's multiply-adds: 4 per influence and coordinate (the sparse product's entries)."""
    return float(len(p) * len(pal) * j.shape[1] * 4 * 3)


def _lbs(config: Config) -> list[Row]:
    p, j, w, pal, _ = _rig(config)
    name = f"skin_lbs {len(p)} v x {len(pal)} f x {j.shape[1]} infl"
    return engine_rows(
        GROUP,
        name,
        config,
        lambda: skin_lbs(p, j, w, pal),
        [
            Peer(
                "numpy einsum, blended (F,V,4,4)", lambda: numpy_einsum_lbs(p, j, w, pal), note=NOTE
            ),
            Peer("numpy matmul per influence", lambda: numpy_slot_lbs(p, j, w, pal), note=NOTE),
        ],
        madds=_madds(p, j, pal),
    )


def _lbs_normals(config: Config) -> list[Row]:
    p, j, w, pal, n = _rig(config)
    name = f"skin_lbs + normals {len(p)} v x {len(pal)} f"
    return engine_rows(
        GROUP,
        name,
        config,
        lambda: skin_lbs(p, j, w, pal, normals=n),
        [
            Peer(
                "numpy einsum + linalg.inv",
                lambda: numpy_lbs_normals(p, n, j, w, pal),
                note="normals compared; " + NOTE,
            )
        ],
        diff=lambda ours, theirs: float(np.max(np.abs(ours[1] - theirs[1]))),
        madds=2 * _madds(p, j, pal),
        output=lambda result: result[0],
    )


def _dqs(config: Config) -> list[Row]:
    p, j, w, pal, _ = _rig(config)
    name = f"skin_dqs {len(p)} v x {len(pal)} f x {j.shape[1]} infl"
    return engine_rows(
        GROUP,
        name,
        config,
        lambda: skin_dqs(p, j, w, pal),
        [Peer("numpy dual quaternions per influence", lambda: numpy_dqs(p, j, w, pal), note=NOTE)],
    )


def _smpl_sized(config: Config) -> list[Row]:
    """The issue's case: an SMPL-sized body (6,890 vertices, 24 joints, 4 influences) over 200
    poses (20 quick), float64: ours under each engine (and the compiled path on one thread,
    and with float32 output), the plain numpy einsum, and the floors measured here on the
    same machine: writing the ``(F, V, 3)`` output once (``fill``, the least any skinning must
    do), copying an output-sized array (one read and one write of it) and the multiply-adds
    at the BLAS matrix product rate.
    """
    frames = 20 if config.quick else 200
    p, j, w, pal, _ = _rig(config, (6_890, frames, 24))
    name = f"skin_lbs SMPL-sized 6890 v x 24 j x {frames} poses"
    engines = (*ENGINES, "numba 1 thread") if "numba" in ENGINES else ENGINES
    mine = timed_engines(lambda: skin_lbs(p, j, w, pal), config, engines)
    # into a reused buffer (out=), as the floors write theirs (under 32 MiB glibc hands the
    # freed result back to the next call anyway: the two rows should agree)
    buffer = np.empty((frames, len(p), 3))
    reused = timed_engines(lambda: skin_lbs(p, j, w, pal, out=buffer), config, engines)
    mine.update({f"{engine}, out=": timed for engine, timed in reused.items()})
    einsum = best_of(lambda: numpy_einsum_lbs(p, j, w, pal), config)
    floor = floors(config, next(iter(mine.values())).result, madds=_madds(p, j, pal))
    rows = [
        Row(
            GROUP,
            f"{name} [{engine}]",
            "numpy einsum, blended (F,V,4,4)",
            timed.seconds,
            einsum.seconds,
            max_abs(timed.result, einsum.result),
            f"{NOTE}; {floor.note(timed.seconds)}",
            (timed.runs, einsum.runs),
        )
        for engine, timed in mine.items()
    ]
    rows += floor_rows(GROUP, name, mine, floor)
    narrow = timed_engines(lambda: skin_lbs(p, j, w, pal, dtype=np.float32), config, ENGINES)
    half = floors(config, next(iter(narrow.values())).result)
    for engine, timed in narrow.items():
        rows.append(
            Row(
                GROUP,
                f"{name} [{engine}, float32 out]",
                f"ours float64 [{engine}]",
                timed.seconds,
                mine[engine].seconds,
                max_abs(timed.result, mine[engine].result),
                f"float32 = the float64 result rounded once; {half.note(timed.seconds)}",
                (timed.runs, mine[engine].runs),
            )
        )
    return rows


def cases(config: Config) -> list[Case]:
    return [
        Case(GROUP, "skin_lbs_smpl", _smpl_sized),
        Case(GROUP, "skin_lbs", _lbs),
        Case(GROUP, "skin_lbs_normals", _lbs_normals),
        Case(GROUP, "skin_dqs", _dqs),
    ]
