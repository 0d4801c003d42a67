"""Forward kinematics of a clip: ``armatura.skeleton.local_to_model`` against the alternatives.

The input is a random 31-joint skeleton in depth-first order (human-like: mostly chains, a few
branches) and a pose of ``T`` frames with random unit rotations. Peers:

- a per-frame Python loop doing the obvious thing for one frame at a time: for each joint, a
  4x4 from its quaternion and translation, then ``model[parent] @ local``. It is timed on fewer
  frames and extrapolated linearly to ``T`` (the row says how many frames were timed);
- pytransform3d's ``TemporalTransformManager`` with one ``NumpyTimeseriesTransform`` per joint,
  queried joint -> world at all frame times at once (its per-query ScLERP at exact key times
  is part of its cost);
- pytransform3d's static ``TransformManager``, rebuilt and queried per frame (timed on a few
  frames, extrapolated).

Ours runs under each engine (``[numba]``, ``[numba 1 thread]``, ``[numpy]``), into a fresh result
and into a reused buffer (``, out=``); the floors of the ``(T, J, 4, 4)`` output measured in the
same run (writing into an allocated array) are in the notes and in rows of their own
(``_kernel_rows``). ``fk_chain`` times :func:`armatura.skeleton.chain_to_model` over a clip.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from pytransform3d.transform_manager import (
    NumpyTimeseriesTransform,
    TemporalTransformManager,
    TransformManager,
)

from _kernel_rows import ENGINES, floor_rows, floors, timed_engines
from _timing import Case, Config, Peer, Row, Timed, best_of, max_abs, wxyz
from armatura.skeleton import Pose, Skeleton, chain_to_model, local_to_model

__all__ = ["cases"]

GROUP = "fk"
JOINTS = 31
Float = NDArray[np.float64]


def random_skeleton(rng: np.random.Generator, joint_count: int = JOINTS) -> Skeleton:
    """A random depth-first tree: each joint hangs off the previous one or one of its ancestors,
    usually the previous one (long chains, like limbs and spines)."""
    parents = [-1]
    stack = [0]
    for j in range(1, joint_count):
        if rng.uniform() < 0.75:
            depth = len(stack)
        else:
            depth = int(rng.integers(1, len(stack) + 1))
        del stack[depth:]
        parents.append(stack[-1])
        stack.append(j)
    offsets = rng.normal(scale=0.1, size=(joint_count, 3))
    names = [f"joint{j:02d}" for j in range(joint_count)]
    return Skeleton.from_offsets(names, np.array(parents), offsets)


def random_pose(rng: np.random.Generator, skeleton: Skeleton, frames: int) -> Pose:
    j = len(skeleton)
    translation = np.broadcast_to(skeleton.rest.translation, (frames, j, 3)).copy()
    translation[:, 0] += rng.normal(size=(frames, 3))
    rotation = rng.normal(size=(frames, j, 4))
    rotation /= np.linalg.norm(rotation, axis=-1, keepdims=True)
    return Pose(translation, rotation, np.ones((frames, j, 3)))


def _matrix4(q: Float, t: Float) -> Float:
    """One 4x4 from one unit quaternion (x, y, z, w) and one translation."""
    x, y, z, w = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y), t[0]],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x), t[1]],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y), t[2]],
            [0.0, 0.0, 0.0, 1.0],
        ]
    )


def loop_fk(parents: NDArray[np.int32], pose: Pose, frames: int) -> Float:
    """The per-frame, per-joint loop a user writes first; ``(frames, J, 4, 4)``."""
    j_count = len(parents)
    out = np.empty((frames, j_count, 4, 4))
    for f in range(frames):
        model = out[f]
        for j in range(j_count):
            local = _matrix4(pose.rotation[f, j], pose.translation[f, j])
            p = parents[j]
            model[j] = local if p < 0 else model[p] @ local
    return out


def _frame(j: int) -> str:
    return f"joint{j:02d}"


def temporal_manager_fk(parents: NDArray[np.int32], pose: Pose) -> Float:
    """pytransform3d: one time series per joint, every joint queried at all times at once."""
    frames, j_count = pose.rotation.shape[:2]
    times = np.arange(frames, dtype=np.float64)
    pqs = np.concatenate([pose.translation, wxyz(pose.rotation)], axis=-1)
    tm = TemporalTransformManager(strict_check=False, check=False)
    for j in range(j_count):
        parent = "world" if parents[j] < 0 else _frame(int(parents[j]))
        tm.add_transform(_frame(j), parent, NumpyTimeseriesTransform(times, pqs[:, j]))
    return np.stack(
        [tm.get_transform_at_time(_frame(j), "world", times) for j in range(j_count)], axis=1
    )


def static_manager_fk(parents: NDArray[np.int32], pose: Pose, frames: int) -> Float:
    """pytransform3d: a static TransformManager per frame; ``(frames, J, 4, 4)``."""
    j_count = len(parents)
    out = np.empty((frames, j_count, 4, 4))
    for f in range(frames):
        tm = TransformManager(strict_check=False, check=False)
        for j in range(j_count):
            parent = "world" if parents[j] < 0 else _frame(int(parents[j]))
            tm.add_transform(
                _frame(j), parent, _matrix4(pose.rotation[f, j], pose.translation[f, j])
            )
        for j in range(j_count):
            out[f, j] = tm.get_transform(_frame(j), "world")
    return out


def _extrapolated(
    config: Config,
    name: str,
    label: str,
    ours: Float,
    ours_s: float,
    runs: int,
    peer: Peer,
    frames: int,
    total: int,
) -> Row:
    timed = best_of(peer.fn, config)
    scale = total / frames
    note = f"timed {frames} frames, x{scale:g} to {total}" if frames < total else ""
    return Row(
        GROUP,
        name,
        label,
        ours_s,
        timed.seconds * scale,
        max_abs(ours[:frames], peer.result(timed.result)),
        "; ".join(n for n in (note, peer.note) if n),
        (runs, timed.runs),
    )


def _local_to_model(config: Config) -> list[Row]:
    rng = config.rng()
    frames = 1_000 if config.quick else 10_000
    skeleton = random_skeleton(rng)
    pose = random_pose(rng, skeleton, frames)
    parents = skeleton.parents
    name = f"fk local_to_model {frames}x{JOINTS}"
    engines = (*ENGINES, "numba 1 thread") if "numba" in ENGINES else ENGINES
    mine = timed_engines(lambda: local_to_model(skeleton, pose), config, engines)
    # into a reused buffer (out=), as the floors write theirs: past 32 MiB (the full case's
    # 40 MB) each fresh result is memory the system maps and clears anew
    buffer = np.empty((frames, JOINTS, 4, 4))
    reused = timed_engines(lambda: local_to_model(skeleton, pose, out=buffer), config, engines)
    mine.update({f"{engine}, out=": timed for engine, timed in reused.items()})
    loop_frames = 100 if config.quick else 1_000
    manager_frames = 10 if config.quick else 50
    peers = [
        (
            Peer("python loop, 4x4 per joint", lambda: loop_fk(parents, pose, loop_frames)),
            loop_frames,
        ),
        (
            Peer(
                "p3d TemporalTransformManager",
                lambda: temporal_manager_fk(parents, pose),
                note="check=False; all times per query",
            ),
            frames,
        ),
        (
            Peer(
                "p3d TransformManager per frame",
                lambda: static_manager_fk(parents, pose, manager_frames),
                note="check=False",
            ),
            manager_frames,
        ),
    ]
    timed_peers = [(p, n, best_of(p.fn, config)) for p, n in peers]
    any_result = next(iter(mine.values())).result
    floor = floors(config, any_result, madds=frames * JOINTS * 36)
    rows = []
    for engine, timed in mine.items():
        for p, n, other in timed_peers:
            row = _extrapolated(name, p, timed, other, n, frames)
            row.name = f"{name} [{engine}]"
            row.note = "; ".join(x for x in (row.note, floor.note(timed.seconds)) if x)
            rows.append(row)
    return rows + floor_rows(GROUP, name, mine, floor)


def _extrapolated(name: str, peer: Peer, mine: Timed, timed: Timed, frames: int, total: int) -> Row:
    scale = total / frames
    note = f"timed {frames} frames, x{scale:g} to {total}" if frames < total else ""
    return Row(
        GROUP,
        name,
        peer.label,
        mine.seconds,
        timed.seconds * scale,
        max_abs(mine.result[:frames], peer.result(timed.result)),
        "; ".join(n for n in (note, peer.note) if n),
        (mine.runs, timed.runs),
    )


def _chain(config: Config) -> list[Row]:
    """The chain form the IK solvers and the VR avatar use, over a whole clip: no peer
    computes it, so the rows are its floors (and the numpy path's time beside numba's)."""
    rng = config.rng()
    frames = 2_000 if config.quick else 20_000
    parents = np.array([-1, 0, 1, 2, 3, 4, 2, 6, 7, 8, 2, 10, 11, 12, -1, 14, 15, -1, 17, 18])
    count = len(parents)
    rotation = rng.normal(size=(frames, count, 4))
    rotation /= np.linalg.norm(rotation, axis=-1, keepdims=True)
    offsets = rng.normal(scale=0.2, size=(frames, count, 3))
    name = f"fk chain_to_model {frames}x{count}"
    mine = timed_engines(lambda: chain_to_model(parents, rotation, offsets), config)
    floor = floors(config, np.empty((frames, count, 7)), madds=frames * count * 34)
    return floor_rows(GROUP, name, mine, floor, "no peer computes chain FK; rows are floors")


def cases(config: Config) -> list[Case]:
    return [Case(GROUP, "fk", _local_to_model), Case(GROUP, "fk_chain", _chain)]
