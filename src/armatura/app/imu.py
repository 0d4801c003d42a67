"""``armatura imu simulate | fuse``: IMU readings of a captured head, and a headset trace from
IMU readings (see ``docs/capture.md``, "Head-tracker fusion").

- :func:`run_simulate`: a BVH capture (in meters by the unit rule,
  :func:`armatura.app.units.read_bvh_in_meters`; its head found by the humanoid bone map) to
  the IMU readings a headset on that head would give (:func:`armatura.capture.imu_sim
  .simulate_imu` with the default :class:`~armatura.capture.imu_sim.ImuErrors`), ``duration``
  s long (the capture played forward and backward until it is), written as ``imu.csv``.
- :func:`run_fuse`: ``imu.csv`` to a VR trace (:mod:`armatura.io.trace_files`) of the head
  alone: the fused orientation, predicted ``predict`` s ahead, at ``fps`` Hz. An IMU gives no
  position, so the head is held at :data:`HEAD_POSITION`; the hand controllers are invalid
  throughout.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from armatura._checks import Float, positive
from armatura.anim.sample import sample
from armatura.app.outputs import check_outputs
from armatura.app.units import read_bvh_in_meters
from armatura.capture.fusion import fuse, predict
from armatura.capture.imu_sim import head_motion, simulate_imu
from armatura.errors import ValidationError
from armatura.io.imu_files import read_imu, write_imu
from armatura.io.trace_files import write_trace
from armatura.math import quat
from armatura.skeleton import local_to_model
from armatura.skeleton.bone_map import find_bone_map
from armatura.vr.trace import Trace

__all__ = ["HEAD_POSITION", "FuseResult", "SimulateResult", "capture_head", "run_fuse",
           "run_simulate"]  # fmt: skip

#: Where :func:`run_fuse` holds the head (meters): standing, at the room's origin.
HEAD_POSITION: Float = np.array([0.0, 1.6, 0.0])


def capture_head(path: str | os.PathLike[str]) -> tuple[str, Float, Float, Float]:
    """``(joint name, times (T,), rotations (T, 4), positions (T, 3))`` of a BVH capture's head
    joint, in meters, +Y up, world orientation."""
    p = Path(path)
    if p.suffix.lower() != ".bvh":
        raise ValidationError(f"{p}: expected a .bvh motion capture file, got {p.suffix!r}")
    data, _ = read_bvh_in_meters(p)
    head = find_bone_map(data.skeleton)["head"]
    times = np.arange(data.frame_count, dtype=np.float64) * float(data.frame_time)
    model = local_to_model(data.skeleton, sample(data.clip, data.skeleton, times))[:, head]
    return data.skeleton.names[head], times, quat.from_matrix(model[:, :3, :3]), model[:, :3, 3]


@dataclass(frozen=True, slots=True)
class SimulateResult:
    """What :func:`run_simulate` wrote: ``samples`` readings at ``rate`` Hz over ``duration``
    s from ``frames`` capture frames of joint ``head``."""

    output: Path
    head: str
    frames: int
    samples: int
    rate: float
    duration: float


def run_simulate(
    source: str | os.PathLike[str],
    output: str | os.PathLike[str],
    *,
    rate: float = 500.0,
    duration: float = 60.0,
    seed: int = 0,
) -> SimulateResult:
    """Write the simulated IMU readings of ``source``'s head to ``output`` (``.csv``)."""
    out = check_outputs(output=(output, (".csv",)))["output"]
    name, times, rotations, positions = capture_head(source)
    if times.size < 3:
        raise ValidationError(f"{source}: expected 3 or more frames, got {times.size}")
    sampled, q, accel = head_motion(
        times, rotations, positions, rate=positive(rate, "rate"),
        duration=positive(duration, "duration"),
    )  # fmt: skip
    readings = simulate_imu(sampled, q, accel, rng=np.random.default_rng(seed))
    write_imu(out, readings)
    return SimulateResult(out, name, times.size, sampled.size, rate, float(sampled[-1]))


@dataclass(frozen=True, slots=True)
class FuseResult:
    """What :func:`run_fuse` wrote: ``frames`` trace samples from ``samples`` IMU readings;
    the final gyro ``bias`` (rad/s) the filter learnt; the shares of samples whose tilt and
    yaw corrections were applied."""

    output: Path
    samples: int
    frames: int
    bias: Float
    tilt: float
    yaw: float


def run_fuse(
    source: str | os.PathLike[str],
    output: str | os.PathLike[str],
    *,
    predict_ahead: float = 0.0,
    fps: float = 90.0,
) -> FuseResult:
    """Fuse ``source`` (``imu.csv``) and write the head's trace to ``output`` (.csv or .json)."""
    out = check_outputs(output=(output, (".csv", ".json")))["output"]
    ahead = positive(predict_ahead, "predict", zero=True)
    readings = read_imu(source)
    fused = fuse(readings)
    rotations = predict(fused.rotations, fused.rates, ahead)
    times = readings.times
    grid = np.arange(times[0], times[-1] + 1e-9, 1.0 / positive(fps, "fps"))
    pick = np.unique(np.clip(np.searchsorted(times, grid), 0, times.size - 1))
    count = pick.size
    positions = np.full((count, 3, 3), np.nan)
    orientations = np.full((count, 3, 4), np.nan)
    positions[:, 0] = HEAD_POSITION
    orientations[:, 0] = rotations[pick]
    valid = np.zeros((count, 3), dtype=bool)
    valid[:, 0] = True
    write_trace(out, Trace(times[pick], positions, orientations, valid))
    return FuseResult(
        out, times.size, count, fused.bias[-1], float(fused.tilt.mean()), float(fused.yaw.mean())
    )
