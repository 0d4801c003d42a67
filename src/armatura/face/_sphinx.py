"""The adapter to CMU PocketSphinx 5, the only module that imports ``pocketsphinx`` (internal).

Both functions take 16 kHz 16-bit mono PCM (the rate of the US English acoustic model that the
``pocketsphinx`` wheel ships at ``get_model_path()``) and return phone segments as
``(label, first frame, frame count)`` in PocketSphinx's 100 frames per second:

- :func:`decode_phones`: phone recognition in "allphone" mode, a phone loop weighted by the
  wheel's phone trigram model ``en-us-phone.lm.bin``; no transcript needed.
- :func:`align_phones`: forced alignment of a known transcript, words looked up in the
  wheel's CMU pronouncing dictionary ``cmudict-en-us.dict``; unknown words raise.

Labels are the model's: 39 ARPAbet phones, ``SIL`` and filler phones such as ``+NSN+``.
Sources: PocketSphinx 5 Python API (``Decoder``, ``Config``, ``seg``, ``get_alignment``).
"""

from __future__ import annotations

import os

from pocketsphinx import Config, Decoder, get_model_path

from armatura.errors import ValidationError

__all__ = ["FRAMES_PER_SECOND", "RATE", "align_phones", "decode_phones"]

RATE = 16000
FRAMES_PER_SECOND = 100


def _config(**options: object) -> Config:
    root = get_model_path()
    return Config(hmm=os.path.join(root, "en-us", "en-us"), lm=None, loglevel="FATAL", **options)


def _run(decoder: Decoder, pcm: bytes) -> None:
    decoder.start_utt()
    decoder.process_raw(pcm, full_utt=True)
    decoder.end_utt()


def decode_phones(pcm: bytes) -> list[tuple[str, int, int]]:
    """Recognized phones of 16 kHz 16-bit little-endian mono ``pcm``."""
    phone_lm = os.path.join(get_model_path(), "en-us", "en-us-phone.lm.bin")
    decoder = Decoder(_config(allphone=phone_lm, lw=2.0))
    try:
        _run(decoder, pcm)
    except RuntimeError as exc:
        raise ValidationError(
            f"audio: PocketSphinx could not decode the recording ({exc})"
        ) from None
    return [(s.word, s.start_frame, s.end_frame - s.start_frame + 1) for s in decoder.seg()]


def align_phones(pcm: bytes, words: list[str]) -> list[tuple[str, int, int]]:
    """Phones of the transcript ``words`` (lower case) aligned to ``pcm``."""
    dictionary = os.path.join(get_model_path(), "en-us", "cmudict-en-us.dict")
    decoder = Decoder(_config(dict=dictionary))
    unknown = [w for w in words if decoder.lookup_word(w) is None]
    if unknown:
        raise ValidationError(
            f"text: expected words of the CMU pronouncing dictionary, got {unknown}"
        )
    try:
        decoder.set_align_text(" ".join(words))
        _run(decoder, pcm)  # first pass: the word alignment
        decoder.set_alignment()
        _run(decoder, pcm)  # second pass: phone and state alignment
        alignment = decoder.get_alignment()
    except RuntimeError as exc:  # PocketSphinx found no path through the words
        raise ValidationError(
            f"audio: PocketSphinx could not align the text to the recording ({exc})"
        ) from None
    if alignment is None:
        return []
    return [(phone.name, phone.start, phone.duration) for word in alignment for phone in word]
