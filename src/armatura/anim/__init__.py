"""Keyframe animation: tracks, interpolation, clips and sampling."""

from armatura.anim.clip import Channel, Clip, Path
from armatura.anim.interp import EXTRAPOLATIONS, Extrapolation, evaluate, wrap_time
from armatura.anim.sample import sample, sample_weights
from armatura.anim.track import Interpolation, Track, locate

__all__ = [
    "EXTRAPOLATIONS",
    "Channel",
    "Clip",
    "Extrapolation",
    "Interpolation",
    "Path",
    "Track",
    "evaluate",
    "locate",
    "sample",
    "sample_weights",
    "wrap_time",
]
