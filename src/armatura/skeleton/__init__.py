"""Skeletons (names, parents in depth-first order, rest pose) and forward kinematics."""

from armatura.skeleton.build import build
from armatura.skeleton.fk import local_to_model, model_positions, model_to_local
from armatura.skeleton.pose import Pose
from armatura.skeleton.skeleton import Skeleton, check_parents

__all__ = [
    "Pose",
    "Skeleton",
    "build",
    "check_parents",
    "local_to_model",
    "model_positions",
    "model_to_local",
]
