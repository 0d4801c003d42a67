"""Retargeting: armatura's retarget beside the naive baseline, on the CMU walk, and its time.

Usage (from the repository root)::

    PYTHONPATH=src python bench/retarget.py [--quick] [--rigify RIG.glb]

Targets: the Boxing_Toes skeleton (tests/data/bvh, T-pose, 1.73 m), the anonymous neutral
body (1.70 m, arms down) and, with ``--rigify``, Blender's Rigify human (the ``rig.glb`` that
``tests/tools/blender_rigify.py make`` writes; 161 joints, A-pose, 2 m). Rows per target:

- ``armatura``: :func:`armatura.capture.transfer.transfer` (rest-relative model-space rotations,
  root scaled by the leg-length ratio, contacts planted by IK);
- ``unplanted``: the same without the planting;
- ``naive``: local rotations copied by joint name (else by role), root translation unscaled
  (:func:`armatura.capture.transfer.naive_retarget`).

Figures: the bone direction error (degrees: the mean angle between each role bone on the
target and on the source, which a round trip cannot see: copying local rotations there and
back returns the source exactly even where the target's pose is wrong); the round trip
source -> target -> source, mean squared joint error over the character's height squared
(Aberman et al. 2020; over the role joints and over every joint);
foot skating of the target (cm/s, toe horizontal speed weighted by ``clamp(2 - 2^(h/H), 0,
1)``, H = 2.5 cm, ground each toe's lowest; the source's own is printed first); the time to
retarget the 994-frame clip (best of a few calls), frames/s.

There is no peer: of the PyPI packages named for retargeting that install for this Python,
``poselib-v2`` 0.0.1 is an empty package (an ``__init__.py`` alone), ``ohao`` 0.3.0 is the
client of a hosted service that needs credentials, and fairmotion, bvhtoolbox and pymo read,
write and edit motion but do not retarget; the naive baseline is the reference.
"""

from __future__ import annotations

import argparse
import itertools
import sys
import warnings
from collections.abc import Callable
from pathlib import Path

if __name__ == "__main__":  # run as a script: find armatura's sources if it is not installed
    try:
        import armatura  # noqa: F401
    except ImportError:
        sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "src"))

import numpy as np

from _timing import best_seconds
from armatura.anim import sample
from armatura.anim.record import record
from armatura.app.units import read_bvh_in_meters
from armatura.capture import (
    CHAINS,
    RetargetMap,
    character_height,
    naive_retarget,
    neutral_body,
    retarget_map,
    transfer,
)
from armatura.io import gltf
from armatura.motion.skating import clip_foot_skating
from armatura.skeleton import Pose, Skeleton, local_to_model
from armatura.skeleton.bone_map import find_bone_map

DATA = Path(__file__).resolve().parent.parent / "tests" / "data" / "bvh"


def _mse(skeleton: Skeleton, a: Pose, b: Pose, joints: list[int] | None) -> float:
    pa, pb = local_to_model(skeleton, a)[..., :3, 3], local_to_model(skeleton, b)[..., :3, 3]
    if joints is not None:
        pa, pb = pa[:, joints], pb[:, joints]
    return float(np.mean(np.sum((pa - pb) ** 2, -1)) / character_height(skeleton) ** 2)


def _direction_error(mapping: RetargetMap, pose: Pose, moved: Pose) -> float:
    """Mean angle (degrees) between each role bone (a role joint to the next role of its
    chain) on the target and on the source, over frames and bones: 0 when the target takes
    the source's pose, whatever the rest poses."""
    ps = local_to_model(mapping.source.skeleton, pose)[..., :3, 3]
    pt = local_to_model(mapping.target.skeleton, moved)[..., :3, 3]
    angles = []
    for chain in CHAINS:
        present = [r for r in chain if r in mapping.roles]
        for a, b in itertools.pairwise(present):
            ds = ps[:, mapping.source[b]] - ps[:, mapping.source[a]]
            dt = pt[:, mapping.target[b]] - pt[:, mapping.target[a]]
            ns, nt = np.linalg.norm(ds, axis=-1), np.linalg.norm(dt, axis=-1)
            if ns.min() < 1e-6 or nt.min() < 1e-6:
                continue
            cos = np.clip(np.sum(ds * dt, -1) / ns / nt, -1.0, 1.0)
            angles.append(np.degrees(np.arccos(cos)))
    return float(np.mean(angles))


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="Fewer timing repeats.")
    parser.add_argument("--rigify", type=Path, help="Blender's Rigify rig.glb as a target too.")
    args = parser.parse_args(argv)
    repeats = 1 if args.quick else 5
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        walk = read_bvh_in_meters(DATA / "cmu_131_01_start_walk_stop.bvh")[0]
        targets = {"Boxing_Toes": read_bvh_in_meters(DATA / "Boxing_Toes.bvh")[0].skeleton}
    targets["neutral body"] = neutral_body()
    if args.rigify is not None:
        targets["Rigify human"] = gltf.read(args.rigify).skeleton
    skeleton = walk.skeleton
    times = np.arange(walk.frame_count) * walk.frame_time
    pose = sample(walk.clip, skeleton, times)
    source = clip_foot_skating(skeleton, record("s", skeleton, times, pose), ground="lowest")
    bones = find_bone_map(skeleton)
    roles = list(bones.roles.values())
    print(f"CMU 131_01 walk: {times.size} frames, source foot skating {100 * source:.2f} cm/s")
    header = (
        f"{'target':<14} {'method':<10} {'bone deg':>8} {'MSE/h2 roles':>12} {'MSE/h2 all':>11}"
    )
    print(header + f" {'skating cm/s':>12} {'ms':>8} {'frames/s':>9}")
    for name, target in targets.items():
        forward = retarget_map(bones, find_bone_map(target))
        back = forward.inverse()
        runs: dict[str, Callable[..., Pose]] = {
            "armatura": lambda m=forward: transfer(m, pose, times).pose,
            "unplanted": lambda m=forward: transfer(m, pose, times, contacts=False).pose,
            "naive": lambda m=forward: naive_retarget(m, pose),
        }
        for method, run in runs.items():
            moved = run()
            if method == "naive":
                returned = naive_retarget(back, moved)
            else:
                returned = transfer(back, moved, times, contacts=False).pose
            skating = clip_foot_skating(target, record("t", target, times, moved), ground="lowest")
            seconds = best_seconds(run, repeats)
            print(
                f"{name:<14} {method:<10} {_direction_error(forward, pose, moved):>8.2f} "
                f"{_mse(skeleton, pose, returned, roles):>12.3g} "
                f"{_mse(skeleton, pose, returned, None):>11.3g} {100 * skating:>12.2f} "
                f"{1000 * seconds:>8.1f} {times.size / seconds:>9,.0f}"
            )


if __name__ == "__main__":
    main()
