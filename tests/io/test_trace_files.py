"""The CSV and JSON trace files: round trips, the documented layout, and one test per broken input.

Hand-written files are checked against the values written in them; every error message is one
line that names the file and the place (``file:line:col`` for CSV, a JSON pointer for JSON).
"""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from armatura.errors import ArmaturaWarning, ParseError, ValidationError
from armatura.io.trace_files import read_trace, write_trace
from armatura.vr.trace import Trace

HEADER = "time,device,x,y,z,qx,qy,qz,qw"
Q = "0,0,0,1"


def random_trace(count: int, seed: int) -> Trace:
    rng = np.random.default_rng(seed)
    times = np.cumsum(rng.uniform(1e-4, 0.05, count)) - 0.3
    positions = rng.normal(size=(count, 3, 3)) * 10.0 ** rng.integers(-6, 3)
    rotations = Rotation.random(count * 3, random_state=seed).as_quat().reshape(count, 3, 4)
    valid = rng.uniform(size=(count, 3)) > 0.25
    positions[~valid] = np.nan
    rotations[~valid] = np.nan
    return Trace(times, positions, rotations, valid)


def assert_same(a: Trace, b: Trace) -> None:
    np.testing.assert_allclose(a.times, b.times, atol=1e-9, rtol=0)
    np.testing.assert_array_equal(a.valid, b.valid)
    np.testing.assert_allclose(a.positions[a.valid], b.positions[b.valid], atol=1e-9, rtol=0)
    np.testing.assert_allclose(a.rotations[a.valid], b.rotations[b.valid], atol=1e-9, rtol=0)
    assert np.isnan(b.positions[~b.valid]).all()


def write(tmp_path: Path, name: str, content: str | bytes) -> Path:
    path = tmp_path / name
    path.write_bytes(content.encode("utf-8") if isinstance(content, str) else content)
    return path


def parse_error(path: Path) -> ParseError:
    with pytest.raises(ParseError) as info:
        read_trace(path)
    assert "\n" not in str(info.value)
    assert str(info.value).startswith(str(path))
    return info.value


@pytest.mark.parametrize("suffix", [".csv", ".json"])
def test_round_trip(tmp_path: Path, suffix: str) -> None:
    trace = random_trace(50, 3)
    path = write_trace(tmp_path / f"trace{suffix}", trace)
    assert_same(trace, read_trace(path))


@settings(max_examples=25, deadline=None)
@given(st.integers(1, 30), st.integers(0, 10_000), st.sampled_from([".csv", ".json"]))
def test_round_trip_property(count: int, seed: int, suffix: str) -> None:
    trace = random_trace(count, seed)
    with tempfile.TemporaryDirectory() as folder:
        back = read_trace(write_trace(Path(folder) / f"t{suffix}", trace))
    assert_same(trace, back)  # times where no device is valid survive too


def test_csv_layout_by_hand(tmp_path: Path) -> None:
    # the controllers are sampled at other times than the headset, and the right one has a gap
    text = f"""{HEADER},valid
0.0,head,0,1.6,0,{Q},1
0.0,left,0.2,1.0,0.1,{Q},true
0.01,head,0,1.61,0,{Q},1
0.005,right,-0.2,1.0,0.1,0,0,0.7071067811865476,0.7071067811865476,TRUE
0.02,head,0,1.62,0,{Q},1
0.02,right,,,,,,,,0
0.015,left,0.25,1.0,0.1,{Q},false
"""
    trace = read_trace(write(tmp_path, "t.csv", text))
    np.testing.assert_array_equal(trace.times, [0.0, 0.005, 0.01, 0.015, 0.02])
    np.testing.assert_array_equal(
        trace.valid,
        [[1, 1, 0], [0, 0, 1], [1, 0, 0], [0, 0, 0], [1, 0, 0]],
    )
    np.testing.assert_array_equal(trace.positions[[0, 2, 4], 0, 1], [1.6, 1.61, 1.62])
    np.testing.assert_array_equal(trace.positions[1, 2], [-0.2, 1.0, 0.1])
    np.testing.assert_array_equal(trace.rotations[1, 2, 2:], [0.5**0.5, 0.5**0.5])
    assert np.isnan(trace.positions[3, 1]).all()  # the invalid left sample's values are dropped


def test_csv_without_valid_column(tmp_path: Path) -> None:
    text = f"{HEADER}\n0,head,1,2,3,{Q}\n0,left,4,5,6,{Q}\n0,right,7,8,9,{Q}\n"
    trace = read_trace(write(tmp_path, "t.csv", text))
    assert trace.valid.all()
    np.testing.assert_array_equal(trace.positions[0], [[1, 2, 3], [4, 5, 6], [7, 8, 9]])


def test_csv_spaces_crlf_bom_blank_lines(tmp_path: Path) -> None:
    text = f"\ufeff{HEADER}\r\n\r\n 0.5 , head , 1 , 2 , 3 , {Q}\r\n\n"
    trace = read_trace(write(tmp_path, "t.csv", text))
    assert trace.times.tolist() == [0.5]
    np.testing.assert_array_equal(trace.valid, [[True, False, False]])


def test_json_layout_by_hand(tmp_path: Path) -> None:
    doc = {
        "format": "armatura-trace",
        "version": 1,
        "samples": [
            {"time": 0, "device": "left", "position": [1, 2, 3], "rotation": [0, 0, 0, 1]},
            {"time": 0.5, "device": "head", "position": [0, 1.7, 0], "rotation": [0, 1, 0, 0]},
            {"time": 0.5, "device": "left", "valid": False, "position": None},
            {"time": 0.5, "device": "right", "valid": False},
        ],
        "comment": "other keys are ignored",
    }
    trace = read_trace(write(tmp_path, "t.json", json.dumps(doc)))
    np.testing.assert_array_equal(trace.times, [0.0, 0.5])
    np.testing.assert_array_equal(trace.valid, [[0, 1, 0], [1, 0, 0]])
    np.testing.assert_array_equal(trace.positions[0, 1], [1, 2, 3])
    np.testing.assert_array_equal(trace.rotations[1, 0], [0, 1, 0, 0])


def test_non_unit_quaternion_is_renormalized_with_a_warning(tmp_path: Path) -> None:
    path = write(tmp_path, "t.csv", f"{HEADER}\n0,head,0,0,0,0,0,0,2\n")
    with pytest.warns(ArmaturaWarning, match="renormalized"):
        trace = read_trace(path)
    np.testing.assert_array_equal(trace.rotations[0, 0], [0, 0, 0, 1])


# --- broken CSV files: (content, line, col, message) ---

BROKEN_CSV = {
    "empty": ("", None, None, "empty file"),
    "blank": ("\n  \n", None, None, "empty file"),
    "only_header": (f"{HEADER}\n", 2, 1, "no samples"),
    "bad_header": (f"time,dev,x,y,z,qx,qy,qz,qw\n0,head,0,0,0,{Q}\n", 1, 6, "expected the header"),
    "header_missing_column": ("time,device,x,y,z,qx,qy,qz\n", 1, None, "expected the header"),
    "few_fields": (f"{HEADER}\n0,head,0,0,0,0,0,1\n", 2, 19, "expected 9 comma-separated"),
    "many_fields": (f"{HEADER}\n0,head,0,0,0,{Q},1\n", 2, 22, "expected 9 comma-separated"),
    "unknown_device": (f"{HEADER}\n0,hip,0,0,0,{Q}\n", 2, 3, "expected head, left or right"),
    "non_number_time": (f"{HEADER}\nsoon,head,0,0,0,{Q}\n", 2, 1, "time: expected a number"),
    "non_number_position": (f"{HEADER}\n0,head,0,1.2.3,0,{Q}\n", 2, 10, "y: expected a finite"),
    "nan_in_valid_row": (f"{HEADER},valid\n0,head,0,0,nan,{Q},1\n", 2, 12, "z: expected a finite"),
    "inf_in_valid_row": (f"{HEADER}\n0,head,0,0,0,inf,0,0,1\n", 2, 14, "qx: expected a finite"),
    "empty_in_valid_row": (f"{HEADER}\n0,head,,0,0,{Q}\n", 2, 8, "x: expected a finite"),
    "text_in_invalid_row": (f"{HEADER},valid\n0,head,a,,,,,,,0\n", 2, 8, "nan or nothing"),
    "bad_valid_flag": (f"{HEADER},valid\n0,head,0,0,0,{Q},yes\n", 2, 22, "valid: expected 1, 0"),
    "zero_quaternion": (f"{HEADER}\n0,head,0,0,0,0,0,0,0\n", 2, 14, "zero quaternion"),
    "position_past_the_limit": (
        f"{HEADER}\n0,head,0,-1e308,0,{Q}\n",  # the solver's arithmetic would overflow to inf
        2,
        10,
        "y: expected a coordinate within 1,000,000 m (armatura.limits.MAX_COORDINATE), got -1e+308",
    ),
    "duplicate_sample": (
        f"{HEADER}\n0,head,0,0,0,{Q}\n0,left,0,0,0,{Q}\n0,head,1,0,0,{Q}\n",
        4,
        1,
        "duplicate sample of head at time 0.0",
    ),
    "decreasing_time": (
        f"{HEADER}\n1,right,0,0,0,{Q}\n0.5,head,0,0,0,{Q}\n0.5,right,0,0,0,{Q}\n",
        4,
        1,
        "right sample at 0.5 s comes after its sample at 1.0 s",
    ),
    "quoted_field": (f'{HEADER}\n"0",head,0,0,0,{Q}\n', 2, 1, "time: expected"),
    "underscore_number": (f"{HEADER}\n1_0,head,0,0,0,{Q}\n", 2, 1, "time: expected"),
}


@pytest.mark.parametrize("case", sorted(BROKEN_CSV))
def test_broken_csv(tmp_path: Path, case: str) -> None:
    content, line, col, message = BROKEN_CSV[case]
    err = parse_error(write(tmp_path, "t.csv", content))
    assert message in err.message
    assert err.line == line
    if col is not None:
        assert err.col == col


def test_csv_not_utf8(tmp_path: Path) -> None:
    err = parse_error(write(tmp_path, "t.csv", f"{HEADER}\n0,head,\xff".encode("latin-1")))
    assert (err.line, err.col) == (2, 8)
    assert "expected UTF-8 text, got byte 0xff" in err.message


def test_csv_nul_byte(tmp_path: Path) -> None:
    err = parse_error(write(tmp_path, "t.csv", f"{HEADER}\n0,he\x00ad,0,0,0,{Q}\n"))
    assert (err.line, err.col) == (2, 5)
    assert "NUL" in err.message


def test_csv_message_format(tmp_path: Path) -> None:
    path = write(tmp_path, "walk.csv", f"{HEADER}\n0,hip,0,0,0,{Q}\n")
    assert str(parse_error(path)) == f"{path}:2:3: device: expected head, left or right, got hip"


# --- broken JSON files: (document text, pointer, message) ---


def doc(*samples: object, **top: object) -> str:
    body = {"format": "armatura-trace", "version": 1, "samples": list(samples)}
    body.update(top)
    return json.dumps(body)


GOOD = {"time": 0, "device": "head", "position": [0, 0, 0], "rotation": [0, 0, 0, 1]}

BROKEN_JSON = {
    "not_an_object": ("[1, 2]", "/", "expected an object"),
    "wrong_format": (doc(format="gltf"), "/format", "expected 'armatura-trace'"),
    "missing_format": ('{"version": 1, "samples": []}', "/format", "expected 'armatura-trace'"),
    "wrong_version": (doc(version=2), "/version", "expected version 1"),
    "bool_version": (doc(version=True), "/version", "expected version 1"),
    "samples_not_array": (doc(samples={}), "/samples", "expected an array of samples"),
    "no_samples": (doc(), "/samples", "no samples"),
    "sample_not_object": (doc(GOOD, 3), "/samples/1", "expected an object"),
    "time_missing": (doc({**GOOD, "time": None}), "/samples/0/time", "expected a finite number"),
    "time_bool": (doc({**GOOD, "time": True}), "/samples/0/time", "expected a finite number"),
    "time_string": (doc({**GOOD, "time": "0"}), "/samples/0/time", "expected a finite number"),
    "time_huge_integer": (
        doc({**GOOD, "time": 10**400}),
        "/samples/0/time",
        "expected a finite number",
    ),
    "time_overflows_to_infinity": (
        doc(GOOD).replace('"time": 0', '"time": 1e999'),
        "/samples/0/time",
        "expected a finite number",
    ),
    "unknown_device": (doc({**GOOD, "device": "hip"}), "/samples/0/device", "'head', 'left'"),
    "position_short": (doc({**GOOD, "position": [0, 0]}), "/samples/0/position", "3 numbers"),
    "position_null_when_valid": (
        doc({**GOOD, "position": None}),
        "/samples/0/position",
        "3 numbers",
    ),
    "rotation_element_string": (
        doc({**GOOD, "rotation": [0, 0, "0", 1]}),
        "/samples/0/rotation/2",
        "expected a finite number",
    ),
    "position_past_the_limit": (
        doc({**GOOD, "position": [0, 0, 2e6]}),
        "/samples/0/position/2",
        "expected a coordinate within 1,000,000 m",
    ),
    "zero_quaternion": (
        doc({**GOOD, "rotation": [0, 0, 0, 0]}),
        "/samples/0/rotation",
        "zero quaternion",
    ),
    "valid_not_bool": (doc({**GOOD, "valid": 1}), "/samples/0/valid", "expected true or false"),
    "duplicate_sample": (doc(GOOD, GOOD), "/samples/1/time", "duplicate sample of head"),
    "decreasing_time": (
        doc({**GOOD, "time": 1}, {**GOOD, "time": 0.5}),
        "/samples/1/time",
        "comes after its sample at 1.0 s",
    ),
}


@pytest.mark.parametrize("case", sorted(BROKEN_JSON))
def test_broken_json(tmp_path: Path, case: str) -> None:
    content, pointer, message = BROKEN_JSON[case]
    err = parse_error(write(tmp_path, "t.json", content))
    assert message in err.message
    assert err.pointer == pointer


def test_json_nan_constant(tmp_path: Path) -> None:
    text = doc(GOOD).replace('"position": [0, 0, 0]', '"position": [NaN, 0, 0]')
    assert "NaN is not a number" in parse_error(write(tmp_path, "t.json", text)).message


def test_json_malformed(tmp_path: Path) -> None:
    err = parse_error(write(tmp_path, "t.json", '{"format": "armatura-trace",\n "version": }'))
    assert (err.line, err.col) == (2, 13)
    assert "malformed JSON" in err.message


def test_json_nested_too_deeply(tmp_path: Path) -> None:
    err = parse_error(write(tmp_path, "t.json", "[" * 100_000 + "]" * 100_000))
    assert "malformed JSON" in err.message


def test_json_not_utf8(tmp_path: Path) -> None:
    err = parse_error(write(tmp_path, "t.json", b'{"format": "\xc3\x28"}'))
    assert (err.line, err.col) == (1, 13)


def test_json_message_format(tmp_path: Path) -> None:
    path = write(tmp_path, "t.json", doc({**GOOD, "valid": 1}))
    assert str(parse_error(path)) == f"{path}:/samples/0/valid: expected true or false, got 1"


def test_unknown_suffix(tmp_path: Path) -> None:
    assert "expected a .csv or .json" in parse_error(write(tmp_path, "t.txt", HEADER)).message


def test_missing_file(tmp_path: Path) -> None:
    assert parse_error(tmp_path / "none.csv").message == "no such file"


def test_directory(tmp_path: Path) -> None:
    (tmp_path / "d.csv").mkdir()
    assert "is a directory" in parse_error(tmp_path / "d.csv").message


def test_large_csv_reads_linearly(tmp_path: Path) -> None:
    # 60 s at 90 Hz: reads in well under the test's budget; no quadratic step
    trace = random_trace(5400, 1)
    assert_same(trace, read_trace(write_trace(tmp_path / "big.csv", trace)))


def test_write_bad_suffix(tmp_path: Path) -> None:
    with pytest.raises(ValidationError, match=r"expected a \.csv or \.json"):
        write_trace(tmp_path / "t.txt", random_trace(3, 0))


def test_write_not_a_trace(tmp_path: Path) -> None:
    with pytest.raises(ValidationError, match="trace: expected a Trace"):
        write_trace(tmp_path / "t.csv", "trace")  # type: ignore[arg-type]


def test_write_is_atomic(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    path = write_trace(tmp_path / "t.csv", random_trace(3, 0))
    before = path.read_bytes()

    def broken_replace(src: object, dst: object) -> None:
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(os, "replace", broken_replace)
    with pytest.raises(Exception, match="cannot write the file"):
        write_trace(path, random_trace(9, 1))
    assert path.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["t.csv"]


def test_written_csv_header(tmp_path: Path) -> None:
    text = write_trace(tmp_path / "t.csv", random_trace(2, 0)).read_text()
    assert text.splitlines()[0] == f"{HEADER},valid"
    assert len(text.splitlines()) == 1 + 2 * 3
