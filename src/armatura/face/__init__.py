"""The face: visemes, text to phonemes, lip sync, blinks, emotions and gaze.

See docs/face.md. Conventions (seconds, radians, quaternions x, y, z, w, +Y up, the face looking
toward +Z) are in docs/conventions.md.
"""

from armatura.face._cmudict import load_dictionary
from armatura.face.arkit import ARKIT_BLENDSHAPES
from armatura.face.bind import Binding, bind
from armatura.face.blink import blink_curve, blink_times, blinks
from armatura.face.emotion import EMOTIONS, emotion_tracks, emotion_weights, parse_emotion
from armatura.face.eye_shapes import eye_look_tracks
from armatura.face.gaze import EyeLimits, Gaze, gaze, look_at
from armatura.face.head import Head, procedural_head
from armatura.face.lipsync import MAX_STEP, lipsync, viseme_weights
from armatura.face.loudness import jaw_from_loudness
from armatura.face.recognize import recognize_phonemes
from armatura.face.speech_timing import timings_from_words
from armatura.face.text import phonemes_of, text_to_words
from armatura.face.timings import Timings, Word
from armatura.face.tracks import FaceTracks, combine, frame_times
from armatura.face.visemes import VISEME_SETS, arkit_pose, convert, viseme_of

__all__ = [
    "ARKIT_BLENDSHAPES",
    "EMOTIONS",
    "MAX_STEP",
    "VISEME_SETS",
    "Binding",
    "EyeLimits",
    "FaceTracks",
    "Gaze",
    "Head",
    "Timings",
    "Word",
    "arkit_pose",
    "bind",
    "blink_curve",
    "blink_times",
    "blinks",
    "combine",
    "convert",
    "emotion_tracks",
    "emotion_weights",
    "eye_look_tracks",
    "frame_times",
    "gaze",
    "jaw_from_loudness",
    "lipsync",
    "load_dictionary",
    "look_at",
    "parse_emotion",
    "phonemes_of",
    "procedural_head",
    "recognize_phonemes",
    "text_to_words",
    "timings_from_words",
    "viseme_of",
    "viseme_weights",
]
