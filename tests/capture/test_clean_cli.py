"""``armatura clean`` from the command line: a CMU capture and a noisy VR trace with a gap,
every method; one-line errors and no file after a failed run."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from armatura.anim import sample
from armatura.io import bvh
from armatura.io.trace_files import read_trace, write_trace
from armatura.math import quat
from armatura.skeleton.fk import model_positions
from armatura.vr.trace import Trace
from cli_run import run_cli

HOP = Path(__file__).parents[1] / "data" / "bvh" / "cmu_131_03_start_hop_stop.bvh"


def _positions(path: Path) -> np.ndarray:
    data = bvh.read(path)
    times = np.arange(data.frame_count) * data.frame_time
    return model_positions(data.skeleton, sample(data.clip, data.skeleton, times))


@pytest.mark.parametrize("method", ["butterworth", "savgol", "one-euro"])
def test_clean_a_capture(tmp_path: Path, method: str) -> None:
    out = tmp_path / "hop.bvh"
    done = run_cli("clean", str(HOP), "-o", str(out), "--method", method)
    assert done.returncode == 0, done.stderr
    assert "clean clip: 1102 frames" in done.stdout and method in done.stdout
    before, after = bvh.read(HOP), bvh.read(out)
    assert after.channels == before.channels and after.frame_count == before.frame_count
    assert after.frame_time == pytest.approx(before.frame_time)
    here, there = _positions(HOP), _positions(out)
    jerk = [np.mean(np.linalg.norm(np.diff(p, 3, axis=0), axis=-1)) for p in (here, there)]
    assert jerk[1] < jerk[0]  # smoother
    # the capture's own units (cgspeed inches / 0.45): within a few units of the capture
    assert np.mean(np.linalg.norm(there - here, axis=-1)) < (3.0 if method == "one-euro" else 0.5)


def _noisy_trace(path: Path) -> Trace:
    t = np.arange(360) / 90.0
    rng = np.random.default_rng(0)
    positions = np.stack([np.stack([np.sin(t + d), 1.5 + 0.1 * np.cos(2 * t), 0.3 * t], -1)
                          for d in range(3)], axis=1)  # fmt: skip
    rotations = quat.from_rotvec(np.stack([t, 0.5 * t, -t], -1)[:, None] * np.ones((1, 3, 1)))
    valid = np.ones((t.size, 3), bool)
    valid[100:110, 1] = False  # 0.12 s of the left hand lost
    noisy = Trace(t, positions + rng.normal(scale=0.003, size=positions.shape),
                  quat.multiply(quat.from_rotvec(rng.normal(scale=0.01, size=(t.size, 3, 3))),
                                rotations), valid)  # fmt: skip
    write_trace(path, noisy)
    return Trace(t, positions, rotations, np.ones((t.size, 3), bool))


def test_clean_a_trace_with_a_gap(tmp_path: Path) -> None:
    src, out = tmp_path / "trace.csv", tmp_path / "clean.json"
    truth = _noisy_trace(src)
    done = run_cli("clean", str(src), "-o", str(out), "--cutoff", "4", "--fill-gaps", "0.2")
    assert done.returncode == 0, done.stderr
    assert "10 samples filled, 0 gaps left" in done.stdout
    got, raw = read_trace(out), read_trace(src)
    assert got.valid.all()
    ok = raw.valid
    error_in = np.linalg.norm(raw.positions - truth.positions, axis=-1)[ok]
    error_out = np.linalg.norm(got.positions - truth.positions, axis=-1)
    assert np.mean(error_out[20:-20]) < 0.5 * np.mean(error_in)
    # the spline interpolates the noisy samples at the gap's ends: a 3 mm jitter at 90 Hz bends
    # it by up to 2.5 cm over 0.12 s
    assert np.max(error_out[100:110, 1]) < 0.03
    turn = quat.angle_between(got.rotations, truth.rotations)[20:-20]
    assert np.mean(turn) < 0.5 * np.mean(quat.angle_between(raw.rotations, truth.rotations)[ok])


def test_one_euro_holds_through_a_trace_gap(tmp_path: Path) -> None:
    src, out = tmp_path / "trace.json", tmp_path / "clean.csv"
    _noisy_trace(src)
    done = run_cli("clean", str(src), "-o", str(out), "--method", "one-euro")
    assert done.returncode == 0, done.stderr
    got = read_trace(out)
    np.testing.assert_array_equal(got.valid, read_trace(src).valid)


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (("--method", "median"), "--method: expected one of butterworth, savgol, one-euro"),
        (("--cutoff", "100"), "--cutoff: expected a frequency below the Nyquist"),
        (("--method", "savgol", "--window", "0.01"), "--window"),
        (("--order", "0"), "--order"),
    ],
)
def test_errors_are_one_line_and_leave_no_file(
    tmp_path: Path, args: tuple[str, ...], message: str
) -> None:
    out = tmp_path / "out.bvh"
    done = run_cli("clean", str(HOP), "-o", str(out), *args)
    assert done.returncode == 1 and not out.exists()
    assert done.stderr.startswith("armatura: error: ") and done.stderr.count("\n") == 1
    assert message in done.stderr, done.stderr


def test_trace_gaps_need_filling_for_the_zero_phase_filters(tmp_path: Path) -> None:
    src, out = tmp_path / "trace.csv", tmp_path / "out.csv"
    _noisy_trace(src)
    done = run_cli("clean", str(src), "-o", str(out))
    assert done.returncode == 1 and not out.exists()
    assert "10 device samples are invalid" in done.stderr and "--fill-gaps" in done.stderr
    wrong = run_cli("clean", str(src), "-o", str(tmp_path / "out.bvh"))
    assert wrong.returncode == 1 and "-o" in wrong.stderr
