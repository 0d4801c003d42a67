"""Blender F-curve reference data for the bezier and easing tests.

This file runs in two places:

- inside Blender (``blender -b --factory-startup --python-exit-code 1 --python THIS -- IN OUT``):
  builds one F-curve per case of ``IN`` (JSON), reads back the handles Blender computed and
  writes ``fc.evaluate(frame)`` for every requested frame to ``OUT``;
- from pytest or the shell: :func:`reference` runs Blender once for a section's cases when
  ``blender`` is on PATH (``live``) and otherwise loads ``fixtures/blender_fcurves.json``;
  ``python tests/anim/blender_reference.py`` rewrites that fixture.

Cases are in frames at :data:`FPS` frames per second (time = frame / FPS). Every key, handle
and evaluation frame is exactly representable in float32, so Blender sees the same inputs.
Curves use ``auto_smoothing = 'NONE'`` (Blender's default for new curves is ``CONT_ACCEL``).
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

FPS = 24
FIXTURE = Path(__file__).resolve().parent / "fixtures" / "blender_fcurves.json"
FAMILIES = ("SINE", "QUAD", "CUBIC", "QUART", "QUINT", "EXPO", "CIRC", "BACK", "ELASTIC", "BOUNCE")
EASING_MODES = ("AUTO", "EASE_IN", "EASE_OUT", "EASE_IN_OUT")

Case = dict[str, Any]


def _frames(first: float, last: float, step: float = 0.25) -> list[float]:
    n = round((last - first) / step)
    return [first + i * step for i in range(n + 1)]


KEYSETS: dict[str, tuple[list[float], list[float]]] = {
    "wave": ([1, 13, 25, 40, 49], [0.0, 2.5, -1.25, 0.75, 3.0]),
    "uneven": ([1, 2, 30, 31.5, 60], [0.0, 1.0, 10.0, 10.0, -4.0]),  # > 5x spacing, a plateau
    "steep": ([0, 10, 11, 20], [0.0, 1.0, 10.0, 10.5]),  # auto-clamp violations at keys 1, 2
    "pair": ([5, 29], [1.5, -2.0]),
    "single": ([7], [1.25]),
    "seam": ([1, 9, 17, 25], [0.0, 1.0, 0.5, 0.25]),  # a minimum across the cycle's seam
}


def bezier_cases() -> list[Case]:
    """Bezier curves: computed handle modes, explicit handles, extrapolations and cycles."""
    cases: list[Case] = []

    def add(name: str, keyset: str, types: list[str] | str, **extra: Any) -> None:
        frames, values = KEYSETS[keyset] if keyset in KEYSETS else extra.pop("keys")
        types = [types] * len(frames) if isinstance(types, str) else types
        case = {"name": name, "frames": frames, "values": values, "types": types}
        case.update({"extrapolation": "CONSTANT", "cycles": None, "handles": None})
        case.update(extra)
        case["eval_frames"] = _frames(frames[0] - 2, frames[-1] + 2)
        cases.append(case)

    for keys in ("wave", "uneven", "steep", "pair"):
        for mode in ("AUTO", "AUTO_CLAMPED", "VECTOR"):
            add(f"{keys}_{mode.lower()}", keys, mode)
    add("single_auto_clamped", "single", "AUTO_CLAMPED")
    for mode in ("AUTO", "AUTO_CLAMPED"):
        add(f"wave_{mode.lower()}_linear", "wave", mode, extrapolation="LINEAR")
        add(f"wave_{mode.lower()}_cycle", "wave", mode, cycles="REPEAT")
        add(f"steep_{mode.lower()}_cycle_offset", "steep", mode, cycles="REPEAT_OFFSET")
    for mode in ("AUTO", "AUTO_CLAMPED"):
        add(f"seam_{mode.lower()}_cycle", "seam", mode, cycles="REPEAT")
    add("seam_vector_end_cycle", "seam", ["VECTOR"] + ["AUTO_CLAMPED"] * 3, cycles="REPEAT")
    add("seam_locked_cycle", "seam", ["AUTO"] + ["AUTO_CLAMPED"] * 3, cycles="REPEAT")
    add("wave_mixed", "wave", ["VECTOR", "AUTO", "AUTO_CLAMPED", "VECTOR", "AUTO"])
    free_middle = [None, [10.0, 3.0, 17.0, 1.5], None, None, None]
    add(
        "wave_mixed_free",
        "wave",
        ["AUTO_CLAMPED", "FREE", "AUTO", "VECTOR", "AUTO_CLAMPED"],
        handles=free_middle,
    )
    # explicit handles: [left time, left value, right time, right value] per key
    add(
        "free_inside",
        "wave",
        "FREE",
        handles=[
            [-3.0, 1.0, 5.0, -1.0],
            [9.0, 2.0, 18.0, 3.5],
            [21.0, -2.0, 28.0, 0.5],
            [31.0, 2.0, 44.0, -1.0],
            [45.0, 1.0, 52.0, 4.5],
        ],
    )
    add(
        "free_overlap",  # handles reaching past the other key: Blender shrinks them
        "overlap",
        "FREE",
        keys=([0, 10, 20, 30], [0.0, 1.0, 0.0, 2.0]),
        handles=[
            [-4.0, 0.0, 15.0, 3.0],  # right handle 15 frames long in a 10-frame segment
            [7.0, 1.5, 13.0, 0.5],
            [4.0, -2.0, 24.0, 1.0],  # left handle 16 frames long
            [26.0, 2.5, 34.0, 2.0],
        ],
    )
    add(
        "free_overlap_both",  # both handles of one segment too long (vertical tangent)
        "overlap",
        "FREE",
        keys=([0, 10, 20], [0.0, 1.0, -0.5]),
        handles=[
            [-2.0, 0.0, 2.0, 0.5],
            [7.0, 0.75, 22.0, 2.0],
            [5.0, -1.0, 24.0, -0.5],
        ],
    )
    add(
        "free_crossed",  # handles on the wrong side of their key: Blender clamps or swaps
        "crossed",
        "FREE",
        keys=([0, 10, 20, 30], [0.0, 1.0, 0.0, 2.0]),
        handles=[
            [-2.0, 0.0, 3.0, 0.5],
            [12.0, 1.5, 14.0, 1.25],  # left handle after the key: clamped
            [23.0, -1.0, 16.0, 0.5],  # both crossed: swapped
            [26.0, 2.5, 34.0, 2.0],
        ],
    )
    return cases


def easing_cases() -> list[Case]:
    """Every family x easing mode on two key pairs, plus non-default elastic / back."""
    pairs = [
        ([1.0, 25.0], [0.0, 1.0], {"back": 1.70158, "amplitude": 0.8, "period": 4.1}),
        ([10.0, 22.0], [2.5, -1.5], {"back": 1.70158, "amplitude": 0.0, "period": 0.0}),
    ]
    cases: list[Case] = []
    for p, (frames, values, params) in enumerate(pairs):
        for family in FAMILIES:
            for mode in EASING_MODES:
                cases.append(
                    {"name": f"{family.lower()}_{mode.lower()}_{p}", "family": family}
                    | {"easing": mode, "frames": frames, "values": values, **params}
                )
    extra = [
        ("ELASTIC", [10.0, 22.0], [2.5, -1.5], {"back": 1.70158, "amplitude": 6.0, "period": 3.0}),
        ("ELASTIC", [1.0, 25.0], [0.0, 1.0], {"back": 1.70158, "amplitude": 2.0, "period": 0.0}),
        ("ELASTIC", [1.0, 25.0], [0.0, 1.0], {"back": 1.70158, "amplitude": 0.25, "period": 6.0}),
        ("BACK", [1.0, 25.0], [0.0, 1.0], {"back": 3.0, "amplitude": 0.0, "period": 0.0}),
    ]
    for n, (family, frames, values, params) in enumerate(extra):
        for mode in EASING_MODES[1:]:
            cases.append(
                {"name": f"{family.lower()}_{mode.lower()}_extra{n}", "family": family}
                | {"easing": mode, "frames": frames, "values": values, **params}
            )
    for case in cases:
        case["eval_frames"] = _frames(case["frames"][0], case["frames"][1])
    return cases


SECTIONS = {"bezier": bezier_cases, "easing": easing_cases}


# --------------------------------------------------------------------------- inside Blender
def _float32(xs: list[float]) -> list[float]:
    """Blender's float32 numbers, written with the 9 digits that round-trip them."""
    return [float(format(x, ".9g")) for x in xs]


def _blender_main(argv: list[str]) -> None:
    import bpy  # only inside Blender

    cases = json.loads(Path(argv[0]).read_text())
    scene = bpy.context.scene
    scene.render.fps, scene.render.fps_base = FPS, 1.0
    out: dict[str, Any] = {"blender": bpy.app.version_string, "results": []}
    for case in cases:
        obj = bpy.data.objects.new(case["name"], None)
        scene.collection.objects.link(obj)
        obj.animation_data_create()
        action = bpy.data.actions.new(case["name"])
        obj.animation_data.action = action
        fc = action.fcurves.new("location", index=0)
        fc.auto_smoothing = "NONE"
        fc.extrapolation = case.get("extrapolation", "CONSTANT")
        fc.keyframe_points.add(len(case["frames"]))
        types = case.get("types") or ["AUTO_CLAMPED"] * len(case["frames"])
        handles = case.get("handles") or [None] * len(case["frames"])
        for i, kp in enumerate(fc.keyframe_points):
            kp.co = (case["frames"][i], case["values"][i])
            kp.handle_left_type = kp.handle_right_type = types[i]
            if handles[i] is not None:
                kp.handle_left = handles[i][:2]
                kp.handle_right = handles[i][2:]
            if "family" in case:
                kp.interpolation, kp.easing = case["family"], case["easing"]
                kp.back, kp.amplitude = case["back"], case["amplitude"]
                kp.period = case["period"]
            else:
                kp.interpolation = "BEZIER"
        if case.get("cycles"):
            mod = fc.modifiers.new("CYCLES")
            mod.mode_before = mod.mode_after = case["cycles"]
        fc.update()
        result: dict[str, Any] = {"name": case["name"]}
        kp0 = fc.keyframe_points[0]
        if "family" in case:
            result["params"] = _float32([kp0.back, kp0.amplitude, kp0.period])
        else:
            result["handles"] = [
                _float32([*kp.handle_left, *kp.handle_right]) for kp in fc.keyframe_points
            ]
        result["evaluated"] = _float32([fc.evaluate(f) for f in case["eval_frames"]])
        out["results"].append(result)
    Path(argv[1]).write_text(json.dumps(out))


# --------------------------------------------------------------------------- from pytest
def blender_executable() -> str | None:
    return os.environ.get("BLENDER") or shutil.which("blender")


def run_blender(cases: list[Case], blender: str) -> dict[str, Any]:
    """One headless Blender run over ``cases``: ``{"blender": version, "results": [...]}``."""
    with tempfile.TemporaryDirectory() as tmp:
        src, dst = Path(tmp) / "cases.json", Path(tmp) / "results.json"
        src.write_text(json.dumps(cases))
        command = [blender, "-b", "--factory-startup", "--python-exit-code", "1"]
        command += ["--python", str(Path(__file__).resolve()), "--", str(src), str(dst)]
        subprocess.run(command, check=True, capture_output=True, timeout=300)
        return json.loads(dst.read_text())


def reference(section: str) -> tuple[dict[str, Any], dict[str, Any] | None, bool]:
    """``(results, fixture, live)`` for a section: one live Blender run over its cases when
    Blender is on PATH, else the stored fixture's results; ``fixture`` is the stored section
    (None when the file is missing)."""
    fixture = json.loads(FIXTURE.read_text())[section] if FIXTURE.exists() else None
    blender = blender_executable()
    if blender is not None:
        return run_blender(SECTIONS[section](), blender), fixture, True
    if fixture is None:
        raise FileNotFoundError(f"{FIXTURE} is missing and blender is not on PATH")
    return fixture, fixture, False


def stored_case(case: Case) -> Case:
    """A case as the fixture keeps it: without its (derived) evaluation frames."""
    return {k: v for k, v in case.items() if k != "eval_frames"}


def write_fixture() -> None:
    """Run Blender over every section and write the fixture, one case or result a line."""
    blender = blender_executable()
    if blender is None:
        raise SystemExit("blender is not on PATH")
    parts = [f'{{"fps": {FPS}']
    for section, make in SECTIONS.items():
        cases = make()
        ran = run_blender(cases, blender)
        rows = {
            "cases": [json.dumps(stored_case(c)) for c in cases],
            "results": [json.dumps(r) for r in ran["results"]],
        }
        body = ",\n".join(f'  "{key}": [\n   ' + ",\n   ".join(v) + "]" for key, v in rows.items())
        parts.append(f'"{section}": {{"blender": {json.dumps(ran["blender"])},\n{body}}}')
    FIXTURE.parent.mkdir(exist_ok=True)
    FIXTURE.write_text(",\n ".join(parts) + "}\n")
    print(f"wrote {FIXTURE}")


if __name__ == "__main__":
    if "--" in sys.argv:  # inside Blender: arguments after "--"
        _blender_main(sys.argv[sys.argv.index("--") + 1 :])
    else:
        write_fixture()


def check_fixture(
    blender: dict[str, Any], cases: list[dict[str, Any]], keys: tuple[str, ...]
) -> None:
    """The stored fixture has ``cases`` and, when Blender runs here, equals the live run on
    ``keys`` (numeric arrays compared to 1e-6; anything else exactly)."""
    import numpy as np
    import pytest

    fixture = blender["fixture"]
    assert fixture is not None, "run python tests/anim/blender_reference.py"
    assert fixture["cases"] == [stored_case(c) for c in cases], (
        "fixtures/blender_fcurves.json is stale: run python tests/anim/blender_reference.py"
    )
    if not blender["live"]:
        pytest.skip("blender is not on PATH: the fixture is the reference")
    for row in fixture["results"]:
        live = blender["results"][row["name"]]
        for key in keys:
            if key == "params":
                assert live[key] == row[key]
            else:
                np.testing.assert_allclose(live[key], row[key], rtol=1e-6, atol=1e-6)
