"""The one syntax for a mix of named styles: ``"joy"``, ``"joy:0.6"``, ``"joy:0.6+surprise:0.4"``
or ``"joy:0.6,surprise:0.4"``.

:func:`parse_mix` is what the facial emotions (:func:`armatura.face.emotion.parse_emotion`) and
the gait styles (:mod:`armatura.motion.style`) read, in the library and on the command line.
Pure Python; it imports nothing heavy, so a command that takes ``--emotion`` loads no face.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable, Mapping

from armatura.errors import ValidationError

__all__ = ["intensity", "parse_mix"]


def intensity(value: object, where: str, *, name: str = "emotion") -> float:
    """``value`` as a finite intensity ``>= 0``; ValidationError naming ``where`` otherwise."""
    try:
        v = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError) as exc:
        raise ValidationError(f"{name}: expected a number after ':', got {value!r}") from exc
    if not math.isfinite(v) or v < 0.0:
        raise ValidationError(f"{name}: expected an intensity >= 0 for {where}, got {value!r}")
    return v


def parse_mix(
    spec: str,
    *,
    key: Callable[[str], str] | None = None,
    names: Mapping[str, str] | None = None,
    name: str = "emotion",
) -> dict[str, float]:
    """``spec`` as ``{style: intensity}``: parts joined by ``+`` or ``,``, each ``name`` or
    ``name:intensity``; an omitted intensity is 1 and a repeated name adds up.

    ``names`` maps accepted names (lower case) to the keys returned; ``key`` resolves a name
    instead (raising ValidationError for an unknown one); with neither, names are returned as
    written, lower case. ``name`` is the argument named in errors.
    """
    if not isinstance(spec, str):
        raise ValidationError(f"{name}: expected a string, got {type(spec).__name__}")
    if not spec.strip():
        raise ValidationError(f"{name}: expected 'name' or 'name:intensity+...', got ''")
    out: dict[str, float] = {}
    for part in re.split(r"[+,]", spec):
        label, sep, number = part.partition(":")
        word = label.strip().lower()
        if not word:
            raise ValidationError(
                f"{name}: expected a name before each ':', '+' and ',', got {spec!r}"
            )
        if key is not None:
            found = key(label)
        elif names is None:
            found = word
        elif word in names:
            found = names[word]
        else:
            raise ValidationError(
                f"{name}: unknown emotion {label.strip()!r}; expected one of {', '.join(names)}"
            )
        value = intensity(number.strip(), found, name=name) if sep else 1.0
        out[found] = out.get(found, 0.0) + value
    return out
