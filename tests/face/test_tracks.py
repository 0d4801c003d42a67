"""FaceTracks, combine and frame_times; Timings and Word normalization."""

from __future__ import annotations

import numpy as np
import pytest

from armatura.errors import ValidationError
from armatura.face.timings import Timings, Word, normalize_label
from armatura.face.tracks import FaceTracks, combine, frame_times


def test_frame_times_cover_the_duration() -> None:
    t = frame_times(1.0, 30.0)
    assert t.size == 31 and t[0] == 0.0 and t[-1] == pytest.approx(1.0)
    assert frame_times(1.01, 30.0)[-1] >= 1.01
    assert frame_times(0.0, 24.0).tolist() == [0.0]


@pytest.mark.parametrize(("duration", "fps"), [(-1.0, 30.0), (1.0, 0.0), (np.nan, 30.0)])
def test_frame_times_bad(duration: float, fps: float) -> None:
    with pytest.raises(ValidationError):
        frame_times(duration, fps)


def test_at_interpolates_linearly_and_holds_the_ends() -> None:
    tracks = FaceTracks(np.array([0.0, 1.0]), ("a",), np.array([[0.0], [1.0]]))
    got = tracks.at(np.array([-1.0, 0.25, 0.5, 2.0]))[:, 0]
    np.testing.assert_allclose(got, [0.0, 0.25, 0.5, 1.0])


def test_combine_adds_or_takes_max_and_clamps() -> None:
    t = np.array([0.0, 0.5, 1.0])
    a = FaceTracks(t, ("jawOpen", "x"), np.array([[0.2, 0.0], [0.7, 0.1], [0.9, 0.2]]))
    b = FaceTracks(t, ("jawOpen", "y"), np.array([[0.3, 1.0], [0.1, 1.0], [0.5, 1.0]]))
    added = combine([a, b])
    assert added.names == ("jawOpen", "x", "y")
    np.testing.assert_allclose(added.channel("jawOpen"), [0.5, 0.8, 1.0])
    np.testing.assert_allclose(combine([a, b], mode="max").channel("jawOpen"), [0.3, 0.7, 0.9])
    np.testing.assert_allclose(combine([a, b], clamp=False).channel("jawOpen"), [0.5, 0.8, 1.4])
    assert np.all(added.channel("absent") == 0)


def test_combine_resamples_onto_the_grid() -> None:
    a = FaceTracks(np.array([0.0, 2.0]), ("a",), np.array([[0.0], [1.0]]))
    got = combine([a], times=np.array([0.0, 1.0, 2.0]))
    np.testing.assert_allclose(got.channel("a"), [0.0, 0.5, 1.0])


def test_face_tracks_bad() -> None:
    with pytest.raises(ValidationError, match="expected shape"):
        FaceTracks(np.zeros(3), ("a",), np.zeros((2, 1)))
    with pytest.raises(ValidationError, match="unique"):
        FaceTracks(np.zeros(1), ("a", "a"), np.zeros((1, 2)))
    with pytest.raises(ValidationError, match="increasing"):
        FaceTracks(np.array([0.0, 0.0]), ("a",), np.zeros((2, 1)))
    with pytest.raises(ValidationError, match="finite"):
        FaceTracks(np.zeros(1), ("a",), np.full((1, 1), np.nan))
    with pytest.raises(ValidationError, match="at least one"):
        combine([])


@pytest.mark.parametrize(
    ("label", "want"),
    [("AH0", "AH"), ("ow1", "OW"), ("", "sil"), ("sp", "sil"), ("<sil>", "sil"), ("SIL", "sil")],
)
def test_normalize_label(label: str, want: str) -> None:
    assert normalize_label(label) == want


def test_timings_normalize_and_validate() -> None:
    t = Timings.from_arrays(["HH", "AH0", "sp"], [0.0, 0.1, 0.2], [0.1, 0.2, 0.4])
    assert t.labels == ("HH", "AH", "sil") and t.duration == pytest.approx(0.4)
    np.testing.assert_allclose(t.midpoints, [0.05, 0.15, 0.3])
    with pytest.raises(ValidationError, match="before it starts"):
        Timings.from_arrays(["A"], [0.2], [0.1])
    with pytest.raises(ValidationError, match="before the previous interval ends"):
        Timings.from_arrays(["A", "B"], [0.0, 0.05], [0.1, 0.2])
    with pytest.raises(ValidationError, match="negative start"):
        Timings.from_arrays(["A"], [-0.1], [0.1])
    with pytest.raises(ValidationError, match="one per label"):
        Timings.from_arrays(["A", "B"], [0.0], [0.1])
    with pytest.raises(ValidationError, match="alphabet"):
        Timings.from_arrays(["A"], [0.0], [0.1], "ipa")  # type: ignore[arg-type]


def test_rhubarb_labels_are_upper_cased_not_stripped() -> None:
    t = Timings.from_arrays(["x", "b"], [0.0, 0.1], [0.1, 0.2], "rhubarb")
    assert t.labels == ("X", "B")


def test_word_stress_per_phoneme() -> None:
    w = Word("hello", ("HH", "AH0", "L", "OW1"), (-1, 0, -1, 1))
    assert w.phonemes == ("HH", "AH", "L", "OW")
    with pytest.raises(ValidationError, match="one stress per phoneme"):
        Word("hi", ("HH", "AY"), (1,))
