"""Keyframe animation: tracks, interpolation, clips, sampling and blending."""

from armatura.anim.blend import (
    additive_delta,
    apply_additive,
    blend,
    crossfade,
    joint_mask,
    mask_blend,
)
from armatura.anim.clip import Channel, ChannelPath, Clip
from armatura.anim.interp import EXTRAPOLATIONS, Extrapolation, evaluate, wrap_time
from armatura.anim.sample import sample, sample_weights
from armatura.anim.track import Interpolation, Track, locate

__all__ = [
    "EXTRAPOLATIONS",
    "Channel",
    "ChannelPath",
    "Clip",
    "Extrapolation",
    "Interpolation",
    "Track",
    "additive_delta",
    "apply_additive",
    "blend",
    "crossfade",
    "evaluate",
    "joint_mask",
    "locate",
    "mask_blend",
    "sample",
    "sample_weights",
    "wrap_time",
]
