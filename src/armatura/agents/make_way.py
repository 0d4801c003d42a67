"""Making way: an agent standing at its goal steps aside for one that needs to pass.

ORCA is reciprocal only in avoiding collisions: an agent at rest (its preferred velocity zero)
moves only as much as it must not to be hit, so a walker whose way runs between two resting
agents closer than its body is wide stops in front of them and waits there for ever (agents
arriving into a tight row of goals, the last one boxed in by those already there). People
step aside. :func:`make_way_velocities` gives every resting agent that a walker is heading at,
within ``reach`` (centre to centre), a sideways preferred velocity away from the walker's line,
``speed`` at contact and fading to zero at ``reach``; once the walker has passed, the resting
agent's own goal draws it back.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike
from scipy.spatial import cKDTree

from armatura._checks import Float, as_float, positive
from armatura.errors import ValidationError

__all__ = ["make_way_velocities"]


def make_way_velocities(
    positions: ArrayLike,
    preferred: ArrayLike,
    resting: ArrayLike,
    *,
    reach: float = 1.0,
    speed: float = 0.5,
    walking: float = 0.1,
) -> Float:
    """``(N, 2)`` preferred velocities with resting agents stepping out of walkers' way.

    ``resting (N,)`` marks the agents that may step aside (for example those within a body's
    width of their goal); a walker is a non-resting agent whose preferred speed is over
    ``walking`` m/s. A resting agent ``i`` within ``reach`` m of a walker ``j`` and ahead of it
    (``(p_i - p_j) . d_j > 0``, ``d_j`` the walker's preferred direction) gains
    ``speed * (1 - |p_i - p_j| / reach)`` m/s across ``d_j``, away from the walker's line (to
    the walker's left when dead ahead); contributions of several walkers add. Every other
    agent keeps ``preferred`` exactly."""
    p = as_float(positions, "positions", (2,))
    n = len(p)
    pref = as_float(preferred, "preferred", (2,))
    rest = np.asarray(resting, dtype=bool)
    if p.shape != (n, 2) or pref.shape != (n, 2) or rest.shape != (n,):
        raise ValidationError(
            f"make_way_velocities: expected positions and preferred (N, 2) and resting (N,), "
            f"got {p.shape}, {pref.shape} and {rest.shape}"
        )
    positive(reach, "reach")
    positive(speed, "speed", zero=True)
    positive(walking, "walking", zero=True)
    out = pref.copy()
    pref_speed = np.linalg.norm(pref, axis=1)
    walker = ~rest & (pref_speed > walking)
    if n < 2 or not np.any(rest) or not np.any(walker) or speed == 0:
        return out
    pairs = cKDTree(p).query_pairs(reach, output_type="ndarray")
    if len(pairs) == 0:
        return out
    pairs = np.concatenate([pairs, pairs[:, ::-1]])
    i, j = pairs[:, 0], pairs[:, 1]
    keep = rest[i] & walker[j]
    i, j = i[keep], j[keep]
    heading = pref[j] / pref_speed[j, None]
    offset = p[i] - p[j]
    along = np.sum(offset * heading, axis=1)
    ahead = along > 0
    i, j, heading, offset, along = i[ahead], j[ahead], heading[ahead], offset[ahead], along[ahead]
    side = offset - along[:, None] * heading
    norm = np.linalg.norm(side, axis=1, keepdims=True)
    left = np.stack([-heading[:, 1], heading[:, 0]], axis=1)
    side = np.where(norm > 1e-9, side / np.where(norm > 1e-9, norm, 1.0), left)
    weight = speed * np.clip(1.0 - np.linalg.norm(offset, axis=1) / reach, 0.0, 1.0)
    np.add.at(out, i, weight[:, None] * side)
    return out
