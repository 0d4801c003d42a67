"""Move the motion a joint's ancestors carry onto the joint itself.

A skinned character exported by Blender, Maya or a converter often has joints above its hips:
the armature node (Blender's ``Armature`` / Rigify's ``metarig``), a ``root`` bone (Unreal) or
a scale node (Mixamo's 0.01). A solver that writes model-space motion may put the travel on the
skeleton's root; game engines (Unity's humanoid, Unreal's retargeter) read root motion from the
hips and expect the nodes above it to stay as the file has them.

:func:`carry_motion_to` gives the same model-space motion of ``joint``'s subtree with every
ancestor of ``joint`` at its rest local transform: ``joint``'s local transform becomes
``inverse(rest model of its parent) @ its model transform``. The other joints keep their local
transforms as given, so a mesh node hung from the armature node (a face, a prop that is not
skinned) no longer rides along with the travel.
"""

from __future__ import annotations

import numpy as np

from armatura.errors import ValidationError
from armatura.math import transform
from armatura.skeleton.fk import local_to_model
from armatura.skeleton.pose import Pose
from armatura.skeleton.skeleton import Skeleton

__all__ = ["carry_motion_to"]


def carry_motion_to(skeleton: Skeleton, pose: Pose, joint: int | str) -> Pose:
    """``pose`` (``(..., J, .)``) with ``joint``'s ancestors at rest and ``joint`` carrying
    what they carried (see the module docstring); a root ``joint`` returns ``pose``."""
    if not isinstance(skeleton, Skeleton):
        raise ValidationError(f"skeleton: expected a Skeleton, got {type(skeleton).__name__}")
    if not isinstance(pose, Pose):
        raise ValidationError(f"pose: expected a Pose, got {type(pose).__name__}")
    j = skeleton.resolve(joint)
    above = skeleton.ancestors(j)
    if not above:
        return pose
    model = local_to_model(skeleton, pose)[..., j, :, :]
    translation = pose.translation.copy()
    rotation = pose.rotation.copy()
    scale = pose.scale.copy()
    rest = skeleton.rest
    above_index = np.asarray(above, dtype=np.intp)
    translation[..., above_index, :] = rest.translation[above_index]
    rotation[..., above_index, :] = rest.rotation[above_index]
    scale[..., above_index, :] = rest.scale[above_index]
    parent_rest = local_to_model(skeleton)[int(skeleton.parents[j])]
    t, r, s = transform.to_trs(np.matmul(transform.inverse(parent_rest), model))
    translation[..., j, :], rotation[..., j, :], scale[..., j, :] = t, r, s
    return Pose(translation, rotation, scale)
