"""The procedural gait: its foot skating beside a captured walk's, and its generation time.

Usage (from the repository root)::

    PYTHONPATH=src python bench/gait.py [--quick]

Foot skating (:func:`armatura.motion.skating.clip_foot_skating`, printed in cm/s): each toe's
horizontal speed weighted by ``clamp(2 - 2^(h / 2.5 cm), 0, 1)`` on the motion resampled at
30 Hz, averaged over frames and feet. Rows: :func:`armatura.motion.generate_gait` on the
standard humanoid (4 s at 60 fps, ground ``y = 0``) at several speeds and, at 1.4 m/s, with each
emotion at intensity 1 as ``armatura gait --emotion NAME`` makes it; the bundled CMU walk
(131_01, meters, ground: each foot's lowest toe height over the clip); and the figure the gait
scored before its feet rolled (issue 15: the toe skimmed the floor at lift-off and landing).

Generation time: the best of a few calls generating 10 s (2 s with ``--quick``) at 60 fps, per
second of motion, at each speed.

There is no peer: no Python library generates a procedural gait (fairmotion, pymo and bvhio
read, write and edit captured motion; the motion-synthesis papers' models are learned networks
with weights, not libraries), so the captured walk is the reference, as in those papers.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from functools import partial
from pathlib import Path

if __name__ == "__main__":  # run as a script: find armatura's sources if it is not installed
    try:
        import armatura  # noqa: F401
    except ImportError:
        sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "src"))

from _timing import best_seconds
from armatura.app.bundled import bundled_motion
from armatura.app.units import read_bvh_in_meters
from armatura.motion import (
    GaitParams,
    clip_foot_skating,
    generate_gait,
    humanoid_skeleton,
    styled_gait_params,
)

__all__ = ["main"]

cold = partial(best_seconds, warm_up=False)  # the first call is timed too

SPEEDS = (0.8, 1.1, 1.4, 1.7, 2.0, 3.5)
EMOTIONS = ("sad", "happy", "angry", "afraid")
BEFORE = 10.5  # cm/s: `armatura gait --speed 1.4` before the foot roll (commit cbc2faa)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="shorter timing runs")
    args = parser.parse_args(argv)
    seconds, repeats = (2.0, 2) if args.quick else (10.0, 3)
    skeleton = humanoid_skeleton()
    data, _ = read_bvh_in_meters(bundled_motion())
    cmu = 100.0 * clip_foot_skating(data.skeleton, data.clip, ground="lowest")
    print("foot skating (cm/s; toe speed weighted by height, 30 Hz) and generation time")
    print(f"{'motion':<28}{'skating':>10}{'vs CMU':>9}{'ms / s of motion':>19}")
    print(f"{'CMU 131_01 walk (capture)':<28}{cmu:>10.2f}{1.0:>8.2f}x{'-':>19}")
    print(f"{'gait 1.4 m/s, before':<28}{BEFORE:>10.2f}{BEFORE / cmu:>8.2f}x{'-':>19}")
    for speed in SPEEDS:
        params = GaitParams(speed=speed)
        clip = generate_gait(skeleton, params, duration=4.0)
        skate = 100.0 * clip_foot_skating(skeleton, clip)
        took = cold(partial(generate_gait, skeleton, params, duration=seconds), repeats)
        label = f"gait {speed:g} m/s" + (" (run)" if params.running else "")
        print(f"{label:<28}{skate:>10.2f}{skate / cmu:>8.2f}x{1000 * took / seconds:>19.1f}")
    for emotion in EMOTIONS:
        styled = styled_gait_params(GaitParams(speed=1.4), emotion, 1.0)
        params = dataclasses.replace(styled, speed=1.4, cadence=None)
        skate = 100.0 * clip_foot_skating(skeleton, generate_gait(skeleton, params, duration=4.0))
        print(f"{'gait 1.4 m/s, ' + emotion:<28}{skate:>10.2f}{skate / cmu:>8.2f}x{'-':>19}")


if __name__ == "__main__":
    main()
