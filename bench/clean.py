"""Cleaning filters: frames x channels per second, one batched call against a per-channel
scipy loop.

Usage (from the repository root)::

    PYTHONPATH=src python bench/clean.py [--quick]

The figure: a capture of ``T`` frames at 120 Hz and ``J`` joints (noise). Rows: the vector
Butterworth (``butterworth``, 6 Hz, order 4) and Savitzky-Golay (``savitzky_golay``, 0.25 s,
degree 3) on ``(T, J, 3)`` in one call, against ``scipy.signal.sosfiltfilt`` /
``savgol_filter`` called once per scalar channel (what a per-joint port runs at); and the
quaternion Butterworth (``butterworth_quat``) on ``(T, J, 4)`` against the same filter run on
one joint at a time. Throughput is frames x channels (scalar channels for vectors, joints for
rotations) per second, best of 3 calls; ``ratio`` = batched / loop. Gap filling: markers
``(T, N, 3)`` with one gap each (each its own, or all at the same frames), through
:func:`fill_gaps`, against one CubicSpline per marker.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Callable
from pathlib import Path

if __name__ == "__main__":  # run as a script: find armatura's sources if it is not installed
    try:
        import armatura  # noqa: F401
    except ImportError:
        sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "src"))

import numpy as np
from scipy import signal
from scipy.interpolate import CubicSpline

from armatura.capture.clean import butterworth, butterworth_quat, savitzky_golay
from armatura.capture.clean_gaps import fill_gaps
from armatura.math import quat

RATE = 120.0


def _best(call: Callable[[], object], repeats: int = 3) -> float:
    call()
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        call()
        times.append(time.perf_counter() - start)
    return min(times)


def _row(name: str, work: int, batched: float, loop: float) -> None:
    print(f"{name:<34} {work / batched:>14,.0f} {work / loop:>14,.0f} {loop / batched:>8.1f}")


def main(quick: bool = False) -> None:
    frames, joints = (1200, 31) if quick else (6000, 62)
    rng = np.random.default_rng(0)
    x = rng.normal(size=(frames, joints, 3))
    q = quat.from_rotvec(np.cumsum(rng.normal(scale=0.02, size=(frames, joints, 3)), axis=0))
    sos = signal.butter(4, 6.0, fs=RATE, output="sos")
    print(f"{frames} frames at {RATE:g} Hz, {joints} joints")
    print(f"{'filter':<34} {'batched /s':>14} {'loop /s':>14} {'ratio':>8}")
    flat = x.reshape(frames, -1)
    scalars = frames * flat.shape[1]

    def bw_loop() -> None:
        for k in range(flat.shape[1]):
            signal.sosfiltfilt(sos, flat[:, k])

    _row("butterworth (T, J, 3)", scalars, _best(lambda: butterworth(x, RATE, cutoff=6.0)),
         _best(bw_loop))  # fmt: skip

    def sg_loop() -> None:
        for k in range(flat.shape[1]):
            signal.savgol_filter(flat[:, k], 31, 3)

    _row("savitzky_golay (T, J, 3)", scalars,
         _best(lambda: savitzky_golay(x, RATE, window=0.25, order=3)), _best(sg_loop))  # fmt: skip

    def quat_loop() -> None:
        for j in range(joints):
            butterworth_quat(q[:, j], RATE, cutoff=6.0)

    _row("butterworth_quat (T, J, 4)", frames * joints,
         _best(lambda: butterworth_quat(q, RATE, cutoff=6.0)), _best(quat_loop))  # fmt: skip
    t = np.arange(frames) / RATE
    markers = x.copy()
    starts = rng.integers(10, frames - 20, size=joints)
    for j, s in enumerate(starts):  # one 10-frame gap per marker, each in its own place
        markers[s : s + 10, j] = np.nan

    def spline_loop() -> None:
        for j in range(joints):
            ok = ~np.isnan(markers[:, j, 0])
            CubicSpline(t[ok], markers[ok, j], axis=0)(t[~ok])

    _row("fill_gaps (T, N, 3), own gaps", frames * joints,
         _best(lambda: fill_gaps(markers, t, max_gap=0.2)), _best(spline_loop))  # fmt: skip
    markers = x.copy()
    markers[100:110] = np.nan  # every marker hidden at once (a body occluded)
    _row("fill_gaps (T, N, 3), one shared gap", frames * joints,
         _best(lambda: fill_gaps(markers, t, max_gap=0.2)), _best(spline_loop))  # fmt: skip


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true", help="a smaller capture")
    main(parser.parse_args().quick)
