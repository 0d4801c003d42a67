"""``armatura markers simulate | solve``: optical markers from a capture, and a skeleton's
motion solved back from labelled markers (see ``docs/capture.md``, "Markers").

- :func:`run_simulate`: a BVH capture (in meters by the unit rule,
  :func:`armatura.app.units.read_bvh_in_meters`) to the markers of the marker set
  (:data:`armatura.capture.marker_set.MARKERS`) riding on it, spoiled by ``noise`` (meters),
  ``gaps`` (fraction lost) and ``swaps`` (label swaps), seeded; written as C3D (mm).
- :func:`run_solve`: a C3D file and a skeleton (a ``.bvh``, in meters by the unit rule) to the
  motion that fits the markers (:func:`armatura.capture.markers_solve.solve_markers`), the
  skeleton first scaled from the static trial (the first frames), written as BVH in meters at
  the C3D's rate; the residuals are reported against OpenSim's guidance. Markers the file
  lacks are treated as never seen; at least six of the set must be present. Samples farther
  than ``reject`` (5 cm) from the first solution are dropped as outliers (swapped labels).
"""

from __future__ import annotations

import os
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from armatura.anim.clip import Channel, Clip
from armatura.anim.sample import sample
from armatura.anim.track import Track
from armatura.app.outputs import check_outputs
from armatura.app.units import read_bvh_in_meters
from armatura.capture.marker_set import place_markers
from armatura.capture.markers_sim import simulate_markers
from armatura.capture.markers_solve import scaled, solve_markers, static_scale
from armatura.errors import ValidationError
from armatura.io import bvh
from armatura.io.c3d_files import MarkerTrajectories, read_c3d, write_c3d

__all__ = ["SimulateResult", "SolveResult", "run_simulate", "run_solve"]


def _bvh(path: str | os.PathLike[str]) -> tuple[bvh.Bvh, Path]:
    p = Path(path)
    if p.suffix.lower() != ".bvh":
        raise ValidationError(f"{p}: expected a .bvh file, got {p.suffix!r}")
    data, _ = read_bvh_in_meters(p)
    return data, p


@dataclass(frozen=True, slots=True)
class SimulateResult:
    """What :func:`run_simulate` wrote: ``frames`` frames of ``markers`` markers at ``rate``
    Hz, a share ``lost`` of the samples NaN."""

    output: Path
    frames: int
    markers: int
    rate: float
    lost: float


def run_simulate(
    source: str | os.PathLike[str],
    output: str | os.PathLike[str],
    *,
    noise: float = 0.005,
    gaps: float = 0.1,
    swaps: int = 0,
    seed: int = 0,
) -> SimulateResult:
    """Write the simulated markers of the capture ``source`` to ``output`` (``.c3d``)."""
    out = check_outputs(output=(output, (".c3d",)))["output"]
    data, _ = _bvh(source)
    placed = place_markers(data.skeleton)
    times = np.arange(data.frame_count, dtype=np.float64) * float(data.frame_time)
    pose = sample(data.clip, data.skeleton, times)
    positions = simulate_markers(
        data.skeleton, placed, pose, rng=np.random.default_rng(seed), noise=noise, gaps=gaps,
        swaps=swaps,
    )  # fmt: skip
    rate = 1.0 / float(data.frame_time)
    write_c3d(out, MarkerTrajectories(positions, placed.labels, rate))
    lost = float(np.isnan(positions).any(axis=2).mean())
    return SimulateResult(out, positions.shape[0], positions.shape[1], rate, lost)


@dataclass(frozen=True, slots=True)
class SolveResult:
    """What :func:`run_solve` wrote: ``frames`` frames solved from ``used`` markers of the set
    (``missing`` absent from the file), the skeleton scaled by ``scale``; the residuals'
    largest and RMS (meters) and whether they meet OpenSim's guidance; the samples
    ``rejected`` as outliers (farther than ``reject`` m: swapped labels)."""

    output: Path
    frames: int
    used: int
    missing: tuple[str, ...]
    scale: float
    max: float
    rms: float
    within_guidance: bool
    rejected: int


def run_solve(
    source: str | os.PathLike[str],
    skeleton_file: str | os.PathLike[str],
    output: str | os.PathLike[str],
    *,
    limits: bool = False,
    static_frames: int = 10,
    reject: float | None = 0.05,
) -> SolveResult:
    """Solve the markers of ``source`` (``.c3d``) on the skeleton of ``skeleton_file`` and
    write the motion to ``output`` (``.bvh``)."""
    out = check_outputs(output=(output, (".bvh",)))["output"]
    markers = read_c3d(source)
    data, _ = _bvh(skeleton_file)
    placed = place_markers(data.skeleton)
    index = {name: i for i, name in enumerate(markers.labels)}
    missing = tuple(name for name in placed.labels if name not in index)
    if len(placed.labels) - len(missing) < 6:
        raise ValidationError(
            f"{source}: expected 6 or more markers of the marker set, found "
            f"{len(placed.labels) - len(missing)} (labels like LASI, RASI, LKNE)"
        )
    obs = np.full((markers.positions.shape[0], len(placed.labels), 3), np.nan)
    for m, name in enumerate(placed.labels):
        if name in index:
            obs[:, m] = markers.positions[:, index[name]]
    factor = static_scale(data.skeleton, placed, obs, frames=static_frames)
    skeleton, placed = scaled(data.skeleton, placed, factor)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN frames
        solved = solve_markers(skeleton, placed, obs, limits=limits, reject=reject)
    times = np.arange(obs.shape[0], dtype=np.float64) / markers.rate
    root = int(np.flatnonzero(skeleton.parents < 0)[0])
    channels = [Channel(skeleton.names[root], "translation",
                        Track(times, solved.pose.translation[:, root]))]  # fmt: skip
    channels += [
        Channel(name, "rotation", Track(times, solved.pose.rotation[:, j]))
        for j, name in enumerate(skeleton.names)
    ]
    clip = Clip(Path(source).stem, tuple(channels))
    bvh.write(out, skeleton, clip, channels=data.channels, frame_time=1.0 / markers.rate)
    return SolveResult(
        out, obs.shape[0], len(placed.labels) - len(missing), missing, factor, solved.max,
        solved.rms, solved.within_guidance, int(solved.rejected.sum()),
    )  # fmt: skip
