"""The solver measured against real motion capture: the issue's acceptance figures.

Ground truth is forward kinematics of the sampled BVH (``local_to_model``), independent of the
solver; the trace is simulated from it with the default device offsets, which the solver
undoes."""

from __future__ import annotations

import numpy as np
import pytest

from armatura.anim import sample
from armatura.errors import ValidationError
from armatura.io import bvh
from armatura.skeleton import local_to_model
from armatura.vr.evaluate import body_parts, evaluate
from armatura.vr.rig import rig_from_skeleton
from assets import TEST_DATA

DATA = TEST_DATA / "bvh"
CMU = ("cmu_131_01_start_walk_stop", "cmu_131_03_start_hop_stop", "cmu_01_01_forward_jumps")
CMU_TO_METERS = 0.056444


def _capture(name: str) -> tuple[object, np.ndarray, np.ndarray]:
    data = bvh.read(DATA / f"{name}.bvh", scale=CMU_TO_METERS)
    times = np.arange(data.frame_count) * data.frame_time
    return (
        data.skeleton,
        local_to_model(data.skeleton, sample(data.clip, data.skeleton, times)),
        times,
    )


@pytest.fixture(scope="module", params=CMU)
def capture(request: pytest.FixtureRequest) -> tuple[object, np.ndarray, np.ndarray]:
    return _capture(request.param)


def test_issue_targets_on_the_cmu_captures(capture) -> None:  # type: ignore[no-untyped-def]
    skeleton, world, times = capture
    got, _, _ = evaluate(skeleton, world, times)
    assert got.finite and got.frames == len(times)
    assert got.hand_error_mm < 1.0  # where reachable
    assert got.upper_mpjpe_cm < 5.0
    assert got.mpjpe_cm < 10.0
    assert got.jitter_ratio < 1.5
    # no flips: the largest frame-to-frame elbow and knee angle changes stay near the capture's
    assert got.elbow_step_deg <= got.truth_elbow_step_deg + 10.0
    assert got.knee_step_deg <= got.truth_knee_step_deg + 12.0


def test_dropout_bursts_stay_finite_and_bounded(capture) -> None:  # type: ignore[no-untyped-def]
    skeleton, world, times = capture
    got, _, _ = evaluate(skeleton, world, times, dropout=0.2, rng=np.random.default_rng(5))
    assert got.finite
    assert got.dropped_share == pytest.approx(0.2, abs=0.02)
    # no joint moves further in one frame than the capture's fastest joint, plus 5 cm
    assert got.max_step_cm <= got.truth_max_step_cm + 5.0
    assert got.upper_mpjpe_cm < 10.0


def test_noise_is_smoothed() -> None:
    skeleton, world, times = _capture(CMU[0])
    noisy, _, _ = evaluate(skeleton, world, times, noise=0.003, rng=np.random.default_rng(1))
    assert noisy.finite and noisy.jitter_ratio < 1.5
    assert noisy.hand_error_mm < 30.0  # 3 mm noise, one-euro smoothed: lag dominates


def test_body_parts_split_the_cmu_skeleton() -> None:
    skeleton, _, _ = _capture(CMU[0])
    upper, lower = body_parts(rig_from_skeleton(skeleton))  # type: ignore[arg-type]
    names = skeleton.names  # type: ignore[attr-defined]
    assert {names[j] for j in lower} == {
        "Hips", "LHipJoint", "LeftHip", "LeftKnee", "LeftAnkle", "LeftToe",
        "RHipJoint", "RightHip", "RightKnee", "RightAnkle", "RightToe",
    }  # fmt: skip
    assert "Head" in {names[j] for j in upper} and "LeftWrist" in {names[j] for j in upper}
    assert not any(names[j].endswith("_End") for j in (*upper, *lower))


def test_evaluate_bad_shapes() -> None:
    skeleton, world, times = _capture(CMU[0])
    with pytest.raises(ValidationError, match="world"):
        evaluate(skeleton, world[:10], times)  # type: ignore[arg-type]
