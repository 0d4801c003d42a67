"""Skeletons (names, parents in depth-first order, rest pose) and forward kinematics."""

from armatura.skeleton.build import build
from armatura.skeleton.fk import (
    chain_to_model,
    joint_to_model,
    local_to_model,
    model_positions,
    model_rotations,
    model_to_local,
)
from armatura.skeleton.pose import Pose
from armatura.skeleton.skeleton import Skeleton, check_parents

__all__ = [
    "Pose",
    "Skeleton",
    "build",
    "chain_to_model",
    "check_parents",
    "joint_to_model",
    "local_to_model",
    "model_positions",
    "model_rotations",
    "model_to_local",
]
