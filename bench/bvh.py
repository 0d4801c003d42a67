"""BVH parsing: ``armatura.io.bvh.read`` against bvhio, on real and generated files.

bvhio has two readers, both of which read the whole file including the motion:

- ``readAsBvh``: the raw container (per-joint Euler keyframes), its cheapest full read;
- ``readAsHierarchy``: ``readAsBvh`` plus conversion to a joint hierarchy with quaternion
  keyframes, the closest match to what ours returns (a skeleton and a clip of rotation tracks).

The cross-check compares one joint's world position at one frame: ours via
``sample`` + ``local_to_model``, bvhio via ``loadPose(frame)`` + ``PositionWorld``. Both are in the
file's units and axes (no scale, no axis change).
"""

from __future__ import annotations

import itertools
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import bvhio
import numpy as np
from numpy.typing import NDArray

from _timing import Case, Config, Row, best_of, skipped

__all__ = ["cases", "tiled_bvh"]

GROUP = "bvh"
DATA = Path(__file__).resolve().parents[1] / "tests" / "data" / "bvh"
TILE_SOURCE = "cmu_131_01_start_walk_stop.bvh"


def tiled_bvh(source: Path, target: Path, frames: int) -> Path:
    """Write ``source`` with its motion lines repeated to ``frames`` frames, to ``target``."""
    lines = source.read_text().splitlines()
    at = next(i for i, line in enumerate(lines) if line.strip().startswith("Frames:"))
    header = [*lines[:at], f"Frames: {frames}", lines[at + 1]]
    motion = [line for line in lines[at + 2 :] if line.strip()]
    body = itertools.islice(itertools.cycle(motion), frames)
    target.write_text("\n".join([*header, *body]) + "\n")
    return target


def _our_reader() -> tuple[Callable[[str], Any] | None, str]:
    try:
        from armatura.io import bvh
    except ImportError as exc:
        return None, f"skipped: armatura.io.bvh not importable ({type(exc).__name__})"
    return bvh.read, ""


def _deepest_shared_joint(hierarchy: Any, names: tuple[str, ...]) -> str:
    layout = [(joint.Name, depth) for joint, _, depth in hierarchy.layout()]
    shared = [(depth, name) for name, depth in layout if name in names]
    return max(shared, key=lambda item: item[0])[1]


def _our_world_position(result: Any, name: str, frame: int) -> NDArray[np.float64]:
    from armatura.anim.sample import sample
    from armatura.skeleton import local_to_model

    skeleton, clip = result.skeleton, result.clip
    track = max((c.track for c in clip.channels), key=lambda tr: tr.key_count)
    pose = sample(clip, skeleton, np.array([track.times[frame]]))
    return local_to_model(skeleton, pose)[0, skeleton.index(name), :3, 3]


def _cross_check(ours: Any, hierarchy: Any, frame: int) -> tuple[float | None, str]:
    """Max abs difference of one joint's world position at ``frame``, and what was compared."""
    try:
        name = _deepest_shared_joint(hierarchy, tuple(ours.skeleton.names))
        mine = _our_world_position(ours, name, frame)
        hierarchy.loadPose(frame)
        joint = next(j for j, _, _ in hierarchy.layout() if j.Name == name)
        world = np.array(joint.PositionWorld, dtype=np.float64)
    except Exception as exc:  # the cross-check must never stop the benchmark
        return None, f"cross-check failed: {type(exc).__name__}: {exc}"
    return float(np.max(np.abs(mine - world))), f"{name} @ frame {frame}, file units"


def _parse(config: Config, path: Path, label: str) -> list[Row]:
    name = f"bvh read {label}"
    read, why = _our_reader()
    frames = bvhio.readAsBvh(str(path), loadKeyFrames=False).FrameCount
    name = f"{name} ({frames} fr)"
    as_bvh = best_of(lambda: bvhio.readAsBvh(str(path)), config)
    as_hierarchy = best_of(lambda: bvhio.readAsHierarchy(str(path)), config)
    if read is None:
        return [
            skipped(GROUP, name, "bvhio.readAsBvh", why, as_bvh),
            skipped(GROUP, name, "bvhio.readAsHierarchy", why, as_hierarchy),
        ]
    mine = best_of(lambda: read(str(path)), config)
    diff, what = _cross_check(mine.result, as_hierarchy.result, frames // 2)
    return [
        Row(
            GROUP,
            name,
            "bvhio.readAsBvh",
            mine.seconds,
            as_bvh.seconds,
            None,
            "raw Euler keyframes",
            (mine.runs, as_bvh.runs),
        ),
        Row(
            GROUP,
            name,
            "bvhio.readAsHierarchy",
            mine.seconds,
            as_hierarchy.seconds,
            diff,
            what,
            (mine.runs, as_hierarchy.runs),
        ),
    ]


def _file_case(path: Path) -> Callable[[Config], list[Row]]:
    return lambda config: _parse(config, path, path.stem)


def _tiled(config: Config) -> list[Row]:
    frames = 2_000 if config.quick else 10_000
    with tempfile.TemporaryDirectory(prefix="armatura-bench-") as tmp:
        path = tiled_bvh(DATA / TILE_SOURCE, Path(tmp) / f"tiled_{frames}.bvh", frames)
        return _parse(config, path, f"tiled {Path(TILE_SOURCE).stem}")


def cases(config: Config) -> list[Case]:
    files = sorted(DATA.glob("*.bvh"))
    if config.quick:
        files = [DATA / TILE_SOURCE]
    return [
        *(Case(GROUP, f"bvh_{path.stem}", _file_case(path)) for path in files),
        Case(GROUP, "bvh_tiled", _tiled),
    ]
