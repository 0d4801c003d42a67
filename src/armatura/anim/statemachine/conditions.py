"""A tiny, safe condition language for state-machine transitions (no ``eval``).

Grammar: ``expr := or``; ``or := and ("or" and)*``; ``and := not ("and" not)*``;
``not := "not" not | atom``; ``atom := "(" expr ")" | NAME [op literal]`` with
``op`` one of ``< <= > >= == !=`` and ``literal`` a number, ``true`` or ``false``.
A bare ``NAME`` is true when the parameter is truthy. Parentheses and ``not`` nest at most
:data:`armatura.limits.MAX_NESTING` deep.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from dataclasses import dataclass

from armatura.limits import MAX_NESTING

__all__ = ["Condition", "ConditionError", "parse_condition"]

_TOKEN = re.compile(
    r"\s*(?:(?P<num>[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)|(?P<op><=|>=|==|!=|<|>)"
    r"|(?P<paren>[()])|(?P<name>[A-Za-z_][A-Za-z0-9_]*))"
)
_OPS = {
    "<": lambda a, b: a < b,
    "<=": lambda a, b: a <= b,
    ">": lambda a, b: a > b,
    ">=": lambda a, b: a >= b,
    "==": lambda a, b: a == b,
    "!=": lambda a, b: a != b,
}


class ConditionError(ValueError):
    """A condition string that does not parse; the message says where."""


@dataclass(frozen=True, slots=True)
class Condition:
    """A parsed condition: ``kind`` is ``cmp``, ``var``, ``and``, ``or``, ``not`` or ``true``."""

    kind: str
    name: str = ""
    op: str = ""
    value: float | bool = False
    args: tuple[Condition, ...] = ()

    def names(self) -> set[str]:
        """Parameter names the condition reads."""
        out = {self.name} if self.kind in ("cmp", "var") else set()
        for a in self.args:
            out |= a.names()
        return out

    def __call__(self, params: Mapping[str, float | bool]) -> bool:
        if self.kind == "true":
            return True
        if self.kind == "var":
            return bool(params[self.name])
        if self.kind == "cmp":
            return bool(_OPS[self.op](float(params[self.name]), float(self.value)))
        if self.kind == "not":
            return not self.args[0](params)
        if self.kind == "and":
            return all(a(params) for a in self.args)
        return any(a(params) for a in self.args)


def _tokens(text: str) -> list[tuple[str, str, int]]:
    out: list[tuple[str, str, int]] = []
    pos = 0
    while pos < len(text):
        if text[pos:].strip() == "":
            break
        m = _TOKEN.match(text, pos)
        if m is None or m.end() == pos:
            raise ConditionError(f"unexpected {text[pos:].strip()[:1]!r} at column {pos + 1}")
        kind = m.lastgroup or ""
        out.append((kind, m.group(kind), m.start(kind)))
        pos = m.end()
    return out


def parse_condition(text: str) -> Condition:
    """Parse ``text`` (e.g. ``"speed > 1.5 and not crouch"``); raises :class:`ConditionError`."""
    if not isinstance(text, str):
        raise ConditionError(f"expected a string, got {type(text).__name__}")
    tokens = _tokens(text)
    if not tokens:
        raise ConditionError("empty condition")
    i = 0
    depth = 0

    def deeper(tok: tuple[str, str, int]) -> None:
        nonlocal depth
        depth += 1
        if depth > MAX_NESTING:
            raise ConditionError(
                f"nested deeper than {MAX_NESTING} levels at column {tok[2] + 1} "
                "(armatura.limits.MAX_NESTING)"
            )

    def peek() -> tuple[str, str, int] | None:
        return tokens[i] if i < len(tokens) else None

    def take() -> tuple[str, str, int]:
        nonlocal i
        tok = peek()
        if tok is None:
            raise ConditionError(f"unexpected end of condition {text!r}")
        i += 1
        return tok

    def where(tok: tuple[str, str, int]) -> str:
        return f"{tok[1]!r} at column {tok[2] + 1}"

    def parse_or() -> Condition:
        args = [parse_and()]
        while (tok := peek()) is not None and tok[:2] == ("name", "or"):
            take()
            args.append(parse_and())
        return args[0] if len(args) == 1 else Condition("or", args=tuple(args))

    def parse_and() -> Condition:
        args = [parse_not()]
        while (tok := peek()) is not None and tok[:2] == ("name", "and"):
            take()
            args.append(parse_not())
        return args[0] if len(args) == 1 else Condition("and", args=tuple(args))

    def parse_not() -> Condition:
        tok = peek()
        nonlocal depth
        if tok is not None and tok[:2] == ("name", "not"):
            deeper(take())
            inner = parse_not()
            depth -= 1
            return Condition("not", args=(inner,))
        return parse_atom()

    def parse_atom() -> Condition:
        nonlocal depth
        tok = take()
        if tok[:2] == ("paren", "("):
            deeper(tok)
            inner = parse_or()
            depth -= 1
            close = take()
            if close[:2] != ("paren", ")"):
                raise ConditionError(f"expected ')', got {where(close)}")
            return inner
        if tok[0] != "name" or tok[1] in ("and", "or", "not", "true", "false"):
            raise ConditionError(f"expected a parameter name, got {where(tok)}")
        nxt = peek()
        if nxt is None or nxt[0] != "op":
            return Condition("var", name=tok[1])
        op = take()[1]
        lit = take()
        value: float | bool
        if lit[0] == "num":
            value = float(lit[1])
        elif lit[:2] in (("name", "true"), ("name", "false")):
            value = lit[1] == "true"
        else:
            raise ConditionError(f"expected a number, true or false after {op!r}, got {where(lit)}")
        return Condition("cmp", name=tok[1], op=op, value=value)

    result = parse_or()
    if (tok := peek()) is not None:
        raise ConditionError(f"unexpected {where(tok)}")
    return result
