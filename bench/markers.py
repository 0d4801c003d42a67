"""Skeletons solved from optical markers: frames per second of
:func:`armatura.capture.markers_solve.solve_markers` (batched Levenberg-Marquardt over frames)
against a per-frame ``scipy.optimize.least_squares`` (trust-region reflective, finite-difference
Jacobian, warm-started from the previous frame, one Python call per frame) on the same markers,
and the accuracy figures of ``docs/capture.md``: MPJPE of the bone-map joints against the
capture, marker residuals (largest, RMS) against OpenSim's guidance, beside the naive baseline
(the rest pose placed by a rigid fit of the hips markers).

Input: the four shared captures (tests/data/bvh, meters by the unit rule), every frame, the
40-marker set with 5 mm noise and 10% occlusion gaps (seed 0).

Run: ``PYTHONPATH=src python bench/markers.py``.
"""

from __future__ import annotations

import time
import warnings
from pathlib import Path

import numpy as np
from scipy.optimize import least_squares

from armatura.anim.sample import sample
from armatura.app.units import read_bvh_in_meters
from armatura.capture.marker_set import place_markers
from armatura.capture.markers_sim import marker_positions, simulate_markers
from armatura.capture.markers_solve import solve_markers
from armatura.math import quat
from armatura.skeleton.bone_map import find_bone_map
from armatura.skeleton.fk import local_to_model
from armatura.skeleton.pose import Pose

DATA = Path(__file__).parents[1] / "tests" / "data" / "bvh"


def _scipy_frames(skeleton, placed, obs, start_pose, count):
    """Per-frame least squares over rotation vectors of every joint and the root translation."""
    joints = len(skeleton.names)
    x = np.concatenate([quat.as_rotvec(start_pose.rotation).ravel(), start_pose.translation[0]])
    rest = skeleton.rest
    for t in range(count):
        seen = ~np.isnan(obs[t]).any(axis=1)

        def residual(v, t=t, seen=seen):
            rot = quat.from_rotvec(v[:-3].reshape(joints, 3))
            trans = rest.translation.copy()
            trans[0] = v[-3:]
            p = marker_positions(skeleton, placed, Pose(trans, rot, rest.scale))
            return (p[seen] - obs[t, seen]).ravel()

        x = least_squares(residual, x, method="trf").x
    return x


def main() -> None:
    print(f"{'capture':34s} {'frames':>6s} {'fps':>7s} {'scipy fps':>9s} {'ratio':>6s} "
          f"{'MPJPE cm':>8s} {'naive cm':>8s} {'max cm':>6s} {'RMS cm':>6s}")  # fmt: skip
    for path in sorted(DATA.glob("*.bvh")):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            data, _ = read_bvh_in_meters(path)
        skeleton = data.skeleton
        times = np.arange(data.frame_count) * data.frame_time
        pose = sample(data.clip, skeleton, times)
        placed = place_markers(skeleton)
        obs = simulate_markers(skeleton, placed, pose, rng=np.random.default_rng(0),
                               noise=0.005, gaps=0.1)  # fmt: skip
        start = time.perf_counter()
        solved = solve_markers(skeleton, placed, obs)
        ours = obs.shape[0] / (time.perf_counter() - start)
        count = 10
        start = time.perf_counter()
        _scipy_frames(skeleton, placed, obs, pose[0], count)
        peer = count / (time.perf_counter() - start)
        bones = sorted({skeleton.names.index(n) for n in find_bone_map(skeleton).names().values()})
        truth = local_to_model(skeleton, pose)[:, bones][..., :3, 3]
        got = local_to_model(skeleton, solved.pose)[:, bones][..., :3, 3]
        mpjpe = np.linalg.norm(truth - got, axis=-1).mean()
        naive_pose = solve_markers(skeleton, placed, obs, iterations=1, block=obs.shape[0])
        hips = local_to_model(skeleton, naive_pose.pose)[:, bones][..., :3, 3]
        rest_model = local_to_model(skeleton)[bones][:, :3, 3]
        naive = rest_model[None] - rest_model[0] + hips[:, :1]
        naive_error = np.linalg.norm(truth - naive, axis=-1).mean()
        print(f"{path.stem:34s} {obs.shape[0]:6d} {ours:7.0f} {peer:9.2f} {ours / peer:6.0f} "
              f"{mpjpe * 100:8.2f} {naive_error * 100:8.2f} {solved.max * 100:6.2f} "
              f"{solved.rms * 100:6.2f}")  # fmt: skip


if __name__ == "__main__":
    main()
