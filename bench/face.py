"""The face: text to phonemes and lip sync.

- ``text_to_words`` on 5,000 words of text (dictionary words with one word in ten made up, so the
  letter-to-sound rules run too), the CMU dictionary loaded once outside the timing, against
  phonemizer's espeak-ng backend, the offline grapheme-to-phoneme tool a Python user would pick
  (it writes IPA, not ARPAbet, so only the times compare; both outputs are checked to have one
  entry per word).
- ``letters_to_phonemes`` on 2,000 made-up words (rules only) against the same espeak backend.
- ``lipsync``: ten minutes of phoneme timings to viseme tracks at 60 fps. No lip-sync library
  installs from PyPI (Rhubarb Lip Sync is a C++ program), so the row reports our time against a
  plain nearest-segment lookup (``np.searchsorted``, no coarticulation): the floor of any
  per-frame viseme assignment.
"""

from __future__ import annotations

import numpy as np

from _timing import Case, Config, Peer, Row, compare, skipped
from armatura.face import load_dictionary, text_to_words
from armatura.face.letters import letters_to_phonemes
from armatura.face.lipsync import lipsync
from armatura.face.timings import Timings
from armatura.face.visemes import ARPABET, PHONEME_VISEME, VISEME_SETS

__all__ = ["cases"]

GROUP = "face"
LETTERS = np.array(list("abcdefghijklmnopqrstuvwxyz"))


def _made_up(rng: np.random.Generator, count: int) -> list[str]:
    return ["".join(rng.choice(LETTERS, size=int(rng.integers(4, 10)))) for _ in range(count)]


def _espeak() -> object | None:
    try:
        from phonemizer.backend import EspeakBackend  # type: ignore[import-not-found]

        return EspeakBackend("en-us")
    except Exception:  # not installed, or espeak-ng missing: the row says so
        return None


def _text(config: Config) -> list[Row]:
    rng = config.rng()
    dictionary = load_dictionary()
    count = 1_000 if config.quick else 5_000
    known = [w for w in dictionary if w.isalpha()]
    words = [str(known[i]) for i in rng.integers(0, len(known), count)]
    for k, word in zip(range(0, count, 10), _made_up(rng, count // 10), strict=False):
        words[k] = word
    text = " ".join(words)
    name = f"text_to_words {count} words (10% not in the dictionary)"
    backend = _espeak()
    if backend is None:
        return [skipped(GROUP, name, "phonemizer (espeak-ng)", "phonemizer or espeak-ng missing")]
    return compare(
        GROUP,
        name,
        config,
        lambda: text_to_words(text, dictionary=dictionary),
        [
            Peer(
                "phonemizer espeak-ng backend",
                lambda: backend.phonemize(words),  # type: ignore[attr-defined]
                note="IPA out; times only",
            )
        ],
        diff=lambda ours, theirs: float(len(ours) - len(theirs)),
    )


def _rules(config: Config) -> list[Row]:
    words = _made_up(config.rng(), 400 if config.quick else 2_000)
    name = f"letters_to_phonemes {len(words)} made-up words"
    backend = _espeak()
    if backend is None:
        return [skipped(GROUP, name, "phonemizer (espeak-ng)", "phonemizer or espeak-ng missing")]
    return compare(
        GROUP,
        name,
        config,
        lambda: [letters_to_phonemes(w) for w in words],
        [
            Peer(
                "phonemizer espeak-ng backend",
                lambda: backend.phonemize(words),  # type: ignore[attr-defined]
                note="IPA out; times only",
            )
        ],
        diff=lambda ours, theirs: float(len(ours) - len(theirs)),
    )


def _timings(config: Config) -> Timings:
    rng = config.rng()
    minutes = 1.0 if config.quick else 10.0
    count = int(minutes * 60 * 12)  # about 12 phonemes a second
    durations = rng.uniform(0.04, 0.14, count)
    ends = np.cumsum(durations)
    labels = tuple(str(p) for p in rng.choice(np.array(ARPABET), count))
    return Timings(labels, ends - durations, ends)


def nearest_segment(timings: Timings, times: np.ndarray) -> np.ndarray:
    """One-hot visemes of the segment under each time: no blending at all."""
    names = VISEME_SETS["oculus"]
    column = np.array([names.index(PHONEME_VISEME["oculus"][p]) for p in timings.labels])
    k = np.clip(np.searchsorted(timings.starts, times, side="right") - 1, 0, len(column) - 1)
    out = np.zeros((times.size, len(names)))
    out[np.arange(times.size), column[k]] = 1.0
    return out


def _lipsync(config: Config) -> list[Row]:
    timings = _timings(config)
    fps = 60.0
    name = f"lipsync {timings.duration / 60:.0f} min of phonemes at 60 fps"
    times = np.arange(0.0, timings.duration, 1 / fps)
    return compare(
        GROUP,
        name,
        config,
        lambda: lipsync(timings, fps=fps).weights,
        [
            Peer(
                "nearest segment, searchsorted",
                lambda: nearest_segment(timings, times),
                note="no lip-sync peer on PyPI; a floor, not a result",
            )
        ],
        diff=lambda ours, theirs: float("nan"),
    )


def cases(config: Config) -> list[Case]:
    return [
        Case(GROUP, "text_to_words", _text),
        Case(GROUP, "letters_to_phonemes", _rules),
        Case(GROUP, "lipsync", _lipsync),
    ]
