"""The rest geometry of the procedural head: skin grid with lip and lid slits, mouth bag, eyes.

The skin is a latitude-longitude grid over a deformed ellipsoid (+Y up, facing +Z, the
character's left on +X), denser over the face, closed at the crown by a pole and at the neck
base (``y = 0``) by a flat cap. Features are smooth compactly supported displacements (Wendland
bumps ``(1 - r^2)^3``) of that ellipsoid: brow ridge, nose, cheeks, muzzle, chin, lips.

Openings follow grid rows, so their rims are grid vertices: along the mouth row and the eye row
the vertices between the two corners are duplicated; the originals bound the quads above (upper
lip, upper lid), the copies the quads below. The mouth slit is stitched to a mouth bag (lips
rolling in, teeth, a dark cavity, a tongue floor), so skin and bag form one surface whose only
openings are the two eye rims (:attr:`Rig.eye_loops`). Each eyeball is a separate closed UV
sphere around its joint centre with its pole on +Z (pupil, iris, white). The lids near each eye
are projected along Z onto a sphere a little larger than the eyeball, so they cover it.

Everything is pure numpy and deterministic; Python loops run over rows, rings and features only.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from armatura._checks import Float

Int = NDArray[np.int32]

REGIONS: tuple[str, ...] = (
    "skin",
    "lips",
    "eye_white",
    "iris",
    "pupil",
    "teeth",
    "mouth",
    "tongue",
)
PART_SKIN, PART_BAG, PART_EYE_LEFT, PART_EYE_RIGHT = 0, 1, 2, 3

# shape constants, meters
CENTRE_Y, TOP, BOTTOM = 0.145, 0.11, 0.12  # ellipsoid centre height, upper / lower half-heights
HALF_WIDTH, FRONT, BACK = 0.076, 0.096, 0.104
EYE_Y, EYE_X, EYE_HALF_WIDTH, EYE_RADIUS = 0.142, 0.031, 0.011, 0.0125
LID_RADIUS = EYE_RADIUS + 0.0025
MOUTH_Y, MOUTH_HALF_WIDTH, NOSE_Y, CHIN_Y = 0.08, 0.0215, 0.106, 0.05
NECK_X, NECK_Z, NECK_CENTRE_Z = 0.036, 0.041, -0.012
HEAD_END = 0.8 * np.pi  # last latitude of the skull; the neck follows


@dataclass(frozen=True, slots=True)
class Rig:
    """Rest mesh plus the per-vertex labels the morph targets are built from."""

    positions: Float  # (V, 3)
    indices: Int  # (F, 3)
    part: NDArray[np.int8]  # PART_*
    region: NDArray[np.int8]  # index into REGIONS
    mouth_side: NDArray[np.int8]  # +1 above the mouth slit (upper lip side), -1 below, 0 corners
    eye_side: NDArray[np.int8]  # the same for the eye row
    bag_ring: NDArray[np.int8]  # ring of the mouth bag (0 = rim on the skin), -1 elsewhere
    mouth_loop: Int  # (K,) rim of the mouth, closed loop
    eye_loops: Int  # (2, L) rims of the left and right eye openings
    eye_centres: Float  # (2, 3) left (+X), right


def bump(points: Float, centre: Float | tuple[float, ...], radii: tuple[float, ...]) -> Float:
    """Wendland falloff ``(1 - r^2)^3`` of the ellipsoidal distance ``r``; 0 outside, C^2."""
    d = (points[..., : len(radii)] - np.asarray(centre)) / np.asarray(radii)
    r2 = np.einsum("...i,...i->...", d, d)
    return np.clip(1.0 - r2, 0.0, None) ** 3


def smoothstep(x: Float, lo: float | Float, hi: float | Float) -> Float:
    t = np.clip((x - lo) / (hi - lo), 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)


def _warp(n: int, lo: float, hi: float, centre: float, width: float, gain: float) -> Float:
    """``n + 1`` values from ``lo`` to ``hi``, denser (by ``1 + gain``) near ``centre``."""
    t = np.linspace(lo, hi, 4097)
    density = 1.0 + gain * np.exp(-(((t - centre) / width) ** 2))
    cdf = np.concatenate([[0.0], np.cumsum(0.5 * (density[1:] + density[:-1]) * np.diff(t))])
    return np.interp(np.linspace(0.0, cdf[-1], n + 1), cdf, t)


def _ellipsoid(theta: Float, phi: Float) -> Float:
    """The skull before features: ``(..., 3)`` for latitude ``theta`` from the crown."""
    s, c = np.sin(theta), np.cos(theta)
    y = CENTRE_Y + np.where(c > 0.0, TOP, BOTTOM) * c
    depth = np.where(np.cos(phi) > 0.0, FRONT, BACK)
    taper = 1.0 - 0.24 * smoothstep(CENTRE_Y - y, 0.0, 0.09)  # narrower jaw
    return np.stack([HALF_WIDTH * s * np.sin(phi) * taper, y, depth * s * np.cos(phi)], axis=-1)


def _features(p: Float) -> Float:
    """Forward (Z) relief of the face, from its position on the ellipsoid."""
    front = smoothstep(p[..., 2], 0.0, 0.05)
    x, mx = p[..., :2], np.abs(p[..., :1])
    ax = np.concatenate([mx, p[..., 1:2]], axis=-1)  # mirror-symmetric features
    dz = (
        0.010 * bump(x, (0.0, MOUTH_Y + 0.004), (0.05, 0.045))  # muzzle
        + 0.014 * bump(x, (0.0, CHIN_Y), (0.028, 0.022))  # chin
        + 0.020 * bump(x, (0.0, NOSE_Y), (0.013, 0.016))  # nose tip
        + 0.011 * bump(x, (0.0, 0.5 * (EYE_Y + NOSE_Y)), (0.009, 0.034))  # bridge
        + 0.005 * bump(ax, (0.012, NOSE_Y - 0.006), (0.009, 0.008))  # nostril wings
        + 0.006 * bump(ax, (EYE_X, EYE_Y + 0.019), (0.026, 0.011))  # brow ridge
        + 0.004 * bump(ax, (0.045, MOUTH_Y + 0.025), (0.025, 0.025))  # cheeks
        - 0.002 * bump(ax, (EYE_X, EYE_Y), (0.022, 0.017))  # eye sockets
        + 0.008 * bump(ax, (0.045, EYE_Y), (0.022, 0.022))  # flatter temples
    )
    return dz * front


def _eyeball(centre: Float, rings: int, columns: int) -> tuple[Float, Int, NDArray[np.int8]]:
    """A UV sphere with its poles on +Z (front, pupil) and -Z; rings are denser at the front."""
    polar = np.concatenate([np.array([0.17, 0.3, 0.43]), np.linspace(0.58, np.pi, rings)[:-1]])
    az = np.linspace(0.0, 2.0 * np.pi, columns, endpoint=False)
    pa, aa = np.meshgrid(polar, az, indexing="ij")
    ring = np.stack([np.sin(pa) * np.cos(aa), np.sin(pa) * np.sin(aa), np.cos(pa)], axis=-1)
    unit = np.concatenate([[[0.0, 0.0, 1.0]], ring.reshape(-1, 3), [[0.0, 0.0, -1.0]]])
    n = len(polar)
    ids = 1 + np.arange(n * columns).reshape(n, columns)
    nxt = np.roll(ids, -1, axis=1)
    faces = [np.stack([np.zeros(columns, int), ids[0], nxt[0]], axis=1)]
    for r in range(n - 1):
        faces.append(np.stack([ids[r], ids[r + 1], nxt[r + 1]], axis=1))
        faces.append(np.stack([ids[r], nxt[r + 1], nxt[r]], axis=1))
    back = len(unit) - 1
    faces.append(np.stack([np.full(columns, back), nxt[-1], ids[-1]], axis=1))
    angle = np.arccos(np.clip(unit[:, 2], -1.0, 1.0))
    region = np.where(angle < 0.2, 4, np.where(angle < 0.45, 3, 2)).astype(np.int8)
    return centre + EYE_RADIUS * unit, np.concatenate(faces).astype(np.int32), region


def build_rig(resolution: int) -> Rig:
    """The rest head with ``resolution`` grid columns around (even, >= 32)."""
    cols = resolution
    half = cols // 2
    phi_half = _warp(half, 0.0, np.pi, 0.0, 0.55, 4.0)
    phi = np.concatenate([-phi_half[::-1][:-1], phi_half[:-1]])  # (cols,), phi[half] = 0
    theta = _warp(int(0.6 * resolution), 0.0, HEAD_END, 0.58 * np.pi, 0.22, 2.5)[1:]
    t_grid, p_grid = np.meshgrid(theta, phi, indexing="ij")
    grid = _ellipsoid(t_grid, p_grid)  # (R, C, 3)
    neck_y = np.linspace(grid[-1, :, 1].min() - 0.012, 0.0, 4)
    neck = np.stack(
        [
            np.broadcast_to(NECK_X * np.sin(phi), (4, cols)),
            np.broadcast_to(neck_y[:, None], (4, cols)),
            np.broadcast_to(NECK_CENTRE_Z + NECK_Z * np.cos(phi), (4, cols)),
        ],
        axis=-1,
    )
    grid = np.concatenate([grid, neck])
    grid[..., 2] += _features(grid)
    rows = grid.shape[0]

    def row_near(y: float) -> int:
        return int(np.argmin(np.abs(grid[:, half, 1] - y)))

    i_mouth, i_eye = row_near(MOUTH_Y), row_near(EYE_Y)
    xm, xe = grid[i_mouth, :, 0], grid[i_eye, :, 0]
    front_m = np.cos(phi) > 0.0
    mouth_cols = np.flatnonzero(front_m & (np.abs(xm) <= MOUTH_HALF_WIDTH))
    eye_cols_left = np.flatnonzero(front_m & (np.abs(xe - EYE_X) <= EYE_HALF_WIDTH))
    eye_cols = [eye_cols_left, (cols - eye_cols_left[::-1]) % cols]  # right: mirrored columns

    # vertex ids: `above[i, j]` is used by quads above row i, `below[i, j]` by quads below
    n_grid = rows * cols
    above = np.arange(n_grid).reshape(rows, cols)
    below = above.copy()
    extra: list[Float] = []
    mouth_side = np.zeros(n_grid, np.int8)
    eye_side = np.zeros(n_grid, np.int8)
    row_of = np.repeat(np.arange(rows), cols)
    mouth_side[row_of < i_mouth], mouth_side[row_of > i_mouth] = 1, -1
    eye_side[row_of < i_eye], eye_side[row_of > i_eye] = 1, -1
    slits = [(i_mouth, mouth_cols), (i_eye, eye_cols[0]), (i_eye, eye_cols[1])]
    loops: list[Int] = []
    count = n_grid
    for row, cs in slits:
        inner = cs[1:-1]
        below[row, inner] = count + np.arange(len(inner))
        extra.append(grid[row, inner])
        count += len(inner)
        loops.append(np.concatenate([above[row, cs], below[row, inner[::-1]]]).astype(np.int32))
    positions = np.concatenate([grid.reshape(-1, 3), *extra])
    dup = positions.shape[0] - n_grid
    mouth_side = np.concatenate([mouth_side, np.zeros(dup, np.int8)])
    eye_side = np.concatenate([eye_side, np.zeros(dup, np.int8)])
    for k, (row, cs) in enumerate(slits):
        side = mouth_side if k == 0 else eye_side
        side[above[row, cs[1:-1]]], side[below[row, cs[1:-1]]] = 1, -1

    faces = [np.stack([np.full(cols, -1), above[0], np.roll(above[0], -1)], axis=1)]  # crown
    for i in range(rows - 1):
        a, b = below[i], above[i + 1]
        faces.append(np.stack([a, b, np.roll(b, -1)], axis=1))
        faces.append(np.stack([a, np.roll(b, -1), np.roll(a, -1)], axis=1))
    faces.append(np.stack([np.full(cols, -2), np.roll(below[-1], -1), below[-1]], axis=1))
    crown = np.array([[0.0, CENTRE_Y + TOP, 0.0]])
    base = np.array([[0.0, 0.0, NECK_CENTRE_Z]])
    n_skin = positions.shape[0] + 2
    positions = np.concatenate([positions, crown, base])
    skin_faces = np.concatenate(faces)
    skin_faces[skin_faces == -1], skin_faces[skin_faces == -2] = n_skin - 2, n_skin - 1
    mouth_side = np.concatenate([mouth_side, [1, -1]]).astype(np.int8)
    eye_side = np.concatenate([eye_side, [1, -1]]).astype(np.int8)

    positions = _rest_shape(positions, mouth_side, eye_side, loops)
    eye_centres = _eye_centres(positions, loops)
    positions = _lids(positions, eye_centres)

    bag_pos, bag_faces, bag_ring, bag_side, bag_region = _mouth_bag(positions, loops[0])
    part = [np.full(n_skin, PART_SKIN), np.full(len(bag_pos), PART_BAG)]
    region = [_skin_region(positions), bag_region]
    all_pos, all_faces = [positions, bag_pos], [skin_faces, bag_faces]
    for k in (0, 1):
        e_pos, e_faces, e_region = _eyeball(eye_centres[k], 12, 18)
        all_faces.append(e_faces + sum(len(p) for p in all_pos))
        all_pos.append(e_pos)
        part.append(np.full(len(e_pos), PART_EYE_LEFT + k))
        region.append(e_region)
    n_rest = sum(len(p) for p in all_pos) - n_skin - len(bag_pos)
    pad = np.zeros(n_rest, np.int8)
    return Rig(
        positions=np.concatenate(all_pos),
        indices=np.concatenate(all_faces).astype(np.int32),
        part=np.concatenate(part).astype(np.int8),
        region=np.concatenate(region).astype(np.int8),
        mouth_side=np.concatenate([mouth_side, bag_side, pad]),
        eye_side=np.concatenate([eye_side, np.zeros(len(bag_pos), np.int8), pad]),
        bag_ring=np.concatenate(
            [np.full(n_skin, -1, np.int8), bag_ring, np.full(n_rest, -1, np.int8)]
        ),
        mouth_loop=loops[0],
        eye_loops=np.stack(loops[1:]),
        eye_centres=eye_centres,
    )


def _rim_profile(x: Float, lo: float, hi: float) -> Float:
    """``sin(pi u)^0.8`` across a rim from corner ``lo`` to corner ``hi``; 0 outside."""
    u = np.clip((x - lo) / (hi - lo), 0.0, 1.0)
    return np.sin(np.pi * u) ** 0.8


def _rest_shape(p: Float, mouth_side: Float, eye_side: Float, loops: list[Int]) -> Float:
    """Open the eye slits into almonds, part the lips a little, add lip volume."""
    p = p.copy()
    x, y = p[:, 0], p[:, 1]
    m_lo, m_hi = p[loops[0][0], 0], p[loops[0][len(loops[0]) // 2], 0]
    prof = _rim_profile(x, min(m_lo, m_hi), max(m_lo, m_hi))
    near = np.exp(-(((y - MOUTH_Y) / 0.006) ** 2)) * (p[:, 2] > 0.0)
    p[:, 1] += 0.0011 * mouth_side * prof * near
    lips = near * np.clip(1.0 - (x / MOUTH_HALF_WIDTH) ** 2, 0.0, None)
    p[:, 2] += 0.0035 * lips
    for k, sign in ((1, 1.0), (2, -1.0)):
        rim_x = p[loops[k], 0]
        prof = _rim_profile(x, rim_x.min(), rim_x.max())
        near = np.exp(-(((y - EYE_Y) / 0.009) ** 2)) * (sign * x > 0.0) * (p[:, 2] > 0.0)
        lift = np.where(eye_side > 0, 0.0048, 0.0036)
        p[:, 1] += eye_side * lift * prof * near
    return p


def _eye_centres(p: Float, loops: list[Int]) -> Float:
    """Eyeball centres: at the rim's height, half a radius behind the skin of the socket."""
    out = np.empty((2, 3))
    for k in (0, 1):
        rim = p[loops[1 + k]]
        out[k] = [rim[0, 0] + rim[len(rim) // 2, 0], 0.0, 0.0]
        out[k, 0] *= 0.5
        out[k, 1] = rim[0, 1]
        out[k, 2] = rim[:, 2].mean() - 0.62 * EYE_RADIUS
    return out


def _lids(p: Float, centres: Float) -> Float:
    """Push the skin around each eye radially out of the lid sphere: its distance from the eye
    centre becomes a smooth maximum of itself and the lid radius, so no lid enters the eyeball."""
    out = p.copy()
    k = 0.0015
    for c in centres:  # both from the same input: mirror-symmetric
        rel = p - c
        d = np.sqrt(np.einsum("ij,ij->i", rel, rel))
        target = 0.5 * (d + LID_RADIUS + np.sqrt((d - LID_RADIUS) ** 2 + k * k)) - 0.5 * k
        near = (1.0 - smoothstep(d, 2.0 * LID_RADIUS, 3.0 * LID_RADIUS))[:, None]
        out += near * rel * (target / np.maximum(d, 1e-12) - 1.0)[:, None]
    return out


def _skin_region(p: Float) -> NDArray[np.int8]:
    lips = (np.abs(p[:, 1] - MOUTH_Y) < 0.0055 * (1.0 - (p[:, 0] / MOUTH_HALF_WIDTH) ** 2)) & (
        p[:, 2] > 0.0
    )
    return np.where(lips, 1, 0).astype(np.int8)


def _mouth_bag(
    p: Float, loop: Int
) -> tuple[Float, Int, NDArray[np.int8], NDArray[np.int8], NDArray[np.int8]]:
    """Rings behind the mouth rim, each a copy of the rim pushed back and opened, then a cap."""
    rim = p[loop]
    n = len(rim)
    k_half = n // 2
    side = np.zeros(n, np.int8)
    side[1:k_half], side[k_half + 1 :] = 1, -1  # rim order: corner, upper..., corner, lower...
    # (depth, vertical opening, narrowing, region upper, region lower) per ring
    spec = [
        (0.004, 0.002, 0.9, 1, 1),
        (0.008, 0.004, 0.85, 5, 5),
        (0.013, 0.005, 0.8, 5, 5),
        (0.022, 0.009, 0.75, 6, 7),
        (0.034, 0.006, 0.55, 6, 7),
    ]
    rings, regions = [], []
    for depth, openness, narrow, up, low in spec:
        ring = rim.copy()
        ring[:, 0] *= narrow
        ring[:, 1] = MOUTH_Y + side * openness * np.sqrt(
            np.clip(1 - (rim[:, 0] / 0.025) ** 2, 0, 1)
        )
        ring[:, 2] = rim[:, 2] - depth
        rings.append(ring)
        regions.append(np.where(side > 0, up, np.where(side < 0, low, 6)))
    centre = np.array([[0.0, MOUTH_Y - 0.002, rim[:, 2].max() - 0.04]])
    pos = np.concatenate([*rings, centre])
    ids = np.concatenate([loop[None], len(p) + np.arange(len(spec) * n).reshape(len(spec), n)])
    faces = []
    for r in range(len(spec)):
        a, b = ids[r], ids[r + 1]
        faces.append(np.stack([a, np.roll(b, -1), np.roll(a, -1)], axis=1))
        faces.append(np.stack([a, b, np.roll(b, -1)], axis=1))
    cap = len(p) + len(pos) - 1
    faces.append(np.stack([ids[-1], np.full(n, cap), np.roll(ids[-1], -1)], axis=1))
    faces_arr = np.concatenate(faces)  # global ids: the rim's, then len(p) + local
    ring_label = np.concatenate([np.repeat(np.arange(1, len(spec) + 1), n), [len(spec) + 1]])
    bag_side = np.concatenate([np.tile(side, len(spec)), [0]]).astype(np.int8)
    region = np.concatenate([*regions, [6]]).astype(np.int8)
    return pos, faces_arr.astype(np.int32), ring_label.astype(np.int8), bag_side, region
