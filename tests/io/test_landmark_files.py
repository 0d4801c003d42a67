"""The landmark CSV: exact round trips, rows in any id order, one-line errors at file:line:col."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from armatura.errors import ParseError, ValidationError
from armatura.io.landmark_files import MAX_ID, Landmarks, read_landmarks, write_landmarks


def _write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "marks.csv"
    path.write_text(text, encoding="utf-8")
    return path


def test_round_trip_is_exact(tmp_path: Path) -> None:
    rng = np.random.default_rng(3)
    marks = Landmarks(
        np.array([0, 1, 2, 5, 9]),
        np.array([3, 17, 400, 4191]),
        rng.normal(0.0, 0.1, (5, 4, 3)) + np.array([0.0, 1.6, 0.0]),
    )
    back = read_landmarks(write_landmarks(tmp_path / "m.csv", marks))
    np.testing.assert_array_equal(back.frames, marks.frames)
    np.testing.assert_array_equal(back.ids, marks.ids)
    np.testing.assert_array_equal(back.positions, marks.positions)  # repr precision: exact
    np.testing.assert_allclose(back.times(30.0), [0.0, 1 / 30, 2 / 30, 5 / 30, 9 / 30])


def test_rows_of_a_frame_in_any_order_spaces_and_blank_lines(tmp_path: Path) -> None:
    path = _write(
        tmp_path,
        " frame , id ,x,y,z\r\n0,7,1,2,3\n0, 2 ,4,5,6\n\n1,2,-4,-5,-6\n1,7,1e-3,2.5,.5\n",
    )
    marks = read_landmarks(path)
    np.testing.assert_array_equal(marks.ids, [2, 7])
    np.testing.assert_array_equal(
        marks.positions, [[[4, 5, 6], [1, 2, 3]], [[-4, -5, -6], [1e-3, 2.5, 0.5]]]
    )


@pytest.mark.parametrize(
    ("text", "where", "words"),
    [
        ("frame,id,x,y\n0,1,0,0\n", ":1:1:", "expected the header frame,id,x,y,z"),
        ("frame,id,x,y,z\n", ":2:1:", "no landmarks"),
        ("frame,id,x,y,z\n0,1,0,0\n", ":2:8:", "expected 5 comma-separated fields"),
        ("frame,id,x,y,z\n0,1,0,0,0,9\n", ":2:11:", "expected 5 comma-separated fields"),
        ("frame,id,x,y,z\n-1,1,0,0,0\n", ":2:1:", "frame: expected an integer"),
        ("frame,id,x,y,z\n0.5,1,0,0,0\n", ":2:1:", "frame: expected an integer"),
        ("frame,id,x,y,z\n0,a,0,0,0\n", ":2:3:", "id: expected an integer"),
        (f"frame,id,x,y,z\n0,{MAX_ID},0,0,0\n", ":2:3:", "id: expected an integer"),
        ("frame,id,x,y,z\n0,1,0,nan,0\n", ":2:7:", "y: expected a finite number"),
        (
            "frame,id,x,y,z\n0,1,0,0,\n",
            ":2:9:",
            "z: expected a finite number of meters, got nothing",
        ),
        ("frame,id,x,y,z\n0,1,2e6,0,0\n", ":2:5:", "MAX_COORDINATE"),
        ("frame,id,x,y,z\n1,1,0,0,0\n0,1,0,0,0\n", ":3:1:", "frame 0 comes after frame 1"),
        ("frame,id,x,y,z\n0,1,0,0,0\n0,1,0,0,0\n", ":3:3:", "id 1 twice in frame 0"),
        ("frame,id,x,y,z\n0,1,0,0,0\n0,2,0,0,0\n1,1,0,0,0\n", ":4:1:", "frame 1 lacks id 2"),
        ("frame,id,x,y,z\n0,1,0,0,0\n1,1,0,0,0\n1,3,0,0,0\n", ":3:1:", "frame 1 has id 3"),
        ("\n\n", "", "empty file"),
    ],
)
def test_broken_files(tmp_path: Path, text: str, where: str, words: str) -> None:
    with pytest.raises(ParseError) as info:
        read_landmarks(_write(tmp_path, text))
    message = str(info.value)
    assert "\n" not in message
    assert where in message and words in message, message


def test_not_a_file(tmp_path: Path) -> None:
    with pytest.raises(ParseError, match="no such file"):
        read_landmarks(tmp_path / "missing.csv")


def test_landmarks_validate() -> None:
    with pytest.raises(ValidationError, match="frames: expected increasing"):
        Landmarks(np.array([1, 1]), np.array([0, 1, 2]), np.zeros((2, 3, 3)))
    with pytest.raises(ValidationError, match="ids: expected increasing"):
        Landmarks(np.array([0]), np.array([2, 1]), np.zeros((1, 2, 3)))
    with pytest.raises(ValidationError, match=r"positions: expected shape \(1, 2, 3\)"):
        Landmarks(np.array([0]), np.array([1, 2]), np.zeros((1, 3, 3)))
    with pytest.raises(ValidationError, match="fps: expected a positive"):
        Landmarks(np.array([0]), np.array([1]), np.zeros((1, 1, 3))).times(0.0)


def test_writer_refuses_other_suffixes(tmp_path: Path) -> None:
    marks = Landmarks(np.array([0]), np.array([1]), np.zeros((1, 1, 3)))
    with pytest.raises(ValidationError, match=r"expected a \.csv"):
        write_landmarks(tmp_path / "m.json", marks)
