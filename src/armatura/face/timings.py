"""What lip sync is driven by: words with phonemes, and labelled time intervals.

:class:`Word` is one word of a transcript (its ARPAbet phonemes, where they came from and
the punctuation after it); :class:`Timings` is a sequence of labelled intervals in seconds,
either ARPAbet phonemes (from a forced aligner, a JSON file, or the speaking-rate model) or
Rhubarb Lip Sync's mouth shapes A-H and X (from its TSV output).

Labels are normalized at the door: ARPAbet labels are upper-cased with their stress digit
dropped (``AH0`` -> ``AH``); every spelling of silence (``""``, ``sil``, ``sp``, ``spn``,
``SIL``, ``<sil>``, ``pau``, ``#``) becomes ``"sil"``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal, get_args

import numpy as np
from numpy.typing import ArrayLike

from armatura._checks import Float, as_float
from armatura.errors import ValidationError

__all__ = ["SILENCE", "Alphabet", "Timings", "Word", "normalize_label"]

Alphabet = Literal["arpabet", "rhubarb"]
ALPHABETS: tuple[str, ...] = get_args(Alphabet)
SILENCE = "sil"
_SILENT = {"", "sil", "sp", "spn", "<sil>", "pau", "#", "silence", "x"}


def normalize_label(label: str, alphabet: Alphabet = "arpabet") -> str:
    """``label`` in canonical form (see the module docstring)."""
    text = str(label).strip()
    if alphabet == "rhubarb":
        return text.upper()
    if text.lower() in _SILENT - {"x"}:
        return SILENCE
    return text.upper().rstrip("012")


@dataclass(frozen=True, slots=True)
class Word:
    """One word: its text, ARPAbet phonemes (no stress digits) and their stress.

    ``stress`` has one entry per phoneme: 0, 1 or 2 for vowels (CMUdict's digits), -1 for
    consonants. ``source`` says whether the pronunciation came from the dictionary or from the
    letter-to-sound rules; ``punctuation`` is what followed the word (``""``, ``","``, ``"."``,
    ``"?"``, ``"!"``, ``";"``, ``":"``, ``"-"``), which sets the pause after it.
    """

    text: str
    phonemes: tuple[str, ...]
    stress: tuple[int, ...]
    source: Literal["dictionary", "rules"] = "dictionary"
    punctuation: str = ""

    def __post_init__(self) -> None:
        phonemes = tuple(normalize_label(p) for p in self.phonemes)
        stress = tuple(int(s) for s in self.stress)
        if len(stress) != len(phonemes):
            raise ValidationError(
                f"word {self.text!r}: expected one stress per phoneme "
                f"({len(phonemes)}), got {len(stress)}"
            )
        object.__setattr__(self, "phonemes", phonemes)
        object.__setattr__(self, "stress", stress)


@dataclass(frozen=True, slots=True)
class Timings:
    """Labelled intervals ``[starts[i], ends[i])`` in seconds, in time order.

    Intervals may touch but not overlap or run backwards; gaps between them are silence.
    """

    labels: tuple[str, ...]
    starts: Float
    ends: Float
    alphabet: Alphabet = "arpabet"

    def __post_init__(self) -> None:
        if self.alphabet not in ALPHABETS:
            raise ValidationError(
                f"alphabet: expected one of {', '.join(ALPHABETS)}, got {self.alphabet!r}"
            )
        labels = tuple(normalize_label(x, self.alphabet) for x in self.labels)
        starts = as_float(self.starts, "starts").reshape(-1)
        ends = as_float(self.ends, "ends").reshape(-1)
        n = len(labels)
        if starts.shape != (n,) or ends.shape != (n,):
            raise ValidationError(
                f"timings: expected {n} starts and ends (one per label), "
                f"got {starts.size} and {ends.size}"
            )
        if not (np.all(np.isfinite(starts)) and np.all(np.isfinite(ends))):
            raise ValidationError("timings: expected finite times, got NaN or inf")
        if np.any(starts < 0):
            raise ValidationError(f"timings: negative start {starts.min():g} s")
        bad = np.flatnonzero(ends < starts)
        if bad.size:
            i = int(bad[0])
            raise ValidationError(
                f"timings[{i}] ({labels[i]}): ends at {ends[i]:g} s before it starts "
                f"at {starts[i]:g} s"
            )
        bad = np.flatnonzero(starts[1:] < ends[:-1] - 1e-9)
        if bad.size:
            i = int(bad[0]) + 1
            raise ValidationError(
                f"timings[{i}] ({labels[i]}): starts at {starts[i]:g} s, before the previous "
                f"interval ends at {ends[i - 1]:g} s"
            )
        object.__setattr__(self, "labels", labels)
        object.__setattr__(self, "starts", starts)
        object.__setattr__(self, "ends", ends)

    @classmethod
    def from_arrays(
        cls,
        labels: tuple[str, ...] | list[str],
        starts: ArrayLike,
        ends: ArrayLike,
        alphabet: Alphabet = "arpabet",
    ) -> Timings:
        return cls(tuple(labels), as_float(starts, "starts"), as_float(ends, "ends"), alphabet)

    def __len__(self) -> int:
        return len(self.labels)

    @property
    def duration(self) -> float:
        """End of the last interval (0 for no intervals)."""
        return float(self.ends[-1]) if len(self.labels) else 0.0

    @property
    def midpoints(self) -> Float:
        return 0.5 * (self.starts + self.ends)
