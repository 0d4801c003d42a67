"""Hostile input found by a fuzzer (issue 14): each reader refuses it at the door with one
ParseError naming the file and the line or JSON pointer, before it allocates from it, and
never ends in a traceback (RecursionError, OverflowError, IndexError, csv.Error)."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

from armatura import limits
from armatura.agents.behaviour_model import load_behaviours
from armatura.agents.crowd import CrowdState
from armatura.agents.navigation import Walkable
from armatura.agents.pathfind import plan_paths
from armatura.agents.run import run
from armatura.agents.scenarios import Scenario
from armatura.anim.statemachine import load_machine
from armatura.app.machine import read_script, run_machine
from armatura.errors import ParseError, ValidationError
from armatura.face.tracks import frame_times
from armatura.io.crowd_files import read_scene
from armatura.io.phoneme_files import read_timings
from hostile_files import MACHINE

TEXTGRID = """File type = "ooTextFile"
Object class = "TextGrid"

xmin = 0
xmax = 1
tiers? <exists>
size = 1
item []:
    item [1]:
        class = "IntervalTier"
        name = "phones"
        xmin = 0
        xmax = 1
        intervals: size = 1
        intervals [1]:
            xmin = 0
            xmax = {xmax}
            text = "AA"
"""

SCENE = "duration = 5.0\n[[agents]]\nposition = [0.0, 0.0]\ngoal = [1.0, 0.0]\n"
WALKABLE = "[walkable]\nouter = [[-10, -10], [10, -10], [10, 10], [-10, 10]]\n"
DEEP_TOML_ARRAY = "x = " + "[" * 5000 + "]" * 5000 + "\n"
DEEP_TOML_TABLES = "[" + ".".join(["a"] * 100) + "]\nb = 1\n"
DEEP_JSON = "[" * 100_000 + "]" * 100_000
LONG_INT = "1" * 5000  # over Python's 4,300-digit limit for str -> int
LONG_HEX = "0x" + "f" * 5000  # parses (a power-of-two base has no digit limit): 6,000 digits


def write(tmp_path: Path, name: str, text: str) -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def error(call: object, *args: object) -> ParseError:
    with pytest.raises(ParseError) as info:
        call(*args)  # type: ignore[operator]
    assert "\n" not in str(info.value)
    return info.value


# ---- unbounded allocation: a time asks for a frame grid of terabytes --------------------------


def test_timings_json_end_of_1e9_is_refused_by_the_reader(tmp_path: Path) -> None:
    path = write(tmp_path, "t.json", '[{"phoneme": "AA", "start": 0, "end": 1e9}]')
    err = error(read_timings, path)
    assert err.pointer == "/0/end" and "MAX_DURATION" in err.message
    assert str(err).startswith(f"{path}:/0/end: time 1e+09 s is past the limit of 86,400 s")


def test_timings_json_end_of_1e308_does_not_overflow(tmp_path: Path) -> None:
    path = write(tmp_path, "t.json", '{"phonemes": [{"phoneme": "AA", "start": 0, "end": 1e308}]}')
    err = error(read_timings, path)
    assert err.pointer == "/phonemes/0/end" and "MAX_DURATION" in err.message


def test_rhubarb_tsv_time_of_1e12_names_the_line(tmp_path: Path) -> None:
    path = write(tmp_path, "t.tsv", "0.00\tA\n1e12\tX\n")
    err = error(read_timings, path)
    assert (err.line, err.col) == (2, 1) and "MAX_DURATION" in err.message


@pytest.mark.parametrize("xmax", ["1e12", "1e999"])
def test_textgrid_xmax_past_the_limit_names_the_line(tmp_path: Path, xmax: str) -> None:
    path = write(tmp_path, "t.TextGrid", TEXTGRID.format(xmax=xmax))
    err = error(read_timings, path)
    assert err.line == 17 and "an interval's xmax" in err.message


def test_a_day_of_timings_still_reads(tmp_path: Path) -> None:
    path = write(tmp_path, "t.json", '[{"phoneme": "AA", "start": 0, "end": 86400}]')
    assert read_timings(path).duration == 86_400.0


def test_frame_times_checks_the_count_before_allocating() -> None:
    for duration in (1e9, 1e308):
        with pytest.raises(ValidationError, match=r"over the limit of 1,000,000 .*MAX_FRAMES"):
            frame_times(duration, 30.0)
    with pytest.raises(ValidationError, match=r"pass `max_frames` to raise it\)$"):
        frame_times(40_000.0, 30.0)
    assert frame_times(40_000.0, 30.0, max_frames=2_000_000).size == 1_200_001
    assert frame_times(1.0, 30.0).size == 31


def test_check_frames_names_the_limit() -> None:
    assert limits.check_frames(10.0, 30.0) == 301
    assert limits.check_frames(0.0, 30.0) == 1
    with pytest.raises(ValidationError, match=r"^clip: 1e\+09 s at 30 fps is 30,000,000,001"):
        limits.check_frames(1e9, 30.0, name="clip")
    with pytest.raises(ValidationError, match="fps: expected a positive frame rate"):
        limits.check_frames(1.0, float("nan"))
    with pytest.raises(ValidationError, match="duration: expected seconds >= 0"):
        limits.check_frames(-1.0, 30.0)


def test_machine_script_time_of_1e9_names_the_line(tmp_path: Path) -> None:
    path = write(tmp_path, "s.csv", "time,speed\n0,0\n1e9,1\n")
    err = error(read_script, path)
    assert err.line == 3 and "MAX_DURATION" in err.message


def test_machine_fps_of_1e9_is_refused(tmp_path: Path) -> None:
    script = write(tmp_path, "s.csv", "time,speed\n0,0\n10,1\n")
    with pytest.raises(ValidationError, match=r"^fps: .*at most 1000 .*MAX_FPS.*got 1e\+09"):
        run_machine("locomotion", script, tmp_path / "m.bvh", fps=1e9)


def test_machine_frame_count_is_checked_before_sampling(tmp_path: Path) -> None:
    script = write(tmp_path, "s.csv", "time,speed\n0,0\n80000,1\n")
    with pytest.raises(
        ValidationError, match="^" + re.escape(f"{script}: 80000 s at 30 fps is 2,400,001 ")
    ):
        run_machine("locomotion", script, tmp_path / "m.bvh", fps=30.0)
    assert not (tmp_path / "m.bvh").exists()


def test_crowd_scene_duration_of_1e9(tmp_path: Path) -> None:
    path = write(tmp_path, "s.toml", SCENE.replace("5.0", "1e9"))
    err = error(read_scene, path)
    assert err.pointer == "/duration" and "MAX_DURATION" in err.message


def test_crowd_scene_steps_are_checked(tmp_path: Path) -> None:
    path = write(tmp_path, "s.toml", "dt = 0.001\n" + SCENE.replace("5.0", "86400"))
    err = error(read_scene, path)
    assert err.pointer == "/duration" and "86,400,000 steps" in err.message
    assert err.message.endswith("pass `max_frames` to raise it)")
    assert read_scene(path, max_frames=100_000_000, max_agent_steps=10**9).duration == 86_400


def test_crowd_scene_agent_steps_are_checked(tmp_path: Path) -> None:
    spawn = "[[spawn]]\ncount = 100000\narea = [[0, 0], [1000, 1000]]\ngoal = [0, 0]\n"
    path = write(tmp_path, "s.toml", "duration = 1000\ndt = 0.5\n" + spawn)
    err = error(read_scene, path)
    assert err.pointer == "/duration" and "MAX_AGENT_STEPS" in err.message


def test_crowd_run_checks_the_steps_of_a_scenario_built_in_code() -> None:
    state = CrowdState.create(np.zeros((1, 2)), np.ones((1, 2)))
    with pytest.raises(ValidationError, match=r"^duration: .*steps, over the limit"):
        run(Scenario("long", state, duration=1e9, dt=0.05))


# ---- tracebacks -------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("old", "new", "pointer"),
    [
        ('from = "idle"', 'from = ["idle"]', "/transitions/0/from"),
        ('from = "idle"', "from = { a = 1 }", "/transitions/0/from"),
        ('to = "walk"', 'to = ["walk"]', "/transitions/0/to"),
        ('to = "walk"', "to = { state = 'walk' }", "/transitions/0/to"),
        ('conditions = "speed > 0.5"', "conditions = { a = 1 }", "/transitions/0/conditions"),
        ('conditions = "speed > 0.5"', "conditions = [1, 2]", "/transitions/0/conditions"),
        ("[parameters]", 'initial = ["idle"]\n[parameters]', "/initial"),
    ],
)
def test_machine_transition_of_a_list_or_table(
    tmp_path: Path, old: str, new: str, pointer: str
) -> None:
    path = write(tmp_path, "m.toml", MACHINE.replace(old, new))
    assert error(load_machine, path).pointer == pointer


def test_machine_blend_parameter_of_a_list(tmp_path: Path) -> None:
    text = MACHINE.replace(
        'clip = "walk"',
        'blend = { parameter = ["speed"], clips = ["walk"], thresholds = [1.0] }',
    )
    path = write(tmp_path, "m.toml", text)
    assert error(load_machine, path).pointer == "/states/walk/blend/parameter"


@pytest.mark.parametrize(
    ("name", "text"),
    [
        ("m.toml", DEEP_TOML_ARRAY),
        ("m.toml", DEEP_TOML_TABLES),
        ("m.json", DEEP_JSON),
        ("m.json", "[" * 200 + "]" * 200),
    ],
    ids=["toml-arrays", "toml-tables", "json-100000", "json-200"],
)
def test_machine_nested_too_deeply(tmp_path: Path, name: str, text: str) -> None:
    err = error(load_machine, write(tmp_path, name, text))
    assert "nested deeper than 64 levels" in err.message and "MAX_NESTING" in err.message


def test_machine_nested_machines_too_deeply(tmp_path: Path) -> None:
    inner: dict[str, object] = {"states": {"a": {"clip": "idle"}}}
    for _ in range(40):
        inner = {"states": {"g": {"machine": inner}}}
    path = write(tmp_path, "m.json", json.dumps(inner))
    assert "MAX_NESTING" in error(load_machine, path).message


def test_machine_condition_nested_too_deeply(tmp_path: Path) -> None:
    deep = "(" * 3000 + "speed > 0.5" + ")" * 3000
    nots = "not " * 3000 + "speed"
    for condition in (deep, nots):
        path = write(tmp_path, "m.toml", MACHINE.replace("speed > 0.5", condition))
        err = error(load_machine, path)
        assert err.pointer == "/transitions/0/conditions" and "MAX_NESTING" in err.message


@pytest.mark.parametrize(
    ("name", "text", "line", "pointer"),
    [
        ("m.toml", f"[parameters]\nspeed = {LONG_INT}\n", 2, None),
        ("m.json", f'{{"parameters": {{"speed": {LONG_INT}}}}}', 1, None),
        ("m.toml", f"[parameters]\nspeed = {LONG_HEX}\n", None, "/parameters/speed"),
    ],
    ids=["toml", "json", "toml-hex"],
)
def test_machine_integer_of_thousands_of_digits(
    tmp_path: Path, name: str, text: str, line: int | None, pointer: str | None
) -> None:
    err = error(load_machine, write(tmp_path, name, text))
    assert (err.line, err.pointer) == (line, pointer) and "MAX_INT_DIGITS" in err.message


@pytest.mark.parametrize(
    ("name", "text"),
    [("b.toml", DEEP_TOML_ARRAY), ("b.toml", DEEP_TOML_TABLES), ("b.json", DEEP_JSON)],
    ids=["toml-arrays", "toml-tables", "json"],
)
def test_behaviours_nested_too_deeply(tmp_path: Path, name: str, text: str) -> None:
    assert "MAX_NESTING" in error(load_behaviours, write(tmp_path, name, text)).message


def test_behaviours_integer_of_thousands_of_digits(tmp_path: Path) -> None:
    text = f'[states.idle]\n[states.walk]\nkind = "wander"\nradius = {LONG_INT}\n'
    err = error(load_behaviours, write(tmp_path, "b.toml", text))
    assert err.line == 4 and "MAX_INT_DIGITS" in err.message
    text = f'[states.idle]\n[states.walk]\nkind = "wander"\nradius = {LONG_HEX}\n'
    err = error(load_behaviours, write(tmp_path, "b.toml", text))
    assert (err.line, err.pointer) == (4, "/states/walk/radius")
    err = error(load_behaviours, write(tmp_path, "b.json", f'{{"arrival_distance": {LONG_INT}}}'))
    assert err.line == 1 and "MAX_INT_DIGITS" in err.message


def test_behaviours_line_lookup_is_linear_on_a_hostile_line(tmp_path: Path) -> None:
    text = 'description = """\n[a' + " " * 100_000 + '\n"""\n[states.idle]\nkind = "nap"\n'
    err = error(load_behaviours, write(tmp_path, "b.toml", text))
    assert (err.line, err.pointer) == (5, "/states/idle/kind")


@pytest.mark.parametrize(
    ("text", "line", "pointer"),
    [
        (SCENE + f"radius = {LONG_INT}\n", 5, None),
        (SCENE + f"radius = {LONG_HEX}\n", None, "/agents/0/radius"),
        (DEEP_TOML_ARRAY, None, None),
        (DEEP_TOML_TABLES, None, "/" + "/".join(["a"] * 64)),
    ],
    ids=["long-integer", "long-hex", "deep-arrays", "deep-tables"],
)
def test_scene_integers_and_nesting(
    tmp_path: Path, text: str, line: int | None, pointer: str | None
) -> None:
    err = error(read_scene, write(tmp_path, "s.toml", text))
    assert (err.line, err.pointer) == (line, pointer)
    assert "MAX_INT_DIGITS" in err.message or "MAX_NESTING" in err.message


def test_scene_goal_at_minus_1e308_in_a_walkable_area(tmp_path: Path) -> None:
    path = write(tmp_path, "s.toml", SCENE.replace("[1.0, 0.0]", "[-1e308, 0.0]") + WALKABLE)
    err = error(read_scene, path)
    assert err.pointer is not None and err.pointer.startswith("/agents/0/goal/")
    assert "MAX_COORDINATE" in err.message


def test_planning_to_a_goal_far_outside_the_grid_is_refused() -> None:
    area = Walkable(np.array([[-10.0, -10.0], [10.0, -10.0], [10.0, 10.0], [-10.0, 10.0]]))
    with pytest.raises(ValidationError, match=r"^goals: .*MAX_COORDINATE.*got 1e\+308"):
        plan_paths(area, [[0.0, 0.0]], [[-1e308, 0.0]])
    routes = plan_paths(area, [[0.0, 0.0]], [[-1e5, 0.0]])  # far, but snaps to the edge
    assert not routes.reachable.any() and abs(routes.path(0).points[-1, 0] + 10.0) < 0.5


def test_machine_script_field_over_131072_characters(tmp_path: Path) -> None:
    path = write(tmp_path, "s.csv", "time,speed\n0,0\n1," + "1" * 200_000 + "\n")
    err = error(read_script, path)
    assert err.line == 3 and "MAX_FIELD" in err.message
    path = write(tmp_path, "q.csv", 'time,speed\n0,"' + "x" * 200_000 + '"\n')
    err = error(read_script, path)
    assert err.line == 2 and "MAX_FIELD" in err.message


def test_a_long_string_in_a_document(tmp_path: Path) -> None:
    path = write(tmp_path, "m.json", json.dumps({"initial": "x" * 200_000}))
    err = error(load_machine, path)
    assert err.pointer == "/initial" and "MAX_FIELD" in err.message


def test_a_file_too_large_to_read_whole(tmp_path: Path) -> None:
    path = tmp_path / "s.csv"
    with path.open("wb") as f:
        f.truncate(limits.MAX_FILE_BYTES + 1)  # sparse: no disk used
    assert "MAX_FILE_BYTES" in error(read_script, path).message
    assert "MAX_FILE_BYTES" in error(read_timings, path).message


# ---- found by tests/fuzz (runner.py): tracebacks turned into one-line errors ------------------


def test_fuzz_gltf_integer_over_the_digit_limit(tmp_path: Path) -> None:
    from armatura.io import gltf

    path = write(tmp_path, "a.gltf", '{"asset": {"version": "2.0"},\n"extras": ' + LONG_INT + "}")
    err = error(gltf.read, path)  # was ValueError from json.loads (Python's 4,300 digits)
    assert err.line == 2 and "MAX_INT_DIGITS" in err.message


def test_fuzz_gltf_number_too_large_for_a_float(tmp_path: Path) -> None:
    from armatura.io import gltf

    doc = '{"asset": {"version": "2.0"}, "nodes": [{"rotation": [0, 0, 0, 1%s]}]}' % ("0" * 400)
    err = error(gltf.read, write(tmp_path, "a.gltf", doc))  # was OverflowError in float()
    assert err.pointer == "/nodes/0/rotation/3" and "401 digits" in err.message


def test_fuzz_textgrid_count_of_5000_digits(tmp_path: Path) -> None:
    text = TEXTGRID.format(xmax=1).replace("intervals: size = 1", "intervals: size = " + LONG_INT)
    err = error(read_timings, write(tmp_path, "a.TextGrid", text))  # was ValueError in int()
    assert err.line == 14 and "5000 digits" in err.message and LONG_INT not in str(err)


@pytest.mark.parametrize(
    ("extra", "pointer"),
    [
        ("group = 1e300\n", "/agents/0/group"),  # was OverflowError in astype(int64)
        ("group = -3000000000\n", "/agents/0/group"),
        ("[[spawn]]\ncount = 2\narea = [[0, 0], [4, 4]]\ngoal = [1, 1]\nseed = -1\n",
         "/spawn/0/seed"),  # was numpy's ValueError for a negative seed
    ],
)  # fmt: skip
def test_fuzz_crowd_integers_out_of_range(tmp_path: Path, extra: str, pointer: str) -> None:
    err = error(read_scene, write(tmp_path, "scene.toml", SCENE + extra))
    assert err.pointer == pointer and "expected an integer in" in err.message


def test_fuzz_gltf_skin_set_index_of_5000_digits(tmp_path: Path) -> None:
    """The fuzzer's glTF mutant 382 (seed 1): ``JOINTS_<5000 digits>`` reached ``int()``."""
    from armatura.io import gltf

    doc = {
        "asset": {"version": "2.0"},
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0, "JOINTS_" + "1" * 5000: 0}}]}],
        "accessors": [{"componentType": 5126, "count": 1, "type": "VEC3"}],
    }
    path = tmp_path / "skin.gltf"
    path.write_text(json.dumps(doc))
    with pytest.raises(ParseError) as info:
        gltf.read(path)
    assert "/meshes/0/primitives/0/attributes" in str(info.value)
    assert "set index too large" in str(info.value) and "\n" not in str(info.value)
