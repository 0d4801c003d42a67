"""The command class of every ``armatura`` command: errors in API words get the command's flags.

The jobs in :mod:`armatura.app` name their arguments as Python does (``fps: expected ...``,
``output x.txt: ...``, ``give `phonemes` or `audio` ...``). A command run from the command line
shows the flag instead: a leading ``name:`` or ``name VALUE:`` and every ```name``` becomes the
first declared flag of the option called ``name`` (``--fps``, ``-o``, ``--arm-span``), when the
command has such an option and ``name`` is not a value the user typed.
"""

from __future__ import annotations

import re
from collections.abc import Collection, Mapping, Sequence
from typing import Any

from typer.core import TyperCommand

from armatura.errors import ArmaturaError

__all__ = ["Command", "CommandError", "in_flags", "option_flags"]

_LEADING = re.compile(r"([a-z][a-z0-9_]*)(?=:| \S+:)")  # "fps: ..." or "output x.txt: ..."
_QUOTED = re.compile(r"`([A-Za-z][A-Za-z0-9_]*)`")


class CommandError(ArmaturaError):
    """An :class:`~armatura.errors.ArmaturaError` reworded in the command's flags."""


def option_flags(params: Sequence[Any]) -> dict[str, str]:
    """``{parameter name: its first declared flag}`` for the options among ``params`` (click
    parameters; typer ships its own click, hence no isinstance)."""
    return {p.name: p.opts[0] for p in params if p.param_type_name == "option" and p.name}


def in_flags(message: str, flags: Mapping[str, str], typed: Collection[str] = ()) -> str:
    """``message`` with API names of options replaced by their flags (see the module doc)."""
    leading = _LEADING.match(message)
    if leading and leading.group(1) in flags and leading.group(1) not in typed:
        message = flags[leading.group(1)] + message[leading.end() :]

    def quoted(m: re.Match[str]) -> str:
        return flags.get(m.group(1), m.group(1))

    return _QUOTED.sub(quoted, message)


class Command(TyperCommand):
    """A typer command whose :class:`ArmaturaError` messages name its flags."""

    def parse_args(self, ctx: Any, args: list[str]) -> list[str]:  # Any: typer's own click
        ctx.meta["armatura.args"] = tuple(args)
        return super().parse_args(ctx, args)

    def invoke(self, ctx: Any) -> Any:
        try:
            return super().invoke(ctx)
        except ArmaturaError as exc:
            text = str(exc)
            worded = in_flags(text, option_flags(self.params), ctx.meta.get("armatura.args", ()))
            if worded == text:
                raise
            raise CommandError(worded) from exc
