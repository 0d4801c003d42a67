"""BVH header: the HIERARCHY section and the ``Frames:`` / ``Frame Time:`` lines (internal).

The line tokenizer of :mod:`armatura.io.bvh.tokens` feeds an iterative (stack-based, so deep
nesting cannot overflow Python's recursion limit) parser. Keywords are case-insensitive. Every
error is a :class:`~armatura.errors.ParseError` with the 1-based line (and column) of the
offending token. The public entry point is :func:`armatura.io.bvh.read`.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from armatura.io.bvh.tokens import CHANNEL_NAMES, NUMBER, Lines, canonical_channel, show
from armatura.limits import MAX_DURATION, MIN_FRAME_TIME

__all__ = ["Header", "parse_header"]

_FRAMES = re.compile(r"\s*frames\s*:\s*(\S*)\s*", re.IGNORECASE)
_FRAME_TIME = re.compile(r"\s*frame\s*time\s*:\s*(\S*)\s*", re.IGNORECASE)

#: words of a BVH header: a file starting with one of them is a broken BVH, not another file
_KEYWORDS = frozenset({"ROOT", "JOINT", "OFFSET", "CHANNELS", "END", "MOTION", "FRAMES:", "{", "}"})


@dataclass(frozen=True, slots=True)
class Header:
    """Everything before the motion numbers, plus where those numbers start."""

    names: tuple[str, ...]
    parents: tuple[int, ...]
    offsets: NDArray[np.float64]  # (J, 3), file units
    channels: tuple[tuple[str, ...], ...]
    end_site: tuple[bool, ...]
    frame_count: int  # as declared on the Frames: line
    frame_time: float
    frames_line: int  # 1-based line of "Frames:"
    data_start: int  # byte offset of the first motion line
    data_line: int  # 1-based line number of that line


class _Builder:
    """Joints collected in file (depth-first) order."""

    def __init__(self, lines: Lines) -> None:
        self.lines = lines
        self.names: list[str | None] = []  # None for End Sites until named
        self.parents: list[int] = []
        self.offsets: list[tuple[float, float, float]] = []
        self.channels: list[tuple[str, ...]] = []
        self.opened_at: list[int] = []
        self.seen: dict[str, int] = {}  # joint name -> line

    def number(self, what: str) -> float:
        lines = self.lines
        if lines.index >= len(lines.tokens) or lines.tokens[lines.index][0] in "{}":
            if lines.index < len(lines.tokens):
                tok, col = lines.tokens[lines.index]
                raise lines.error(f"expected {what}, got {tok}", col=col)
            raise lines.error(f"expected {what}, got end of line", col=lines.end_col())
        tok, col = lines.tokens[lines.index]
        lines.index += 1
        value = float(tok) if NUMBER.fullmatch(tok) else math.nan
        if not math.isfinite(value):
            raise lines.error(f"expected {what}, got {show(tok)}", col=col)
        return value

    def offset(self, owner: str) -> tuple[float, float, float]:
        tok, line, col = self.lines.expect(f"OFFSET in {owner}")
        if tok.upper() != "OFFSET":
            raise self.lines.error(f"expected OFFSET, got {show(tok)}", line, col)
        x = self.number("3 numbers after OFFSET")
        y = self.number("3 numbers after OFFSET")
        z = self.number("3 numbers after OFFSET")
        return x, y, z

    def channel_list(self, owner: str) -> tuple[str, ...]:
        lines = self.lines
        tok, line, col = lines.expect(f"CHANNELS in {owner}")
        if tok.upper() != "CHANNELS":
            raise lines.error(f"expected CHANNELS, got {show(tok)}", line, col)
        rest = lines.rest()
        if not rest:
            raise lines.error(
                "expected a channel count after CHANNELS, got end of line", col=lines.end_col()
            )
        count_tok, count_col = rest[0]
        if not re.fullmatch(r"\+?\d{1,9}", count_tok):
            raise lines.error(
                f"expected a channel count (a non-negative integer) after CHANNELS, "
                f"got {show(count_tok)}",
                col=count_col,
            )
        count = int(count_tok)
        names = rest[1:]
        if len(names) != count:
            listed = " ".join(n for n, _ in names) or "none"
            raise lines.error(
                f"CHANNELS declares {count} channels, got {len(names)} names ({show(listed, 80)})",
                col=count_col,
            )
        out: list[str] = []
        for name, name_col in names:
            canon = canonical_channel(name)
            if canon is None:
                raise lines.error(
                    f"expected a channel name ({', '.join(CHANNEL_NAMES)}), got {show(name)}",
                    col=name_col,
                )
            if canon in out:
                raise lines.error(f"channel {canon} appears twice in {owner}", col=name_col)
            out.append(canon)
        return tuple(out)

    def open_brace(self, owner: str) -> None:
        tok, line, col = self.lines.expect(f"{{ after {owner}")
        if tok != "{":
            raise self.lines.error(f"expected {{ after {owner}, got {show(tok)}", line, col)

    def joint(self, keyword: str, line: int, parent: int) -> int:
        lines = self.lines
        name_tokens = lines.rest()
        if not name_tokens:
            raise lines.error(
                f"expected a joint name after {keyword}, got end of line", col=lines.end_col()
            )
        name = " ".join(t for t, _ in name_tokens)
        if name in self.seen:
            raise lines.error(
                f"joint name {show(name)} is used twice (first at line {self.seen[name]})",
                col=name_tokens[0][1],
            )
        self.seen[name] = line
        owner = f"{keyword} {show(name)}"
        self.open_brace(owner)
        self.names.append(name)
        self.parents.append(parent)
        self.opened_at.append(line)
        self.offsets.append(self.offset(owner))
        self.channels.append(self.channel_list(owner))
        return len(self.names) - 1

    def end_site(self, line: int, col: int, parent: int) -> None:
        lines = self.lines
        nxt = lines.next()
        if nxt is None or nxt[0].upper() != "SITE":
            got = "end of file" if nxt is None else show(nxt[0])
            raise lines.error(f"expected End Site, got End {got}", line, col)
        lines.end_of_line("End Site")
        self.open_brace("End Site")
        self.names.append(None)
        self.parents.append(parent)
        self.opened_at.append(line)
        self.offsets.append(self.offset("End Site"))
        tok, cl, cc = lines.expect("} to close End Site")
        if tok != "}":
            raise lines.error(f"expected }} to close End Site, got {show(tok)}", cl, cc)
        self.channels.append(())

    def final_names(self) -> tuple[str, ...]:
        """End Sites become ``f"{parent}_End"``, suffixed ``_2``, ``_3``... where taken."""
        used = set(self.seen)
        out: list[str] = []
        for j, name in enumerate(self.names):
            if name is None:
                parent = out[self.parents[j]]
                name = base = f"{parent}_End"
                k = 2
                while name in used:
                    name = f"{base}_{k}"
                    k += 1
                used.add(name)
            out.append(name)
        return tuple(out)


def _hierarchy(lines: Lines) -> _Builder:
    got = lines.next()
    if got is None:
        raise lines.error("expected HIERARCHY, got end of file (the file is empty)")
    tok, line, col = got
    if tok.upper() != "HIERARCHY":
        printable = "".join(c for c in tok if c.isprintable()).upper()
        if printable in _KEYWORDS or printable == "HIERARCHY":  # a damaged BVH: show the word
            raise lines.error(f"expected HIERARCHY, got {show(tok)}", line, col)
        # not a BVH file: say so without quoting what it holds (it may be anyone's file)
        raise lines.error("expected HIERARCHY: this is not a BVH file", line, col)
    lines.end_of_line("HIERARCHY")
    b = _Builder(lines)
    stack: list[int] = []
    while True:
        if not stack:
            what = "ROOT or MOTION" if b.names else "ROOT"
            tok, line, col = lines.expect(what)
            key = tok.upper()
            if key == "ROOT":
                stack.append(b.joint("ROOT", line, -1))
            elif key == "MOTION" and b.names:
                lines.end_of_line("MOTION")
                return b
            else:
                raise lines.error(f"expected {what}, got {show(tok)}", line, col)
            continue
        top = stack[-1]
        got = lines.next()
        if got is None:
            raise lines.error(
                f"expected JOINT, End Site or }} to close {show(str(b.names[top]))} "
                f"(opened at line {b.opened_at[top]}), got end of file"
            )
        tok, line, col = got
        key = tok.upper()
        if key == "JOINT":
            stack.append(b.joint("JOINT", line, top))
        elif key == "END":
            b.end_site(line, col, top)
        elif tok == "}":
            stack.pop()
        else:
            raise lines.error(f"expected JOINT, End Site or }}, got {show(tok)}", line, col)


def parse_header(data: bytes, path: str) -> Header:
    """Parse everything up to the first motion line of a BVH file's bytes."""
    lines = Lines(data, path)
    b = _hierarchy(lines)

    text = lines.text_line("'Frames: <count>' after MOTION")
    frames_line = lines.line
    m = _FRAMES.fullmatch(text)
    if m is None:
        raise lines.error(f"expected 'Frames: <count>', got {show(text.strip(), 60)}", col=1)
    value = m.group(1)
    if not re.fullmatch(r"\+?\d{1,30}", value):
        raise lines.error(
            f"Frames: expected a non-negative integer, got {show(value) if value else 'nothing'}",
            col=m.start(1) + 1,
        )
    frame_count = int(value)

    text = lines.text_line("'Frame Time: <seconds>' after Frames")
    m = _FRAME_TIME.fullmatch(text)
    if m is None:
        raise lines.error(f"expected 'Frame Time: <seconds>', got {show(text.strip(), 60)}", col=1)
    value = m.group(1)
    frame_time = float(value) if NUMBER.fullmatch(value) else math.nan
    if not (math.isfinite(frame_time) and frame_time > 0):
        raise lines.error(
            "Frame Time: expected a positive number of seconds, got "
            f"{show(value) if value else 'nothing'}",
            col=m.start(1) + 1,
        )
    if frame_time < MIN_FRAME_TIME:
        raise lines.error(
            f"Frame Time: expected at least {MIN_FRAME_TIME:g} s (100 kHz, "
            f"armatura.limits.MIN_FRAME_TIME), got {value}",
            col=m.start(1) + 1,
        )
    if frame_time > MAX_DURATION:
        raise lines.error(
            f"Frame Time: expected at most {MAX_DURATION:,.0f} s "
            f"(armatura.limits.MAX_DURATION), got {value}",
            col=m.start(1) + 1,
        )
    return Header(
        names=b.final_names(),
        parents=tuple(b.parents),
        offsets=np.array(b.offsets, dtype=np.float64).reshape(-1, 3),
        channels=tuple(b.channels),
        end_site=tuple(n is None for n in b.names),
        frame_count=frame_count,
        frame_time=frame_time,
        frames_line=frames_line,
        data_start=min(lines.pos, len(data)),
        data_line=lines.line + 1,
    )
