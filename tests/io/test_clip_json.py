"""armatura-clip JSON: exact round trips, atomic writes, and one test per broken file."""

from __future__ import annotations

import json
import os
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from armatura.anim import Channel, Clip, Track
from armatura.anim.reduce import reduce_clip
from armatura.errors import (
    ArmaturaError,
    ArmaturaWarning,
    ParseError,
    UnsupportedError,
    ValidationError,
)
from armatura.io import bvh, clip_json
from armatura.skeleton import Skeleton
from assets import TEST_DATA

WALK = TEST_DATA / "bvh" / "cmu_131_01_start_walk_stop.bvh"


def assert_same(a: Clip, b: Clip) -> None:
    assert a.name == b.name and len(a.channels) == len(b.channels)
    for x, y in zip(a.channels, b.channels, strict=True):
        assert (x.target, x.path, x.track.interpolation) == (
            y.target,
            y.path,
            y.track.interpolation,
        )
        np.testing.assert_array_equal(x.track.times, y.track.times)
        np.testing.assert_array_equal(x.track.values, y.track.values)
        assert x.track.easing == y.track.easing
        if x.track.handles is None:
            assert y.track.handles is None
        else:
            np.testing.assert_array_equal(x.track.handles, y.track.handles)


def assert_same_skeleton(a: Skeleton, b: Skeleton) -> None:
    assert a.names == b.names
    np.testing.assert_array_equal(a.parents, b.parents)
    for key in ("translation", "rotation", "scale"):
        np.testing.assert_array_equal(getattr(a.rest, key), getattr(b.rest, key))


# --- round trips -----------------------------------------------------------------------------


@pytest.mark.parametrize("interpolation", ["linear", "cubicspline"])
def test_reduced_walk_round_trips_exactly(tmp_path: Path, interpolation: str) -> None:
    data = bvh.read(WALK, scale=0.056444)
    reduced = reduce_clip(data.clip, data.skeleton, tolerance=1e-2, interpolation=interpolation)
    path = tmp_path / "walk.json"
    clip_json.write(path, reduced.clip, data.skeleton)
    skeleton, clip = clip_json.read(path)
    assert skeleton is not None
    assert_same_skeleton(skeleton, data.skeleton)
    assert_same(clip, reduced.clip)
    assert json.loads(path.read_text())["format"] == "armatura-clip"


def test_without_skeleton_and_every_kind_of_track(tmp_path: Path) -> None:
    t = np.array([0.0, 0.25, 1.0 / 3.0])
    values = np.array([[1e-300, -0.0, 5e-324], [1.7976931348623157e308, 0.1, -2.5], [3, 4, 5]])
    channels = (
        Channel("a", "translation", Track(t, values, "step")),
        Channel("a", "scale", Track(t, values, "linear", easing=("quad_in", None))),
        Channel(
            "b", "rotation", Track(t, np.tile([0.0, 0.6, 0.0, 0.8], (3, 1)), "rotation_spline")
        ),
        Channel("c", "weights", Track(t, np.stack([values, values, values], 1), "cubicspline")),
        Channel(
            "d", "translation", Track(t, values, "bezier", handles=np.zeros((3, 2, 2, 3)) + 0.5)
        ),
        Channel('ünï "code"', "rotation", Track(t[:1], [[0.0, 0.0, 0.0, 1.0]])),
    )
    clip = Clip("every \u2728 kind", channels)
    path = tmp_path / "kinds.json"
    clip_json.write(path, clip)
    skeleton, back = clip_json.read(path)
    assert skeleton is None
    assert_same(back, clip)


def test_empty_clip(tmp_path: Path) -> None:
    clip_json.write(tmp_path / "e.json", Clip("", ()))
    assert clip_json.read(tmp_path / "e.json") == (None, Clip("", ()))


finite = st.floats(allow_nan=False, allow_infinity=False)


@settings(max_examples=50, deadline=None)
@given(
    hnp.arrays(np.float64, st.tuples(st.integers(1, 6), st.just(3)), elements=finite),
    st.lists(st.floats(0.001, 10.0), min_size=6, max_size=6),
    st.text(max_size=10),
)
def test_round_trip_is_exact(values: np.ndarray, steps: list[float], name: str) -> None:
    times = np.cumsum(steps)[: values.shape[0]]
    times = np.unique(times)[: values.shape[0]]
    clip = Clip(name, (Channel(name or "x", "translation", Track(times, values[: times.size])),))
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "c.json"
        clip_json.write(path, clip)
        assert_same(clip_json.read(path)[1], clip)


# --- writing ---------------------------------------------------------------------------------


def test_write_is_atomic(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    path = tmp_path / "c.json"
    path.write_text("good")

    def broken(src: str, dst: str) -> None:
        raise OSError("disk full")

    monkeypatch.setattr(os, "replace", broken)
    with pytest.raises(ArmaturaError, match=r"c\.json: cannot write the file \(disk full\)"):
        clip_json.write(path, Clip("c", ()))
    assert path.read_text() == "good"
    assert os.listdir(tmp_path) == ["c.json"]


def test_write_rejects_non_clips(tmp_path: Path) -> None:
    with pytest.raises(ValidationError, match="clip"):
        clip_json.write(tmp_path / "c.json", "clip")  # type: ignore[arg-type]
    with pytest.raises(ValidationError, match="skeleton"):
        clip_json.write(tmp_path / "c.json", Clip("c", ()), "skeleton")  # type: ignore[arg-type]


# --- reading broken files: one test per case -------------------------------------------------


def document(**changes: Any) -> dict[str, Any]:
    skeleton = {
        "names": ["root", "arm"],
        "parents": [-1, 0],
        "rest": {
            "translation": [[0, 0, 0], [0, 1, 0]],
            "rotation": [[0, 0, 0, 1], [0, 0, 0, 1]],
            "scale": [[1, 1, 1], [1, 1, 1]],
        },
    }
    channel = {
        "target": "arm",
        "path": "rotation",
        "interpolation": "linear",
        "times": [0.0, 0.5, 1.0],
        "values": [[0, 0, 0, 1], [0, 0, 0.6, 0.8], [0, 0, 1, 0]],
    }
    doc: dict[str, Any] = {"format": "armatura-clip", "version": 1, "name": "wave"}
    doc["skeleton"] = skeleton
    doc["channels"] = [dict(channel), {**channel, "path": "translation", "values": [[0] * 3] * 3}]
    for pointer, value in changes.items():
        *parents, last = pointer.split("__")
        node: Any = doc
        for part in parents:
            node = node[int(part)] if isinstance(node, list) else node[part]
        key: Any = int(last) if isinstance(node, list) else last
        if value is DELETE:
            del node[key]
        else:
            node[key] = value
    return doc


DELETE = object()


def broken(tmp_path: Path, payload: str | bytes) -> ParseError:
    path = tmp_path / "broken.json"
    path.write_bytes(payload if isinstance(payload, bytes) else payload.encode())
    with pytest.raises(ParseError) as info:
        clip_json.read(path)
    assert str(path) in str(info.value)
    return info.value


def test_the_valid_document_reads(tmp_path: Path) -> None:
    path = tmp_path / "ok.json"
    path.write_text(json.dumps(document()))
    skeleton, clip = clip_json.read(path)
    assert skeleton is not None and skeleton.names == ("root", "arm")
    assert [c.path for c in clip.channels] == ["rotation", "translation"]


CASES: dict[str, tuple[dict[str, Any], str, str]] = {
    # id: (changes, pointer, words in the message)
    "not_an_object": ({}, "/", "expected an object"),
    "wrong_format": ({"format": "gltf"}, "/format", "armatura-clip"),
    "format_missing": ({"format": DELETE}, "/", "missing field 'format'"),
    "version_a_string": ({"version": "1"}, "/version", "integer"),
    "version_a_boolean": ({"version": True}, "/version", "boolean"),
    "name_missing": ({"name": DELETE}, "/", "missing field 'name'"),
    "name_a_number": ({"name": 3}, "/name", "string"),
    "skeleton_missing": ({"skeleton": DELETE}, "/", "missing field 'skeleton'"),
    "skeleton_an_array": ({"skeleton": []}, "/skeleton", "object or null"),
    "names_not_strings": ({"skeleton__names": ["root", 7]}, "/skeleton/names/1", "string"),
    "parents_count": ({"skeleton__parents": [-1]}, "/skeleton/parents", "expected 2 entries"),
    "parent_out_of_range": ({"skeleton__parents": [-1, 5]}, "/skeleton/parents/1", "index < 1"),
    "parent_a_float": ({"skeleton__parents": [-1, 0.0]}, "/skeleton/parents/1", "-1 or"),
    "parents_out_of_order": ({"skeleton__parents": [1, -1]}, "/skeleton/parents/0", "index < 0"),
    "duplicate_names": ({"skeleton__names": ["a", "a"]}, "/skeleton", "appears twice"),
    "rest_missing": ({"skeleton__rest": DELETE}, "/skeleton", "missing field 'rest'"),
    "rest_rows": (
        {"skeleton__rest__translation": [[0, 0, 0]]},
        "/skeleton/rest/translation",
        "expected 2 entries",
    ),
    "rest_zero_rotation": (
        {"skeleton__rest__rotation": [[0, 0, 0, 1], [0, 0, 0, 0]]},
        "/skeleton/rest/rotation/1",
        "zero",
    ),
    "channels_an_object": ({"channels": {}}, "/channels", "array"),
    "channel_not_an_object": ({"channels__1": 5}, "/channels/1", "expected an object"),
    "target_missing": ({"channels__0__target": DELETE}, "/channels/0", "missing field 'target'"),
    "unknown_path": ({"channels__0__path": "colour"}, "/channels/0/path", "'colour'"),
    "unknown_interpolation": (
        {"channels__0__interpolation": "smooth"},
        "/channels/0/interpolation",
        "'smooth'",
    ),
    "times_not_an_array": ({"channels__0__times": 1.0}, "/channels/0/times", "array"),
    "times_empty": (
        {"channels__0__times": [], "channels__0__values": []},
        "/channels/0/times",
        "at least one key",
    ),
    "times_not_increasing": (
        {"channels__0__times": [0.0, 0.5, 0.5]},
        "/channels/0/times/2",
        "key 2 at 0.5 s is not after key 1",
    ),
    "time_a_string": ({"channels__0__times": [0, "0.5", 1]}, "/channels/0/times/1", "string"),
    "time_a_boolean": ({"channels__0__times": [0, True, 1]}, "/channels/0/times/1", "boolean"),
    "time_null": ({"channels__0__times": [0, None, 1]}, "/channels/0/times/1", "null"),
    "values_count": (
        {"channels__0__values": [[0, 0, 0, 1]] * 2},
        "/channels/0/values",
        "expected 3 keys (one per time), got 2",
    ),
    "value_width": (
        {"channels__1__values": [[0, 0, 0], [0, 0], [0, 0, 0]]},
        "/channels/1/values/1",
        "expected 3 entries, got 2",
    ),
    "value_not_an_array": (
        {"channels__1__values": [[0, 0, 0], 4, [0, 0, 0]]},
        "/channels/1/values/1",
        "expected an array",
    ),
    "value_too_deep": (
        {"channels__1__values": [[0, 0, 0], [0, [0], 0], [0, 0, 0]]},
        "/channels/1/values/1/1",
        "expected a number",
    ),
    "cubicspline_not_triplets": (
        {"channels__1__interpolation": "cubicspline"},
        "/channels/1/values/0/0",
        "expected an array",
    ),
    "weights_ragged": (
        {"channels__1__path": "weights", "channels__1__values": [[1], [1, 2], [1]]},
        "/channels/1/values/1",
        "expected 1 entries, got 2",
    ),
    "weights_empty": (
        {"channels__1__path": "weights", "channels__1__values": [[], [], []]},
        "/channels/1/values/0",
        "at least one weight",
    ),
    "zero_quaternion": (
        {"channels__0__values": [[0, 0, 0, 1], [0, 0, 0, 0], [0, 0, 0, 1]]},
        "/channels/0/values/1",
        "zero",
    ),
    "bezier_without_handles": (
        {"channels__1__interpolation": "bezier"},
        "/channels/1",
        "missing field 'handles'",
    ),
    "unknown_easing": (
        {"channels__1__easing": ["bouncy", None]},
        "/channels/1",
        "unknown easing 'bouncy'",
    ),
    "easing_a_number": ({"channels__1__easing": [1, None]}, "/channels/1/easing/0", "name"),
    "rotation_spline_translation": (
        {"channels__1__interpolation": "rotation_spline"},
        "/channels/1",
        "rotation",
    ),
    "duplicate_channel": (
        {"channels__1__path": "rotation", "channels__1__values": [[0, 0, 0, 1]] * 3},
        "/channels/1",
        "animated twice",
    ),
}


@pytest.mark.parametrize("case", list(CASES), ids=list(CASES))
def test_broken_document(tmp_path: Path, case: str) -> None:
    changes, pointer, words = CASES[case]
    doc: Any = [] if case == "not_an_object" else document(**changes)
    error = broken(tmp_path, json.dumps(doc))
    assert error.pointer == pointer
    assert words in error.message


@pytest.mark.parametrize(
    ("text", "pointer", "words"),
    [
        ("NaN", "/channels/1/values/1/2", "finite"),
        ("Infinity", "/channels/1/values/1/2", "finite"),
        ("-1e999", "/channels/1/values/1/2", "finite"),
    ],
    ids=["nan", "infinity", "overflow"],
)
def test_non_finite_numbers(tmp_path: Path, text: str, pointer: str, words: str) -> None:
    raw = json.dumps(document(channels__1__values=[[0, 0, 0], [0, 0, 12345], [0, 0, 0]]))
    error = broken(tmp_path, raw.replace("12345", text))
    assert (error.pointer, words in error.message) == (pointer, True)


def test_malformed_json_names_line_and_column(tmp_path: Path) -> None:
    error = broken(tmp_path, '{"format": "armatura-clip",\n  "version": 1,,\n}')
    assert (error.line, error.col) == (2, 16)
    assert "broken.json:2:16:" in str(error)


def test_truncated_json(tmp_path: Path) -> None:
    error = broken(tmp_path, json.dumps(document())[:-40])
    assert error.line == 1 and error.col is not None


def test_not_utf8(tmp_path: Path) -> None:
    error = broken(tmp_path, b'{"name": "\xff"}')
    assert (error.line, error.col) == (1, 11) and "UTF-8" in error.message


def test_integer_with_too_many_digits(tmp_path: Path) -> None:
    assert "decode" in broken(tmp_path, "[" + "9" * 5000 + "]").message


def test_deeply_nested(tmp_path: Path) -> None:
    assert "decode" in broken(tmp_path, "[" * 100_000 + "]" * 100_000).message


def test_missing_file(tmp_path: Path) -> None:
    with pytest.raises(ParseError, match="no such file"):
        clip_json.read(tmp_path / "nope.json")


def test_directory(tmp_path: Path) -> None:
    with pytest.raises(ParseError, match="directory"):
        clip_json.read(tmp_path)


def test_later_version_is_unsupported(tmp_path: Path) -> None:
    path = tmp_path / "v2.json"
    path.write_text(json.dumps(document(version=2)))
    with pytest.raises(UnsupportedError, match="version 2"):
        clip_json.read(path)


def test_non_unit_quaternion_is_renormalized_with_a_warning(tmp_path: Path) -> None:
    path = tmp_path / "q.json"
    path.write_text(
        json.dumps(document(channels__0__values=[[0, 0, 0, 2], [0, 0, 0, 1], [0, 0, 0, 1]]))
    )
    with pytest.warns(ArmaturaWarning, match="/channels/0/values"):
        _, clip = clip_json.read(path)
    np.testing.assert_array_equal(clip.channels[0].track.values[0], [0, 0, 0, 1])


@settings(max_examples=200, deadline=None)
@given(st.data())
def test_mangled_files_raise_only_armatura_errors(
    tmp_path_factory: Any, data: st.DataObject
) -> None:
    text = json.dumps(document())
    cut = data.draw(st.integers(0, len(text)))
    insert = data.draw(
        st.sampled_from(["", "0", "-", '"', "[", "]", "{", "}", ",", "null", "1e999"])
    )
    mangled = text[:cut] + insert + text[cut + data.draw(st.integers(0, 3)) :]
    path = tmp_path_factory.mktemp("m") / "m.json"
    path.write_text(mangled)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ArmaturaWarning)
        try:
            clip_json.read(path)
        except ArmaturaError:
            pass
