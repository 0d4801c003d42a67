"""A skeleton and its clip as a :class:`~armatura.scene.model.Asset` for the glTF writer.

:func:`motion_to_asset` is how BVH takes, generated gaits, blends and solved avatars become a
scene: node ``j`` is joint ``j``; with ``body`` a last root node ``body`` carries a generated
skinned capsule body (:mod:`armatura.scene.body`) on a skin of every joint.
"""

from __future__ import annotations

import numpy as np

from armatura._checks import positive
from armatura.anim.clip import Channel, Clip
from armatura.anim.track import Track
from armatura.scene.body import body_mesh, body_skin
from armatura.scene.model import Asset, Mesh
from armatura.skeleton.pose import Pose
from armatura.skeleton.skeleton import Skeleton

__all__ = ["motion_to_asset", "scale_motion"]


def motion_to_asset(
    skeleton: Skeleton, clip: Clip, *, scale: float = 1.0, body: bool = True
) -> Asset:
    """A skeleton and its clip (BVH, generated gait, blends) as an Asset for the glTF writer,
    lengths times ``scale``; with ``body`` a last root node carries a skinned capsule body."""
    skeleton, clip = scale_motion(skeleton, clip, positive(scale, "scale"))
    count = len(skeleton)
    nodes = np.arange(count, dtype=np.int32)
    if not body:
        return Asset(clip.name, skeleton, nodes, clips=(clip,) if clip.channels else ())
    name = "body"
    while name in skeleton.names:
        name += "_"
    rest = skeleton.rest
    full = Skeleton(
        (*skeleton.names, name),
        np.append(skeleton.parents, -1).astype(np.int32),
        Pose(
            np.concatenate([rest.translation, np.zeros((1, 3))]),
            np.concatenate([rest.rotation, [[0.0, 0.0, 0.0, 1.0]]]),
            np.concatenate([rest.scale, np.ones((1, 3))]),
        ),
    )
    mesh = Mesh(name, (body_mesh(skeleton),))
    roots = tuple(int(r) for r in np.flatnonzero(full.parents < 0))
    return Asset(
        clip.name,
        full,
        np.arange(count + 1, dtype=np.int32),
        meshes=(mesh,),
        skins=(body_skin(skeleton, nodes, name),),
        node_mesh=(None,) * count + (0,),
        node_skin=(None,) * count + (0,),
        clips=(clip,) if clip.channels else (),
        scenes=(roots,),
        scene=0,
    )


def scale_motion(skeleton: Skeleton, clip: Clip, scale: float) -> tuple[Skeleton, Clip]:
    """``skeleton`` and ``clip`` with every length (rest offsets, translation keys) times
    ``scale``; rotations and scale keys unchanged."""
    rest = skeleton.rest
    pose = Pose(rest.translation * scale, rest.rotation, rest.scale)
    channels = tuple(
        Channel(c.target, c.path, Track(c.track.times, c.track.values * scale))
        if c.path == "translation"
        else c
        for c in clip.channels
    )
    return Skeleton(skeleton.names, skeleton.parents, pose), Clip(clip.name, channels)
