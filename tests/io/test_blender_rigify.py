"""Against Blender itself: Blender's Rigify human, animated and exported by Blender's BVH and
glTF exporters (tests/tools/blender_rigify.py), read by armatura and compared with what
Blender's own importers show; what armatura writes from it goes back through Blender's
importers. Blender starts three times for the module (``make``, one BVH import batch, one
glTF import batch), besides the session fixture's numpy probe; about 17 s in all.

Frames. The rig is keyed on scene frames 1..20 at 30 fps. Blender's BVH exporter writes scene
frame ``f`` as file frame ``f - 1`` (``Frame Time: 0.033333``), its BVH importer puts file
frame ``k`` on Blender frame ``1 + k``; its glTF exporter puts frame ``f`` at ``f / 30`` s and
its glTF importer puts time ``t`` on frame ``t * 30`` (evaluated as a subframe where ``t`` is
not a whole frame). Axes: the BVH exporter writes Blender's axes (Z up); both importers read
the file as Y up, Blender ``(x, y, z)`` = file ``(x, -z, y)``.
"""

from __future__ import annotations

import json
import re
import subprocess
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from numpy.typing import NDArray

from armatura.anim import sample
from armatura.io import bvh
from armatura.io.bvh.from_asset import bvh_name
from armatura.io.gltf.reader import read as read_gltf
from armatura.skeleton.fk import model_positions
from cli_run import run_cli

FPS = 30
HEAD, FOOT = "spine.006", "foot.L"
WALK = Path(__file__).parents[1] / "data" / "bvh" / "cmu_131_01_start_walk_stop.bvh"
VR_SOLVES = {"driven_exact.glb": ("--no-smooth",), "driven.glb": ()}


@dataclass
class Rig:
    """Blender's exports, armatura's conversions of them, and Blender's imports of all."""

    folder: Path
    pose: dict[str, Any]
    runs: dict[str, subprocess.CompletedProcess[str]] = field(default_factory=dict)
    bvh_imports: dict[str, Any] = field(default_factory=dict)
    gltf_imports: dict[str, Any] = field(default_factory=dict)
    gltf_frames: dict[str, list[float]] = field(default_factory=dict)

    @property
    def bvh(self) -> Path:
        return self.folder / "rig_zup.bvh"

    @property
    def glb(self) -> Path:
        return self.folder / "rig.glb"

    @property
    def size(self) -> float:
        """The figure's size: the largest extent of the rest joints (meters)."""
        rest = np.array(list(self.pose["rest"].values()))
        return float(np.ptp(rest, axis=0).max())

    def frames(self) -> list[int]:
        first, last = self.pose["frame_range"]
        return list(range(first, last + 1))

    def heads(self, names: list[str]) -> NDArray[np.float64]:
        """pose.json heads ``(frames, len(names), 3)`` (Blender's frame)."""
        return np.array(
            [[self.pose["heads"][repr(float(f))][n] for n in names] for f in self.frames()]
        )

    def out(self, name: str) -> Path:
        return self.folder / name

    def converted(self, key: str) -> Path:
        done = self.runs[key]
        assert done.returncode == 0, f"armatura convert {key} failed:\n{done.stdout}{done.stderr}"
        return self.out(key)


CONVERSIONS: dict[str, tuple[str, ...]] = {
    "from_glb.bvh": ("rig.glb",),
    "from_bvh.glb": ("rig_zup.bvh",),
    "from_bvh_up_z.glb": ("rig_zup.bvh", "--up", "z"),
    "from_bvh_up_y.glb": ("rig_zup.bvh", "--up", "y"),
}


def _gltf_frames(times: NDArray[np.float64]) -> list[float]:
    """Where Blender's glTF importer puts keys at ``times``: float32 time times the fps."""
    return [float(t) * FPS for t in np.asarray(times).astype(np.float32)]


def _bvh_times(path: Path) -> NDArray[np.float64]:
    data = bvh.read(path)
    return np.arange(data.frame_count) * data.frame_time


@pytest.fixture(scope="module")
def rig(blender: Any, tmp_path_factory: pytest.TempPathFactory) -> Rig:
    work = tmp_path_factory.mktemp("rigify")
    folder = blender.make_rigify(work)
    made = Rig(folder, json.loads((folder / "pose.json").read_text()))
    for target, (source, *options) in CONVERSIONS.items():
        made.runs[target] = run_cli("convert", source, target, *options, cwd=folder)
    ok = [k for k, done in made.runs.items() if done.returncode == 0]
    bvh_files = [made.bvh] + [made.out(k) for k in ok if k.endswith(".bvh")]
    made.bvh_imports = blender.import_bvh([{"path": str(p)} for p in bvh_files], work)
    # rig.glb: the key times Blender wrote, and the times of armatura's BVH made from it
    glb_times = np.unique(
        np.concatenate([c.track.times for c in read_gltf(made.glb).clips[0].channels])
    )
    made.gltf_frames[str(made.glb)] = _gltf_frames(glb_times)
    if "from_glb.bvh" in ok:
        made.gltf_frames[str(made.glb)] += _gltf_frames(_bvh_times(made.out("from_glb.bvh")))
    for k in ok:
        if k.endswith(".glb"):
            made.gltf_frames[str(made.out(k))] = _gltf_frames(_bvh_times(made.bvh))
    # the VR avatar: a trace of the CMU walk drives Blender's Rigify human (item 15.6)
    trace = made.out("walk.csv")
    made.runs["walk.csv"] = run_cli("vr", "trace", str(WALK), "-o", str(trace))
    for key, options in VR_SOLVES.items():
        made.runs[key] = run_cli("vr", "solve", str(trace), "--avatar", "rig.glb", "-o", key,
                                 *options, cwd=folder)  # fmt: skip
        if made.runs[key].returncode == 0:
            made.gltf_frames[str(made.out(key))] = _vr_frames(trace)[1]
    requests = [
        {"path": path, "fps": FPS, "frames": sorted(set(frames))}
        for path, frames in made.gltf_frames.items()
    ]
    made.gltf_imports = blender.import_gltf(requests, work)
    return made


def _file_axes(p: NDArray[np.float64]) -> NDArray[np.float64]:
    """Blender's import frame back to the file's axes: file (x, y, z) = Blender (x, z, -y)."""
    return np.stack([p[..., 0], p[..., 2], -p[..., 1]], axis=-1)


def _bvh_import_heads(
    rig: Rig, path: Path, names: list[str], frames: list[int]
) -> NDArray[np.float64]:
    got = rig.bvh_imports[str(path)]["heads"]
    return np.array([[got[repr(float(f))][n] for n in names] for f in frames])


def test_blender_reimports_its_own_bvh(rig: Rig) -> None:
    """Harness sanity: Blender's BVH import of its own export, mapped back to the file's
    (Blender's Z-up) axes, is the pose Blender exported, frame for frame."""
    names = rig.pose["bones"]
    got = rig.bvh_imports[str(rig.bvh)]
    assert sorted(got["bones"]) == sorted(names)  # End Sites become tails, not bones
    assert got["frame_range"] == rig.pose["frame_range"]  # file frame 0 on Blender frame 1
    theirs = _file_axes(_bvh_import_heads(rig, rig.bvh, names, rig.frames()))
    ours = rig.heads(names)
    assert np.abs(ours[-1] - ours[0]).max() > 0.1  # the figure does move
    assert np.abs(theirs - ours).max() < 1e-4 * rig.size


def _sampled(path: Path, positions: str) -> tuple[list[str], NDArray[np.float64]]:
    data = bvh.read(path, positions=positions)
    times = np.arange(data.frame_count) * data.frame_time
    return list(data.skeleton.names), model_positions(
        data.skeleton, sample(data.clip, data.skeleton, times)
    )


def test_armatura_reads_blenders_bvh_as_blender_does(rig: Rig) -> None:
    """armatura's default BVH reading (position channels replace the OFFSET) is Blender's; the
    three.js rule (``positions="add"``) is about a metre off on this file."""
    names = rig.pose["bones"]
    first, last = rig.pose["frame_range"]
    theirs = _file_axes(_bvh_import_heads(rig, rig.bvh, names, rig.frames()))
    joints, ours = _sampled(rig.bvh, "replace")
    assert ours.shape[0] == last - first + 1
    index = [joints.index(n) for n in names]
    error = np.abs(ours[:, index] - theirs).max()
    assert error < 1e-4 * rig.size, f"default reading is {error:.4g} m off Blender's import"
    joints, added = _sampled(rig.bvh, "add")
    off = np.abs(added[:, [joints.index(n) for n in names]] - theirs).max()
    assert off > 0.25 * rig.size, f"positions='add' should not match Blender (off by {off:.4g})"


def test_armatura_bvh_from_blenders_glb_imports_where_blender_puts_the_glb(rig: Rig) -> None:
    """``armatura convert rig.glb out.bvh``: Blender's BVH import of the result puts every
    joint where Blender's glTF import of rig.glb does (by bone name, frames aligned by time)."""
    target = rig.converted("from_glb.bvh")
    gltf = rig.gltf_imports[str(rig.glb)]
    # Blender's glTF import of its own export is its pose (harness check of the glTF side)
    names = rig.pose["bones"]
    own = np.array(
        [
            [gltf["heads"][repr(f)][n] for n in names]
            for f in _gltf_frames(np.array(rig.frames()) / FPS)
        ]
    )
    assert np.abs(own - rig.heads(names)).max() < 1e-4 * rig.size
    got = rig.bvh_imports[str(target)]
    renamed = {n: bvh_name(n) for n in names}
    missing = [n for n, b in renamed.items() if b not in got["bones"]]
    assert not missing, f"joints missing from {target.name}: {missing[:8]}"
    times = _bvh_times(target)
    first, last = got["frame_range"]
    assert last - first + 1 == len(times) and first == 1
    theirs = _bvh_import_heads(
        rig, target, [renamed[n] for n in names], list(range(first, last + 1))
    )
    gltf_heads = np.array([[gltf["heads"][repr(f)][n] for n in names] for f in _gltf_frames(times)])
    error = np.abs(theirs - gltf_heads).max()
    assert error < 1e-4 * rig.size, f"{target.name} in Blender is {error:.4g} m off rig.glb"


def _gltf_heads(rig: Rig, path: Path, names: list[str]) -> NDArray[np.float64]:
    got = rig.gltf_imports[str(path)]
    return np.array(
        [[got["heads"][repr(f)][n] for n in names] for f in _gltf_frames(_bvh_times(rig.bvh))]
    )


def test_armatura_glb_from_blenders_zup_bvh_stands_up_in_blender(rig: Rig) -> None:
    """``armatura convert rig_zup.bvh out.glb`` detects the Z-up rest pose and turns it to +Y
    up (with a note): Blender's glTF import of the result is Blender's original pose; ``--up
    z`` says the same explicitly, ``--up y`` leaves it lying down."""
    names = rig.pose["bones"]
    height = float(np.ptp(np.array(list(rig.pose["rest"].values()))[:, 2]))
    target = rig.converted("from_bvh.glb")
    assert "note:" in rig.runs["from_bvh.glb"].stdout
    for key in ("from_bvh.glb", "from_bvh_up_z.glb"):
        theirs = _gltf_heads(rig, rig.converted(key), names)
        error = np.abs(theirs - rig.heads(names)).max()
        assert error < 1e-4 * rig.size, f"{key} in Blender is {error:.4g} m off the original pose"
        up = theirs[0, names.index(HEAD), 2] - theirs[0, names.index(FOOT), 2]
        assert up > 0.7 * height, f"{target.name}: head only {up:.3g} m above the foot"
    lying = _gltf_heads(rig, rig.converted("from_bvh_up_y.glb"), names)
    up = lying[0, names.index(HEAD), 2] - lying[0, names.index(FOOT), 2]
    assert up < 0.5 * height, f"--up y should not turn the figure (head {up:.3g} m above foot)"


def test_info_reports_the_rest_height_along_z(rig: Rig) -> None:
    """``armatura info rig_zup.bvh``: the rest height is measured along the detected Z axis
    (about 2 m), not along Y (0.285)."""
    done = run_cli("info", str(rig.bvh))
    assert done.returncode == 0, done.stderr
    height = float(np.ptp(np.array(list(rig.pose["rest"].values()))[:, 2]))
    found = re.search(r"height\D{0,40}?(\d+(?:\.\d+)?(?:[eE][-+]?\d+)?)", done.stdout)
    assert found, f"no height in:\n{done.stdout[-2000:]}"
    printed = float(found.group(1))
    assert printed == pytest.approx(height, rel=0.02), found.group(0)


def _vr_frames(trace_path: Path) -> tuple[NDArray[np.intp], list[float]]:
    """Every 40th trace sample (3 a second at 120 Hz) and the Blender frames of its times."""
    from armatura.io.trace_files import read_trace

    times = read_trace(trace_path).times
    rows = np.arange(0, times.size, 40)
    return rows, [float(t) * FPS for t in times[rows]]


def test_vr_solve_drives_blenders_rigify_avatar(rig: Rig, gltf_validator: Any) -> None:
    """``armatura vr solve walk.csv --avatar rig.glb``: in Blender's glTF import of the result
    the head bone stands on the headset's head point and the hands on the controllers' wrist
    points (the trace's devices with the default offsets undone); the armature object keeps
    its rest transform (the hips carry the travel)."""
    from armatura.io.trace_files import read_trace
    from armatura.math import quat
    from armatura.vr.simulate import DeviceOffsets

    trace = read_trace(rig.converted("walk.csv"))
    rows, frames = _vr_frames(rig.converted("walk.csv"))
    offsets = DeviceOffsets().positions()
    targets = trace.positions[rows] - quat.rotate(trace.rotations[rows], offsets)  # (F, 3, 3)
    bones = [HEAD, "hand.L", "hand.R"]
    errors = {}
    for key in VR_SOLVES:
        out = rig.converted(key)
        got = rig.gltf_imports[str(out)]
        heads = np.array([[got["heads"][repr(f)][n] for n in bones] for f in frames])
        errors[key] = np.linalg.norm(_file_axes(heads) - targets, axis=-1)  # (F, 3)
        assert gltf_validator.problems(gltf_validator.reports([out])[out]) == []
    exact = errors["driven_exact.glb"]
    assert exact.max() < 0.002, f"unsmoothed: head/hands up to {exact.max():.4f} m off"
    smoothed = errors["driven.glb"]
    assert smoothed[:, 0].mean() < 0.02, f"head {smoothed[:, 0].mean():.4f} m off on average"
    driven = read_gltf(rig.out("driven_exact.glb"))
    armature = driven.node_names.index("metarig")
    channels = [c for c in driven.clips[0].channels if c.target == "metarig"]
    for channel in channels:
        values = channel.track.values.reshape(len(channel.track.times), -1)
        assert np.ptp(values, axis=0).max() < 1e-6, f"metarig {channel.path} moves"
    assert armature >= 0
