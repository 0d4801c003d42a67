"""Clips: named sets of tracks bound to joint targets by name (three.js style)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal, get_args

from armatura.anim.track import Track
from armatura.errors import ValidationError

__all__ = ["Channel", "ChannelPath", "Clip"]

ChannelPath = Literal["translation", "rotation", "scale", "weights"]
PATHS: tuple[str, ...] = get_args(ChannelPath)
_ELEMENT = {"translation": (3,), "rotation": (4,), "scale": (3,)}


@dataclass(frozen=True, slots=True)
class Channel:
    """One animated property: ``track`` drives ``path`` of the joint (or node) ``target``."""

    target: str
    path: ChannelPath
    track: Track

    def __post_init__(self) -> None:
        if self.path not in PATHS:
            raise ValidationError(f"path: expected one of {', '.join(PATHS)}, got {self.path!r}")
        want = _ELEMENT.get(self.path)
        if want is not None and self.track.element_shape != want:
            raise ValidationError(
                f"channel {self.target}.{self.path}: expected values of shape {want} per key, "
                f"got {self.track.element_shape}"
            )
        if self.track.interpolation == "rotation_spline" and self.path != "rotation":
            raise ValidationError(
                f"channel {self.target}.{self.path}: rotation_spline is for rotation channels"
            )
        if self.path == "weights" and len(self.track.element_shape) != 1:
            raise ValidationError(
                f"channel {self.target}.weights: expected (K, W) weight values, "
                f"got {self.track.element_shape} per key"
            )


@dataclass(frozen=True, slots=True)
class Clip:
    """A named animation: channels, at most one per (target, path)."""

    name: str
    channels: tuple[Channel, ...]

    def __post_init__(self) -> None:
        channels = tuple(self.channels)
        seen: set[tuple[str, str]] = set()
        for c in channels:
            if not isinstance(c, Channel):
                raise ValidationError(f"channels: expected Channel objects, got {type(c).__name__}")
            key = (c.target, c.path)
            if key in seen:
                raise ValidationError(f"channels: {c.target}.{c.path} is animated twice")
            seen.add(key)
        object.__setattr__(self, "channels", channels)

    @property
    def start(self) -> float:
        return min((c.track.start for c in self.channels), default=0.0)

    @property
    def end(self) -> float:
        return max((c.track.end for c in self.channels), default=0.0)

    @property
    def duration(self) -> float:
        """Time of the last key (glTF and three.js: clips are played from 0 to their last key)."""
        return self.end

    def targets(self) -> tuple[str, ...]:
        """Names of the animated targets, in channel order, without repeats."""
        return tuple(dict.fromkeys(c.target for c in self.channels))

    def channel(self, target: str, path: ChannelPath) -> Channel | None:
        for c in self.channels:
            if c.target == target and c.path == path:
                return c
        return None
