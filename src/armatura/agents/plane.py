"""Vectors on the ground plane ``(..., 2)`` (x, z): the 2-D products every crowd module uses."""

from __future__ import annotations

import numpy as np

from armatura._checks import Float

__all__ = ["det", "dot", "perp"]


def det(a: Float, b: Float) -> Float:
    """The 2-D cross product ``a.x * b.y - a.y * b.x`` (positive when ``b`` turns left of ``a``)."""
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def dot(a: Float, b: Float) -> Float:
    """``a.x * b.x + a.y * b.y``."""
    return a[..., 0] * b[..., 0] + a[..., 1] * b[..., 1]


def perp(a: Float) -> Float:
    """``a`` turned a quarter right: ``(a.y, -a.x)``."""
    return np.stack([a[..., 1], -a[..., 0]], axis=-1)
