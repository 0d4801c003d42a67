"""The face: visemes, text to phonemes, lip sync, blinks, emotions and gaze.

See docs/face.md. Conventions (seconds, radians, quaternions x, y, z, w) are in
docs/conventions.md.
"""

from armatura.face.arkit import ARKIT_BLENDSHAPES
from armatura.face.timings import Timings, Word
from armatura.face.tracks import FaceTracks, combine, frame_times
from armatura.face.visemes import VISEME_SETS, arkit_pose, convert, viseme_of

__all__ = [
    "ARKIT_BLENDSHAPES",
    "VISEME_SETS",
    "FaceTracks",
    "Timings",
    "Word",
    "arkit_pose",
    "combine",
    "convert",
    "frame_times",
    "viseme_of",
]
