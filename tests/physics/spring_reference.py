"""VRM's reference spring-bone update written plainly (one frame, one joint, one collider at a
time, scipy for the rotations), after the pseudocode of VRMC_springBone-1.0's README: the
independent reference the vectorized :mod:`armatura.physics.springs_step` is checked against.

The figure: a root ``base`` (animated translation ``root (T, 3)``), then a chain of joints
with identity rest rotations and rest ``offsets`` (the first the chain root's offset from
``base``), all links swinging; sphere colliders given by world centres ``(T, K, 3)``.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation


def from_to(a: np.ndarray, b: np.ndarray) -> Rotation:
    """The shortest-arc rotation taking direction ``a`` to ``b``."""
    a, b = a / np.linalg.norm(a), b / np.linalg.norm(b)
    axis = np.cross(a, b)
    s, c = np.linalg.norm(axis), float(np.dot(a, b))
    if s < 1e-15:
        return Rotation.identity()
    return Rotation.from_rotvec(axis / s * np.arctan2(s, c))


def vrm_chain(
    offsets: np.ndarray,
    root: np.ndarray,
    dt: float,
    *,
    stiffness: np.ndarray,
    drag: np.ndarray,
    gravity: np.ndarray,
    spheres: np.ndarray | None = None,
    radii: np.ndarray | None = None,
    hit_radius: float = 0.0,
    center: bool = False,
) -> tuple[np.ndarray, np.ndarray]:
    """Tails ``(T, N, 3)`` and local rotations ``(T, N, 4)`` of the ``N`` swinging joints."""
    frames, n = root.shape[0], offsets.shape[0] - 1
    tails = np.zeros((frames, n, 3))
    rots = np.zeros((frames, n, 4))
    current = np.zeros((n, 3))
    previous = np.zeros((n, 3))
    for k in range(frames):
        shift = root[k] if center else np.zeros(3)  # center space: the base's translation
        parent_rot = Rotation.identity()
        parent_pos = root[k].copy()
        for i in range(n):
            head = parent_pos + parent_rot.apply(offsets[i])
            axis = offsets[i + 1] / np.linalg.norm(offsets[i + 1])
            length = np.linalg.norm(offsets[i + 1])
            if k == 0:
                nxt = head + parent_rot.apply(offsets[i + 1])
            else:
                cur, prev = current[i] + shift, previous[i] + shift
                nxt = (
                    cur
                    + (cur - prev) * (1.0 - drag[i])
                    + dt * parent_rot.apply(axis) * stiffness[i]
                    + dt * gravity[i]
                )
                nxt = head + (nxt - head) / np.linalg.norm(nxt - head) * length
                for c in range(0 if spheres is None else spheres.shape[1]):
                    assert spheres is not None and radii is not None
                    delta = nxt - spheres[k, c]
                    distance = np.linalg.norm(delta) - radii[c] - hit_radius
                    if distance < 0.0:
                        nxt = nxt - delta / np.linalg.norm(delta) * distance
                        nxt = head + (nxt - head) / np.linalg.norm(nxt - head) * length
            previous[i] = current[i] if k else nxt - shift
            current[i] = nxt - shift
            to = parent_rot.inv().apply(nxt - head)
            local = from_to(axis, to)
            rots[k, i] = local.as_quat()
            tails[k, i] = nxt
            parent_rot = parent_rot * local
            parent_pos = head
    return tails, rots
