"""Phoneme timings from words and a speaking rate: Klatt's duration rules, scaled to a rate.

Each phoneme gets a relative duration from Klatt's (1979) segmental duration model,
``DUR = MINDUR + (INHDUR - MINDUR) * PRCNT``, with the inherent and minimum durations (ms)
of Klatt (1979) as tabulated in Allen, Hunnicutt & Klatt, *From Text to Speech: the MITalk
System* (1987), the same numbers Festival ships in ``lib/klatt_durs.scm``. Vowels are long
(AA 240/100 ms, diphthongs AY 250/150, OY 280/150) and lax vowels shorter (IH 135/40, EH
150/70); stops are short (T 75/50, D 75/50, B 85/60). ``PRCNT`` is the product of the rules
below (Klatt 1979, rule numbers in brackets):

- [2] phrase-final lengthening, x1.4: the rhyme (vowel and following consonants) of the
  last syllable before punctuation or the end of the words; Wightman et al. (1992,
  JASA 91:1707) locate the lengthening in that rhyme;
- [4] non-word-final shortening, x0.85: vowels not in the word's last syllable;
- [5] polysyllabic shortening, x0.8: vowels of words with more than one vowel;
- [6] non-initial consonant shortening, x0.85: consonants not at the start of the word;
- [7] unstressed shortening: vowels with CMU stress 0 (or no stress) get x0.7 and half
  their minimum duration (secondary stress 2 counts as stressed, as in Klatt's binary rule);
- [10] cluster shortening, x0.7: consonants next to another consonant in the same word.

A syllable is a vowel with the consonants before it (onset-first); consonants after a
word's last vowel are its coda.

The relative durations are then scaled by one factor so that the speech time (all phonemes,
no pauses) equals ``60 * n_words / rate`` seconds: ``rate`` is the articulation rate in words
per minute (words without phonemes do not count). Conversational English runs at about
150-160 wpm (Yuan, Liberman & Cieri 2006, "Towards an integrated understanding of speaking
rate in conversation"); 40-400 wpm is accepted.

Pauses (``"sil"``) follow punctuation: 0.25 s after ``, ; : -`` and 0.45 s after ``. ? !``
at 150 wpm, inside the ranges reported for read speech at minor and major phrase boundaries
(Goldman-Eisler 1968, *Psycholinguistics*; Zellner 1994, "Pauses and the temporal structure
of speech"). Pause length changes less than articulation with rate, so pauses scale by
``sqrt(150 / rate)`` (our choice; 0.18 s and 0.32 s at 300 wpm). The last word's punctuation
adds no pause: ``tail`` seconds of silence end the timings, and ``lead`` seconds begin them.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from armatura.errors import ValidationError
from armatura.face.timings import SILENCE, Timings, Word
from armatura.face.visemes import ARPABET, VOWELS

__all__ = ["PAUSE_MAJOR", "PAUSE_MINOR", "RATE_RANGE", "klatt_durations", "timings_from_words"]

RATE_RANGE = (40.0, 400.0)  # accepted speaking rates, words per minute
PAUSE_MINOR = 0.25  # s after , ; : - at 150 wpm
PAUSE_MAJOR = 0.45  # s after . ? ! at 150 wpm
_REFERENCE_RATE = 150.0

# Klatt (1979) inherent and minimum durations in ms (Allen, Hunnicutt & Klatt 1987)
_KLATT: dict[str, tuple[float, float]] = {
    "AA": (240, 100), "AE": (230, 80), "AH": (140, 60), "AO": (240, 100), "AW": (260, 100),
    "AY": (250, 150), "EH": (150, 70), "ER": (180, 80), "EY": (180, 100), "IH": (135, 40),
    "IY": (155, 55), "OW": (220, 80), "OY": (280, 150), "UH": (160, 60), "UW": (210, 70),
    "B": (85, 60), "CH": (70, 50), "D": (75, 50), "DH": (50, 30), "F": (100, 80),
    "G": (80, 60), "HH": (80, 20), "JH": (70, 50), "K": (80, 60), "L": (80, 40),
    "M": (70, 60), "N": (60, 50), "NG": (95, 60), "P": (90, 50), "R": (80, 30),
    "S": (105, 60), "SH": (105, 80), "T": (75, 50), "TH": (90, 60), "V": (60, 40),
    "W": (80, 60), "Y": (80, 40), "Z": (75, 40), "ZH": (70, 40),
}  # fmt: skip
_VOWELS = frozenset(VOWELS)
_MINOR = frozenset(",;:-–—")
_MAJOR = frozenset(".?!…")


def _pause_after(punctuation: str) -> float:
    """Pause (s, at the reference rate) after a word followed by ``punctuation``."""
    if any(c in _MAJOR for c in punctuation):
        return PAUSE_MAJOR
    if any(c in _MINOR for c in punctuation):
        return PAUSE_MINOR
    return 0.0


def klatt_durations(word: Word, *, phrase_final: bool = False) -> np.ndarray:
    """Relative durations (ms, Klatt's model at his nominal rate) of ``word``'s phonemes."""
    phonemes = word.phonemes
    for i, p in enumerate(phonemes):
        if p not in _KLATT:
            raise ValidationError(
                f"word {word.text!r}: phoneme {i} expected one of the ARPAbet phonemes "
                f"{' '.join(ARPABET)}, got {p!r}"
            )
    n = len(phonemes)
    vowel = np.array([p in _VOWELS for p in phonemes], dtype=bool)
    inherent = np.array([_KLATT[p][0] for p in phonemes], dtype=np.float64)
    minimum = np.array([_KLATT[p][1] for p in phonemes], dtype=np.float64)
    percent = np.ones(n)
    vowel_at = np.flatnonzero(vowel)
    if vowel_at.size:
        last_vowel = int(vowel_at[-1])
        # [4] vowels before the last syllable, [5] polysyllabic words
        percent[vowel_at[:-1]] *= 0.85
        if vowel_at.size > 1:
            percent[vowel_at] *= 0.8
        # [2] phrase-final lengthening of the last rhyme
        if phrase_final:
            percent[last_vowel:] *= 1.4
    # [7] unstressed vowels
    stress = np.array(word.stress, dtype=np.int64)
    unstressed = vowel & (stress < 1)
    percent[unstressed] *= 0.7
    minimum[unstressed] *= 0.5
    consonant = ~vowel
    # [6] consonants after the first phoneme, [10] consonants next to a consonant
    non_initial = consonant.copy()
    non_initial[:1] = False
    percent[non_initial] *= 0.85
    left = np.concatenate([[False], consonant[:-1]])
    right = np.concatenate([consonant[1:], [False]])
    percent[consonant & (left | right)] *= 0.7
    return minimum + (inherent - minimum) * percent


def _check_seconds(value: float, name: str) -> float:
    x = float(value)
    if not (np.isfinite(x) and x >= 0):
        raise ValidationError(f"{name}: expected a finite number of seconds >= 0, got {value}")
    return x


def timings_from_words(
    words: Sequence[Word],
    *,
    rate: float = 150.0,
    start: float = 0.0,
    lead: float = 0.1,
    tail: float = 0.2,
) -> Timings:
    """ARPAbet :class:`Timings` for ``words`` spoken at ``rate`` words per minute.

    ``start`` is when the lead silence begins; ``lead`` and ``tail`` are the silences before
    the first and after the last word (no interval when 0). See the module docstring for the
    duration rules, the rate scaling and the pauses.
    """
    rate_f = float(rate)
    lo, hi = RATE_RANGE
    if not (np.isfinite(rate_f) and lo <= rate_f <= hi):
        raise ValidationError(f"rate: expected words per minute in [{lo:g}, {hi:g}], got {rate}")
    t0 = _check_seconds(start, "start")
    lead_s = _check_seconds(lead, "lead")
    tail_s = _check_seconds(tail, "tail")
    words = list(words)
    if not words:
        raise ValidationError("words: expected at least one word, got none")
    for i, w in enumerate(words):
        if not isinstance(w, Word):
            raise ValidationError(f"words[{i}]: expected a Word, got {type(w).__name__}")
    spoken = [i for i, w in enumerate(words) if w.phonemes]
    if not spoken:
        raise ValidationError("words: expected at least one word with phonemes, got none")
    last = spoken[-1]
    relative = {
        i: klatt_durations(
            words[i], phrase_final=i == last or _pause_after(words[i].punctuation) > 0
        )
        for i in spoken
    }
    scale = 60.0 * len(spoken) / rate_f / float(sum(r.sum() for r in relative.values()))
    pause_scale = float(np.sqrt(_REFERENCE_RATE / rate_f))
    labels: list[str] = []
    durations: list[float] = []
    if lead_s > 0:
        labels.append(SILENCE)
        durations.append(lead_s)
    for i, word in enumerate(words[:last]):
        if i in relative:
            labels.extend(word.phonemes)
            durations.extend((relative[i] * scale).tolist())
        pause = _pause_after(word.punctuation) * pause_scale
        if pause > 0 and labels and labels[-1] == SILENCE and i not in relative:
            durations[-1] = max(durations[-1], pause)  # a wordless token's pause merges
        elif pause > 0:
            labels.append(SILENCE)
            durations.append(pause)
    labels.extend(words[last].phonemes)
    durations.extend((relative[last] * scale).tolist())
    if tail_s > 0:
        labels.append(SILENCE)
        durations.append(tail_s)
    ends = t0 + np.cumsum(durations)
    starts = np.concatenate([[t0], ends[:-1]])
    return Timings(tuple(labels), starts, ends, "arpabet")
