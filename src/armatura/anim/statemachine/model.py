"""State-machine definitions as plain data: :class:`Machine` and its loaders.

A machine has ``parameters`` (floats or bools, with defaults), ``states`` (a clip, or a 1-D
blend over clips by a parameter) and ``transitions`` (``from`` a state or ``"*"``, ``to``,
``conditions`` in the safe language of :mod:`armatura.anim.statemachine.conditions`,
optional normalized ``exit_time``, crossfade ``duration`` in seconds, ``interruptible``).
Import everything from :mod:`armatura.anim.statemachine`. Conventions: see ``docs/conventions.md``.

Definition format (TOML or JSON; JSON shown as a dict)::

    {"initial": "idle",
     "parameters": {"speed": 0.0, "crouch": False},
     "states": {"idle": {"clip": "idle"},
                "move": {"blend": {"parameter": "speed", "clips": ["walk", "run"],
                                   "thresholds": [1.0, 3.0]}}},
     "transitions": [{"from": "idle", "to": "move", "conditions": "speed > 0.1",
                      "duration": 0.3}]}
"""

from __future__ import annotations

import itertools
import json
import os
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from armatura._checks import PointerError, number
from armatura.anim.statemachine.conditions import Condition, ConditionError, parse_condition
from armatura.errors import ParseError, ValidationError
from armatura.limits import check_document, check_file_size, parse_failure

__all__ = ["Machine", "State", "Transition", "load_machine"]


@dataclass(frozen=True, slots=True)
class State:
    """One state: plays ``clips[0]``, or blends ``clips`` by ``parameter`` over ``thresholds``."""

    name: str
    clips: tuple[str, ...]
    parameter: str | None = None
    thresholds: tuple[float, ...] = ()


@dataclass(frozen=True, slots=True)
class Transition:
    """``source`` (a state name or ``"*"``) to ``target`` when ``condition`` holds."""

    source: str
    target: str
    condition: Condition
    text: str = ""
    exit_time: float | None = None
    duration: float = 0.25
    interruptible: bool = True


@dataclass(frozen=True, slots=True)
class Machine:
    """A validated state machine. Build one with :meth:`from_dict` or :func:`load_machine`.

    ``states`` are leaves; a nested machine ``g`` appears as states ``g/child`` (``groups``
    maps ``g`` to the leaf it enters by), and a transition from ``g`` applies to all of them.
    """

    states: tuple[State, ...]
    transitions: tuple[Transition, ...]
    parameters: tuple[tuple[str, float | bool], ...]
    initial: str
    groups: tuple[tuple[str, str], ...] = ()  # nested machine -> the leaf state it enters by

    def entry(self, name: str) -> str:
        """The leaf state entered by going to ``name`` (a state or a nested machine)."""
        return dict(self.groups).get(name, name)

    def state(self, name: str) -> State:
        for s in self.states:
            if s.name == name:
                return s
        raise ValidationError(f"machine: no state named {name!r}")

    @property
    def state_names(self) -> tuple[str, ...]:
        return tuple(s.name for s in self.states)

    def defaults(self) -> dict[str, float | bool]:
        return dict(self.parameters)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> Machine:
        """Build and validate; errors are :class:`ValidationError` naming the JSON pointer."""
        try:
            return _build(data)
        except PointerError as e:
            raise ValidationError(f"{e.pointer}: {e.message}") from None


def _state(name: str, spec: object, params: Mapping[str, float | bool], ptr: str) -> State:
    if not isinstance(spec, Mapping):
        raise PointerError(ptr, f"state {name!r}: expected a table, got {spec!r}")
    if "clip" in spec:
        if not isinstance(spec["clip"], str) or not spec["clip"]:
            raise PointerError(f"{ptr}/clip", f"state {name!r}: clip must be a clip name")
        return State(name, (spec["clip"],))
    if "blend" not in spec:
        raise PointerError(f"{ptr}/clip", f"state {name!r}: needs a 'clip' or a 'blend'")
    blend = spec["blend"]
    bptr = f"{ptr}/blend"
    if not isinstance(blend, Mapping):
        raise PointerError(bptr, f"state {name!r}: blend must be a table")
    parameter = blend.get("parameter")
    if not isinstance(parameter, str) or parameter not in params:
        raise PointerError(f"{bptr}/parameter", f"state {name!r}: unknown parameter {parameter!r}")
    clips = blend.get("clips")
    if not isinstance(clips, list) or not clips or not all(isinstance(c, str) for c in clips):
        raise PointerError(f"{bptr}/clips", f"state {name!r}: expected a list of clip names")
    thresholds = blend.get("thresholds")
    if not isinstance(thresholds, list) or len(thresholds) != len(clips):
        raise PointerError(f"{bptr}/thresholds", f"state {name!r}: expected one threshold per clip")
    values = tuple(number(v, f"{bptr}/thresholds/{i}") for i, v in enumerate(thresholds))
    if any(b <= a for a, b in itertools.pairwise(values)):
        raise PointerError(f"{bptr}/thresholds", f"state {name!r}: must increase")
    return State(name, tuple(clips), str(parameter), values)


def _transition(spec: object, names: set[str], params: Mapping[str, Any], ptr: str) -> Transition:
    if not isinstance(spec, Mapping):
        raise PointerError(ptr, "expected a table")
    source = spec.get("from")
    target = spec.get("to")
    if not isinstance(source, str):
        raise PointerError(f"{ptr}/from", f"expected a state name or '*', got {source!r}")
    if target is not None and not isinstance(target, str):
        raise PointerError(f"{ptr}/to", f"expected a state name, got {target!r}")
    if source != "*" and source not in names:
        raise PointerError(f"{ptr}/from", f"transition from unknown state {source!r}")
    if target is None or target == "":
        raise PointerError(f"{ptr}/to", f"transition from {source!r} goes nowhere (no 'to')")
    if target not in names:
        raise PointerError(f"{ptr}/to", f"transition from {source!r} to unknown state {target!r}")
    text = spec.get("conditions", "")
    if isinstance(text, list) and all(isinstance(t, str) for t in text):
        text = " and ".join(f"({t})" for t in text) if text else ""
    if not isinstance(text, str):
        raise PointerError(
            f"{ptr}/conditions",
            f"transition {source!r} -> {target!r}: expected a condition string "
            f"(or a list of them), got {text!r}",
        )
    if text == "":
        condition = Condition("true")
    else:
        try:
            condition = parse_condition(text)
        except ConditionError as e:
            raise PointerError(
                f"{ptr}/conditions", f"transition {source!r} -> {target!r}: {e}"
            ) from None
    for n in sorted(condition.names()):
        if n not in params:
            raise PointerError(
                f"{ptr}/conditions", f"transition {source!r} -> {target!r}: unknown parameter {n!r}"
            )
    exit_time = spec.get("exit_time")
    if exit_time is not None:
        exit_time = number(exit_time, f"{ptr}/exit_time")
    duration = number(spec.get("duration", 0.25), f"{ptr}/duration", low=0.0)
    interruptible = spec.get("interruptible", True)
    if not isinstance(interruptible, bool):
        raise PointerError(f"{ptr}/interruptible", f"expected true or false, got {interruptible!r}")
    return Transition(
        str(source), str(target), condition, str(text), exit_time, duration, interruptible
    )


def _build(
    data: Mapping[str, Any], prefix: str = "", inherited: Mapping[str, float | bool] | None = None
) -> Machine:
    """Validate ``data``; a nested ``machine`` state is flattened into ``group/child`` states
    that share the parent's parameters (``prefix`` is the JSON pointer of ``data``)."""
    if not isinstance(data, Mapping):
        raise PointerError(prefix, "expected a table")
    params: dict[str, float | bool] = {}
    if inherited is not None:
        if "parameters" in data:
            raise PointerError(
                f"{prefix}/parameters", "a nested machine uses its parent's parameters"
            )
        params = dict(inherited)
    else:
        raw_params = data.get("parameters", {})
        if not isinstance(raw_params, Mapping):
            raise PointerError(f"{prefix}/parameters", "expected a table of name = default")
        for k, v in raw_params.items():
            params[k] = v if isinstance(v, bool) else number(v, f"{prefix}/parameters/{k}")
    raw_states = data.get("states")
    items: list[tuple[str, object, str]] = []
    if isinstance(raw_states, Mapping):
        items = [(k, v, f"{prefix}/states/{k}") for k, v in raw_states.items()]
    elif isinstance(raw_states, list):
        for i, v in enumerate(raw_states):
            name = v.get("name") if isinstance(v, Mapping) else None
            if not isinstance(name, str) or not name:
                raise PointerError(f"{prefix}/states/{i}/name", "state needs a name")
            items.append((name, v, f"{prefix}/states/{i}"))
    else:
        raise PointerError(f"{prefix}/states", "expected a table (or list) of states")
    if not items:
        raise PointerError(f"{prefix}/states", "a machine needs at least one state")
    states: list[State] = []
    groups: list[tuple[str, str]] = []
    inner: list[Transition] = []
    names: set[str] = set()
    for name, spec, ptr in items:
        if name in names:
            raise PointerError(f"{ptr}/name", f"duplicate state name {name!r}")
        if "/" in name or name == "*":
            raise PointerError(ptr, f"state {name!r}: names may not contain '/' or be '*'")
        names.add(name)
        if isinstance(spec, Mapping) and "machine" in spec:
            sub = _build(spec["machine"], f"{ptr}/machine", params)
            states.extend(replace(st, name=f"{name}/{st.name}") for st in sub.states)
            groups.append((name, f"{name}/{sub.initial}"))
            groups.extend((f"{name}/{g}", f"{name}/{leaf}") for g, leaf in sub.groups)
            inner.extend(
                replace(
                    t,
                    source=name if t.source == "*" else f"{name}/{t.source}",
                    target=f"{name}/{t.target}",
                )
                for t in sub.transitions
            )
        else:
            states.append(_state(name, spec, params, ptr))
    initial = data.get("initial", items[0][0])
    if not isinstance(initial, str) or initial not in names:
        raise PointerError(f"{prefix}/initial", f"unknown initial state {initial!r}")
    raw_transitions = data.get("transitions", [])
    if not isinstance(raw_transitions, list):
        raise PointerError(f"{prefix}/transitions", "expected a list of transitions")
    transitions = tuple(
        _transition(t, names, params, f"{prefix}/transitions/{i}")
        for i, t in enumerate(raw_transitions)
    )
    reached = {initial}
    changed = True
    while changed:
        changed = False
        for t in transitions:
            if (t.source == "*" or t.source in reached) and t.target not in reached:
                reached.add(t.target)
                changed = True
    for name, _, ptr in items:
        if name not in reached:
            raise PointerError(ptr, f"state {name!r} is unreachable from {initial!r}")
    entry = dict(groups).get(initial, initial)
    return Machine(
        tuple(states), transitions + tuple(inner), tuple(params.items()), entry, tuple(groups)
    )


def _no_duplicates(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in pairs:
        if k in out:
            raise ValueError(f"duplicate key {k!r}")
        out[k] = v
    return out


def load_machine(path: str | os.PathLike[str]) -> Machine:
    """Load a machine from a ``.toml`` or ``.json`` file; errors are :class:`ParseError`.

    The file is held to :mod:`armatura.limits` (size, nesting, string and integer lengths)."""
    p = Path(path)
    check_file_size(p)
    try:
        text = p.read_text(encoding="utf-8")
        if p.suffix.lower() == ".json":
            data = json.loads(text, object_pairs_hook=_no_duplicates)
        else:
            data = tomllib.loads(text)
    except FileNotFoundError:
        raise ParseError(p, "no such file") from None
    except OSError as e:
        raise ParseError(p, f"cannot read the file ({e.strerror or e})") from None
    except UnicodeDecodeError as e:
        raise ParseError(p, f"expected UTF-8 text, got byte 0x{e.object[e.start]:02x}") from None
    except (json.JSONDecodeError, tomllib.TOMLDecodeError) as e:
        raise ParseError(p, str(e)) from None
    except (ValueError, RecursionError) as e:  # a duplicate key, an integer of 4,300 digits
        if isinstance(e, ValueError) and str(e).startswith("duplicate key"):
            raise ParseError(p, str(e)) from None
        raise parse_failure(e, text, p) from None
    check_document(data, p)
    try:
        return _build(data)
    except PointerError as e:
        raise ParseError(p, e.message, pointer=e.pointer or "/") from None
