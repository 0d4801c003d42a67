"""Gaze as ARKit eyeLook weights, checked with scipy rotations."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from armatura.errors import ValidationError
from armatura.face.eye_shapes import eye_look_tracks


def _look(yaw_deg: float, pitch_deg: float) -> np.ndarray:
    # yaw about +Y (toward +X), then pitch up: +Z goes to (sin y cos p, sin p, cos y cos p)
    return Rotation.from_euler("YX", [yaw_deg, -pitch_deg], degrees=True).as_quat()


def test_straight_ahead_is_all_zero() -> None:
    q = np.array([[0.0, 0.0, 0.0, 1.0]])
    assert not eye_look_tracks([0.0], q, q).weights.any()


def test_look_to_the_characters_left_is_out_for_the_left_eye_in_for_the_right() -> None:
    q = _look(15.0, 0.0)[None]
    tracks = eye_look_tracks([0.0], q, q)
    assert tracks.channel("eyeLookOutLeft")[0] == pytest.approx(0.5)
    assert tracks.channel("eyeLookInRight")[0] == pytest.approx(0.5)
    assert tracks.channel("eyeLookInLeft")[0] == 0 and tracks.channel("eyeLookOutRight")[0] == 0


def test_up_and_down_scale_and_clamp() -> None:
    up, down = _look(0.0, 12.5)[None], _look(0.0, -60.0)[None]
    assert eye_look_tracks([0.0], up, up).channel("eyeLookUpLeft")[0] == pytest.approx(0.5)
    assert eye_look_tracks([0.0], down, down).channel("eyeLookDownRight")[0] == 1.0


def test_bad_shapes() -> None:
    q = np.zeros((2, 4))
    q[:, 3] = 1
    with pytest.raises(ValidationError, match="expected shape"):
        eye_look_tracks([0.0], q, q)
    with pytest.raises(ValidationError, match="full_scale"):
        eye_look_tracks([0.0, 1.0], q, q, full_scale=(0.0, 1.0, 1.0))
