"""Drive a mesh's own morph targets by name from :class:`~armatura.face.tracks.FaceTracks`.

Faces made by different tools spell the same shape differently: ``viseme_aa`` (Meta, Ready
Player Me), ``aa``, ``V_aa``; ``jawOpen``, ``JawOpen``, ``jaw_open``, ``blendShape1.jawOpen``
(Maya), ``Face.jawOpen``. :func:`target_key` reduces a name to a comparable key (namespace
prefix dropped, case and separators ignored), and :func:`bind` matches each channel of the
tracks to the targets by key:

1. a channel whose key equals a target's key drives that target (visemes also match under their
   ``viseme_`` prefix, and Meta's ``ih oh ou`` under Ready Player Me's ``I O U``);
2. a viseme channel with no target of its own, on a face that has ARKit targets, is spelled out
   as ARKit weights (:func:`armatura.face.visemes.arkit_pose`) and added into those;
3. anything left is reported in :attr:`Binding.unbound`.

The result is a ``(T, M)`` weight matrix over the mesh's targets, clamped to [0, 1].
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from armatura._checks import Float
from armatura.errors import ValidationError
from armatura.face.arkit import ARKIT_BLENDSHAPES
from armatura.face.tracks import FaceTracks
from armatura.face.visemes import SET_NAMES, VISEME_SETS, VisemeSet, arkit_pose

__all__ = ["Binding", "bind", "target_key"]

_SEPARATORS = re.compile(r"[\s_\-.]+")
_RPM = {"ih": "I", "oh": "O", "ou": "U"}  # Ready Player Me spells three Oculus visemes so
_ARKIT_KEYS = {n.lower(): n for n in ARKIT_BLENDSHAPES}


def target_key(name: str) -> str:
    """``"blendShape1.Jaw_Open"`` -> ``"jawopen"``: namespace dropped, case and separators
    ignored."""
    text = str(name)
    for sep in (".", ":", "|"):
        if sep in text:
            text = text.rsplit(sep, 1)[1]
    return _SEPARATORS.sub("", text).lower()


def _viseme_keys(viseme: str) -> list[str]:
    keys = [f"viseme{viseme}".lower(), f"v{viseme}".lower()]
    if viseme in _RPM:
        keys.append(f"viseme{_RPM[viseme]}".lower())
    return keys


@dataclass(frozen=True, slots=True)
class Binding:
    """``weights (T, M)`` over the mesh's targets; which channel drove which target, spelled
    out as ARKit, or found nothing."""

    weights: Float
    bound: tuple[tuple[str, str], ...]
    expanded: tuple[str, ...]
    unbound: tuple[str, ...]


def bind(
    tracks: FaceTracks,
    target_names: Sequence[str],
    *,
    viseme_set: VisemeSet = "oculus",
) -> Binding:
    """Match ``tracks``' channels to ``target_names`` (see the module docstring)."""
    if viseme_set not in SET_NAMES:
        raise ValidationError(
            f"viseme_set: expected one of {', '.join(SET_NAMES)}, got {viseme_set!r}"
        )
    names = [str(n) for n in target_names]
    keys: dict[str, int] = {}
    for m, name in enumerate(names):
        keys.setdefault(target_key(name), m)
    arkit_targets = {
        _ARKIT_KEYS[k]: m for k, m in keys.items() if k in _ARKIT_KEYS
    }  # ARKit name -> target
    visemes = set(VISEME_SETS[viseme_set])
    out = np.zeros((tracks.times.size, len(names)))
    bound: list[tuple[str, str]] = []
    expanded: list[str] = []
    unbound: list[str] = []
    for c, channel in enumerate(tracks.names):
        candidates = [target_key(channel)]
        if channel in visemes:
            candidates = [*_viseme_keys(channel), *candidates]
        hit = next((keys[k] for k in candidates if k in keys), None)
        if hit is not None:
            out[:, hit] += tracks.weights[:, c]
            bound.append((channel, names[hit]))
            continue
        if channel in visemes and arkit_targets:
            pose = arkit_pose(channel, viseme_set)
            used = [n for n in pose if n in arkit_targets]
            for n in used:
                out[:, arkit_targets[n]] += pose[n] * tracks.weights[:, c]
            if used or not pose:
                expanded.append(channel)
                continue
        unbound.append(channel)
    np.clip(out, 0.0, 1.0, out=out)
    return Binding(out, tuple(bound), tuple(expanded), tuple(unbound))
