"""BVH position channels against an independent reader: three.js's own BVHLoader.

three.js (``three/examples/jsm/loaders/BVHLoader.js``, run by ``tests/tools/three_bvh.mjs``
in one Node process for every file here) *adds* a joint's position channels to its OFFSET;
Blender *replaces* the OFFSET with them, which is armatura's default reading
(``bvh.read(path, positions="add")`` gives three.js's). Checked, as joint world positions at
frame times and half-way between frames:

- the CMU files in tests/data/bvh (root OFFSET 0, so both readings agree) read as three.js
  reads them;
- a hand-written file with a non-zero root OFFSET, position channels on a non-root joint and a
  joint with only some position axes: ``positions="add"`` matches three.js, the default reading
  differs from it by exactly the OFFSETs;
- files ``bvh.write`` writes (default ``positions``), and a glTF converted by ``armatura
  convert``, read the same in three.js and in armatura.

BVHLoader keeps End Sites as bones named ``ENDSITE`` in the same depth-first order as
armatura's skeleton, so joints are matched by index. It stores keys as float32, hence the
tolerance: 1e-6 of the motion's extent.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from armatura.anim.clip import Channel, Clip
from armatura.anim.sample import sample
from armatura.anim.track import Track
from armatura.errors import ArmaturaWarning
from armatura.io import bvh
from armatura.math.euler import from_euler
from armatura.skeleton.fk import model_positions
from armatura.skeleton.pose import Pose
from armatura.skeleton.skeleton import Skeleton
from assets import TEST_DATA
from cli_run import run_cli

ROOT = Path(__file__).resolve().parents[2]
SCRIPT = ROOT / "tests" / "tools" / "three_bvh.mjs"
MODULES = ROOT / ".ci" / "node" / "node_modules"
THREE = "three@0.187.0"
# with the glTF validator in the same command: `npm install --no-save` of one removes the other
INSTALL = f"npm install --prefix .ci/node --no-save --silent gltf-validator@2.0.0-dev.3.10 {THREE}"
CMU = sorted((TEST_DATA / "bvh").glob("*.bvh"))
FOX = (
    TEST_DATA / "gltf" / "Fox" / "Fox.glb"
)  # skinned; b_Hip_01 (not the root) has translation keys
REL = 1e-6

# (b): non-zero root OFFSET; Neck: all three position channels on a non-root joint; Arm: only X
# and Z positions, written between rotation channels. Motion values are filled in below.
HAND = """HIERARCHY
ROOT Hips
{
\tOFFSET 10 90 -5
\tCHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
\tJOINT Chest
\t{
\t\tOFFSET 0 12 1
\t\tCHANNELS 3 Zrotation Xrotation Yrotation
\t\tJOINT Neck
\t\t{
\t\t\tOFFSET 0 15 0
\t\t\tCHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
\t\t\tEnd Site
\t\t\t{
\t\t\t\tOFFSET 0 8 0
\t\t\t}
\t\t}
\t\tJOINT Arm
\t\t{
\t\t\tOFFSET 6 10 0.5
\t\t\tCHANNELS 4 Yrotation Xposition Zposition Xrotation
\t\t\tJOINT Hand
\t\t\t{
\t\t\t\tOFFSET 20 0 0
\t\t\t\tCHANNELS 3 Zrotation Yrotation Xrotation
\t\t\t\tEnd Site
\t\t\t\t{
\t\t\t\t\tOFFSET 5 0 0
\t\t\t\t}
\t\t\t}
\t\t}
\t}
}
MOTION
Frames: {frames}
Frame Time: 0.25
"""
HAND_OFFSETS = {"Hips": (10, 90, -5), "Neck": (0, 15, 0), "Arm": (6, 10, 0.5)}
HAND_COLUMNS = 6 + 3 + 6 + 4 + 3


@dataclass
class Case:
    """One BVH file for three.js, the times it is sampled at, and what went wrong making it."""

    path: Path | None = None
    times: list[float] = field(default_factory=list)
    error: BaseException | None = None


def _read(path: Path) -> bvh.Bvh:
    """A BVH file (default reading), without the warning of Boxing_Toes.bvh's extra motion
    line (three.js also reads the declared frames only)."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", ".*Frames: declares", ArmaturaWarning)
        return bvh.read(path)


def _times(data: bvh.Bvh) -> list[float]:
    """Some frames and the points half-way to the next one."""
    n = data.frame_count
    keys = {0, 1, n // 5, n // 2, (4 * n) // 5, n - 1}
    frames = sorted({float(k) for k in keys if 0 <= k < n} | {k + 0.5 for k in keys if k + 1 < n})
    # float32 times: BVHLoader stores key times as float32, so a frame's float64 time would fall
    # a rounding step (up to 1e-6 s at 20 s) before or after the key three.js holds
    return np.float32(np.asarray(frames) * data.frame_time).astype(float).tolist()


def _hand_file(path: Path) -> Case:
    rng = np.random.default_rng(7)
    frames = 5
    values = rng.uniform(-40.0, 40.0, (frames, HAND_COLUMNS))
    values[:, :3] = rng.uniform(-8.0, 8.0, (frames, 3))  # Hips positions
    values[:, 9:12] = rng.uniform(-3.0, 3.0, (frames, 3))  # Neck positions
    values[:, 16:18] = rng.uniform(-2.0, 2.0, (frames, 2))  # Arm X, Z positions
    rows = "\n".join(" ".join(f"{v:.5f}" for v in row) for row in values)
    path.write_text(HAND.replace("{frames}", str(frames)) + rows + "\n")
    return Case(path, _times(bvh.read(path)))


def _written_skeleton() -> tuple[Skeleton, Clip, tuple[tuple[str, ...], ...]]:
    """Root away from the origin at rest; 'slider' (not the root) translates and rotates.

    The layout is given because ``channels=None`` gives non-root joints no position channels;
    ``positions=`` is left at its default."""
    names = ("root", "spine", "slider", "tip")
    rest = np.array([[3.0, 100.0, -7.0], [0.0, 10.0, 0.0], [0.0, 5.0, 2.0], [0.0, 4.0, 0.0]])
    skeleton = Skeleton(names, np.array([-1, 0, 1, 2], dtype=np.int32), Pose.from_arrays(rest))
    times = np.array([0.0, 0.3, 0.6, 1.0])
    rng = np.random.default_rng(3)

    def turns() -> Track:
        return Track(times, from_euler(np.radians(rng.uniform(-50, 50, (4, 3))), "zyx"))

    channels = (
        Channel("root", "translation", Track(times, rest[0] + rng.uniform(-20, 20, (4, 3)))),
        Channel("root", "rotation", turns()),
        Channel("spine", "rotation", turns()),
        Channel("slider", "translation", Track(times, rest[2] + rng.uniform(-3, 3, (4, 3)))),
        Channel("slider", "rotation", turns()),
    )
    rotations = ("Zrotation", "Yrotation", "Xrotation")
    layout = (("Xposition", "Yposition", "Zposition", *rotations), rotations)
    layout += (("Xposition", "Yposition", "Zposition", *rotations), ())
    return skeleton, Clip("slide", channels), layout


def _written_file(path: Path) -> Case:
    try:
        skeleton, clip, layout = _written_skeleton()
        bvh.write(path, skeleton, clip, channels=layout, frame_time=0.1)
        return Case(path, _times(bvh.read(path)))
    except Exception as exc:  # reported by the test that needs this file
        return Case(error=exc)


def _converted_file(path: Path) -> Case:
    done = run_cli("convert", str(FOX), str(path))
    if done.returncode != 0:
        return Case(error=RuntimeError(f"armatura convert failed:\n{done.stderr[-2000:]}"))
    return Case(path, _times(bvh.read(path)))


@pytest.fixture(scope="module")
def cases(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Case]:
    work = tmp_path_factory.mktemp("three_bvh")
    out = {p.stem: Case(p, _times(_read(p))) for p in CMU}
    out["hand"] = _hand_file(work / "hand.bvh")
    out["written"] = _written_file(work / "written.bvh")
    out["converted"] = _converted_file(work / "fox.bvh")
    return out


@pytest.fixture(scope="module")
def three(cases: dict[str, Case], tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    """three.js's reading of every case (one Node run): names, positions (T, J, 3)."""
    node = shutil.which("node")
    if node is None:
        pytest.skip(f"Node.js not found: install Node.js (>= 18) and run `{INSTALL}`")
    if not (MODULES / "three" / "examples" / "jsm" / "loaders" / "BVHLoader.js").exists():
        pytest.skip(f"three.js not installed in .ci/node: run `{INSTALL}`")
    work = tmp_path_factory.mktemp("three_out")
    request, result = work / "request.json", work / "result.json"
    files = [{"path": str(c.path), "times": c.times} for c in cases.values() if c.path]
    request.write_text(json.dumps({"files": files}))
    cmd = [node, str(SCRIPT), str(request), str(result), str(MODULES)]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=120, check=False)
    if done.returncode != 0:
        raise RuntimeError(f"three_bvh.mjs failed:\n{done.stderr[-4000:]}")
    raw = json.loads(result.read_text())
    out: dict[str, Any] = {}
    for key, case in cases.items():
        if case.path is None:
            continue
        got = raw[str(case.path)]
        if "error" in got:
            raise RuntimeError(got["error"])
        out[key] = {"names": got["names"], "positions": np.asarray(got["positions"])}
    return out


def _case(cases: dict[str, Case], key: str) -> Path:
    case = cases[key]
    if case.error is not None:
        raise case.error
    assert case.path is not None
    return case.path


def _ours(data: bvh.Bvh, times: list[float]) -> np.ndarray:
    return model_positions(data.skeleton, sample(data.clip, data.skeleton, np.asarray(times)))


def _check_names(data: bvh.Bvh, names: list[str]) -> None:
    want = [
        "ENDSITE" if end else name.split()[0]
        for name, end in zip(data.skeleton.names, data.end_site, strict=True)
    ]
    assert names == want


def _error(ours: np.ndarray, theirs: np.ndarray) -> float:
    """Largest joint position difference, relative to the motion's extent (at least 1)."""
    assert ours.shape == theirs.shape
    size = max(1.0, float(np.ptp(theirs, axis=(0, 1)).max()))
    return float(np.abs(ours - theirs).max()) / size


@pytest.mark.parametrize("stem", [p.stem for p in CMU])
def test_cmu_files_read_as_threejs_reads_them(
    stem: str, cases: dict[str, Case], three: dict[str, Any]
) -> None:
    path = _case(cases, stem)
    data = _read(path)
    _check_names(data, three[stem]["names"])
    assert not np.any(data.skeleton.rest.translation[0]), "root OFFSET is not 0"
    assert _error(_ours(data, cases[stem].times), three[stem]["positions"]) < REL


def test_add_reading_matches_threejs_on_offsets_and_partial_positions(
    cases: dict[str, Case], three: dict[str, Any]
) -> None:
    data = bvh.read(_case(cases, "hand"), positions="add")
    _check_names(data, three["hand"]["names"])
    assert _error(_ours(data, cases["hand"].times), three["hand"]["positions"]) < REL


def test_default_reading_differs_from_threejs_by_the_offsets(
    cases: dict[str, Case], three: dict[str, Any]
) -> None:
    data = bvh.read(_case(cases, "hand"))
    ours, theirs = _ours(data, cases["hand"].times), three["hand"]["positions"]
    j = {name: data.skeleton.index(name) for name in ("Hips", "Chest", "Neck", "Arm")}
    # the root moves by its OFFSET, and so does everything below it
    shift = theirs - ours
    assert np.allclose(shift[:, j["Hips"]], HAND_OFFSETS["Hips"], atol=1e-4)
    assert np.allclose(shift[:, j["Chest"]], HAND_OFFSETS["Hips"], atol=1e-4)
    # a non-root joint's local translation lacks its (rotated) OFFSET; an axis without a
    # position channel is 0, not the OFFSET's
    for name, parent in (("Neck", "Chest"), ("Arm", "Chest")):
        extra = (theirs[:, j[name]] - theirs[:, j[parent]]) - (
            ours[:, j[name]] - ours[:, j[parent]]
        )
        length = np.linalg.norm(HAND_OFFSETS[name])
        assert np.allclose(np.linalg.norm(extra, axis=-1), length, atol=1e-4), name
    assert _error(ours, theirs) > 1e-2


def test_written_files_read_the_same_in_threejs(
    cases: dict[str, Case], three: dict[str, Any]
) -> None:
    path = _case(cases, "written")
    data = bvh.read(path)
    _check_names(data, three["written"]["names"])
    moving = np.array(["Xposition" in chans for chans in data.channels])
    assert moving.tolist() == [True, False, True, False]  # root and slider
    assert np.all(data.skeleton.rest.translation[moving] == 0.0), "OFFSET on position joints"
    times = cases["written"].times
    ours = _ours(data, times)
    assert _error(ours, three["written"]["positions"]) < REL
    skeleton, clip, _ = _written_skeleton()  # and both are the motion that was written
    assert _error(ours, model_positions(skeleton, sample(clip, skeleton, np.asarray(times)))) < REL


def test_converted_gltf_reads_the_same_in_threejs(
    cases: dict[str, Case], three: dict[str, Any]
) -> None:
    path = _case(cases, "converted")
    data = bvh.read(path)
    _check_names(data, three["converted"]["names"])
    moving = [j for j, chans in enumerate(data.channels) if "Xposition" in chans]
    assert len(moving) >= 2 and any(data.skeleton.parents[j] >= 0 for j in moving)
    assert _error(_ours(data, cases["converted"].times), three["converted"]["positions"]) < REL
