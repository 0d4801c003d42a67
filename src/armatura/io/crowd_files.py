"""Crowd files: scene descriptions in (TOML) and trajectories out (CSV).

A **scene** (``SCENE.toml``) becomes a :class:`~armatura.agents.scenarios.Scenario`::

    duration = 30.0          # seconds (required)
    dt = 0.05                # time step, seconds
    eye_contact = 0.3        # share of the time agents meet the player's eyes
    behaviours = "default"   # or a behaviours file, relative to the scene (optional)

    [crowd]                  # CrowdParams overrides (optional)
    time_horizon = 2.0

    [[agents]]               # one agent each
    position = [0.0, 0.0]    # x, z in meters
    goal = [5.0, 0.0]
    radius = 0.25            # optional, meters
    speed = 1.3              # optional preferred speed, m/s
    group = 1                # optional group id

    [[spawn]]                # many agents in a rectangle, on a jittered grid
    count = 20
    area = [[-5.0, -5.0], [5.0, 5.0]]      # min corner, max corner (must hold them all)
    goal_area = [[10.0, -2.0], [14.0, 2.0]] # or goal = [x, z]
    seed = 1

    [[obstacles]]            # counter-clockwise: solid; clockwise: a boundary
    polygon = [[0, 0], [1, 0], [1, 1], [0, 1]]

    [walkable]               # optional: agents plan paths over it
    outer = [[-10, -10], [10, -10], [10, 10], [-10, 10]]
    holes = [[[0, 0], [1, 0], [1, 1], [0, 1]]]

    [player]                 # optional: a non-yielding agent along keys of (t, x, z)
    path = [[0.0, -5.0, 0.0], [10.0, 5.0, 0.0]]
    radius = 0.3

    [comfort]                # optional comfort terms (armatura.agents.manners); or comfort = true
    agent_gap = 0.1          # m kept between agents where there is room
    [comfort.player]         # the player's personal space (PlayerSpace), or player = false
    side = 0.75
    [comfort.groups]         # Moussaid et al.'s group terms (GroupTerms), or groups = false
    max_slowdown = 0.5

Errors name the file and, for TOML syntax, the line and column; for bad values the key as a
JSON pointer (``scene.toml:/agents/3/goal: expected [x, z]``). A scene is held to
:mod:`armatura.limits`: ``duration`` at most ``MAX_DURATION`` seconds, ``duration / dt`` at
most ``max_frames`` steps, agents x steps at most ``max_agent_steps``, at most ``MAX_AGENTS``
agents, coordinates within ``MAX_COORDINATE`` meters, and the file's size, nesting, strings
and integers.

**Trajectories** (:func:`write_trajectories`): one CSV row per agent per recorded step with the
header ``t,agent,x,z,vx,vz,radius``; the player, when there is one, is agent ``-1``.
"""

from __future__ import annotations

import dataclasses
import io
import os
import tomllib
from pathlib import Path
from typing import Any

import numpy as np

from armatura._checks import PointerError, number
from armatura.agents.crowd import CrowdParams, CrowdState
from armatura.agents.manners import GroupTerms, Manners, PlayerSpace
from armatura.agents.run import CrowdRun
from armatura.agents.scenarios import Player, Scenario
from armatura.errors import ParseError, ValidationError
from armatura.io.files import read_bytes, replacing, resolve_inside
from armatura.limits import (
    MAX_AGENT_STEPS,
    MAX_AGENTS,
    MAX_COORDINATE,
    MAX_DURATION,
    MAX_FRAMES,
    RAISE_FRAMES,
    check_document,
    check_file_size,
    check_max_frames,
    parse_failure,
)

__all__ = ["MAX_AGENTS", "TRAJECTORY_HEADER", "read_scene", "write_trajectories"]

TRAJECTORY_HEADER = "t,agent,x,z,vx,vz,radius"
_TOP = {"duration", "dt", "eye_contact", "behaviours", "crowd", "agents", "spawn", "obstacles",
        "walkable", "player", "comfort"}  # fmt: skip


def _coordinate(value: Any, pointer: str) -> float:
    out = number(value, pointer)
    if abs(out) > MAX_COORDINATE:
        raise PointerError(
            pointer, f"{out:g} m is beyond the limit of {MAX_COORDINATE:,.0f} m "
            "(armatura.limits.MAX_COORDINATE)",
        )  # fmt: skip
    return out


def _points(value: Any, pointer: str, *, count: int | None = None, minimum: int = 1) -> np.ndarray:
    if not isinstance(value, list) or not all(isinstance(p, list) and len(p) == 2 for p in value):
        raise PointerError(pointer, f"expected a list of [x, z] pairs, got {value!r}")
    out = np.array(
        [
            [_coordinate(c, f"{pointer}/{i}/{j}") for j, c in enumerate(p)]
            for i, p in enumerate(value)
        ],
        dtype=np.float64,
    ).reshape(-1, 2)
    if count is not None and len(out) != count:
        raise PointerError(pointer, f"expected {count} [x, z] pairs, got {len(out)}")
    if len(out) < minimum:
        raise PointerError(pointer, f"expected at least {minimum} [x, z] pairs, got {len(out)}")
    return out


def _pair(value: Any, pointer: str) -> np.ndarray:
    if not isinstance(value, list) or len(value) != 2:
        raise PointerError(pointer, f"expected [x, z], got {value!r}")
    return _points([value], pointer)[0]


def _integer(value: Any, pointer: str, low: int, high: int) -> int:
    """A number in ``low..high`` (TOML may write it as a float), truncated to an integer."""
    x = number(value, pointer)
    if not low <= x <= high:
        raise PointerError(pointer, f"expected an integer in {low}..{high}, got {x:g}")
    return int(x)


def _group(value: Any, pointer: str) -> int:
    return _integer(value, pointer, -(2**31), 2**31 - 1)


def _table_list(data: dict[str, Any], key: str) -> list[dict[str, Any]]:
    value = data.get(key, [])
    if not isinstance(value, list) or not all(isinstance(v, dict) for v in value):
        raise PointerError(f"/{key}", f"expected [[{key}]] tables, got {type(value).__name__}")
    return value


def _spawn(entry: dict[str, Any], pointer: str) -> tuple[np.ndarray, np.ndarray]:
    count = entry.get("count")
    if isinstance(count, bool) or not isinstance(count, int) or not 1 <= count <= MAX_AGENTS:
        raise PointerError(
            f"{pointer}/count", f"expected an integer in 1..{MAX_AGENTS}, got {count!r}"
        )
    low, high = _points(entry.get("area"), f"{pointer}/area", count=2)
    if np.any(high <= low):
        raise PointerError(f"{pointer}/area", "expected [min corner, max corner] with min < max")
    radius = number(entry.get("radius", 0.25), f"{pointer}/radius", low=1e-3)
    rng = np.random.default_rng(_integer(entry.get("seed", 0), f"{pointer}/seed", 0, 2**63 - 1))
    size = high - low
    columns = max(1, int(np.ceil(np.sqrt(count * size[0] / size[1]))))
    rows = int(np.ceil(count / columns))
    cell = size / [columns, rows]
    room = float(cell.min()) - 2.2 * radius  # what is left between neighbours, with 10% margin
    if room < 0:
        raise PointerError(
            pointer,
            f"{count} agents of radius {radius:g} m do not fit in the area "
            f"({size[0]:g} x {size[1]:g} m); enlarge it or spawn fewer",
        )
    x = low[0] + cell[0] * (np.arange(columns) + 0.5)
    z = low[1] + cell[1] * (np.arange(rows) + 0.5)
    grid = np.stack(np.meshgrid(x, z, indexing="ij"), axis=-1).reshape(-1, 2)[:count]
    positions = grid + rng.uniform(-0.5, 0.5, grid.shape) * room
    if "goal" in entry:
        goals = np.tile(_pair(entry["goal"], f"{pointer}/goal"), (count, 1))
    elif "goal_area" in entry:
        g_low, g_high = _points(entry["goal_area"], f"{pointer}/goal_area", count=2)
        goals = rng.uniform(g_low, g_high, (count, 2))
    else:
        raise PointerError(pointer, "expected a goal = [x, z] or a goal_area")
    return positions, goals


def _terms(value: Any, pointer: str, kind: type[Any]) -> Any:
    """A ``[comfort.*]`` table (or true / false) as ``kind`` (PlayerSpace or GroupTerms)."""
    if value is False:
        return None
    if value is True:
        return kind()
    if not isinstance(value, dict):
        raise PointerError(pointer, f"expected a table, true or false, got {value!r}")
    names = {f.name: f.type for f in dataclasses.fields(kind)}
    settings: dict[str, Any] = {}
    for key, raw in value.items():
        if key not in names:
            raise PointerError(f"{pointer}/{key}", f"unknown setting; expected one of "
                               f"{', '.join(names)}")  # fmt: skip
        if names[key] == "bool":
            if not isinstance(raw, bool):
                raise PointerError(f"{pointer}/{key}", f"expected true or false, got {raw!r}")
            settings[key] = raw
        else:
            settings[key] = number(raw, f"{pointer}/{key}", low=0.0)
    try:
        return kind(**settings)
    except ValidationError as exc:
        raise PointerError(pointer, str(exc)) from None


def _manners(value: Any) -> Manners | None:
    if value is False:
        return None
    if value is True:
        return Manners()
    if not isinstance(value, dict):
        raise PointerError("/comfort", f"expected a [comfort] table, true or false, got {value!r}")
    keys = ("agent_gap", "make_way", "make_way_reach", "player", "groups")
    unknown = sorted(set(value) - set(keys))
    if unknown:
        raise PointerError(f"/comfort/{unknown[0]}", f"unknown key; expected {', '.join(keys)}")
    default = Manners()
    numbers = {
        key: number(value.get(key, getattr(default, key)), f"/comfort/{key}", low=0.0)
        for key in keys[:3]
    }
    player = _terms(value.get("player", True), "/comfort/player", PlayerSpace)
    groups = _terms(value.get("groups", True), "/comfort/groups", GroupTerms)
    try:
        return Manners(player=player, groups=groups, **numbers)
    except ValidationError as exc:  # "NAME: ...": a number out of range
        name, _, message = str(exc).partition(": ")
        if name in keys and message:
            raise PointerError(f"/comfort/{name}", message) from None
        raise PointerError("/comfort", str(exc)) from None  # a rule across keys, if any


def _scenario(data: dict[str, Any], path: Path, max_frames: int, max_agent_steps: int) -> Scenario:
    unknown = sorted(set(data) - _TOP)
    if unknown:
        raise PointerError(
            f"/{unknown[0]}", f"unknown key; expected one of {', '.join(sorted(_TOP))}"
        )
    if "duration" not in data:
        raise PointerError("/duration", "missing: the run's length in seconds")
    duration = number(data["duration"], "/duration", low=1e-3)
    if duration > MAX_DURATION:
        raise PointerError(
            "/duration", f"{duration:g} s is over the limit of {MAX_DURATION:,.0f} s "
            "(armatura.limits.MAX_DURATION)",
        )  # fmt: skip
    dt = number(data.get("dt", 0.05), "/dt", low=1e-4)
    steps = duration / dt
    if steps > max_frames:
        raise PointerError(
            "/duration", f"{duration:g} s in steps of dt = {dt:g} s is {steps:,.0f} steps, over "
            f"the limit of {max_frames:,} {RAISE_FRAMES}",
        )  # fmt: skip
    positions: list[np.ndarray] = []
    goals: list[np.ndarray] = []
    radii: list[np.ndarray] = []
    speeds: list[np.ndarray] = []
    groups: list[np.ndarray] = []
    for i, agent in enumerate(_table_list(data, "agents")):
        ptr = f"/agents/{i}"
        positions.append(_pair(agent.get("position"), f"{ptr}/position")[None])
        goals.append(_pair(agent.get("goal", agent.get("position")), f"{ptr}/goal")[None])
        radii.append(np.array([number(agent.get("radius", 0.25), f"{ptr}/radius", low=1e-3)]))
        speeds.append(np.array([number(agent.get("speed", 1.3), f"{ptr}/speed", low=0.0)]))
        groups.append(np.array([_group(agent.get("group", -1), f"{ptr}/group")]))
    for i, entry in enumerate(_table_list(data, "spawn")):
        ptr = f"/spawn/{i}"
        p, g = _spawn(entry, ptr)
        positions.append(p)
        goals.append(g)
        radii.append(np.full(len(p), number(entry.get("radius", 0.25), f"{ptr}/radius", low=1e-3)))
        speeds.append(np.full(len(p), number(entry.get("speed", 1.3), f"{ptr}/speed", low=0.0)))
        groups.append(np.full(len(p), _group(entry.get("group", -1), f"{ptr}/group")))
    if not positions:
        raise PointerError("/agents", "expected at least one [[agents]] or [[spawn]] table")
    agents = sum(len(p) for p in positions)
    if agents > MAX_AGENTS:
        raise PointerError(
            "/spawn" if data.get("spawn") else "/agents",
            f"{agents:,} agents, over the limit of {MAX_AGENTS:,} (armatura.limits.MAX_AGENTS)",
        )
    if agents * steps > max_agent_steps:
        raise PointerError(
            "/duration", f"{agents:,} agents over {steps:,.0f} steps are {agents * steps:,.0f} "
            f"agent-steps, over the limit of {max_agent_steps:,} (armatura.limits."
            "MAX_AGENT_STEPS; pass max_agent_steps= to raise it)",
        )  # fmt: skip
    obstacles = tuple(
        _points(o.get("polygon"), f"/obstacles/{i}/polygon", minimum=3)
        for i, o in enumerate(_table_list(data, "obstacles"))
    )
    walkable = None
    if "walkable" in data:
        w = data["walkable"]
        if not isinstance(w, dict):
            raise PointerError("/walkable", "expected a [walkable] table")
        holes = w.get("holes", [])
        if not isinstance(holes, list):
            raise PointerError("/walkable/holes", "expected a list of polygons")
        walkable = (
            _points(w.get("outer"), "/walkable/outer", minimum=3),
            tuple(_points(h, f"/walkable/holes/{i}", minimum=3) for i, h in enumerate(holes)),
        )
    player = None
    if "player" in data:
        pl = data["player"]
        if not isinstance(pl, dict) or not isinstance(pl.get("path"), list):
            raise PointerError("/player", "expected a [player] table with path = [[t, x, z], ...]")
        keys = pl["path"]
        if not all(isinstance(k, list) and len(k) == 3 for k in keys) or not keys:
            raise PointerError("/player/path", "expected rows of [t, x, z]")
        rows = np.array([[(number if j == 0 else _coordinate)(v, f"/player/path/{i}/{j}")
                          for j, v in enumerate(k)] for i, k in enumerate(keys)])  # fmt: skip
        if np.any(np.diff(rows[:, 0]) <= 0):
            raise PointerError("/player/path", "expected increasing times")
        player = Player(rows, number(pl.get("radius", 0.3), "/player/radius", low=1e-3))
    behaviours = data.get("behaviours")
    if behaviours is not None:
        if not isinstance(behaviours, str):
            raise PointerError(
                "/behaviours", f"expected 'default' or a file name, got {behaviours!r}"
            )
        if behaviours != "default":
            inside = resolve_inside(path.parent, behaviours)
            if inside is None:  # a scene from a stranger names only files beside it
                raise PointerError(
                    "/behaviours",
                    f"{behaviours[:80]!r} is outside the scene file's folder; a behaviours "
                    "file lies beside the scene",
                )
            if not inside.is_file():
                raise PointerError("/behaviours", f"no such file: {inside}")
            behaviours = str(inside)
    crowd = data.get("crowd", {})
    if not isinstance(crowd, dict):
        raise PointerError("/crowd", "expected a [crowd] table")
    try:
        params = CrowdParams(**crowd)
    except TypeError as exc:
        raise PointerError("/crowd", f"unknown setting ({exc})") from None
    eye_contact = number(data.get("eye_contact", 0.3), "/eye_contact", low=0.0)
    manners = _manners(data["comfort"]) if "comfort" in data else None
    try:
        state = CrowdState.create(
            np.concatenate(positions), np.concatenate(goals),
            radius=np.concatenate(radii), preferred_speed=np.concatenate(speeds),
        )  # fmt: skip
        return Scenario(
            path.stem, state, duration, dt, obstacles, walkable, player,
            np.concatenate(groups).astype(np.int64), behaviours, params,
            eye_contact=eye_contact, manners=manners,
        )  # fmt: skip
    except ValidationError as exc:
        raise PointerError("/", str(exc)) from None


def read_scene(
    path: str | os.PathLike[str],
    *,
    max_frames: int = MAX_FRAMES,
    max_agent_steps: int = MAX_AGENT_STEPS,
) -> Scenario:
    """The scenario a scene file describes (see the module docstring); ``max_frames`` bounds
    its steps (``duration / dt``), ``max_agent_steps`` its agents times steps."""
    max_frames = check_max_frames(max_frames)
    p = Path(path)
    check_file_size(p)
    raw = read_bytes(p, "a TOML scene")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ParseError(p, f"not UTF-8 text (byte {exc.start})") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ParseError(p, str(exc)) from None
    except (ValueError, RecursionError) as exc:  # an integer of 4,300 digits, or too deep
        raise parse_failure(exc, text, p) from None
    check_document(data, p)
    try:
        return _scenario(data, p, max_frames, max_agent_steps)
    except PointerError as exc:
        raise ParseError(p, exc.message, pointer=exc.pointer) from None


def write_trajectories(path: str | os.PathLike[str], result: CrowdRun) -> Path:
    """Write ``t,agent,x,z,vx,vz,radius`` rows (the player as agent -1), atomically."""
    t, n = result.times.size, result.count
    agent = np.broadcast_to(np.arange(n), (t, n))
    columns = [np.broadcast_to(result.times[:, None], (t, n)), agent,
               result.positions[..., 0], result.positions[..., 1],
               result.velocities[..., 0], result.velocities[..., 1],
               np.broadcast_to(result.radii, (t, n))]  # fmt: skip
    table = np.stack([np.asarray(c, dtype=np.float64) for c in columns], axis=-1)  # (T, N, 7)
    if np.any(np.isfinite(result.player)):
        v = np.gradient(result.player, result.times, axis=0) if t > 1 else np.zeros((t, 2))
        row = np.column_stack([result.times, np.full(t, -1.0), result.player, v,
                               np.full(t, result.player_radius)])  # fmt: skip
        table = np.concatenate([row[:, None], table], axis=1)
    buffer = io.StringIO()
    np.savetxt(buffer, table.reshape(-1, 7), fmt=["%.4f", "%d", "%.5f", "%.5f", "%.5f", "%.5f",
               "%.4f"], delimiter=",", header=TRAJECTORY_HEADER, comments="")  # fmt: skip
    with replacing(path) as temporary:
        temporary.write_text(buffer.getvalue())
    return Path(path)
