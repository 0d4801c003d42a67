"""The VR avatar: a full body from a headset and two controllers (see docs/vr.md).

Conventions (meters, seconds, radians, +Y up, +Z forward, quaternions x, y, z, w) are in
docs/conventions.md.
"""

from armatura.vr.baseline import carried_first_pose
from armatura.vr.calibrate import (
    Body,
    calibrate_from_height,
    calibrate_from_pose,
    measure,
    scale_avatar,
)
from armatura.vr.evaluate import Evaluation, evaluate
from armatura.vr.filters import one_euro, one_euro_quat
from armatura.vr.live import LiveAvatar
from armatura.vr.locomotion import Footsteps, StepParams, plan_footsteps
from armatura.vr.rig import AvatarRig, Limb, rig_from_bone_map, rig_from_skeleton
from armatura.vr.simulate import DeviceOffsets, trace_from_motion
from armatura.vr.smoothing import Smoothing, smooth_trace
from armatura.vr.solver import AvatarPose, SolverParams, solve
from armatura.vr.trace import DEVICES, Trace, resample

__all__ = [
    "DEVICES",
    "AvatarPose",
    "AvatarRig",
    "Body",
    "DeviceOffsets",
    "Evaluation",
    "Footsteps",
    "Limb",
    "LiveAvatar",
    "Smoothing",
    "SolverParams",
    "StepParams",
    "Trace",
    "calibrate_from_height",
    "calibrate_from_pose",
    "carried_first_pose",
    "evaluate",
    "measure",
    "one_euro",
    "one_euro_quat",
    "plan_footsteps",
    "resample",
    "rig_from_bone_map",
    "rig_from_skeleton",
    "scale_avatar",
    "smooth_trace",
    "solve",
    "trace_from_motion",
]
