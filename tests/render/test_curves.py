"""Tests for armatura.render.curves and joint_curves: the plotted series, the PNG, validation."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from PIL import Image
from scipy.spatial.transform import Rotation

from armatura.anim.clip import Channel
from armatura.anim.track import Track
from armatura.errors import ValidationError
from armatura.io import bvh
from armatura.math.euler import from_euler
from armatura.render import curves
from armatura.render.curves import Series, channel_series, plot_channels
from armatura.render.joint_curves import plot_bvh_joint
from assets import TEST_DATA

WALK = TEST_DATA / "bvh"
WALK = WALK / "cmu_131_01_start_walk_stop.bvh"
RED, GREEN, BLUE = (0xD6, 0x27, 0x28), (0x2C, 0xA0, 0x2C), (0x1F, 0x77, 0xB4)


def raw_motion(path: Path) -> tuple[dict[str, list[str]], dict[str, slice], np.ndarray]:
    """A deliberately plain BVH reader: each joint's channel names and columns, the numbers."""
    tokens = path.read_text().split()
    channels: dict[str, list[str]] = {}
    columns: dict[str, slice] = {}
    name, column, i = "", 0, 0
    while tokens[i] != "MOTION":
        if tokens[i] in ("ROOT", "JOINT"):
            name = tokens[i + 1]
        elif tokens[i] == "CHANNELS":
            count = int(tokens[i + 1])
            channels[name] = tokens[i + 2 : i + 2 + count]
            columns[name] = slice(column, column + count)
            column += count
        i += 1
    frames = int(tokens[i + 2])
    values = np.array(tokens[i + 6 :], dtype=np.float64).reshape(frames, column)
    return channels, columns, values


def moving_joint() -> list[Channel]:
    """A joint with translation, rotation (a full turn and more about y) and scale, 5 keys."""
    times = np.linspace(0.0, 2.0, 5)
    translation = np.stack([times, np.sin(times), -times], axis=1)
    yaw = np.radians([0.0, 120.0, 240.0, 360.0, 450.0])
    rotation = from_euler(np.stack([yaw, 0.1 * yaw, np.zeros(5)], axis=1), "yxz")
    scale = np.stack([1.0 + 0.1 * times, 1.0 - 0.2 * times, 1.0 + 0.3 * times], axis=1)
    return [
        Channel("Arm", "translation", Track(times, translation)),
        Channel("Arm", "rotation", Track(times, rotation)),
        Channel("Arm", "scale", Track(times, scale)),
    ]


def ink(pixels: np.ndarray, colour: tuple[int, int, int]) -> int:
    """How many pixels are within a few levels of ``colour``."""
    return int((np.abs(pixels.astype(int) - colour).max(axis=-1) < 40).sum())


def capture_series(monkeypatch: pytest.MonkeyPatch) -> list[list[Series]]:
    """Record what plot_channels hands to the drawing step."""
    seen: list[list[Series]] = []
    draw = curves._draw

    def spy(series: list[Series], size: tuple[int, int], title: str | None) -> np.ndarray:
        seen.append(series)
        return draw(series, size, title)

    monkeypatch.setattr(curves, "_draw", spy)
    return seen


# --- the picture ------------------------------------------------------------------------------


def test_plot_is_png_of_requested_size_with_ink_in_every_subplot(tmp_path: Path) -> None:
    path = plot_channels(tmp_path / "arm.png", moving_joint(), euler_order="yxz", size=(640, 480))
    assert path == tmp_path / "arm.png"
    assert list(tmp_path.iterdir()) == [path]
    with Image.open(path) as image:
        assert image.format == "PNG"
        assert image.size == (640, 480)
        pixels = np.asarray(image.convert("RGB"))
    band = 480 // 3
    for k in range(3):  # three stacked subplots: each draws x, y, z lines in their colours
        region = pixels[k * band + 25 : (k + 1) * band - 25, 60:520]
        assert (np.abs(region.astype(int) - 255).max(axis=-1) > 60).sum() > 500, k
        for colour in (RED, GREEN, BLUE):
            assert ink(region, colour) > 30, (k, colour)


def test_plot_single_channel_and_default_size(tmp_path: Path) -> None:
    path = plot_channels(tmp_path / "r.PNG", moving_joint()[1], title="rotation only")
    with Image.open(path) as image:
        assert (image.format, image.size) == ("PNG", (900, 600))


def test_plot_bvh_joint_writes_png(tmp_path: Path) -> None:
    path = plot_bvh_joint(tmp_path / "knee.png", bvh.read(WALK), "LeftKnee", size=(400, 300))
    with Image.open(path) as image:
        assert image.size == (400, 300)
        pixels = np.asarray(image.convert("RGB"))
    assert min(ink(pixels, c) for c in (RED, GREEN, BLUE)) > 30


# --- the numbers plotted ----------------------------------------------------------------------


@pytest.mark.parametrize("joint", ["LeftKnee", "LeftShoulder", "Hips"])
def test_plotted_euler_angles_match_scipy(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, joint: str
) -> None:
    """The dots drawn at the keys are scipy's Euler angles of the file's rotations, unwrapped."""
    channels, columns, values = raw_motion(WALK)
    rotations = [k for k, c in enumerate(channels[joint]) if c.endswith("rotation")]
    order = "".join(channels[joint][k][0] for k in rotations).upper()  # scipy: intrinsic
    raw = values[:, columns[joint]][:, rotations]
    reference = Rotation.from_euler(order, raw, degrees=True).as_euler(order, degrees=True)
    reference = np.unwrap(reference, period=360.0, axis=0)

    seen = capture_series(monkeypatch)
    plot_bvh_joint(tmp_path / "a.png", bvh.read(WALK), joint)
    rotation = seen[0][-1]
    assert rotation.components == tuple(order.lower())
    assert "degrees" in rotation.label
    frame_time = float(WALK.read_text().split("Frame Time:")[1].split()[0])
    np.testing.assert_allclose(rotation.key_times, np.arange(len(values)) * frame_time)
    offset = np.round((rotation.key_values[0] - reference[0]) / 360.0) * 360.0  # same branch
    np.testing.assert_allclose(rotation.key_values, reference + offset, atol=1e-6)


def test_channel_series_matches_scipy_at_frame_times() -> None:
    motion = bvh.read(WALK)
    _, columns, values = raw_motion(WALK)
    raw = values[:, columns["LeftShoulder"]]  # Zrotation Xrotation Yrotation
    reference = np.unwrap(Rotation.from_euler("ZXY", raw, degrees=True).as_euler("ZXY"), axis=0)
    channel = motion.clip.channel("LeftShoulder", "rotation")
    assert channel is not None
    times = np.arange(len(values)) * motion.frame_time
    series = channel_series(channel, times, euler_order="zxy")
    offset = np.round((series.values[0] - np.degrees(reference[0])) / 360.0) * 360.0
    np.testing.assert_allclose(series.values, np.degrees(reference) + offset, atol=1e-6)
    np.testing.assert_allclose(series.key_values, series.values, atol=1e-12)


def test_euler_series_is_unwrapped_past_a_full_turn() -> None:
    series = channel_series(moving_joint()[1], np.linspace(0.0, 2.0, 401), euler_order="yxz")
    yaw = series.values[:, 0]
    assert yaw[0] == pytest.approx(0.0, abs=1e-9) and yaw[-1] == pytest.approx(450.0)
    assert np.all(np.abs(np.diff(series.values, axis=0)) < 5.0)  # no 360-degree jumps
    assert np.all(np.diff(yaw) > 0)
    np.testing.assert_allclose(series.key_values[:, 0], [0.0, 120.0, 240.0, 360.0, 450.0])


def test_quaternion_series_keeps_one_hemisphere() -> None:
    series = channel_series(moving_joint()[1], np.linspace(0.0, 2.0, 401))
    assert series.components == ("x", "y", "z", "w")
    q = series.values
    assert np.all(np.einsum("ij,ij->i", q[1:], q[:-1]) > 0.99)
    np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0)


def test_cubicspline_curve_shows_its_true_shape() -> None:
    """Hermite with flat tangents from 0 to 1 is smoothstep 3t^2 - 2t^3, not a straight line."""
    values = np.zeros((2, 3, 3))
    values[1, 1] = 1.0  # (in-tangent, value, out-tangent) per key
    channel = Channel("Hips", "translation", Track([0.0, 1.0], values, "cubicspline"))
    t = np.linspace(0.0, 1.0, 101)
    series = channel_series(channel, t)
    np.testing.assert_allclose(series.values, np.repeat((3 * t**2 - 2 * t**3)[:, None], 3, 1))
    np.testing.assert_allclose(series.key_times, [0.0, 1.0])


def test_bezier_curve_shows_its_true_shape() -> None:
    pytest.importorskip("armatura.anim.curves.bezier")
    handles = np.array([[[-1 / 3, 0.0], [1 / 3, 0.0]], [[2 / 3, 1.0], [4 / 3, 1.0]]])
    track = Track([0.0, 1.0], [[0.0], [1.0]], "bezier", handles=handles[..., None])
    series = channel_series(Channel("Face", "weights", track), [0.0, 0.25, 0.5, 1.0])
    np.testing.assert_allclose(series.values[:, 0], [0.0, 0.15625, 0.5, 1.0], atol=1e-9)
    assert series.components == ("w0",) and series.label == "weights"


def test_keys_outside_the_span_are_left_out() -> None:
    series = channel_series(moving_joint()[0], np.linspace(0.4, 1.6, 50), length_unit="m")
    np.testing.assert_allclose(series.key_times, [0.5, 1.0, 1.5])
    assert series.label == "translation (m)"
    np.testing.assert_allclose(series.key_values[:, 0], series.key_times)


def test_plot_track_single_key(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    channel = Channel("Hips", "translation", Track([1.0], [[0.0, 2.0, 0.0]]))
    seen = capture_series(monkeypatch)
    plot_channels(tmp_path / "one.png", channel)
    series = seen[0][0]
    assert (series.times[0], series.times[-1]) == (0.5, 1.5)
    np.testing.assert_allclose(series.key_values, [[0.0, 2.0, 0.0]])


def test_several_joints_are_named_in_labels(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    arm = moving_joint()[0]
    leg = Channel("Leg", "translation", arm.track)
    seen = capture_series(monkeypatch)
    plot_channels(tmp_path / "two.png", [arm, leg], start=0.5, end=1.0)
    assert [s.label.split(":")[0] for s in seen[0]] == ["Arm", "Leg"]
    assert seen[0][0].times[0] == 0.5 and seen[0][0].times[-1] == 1.0


# --- validation and atomic writes -------------------------------------------------------------


@pytest.mark.parametrize("name", ["a.jpg", "a.gif", "a"])
def test_plot_bad_suffix(tmp_path: Path, name: str) -> None:
    with pytest.raises(ValidationError, match=r"\.png"):
        plot_channels(tmp_path / name, moving_joint())
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"start": 2.0, "end": 1.0}, "start < end"),
        ({"start": float("nan")}, "finite"),
        ({"size": (100, 50)}, "at least"),
        ({"size": (640,)}, "size: expected"),
        ({"samples": 1}, "samples"),
        ({"euler_order": "xxy"}, "order"),
    ],
)
def test_plot_bad_arguments(tmp_path: Path, kwargs: dict[str, object], message: str) -> None:
    with pytest.raises(ValidationError, match=message):
        plot_channels(tmp_path / "a.png", moving_joint(), **kwargs)
    assert list(tmp_path.iterdir()) == []


def test_plot_bad_channels_and_directory(tmp_path: Path) -> None:
    with pytest.raises(ValidationError, match="Channel"):
        plot_channels(tmp_path / "a.png", [])
    with pytest.raises(ValidationError, match="Channel"):
        plot_channels(tmp_path / "a.png", [moving_joint()[0].track])
    with pytest.raises(ValidationError, match="directory"):
        plot_channels(tmp_path / "nope" / "a.png", moving_joint())
    with pytest.raises(ValidationError, match="strictly increasing"):
        channel_series(moving_joint()[0], [0.0, 0.0])


def test_failed_plot_keeps_previous_file(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    target = tmp_path / "a.png"
    target.write_bytes(b"the good one")

    def broken(series: object, size: object, title: object) -> np.ndarray:
        raise KeyboardInterrupt

    monkeypatch.setattr(curves, "_draw", broken)
    with pytest.raises(KeyboardInterrupt):
        plot_channels(target, moving_joint())
    assert list(tmp_path.iterdir()) == [target]
    assert target.read_bytes() == b"the good one"


def test_bvh_joint_errors(tmp_path: Path) -> None:
    motion = bvh.read(WALK)
    with pytest.raises(ValidationError, match=r"'Leftknee' not found.*Hips.*did you mean LeftKnee"):
        plot_bvh_joint(tmp_path / "a.png", motion, "Leftknee")
    with pytest.raises(ValidationError, match=r"End Site.*parent 'LeftToe'"):
        plot_bvh_joint(tmp_path / "a.png", motion, "LeftToe_End")
    assert list(tmp_path.iterdir()) == []


def test_render_package_exports_curves_lazily() -> None:
    import armatura.render as render

    assert render.plot_channels is plot_channels
    assert render.channel_series is channel_series
