"""Procedural motion: a parametric walk / run generator, emotional style transforms and the
foot-skating measure.

Conventions: ``docs/conventions.md``; usage: ``docs/gait.md``. This layer sits above
:mod:`armatura.anim` and :mod:`armatura.ik` (the gait solves its legs with two-bone IK).
"""

from armatura.motion.gait import GaitParams, generate_gait, heel_point
from armatura.motion.humanoid import humanoid_skeleton
from armatura.motion.skating import clip_foot_skating, foot_skating, toe_joints
from armatura.motion.style import (
    EMOTIONS,
    Emotion,
    apply_style,
    blend_emotions,
    styled_gait_params,
)

__all__ = [
    "EMOTIONS",
    "Emotion",
    "GaitParams",
    "apply_style",
    "blend_emotions",
    "clip_foot_skating",
    "foot_skating",
    "generate_gait",
    "heel_point",
    "humanoid_skeleton",
    "styled_gait_params",
    "toe_joints",
]
