"""Optical markers simulated from any clip: the placed marker set
(:mod:`armatura.capture.marker_set`) carried through forward kinematics
(:func:`armatura.skeleton.local_to_model`), then spoiled as cameras spoil them.

- ``noise``: isotropic Gaussian noise of that standard deviation (meters) on every sample;
- ``gaps``: the fraction of samples lost, as occlusion runs (each marker loses runs of
  ``gap_frames`` frames, on average, at random starts, until about that fraction is NaN);
- ``swaps``: the number of label swaps: two markers of the same frame range exchange labels
  for a short run (``gap_frames`` frames), as a labeller confuses neighbours.

All randomness comes from ``rng`` (``numpy.random.Generator``): the same seed gives the same
markers.
"""

from __future__ import annotations

import numpy as np

from armatura._checks import Float
from armatura.capture.marker_set import PlacedMarkers
from armatura.errors import ValidationError
from armatura.skeleton.fk import local_to_model
from armatura.skeleton.pose import Pose
from armatura.skeleton.skeleton import Skeleton

__all__ = ["marker_positions", "simulate_markers"]


def marker_positions(skeleton: Skeleton, placed: PlacedMarkers, pose: Pose | None = None) -> Float:
    """The exact marker positions ``(..., M, 3)`` of ``pose`` (rest when ``None``)."""
    model = local_to_model(skeleton, pose)
    m = model[..., placed.joints, :, :]
    return np.einsum("...mij,mj->...mi", m[..., :3, :3], placed.offsets) + m[..., :3, 3]


def simulate_markers(
    skeleton: Skeleton,
    placed: PlacedMarkers,
    pose: Pose,
    *,
    rng: np.random.Generator,
    noise: float = 0.0,
    gaps: float = 0.0,
    swaps: int = 0,
    gap_frames: int = 20,
) -> Float:
    """Markers ``(T, M, 3)`` of the clip's poses ``pose`` (shape ``(T,)``), spoiled (module
    docstring); lost samples are NaN."""
    if not isinstance(rng, np.random.Generator):
        raise ValidationError(f"rng: expected a numpy.random.Generator, got {type(rng).__name__}")
    if not (np.isfinite(noise) and noise >= 0):
        raise ValidationError(f"noise: expected a non-negative number of meters, got {noise!r}")
    if not (0 <= gaps < 1):
        raise ValidationError(f"gaps: expected a fraction in [0, 1), got {gaps!r}")
    if int(swaps) != swaps or swaps < 0:
        raise ValidationError(f"swaps: expected a non-negative integer, got {swaps!r}")
    if int(gap_frames) != gap_frames or gap_frames < 1:
        raise ValidationError(f"gap_frames: expected a positive integer, got {gap_frames!r}")
    if not isinstance(pose, Pose) or len(pose.shape) != 1:
        raise ValidationError("pose: expected a Pose of shape (T,)")
    out = marker_positions(skeleton, placed, pose)
    frames, count = out.shape[:2]
    out = out + rng.normal(scale=noise, size=out.shape) if noise > 0 else out.copy()
    for _ in range(int(swaps)):
        a, b = rng.choice(count, size=2, replace=False)
        start = int(rng.integers(0, max(frames - gap_frames, 1)))
        run = slice(start, start + int(gap_frames))
        out[run, [a, b]] = out[run, [b, a]]
    if gaps > 0:
        lost = np.zeros((frames, count), dtype=bool)
        runs = int(np.ceil(gaps * frames / gap_frames))
        starts = rng.integers(0, max(frames - 1, 1), size=(runs, count))
        lengths = rng.integers(1, 2 * gap_frames, size=(runs, count))
        hit = np.zeros((frames + 1, count), dtype=np.int64)
        cols = np.broadcast_to(np.arange(count), starts.shape)
        np.add.at(hit, (starts, cols), 1)
        np.add.at(hit, (np.minimum(starts + lengths, frames), cols), -1)
        lost = np.cumsum(hit, axis=0)[:frames] > 0
        out[lost] = np.nan
    return out
