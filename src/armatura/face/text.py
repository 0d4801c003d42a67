"""Text to words with ARPAbet phonemes: the transcript side of lip sync, offline.

The text is cut into tokens: words (with inner apostrophes, ``don't``, ``o'clock``, and
hyphens, ``well-known``), numbers, a few symbols and punctuation. Numbers are read in American
English: integers up to the trillions (``1,024`` -> one thousand twenty four), decimals (``3.5``
-> three point five), ordinals (``21st`` -> twenty first) and four-digit years (``1999`` ->
nineteen ninety nine, ``2024`` -> twenty twenty four; 2000-2009 stay cardinal); ``$5`` is five
dollars, ``&`` and, ``%`` percent, ``+`` plus, ``@`` at, ``=`` equals. Punctuation (``, . ? ! ;
:`` and dashes, any dash reading as ``-``) is attached to the word before it as
:attr:`Word.punctuation`, the first mark winning; quotes and brackets are skipped.

Each word is looked up, case-insensitively, in the CMU Pronouncing Dictionary (its first, most
common pronunciation, stress digits split out into :attr:`Word.stress`). A hyphenated word
missing as a whole is read part by part; ``name's`` is the dictionary's ``name`` plus the
possessive ending (IH Z after a sibilant, S after a voiceless consonant, else Z). Anything else
goes to the letter-to-sound rules of :mod:`armatura.face.letters` (``source="rules"``), and
all-capital tokens of up to five letters the dictionary lacks are spelled (``FBX``), so no word
is dropped.
"""

from __future__ import annotations

import re
import unicodedata
from collections.abc import Mapping, Sequence

from armatura.errors import ValidationError
from armatura.face._cmudict import load_dictionary
from armatura.face.letters import letters_to_phonemes, spell
from armatura.face.timings import Word

__all__ = ["Pronunciations", "number_words", "phonemes_of", "text_to_words"]

Pronunciations = Mapping[str, Sequence[Sequence[str]]]

_ONES = (
    "zero one two three four five six seven eight nine ten eleven twelve thirteen fourteen "
    "fifteen sixteen seventeen eighteen nineteen"
).split()
_TENS = "_ _ twenty thirty forty fifty sixty seventy eighty ninety".split()
_SCALES = ((10**12, "trillion"), (10**9, "billion"), (10**6, "million"), (1000, "thousand"))
_ORDINAL = {
    "one": "first", "two": "second", "three": "third", "five": "fifth", "eight": "eighth",
    "nine": "ninth", "twelve": "twelfth",
}  # fmt: skip
_SYMBOLS = {"&": "and", "%": "percent", "+": "plus", "@": "at", "=": "equals"}
_DASHES = {"-", "--", "\u2013", "\u2014", "\u2015"}
_PUNCTUATION = {",", ".", "?", "!", ";", ":", "\u2026"} | _DASHES
_TOKEN = re.compile(
    r"(?P<number>\d+(?:,\d{3})*(?:\.\d+)?(?:st|nd|rd|th)?(?![^\W\d_]))"
    r"|(?P<word>[^\W\d_]+(?:'[^\W\d_]+)*(?:-[^\W\d_]+(?:'[^\W\d_]+)*)*)"
    r"|(?P<symbol>[&%+@=])"
    r"|(?P<punct>--|[-,.?!;:\u2013\u2014\u2015\u2026])"
)
_SIBILANTS = ("S", "Z", "SH", "ZH", "CH", "JH")
_VOICELESS = ("P", "T", "K", "F", "TH")


def _below_thousand(n: int) -> list[str]:
    words: list[str] = []
    hundreds, rest = divmod(n, 100)
    if hundreds:
        words += [_ONES[hundreds], "hundred"]
    if rest >= 20:
        words.append(_TENS[rest // 10])
        if rest % 10:
            words.append(_ONES[rest % 10])
    elif rest or not words:
        words.append(_ONES[rest])
    return words


def _cardinal(n: int) -> list[str]:
    if n >= 10**15:  # beyond the named scales: digit by digit
        return [_ONES[int(d)] for d in str(n)]
    words: list[str] = []
    for value, name in _SCALES:
        if n >= value:
            words += [*_below_thousand(n // value), name]
            n %= value
    if n or not words:
        words += _below_thousand(n)
    return words


def _year(n: int) -> list[str]:
    century, rest = divmod(n, 100)
    head = _below_thousand(century)
    if rest == 0:
        return [*head, "hundred"]
    if rest < 10:
        return [*head, "oh", _ONES[rest]]
    return head + _below_thousand(rest)


def _ordinal(words: list[str]) -> list[str]:
    last = words[-1]
    if last in _ORDINAL:
        last = _ORDINAL[last]
    elif last.endswith("y"):
        last = last[:-1] + "ieth"
    else:
        last += "th"
    return [*words[:-1], last]


def number_words(token: str) -> tuple[str, ...]:
    """The English words of a number token: ``"1,024"``, ``"3.5"``, ``"21st"``, ``"1999"``."""
    m = re.fullmatch(r"(\d+(?:,\d{3})*)(?:\.(\d+))?(st|nd|rd|th)?", token.strip())
    if m is None:
        raise ValidationError(f"number: expected digits like 1,024 or 3.5 or 21st, got {token!r}")
    digits, decimals, suffix = m.groups()
    n = int(digits.replace(",", ""))
    if suffix:
        words = _ordinal(_cardinal(n))
    elif decimals is None and "," not in digits and len(digits) == 4 and _is_year(n):
        words = _year(n)
    else:
        words = _cardinal(n)
    if decimals is not None:
        words += ["point", *(_ONES[int(d)] for d in decimals)]
    return tuple(words)


def _is_year(n: int) -> bool:
    return 1100 <= n <= 1999 or 2010 <= n <= 2099


def _split(pronunciation: Sequence[str]) -> tuple[tuple[str, ...], tuple[int, ...]]:
    phonemes = tuple(p.rstrip("012") for p in pronunciation)
    stress = tuple(int(p[-1]) if p[-1].isdigit() else -1 for p in pronunciation)
    return phonemes, stress


def _possessive(base: tuple[str, ...]) -> tuple[str, ...]:
    if base[-1] in _SIBILANTS:
        return ("IH", "Z")
    return ("S",) if base[-1] in _VOICELESS else ("Z",)


def _words_of(token: str, dictionary: Pronunciations) -> list[Word]:
    key = token.lower()
    if dictionary.get(key):
        return [Word(token, *_split(dictionary[key][0]))]
    plain = "".join(c for c in unicodedata.normalize("NFKD", key) if not unicodedata.combining(c))
    if plain != key and dictionary.get(plain):  # cafe for café
        return [Word(token, *_split(dictionary[plain][0]))]
    if "-" in key:
        return [w for part in token.split("-") for w in _words_of(part, dictionary)]
    if key.endswith("'s") and dictionary.get(key[:-2]):
        phonemes, stress = _split(dictionary[key[:-2]][0])
        ending = _possessive(phonemes)
        return [Word(token, phonemes + ending, stress + ((0, -1) if len(ending) == 2 else (-1,)))]
    bare = key.replace("'", "")
    if bare != key and dictionary.get(bare):
        return [Word(token, *_split(dictionary[bare][0]))]
    if token.isupper() and len(bare) <= 5:
        return [Word(token, *spell(bare), source="rules")]
    return [Word(token, *letters_to_phonemes(bare), source="rules")]


def _spoken(text: str) -> list[tuple[str, str]]:
    """``(kind, text)`` tokens: kind ``"say"`` (a word to look up) or ``"punct"``."""
    text = unicodedata.normalize("NFC", text).replace("\u2019", "'").replace("\u2018", "'")
    text = re.sub(r"\$(\d+(?:,\d{3})*(?:\.\d+)?)", r"\1 dollars", text)
    out: list[tuple[str, str]] = []
    for m in _TOKEN.finditer(text):
        kind = m.lastgroup
        value = m.group()
        if kind == "number":
            out += [("say", w) for w in number_words(value)]
        elif kind == "symbol":
            out.append(("say", _SYMBOLS[value]))
        elif kind == "word":
            out.append(("say", value))
        else:
            out.append(("punct", "-" if value in _DASHES else "." if value == "\u2026" else value))
    return out


def text_to_words(text: str, *, dictionary: Pronunciations | None = None) -> tuple[Word, ...]:
    """The words of ``text`` with their phonemes, stress and following punctuation.

    ``dictionary`` maps lower-case words to pronunciations (ARPAbet with stress digits, most
    common first), as :func:`armatura.face._cmudict.load_dictionary` returns; ``None`` loads
    the CMU Pronouncing Dictionary (about 0.4 s), so pass one when converting many texts.
    """
    if not isinstance(text, str):
        raise ValidationError(f"text: expected a string, got {type(text).__name__}")
    tokens = _spoken(text)
    if not any(kind == "say" for kind, _ in tokens):
        shown = text if len(text) <= 40 else text[:37] + "..."
        raise ValidationError(f"text: expected at least one word, got {shown!r}")
    if dictionary is None:
        dictionary = load_dictionary()
    words: list[Word] = []
    marked = True  # whether the last word already has its punctuation
    for kind, value in tokens:
        if kind == "say":
            words += _words_of(value, dictionary)
            marked = False
        elif not marked and words:
            last = words[-1]
            words[-1] = Word(last.text, last.phonemes, last.stress, last.source, value)
            marked = True
    return tuple(words)


def phonemes_of(text: str, *, dictionary: Pronunciations | None = None) -> tuple[str, ...]:
    """All the phonemes of ``text`` in order, without stress or word boundaries."""
    return tuple(p for word in text_to_words(text, dictionary=dictionary) for p in word.phonemes)
