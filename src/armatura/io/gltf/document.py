"""Typed, pointer-aware access to a glTF JSON document: every failure names its JSON pointer.

The glTF reader never indexes the raw JSON directly; it goes through :class:`Ref`, a JSON value
with its RFC 6901 pointer, whose getters check the type (and range) of what they return and
raise :class:`~armatura.errors.ParseError` as ``file:/meshes/0/primitives/1/indices: message``.
A wrong JSON type (a string where a number belongs, an object where an array belongs) is such
an error, never a crash further on.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from armatura.errors import ParseError, UnsupportedError

__all__ = ["Ref", "UnsupportedExtensionError", "json_type", "pointer_join"]


class UnsupportedExtensionError(ParseError, UnsupportedError):
    """A well-formed glTF file that requires an extension armatura does not implement."""


def pointer_join(pointer: str, key: str | int) -> str:
    """``pointer`` extended by one reference token (escaped as RFC 6901 says)."""
    token = str(key).replace("~", "~0").replace("/", "~1")
    return f"{pointer}/{token}"


def json_type(value: object) -> str:
    """The JSON name of a Python value from ``json.loads``."""
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "a boolean"
    if isinstance(value, int | float):
        return f"the number {value!r}"
    if isinstance(value, str):
        return f"the string {value[:40]!r}"
    if isinstance(value, list):
        return "an array"
    return "an object"


@dataclass(frozen=True, slots=True)
class Ref:
    """A value of the JSON document at ``pointer`` (``""`` is the whole document)."""

    file: str
    pointer: str
    value: Any

    # ----------------------------------------------------------------------------- errors

    def error(
        self, message: str, key: str | int | tuple[str | int, ...] | None = None
    ) -> ParseError:
        """A ParseError at this value (or at its member ``key``; a tuple of keys goes deeper)."""
        pointer = self.pointer
        for token in () if key is None else key if isinstance(key, tuple) else (key,):
            pointer = pointer_join(pointer, token)
        return ParseError(self.file, message, pointer=pointer or "/")

    def _expect(self, key: str | int | None, value: object, what: str) -> ParseError:
        return self.error(f"expected {what}, got {json_type(value)}", key)

    # ----------------------------------------------------------------------------- members

    def has(self, key: str) -> bool:
        return isinstance(self.value, dict) and key in self.value

    def member(self, key: str) -> Ref:
        """``self[key]`` (present: check with :meth:`has` first, or use the typed getters)."""
        return Ref(self.file, pointer_join(self.pointer, key), self.value[key])

    def item(self, index: int) -> Ref:
        return Ref(self.file, pointer_join(self.pointer, index), self.value[index])

    def _get(self, key: str, required: bool) -> Any:
        if not isinstance(self.value, dict):  # guarded by the caller's obj(); kept for safety
            raise self.error(f"expected an object, got {json_type(self.value)}")
        if key not in self.value:
            if required:
                raise self.error(f"missing required property {key!r}")
            return None
        return self.value[key]

    def obj(self, key: str, *, required: bool = False) -> Ref | None:
        """The object member ``key`` (None when absent and not required)."""
        value = self._get(key, required)
        if value is None and not required:
            return None
        if not isinstance(value, dict):
            raise self._expect(key, value, "an object")
        return self.member(key)

    def items(self, key: str, *, required: bool = False) -> list[Ref]:
        """The elements of the array member ``key`` ([] when absent)."""
        value = self._get(key, required)
        if value is None and not required:
            return []
        if not isinstance(value, list):
            raise self._expect(key, value, "an array")
        ref = self.member(key)
        return [ref.item(i) for i in range(len(value))]

    def objects(self, key: str, *, required: bool = False, min_items: int = 0) -> list[Ref]:
        """The array member ``key`` whose elements must all be objects."""
        out = self.items(key, required=required)
        if len(out) < min_items and (required or self.has(key)):
            raise self.error(f"expected at least {min_items} item(s)", key)
        for ref in out:
            if not isinstance(ref.value, dict):
                raise ref.error(f"expected an object, got {json_type(ref.value)}")
        return out

    # ----------------------------------------------------------------------------- scalars

    def integer(
        self, key: str, *, required: bool = False, default: int | None = None, minimum: int = 0
    ) -> int | None:
        """An integer member (``3`` or ``3.0``), at least ``minimum``."""
        value = self._get(key, required)
        if value is None and not required:
            return default
        return self._integer(key, value, minimum)

    def _integer(self, key: str | int, value: object, minimum: int) -> int:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise self._expect(key, value, "an integer")
        if isinstance(value, float) and not value.is_integer():
            raise self._expect(key, value, "an integer")
        result = int(value)
        if result < minimum:
            raise self.error(f"expected an integer >= {minimum}, got {result}", key)
        return result

    def index(
        self, key: str, count: int, what: str, *, required: bool = False, owner: str = "the file"
    ) -> int | None:
        """An index into the array ``what`` of ``count`` items that ``owner`` has (None when
        absent)."""
        value = self.integer(key, required=required)
        if value is None:
            return None
        if value >= count:
            raise self.error(
                f"{_singular(what)} index {value} is out of range ({_count(count, what, owner)})",
                key,
            )
        return value

    def indices(self, key: str, count: int, what: str, *, required: bool = False) -> list[int]:
        """An array of distinct indices into ``what`` ([] when absent)."""
        out: list[int] = []
        seen: set[int] = set()
        for ref in self.items(key, required=required):
            i = _item_integer(ref)
            if i >= count:
                raise ref.error(
                    f"{_singular(what)} index {i} is out of range ({_count(count, what)})"
                )
            if i in seen:
                raise ref.error(f"{_singular(what)} index {i} appears twice")
            seen.add(i)
            out.append(i)
        return out

    def number(self, key: str, *, default: float) -> float:
        value = self._get(key, False)
        if value is None:
            return default
        return _finite(self, key, value)

    def numbers(self, key: str, length: int | None = None) -> list[float] | None:
        """An array of finite numbers (exactly ``length`` of them when given); None if absent."""
        value = self._get(key, False)
        if value is None:
            return None
        if not isinstance(value, list):
            raise self._expect(key, value, "an array of numbers")
        if length is not None and len(value) != length:
            raise self.error(f"expected {length} numbers, got {len(value)}", key)
        ref = self.member(key)
        return [_finite(ref, i, v) for i, v in enumerate(value)]

    def string(self, key: str, *, required: bool = False, default: str | None = None) -> str | None:
        value = self._get(key, required)
        if value is None and not required:
            return default
        if not isinstance(value, str):
            raise self._expect(key, value, "a string")
        return value

    def strings(self, key: str) -> list[str]:
        out = []
        for ref in self.items(key):
            if not isinstance(ref.value, str):
                raise ref.error(f"expected a string, got {json_type(ref.value)}")
            out.append(ref.value)
        return out

    def boolean(self, key: str, *, default: bool) -> bool:
        value = self._get(key, False)
        if value is None:
            return default
        if not isinstance(value, bool):
            raise self._expect(key, value, "true or false")
        return value


def _singular(what: str) -> str:
    return "mesh" if what == "meshes" else what.removesuffix("s")


def _count(count: int, what: str, owner: str = "the file") -> str:
    return f"{owner} has {count} {what}" if count else f"{owner} has no {what}"


def _item_integer(ref: Ref) -> int:
    value = ref.value
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ref.error(f"expected an integer, got {json_type(value)}")
    if isinstance(value, float) and not value.is_integer():
        raise ref.error(f"expected an integer, got {json_type(value)}")
    if value < 0:
        raise ref.error(f"expected an integer >= 0, got {int(value)}")
    return int(value)


def _finite(ref: Ref, key: str | int, value: object) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ref._expect(key, value, "a number")
    try:
        result = float(value)
    except OverflowError:  # an integer of hundreds of digits
        result = math.inf
    if not math.isfinite(result):
        shown = f"an integer of {len(str(value))} digits" if isinstance(value, int) else repr(value)
        raise ref.error(f"expected a finite number, got {shown}", key)
    return result
