"""Head-tracker fusion: samples per second of :func:`armatura.capture.fusion.fuse`, batched over
N headsets, against Madgwick's filter in the ``ahrs`` package (``ahrs.filters.Madgwick``, one
headset, its own per-sample Python loop), and the accuracy figures of ``docs/capture.md``.

Input: the head of the CMU hop (cmu_131_03, tests/data) simulated as a 500 Hz IMU with the
default errors (:class:`armatura.capture.imu_sim.ImuErrors`), 10 s, copied to N headsets with
independent noise. Both filters take the same readings. Then the accuracy: 60 s of a seated
user looking around (yaw +-75 deg, the tests' ``looking_around``) and the four shared
captures' heads played back and forth to 60 s, orientation error RMS (degrees) of armatura's
filter and of Madgwick's (from ahrs's own first estimate, and from armatura's first
orientation), and armatura's at 20 and 50 ms latency with and without prediction.

Run: ``PYTHONPATH=src python bench/imu.py``.
"""

from __future__ import annotations

import time
import warnings
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from armatura.app.imu import capture_head
from armatura.capture.fusion import fuse, latency_error, predict
from armatura.capture.imu import ImuReadings
from armatura.capture.imu_sim import head_motion, simulate_imu
from armatura.capture.madgwick import madgwick

DATA = Path(__file__).resolve().parents[1] / "tests" / "data" / "bvh"
RATE = 500.0


def _rms(radians: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.degrees(radians) ** 2)))


def _timed(call: object) -> float:
    start = time.perf_counter()
    call()  # type: ignore[operator]
    return time.perf_counter() - start


def throughput() -> None:
    _, t, r, x = capture_head(DATA / "cmu_131_03_start_hop_stop.bvh")
    times, q, accel = head_motion(t, r, x, rate=RATE, duration=10.0)
    rng = np.random.default_rng(0)
    one = simulate_imu(times, q, accel, rng=rng)
    theirs = _timed(lambda: madgwick(one))
    peer = times.size / theirs
    print(f"{times.size} samples at {RATE:g} Hz per headset")
    print(f"ahrs Madgwick, 1 headset: {peer:,.0f} samples/s ({1e6 / peer:.1f} us per sample)")
    for count in (1, 10, 100, 1000):
        many = one if count == 1 else simulate_imu(
            times, np.broadcast_to(q, (count, *q.shape)),
            np.broadcast_to(accel, (count, *accel.shape)), rng=rng,
        )  # fmt: skip
        ours = _timed(lambda many=many: fuse(many))
        rate = count * times.size / ours
        step = 1e6 * ours / times.size
        print(f"armatura fuse, {count:4d} headsets: {rate:12,.0f} samples/s "
              f"({step:.1f} us per step), x{rate / peer:.1f} Madgwick")  # fmt: skip


def looking_around(seconds: float = 60.0) -> tuple[np.ndarray, np.ndarray]:
    t = np.arange(int(seconds * RATE) + 1) / RATE
    yaw = 1.0 * np.sin(0.5 * t) + 0.3 * np.sin(1.7 * t)
    pitch = 0.35 * np.sin(0.9 * t + 1.0)
    roll = 0.17 * np.sin(1.3 * t + 2.0)
    return t, Rotation.from_euler("YXZ", np.stack([yaw, pitch, roll], axis=-1)).as_quat()


def accuracy() -> None:
    rows = [("looking around (synthetic)", *looking_around())]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for path in sorted(DATA.glob("*.bvh")):
            _, t, r, x = capture_head(path)
            times, q, accel = head_motion(t, r, x, rate=RATE, duration=60.0)
            rows.append((path.stem, times, q, accel))
    print("\nRMS orientation error, degrees, 60 s at 500 Hz (default ImuErrors, seed 0)")
    print(
        "| head motion | armatura | Madgwick | Madgwick, same start | 20 ms late "
        "| 20 ms predicted | 50 ms late | 50 ms predicted |"
    )
    print("|---|---|---|---|---|---|---|---|")
    for name, times, q, *rest in rows:
        accel = rest[0] if rest else None
        readings: ImuReadings = simulate_imu(times, q, accel, rng=np.random.default_rng(0))
        got = fuse(readings)
        start = got.rotations[0]  # Madgwick starts where armatura's filter starts
        cells = [_rms(latency_error(times, got.rotations, q)),
                 _rms(latency_error(times, madgwick(readings), q)),
                 _rms(latency_error(times, madgwick(readings, initial=start), q))]  # fmt: skip
        for latency in (0.02, 0.05):
            cells.append(_rms(latency_error(times, got.rotations, q, latency)))
            ahead = predict(got.rotations, got.rates, latency)
            cells.append(_rms(latency_error(times, ahead, q, latency)))
        print(f"| {name} | " + " | ".join(f"{c:.2f}" for c in cells) + " |")


if __name__ == "__main__":
    throughput()
    accuracy()
