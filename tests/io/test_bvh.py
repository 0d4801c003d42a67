"""armatura.io.bvh: real files against an independent reference, round trips, broken input."""

from __future__ import annotations

import os
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation, Slerp

from armatura.anim import Channel, Clip, Track, sample
from armatura.errors import ArmaturaError, ArmaturaWarning, ParseError, ValidationError
from armatura.io import bvh
from armatura.skeleton import Skeleton, local_to_model
from assets import TEST_DATA

DATA = TEST_DATA / "bvh"
REAL_FILES = sorted(DATA.glob("*.bvh"))
MakeBvh = Callable[..., Path]
needs_data = pytest.mark.skipif(not REAL_FILES, reason=f"no BVH files in {DATA}")
NAMES = ("Xposition", "Yposition", "Zposition", "Xrotation", "Yrotation", "Zrotation")
HYPOTHESIS = settings(
    max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)


# ------------------------------------------------------ independent reference reader (naive)
# Python split, per-frame loops, scipy rotations and 4x4 products; shares no code with bvh.


@dataclass
class Reference:
    """What a simple, trusting reader makes of a well-formed BVH file."""

    names: list[str]  # End Sites as None
    parents: list[int]
    offsets: NDArray[np.float64]  # (J, 3)
    channels: list[list[str]]
    frames_declared: int
    frame_time: float
    motion: NDArray[np.float64]  # (lines present, C): every motion line, even extra ones

    def columns(self, j: int) -> list[int]:
        start = sum(len(c) for c in self.channels[:j])
        return list(range(start, start + len(self.channels[j])))

    def local(
        self, frame_values: NDArray[np.float64], add: bool = False
    ) -> list[NDArray[np.float64]]:
        """Local 4x4 matrices of every joint for one frame's values (C,).

        Position channels replace OFFSET (Blender's importer: every axis starts at 0 once the
        joint has one), or with ``add`` are added to it (three.js's BVHLoader)."""
        out = []
        for j, chans in enumerate(self.channels):
            cols = self.columns(j)
            has_position = any(n.lower().endswith("position") for n in chans)
            t = self.offsets[j].copy() if add or not has_position else np.zeros(3)
            rot_axes = ""
            rot_angles = []
            for name, c in zip(chans, cols, strict=True):
                if name.lower().endswith("position"):
                    t["xyz".index(name[0].lower())] += frame_values[c]
                else:
                    rot_axes += name[0].upper()
                    rot_angles.append(frame_values[c])
            m = np.eye(4)
            if rot_axes:
                m[:3, :3] = Rotation.from_euler(rot_axes, rot_angles, degrees=True).as_matrix()
            m[:3, 3] = t
            out.append(m)
        return out

    def world_positions(
        self, frame_values: NDArray[np.float64], add: bool = False
    ) -> NDArray[np.float64]:
        """World positions (J, 3) by plain matrix products down the tree."""
        local = self.local(frame_values, add)
        world: list[NDArray[np.float64]] = []
        for j, p in enumerate(self.parents):
            world.append(local[j] if p < 0 else world[p] @ local[j])
        return np.array([w[:3, 3] for w in world])


def reference_read(path: Path) -> Reference:
    lines = path.read_text().splitlines()
    tokens: list[str] = []
    motion_at = 0
    for i, line in enumerate(lines):
        if line.strip().upper() == "MOTION":
            motion_at = i
            break
        tokens += line.split()
    names: list[str] = []
    parents: list[int] = []
    offsets: list[list[float]] = []
    channels: list[list[str]] = []
    stack: list[int] = []
    k = 1  # skip HIERARCHY
    while k < len(tokens):
        tok = tokens[k]
        if tok.upper() in ("ROOT", "JOINT") or tok.upper() == "END":
            names.append(tokens[k + 1] if tok.upper() != "END" else None)  # type: ignore[arg-type]
            parents.append(stack[-1] if stack else -1)
            k += 2
        elif tok == "{":
            stack.append(len(names) - 1)
            k += 1
        elif tok == "}":
            stack.pop()
            k += 1
        elif tok.upper() == "OFFSET":
            offsets.append([float(x) for x in tokens[k + 1 : k + 4]])
            channels.append([])
            k += 4
        elif tok.upper() == "CHANNELS":
            n = int(tokens[k + 1])
            channels[-1] = tokens[k + 2 : k + 2 + n]
            k += 2 + n
        else:
            raise AssertionError(f"reference reader cannot handle {tok!r}")
    frames = int(lines[motion_at + 1].split(":")[1])
    frame_time = float(lines[motion_at + 2].split(":")[1])
    rows = [[float(x) for x in line.split()] for line in lines[motion_at + 3 :] if line.strip()]
    width = sum(len(c) for c in channels)
    motion = np.array(rows).reshape(-1, width) if width else np.zeros((frames, 0))
    return Reference(names, parents, np.array(offsets), channels, frames, frame_time, motion)


def read_quiet(path: Path, **kwargs: float) -> bvh.Bvh:
    """Read, ignoring the extra-lines warning (tested on its own)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ArmaturaWarning)
        return bvh.read(path, **kwargs)


def scipy_rotations(ref: Reference, j: int, rows: NDArray[np.float64]) -> Rotation | None:
    """Rotations of joint ``j`` for motion ``rows (F, C)``; None without rotation channels."""
    axes = "".join(c[0].upper() for c in ref.channels[j] if c.lower().endswith("rotation"))
    if not axes:
        return None
    cols = [
        c
        for n, c in zip(ref.channels[j], ref.columns(j), strict=True)
        if n.lower().endswith("rotation")
    ]
    return Rotation.from_euler(axes, rows[:, cols], degrees=True)


def rotation_angle(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    """Angle (radians) between quaternion arrays, computed by scipy."""
    return (Rotation.from_quat(a).inv() * Rotation.from_quat(b)).magnitude()


def parse_error(path: Path) -> ParseError:
    with pytest.raises(ParseError) as info:
        read_quiet(path)
    err = info.value
    assert err.path == os.fspath(path)
    assert str(err).startswith(os.fspath(path))
    return err


# ---------------------------------------------------------------------------------- real files


@needs_data
def test_real_files_present() -> None:
    assert len(REAL_FILES) == 4


def test_real_file_header(real_file: Path) -> None:
    ref = reference_read(real_file)
    data = read_quiet(real_file)
    assert len(data.skeleton) == len(ref.names)
    assert data.end_site == tuple(n is None for n in ref.names)
    assert data.frame_count == ref.frames_declared
    assert data.frame_time == ref.frame_time
    assert data.channels == tuple(tuple(c) for c in ref.channels)
    assert list(data.skeleton.parents) == ref.parents
    for name, want in zip(data.skeleton.names, ref.names, strict=True):
        assert want is None or name == want
    np.testing.assert_array_equal(data.skeleton.rest.translation, ref.offsets)
    assert data.clip.name == real_file.stem
    times = data.clip.channels[0].track.times
    np.testing.assert_array_equal(times, np.arange(ref.frames_declared) * ref.frame_time)


@needs_data
def test_real_file_counts_from_readme() -> None:
    expected = {  # joints counting End Sites, frames, frame time
        "cmu_01_01_forward_jumps.bvh": (38, 2752, 0.0083333),
        "cmu_131_01_start_walk_stop.bvh": (38, 994, 0.0083333),
        "cmu_131_03_start_hop_stop.bvh": (38, 1102, 0.0083333),
        "Boxing_Toes.bvh": (26, 3069, 0.01),
    }
    for path in REAL_FILES:
        data = read_quiet(path)
        assert (len(data.skeleton), data.frame_count, data.frame_time) == expected[path.name]


def test_real_file_world_positions(real_file: Path) -> None:
    ref = reference_read(real_file)
    data = read_quiet(real_file)
    frames = [0, 1, data.frame_count // 2, data.frame_count - 1]
    pose = sample(data.clip, data.skeleton, np.array(frames) * data.frame_time)
    model = local_to_model(data.skeleton, pose)[..., :3, 3]
    for i, k in enumerate(frames):
        np.testing.assert_allclose(model[i], ref.world_positions(ref.motion[k]), atol=1e-9)


def test_real_file_sampling_between_frames(real_file: Path) -> None:
    ref = reference_read(real_file)
    data = read_quiet(real_file)
    frames = np.array([0, 7, data.frame_count // 3, data.frame_count - 2])
    pose = sample(data.clip, data.skeleton, (frames + 0.3) * data.frame_time)
    for i, k in enumerate(frames):
        local_a = ref.local(ref.motion[k])
        local_b = ref.local(ref.motion[k + 1])
        for j in range(len(ref.names)):
            ta, tb = local_a[j][:3, 3], local_b[j][:3, 3]
            np.testing.assert_allclose(pose.translation[i, j], ta + 0.3 * (tb - ta), atol=1e-9)
            rots = Rotation.from_matrix([local_a[j][:3, :3], local_b[j][:3, :3]])
            want = Slerp([0.0, 1.0], rots)([0.3]).as_quat()[0]
            assert rotation_angle(pose.rotation[i, j], want) < 1e-9


def test_real_file_round_trip_same_layout(real_file: Path, tmp_path: Path) -> None:
    data = read_quiet(real_file)
    out = tmp_path / real_file.name
    bvh.write(out, data.skeleton, data.clip, channels=data.channels, frame_time=data.frame_time)
    a, b = reference_read(real_file), reference_read(out)
    rows = a.motion[: a.frames_declared]
    assert b.motion.shape == rows.shape
    assert b.channels == a.channels and b.parents == a.parents
    assert b.frame_time == a.frame_time
    np.testing.assert_array_equal(b.offsets, a.offsets)
    for j in range(len(a.names)):
        pos = [c for n, c in zip(a.channels[j], a.columns(j), strict=True) if "position" in n]
        np.testing.assert_allclose(b.motion[:, pos], rows[:, pos], atol=1e-6, rtol=0)
        ra, rb = scipy_rotations(a, j, rows), scipy_rotations(b, j, b.motion)
        if ra is not None and rb is not None:
            assert (ra.inv() * rb).magnitude().max() < 1e-6


def test_real_file_round_trip_default_layout(real_file: Path, tmp_path: Path) -> None:
    data = read_quiet(real_file)
    out = tmp_path / "default.bvh"
    bvh.write(out, data.skeleton, data.clip)
    back = bvh.read(out)
    assert back.frame_count == data.frame_count
    assert back.end_site == data.end_site  # CMU/Boxing End Sites are the unanimated leaves
    frames = np.array([0, data.frame_count // 2, data.frame_count - 1]) * data.frame_time
    world_a = local_to_model(data.skeleton, sample(data.clip, data.skeleton, frames))
    world_b = local_to_model(back.skeleton, sample(back.clip, back.skeleton, frames))
    np.testing.assert_allclose(world_b[..., :3, 3], world_a[..., :3, 3], atol=1e-4)


@needs_data
def test_boxing_toes_extra_line_warns() -> None:
    path = next(p for p in REAL_FILES if p.name == "Boxing_Toes.bvh")
    with pytest.warns(ArmaturaWarning) as record:
        data = bvh.read(path)
    message = str(record[0].message)
    assert str(path) in message and "3069" in message and "3070" in message
    assert "line 3199" in message
    assert data.frame_count == 3069


@needs_data
def test_ten_thousand_frames(tmp_path: Path) -> None:
    source = next(p for p in REAL_FILES if p.name == "cmu_01_01_forward_jumps.bvh")
    text = source.read_text()
    head, _, rest = text.partition("Frames:")
    rest_lines = rest.splitlines()
    motion = [line for line in rest_lines[2:] if line.strip()]
    tiled = [motion[k % len(motion)] for k in range(10_000)]
    path = tmp_path / "long.bvh"
    path.write_text(head + "Frames: 10000\n" + rest_lines[1] + "\n" + "\n".join(tiled) + "\n")
    start = time.perf_counter()
    data = bvh.read(path)
    elapsed = time.perf_counter() - start
    print(f"\nbvh.read of 10000 frames x {len(data.skeleton)} joints: {elapsed * 1e3:.1f} ms")
    assert data.frame_count == 10_000
    ref = reference_read(source)
    hips = data.clip.channel("Hips", "translation")
    assert hips is not None
    for k in (0, len(motion), 9_999):
        np.testing.assert_allclose(
            hips.track.values[k], ref.offsets[0] + ref.motion[k % len(motion), :3], atol=1e-12
        )
    pose = sample(data.clip, data.skeleton, np.array([9_999 * data.frame_time]))
    world = local_to_model(data.skeleton, pose)[0, :, :3, 3]
    np.testing.assert_allclose(
        world, ref.world_positions(ref.motion[9_999 % len(motion)]), atol=1e-9
    )


# ------------------------------------------------------------------------------ tolerant input


def test_read_unpacks_into_skeleton_and_clip(make_bvh: MakeBvh, small_text: str) -> None:
    skeleton, clip = bvh.read(make_bvh(small_text))
    assert isinstance(skeleton, Skeleton) and isinstance(clip, Clip)
    assert skeleton.names == ("Hips", "Spine", "Spine_End")
    assert clip.name == "walk"


def test_read_small_semantics(make_bvh: MakeBvh, small_text: str) -> None:
    data = bvh.read(make_bvh(small_text))
    assert data.end_site == (False, False, True)
    assert data.channels[2] == ()
    assert data.frame_time == 0.5 and data.frame_count == 2
    np.testing.assert_array_equal(
        data.skeleton.rest.translation, [[0, 0, 0], [0, 10, 0], [0, 5, 0]]
    )
    np.testing.assert_array_equal(data.skeleton.rest.rotation[:, 3], 1.0)
    hips_t = data.clip.channel("Hips", "translation")
    assert hips_t is not None
    np.testing.assert_array_equal(hips_t.track.values, [[1, 2, 3], [4, 5, 6]])
    np.testing.assert_array_equal(hips_t.track.times, [0.0, 0.5])
    spine = data.clip.channel("Spine", "rotation")
    assert spine is not None and spine.track.interpolation == "linear"
    want = Rotation.from_euler("ZYX", [[40, 50, 60], [45, 55, 65]], degrees=True).as_quat()
    assert rotation_angle(spine.track.values, want).max() < 1e-12
    assert data.clip.channel("Spine", "translation") is None
    assert data.clip.channel("Spine_End", "rotation") is None


def test_read_tolerates_crlf_tabs_blank_lines_and_case(make_bvh: MakeBvh, small_text: str) -> None:
    messy = (
        small_text.replace("End Site", "end site")
        .replace("ROOT", "root")
        .replace("OFFSET", "Offset")
        .replace("Zrotation", "ZROTATION")
        .replace("Frame Time: 0.5", "Frame   Time:\t0.5  ")
        .replace("Frames: 2", "FRAMES:2")
        .replace("\n", "  \t\r\n")
        .replace("MOTION", "\r\nMOTION\r\n")
    )
    messy = "\ufeff" + messy.replace("1 2 3", "\t1\t2   3") + "\r\n\r\n"
    a = bvh.read(make_bvh(small_text, "a.bvh"))
    b = bvh.read(make_bvh(messy, "b.bvh"))
    assert a.channels == b.channels and a.skeleton.names == b.skeleton.names
    for ca, cb in zip(a.clip.channels, b.clip.channels, strict=True):
        np.testing.assert_array_equal(ca.track.values, cb.track.values)


def test_read_no_trailing_newline(make_bvh: MakeBvh, small_text: str) -> None:
    data = bvh.read(make_bvh(small_text.rstrip("\n")))
    assert data.frame_count == 2


#: two hierarchies in one file; the MOTION header lines follow per test
TWO_ROOTS = """HIERARCHY
ROOT A
{
 OFFSET 1 0 0
 CHANNELS 3 Xposition Yposition Zposition
}
ROOT B
{
 OFFSET 0 2 0
 CHANNELS 1 Yrotation
 End Site
 {
  OFFSET 0 1 0
 }
}
MOTION
"""


def test_read_multiple_roots(make_bvh: MakeBvh) -> None:
    text = TWO_ROOTS + "Frames: 1\nFrame Time: 0.1\n1 1 1 90\n"
    data = bvh.read(make_bvh(text))
    assert list(data.skeleton.parents) == [-1, -1, 1]
    assert data.skeleton.names == ("A", "B", "B_End")
    world = local_to_model(data.skeleton, sample(data.clip, data.skeleton, [0.0]))[0, :, :3, 3]
    np.testing.assert_allclose(world, [[1, 1, 1], [0, 2, 0], [0, 3, 0]], atol=1e-12)
    added = bvh.read(make_bvh(text), positions="add")  # three.js adds A's OFFSET
    pose = sample(added.clip, added.skeleton, [0.0])
    world = local_to_model(added.skeleton, pose)[0, :, :3, 3]
    np.testing.assert_allclose(world, [[2, 1, 1], [0, 2, 0], [0, 3, 0]], atol=1e-12)


def test_read_any_channel_subset_and_order(make_bvh: MakeBvh, tmp_path: Path) -> None:
    text = """HIERARCHY
ROOT R
{
 OFFSET 1 2 3
 CHANNELS 4 Yrotation Xposition Zrotation Yposition
 JOINT A
 {
  OFFSET 0 1 0
  CHANNELS 1 Xrotation
  JOINT B
  {
   OFFSET 0 1 0
   CHANNELS 0
   JOINT C
   {
    OFFSET 0 0 1
    CHANNELS 2 Zposition Xrotation
   }
  }
 }
}
MOTION
Frames: 2
Frame Time: 0.25
10 1 20 2 30 3 15
-10 4 -20 5 -60 6 -15
"""
    path = make_bvh(text)
    data = bvh.read(path)
    ref = reference_read(path)
    r = data.clip.channel("R", "translation")
    assert r is not None
    # position channels replace OFFSET; Z has none, so it is 0 (Blender's importer)
    np.testing.assert_array_equal(r.track.values, [[1, 2, 0], [4, 5, 0]])
    c = data.clip.channel("C", "translation")
    assert c is not None
    np.testing.assert_array_equal(c.track.values, [[0, 0, 3], [0, 0, 6]])
    added = bvh.read(path, positions="add")
    r = added.clip.channel("R", "translation")
    assert r is not None
    np.testing.assert_array_equal(r.track.values, [[2, 4, 3], [5, 7, 3]])  # Z keeps OFFSET
    c = added.clip.channel("C", "translation")
    assert c is not None
    np.testing.assert_array_equal(c.track.values, [[0, 0, 4], [0, 0, 7]])
    for k in range(2):
        pose = sample(added.clip, added.skeleton, [0.25 * k])
        world = local_to_model(added.skeleton, pose)[0, :, :3, 3]
        np.testing.assert_allclose(world, ref.world_positions(ref.motion[k], add=True), atol=1e-12)
    assert data.clip.channel("B", "rotation") is None
    assert data.clip.channel("B", "translation") is None
    rot = data.clip.channel("R", "rotation")
    assert rot is not None
    want = Rotation.from_euler("YZ", [[10, 20], [-10, -20]], degrees=True).as_quat()
    assert rotation_angle(rot.track.values, want).max() < 1e-12
    pose = sample(data.clip, data.skeleton, [0.0, 0.25])
    world = local_to_model(data.skeleton, pose)[..., :3, 3]
    for k in range(2):
        np.testing.assert_allclose(world[k], ref.world_positions(ref.motion[k]), atol=1e-12)


def test_read_end_site_names_made_unique(make_bvh: MakeBvh) -> None:
    text = """HIERARCHY
ROOT Head
{
 OFFSET 0 0 0
 CHANNELS 0
 End Site
 {
  OFFSET 0 1 0
 }
 End Site
 {
  OFFSET 0 2 0
 }
 JOINT Head_End
 {
  OFFSET 0 0 0
  CHANNELS 0
 }
}
MOTION
Frames: 0
Frame Time: 0.1
"""
    data = bvh.read(make_bvh(text))
    assert data.skeleton.names == ("Head", "Head_End_2", "Head_End_3", "Head_End")
    assert data.end_site == (False, True, True, False)
    assert data.frame_count == 0 and data.clip.channels == ()


def test_read_scale(make_bvh: MakeBvh, small_text: str) -> None:
    plain = bvh.read(make_bvh(small_text))
    scaled = bvh.read(make_bvh(small_text), scale=0.01)
    np.testing.assert_allclose(
        scaled.skeleton.rest.translation, plain.skeleton.rest.translation * 0.01
    )
    a, b = plain.clip.channel("Hips", "translation"), scaled.clip.channel("Hips", "translation")
    assert a is not None and b is not None
    np.testing.assert_allclose(b.track.values, a.track.values * 0.01)
    for name in ("Hips", "Spine"):
        ra, rb = plain.clip.channel(name, "rotation"), scaled.clip.channel(name, "rotation")
        assert ra is not None and rb is not None
        np.testing.assert_array_equal(ra.track.values, rb.track.values)


@pytest.mark.parametrize("scale", [0, -1.0, float("nan"), float("inf"), "2", True, None])
def test_read_scale_must_be_positive_finite(
    make_bvh: MakeBvh, small_text: str, scale: object
) -> None:
    with pytest.raises(ValidationError, match="scale"):
        bvh.read(make_bvh(small_text), scale=scale)  # type: ignore[arg-type]


def test_read_exponents_and_long_numbers(make_bvh: MakeBvh, small_text: str) -> None:
    tokens = [
        "1.5e-3",
        "-2E+2",
        "3.14159265358979323846",
        "+7",
        "-0.000001",
        ".5",
        "5.",
        "123456789012345678",
        "0",
    ]
    text = small_text.replace("1 2 3 10 20 30 40 50 60", " ".join(tokens))
    data = bvh.read(make_bvh(text))
    hips = data.clip.channel("Hips", "translation")
    assert hips is not None
    np.testing.assert_array_equal(hips.track.values[0], [float(t) for t in tokens[:3]])


def test_read_values_are_exact(make_bvh: MakeBvh) -> None:
    rng = np.random.default_rng(5)
    values = rng.normal(size=(50, 3)) * 1000
    digits = rng.integers(0, 9, size=(50, 3))
    lines = [
        " ".join(f"{v:.{d}f}" for v, d in zip(row, ds, strict=True))
        for row, ds in zip(values, digits, strict=True)
    ]
    text = (
        "HIERARCHY\nROOT R\n{\nOFFSET 0 0 0\nCHANNELS 3 Xposition Yposition Zposition\n}\n"
        "MOTION\nFrames: 50\nFrame Time: 1\n" + "\n".join(lines) + "\n"
    )
    data = bvh.read(make_bvh(text))
    got = data.clip.channels[0].track.values
    want = np.array([[float(t) for t in line.split()] for line in lines])
    np.testing.assert_array_equal(got, want)  # bit-identical to Python's float()


def test_bvh_checks_its_fields(make_bvh: MakeBvh, small_text: str) -> None:
    data = bvh.read(make_bvh(small_text))
    with pytest.raises(ValidationError):
        bvh.Bvh(data.skeleton, data.clip, data.channels[:1], 0.5, data.end_site, 2)
    with pytest.raises(ValidationError):
        bvh.Bvh(data.skeleton, data.clip, data.channels, 0.0, data.end_site, 2)


# --------------------------------------------------------------------------- broken input


def test_read_misspelled_offset_message(make_bvh: MakeBvh, small_text: str) -> None:
    err = parse_error(make_bvh(small_text.replace("\tOFFSET 0 0 0", "\tOFSET 0 0 0")))
    assert str(err).endswith("walk.bvh:4:2: expected OFFSET, got OFSET")
    assert (err.line, err.col) == (4, 2)


def test_read_empty_file(make_bvh: MakeBvh) -> None:
    err = parse_error(make_bvh(""))
    assert err.line == 1 and "HIERARCHY" in err.message and "end of file" in err.message


def test_read_blank_file(make_bvh: MakeBvh) -> None:
    assert "HIERARCHY" in parse_error(make_bvh("\n  \r\n\t\n")).message


def test_read_no_hierarchy(make_bvh: MakeBvh, small_text: str) -> None:
    err = parse_error(make_bvh(small_text.replace("HIERARCHY\n", "")))
    assert (err.line, err.col) == (1, 1)
    assert err.message == "expected HIERARCHY, got ROOT"


def test_read_truncated_mid_hierarchy(make_bvh: MakeBvh, small_text: str) -> None:
    err = parse_error(make_bvh(small_text[: small_text.index("\t\tEnd Site")]))
    assert err.line == 9 and "end of file" in err.message and "Spine" in err.message


def test_read_truncated_mid_offset(make_bvh: MakeBvh, small_text: str) -> None:
    err = parse_error(make_bvh(small_text[: small_text.index("10 0\n")]))
    assert (err.line, err.col) == (8, 12) and "3 numbers after OFFSET" in err.message


def test_read_truncated_mid_frame(make_bvh: MakeBvh, small_text: str) -> None:
    err = parse_error(make_bvh(small_text[: small_text.index("25 35")]))
    assert err.line == 20 and "expected 9 values per frame, got 4" in err.message
    assert "frame 2 of 2" in err.message


def test_read_line_with_too_few_values(make_bvh: MakeBvh, small_text: str) -> None:
    err = parse_error(make_bvh(small_text.replace("40 50 60", "40 50")))
    assert err.line == 19 and err.col == 21 and "got 8" in err.message


def test_read_line_with_too_many_values(make_bvh: MakeBvh, small_text: str) -> None:
    err = parse_error(make_bvh(small_text.replace("40 50 60", "40 50 60 70")))
    assert (err.line, err.col) == (19, 25)
    assert "expected 9 values per frame, got 10" in err.message


def test_read_frames_larger_than_data(make_bvh: MakeBvh, small_text: str) -> None:
    err = parse_error(make_bvh(small_text.replace("Frames: 2", "Frames: 999999999999")))
    assert err.line == 17
    assert "999999999999" in err.message and "only 2 lines" in err.message


def test_read_frames_larger_than_data_no_lines(make_bvh: MakeBvh, small_text: str) -> None:
    text = small_text[: small_text.index("1 2 3")]
    assert "no lines" in parse_error(make_bvh(text.replace("Frames: 2", "Frames: 3"))).message


def test_read_frames_huge_digit_string(make_bvh: MakeBvh, small_text: str) -> None:
    err = parse_error(make_bvh(small_text.replace("Frames: 2", "Frames: " + "9" * 5000)))
    assert err.line == 17 and "non-negative integer" in err.message


@pytest.mark.parametrize("frames", ["-2", "2.5", "two", "", "0x2"])
def test_read_bad_frames(make_bvh: MakeBvh, small_text: str, frames: str) -> None:
    err = parse_error(make_bvh(small_text.replace("Frames: 2", f"Frames: {frames}")))
    assert err.line == 17 and "Frames" in err.message


def test_read_missing_frames_line(make_bvh: MakeBvh, small_text: str) -> None:
    err = parse_error(make_bvh(small_text.replace("Frames: 2\n", "")))
    assert err.line == 17 and "Frames" in err.message


def test_read_missing_frame_time(make_bvh: MakeBvh, small_text: str) -> None:
    err = parse_error(make_bvh(small_text.replace("Frame Time: 0.5\n", "")))
    assert err.line == 18 and "Frame Time" in err.message and "got 1 2 3" in err.message


@pytest.mark.parametrize("value", ["0", "-0.01", "0.0", "nan", "inf", "", "fast"])
def test_read_bad_frame_time(make_bvh: MakeBvh, small_text: str, value: str) -> None:
    err = parse_error(make_bvh(small_text.replace("Frame Time: 0.5", f"Frame Time: {value}")))
    assert err.line == 18 and "Frame Time: expected a positive number" in err.message


@pytest.mark.parametrize(
    ("value", "words"),
    [
        ("1e308", "Frame Time: expected at most 86,400 s"),  # the key times were inf
        ("86400.5", "Frame Time: expected at most 86,400 s (armatura.limits.MAX_DURATION), got"),
        ("1e-300", "Frame Time: expected at least 1e-05 s (100 kHz"),
        ("0.000009", "Frame Time: expected at least 1e-05 s"),
    ],
)
def test_read_frame_time_past_the_limits(
    make_bvh: MakeBvh, small_text: str, value: str, words: str
) -> None:
    err = parse_error(make_bvh(small_text.replace("Frame Time: 0.5", f"Frame Time: {value}")))
    assert err.line == 18 and err.col == 13 and err.message.startswith(words), err.message


def test_read_frame_time_at_the_limits(make_bvh: MakeBvh, small_text: str) -> None:
    for value in ("1e-5", "86400"):
        text = small_text.replace("Frame Time: 0.5", f"Frame Time: {value}")
        assert bvh.read(make_bvh(text)).frame_time == float(value)


@pytest.mark.parametrize("token", ["nan", "NaN", "-inf", "inf", "Infinity", "1e999"])
def test_read_non_finite_value(make_bvh: MakeBvh, small_text: str, token: str) -> None:
    err = parse_error(make_bvh(small_text.replace("4 5 6 15", f"4 5 {token} 15")))
    assert (err.line, err.col) == (20, 5)
    assert err.message == f"expected a finite number, got {token}"


@pytest.mark.parametrize("token", ["abc", "1.2.3", "--1", "1e", "1_0", "0x10", "1,5", "+"])
def test_read_non_numeric_token(make_bvh: MakeBvh, small_text: str, token: str) -> None:
    err = parse_error(make_bvh(small_text.replace("4 5 6 15", f"4 5 {token} 15")))
    assert (err.line, err.col) == (20, 5)
    assert err.message == f"expected a number, got {token}"


def test_read_overlong_number(make_bvh: MakeBvh, small_text: str) -> None:
    err = parse_error(make_bvh(small_text.replace("4 5 6 15", "4 5 " + "1" * 100 + " 15")))
    assert (err.line, err.col) == (20, 5) and "at most" in err.message


def test_read_unknown_hierarchy_keyword(make_bvh: MakeBvh, small_text: str) -> None:
    text = small_text.replace("\t\tEnd Site", "\t\tBONE Site")
    err = parse_error(make_bvh(text))
    assert (err.line, err.col) == (10, 3)
    assert err.message == "expected JOINT, End Site or }, got BONE"


def test_read_end_without_site(make_bvh: MakeBvh, small_text: str) -> None:
    err = parse_error(make_bvh(small_text.replace("End Site", "End Point")))
    assert err.line == 10 and "End Site" in err.message


def test_read_joint_without_channels(make_bvh: MakeBvh, small_text: str) -> None:
    text = small_text.replace("\t\tCHANNELS 3 Zrotation Yrotation Xrotation\n", "")
    err = parse_error(make_bvh(text))
    assert (err.line, err.col) == (9, 3)
    assert err.message == "expected CHANNELS, got End"


def test_read_joint_without_name(make_bvh: MakeBvh, small_text: str) -> None:
    err = parse_error(make_bvh(small_text.replace("JOINT Spine", "JOINT")))
    assert err.line == 6 and "joint name" in err.message


def test_read_duplicate_joint_name(make_bvh: MakeBvh, small_text: str) -> None:
    err = parse_error(make_bvh(small_text.replace("JOINT Spine", "JOINT Hips")))
    assert err.line == 6 and "used twice" in err.message and "line 2" in err.message


def test_read_channels_count_mismatch(make_bvh: MakeBvh, small_text: str) -> None:
    err = parse_error(make_bvh(small_text.replace("CHANNELS 3", "CHANNELS 2")))
    assert (err.line, err.col) == (9, 12)
    assert "CHANNELS declares 2 channels, got 3 names" in err.message


@pytest.mark.parametrize("count", ["x", "-1", "3.0"])
def test_read_channels_bad_count(make_bvh: MakeBvh, small_text: str, count: str) -> None:
    err = parse_error(make_bvh(small_text.replace("CHANNELS 3", f"CHANNELS {count}")))
    assert err.line == 9 and "channel count" in err.message


def test_read_unknown_channel_name(make_bvh: MakeBvh, small_text: str) -> None:
    err = parse_error(make_bvh(small_text.replace("3 Zrotation", "3 Wrotation")))
    assert (err.line, err.col) == (9, 14)
    assert "got Wrotation" in err.message and "Xposition" in err.message


def test_read_duplicate_channel(make_bvh: MakeBvh, small_text: str) -> None:
    err = parse_error(
        make_bvh(
            small_text.replace(
                "Zrotation Yrotation Xrotation\n\t\tEnd", "Zrotation Yrotation zrotation\n\t\tEnd"
            )
        )
    )
    assert (err.line, err.col) == (9, 34)
    assert "Zrotation appears twice" in err.message


def test_read_bad_offset_value(make_bvh: MakeBvh, small_text: str) -> None:
    err = parse_error(make_bvh(small_text.replace("OFFSET 0 10 0", "OFFSET 0 ten 0")))
    assert (err.line, err.col) == (8, 12) and "got ten" in err.message


def test_read_unbalanced_braces_extra_close(make_bvh: MakeBvh, small_text: str) -> None:
    err = parse_error(make_bvh(small_text.replace("}\nMOTION", "}\n}\nMOTION")))
    assert err.line == 16 and err.message == "expected ROOT or MOTION, got }"


def test_read_unbalanced_braces_missing_close(make_bvh: MakeBvh, small_text: str) -> None:
    err = parse_error(make_bvh(small_text.replace("\t}\n}\nMOTION", "\t}\nMOTION")))
    assert err.line == 15 and err.message == "expected JOINT, End Site or }, got MOTION"


def test_read_missing_open_brace(make_bvh: MakeBvh, small_text: str) -> None:
    err = parse_error(make_bvh(small_text.replace("ROOT Hips\n{\n", "ROOT Hips\n")))
    assert err.line == 3 and "expected { after ROOT Hips, got OFFSET" in err.message


def test_read_missing_motion(make_bvh: MakeBvh, small_text: str) -> None:
    err = parse_error(make_bvh(small_text[: small_text.index("MOTION")]))
    assert "ROOT or MOTION" in err.message and "end of file" in err.message


def test_read_deep_nesting_does_not_overflow(make_bvh: MakeBvh) -> None:
    depth = 20_000
    body = "".join(f"JOINT j{k}\n{{\nOFFSET 0 1 0\nCHANNELS 0\n" for k in range(depth))
    text = "HIERARCHY\nROOT r\n{\nOFFSET 0 0 0\nCHANNELS 0\n" + body
    err = parse_error(make_bvh(text))  # truncated: every joint left open
    assert "end of file" in err.message


@pytest.mark.parametrize("seed", range(8))
def test_read_random_bytes(make_bvh: MakeBvh, seed: int) -> None:
    data = np.random.default_rng(seed).integers(0, 256, size=4000, dtype=np.uint8).tobytes()
    err = parse_error(make_bvh(data))
    assert err.line is not None and err.line >= 1


def test_read_random_bytes_after_header(make_bvh: MakeBvh, small_text: str) -> None:
    head = small_text[: small_text.index("1 2 3")].encode()
    junk = np.random.default_rng(1).integers(0, 256, size=3000, dtype=np.uint8).tobytes()
    err = parse_error(make_bvh(head + junk))
    assert err.line is not None and err.line >= 19


def test_read_nul_bytes(make_bvh: MakeBvh, small_text: str) -> None:
    err = parse_error(make_bvh(small_text.replace("HIERARCHY", "HIER\0ARCHY").encode()))
    assert (err.line, err.col) == (1, 1) and "\\x00" in err.message
    err = parse_error(make_bvh(small_text.replace("4 5 6", "4 5 \0").encode()))
    assert (err.line, err.col) == (20, 5)
    assert parse_error(make_bvh(b"\0" * 1000)).line == 1


def test_read_non_utf8_header(make_bvh: MakeBvh, small_text: str) -> None:
    err = parse_error(make_bvh(small_text.replace("Spine", "Sp\xefne").encode("latin-1")))
    assert (err.line, err.col) == (6, 10) and "UTF-8" in err.message and "0xef" in err.message


def test_read_non_utf8_motion(make_bvh: MakeBvh, small_text: str) -> None:
    err = parse_error(make_bvh(small_text.replace("4 5 6", "4 5 \xff").encode("latin-1")))
    assert (err.line, err.col) == (20, 5) and "expected a number" in err.message


def test_read_missing_file(tmp_path: Path) -> None:
    with pytest.raises(ParseError, match="no such file") as info:
        bvh.read(tmp_path / "nope.bvh")
    assert info.value.path == os.fspath(tmp_path / "nope.bvh")


def test_read_directory(tmp_path: Path) -> None:
    with pytest.raises(ParseError, match="directory"):
        bvh.read(tmp_path)


def test_read_extra_lines_warn_and_are_ignored(make_bvh: MakeBvh, small_text: str) -> None:
    path = make_bvh(small_text + "7 8 9 1 2 3 4 5 6\n\nnot even numbers\n")
    with pytest.warns(ArmaturaWarning, match=r"declares 2 frames but 4 lines") as record:
        data = bvh.read(path)
    assert str(path) in str(record[0].message) and "lines 21-23" in str(record[0].message)
    assert data.frame_count == 2


def test_read_frames_zero_with_lines_warns(make_bvh: MakeBvh, small_text: str) -> None:
    with pytest.warns(ArmaturaWarning):
        data = bvh.read(make_bvh(small_text.replace("Frames: 2", "Frames: 0")))
    assert data.frame_count == 0 and data.clip.channels == ()


@HYPOTHESIS
@given(cut=st.integers(0, 400), insert=st.binary(max_size=6), at=st.integers(0, 400))
def test_read_mangled_never_crashes(
    make_bvh: MakeBvh, small_text: str, cut: int, insert: bytes, at: int
) -> None:
    data = small_text.encode()
    mangled = data[:at] + insert + data[at:]
    mangled = mangled[: len(mangled) - cut] if cut else mangled
    path = make_bvh(mangled, "mangled.bvh")
    try:
        read_quiet(path)
    except ArmaturaError as err:
        assert isinstance(err, ParseError) and err.line is not None


# ------------------------------------------------------------------------------------- write


def simple_skeleton() -> Skeleton:
    return Skeleton.from_offsets(
        ["root", "spine", "head", "arm", "hand"],
        [-1, 0, 1, 1, 3],
        [[0, 1, 0], [0, 2, 0], [0, 3, 0], [1, 0, 0], [2, 0, 0]],
    )


def simple_clip(times: NDArray[np.float64] | None = None) -> Clip:
    times = np.array([0.0, 0.04, 0.08]) if times is None else times
    rng = np.random.default_rng(0)
    rot = Rotation.random(times.size, random_state=1).as_quat()
    return Clip(
        "c",
        (
            Channel("root", "translation", Track(times, rng.normal(size=(times.size, 3)))),
            Channel("root", "rotation", Track(times, rot)),
            Channel("spine", "rotation", Track(times, Rotation.random(times.size, 2).as_quat())),
            Channel("arm", "rotation", Track(times, Rotation.random(times.size, 3).as_quat())),
        ),
    )


def test_write_default_layout_text(tmp_path: Path) -> None:
    path = tmp_path / "out.bvh"
    bvh.write(path, simple_skeleton(), simple_clip())
    text = path.read_text()
    assert text.startswith(  # portable: a joint with position channels gets OFFSET 0
        "HIERARCHY\nROOT root\n{\n\tOFFSET 0.0 0.0 0.0\n"
        "\tCHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation "
        "Xrotation\n\tJOINT spine\n"
    )
    assert "\t\tEnd Site\n\t\t{\n\t\t\tOFFSET 0.0 3.0 0.0\n\t\t}\n" in text
    assert "MOTION\nFrames: 3\nFrame Time: 0.04\n" in text
    data = bvh.read(path)
    assert data.end_site == (False, False, True, False, True)
    assert data.channels[1] == ("Zrotation", "Yrotation", "Xrotation")
    assert data.skeleton.names == ("root", "spine", "spine_End", "arm", "arm_End")


@pytest.mark.parametrize(
    ("written", "read_as", "root_offset"),
    [
        ("portable", "replace", 0.0),
        ("portable", "add", 0.0),
        ("replace", "replace", 1.0),
        ("add", "add", 1.0),
    ],
)
def test_write_position_modes_read_back(
    tmp_path: Path, written: str, read_as: str, root_offset: float
) -> None:
    skeleton, clip = simple_skeleton(), simple_clip()
    path = tmp_path / "out.bvh"
    bvh.write(path, skeleton, clip, positions=written)  # type: ignore[arg-type]
    ref = reference_read(path)
    assert ref.offsets[0, 1] == root_offset
    first = clip.channel("root", "translation")
    assert first is not None
    expected = first.track.values[0] - (ref.offsets[0] if written == "add" else 0.0)
    np.testing.assert_allclose(ref.motion[0, :3], expected, atol=1e-6)
    back = bvh.read(path, positions=read_as)  # type: ignore[arg-type]
    times = np.array([0.0, 0.04, 0.08])
    want = local_to_model(skeleton, sample(clip, skeleton, times))[..., :3, 3]
    got = local_to_model(back.skeleton, sample(back.clip, back.skeleton, times))[..., :3, 3]
    np.testing.assert_allclose(got, want, atol=1e-5)
    for k in range(3):  # the naive reader with the same rule sees the same joints
        world = ref.world_positions(ref.motion[k], add=read_as == "add")
        np.testing.assert_allclose(world, want[k], atol=1e-5)


def test_write_positions_mode_is_checked(tmp_path: Path) -> None:
    with pytest.raises(ValidationError, match="positions: expected 'portable'"):
        bvh.write(tmp_path / "o.bvh", simple_skeleton(), simple_clip(), positions="x")  # type: ignore[arg-type]
    assert not (tmp_path / "o.bvh").exists()
    with pytest.raises(ValidationError, match="positions: expected 'replace' or 'add'"):
        bvh.read(DATA / "cmu_01_01_forward_jumps.bvh", positions="sum")  # type: ignore[arg-type]


def test_write_read_reproduces_motion(tmp_path: Path) -> None:
    skeleton, clip = simple_skeleton(), simple_clip()
    path = tmp_path / "out.bvh"
    bvh.write(path, skeleton, clip)
    back = bvh.read(path)
    times = np.array([0.0, 0.04, 0.08])
    a = sample(clip, skeleton, times)
    b = sample(back.clip, back.skeleton, times)
    np.testing.assert_allclose(b.translation, a.translation, atol=1e-6)
    assert rotation_angle(a.rotation.reshape(-1, 4), b.rotation.reshape(-1, 4)).max() < 1e-6


def test_write_default_frame_time_single_keys(tmp_path: Path) -> None:
    skeleton = simple_skeleton()
    clip = Clip("still", (Channel("spine", "rotation", Track([0.0], [[0, 0, 0, 1.0]])),))
    path = tmp_path / "still.bvh"
    bvh.write(path, skeleton, clip)
    data = bvh.read(path)
    assert data.frame_count == 1 and data.frame_time == pytest.approx(1 / 30, abs=1e-15)


def test_write_frame_time_resamples(tmp_path: Path) -> None:
    skeleton, clip = simple_skeleton(), simple_clip()
    path = tmp_path / "fine.bvh"
    bvh.write(path, skeleton, clip, frame_time=0.01)
    data = bvh.read(path)
    assert data.frame_count == 9 and data.frame_time == 0.01
    t = np.arange(9) * 0.01
    a, b = sample(clip, skeleton, t), sample(data.clip, data.skeleton, t)
    assert rotation_angle(a.rotation.reshape(-1, 4), b.rotation.reshape(-1, 4)).max() < 1e-6


def test_write_clip_start_is_frame_zero(tmp_path: Path) -> None:
    skeleton = simple_skeleton()
    clip = simple_clip(np.array([1.0, 1.5, 2.0]))
    path = tmp_path / "late.bvh"
    bvh.write(path, skeleton, clip)
    data = bvh.read(path)
    assert data.frame_count == 3 and data.frame_time == 0.5
    a = sample(clip, skeleton, [1.5])
    b = sample(data.clip, data.skeleton, [0.5])
    np.testing.assert_allclose(a.translation, b.translation, atol=1e-6)


def test_write_multiple_roots(make_bvh: MakeBvh, tmp_path: Path) -> None:
    text = TWO_ROOTS + "Frames: 2\nFrame Time: 0.1\n1 1 1 90\n2 2 2 -45\n"
    data = bvh.read(make_bvh(text))
    out = tmp_path / "two.bvh"
    bvh.write(out, data.skeleton, data.clip, channels=data.channels)
    np.testing.assert_allclose(
        reference_read(out).motion, [[1, 1, 1, 90], [2, 2, 2, -45]], atol=1e-6
    )
    assert bvh.read(out).skeleton.names == data.skeleton.names


def test_write_rejects_translation_without_position_channels(tmp_path: Path) -> None:
    skeleton = simple_skeleton()
    clip = Clip("c", (Channel("spine", "translation", Track([0.0, 1.0], [[0, 2, 0], [0, 2, 1]])),))
    with pytest.raises(ValidationError, match=r"spine.*position"):
        bvh.write(tmp_path / "x.bvh", skeleton, clip)
    assert list(tmp_path.iterdir()) == []


def test_write_rejects_rotation_its_channels_cannot_hold(tmp_path: Path) -> None:
    skeleton = simple_skeleton()
    q = Rotation.from_euler("X", [[0.0], [30.0]], degrees=True).as_quat()
    clip = Clip("c", (Channel("spine", "rotation", Track([0.0, 1.0], q)),))
    layout = [(), ("Zrotation",), (), (), ()]
    with pytest.raises(ValidationError, match=r"spine.*Zrotation"):
        bvh.write(tmp_path / "x.bvh", skeleton, clip, channels=layout)
    layout[1] = ("Xrotation",)
    bvh.write(tmp_path / "x.bvh", skeleton, clip, channels=layout)
    np.testing.assert_allclose(
        reference_read(tmp_path / "x.bvh").motion, [[0.0], [30.0]], atol=1e-6
    )


def test_write_rejects_animated_leaf_as_end_site(tmp_path: Path) -> None:
    q = Rotation.from_euler("X", [[0.0], [30.0]], degrees=True).as_quat()
    clip = Clip("c", (Channel("head", "rotation", Track([0.0, 1.0], q)),))
    with pytest.raises(ValidationError, match="head"):
        bvh.write(tmp_path / "x.bvh", simple_skeleton(), clip, channels=[(), (), (), (), ()])
    bvh.write(tmp_path / "x.bvh", simple_skeleton(), clip)  # default: head keeps a JOINT
    assert bvh.read(tmp_path / "x.bvh").end_site == (False, False, False, False, True)


def test_write_rejects_scale(tmp_path: Path) -> None:
    clip = Clip("c", (Channel("spine", "scale", Track([0.0], [[2.0, 2.0, 2.0]])),))
    with pytest.raises(ValidationError, match="scaled"):
        bvh.write(tmp_path / "x.bvh", simple_skeleton(), clip)


def test_write_bad_channels(tmp_path: Path) -> None:
    skeleton, clip = simple_skeleton(), simple_clip()
    path = tmp_path / "x.bvh"
    with pytest.raises(ValidationError, match="5 entries"):
        bvh.write(path, skeleton, clip, channels=[()])
    with pytest.raises(ValidationError, match="unknown channel"):
        bvh.write(path, skeleton, clip, channels=[("Wrotation",), (), (), (), ()])
    with pytest.raises(ValidationError, match="twice"):
        bvh.write(path, skeleton, clip, channels=[("Xrotation", "xrotation"), (), (), (), ()])
    assert not path.exists()


@pytest.mark.parametrize(
    "kwargs",
    [
        {"precision": -1},
        {"precision": 2.5},
        {"frame_time": 0.0},
        {"frame_time": float("nan")},
        {"frame_time": "0.1"},
        {"frame_time": 1e-12},
    ],
)
def test_write_bad_arguments(tmp_path: Path, kwargs: dict[str, object]) -> None:
    with pytest.raises(ValidationError):
        bvh.write(tmp_path / "x.bvh", simple_skeleton(), simple_clip(), **kwargs)  # type: ignore[arg-type]


def test_write_bad_types(tmp_path: Path) -> None:
    with pytest.raises(ValidationError, match="Skeleton"):
        bvh.write(tmp_path / "x.bvh", "skeleton", simple_clip())  # type: ignore[arg-type]
    with pytest.raises(ValidationError, match="Clip"):
        bvh.write(tmp_path / "x.bvh", simple_skeleton(), None)  # type: ignore[arg-type]


def test_write_rejects_names_bvh_cannot_hold(tmp_path: Path) -> None:
    skeleton = Skeleton.from_offsets(["left hand"], [-1], [[0, 0, 0]])
    with pytest.raises(ValidationError, match="whitespace"):
        bvh.write(tmp_path / "x.bvh", skeleton, Clip("c", ()))


def test_write_failure_keeps_the_old_file(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    path = tmp_path / "keep.bvh"
    path.write_text("old contents")

    def broken_replace(src: str, dst: str) -> None:
        raise OSError("disk full")

    monkeypatch.setattr(os, "replace", broken_replace)
    with pytest.raises(ArmaturaError, match=r"keep\.bvh: cannot write the file \(disk full\)"):
        bvh.write(path, simple_skeleton(), simple_clip())
    assert path.read_text() == "old contents"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["keep.bvh"]


def test_write_overwrites_atomically(tmp_path: Path) -> None:
    path = tmp_path / "x.bvh"
    path.write_text("old")
    bvh.write(path, simple_skeleton(), simple_clip())
    assert path.read_text().startswith("HIERARCHY")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["x.bvh"]


# ----------------------------------------------------------------------- property round trips


@st.composite
def bvh_texts(draw: st.DrawFn) -> str:
    """A random well-formed BVH: 1-6 joints in one or more roots, any channel layouts, End
    Sites on some joints, 1-4 frames."""
    count = draw(st.integers(1, 6))
    parents = [-1]
    for j in range(1, count):
        chain = [j - 1]
        while parents[chain[-1]] >= 0:
            chain.append(parents[chain[-1]])
        parents.append(draw(st.sampled_from([*chain, -1])))
    layout: list[tuple[str, ...]] = []
    for _ in range(count):
        order = draw(st.permutations(NAMES))
        layout.append(tuple(order[: draw(st.integers(0, 6))]))
    ends = [draw(st.booleans()) for _ in range(count)]
    coord = st.integers(-500_000, 500_000).map(lambda v: v / 10_000)
    angle = st.integers(-1_800_000, 1_800_000).map(lambda v: v / 10_000)
    lines = ["HIERARCHY"]
    depth: list[int] = []
    for j in range(count):
        while depth and depth[-1] != parents[j]:
            k = depth.pop()
            if ends[k]:
                lines += ["End Site", "{", f"OFFSET {draw(coord)} {draw(coord)} 0", "}"]
            lines.append("}")
        lines += [
            ("ROOT" if parents[j] < 0 else "JOINT") + f" j{j}",
            "{",
            f"OFFSET {draw(coord)} {draw(coord)} {draw(coord)}",
            f"CHANNELS {len(layout[j])} " + " ".join(layout[j]),
        ]
        depth.append(j)
    while depth:
        k = depth.pop()
        if ends[k]:
            lines += ["End Site", "{", "OFFSET 0 1 0", "}"]
        lines.append("}")
    frames = draw(st.integers(1, 4))
    lines += ["MOTION", f"Frames: {frames}", "Frame Time: 0.0333333"]
    for _ in range(frames):
        row = [draw(coord if "position" in c else angle) for chans in layout for c in chans]
        lines.append(" ".join(str(v) for v in row))
    return "\n".join(lines) + "\n"


@HYPOTHESIS
@given(text=bvh_texts())
def test_property_read_matches_reference(make_bvh: MakeBvh, text: str) -> None:
    path = make_bvh(text, "random.bvh")
    data = bvh.read(path)
    ref = reference_read(path)
    times = np.arange(ref.frames_declared) * ref.frame_time
    world = local_to_model(data.skeleton, sample(data.clip, data.skeleton, times))[..., :3, 3]
    for k in range(ref.frames_declared):
        np.testing.assert_allclose(world[k], ref.world_positions(ref.motion[k]), atol=1e-9)


@HYPOTHESIS
@given(text=bvh_texts())
def test_property_write_read_reproduces_channel_values(
    make_bvh: MakeBvh, tmp_path: Path, text: str
) -> None:
    data = bvh.read(make_bvh(text, "random.bvh"))
    out = tmp_path / "again.bvh"
    kept = {"channels": data.channels, "frame_time": data.frame_time}
    bvh.write(out, data.skeleton, data.clip, positions="replace", **kept)  # type: ignore[arg-type]
    a, b = reference_read(tmp_path / "random.bvh"), reference_read(out)
    portable = tmp_path / "portable.bvh"
    bvh.write(portable, data.skeleton, data.clip, **kept)  # type: ignore[arg-type]
    c = reference_read(portable)
    for k in range(a.motion.shape[0] if a.motion.shape[1] else 0):  # Blender's = three.js's
        want = a.world_positions(a.motion[k])
        np.testing.assert_allclose(c.world_positions(c.motion[k]), want, atol=1e-5)
        np.testing.assert_allclose(c.world_positions(c.motion[k], add=True), want, atol=1e-5)
    assert b.channels == a.channels and b.parents == a.parents
    np.testing.assert_array_equal(b.offsets, a.offsets)
    if a.motion.shape[1] == 0:  # no channels: the clip is empty and has no frame count to keep
        return
    assert b.motion.shape == a.motion.shape
    for j in range(len(a.names)):
        pos = [c for n, c in zip(a.channels[j], a.columns(j), strict=True) if "position" in n]
        np.testing.assert_allclose(b.motion[:, pos], a.motion[:, pos], atol=1e-6, rtol=0)
        ra, rb = scipy_rotations(a, j, a.motion), scipy_rotations(b, j, b.motion)
        if ra is not None and rb is not None:
            assert (ra.inv() * rb).magnitude().max() < 1e-6


@HYPOTHESIS
@given(seed=st.integers(0, 2**32 - 1), count=st.integers(1, 6), frames=st.integers(1, 5))
def test_property_default_layout_round_trip(
    tmp_path: Path, seed: int, count: int, frames: int
) -> None:
    rng = np.random.default_rng(seed)
    parents = [-1]
    for j in range(1, count):  # depth-first: the previous joint, one of its ancestors or a root
        chain = [j - 1]
        while parents[chain[-1]] >= 0:
            chain.append(parents[chain[-1]])
        parents.append(int(rng.choice([*chain, -1])) if rng.random() < 0.4 else j - 1)
    offsets = np.round(rng.normal(size=(count, 3)) * 10, 3)
    skeleton = Skeleton.from_offsets([f"j{j}" for j in range(count)], parents, offsets)
    times = np.arange(frames) * 0.05
    channels = []
    for j in range(count):
        if rng.random() < 0.8:
            channels.append(
                Channel(
                    f"j{j}",
                    "rotation",
                    Track(
                        times, Rotation.random(frames, random_state=rng.integers(1 << 31)).as_quat()
                    ),
                )
            )
        if parents[j] < 0:
            channels.append(
                Channel(f"j{j}", "translation", Track(times, rng.normal(size=(frames, 3)) * 50))
            )
    clip = Clip("random", tuple(channels))
    path = tmp_path / "api.bvh"
    bvh.write(path, skeleton, clip)
    back = bvh.read(path)
    assert back.frame_count == frames
    a, b = sample(clip, skeleton, times), sample(back.clip, back.skeleton, times)
    np.testing.assert_allclose(b.translation, a.translation, atol=1e-6)
    animated = [j for j in range(count) if not back.end_site[j]]
    angle = rotation_angle(
        a.rotation[:, animated].reshape(-1, 4), b.rotation[:, animated].reshape(-1, 4)
    )
    assert angle.max() < 1e-6
