"""Agent behaviours as data: :class:`BehaviourMachine`, its conditions and its loaders.

A behaviour machine is a finite-state machine shared by a crowd; each agent is in one of its
states. A state has a ``kind`` (what the agent does) and the kind's parameters:

=================== ======================================================================
kind                parameters (all optional unless marked; lengths in m)
=================== ======================================================================
``idle``            stands still
``wander``          ``radius`` (3): a new random target in a disc of that radius around
                    ``center = [x, z]`` (default: where the agent is) whenever it arrives
``go_to``           ``target = [x, z]`` (required)
``follow``          ``leader`` (agent index; default: the ``leaders`` array given to the
                    step, e.g. a group's leader), ``distance`` (1.0) kept behind it
``approach_player`` ``distance`` (1.5): walks up to the player and stops that far away
                    (Hall's social zone starts at 1.2 m; Hall 1966)
``avoid_player``    ``distance`` (2.0): when nearer, backs off to that distance
``queue``           ``points = [[x, z], ...]`` (head first) or ``head`` + ``direction``;
                    ``spacing`` (0.8): slot k lies k * spacing along the line from its head
=================== ======================================================================

Every state also takes ``speed_scale`` (1.0), a factor on the agent's preferred speed.
A state's ``kind`` defaults to its name. Transitions (evaluated in file order, the first that
holds wins) go ``from`` a state (or ``"*"``) ``to`` a state ``when`` a condition holds: atoms
joined by ``and``; an atom is ``VARIABLE OP NUMBER`` (``player_distance``, ``time_in_state``,
``speed``; ``<``, ``<=``, ``>``, ``>=``), a flag (``arrived``, ``queue_front``,
``player_present``, optionally preceded by ``not``) or ``chance RATE``: a memoryless hazard of
``RATE`` per second (it fires within a step of ``dt`` with probability ``1 - exp(-RATE dt)``).
Top level: ``initial`` (default: the first state) and ``arrival_distance`` (0.3 m).

Errors in a file are :class:`~armatura.errors.ParseError` carrying the JSON pointer of the
offending value and, for TOML, its line; a file is held to :mod:`armatura.limits` (size,
nesting, string and integer lengths). Conventions: see ``docs/conventions.md``.
"""

from __future__ import annotations

import json
import math
import os
import re
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from armatura._checks import PointerError, number
from armatura.errors import ParseError, ValidationError
from armatura.limits import check_document, check_file_size, parse_failure

__all__ = [
    "FLAGS",
    "KINDS",
    "VARIABLES",
    "Atom",
    "BehaviourMachine",
    "BehaviourSpec",
    "BehaviourTransition",
    "load_behaviours",
    "parse_behaviours",
]

KINDS = ("idle", "wander", "go_to", "follow", "approach_player", "avoid_player", "queue")
VARIABLES = ("player_distance", "time_in_state", "speed")
FLAGS = ("arrived", "queue_front", "player_present")
_KEYS = {
    "idle": (),
    "wander": ("radius", "center"),
    "go_to": ("target",),
    "follow": ("leader", "distance"),
    "approach_player": ("distance",),
    "avoid_player": ("distance",),
    "queue": ("points", "head", "direction", "spacing"),
}
_DISTANCE = {"follow": 1.0, "approach_player": 1.5, "avoid_player": 2.0}


@dataclass(frozen=True, slots=True)
class BehaviourSpec:
    """One state of the machine: its ``name``, ``kind`` (one of :data:`KINDS`) and parameters."""

    name: str
    kind: str
    speed_scale: float = 1.0
    radius: float = 3.0
    center: tuple[float, float] | None = None
    target: tuple[float, float] | None = None
    leader: int | None = None
    distance: float = 0.0
    points: tuple[tuple[float, float], ...] = ()
    spacing: float = 0.8

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValidationError(f"kind: expected one of {', '.join(KINDS)}, got {self.kind!r}")
        if self.kind == "go_to" and self.target is None:
            raise ValidationError(f"state {self.name!r}: go_to needs a target")
        if self.kind == "queue" and len(self.points) < 2:
            raise ValidationError(f"state {self.name!r}: queue needs a line of >= 2 points")
        for name in ("speed_scale", "radius", "distance", "spacing"):
            value = getattr(self, name)
            if not math.isfinite(value) or value < 0:
                raise ValidationError(f"{name}: expected a finite number >= 0, got {value!r}")


@dataclass(frozen=True, slots=True)
class Atom:
    """One condition atom: ``kind`` is ``compare`` (``name op value``), ``flag`` (``name``,
    ``negate``) or ``chance`` (``value`` = rate per second)."""

    kind: str
    name: str = ""
    op: str = ""
    value: float = 0.0
    negate: bool = False


@dataclass(frozen=True, slots=True)
class BehaviourTransition:
    """From state index ``source`` (-1: any state) to ``target`` when all ``atoms`` hold."""

    source: int
    target: int
    atoms: tuple[Atom, ...]
    text: str = ""


@dataclass(frozen=True, slots=True)
class BehaviourMachine:
    """A validated behaviour machine; build one with :func:`parse_behaviours` or
    :func:`load_behaviours`."""

    states: tuple[BehaviourSpec, ...]
    transitions: tuple[BehaviourTransition, ...]
    initial: int = 0
    arrival_distance: float = 0.3

    def __post_init__(self) -> None:
        n = len(self.states)
        if n == 0:
            raise ValidationError("states: expected at least one state")
        if not 0 <= self.initial < n:
            raise ValidationError(
                f"initial: expected a state index in [0, {n}), got {self.initial}"
            )
        for t in self.transitions:
            if not (-1 <= t.source < n and 0 <= t.target < n):
                raise ValidationError(f"transitions: state index out of range in {t!r}")
        if not math.isfinite(self.arrival_distance) or self.arrival_distance <= 0:
            raise ValidationError(f"arrival_distance: expected > 0, got {self.arrival_distance}")

    @property
    def state_names(self) -> tuple[str, ...]:
        return tuple(s.name for s in self.states)

    def index(self, name: str) -> int:
        """The index of the state called ``name``."""
        try:
            return self.state_names.index(name)
        except ValueError:
            raise ValidationError(f"machine: no state named {name!r}") from None


_NUMBER = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"
_COMPARE = re.compile(rf"([A-Za-z_]\w*)\s*(<=|>=|<|>)\s*({_NUMBER})")
_FLAG = re.compile(r"(not\s+)?([A-Za-z_]\w*)")
_CHANCE = re.compile(rf"chance\s+({_NUMBER})")


def _atom(text: str, ptr: str) -> Atom:
    if m := _CHANCE.fullmatch(text):
        rate = float(m.group(1))
        if not math.isfinite(rate) or rate < 0:
            raise PointerError(ptr, f"chance: expected a rate per second >= 0, got {m.group(1)}")
        return Atom("chance", value=rate)
    if m := _COMPARE.fullmatch(text):
        if m.group(1) not in VARIABLES:
            raise PointerError(
                ptr, f"unknown variable {m.group(1)!r} (known: {', '.join(VARIABLES)})"
            )
        value = float(m.group(3))
        if not math.isfinite(value):
            raise PointerError(ptr, f"{text!r}: expected a finite number")
        return Atom("compare", name=m.group(1), op=m.group(2), value=value)
    if (m := _FLAG.fullmatch(text)) and m.group(2) in FLAGS:
        return Atom("flag", name=m.group(2), negate=m.group(1) is not None)
    hint = " ('or' is not supported: write two transitions)" if " or " in f" {text} " else ""
    raise PointerError(
        ptr,
        f"unknown condition {text!r}{hint}; expected VARIABLE OP NUMBER ({', '.join(VARIABLES)}),"
        f" a flag ({', '.join(FLAGS)}) or 'chance RATE'",
    )


def _conditions(value: object, ptr: str) -> tuple[tuple[Atom, ...], str]:
    if isinstance(value, list) and all(isinstance(v, str) for v in value):
        value = " and ".join(value)
    if not isinstance(value, str):
        raise PointerError(ptr, f"expected a condition string, got {value!r}")
    parts = [p.strip() for p in re.split(r"\s+and\s+", value.strip())] if value.strip() else []
    if any(p == "" for p in parts):
        raise PointerError(ptr, f"empty term in condition {value!r}")
    return tuple(_atom(p, ptr) for p in parts), value


def _point(value: object, ptr: str) -> tuple[float, float]:
    if not isinstance(value, list | tuple) or len(value) != 2:
        raise PointerError(ptr, f"expected a point [x, z], got {value!r}")
    return (
        number(value[0], f"{ptr}/0"),
        number(value[1], f"{ptr}/1"),
    )


def _queue_points(spec: Mapping[str, Any], ptr: str) -> tuple[tuple[float, float], ...]:
    if ("points" in spec) == ("head" in spec):
        raise PointerError(ptr, "queue: give either 'points' or 'head' (+ 'direction')")
    if "head" in spec:
        head = _point(spec["head"], f"{ptr}/head")
        d = _point(spec.get("direction", [0.0, -1.0]), f"{ptr}/direction")
        length = math.hypot(*d)
        if length == 0:
            raise PointerError(f"{ptr}/direction", "queue: direction must not be zero")
        return (head, (head[0] + d[0] / length, head[1] + d[1] / length))
    raw = spec["points"]
    if not isinstance(raw, list) or len(raw) < 2:
        raise PointerError(f"{ptr}/points", f"queue: expected a list of >= 2 points, got {raw!r}")
    points = tuple(_point(p, f"{ptr}/points/{i}") for i, p in enumerate(raw))
    for i in range(1, len(points)):
        if points[i] == points[i - 1]:
            raise PointerError(f"{ptr}/points/{i}", "queue: consecutive points must differ")
    return points


def _state(name: str, spec: object, ptr: str) -> BehaviourSpec:
    if not isinstance(spec, Mapping):
        raise PointerError(ptr, f"state {name!r}: expected a table, got {spec!r}")
    kind = spec.get("kind", name)
    if kind not in KINDS:
        where = f"{ptr}/kind" if "kind" in spec else ptr
        raise PointerError(
            where, f"state {name!r}: unknown kind {kind!r} (known: {', '.join(KINDS)})"
        )
    allowed = ("kind", "speed_scale", *_KEYS[kind])
    for key in spec:
        if key not in allowed:
            raise PointerError(
                f"{ptr}/{key}", f"state {name!r}: {kind} takes no {key!r} ({', '.join(allowed)})"
            )
    out: dict[str, Any] = {
        "speed_scale": number(spec.get("speed_scale", 1.0), f"{ptr}/speed_scale", low=0.0)
    }
    out["distance"] = number(
        spec.get("distance", _DISTANCE.get(kind, 0.0)), f"{ptr}/distance", low=0.0
    )
    if kind == "wander":
        out["radius"] = number(spec.get("radius", 3.0), f"{ptr}/radius", low=0.0, strict=True)
        if "center" in spec:
            out["center"] = _point(spec["center"], f"{ptr}/center")
    elif kind == "go_to":
        if "target" not in spec:
            raise PointerError(f"{ptr}/target", f"state {name!r}: go_to needs a target [x, z]")
        out["target"] = _point(spec["target"], f"{ptr}/target")
    elif kind == "follow" and "leader" in spec:
        lead = spec["leader"]
        if isinstance(lead, bool) or not isinstance(lead, int) or lead < 0:
            raise PointerError(f"{ptr}/leader", f"expected an agent index >= 0, got {lead!r}")
        out["leader"] = lead
    elif kind == "queue":
        out["points"] = _queue_points(spec, ptr)
        out["spacing"] = number(spec.get("spacing", 0.8), f"{ptr}/spacing", low=0.0, strict=True)
    return BehaviourSpec(name=name, kind=kind, **out)


def _build(data: object) -> BehaviourMachine:
    if not isinstance(data, Mapping):
        raise PointerError("", "expected a table")
    for key in data:
        if key not in ("initial", "arrival_distance", "states", "transitions", "description"):
            raise PointerError(f"/{key}", f"unknown key {key!r}")
    raw = data.get("states")
    if not isinstance(raw, Mapping) or not raw:
        raise PointerError("/states", "expected a table of at least one state")
    states = tuple(_state(str(k), v, f"/states/{k}") for k, v in raw.items())
    names = [s.name for s in states]
    initial = data.get("initial", names[0])
    if initial not in names:
        raise PointerError(
            "/initial", f"unknown initial state {initial!r} (states: {', '.join(names)})"
        )
    arrival = number(data.get("arrival_distance", 0.3), "/arrival_distance", low=0.0, strict=True)
    raw_t = data.get("transitions", [])
    if not isinstance(raw_t, list):
        raise PointerError("/transitions", "expected a list of transitions")
    transitions = []
    for i, t in enumerate(raw_t):
        ptr = f"/transitions/{i}"
        if not isinstance(t, Mapping):
            raise PointerError(ptr, f"expected a table, got {t!r}")
        for key in t:
            if key not in ("from", "to", "when"):
                raise PointerError(f"{ptr}/{key}", f"unknown key {key!r} (from, to, when)")
        source, target = t.get("from"), t.get("to")
        if source != "*" and source not in names:
            raise PointerError(f"{ptr}/from", f"transition from unknown state {source!r}")
        if target not in names:
            raise PointerError(
                f"{ptr}/to", f"transition from {source!r} to missing state {target!r}"
            )
        atoms, text = _conditions(t.get("when", ""), f"{ptr}/when")
        src = -1 if source == "*" else names.index(str(source))
        transitions.append(BehaviourTransition(src, names.index(str(target)), atoms, text))
    return BehaviourMachine(states, tuple(transitions), names.index(str(initial)), arrival)


def parse_behaviours(data: Mapping[str, Any], *, source: str = "<behaviours>") -> BehaviourMachine:
    """Build a machine from a parsed TOML/JSON mapping; errors are :class:`ParseError`
    naming ``source`` and the JSON pointer of the offending value."""
    try:
        return _build(data)
    except PointerError as e:
        raise ParseError(source, e.message, pointer=e.pointer or "/") from None


_KEY = re.compile(r"[A-Za-z0-9_\-.\"' ]+")


def _header(line: str) -> tuple[str, str] | None:
    """``("[" or "[[", name)`` when ``line`` is a TOML table header, else None (in linear
    time: a hostile line of any length cannot make it backtrack)."""
    stripped = line.strip()
    if not stripped.startswith("["):
        return None
    opening = "[[" if stripped.startswith("[[") else "["
    close = stripped.find("]", len(opening))
    name = stripped[len(opening) : close].strip() if close >= 0 else ""
    if not name:
        return None
    rest = stripped[close + 1 :]
    rest = rest[1:] if rest.startswith("]") else rest
    rest = rest.strip()
    return (opening, name) if not rest or rest.startswith("#") else None


def _toml_line(text: str, pointer: str) -> int | None:
    """The line of ``pointer`` (or its nearest ancestor) in TOML ``text``; None if not found."""
    lines: dict[tuple[str, ...], int] = {}
    counts: dict[tuple[str, ...], int] = {}
    table: tuple[str, ...] = ()

    def split(key: str) -> tuple[str, ...]:
        return tuple(k.strip().strip("\"'") for k in key.split("."))

    for lineno, line in enumerate(text.splitlines(), start=1):
        if header := _header(line):
            path = split(header[1])
            if header[0] == "[[":
                counts[path] = counts.get(path, -1) + 1
                path = (*path, str(counts[path]))
            table = path
            lines.setdefault(table, lineno)
            continue
        key, equals, _ = line.partition("=")
        key = key.strip()
        if equals and key and _KEY.fullmatch(key) and not line.lstrip().startswith("#"):
            lines.setdefault((*table, *split(key)), lineno)
    parts = tuple(pointer.strip("/").split("/")) if pointer.strip("/") else ()
    for end in range(len(parts), 0, -1):
        if parts[:end] in lines:
            return lines[parts[:end]]
    return None


def load_behaviours(path: str | os.PathLike[str]) -> BehaviourMachine:
    """Load a machine from a ``.toml`` or ``.json`` file; errors are :class:`ParseError` with the
    JSON pointer and, for TOML, the line number (``agents.toml:12:/states/wander/radius: ...``)."""
    p = Path(path)
    is_json = p.suffix.lower() == ".json"
    check_file_size(p)
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ParseError(p, "no such file") from None
    except (OSError, UnicodeDecodeError) as e:
        raise ParseError(p, f"cannot read the file ({e})") from None
    try:
        data = json.loads(text) if is_json else tomllib.loads(text)
    except json.JSONDecodeError as e:
        raise ParseError(p, e.msg, line=e.lineno, col=e.colno) from None
    except tomllib.TOMLDecodeError as e:
        m = re.search(r"\(at line (\d+), column (\d+)\)", str(e))
        line, col = (int(m.group(1)), int(m.group(2))) if m else (None, None)
        raise ParseError(p, str(e).split(" (at line")[0], line=line, col=col) from None
    except (ValueError, RecursionError) as e:  # an integer of 4,300 digits, or too deep
        raise parse_failure(e, text, p) from None
    check_document(data, p, line_of=None if is_json else lambda ptr: _toml_line(text, ptr))
    try:
        return _build(data)
    except PointerError as e:
        line = None if is_json else _toml_line(text, e.pointer)
        raise ParseError(p, e.message, line=line, pointer=e.pointer or "/") from None
