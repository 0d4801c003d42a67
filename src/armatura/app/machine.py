"""``armatura machine FILE --script inputs.csv -o out.glb``: drive a state machine by a
timeline of parameters and write the motion.

Clips come from the machine file's optional ``[clips]`` table, one entry per clip name:
``walk = "walk.bvh"`` (a BVH path, relative to the machine file and inside its folder; all
files must share one skeleton) or ``walk = { gait = { speed = 1.4 } }`` (a procedural
in-place gait on the standard humanoid; ``speed = 0`` is standing still; ``speed = 0, crouch =
true`` is, until a crouch generator exists, a slow flat shuffle). A machine file without a
``[clips]`` table (like the shipped locomotion ladder) gets procedural defaults for
the names it uses: ``idle``, ``walk``, ``run``, ``sprint``, ``crouch``.

The script is a CSV with a header: ``time`` and one column per parameter (numbers, or
``true``/``false``). Parameters are held from one row to the next (step), sampled at ``fps``.
A column named after an emotion (``sad``, ``angry``, ``happy``, ``afraid``) is a style
intensity in [0, 1] over time: the machine runs once on the plain clips and once on each
emotion's styled clips (:func:`armatura.motion.apply_style`), and the frames blend by those
intensities, so emotion is a live parameter of the machine.
"""

from __future__ import annotations

import csv
import math
import os
import tomllib
from pathlib import Path
from typing import Any

import numpy as np

from armatura.anim.blend import blend
from armatura.anim.clip import Channel, Clip
from armatura.anim.record import record
from armatura.anim.statemachine import Machine, load_machine, run
from armatura.anim.track import Track
from armatura.app.bundled import locomotion_machine
from armatura.app.outputs import check_outputs
from armatura.app.units import guess_units
from armatura.errors import ParseError, ValidationError
from armatura.io import bvh, gltf
from armatura.io.files import resolve_inside
from armatura.limits import (
    MAX_DURATION,
    MAX_FIELD,
    MAX_FPS,
    MAX_FRAMES,
    check_file_size,
    check_frames,
    check_max_frames,
)
from armatura.motion import GaitParams, apply_style, generate_gait, humanoid_skeleton
from armatura.motion.style import EMOTIONS
from armatura.scene.motion_asset import motion_to_asset
from armatura.skeleton.skeleton import Skeleton

__all__ = ["EXAMPLE_SCRIPT", "machine_file", "read_script", "run_machine"]

SHIPPED = {"locomotion": locomotion_machine}

DEFAULT_CLIPS: dict[str, dict[str, Any]] = {
    "idle": {"gait": {"speed": 0.0}},
    "walk": {"gait": {"speed": 1.4}},
    "run": {"gait": {"speed": 3.5}},
    "sprint": {"gait": {"speed": 6.0}},
    "crouch": {"gait": {"speed": 0.0, "crouch": True}},
}


#: The timeline of ``armatura machine --example`` (docs/statemachine.md): the ladder's states
#: one after another, a crouch, and idle again.
EXAMPLE_SCRIPT = """time,speed,crouch
0,0,false
1,1.4,false
3,3.0,false
5,6.0,false
7,1.0,false
8,0,true
9.5,0,false
10,0,false
"""


def machine_file(name: str | os.PathLike[str]) -> Path:
    """``name`` as a path; a name of a shipped machine (``locomotion``) that is no file here
    is the shipped file (:func:`armatura.app.bundled.locomotion_machine`)."""
    p = Path(name)
    if not p.exists() and str(name) in SHIPPED:
        return SHIPPED[str(name)]()
    return p


def read_script(
    path: str | os.PathLike[str], *, text: str | None = None
) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """``(times (K,), {parameter: (K,) values})`` from a CSV timeline (the file at ``path``,
    or ``text`` with ``path`` naming it in errors); errors name the line. Times are at most
    :data:`~armatura.limits.MAX_DURATION`, fields at most :data:`~armatura.limits.MAX_FIELD`
    characters."""
    p = Path(path)
    try:
        if text is None:
            check_file_size(p)
        source = p.read_text(encoding="utf-8") if text is None else text
    except FileNotFoundError:
        raise ParseError(p, "no such file") from None
    except (OSError, UnicodeDecodeError) as e:
        raise ParseError(p, f"cannot read the file ({e})") from None
    reader = csv.reader(source.splitlines())
    rows: list[list[str]] = []
    try:
        for row in reader:
            if any(len(cell) > MAX_FIELD for cell in row):
                raise ParseError(p, _long_field(), line=reader.line_num)
            rows.append(row)
    except csv.Error as e:  # a field over the csv module's own limit (MAX_FIELD too)
        message = _long_field() if "field larger" in str(e) else f"malformed CSV ({e})"
        raise ParseError(p, message, line=reader.line_num) from None
    if not rows or [h.strip() for h in rows[0]][:1] != ["time"]:
        raise ParseError(p, "expected a header line starting with 'time'", line=1)
    header = [h.strip() for h in rows[0]]
    times: list[float] = []
    values: dict[str, list[float]] = {h: [] for h in header[1:]}
    for n, row in enumerate(rows[1:], start=2):
        if not any(c.strip() for c in row):
            continue
        if len(row) != len(header):
            raise ParseError(p, f"expected {len(header)} values, got {len(row)}", line=n)
        for name, cell in zip(header, row, strict=True):
            text = cell.strip().lower()
            number = {"true": 1.0, "false": 0.0}.get(text)
            if number is None:
                try:
                    number = float(text)
                except ValueError:
                    shown = repr(cell) if len(cell) <= 40 else repr(cell[:40]) + "..."
                    raise ParseError(
                        p, f"{name}: expected a number or true/false, got {shown}", line=n
                    ) from None
            if not math.isfinite(number):
                raise ParseError(p, f"{name}: expected a finite number, got {cell!r}", line=n)
            if name == "time" and abs(number) > MAX_DURATION:
                raise ParseError(
                    p, f"time {number:g} s is past the limit of {MAX_DURATION:,.0f} s "
                    "(armatura.limits.MAX_DURATION)", line=n,
                )  # fmt: skip
            (times if name == "time" else values[name]).append(number)
        if len(times) > 1 and times[-1] < times[-2]:
            raise ParseError(p, f"time {times[-1]} is before the previous row's", line=n)
    if not times:
        raise ParseError(p, "expected at least one row of parameters")
    return np.asarray(times), {k: np.asarray(v) for k, v in values.items()}


def _long_field() -> str:
    return f"a field longer than {MAX_FIELD:,} characters (armatura.limits.MAX_FIELD)"


def _crouch_pose(skeleton: Skeleton, clip: Clip) -> Clip:
    """Stand-in for a crouch until a crouch generator exists: a slow, flat in-place shuffle
    (0.5 m/s, no bounce), distinct from idle so transitions show."""
    params = GaitParams(speed=0.5, in_place=True, bounce=0.0)
    return generate_gait(skeleton, params, duration=1.0, fps=30, name=clip.name)


def _procedural(skeleton: Skeleton, name: str, spec: dict[str, Any], pointer: str) -> Clip:
    gait = spec.get("gait")
    if not isinstance(gait, dict):
        raise ValidationError(f"{pointer}: expected a BVH path or {{ gait = {{ speed = ... }} }}")
    speed = float(gait.get("speed", 1.4))
    if speed <= 0.0:  # standing: the rest pose held for a second (crouched: a slow shuffle)
        if gait.get("crouch"):
            return _crouch_pose(skeleton, Clip(name, ()))
        rest = skeleton.rest
        times = np.array([0.0, 1.0])
        return Clip(
            name,
            tuple(
                Channel(j, "rotation", Track(times, np.stack([rest.rotation[i]] * 2)))
                for i, j in enumerate(skeleton.names)
            ),
        )
    return generate_gait(
        skeleton, GaitParams(speed=speed, in_place=True), duration=2.0, fps=30, name=name
    )


def _clip_file(path: Path, name: str, value: str) -> Path:
    """The BVH file a ``[clips]`` entry names: a file beside the machine file (or below its
    folder), never outside it, so a machine file from a stranger reads nothing else."""
    target = resolve_inside(path.parent, value)
    if target is None:
        raise ParseError(
            path,
            f"clip {name!r}: {value[:80]!r} is outside the machine file's folder; a clip is a "
            "BVH file beside it",
            pointer=f"/clips/{name}",
        )
    return target


def _clips(path: Path, machine: Machine) -> tuple[Skeleton, dict[str, Clip], float]:
    """Skeleton, clips by name, and the length scale to meters."""
    table = (
        tomllib.loads(path.read_text(encoding="utf-8")).get("clips")
        if path.suffix.lower() == ".toml"
        else None
    )
    wanted = sorted({c for s in machine.states for c in s.clips} | set(table or {}))
    specs: dict[str, Any] = (
        dict(table)
        if table
        else {n: DEFAULT_CLIPS.get(n, {"gait": {"speed": 1.4}}) for n in wanted}
    )
    files = {n: s for n, s in specs.items() if isinstance(s, str)}
    if files:
        loaded = {n: bvh.read(_clip_file(path, n, f)) for n, f in files.items()}
        first = next(iter(loaded.values()))
        for n, data in loaded.items():
            if data.skeleton.names != first.skeleton.names:
                raise ParseError(
                    path,
                    f"clip {n!r}: its skeleton differs from the other clips'",
                    pointer=f"/clips/{n}",
                )
        skeleton = first.skeleton
        scale = guess_units(skeleton).scale
        clips = {n: d.clip for n, d in loaded.items()}
    else:
        skeleton, scale, clips = humanoid_skeleton(), 1.0, {}
    for n, spec in specs.items():
        if n not in clips:
            if files:
                raise ParseError(
                    path,
                    f"clip {n!r}: procedural clips need the standard humanoid; give a BVH path",
                    pointer=f"/clips/{n}",
                )
            clips[n] = _procedural(skeleton, n, spec, f"/clips/{n}")
    return skeleton, clips, scale


def run_machine(
    machine_path: str | os.PathLike[str],
    script_path: str | os.PathLike[str] | None,
    output: str | os.PathLike[str],
    *,
    fps: float = 30.0,
    max_frames: int = MAX_FRAMES,
) -> tuple[Path, list[str]]:
    """Run the machine over the script and write ``output`` (.glb / .gltf / .bvh).

    ``machine_path`` may name a shipped machine (``"locomotion"``, see :func:`machine_file`);
    ``script_path=None`` runs :data:`EXAMPLE_SCRIPT`. Returns the path and the state of every
    frame. ``fps`` is at most :data:`~armatura.limits.MAX_FPS`; the script's length at ``fps``
    at most ``max_frames`` frames (:data:`~armatura.limits.MAX_FRAMES`)."""
    max_frames = check_max_frames(max_frames)
    out = Path(output)
    if out.suffix.lower() not in (".glb", ".gltf", ".bvh"):
        raise ValidationError(f"{out}: expected a .glb, .gltf or .bvh output, got {out.suffix!r}")
    check_outputs(output=(out, None))
    if not (math.isfinite(fps) and 0 < fps <= MAX_FPS):
        raise ValidationError(
            f"fps: expected a positive frame rate of at most {MAX_FPS:g} "
            f"(armatura.limits.MAX_FPS), got {fps:g}"
        )
    path = machine_file(machine_path)
    machine = load_machine(path)
    skeleton, clips, scale = _clips(path, machine)
    if script_path is None:
        script_path = "example.csv"
        key_times, columns = read_script(script_path, text=EXAMPLE_SCRIPT)
    else:
        key_times, columns = read_script(script_path)
    check_frames(max(float(key_times[-1]), 0.0), fps, name=str(script_path), max_frames=max_frames)
    times = np.arange(0.0, key_times[-1] + 1e-9, 1.0 / fps)
    row = np.clip(np.searchsorted(key_times, times, side="right") - 1, 0, key_times.size - 1)
    params: dict[str, np.ndarray] = {}
    styles: dict[str, np.ndarray] = {}
    for name, values in columns.items():
        if name in EMOTIONS and name != "neutral" and name not in machine.defaults():
            intensity = values[row]
            if np.any((intensity < 0) | (intensity > 1)):
                raise ParseError(
                    Path(script_path), f"{name}: intensities must be in [0, 1]", line=1
                )
            styles[name] = intensity
            continue
        default = machine.defaults().get(name)
        if default is None:
            raise ParseError(Path(script_path), f"unknown parameter {name!r}", line=1)
        held = values[row]
        params[name] = held.astype(bool) if isinstance(default, bool) else held
    pose, states = run(machine, clips, skeleton, (times, params))
    if styles:
        total = sum(styles.values())
        if np.any(total > 1 + 1e-9):
            raise ParseError(Path(script_path), "emotion intensities sum to more than 1", line=1)
        poses, weights = [pose], [1.0 - total]
        for emotion, intensity in styles.items():
            styled = {n: apply_style(c, skeleton, emotion, 1.0) for n, c in clips.items()}
            poses.append(run(machine, styled, skeleton, (times, params))[0])
            weights.append(intensity)
        pose = blend(poses, np.stack(weights, axis=-1))
    clip = record(path.stem, skeleton, times, pose)
    if out.suffix.lower() == ".bvh":
        bvh.write(out, skeleton, clip, frame_time=1.0 / fps)
    else:
        gltf.write(out, motion_to_asset(skeleton, clip, scale=scale), report=lambda _n: None)
    return out, states
