"""Binding face channels to a mesh's morph targets by name."""

from __future__ import annotations

import numpy as np
import pytest

from armatura.errors import ValidationError
from armatura.face.bind import bind, target_key
from armatura.face.tracks import FaceTracks

T = np.array([0.0, 0.5, 1.0])


def _tracks(**channels: list[float]) -> FaceTracks:
    names = tuple(channels)
    return FaceTracks(T, names, np.array([channels[n] for n in names]).T)


@pytest.mark.parametrize(
    ("name", "key"),
    [
        ("blendShape1.jawOpen", "jawopen"),
        ("Face:Jaw_Open", "jawopen"),
        ("mouth-smile left", "mouthsmileleft"),
        ("viseme_aa", "visemeaa"),
    ],
)
def test_target_key(name: str, key: str) -> None:
    assert target_key(name) == key


def test_visemes_and_arkit_bind_by_name() -> None:
    tracks = _tracks(aa=[0.0, 1.0, 0.0], PP=[1.0, 0.0, 0.0], eyeBlinkLeft=[0.0, 0.0, 1.0])
    binding = bind(tracks, ["viseme_PP", "Eye_Blink_Left", "viseme_aa", "other"])
    np.testing.assert_allclose(binding.weights[:, 0], [1, 0, 0])
    np.testing.assert_allclose(binding.weights[:, 1], [0, 0, 1])
    np.testing.assert_allclose(binding.weights[:, 2], [0, 1, 0])
    np.testing.assert_allclose(binding.weights[:, 3], 0)
    assert dict(binding.bound) == {
        "aa": "viseme_aa",
        "PP": "viseme_PP",
        "eyeBlinkLeft": "Eye_Blink_Left",
    }
    assert binding.unbound == ()


def test_ready_player_me_spelling_of_ih_oh_ou() -> None:
    binding = bind(
        _tracks(ih=[1, 1, 1], oh=[0, 1, 0], ou=[0, 0, 1]), ["viseme_I", "viseme_O", "viseme_U"]
    )
    np.testing.assert_allclose(binding.weights, [[1, 0, 0], [1, 1, 0], [1, 0, 1]])


def test_visemes_spelled_as_arkit_on_an_arkit_face() -> None:
    # Oculus "ou" is jawOpen 0.15, mouthPucker 0.8, mouthFunnel 0.3 (visemes.OCULUS_ARKIT)
    binding = bind(_tracks(ou=[0.0, 1.0, 0.5]), ["jawOpen", "mouthPucker", "mouthFunnel", "x"])
    np.testing.assert_allclose(binding.weights[1], [0.15, 0.8, 0.3, 0.0])
    np.testing.assert_allclose(binding.weights[2], [0.075, 0.4, 0.15, 0.0])
    assert binding.expanded == ("ou",) and binding.bound == ()


def test_rhubarb_shapes_spelled_as_arkit() -> None:
    # Rhubarb D (wide open, AA) stands for Oculus aa: jawOpen 0.6
    binding = bind(_tracks(D=[0.0, 1.0, 0.0]), ["jawOpen"], viseme_set="rhubarb")
    np.testing.assert_allclose(binding.weights[:, 0], [0.0, 0.6, 0.0])


def test_overlapping_contributions_are_clamped() -> None:
    binding = bind(_tracks(aa=[1, 1, 1], jawOpen=[1, 1, 1]), ["jawOpen"])
    assert binding.weights.max() == 1.0


def test_unmatched_channels_are_reported() -> None:
    binding = bind(_tracks(aa=[1, 1, 1], cheekPuff=[1, 0, 0]), ["Key 1", "Key 2"])
    assert binding.unbound == ("aa", "cheekPuff") and not binding.weights.any()


def test_bind_bad_viseme_set() -> None:
    with pytest.raises(ValidationError, match="viseme_set"):
        bind(_tracks(aa=[1, 1, 1]), ["viseme_aa"], viseme_set="ipa")  # type: ignore[arg-type]
