"""Independent references for the skinning tests: naive per-vertex loops, a dual-quaternion
algebra written from the paper (quaternions via scipy), and random rigs."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

Float = NDArray[np.float64]


def random_affine(rng: np.random.Generator, shape: tuple[int, ...], *, rigid: bool) -> Float:
    """Random 4x4 matrices ``(*shape, 4, 4)``: rotation (times a random well-conditioned
    linear map unless ``rigid``) and translation."""
    count = int(np.prod(shape))
    m = np.zeros((count, 4, 4))
    rot = Rotation.random(count, random_state=int(rng.integers(1 << 31))).as_matrix()
    if not rigid:
        stretch = np.eye(3) + 0.3 * rng.uniform(-1, 1, (count, 3, 3))
        rot = rot @ stretch
    m[:, :3, :3] = rot
    m[:, :3, 3] = rng.normal(size=(count, 3))
    m[:, 3, 3] = 1.0
    return m.reshape(*shape, 4, 4)


def random_influences(
    rng: np.random.Generator, vertices: int, slots: int, joints: int
) -> tuple[NDArray[np.int32], Float]:
    """Random joints and weights summing to 1 (some slots zero)."""
    j = rng.integers(0, joints, (vertices, slots)).astype(np.int32)
    w = rng.uniform(0, 1, (vertices, slots)) * (rng.uniform(size=(vertices, slots)) < 0.8)
    w[:, 0] += 0.1
    return j, w / w.sum(axis=1, keepdims=True)


def naive_lbs(positions: Float, joints: Float, weights: Float, palette: Float) -> Float:
    """One vertex at a time: ``(sum_i w_i M_i) @ (p, 1)``, for one palette ``(J, 4, 4)``."""
    out = np.zeros_like(positions)
    for v in range(positions.shape[0]):
        blended = np.zeros((4, 4))
        for i in range(joints.shape[1]):
            blended += weights[v, i] * palette[joints[v, i]]
        out[v] = (blended @ np.append(positions[v], 1.0))[:3]
    return out


def naive_lbs_normals(normals: Float, joints: Float, weights: Float, palette: Float) -> Float:
    """One vertex at a time: ``normalize(inv(A).T @ n)`` with ``A`` the blended 3x3."""
    out = np.zeros_like(normals)
    for v in range(normals.shape[0]):
        blended = sum(weights[v, i] * palette[joints[v, i], :3, :3] for i in range(joints.shape[1]))
        n = np.linalg.inv(blended).T @ normals[v]
        out[v] = n / np.linalg.norm(n)
    return out


# --- dual quaternions as (real, dual) pairs of (w, x, y, z) quaternions, written from the paper


def qmul(a: Float, b: Float) -> Float:
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return np.array(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ]
    )


def qconj(a: Float) -> Float:
    return np.array([a[0], -a[1], -a[2], -a[3]])


def dq_from_matrix(m: Float) -> tuple[Float, Float]:
    x, y, z, w = Rotation.from_matrix(m[:3, :3]).as_quat()
    real = np.array([w, x, y, z])
    dual = 0.5 * qmul(np.array([0.0, *m[:3, 3]]), real)
    return real, dual


def dq_transform(real: Float, dual: Float, p: Float) -> Float:
    """The sandwich ``q (1 + eps p) conj*(q)`` of a unit dual quaternion, read off."""
    rotated = qmul(qmul(real, np.array([0.0, *p])), qconj(real))[1:]
    translation = 2.0 * qmul(dual, qconj(real))[1:]
    return rotated + translation


def naive_dqs(positions: Float, joints: Float, weights: Float, palette: Float) -> Float:
    """One vertex at a time: blend in the hemisphere of the heaviest influence, normalize."""
    out = np.zeros_like(positions)
    dqs = [dq_from_matrix(m) for m in palette]
    for v in range(positions.shape[0]):
        pivot = dqs[joints[v, int(np.argmax(weights[v]))]][0]
        real, dual = np.zeros(4), np.zeros(4)
        for i in range(joints.shape[1]):
            r, d = dqs[joints[v, i]]
            sign = -1.0 if r @ pivot < 0 else 1.0
            real += sign * weights[v, i] * r
            dual += sign * weights[v, i] * d
        length = np.linalg.norm(real)
        real, dual = real / length, dual / length
        dual = dual - real * (real @ dual)  # the unit dual quaternion nearest the blend
        out[v] = dq_transform(real, dual, positions[v])
    return out


def cylinder(
    length: float = 2.0, radius: float = 0.5, rings: int = 21, sides: int = 16
) -> tuple[Float, Float]:
    """Vertices of a cylinder along +X from 0 to ``length`` and their x coordinates."""
    x = np.repeat(np.linspace(0.0, length, rings), sides)
    angle = np.tile(np.linspace(0.0, 2 * np.pi, sides, endpoint=False), rings)
    return np.stack([x, radius * np.cos(angle), radius * np.sin(angle)], axis=-1), x
