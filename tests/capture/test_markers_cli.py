"""``armatura markers simulate | solve`` from the command line: a capture's markers to C3D
(read back by the independent ``c3d`` package), solved back to a BVH whose joints match the
capture; errors are one line and leave no output behind."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np

from armatura.anim.sample import sample
from armatura.app.units import read_bvh_in_meters
from armatura.io import bvh
from armatura.io.c3d_files import MarkerTrajectories, read_c3d, write_c3d
from armatura.skeleton.bone_map import find_bone_map
from armatura.skeleton.fk import local_to_model
from assets import TEST_DATA
from cli_run import run_cli

HOP = TEST_DATA / "bvh" / "cmu_131_03_start_hop_stop.bvh"


def test_simulate_then_solve(tmp_path: Path) -> None:
    c3d_path, out = tmp_path / "markers.c3d", tmp_path / "solved.bvh"
    done = run_cli("markers", "simulate", str(HOP), "-o", str(c3d_path), "--noise", "0.005",
                   "--gaps", "0.1", "--swaps", "2", "--seed", "4")  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert "40 markers x 1102 frames at 120 Hz" in done.stdout
    markers = read_c3d(c3d_path)
    assert markers.positions.shape == (1102, 40, 3) and 0.07 < np.mean(~markers.valid) < 0.13
    done = run_cli("markers", "solve", str(c3d_path), "--skeleton", str(HOP), "-o", str(out))
    assert done.returncode == 0, done.stderr
    assert "within OpenSim's guidance" in done.stdout
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        truth, _ = read_bvh_in_meters(HOP)
    solved = bvh.read(out)  # written in meters
    times = np.arange(truth.frame_count) * truth.frame_time
    names = list(find_bone_map(truth.skeleton).names().values())
    a = local_to_model(truth.skeleton, sample(truth.clip, truth.skeleton, times))
    b = local_to_model(solved.skeleton, sample(solved.clip, solved.skeleton, times))
    ia = [truth.skeleton.names.index(n) for n in names]
    ib = [solved.skeleton.names.index(n) for n in names]
    mpjpe = np.linalg.norm(a[:, ia][..., :3, 3] - b[:, ib][..., :3, 3], axis=-1).mean()
    assert mpjpe < 0.02, mpjpe
    # the same job through armatura batch: the same motion. Compared on one second of the
    # simulated markers (the hop: gaps and noise as above), solved by both commands, so the
    # full capture is solved once (the solve is most of this test's time)
    short = tmp_path / "short"
    short.mkdir()
    write_c3d(short / "hop.c3d", MarkerTrajectories(markers.positions[760:880],
                                                    markers.labels, markers.rate))  # fmt: skip
    one = short / "hop.bvh"
    done = run_cli("markers", "solve", str(short / "hop.c3d"), "--skeleton", str(HOP),
                   "-o", str(one))  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert "120 frames from 40 markers" in done.stdout
    folder = tmp_path / "batch"
    done = run_cli("batch", "markers-solve", str(short / "*.c3d"), "--out", str(folder),
                   "--workers", "1", "--set", f"skeleton={HOP}")  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert (folder / "hop.bvh").read_bytes() == one.read_bytes()


def test_solve_errors_leave_nothing(tmp_path: Path) -> None:
    bad = tmp_path / "bad.c3d"
    bad.write_bytes(b"\x00" * 600)
    out = tmp_path / "out.bvh"
    done = run_cli("markers", "solve", str(bad), "--skeleton", str(HOP), "-o", str(out))
    assert done.returncode == 1 and done.stderr.count("\n") == 1 and "bad.c3d" in done.stderr
    assert not out.exists()
    done = run_cli("markers", "simulate", str(HOP), "-o", str(tmp_path / "m.txt"))
    assert done.returncode != 0 and not (tmp_path / "m.txt").exists()


def test_solve_a_file_that_crashes_ezc3d(tmp_path: Path) -> None:
    """A mutant that kills ezc3d's parser with a segmentation fault: one line, exit 1."""
    bad = TEST_DATA / "c3d" / "crash_mutant.c3d"
    out = tmp_path / "solved.bvh"
    done = run_cli("markers", "solve", str(bad), "--skeleton", str(HOP), "-o", str(out))
    assert done.returncode == 1 and done.stderr.count("\n") == 1, done.stderr
    assert "crash_mutant.c3d: not a readable C3D file" in done.stderr
    assert not out.exists()
