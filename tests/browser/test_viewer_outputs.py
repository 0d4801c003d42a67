"""The pages that armatura's commands write with ``--view``, in a real browser.

Four commands run once for the module (side by side): ``armatura vr trace`` + ``vr solve
--view`` (the avatar with the trace's headset and controllers), ``armatura lipsync --view``
(a face with morph targets), ``armatura convert BVH GLB --view`` and ``armatura demo --view``
(4 s of the room). Each written page is opened as ``armatura view PAGE.html`` serves it;
three.js inside the page is the independent reference: the picture is drawn and moves,
nothing is logged as an error, node world positions and morph weights equal ``armatura
sample`` within 1e-4, and the tracker markers stand where the trace file (parsed here with
the csv module) puts the devices.
"""

from __future__ import annotations

import csv
import os
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from viewer_page import Viewer, changed, hidden_asset_pixels, spread

from armatura.app.report import sample_report
from armatura.io.gltf.reader import read
from assets import TEST_DATA

ROOT = Path(__file__).resolve().parents[2]
WALK = TEST_DATA / "bvh" / "cmu_131_01_start_walk_stop.bvh"
HOP = TEST_DATA / "bvh" / "cmu_131_03_start_hop_stop.bvh"
TOL = 1e-4


def _armatura(*args: str) -> list[str]:
    return [sys.executable, "-m", "armatura", *args]


@pytest.fixture(scope="module")
def outputs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """The pages written by the commands (their glTF beside them)."""
    out = tmp_path_factory.mktemp("outputs")
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT / "src") + os.pathsep + env.get("PYTHONPATH", "")
    avatar = " && ".join(
        [
            " ".join(_armatura("vr", "trace", str(WALK), "-o", "trace.csv")),
            " ".join(_armatura("vr", "solve", "trace.csv", "-o", "avatar.glb", "--view")),
        ]
    )
    jobs = {
        "avatar": subprocess.Popen(avatar, shell=True, cwd=out, env=env, **_PIPES),
        "talk": subprocess.Popen(
            _armatura("lipsync", "Hello there, nice to meet you", "-o", "talk.glb", "--view"),
            cwd=out, env=env, **_PIPES,
        ),
        "hop": subprocess.Popen(
            _armatura("convert", str(HOP), "hop.glb", "--view"), cwd=out, env=env, **_PIPES
        ),
        # 4 s of the room (the talker speaks from 1.2 s) and a small preview: the page is
        # what is checked here; tests/app/test_demo.py runs the default demo
        "demo": subprocess.Popen(
            _armatura("demo", "--out", "demo", "--view", "--duration", "4", "--fps", "6",
                      "--size", "160x120"), cwd=out, env=env, **_PIPES,
        ),
    }  # fmt: skip
    pages = {}
    for name, job in jobs.items():
        stdout, stderr = job.communicate(timeout=300)
        assert job.returncode == 0, f"{name}: {stderr[-2000:]}"
        # "wrote PAGE (open it: armatura view PAGE)", once per page
        shown = {ln.split()[1] for ln in stdout.splitlines() if ln.endswith(".html)")}
        (page,) = shown
        assert f"wrote {page} (open it: armatura view {page})" in stdout.splitlines()
        pages[name] = out / page
    pages["trace"] = out / "trace.csv"
    return pages


_PIPES: dict[str, object] = {"stdout": subprocess.PIPE, "stderr": subprocess.PIPE, "text": True}


def read_trace_csv(path: Path) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """``times``, ``{device: (T, 3) positions, NaN where invalid}``, from the CSV itself."""
    rows = list(csv.DictReader(path.open()))
    times = np.unique([float(r["time"]) for r in rows])
    out = {d: np.full((times.size, 3), np.nan) for d in ("head", "left", "right")}
    index = {t: k for k, t in enumerate(times.tolist())}
    for r in rows:
        if r["valid"] == "1":
            out[r["device"]][index[float(r["time"])]] = [float(r[c]) for c in "xyz"]
    return times, out


def check_drawn_and_moving(view: Viewer, times: tuple[float, float]) -> None:
    view.js("armatura.show({grid: false, skeleton: false, trackers: false, ui: false})")
    try:
        view.js(f"armatura.setTime({times[0]})")
        first = view.pixels()
        background = hidden_asset_pixels(view)
        assert spread(background) < 1.0
        assert changed(first, background) > 0.002, "the asset is not drawn"
        view.js(f"armatura.setTime({times[1]})")
        assert changed(first, view.pixels()) > 0.0005, "the picture does not change with time"
    finally:
        view.js("armatura.show({grid: true, skeleton: true, trackers: true, ui: true})")


def check_against_sample(view: Viewer, asset: Path, times: list[float]) -> None:
    report = sample_report(asset, times=times)
    for t, sample in zip(times, report["samples"], strict=True):
        view.js(f"armatura.setTime({t})")
        theirs = np.asarray(view.js("armatura.worldMatrices()"), dtype=np.float64)
        ours = np.asarray([n["world_matrix"] for n in sample["nodes"]])
        np.testing.assert_allclose(theirs[:, 12:15], ours[:, 12:15], atol=TOL, rtol=0)
        weights = {m["node"]: m["weights"] for m in view.js("armatura.morphWeights()")}
        for entry in sample["morph_weights"]:
            np.testing.assert_allclose(weights[entry["node"]], entry["weights"], atol=TOL)


@pytest.mark.parametrize("name", ["avatar", "talk", "hop", "demo"])
def test_written_page_plays_the_output(
    viewer: Callable[..., Viewer], outputs: dict[str, Path], name: str
) -> None:
    view = viewer(outputs[name])
    asset = outputs[name].with_suffix(".glb")
    assert view.js("armatura.asset") == asset.name  # named relative to the page
    duration = view.js("armatura.clips[0].duration")  # sample's default: the first clip
    check_drawn_and_moving(view, (0.25 * duration, 0.6 * duration))
    check_against_sample(view, asset, [0.0, 0.33 * duration, 0.71 * duration, duration])
    view.js("armatura.setTime(0)")
    view.js("armatura.play()")
    view.page.wait_for_function("armatura.time() > 0.05", timeout=10_000)
    assert view.errors == []


def test_vr_page_draws_the_trace_devices(
    viewer: Callable[..., Viewer], outputs: dict[str, Path]
) -> None:
    view = viewer(outputs["avatar"])
    times, devices = read_trace_csv(outputs["trace"])
    names = [n["name"] for n in view.js("armatura.nodes")]
    head = names.index("Head")
    for k in (0, 101, 502, times.size - 1):
        view.js(f"armatura.setTime({times[k]})")
        markers = {m["name"]: m for m in view.js("armatura.trackers()")}
        assert sorted(markers) == ["head", "left", "right"]
        for device, positions in devices.items():
            assert markers[device]["source"] == "trace"
            assert markers[device]["visible"] == bool(np.isfinite(positions[k]).all())
            np.testing.assert_allclose(markers[device]["position"], positions[k], atol=TOL)
        # the solved head sits under the headset
        solved = view.js(f"armatura.jointWorld({head})")
        assert np.linalg.norm(np.subtract(solved, devices["head"][k])) < 0.3
    # between samples, each marker lies on the segment between the two samples
    t = 0.25 * times[200] + 0.75 * times[201]
    view.js(f"armatura.setTime({t})")
    markers = {m["name"]: m for m in view.js("armatura.trackers()")}
    expected = 0.25 * devices["left"][200] + 0.75 * devices["left"][201]
    np.testing.assert_allclose(markers["left"]["position"], expected, atol=TOL)
    view.js("armatura.show({trackers: false})")
    assert not any(m["visible"] for m in view.js("armatura.trackers()"))
    view.js("armatura.show({trackers: true})")
    assert view.errors == []


def test_lipsync_face_has_a_slider_per_morph_target(
    viewer: Callable[..., Viewer], outputs: dict[str, Path]
) -> None:
    view = viewer(outputs["talk"])
    asset = outputs["talk"].with_suffix(".glb")
    (face,) = view.js("armatura.morphWeights()")
    sliders = view.page.locator("#morph-list input[type=range]")
    assert sliders.count() == len(face["names"]) == len(face["weights"])
    names = [n["name"] for n in view.js("armatura.nodes")]
    mesh = read(asset).meshes[0]  # the slider labels are the glTF target names
    assert face["names"] == list(mesh.target_names)
    assert {"jawOpen", "eyeBlinkLeft", "viseme_aa", "viseme_oh"} <= set(face["names"])
    labels = view.page.locator("#morph-list label span").all_inner_texts()
    assert labels == face["names"]
    assert names[face["node"]] == "face"
    # the vertices the speech moves most (armatura's choice), where three.js puts them
    duration = view.js("armatura.clips[0].duration")
    times = [0.3 * duration, 0.62 * duration]
    everything = sample_report(asset, times=times, vertices="all")["samples"]
    (first,) = everything[0]["skinned_vertices"]
    (second,) = everything[1]["skinned_vertices"]
    travel = np.linalg.norm(np.subtract(first["position_world"], second["position_world"]), axis=1)
    moving = np.argsort(travel)[-40:]
    assert travel[moving].min() > 1e-4  # they do move between the two times
    for t, sample in zip(times, (first, second), strict=True):
        view.js(f"armatura.setTime({t})")
        theirs = view.js(
            "([n, p, ix]) => ix.map((i) => armatura.vertexWorld(n, p, i))",
            [sample["node"], sample["primitive"], [int(i) for i in moving]],
        )
        ours = np.asarray(sample["position_world"])[moving]
        np.testing.assert_allclose(theirs, ours, atol=TOL, rtol=0)
    assert view.errors == []
