"""``armatura imu simulate | fuse`` from the command line: a capture's head to ``imu.csv``, to
a head trace that ``armatura vr solve`` reads; the trace is the library's fusion; errors."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from armatura.app.imu import HEAD_POSITION, capture_head
from armatura.capture.fusion import fuse, latency_error, predict
from armatura.capture.imu_sim import head_motion
from armatura.io.imu_files import read_imu
from armatura.io.trace_files import read_trace
from assets import TEST_DATA
from cli_run import run_cli

HOP = TEST_DATA / "bvh" / "cmu_131_03_start_hop_stop.bvh"


def test_simulate_fuse_solve(tmp_path: Path) -> None:
    imu, trace = tmp_path / "imu.csv", tmp_path / "trace.csv"
    done = run_cli("imu", "simulate", str(HOP), "-o", str(imu), "--rate", "200",
                   "--duration", "12")  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert "head joint Head: 1102 capture frames -> 2401 IMU samples at 200 Hz" in done.stdout
    readings = read_imu(imu)
    assert readings.times.size == 2401 and readings.rate == 200.0
    done = run_cli("imu", "fuse", str(imu), "-o", str(trace), "--predict", "0.03", "--fps", "50")
    assert done.returncode == 0, done.stderr
    assert "head held at (0, 1.6, 0) m; hands invalid" in done.stdout
    got = read_trace(trace)
    assert got.valid[:, 0].all() and not got.valid[:, 1:].any()
    np.testing.assert_allclose(got.positions[:, 0], np.broadcast_to(HEAD_POSITION, (601, 3)))
    fused = fuse(readings)
    pick = np.searchsorted(readings.times, got.times)
    ahead = predict(fused.rotations, fused.rates, 0.03)[pick]
    np.testing.assert_allclose(np.abs(np.sum(got.rotations[:, 0] * ahead, axis=-1)), 1.0,
                               atol=1e-12)  # fmt: skip
    _, times, rotations, positions = capture_head(HOP)
    t, truth, _ = head_motion(times, rotations, positions, rate=200.0, duration=12.0)
    error = np.degrees(latency_error(t, predict(fused.rotations, fused.rates, 0.03), truth, 0.03))
    assert np.sqrt(np.mean(error[t[: error.size] > 2.0] ** 2)) < 10.0
    solved = tmp_path / "solved.bvh"
    done = run_cli("vr", "solve", str(trace), "-o", str(solved))
    assert done.returncode == 0, done.stderr
    assert solved.stat().st_size > 0


def test_errors_are_one_line(tmp_path: Path) -> None:
    missing = tmp_path / "missing.csv"
    done = run_cli("imu", "fuse", str(missing), "-o", str(tmp_path / "t.csv"))
    assert done.returncode == 1 and done.stderr.count("\n") == 1
    assert done.stderr.startswith("armatura: error: ")
    bad = tmp_path / "imu.csv"
    bad.write_text("time,gx\n")
    done = run_cli("imu", "fuse", str(bad), "-o", str(tmp_path / "t.csv"))
    assert done.returncode == 1 and f"{bad}:1:8: expected the header" in done.stderr
    done = run_cli("imu", "simulate", str(HOP), "-o", str(tmp_path / "imu.txt"))
    assert done.returncode == 1 and ".csv" in done.stderr
    assert not (tmp_path / "imu.txt").exists()
    done = run_cli("imu", "simulate", str(HOP), "-o", str(tmp_path / "i.csv"), "--rate", "-5")
    assert done.returncode == 1 and "rate: expected a positive" in done.stderr
