"""Tracked points (markers) on the stick-figure preview."""

from __future__ import annotations

import numpy as np
import pytest

from armatura.errors import ValidationError
from armatura.render.preview import render_frames

GREEN = np.array([0x1A, 0x98, 0x50])


def _green(frames: np.ndarray) -> np.ndarray:
    return (np.abs(frames.astype(int) - GREEN).sum(axis=-1) < 60).sum(axis=(1, 2))


def test_markers_are_drawn_and_lost_ones_are_not() -> None:
    rng = np.random.default_rng(0)
    pos = np.broadcast_to(rng.normal(size=(1, 4, 3)), (3, 4, 3))
    markers = np.stack([pos[:, 1] + [0.4, 0.0, 0.0], pos[:, 2] - [0.4, 0.0, 0.0]], axis=1)
    markers[1, 0] = np.nan  # lost on frame 1
    markers[2] = np.nan  # all lost on frame 2
    green = _green(render_frames(pos, [-1, 0, 1, 2], size=(160, 160), markers=markers))
    plain = _green(render_frames(pos, [-1, 0, 1, 2], size=(160, 160)))
    assert plain.tolist() == [0, 0, 0]
    assert green[0] > green[1] > green[2] == 0


@pytest.mark.parametrize("shape", [(2, 2, 3), (3, 2), (3, 2, 2)])
def test_bad_markers(shape: tuple[int, ...]) -> None:
    pos = np.zeros((3, 2, 3))
    pos[:, 1, 1] = 1.0
    with pytest.raises(ValidationError, match="markers"):
        render_frames(pos, [-1, 0], size=(64, 64), markers=np.zeros(shape))
