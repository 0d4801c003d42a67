"""Viseme sets as data, and the mappings from ARPAbet phonemes into each and between them.

Three viseme sets are known by name (:data:`VISEME_SETS`):

- ``"oculus"``: the 15 visemes of Meta's (Oculus) Lipsync, ``sil PP FF TH DD kk CH SS nn RR
  aa E ih oh ou``; avatars name their morph targets ``viseme_<name>``.
- ``"rhubarb"``: Rhubarb Lip Sync's mouth shapes ``A``-``H`` and ``X`` (idle): A closed (M B P),
  B clenched teeth (most consonants, EE), C open (EH AE), D wide open (AA), E slightly rounded
  (AO ER), F puckered (UW OW W), G F/V, H long L, X silence.
- ``"preston_blair"``: the classic animator's set as Papagayo uses it, ``AI E O U
  CDGKNRSThYZ FV L MBP WQ rest``.

:data:`PHONEME_VISEME` maps every ARPAbet phoneme (39, no stress digits) and ``"sil"`` to
exactly one viseme of each set. Between sets, :func:`convert` goes through a representative
phoneme of each viseme (:data:`REPRESENTATIVE`), and :data:`OCULUS_ARKIT` spells each Oculus
viseme as ARKit blendshape weights (:func:`arkit_pose` does so for any set), so a lip-sync track
can drive a face that has only ARKit shapes.
"""

from __future__ import annotations

from types import MappingProxyType
from typing import Literal, get_args

from armatura.errors import ValidationError
from armatura.face.arkit import ARKIT_BLENDSHAPES
from armatura.face.timings import SILENCE

__all__ = [
    "ARPABET",
    "CONSONANTS",
    "OCULUS_ARKIT",
    "PHONEME_VISEME",
    "REPRESENTATIVE",
    "VISEME_SETS",
    "VOWELS",
    "VisemeSet",
    "arkit_pose",
    "convert",
    "viseme_of",
]

VisemeSet = Literal["oculus", "rhubarb", "preston_blair"]
SET_NAMES: tuple[str, ...] = get_args(VisemeSet)

VOWELS: tuple[str, ...] = (
    "AA", "AE", "AH", "AO", "AW", "AY", "EH", "ER", "EY", "IH", "IY", "OW", "OY", "UH", "UW",
)  # fmt: skip
CONSONANTS: tuple[str, ...] = (
    "B", "CH", "D", "DH", "F", "G", "HH", "JH", "K", "L", "M", "N", "NG", "P", "R", "S", "SH",
    "T", "TH", "V", "W", "Y", "Z", "ZH",
)  # fmt: skip
ARPABET: tuple[str, ...] = tuple(sorted(VOWELS + CONSONANTS))

VISEME_SETS: MappingProxyType[str, tuple[str, ...]] = MappingProxyType(
    {
        "oculus": (
            "sil", "PP", "FF", "TH", "DD", "kk", "CH", "SS", "nn", "RR", "aa", "E", "ih", "oh",
            "ou",
        ),
        "rhubarb": ("A", "B", "C", "D", "E", "F", "G", "H", "X"),
        "preston_blair": ("AI", "E", "O", "U", "CDGKNRSThYZ", "FV", "L", "MBP", "WQ", "rest"),
    }
)  # fmt: skip

# phoneme: (oculus, rhubarb, preston_blair)
_TABLE: dict[str, tuple[str, str, str]] = {
    SILENCE: ("sil", "X", "rest"),
    # vowels
    "AA": ("aa", "D", "AI"),  # father
    "AE": ("aa", "C", "AI"),  # cat
    "AH": ("aa", "C", "AI"),  # but
    "AO": ("oh", "E", "O"),  # off
    "AW": ("aa", "D", "AI"),  # cow (opens, then rounds)
    "AY": ("aa", "D", "AI"),  # bite
    "EH": ("E", "C", "E"),  # bed
    "ER": ("RR", "E", "E"),  # bird
    "EY": ("E", "C", "E"),  # bait
    "IH": ("ih", "B", "AI"),  # bit
    "IY": ("ih", "B", "E"),  # beat
    "OW": ("oh", "F", "O"),  # boat
    "OY": ("oh", "E", "O"),  # boy
    "UH": ("ou", "F", "U"),  # book
    "UW": ("ou", "F", "U"),  # boot
    # consonants
    "B": ("PP", "A", "MBP"),
    "M": ("PP", "A", "MBP"),
    "P": ("PP", "A", "MBP"),
    "F": ("FF", "G", "FV"),
    "V": ("FF", "G", "FV"),
    "TH": ("TH", "B", "CDGKNRSThYZ"),
    "DH": ("TH", "B", "CDGKNRSThYZ"),
    "D": ("DD", "B", "CDGKNRSThYZ"),
    "T": ("DD", "B", "CDGKNRSThYZ"),
    "K": ("kk", "B", "CDGKNRSThYZ"),
    "G": ("kk", "B", "CDGKNRSThYZ"),
    "NG": ("kk", "B", "CDGKNRSThYZ"),
    "HH": ("kk", "C", "CDGKNRSThYZ"),
    "CH": ("CH", "B", "CDGKNRSThYZ"),
    "JH": ("CH", "B", "CDGKNRSThYZ"),
    "SH": ("CH", "B", "CDGKNRSThYZ"),
    "ZH": ("CH", "B", "CDGKNRSThYZ"),
    "S": ("SS", "B", "CDGKNRSThYZ"),
    "Z": ("SS", "B", "CDGKNRSThYZ"),
    "N": ("nn", "B", "CDGKNRSThYZ"),
    "L": ("nn", "H", "L"),
    "R": ("RR", "B", "CDGKNRSThYZ"),
    "W": ("ou", "F", "WQ"),
    "Y": ("ih", "B", "CDGKNRSThYZ"),
}

PHONEME_VISEME: MappingProxyType[str, MappingProxyType[str, str]] = MappingProxyType(
    {
        name: MappingProxyType({p: row[k] for p, row in _TABLE.items()})
        for k, name in enumerate(SET_NAMES)
    }
)

# the phoneme each viseme stands for when converting between sets
REPRESENTATIVE: MappingProxyType[str, MappingProxyType[str, str]] = MappingProxyType(
    {
        "oculus": MappingProxyType(
            {
                "sil": SILENCE, "PP": "P", "FF": "F", "TH": "TH", "DD": "D", "kk": "K",
                "CH": "CH", "SS": "S", "nn": "N", "RR": "R", "aa": "AA", "E": "EH",
                "ih": "IH", "oh": "AO", "ou": "UW",
            }
        ),
        "rhubarb": MappingProxyType(
            {
                "A": "M", "B": "S", "C": "EH", "D": "AA", "E": "AO", "F": "UW", "G": "F",
                "H": "L", "X": SILENCE,
            }
        ),
        "preston_blair": MappingProxyType(
            {
                "AI": "AA", "E": "EH", "O": "OW", "U": "UW", "CDGKNRSThYZ": "T", "FV": "F",
                "L": "L", "MBP": "M", "WQ": "W", "rest": SILENCE,
            }
        ),
    }
)  # fmt: skip

# each Oculus viseme as ARKit blendshape weights (left and right kept symmetric)
_OCULUS_ARKIT: dict[str, dict[str, float]] = {
    "sil": {},
    "PP": {"mouthPress": 0.6, "mouthRollLower": 0.25, "mouthRollUpper": 0.2, "mouthClose": 0.1},
    "FF": {"mouthRollLower": 0.6, "mouthUpperUp": 0.2, "jawOpen": 0.05},
    "TH": {"jawOpen": 0.15, "tongueOut": 0.4, "mouthStretch": 0.1},
    "DD": {"jawOpen": 0.2, "mouthStretch": 0.15, "mouthShrugUpper": 0.1},
    "kk": {"jawOpen": 0.25, "mouthStretch": 0.15},
    "CH": {"jawOpen": 0.15, "mouthFunnel": 0.5, "mouthShrugUpper": 0.2},
    "SS": {"jawOpen": 0.08, "mouthStretch": 0.35, "mouthSmile": 0.1},
    "nn": {"jawOpen": 0.15, "mouthStretch": 0.1, "mouthShrugLower": 0.1},
    "RR": {"jawOpen": 0.15, "mouthFunnel": 0.3, "mouthPucker": 0.25},
    "aa": {"jawOpen": 0.6, "mouthLowerDown": 0.2},
    "E": {"jawOpen": 0.35, "mouthStretch": 0.35, "mouthLowerDown": 0.1},
    "ih": {"jawOpen": 0.2, "mouthSmile": 0.3, "mouthStretch": 0.2},
    "oh": {"jawOpen": 0.4, "mouthFunnel": 0.6},
    "ou": {"jawOpen": 0.15, "mouthPucker": 0.8, "mouthFunnel": 0.3},
}


def _sided(weights: dict[str, float]) -> MappingProxyType[str, float]:
    out: dict[str, float] = {}
    for name, w in weights.items():
        if name in ARKIT_BLENDSHAPES:
            out[name] = w
        else:  # a symmetric pair
            out[name + "Left"] = w
            out[name + "Right"] = w
    return MappingProxyType(out)


OCULUS_ARKIT: MappingProxyType[str, MappingProxyType[str, float]] = MappingProxyType(
    {v: _sided(w) for v, w in _OCULUS_ARKIT.items()}
)


def _check_set(viseme_set: str) -> tuple[str, ...]:
    try:
        return VISEME_SETS[viseme_set]
    except KeyError:
        raise ValidationError(
            f"viseme set: expected one of {', '.join(SET_NAMES)}, got {viseme_set!r}"
        ) from None


def viseme_of(phoneme: str, viseme_set: VisemeSet = "oculus") -> str:
    """The viseme of ``phoneme`` (ARPAbet, stress digits allowed, or ``"sil"``) in a set."""
    _check_set(viseme_set)
    key = phoneme.strip().upper().rstrip("012") if phoneme.strip().lower() != SILENCE else SILENCE
    try:
        return PHONEME_VISEME[viseme_set][key]
    except KeyError:
        raise ValidationError(
            f"phoneme: expected an ARPAbet phoneme or 'sil', got {phoneme!r}"
        ) from None


def convert(viseme: str, source: VisemeSet, target: VisemeSet) -> str:
    """The viseme of set ``target`` that best stands for ``viseme`` of set ``source``."""
    names = _check_set(source)
    _check_set(target)
    if viseme not in names:
        raise ValidationError(
            f"viseme: expected one of the {source} visemes {', '.join(names)}, got {viseme!r}"
        )
    if source == target:
        return viseme
    return PHONEME_VISEME[target][REPRESENTATIVE[source][viseme]]


def arkit_pose(viseme: str, viseme_set: VisemeSet = "oculus") -> MappingProxyType[str, float]:
    """ARKit blendshape weights that form ``viseme`` of ``viseme_set``."""
    return OCULUS_ARKIT[convert(viseme, viseme_set, "oculus")]
