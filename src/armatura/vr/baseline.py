"""The naive baseline a three-point solver must beat: the first pose, carried by the head.

A solver that knew nothing but where the head is would hold one pose and carry it along.
:func:`carried_first_pose` takes the capture's first frame and translates the whole pose,
rigidly and without turning it, so that its head joint sits where the captured head is at every
frame: ``out[t] = truth[0]`` with every joint's position moved by ``head(t) - head(0)``. Its
head is exact; every other joint is off by how far the body moved relative to the head since
the first frame (arms swinging, legs stepping, the trunk bending or turning).

:func:`armatura.vr.evaluate.evaluate` scores it beside the solve, so each figure of the solve
reads against what standing still under the head would give.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from armatura._checks import Float, as_float
from armatura.errors import ValidationError

__all__ = ["carried_first_pose"]


def carried_first_pose(truth_model: ArrayLike, head_joint: int) -> Float:
    """The capture's first pose carried by its head: ``truth_model (T, J, 4, 4)`` model-space
    joint matrices (meters) to ``(T, J, 4, 4)``, each frame the first frame's matrices with
    their translations moved by ``truth_model[t, head_joint]``'s position minus
    ``truth_model[0, head_joint]``'s (rotations kept as in the first frame)."""
    truth = as_float(truth_model, "truth_model", (4, 4))
    if truth.ndim != 4 or truth.shape[0] == 0 or truth.shape[1] == 0:
        raise ValidationError(
            f"truth_model: expected shape (T, J, 4, 4) with T, J >= 1, got {truth.shape}"
        )
    if isinstance(head_joint, bool) or not isinstance(head_joint, (int, np.integer)):
        raise ValidationError(
            f"head_joint: expected a joint index, got {type(head_joint).__name__}"
        )
    joints = truth.shape[1]
    if not 0 <= int(head_joint) < joints:
        raise ValidationError(
            f"head_joint: expected a joint index in 0..{joints - 1}, got {head_joint}"
        )
    head = truth[:, int(head_joint), :3, 3]  # (T, 3)
    out = np.repeat(truth[:1], truth.shape[0], axis=0)
    out[:, :, :3, 3] += (head - head[0])[:, None, :]
    return out
