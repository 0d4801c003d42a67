"""``imu.csv``: an exact round trip, a hand-written file read as written, and one test per
broken input, each a one-line ParseError naming ``file:line:col``."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from armatura.capture.imu import ImuReadings
from armatura.errors import ParseError, ValidationError
from armatura.io.imu_files import read_imu, write_imu

HEADER = "time,gx,gy,gz,ax,ay,az,mx,my,mz"
ROW = "0,0,0,0,0,9.81,0,0,-43.3,-25"


def test_round_trip_is_exact(tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    times = np.cumsum(rng.uniform(1e-4, 0.01, 50)) - 0.1
    values = rng.normal(size=(3, 50, 3)) * 10.0 ** rng.integers(-6, 3, (3, 1, 1))
    readings = ImuReadings(times, *values)
    got = read_imu(write_imu(tmp_path / "imu.csv", readings))
    for name in ("times", "gyro", "accel", "magnet"):
        np.testing.assert_array_equal(getattr(got, name), getattr(readings, name))


def test_hand_written_file(tmp_path: Path) -> None:
    path = tmp_path / "imu.csv"
    path.write_text(f" {HEADER}\r\n{ROW}\r\n\n 0.002 , 0.1,-0.2,0.3, 1,2,3, 4,5,6\n")
    got = read_imu(path)
    np.testing.assert_array_equal(got.times, [0.0, 0.002])
    np.testing.assert_array_equal(got.gyro[1], [0.1, -0.2, 0.3])
    np.testing.assert_array_equal(got.accel[0], [0.0, 9.81, 0.0])
    np.testing.assert_array_equal(got.magnet[1], [4.0, 5.0, 6.0])


@pytest.mark.parametrize(
    ("text", "where", "message"),
    [
        ("", "", "empty file, expected IMU readings"),
        ("time,gx,gy,gz,ax,ay,az,mx,my\n", ":1:29", "expected the header time,gx"),
        (f"time,gx,gy,gz,ax,ay,az,mx,my,mq\n{ROW}\n", ":1:30", "expected the header"),
        (f"{HEADER}\n{ROW},7\n0.1,{ROW[2:]}\n", ":2:30", "expected 10 comma-separated fields"),
        (f"{HEADER}\n0,0,0\n", ":2:6", "expected 10 comma-separated fields"),
        (f"{HEADER}\n{ROW}\n0.1,x,0,0,0,9.81,0,0,-43.3,-25\n", ":3:5", "gx: expected a finite"),
        (f"{HEADER}\n{ROW}\n0.1,nan,0,0,0,9.81,0,0,-43.3,-25\n", ":3:5", "gx: expected a finite"),
        (
            f"{HEADER}\n{ROW}\n0.1,0,0,0,0,9.81,0,0,-43.3,\n",
            ":3:28",
            "mz: expected a finite number, got nothing",
        ),
        (f"{HEADER}\n{ROW}\n{ROW}\n", ":3:1", "time: expected a time after 0.0 s"),
        (f"{HEADER}\n{ROW}\n-1,{ROW[2:]}\n", ":3:1", "times must increase"),
        (f"{HEADER}\n{ROW}\n", ":3:1", "expected 2 or more samples, got 1"),
        (f"{HEADER}\n{ROW}\n1,1e300,0,0,0,9.81,0,0,-43.3,-25\n", ":3:3", "gx: expected a value"),
    ],
)
def test_broken_files(tmp_path: Path, text: str, where: str, message: str) -> None:
    path = tmp_path / "imu.csv"
    path.write_text(text)
    with pytest.raises(ParseError) as caught:
        read_imu(path)
    line = str(caught.value)
    assert "\n" not in line and line.startswith(f"{path}{where}: "), line
    assert message in line


def test_undecodable_bytes(tmp_path: Path) -> None:
    path = tmp_path / "imu.csv"
    path.write_bytes(b"time,gx\xff\n")
    with pytest.raises(ParseError, match=str(path)):
        read_imu(path)


def test_write_rejects_bad_input(tmp_path: Path) -> None:
    times = np.arange(3) * 0.01
    two = ImuReadings(times, *np.zeros((3, 2, 3, 3)))
    with pytest.raises(ValidationError, match="readings: expected one headset"):
        write_imu(tmp_path / "imu.csv", two)
    with pytest.raises(ValidationError, match="readings: expected ImuReadings"):
        write_imu(tmp_path / "imu.csv", times)  # type: ignore[arg-type]
    one = ImuReadings(times, *np.zeros((3, 3, 3)))
    with pytest.raises(ValidationError, match=r"path: expected a \.csv file name"):
        write_imu(tmp_path / "imu.json", one)
