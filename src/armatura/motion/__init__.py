"""Procedural motion: a parametric walk / run generator and emotional style transforms.

Conventions: ``docs/conventions.md``; usage: ``docs/gait.md``. This layer sits above
:mod:`armatura.anim` and :mod:`armatura.ik` (the gait solves its legs with two-bone IK).
"""

from armatura.motion.gait import GaitParams, generate_gait
from armatura.motion.humanoid import humanoid_skeleton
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
    "generate_gait",
    "humanoid_skeleton",
    "styled_gait_params",
]
