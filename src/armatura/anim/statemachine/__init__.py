"""Animation state machines: pure data (:class:`Machine`) and a pure runtime.

``load_machine`` / ``Machine.from_dict`` build a validated machine (see
:mod:`armatura.anim.statemachine.model` for the format); ``step`` advances a
:class:`MachineState`, ``evaluate`` turns it into a pose and ``run`` does both over a
parameter timeline. Guide: ``docs/statemachine.md``. Conventions: ``docs/conventions.md``.
"""

from __future__ import annotations

from armatura.anim.statemachine.conditions import Condition, ConditionError, parse_condition
from armatura.anim.statemachine.model import Machine, State, Transition, load_machine
from armatura.anim.statemachine.run import (
    Fade,
    MachineState,
    evaluate,
    initial_state,
    run,
    step,
)

__all__ = [
    "Condition",
    "ConditionError",
    "Fade",
    "Machine",
    "MachineState",
    "State",
    "Transition",
    "evaluate",
    "initial_state",
    "load_machine",
    "parse_condition",
    "run",
    "step",
]
