"""Letter-to-sound rules: ARPAbet for English words the pronouncing dictionary lacks.

The model is the one of Elovitz, Johnson, McHugh and Shore, *Automatic translation of English
text to phonetics by means of letter-to-sound rules* (NRL Report 7948, 1976): a word is read
left to right; at each letter the rules of that letter are tried in order, and the first rule
whose letter group matches here and whose left and right contexts match the letters around it
writes its phonemes and moves past its group. The table below is our own (written for ARPAbet
and checked against the CMU Pronouncing Dictionary), in the NRL notation:

``left[group]right phonemes``, ``-`` for silence. In a context ``_`` is the word boundary, ``#``
one or more vowels, ``:`` zero or more consonants, ``^`` one consonant, ``.`` one voiced
consonant, ``+`` a front vowel (e i y), ``&`` a sibilant, ``@`` a consonant after which long u
is ``UW`` rather than ``Y UW``, ``%`` a suffix (e, er, es, ed, ing, le, ement...) ending the word,
and ``{..}`` any one of the letters inside.

Then stress: one syllable per vowel phoneme, counted on the stem (the word less inflections
such as -s, -ed, -ing, -ness, -ment); two-syllable stems stress the first (the second after an
unstressed prefix: be-, de-, re-, con-...), longer ones the antepenultimate, stems ending in
-tion, -sion, -ic... the syllable before the suffix, and those ending in -ee, -oon, -ique,
-ette... the last. Unstressed full vowels (AE AA AO EH; AA before R is kept) are reduced to
schwa (AH) as English does. Words with no vowel letter (``BVH``, ``glTF``) are
spelled letter by letter. Over a seeded sample of 5000 dictionary words the phoneme error rate
is about 0.17 and two words in five come out exactly (tests/face/test_text.py); the
dictionary stays the first source.
"""

from __future__ import annotations

import re
import unicodedata
from types import MappingProxyType

from armatura.errors import UnsupportedError, ValidationError

__all__ = ["LETTER_NAMES", "letters_to_phonemes", "spell"]

VOWEL_PHONEMES = frozenset(
    ("AA", "AE", "AH", "AO", "AW", "AY", "EH", "ER", "EY", "IH", "IY", "OW", "OY", "UH", "UW")
)

LETTER_NAMES: MappingProxyType[str, tuple[str, ...]] = MappingProxyType(
    {
        "a": ("EY",), "b": ("B", "IY"), "c": ("S", "IY"), "d": ("D", "IY"), "e": ("IY",),
        "f": ("EH", "F"), "g": ("JH", "IY"), "h": ("EY", "CH"), "i": ("AY",), "j": ("JH", "EY"),
        "k": ("K", "EY"), "l": ("EH", "L"), "m": ("EH", "M"), "n": ("EH", "N"), "o": ("OW",),
        "p": ("P", "IY"), "q": ("K", "Y", "UW"), "r": ("AA", "R"), "s": ("EH", "S"),
        "t": ("T", "IY"), "u": ("Y", "UW"), "v": ("V", "IY"),
        "w": ("D", "AH", "B", "AH", "L", "Y", "UW"), "x": ("EH", "K", "S"), "y": ("W", "AY"),
        "z": ("Z", "IY"),
    }
)  # fmt: skip

_RULES = """
a _[a]_ AH | [a]_ AH | _[are]_ AA R | _[ar]o AH R | w[ar]# EH R | w[ar] AO R | [ar]# EH R
a _^[as]# EY S | [a]wa AH | [aw] AO | _:[any] EH N IY | [a]^+# EY | #:[ally] AH L IY
a _[al]# AH L | [again] AH G EH N | #:[ag]e IH JH | [a]^% EY | _:[a]^+_ EY | _[arr] AH R
a [arr] AE R | _:[ar]_ AA R | [ar]_ ER | [ar] AA R | [air] EH R | [ai] EY | [ay] EY
a [augh] AO | [au] AO | #:[al]_ AH L | #:[als]_ AH L Z | [alk] AO K | [all]_ AO L | [all]s_ AO L
a [all]% AO L | [al]t AO L
a _:[able] EY B AH L | [able] AH B AH L | [ang]+ EY N JH | [a]tion EY | w[a]{tns} AA
a qu[a] AA | [a]ngue AE | [ae] IY | [a] AE
b m[b]_ - | m[b]s_ - | [bb] B | [b] B
c [ch]r K | _[ch]^ K | s[ch]# K | [ch] CH | [cc]+ K S | [cc] K | [ck] K | s[c]+ -
c [cious] SH AH S | [cial] SH AH L | [cian] SH AH N | #[ci]a SH | [c]+ S | [cq] K | [c] K
d [dd] D | [dg]+ JH | [d] D
e #:[e]_ - | _:[e]_ IY | [e]_ - | #:{td}[ed]_ IH D | #:{pkcsxfh}[ed]_ T | #:[ed]_ D
e #:&[es]_ IH Z | #:{ptkf}[es]_ S | #:[es]_ Z | #:[ely]_ L IY | #:[e]ment - | #:[e]ness -
e #:[e]ful - | #:[e]less - | [eau] OW | [eigh] EY | c[ei] IY | [ei] AY | [ey]_ IY | [ey] EY
e [eer] IH R | [ear]_ IH R | [ear]^ ER | [ear] IH R | [ealth] EH L TH | [ea]d EH | [ea]th EH
e [ea] IY | [ee] IY | [ev]er EH V | [er]ed_ ER | [er]ing ER | [er]# EH+R/ER | [er] ER | @[ew] UW
e [ew] Y UW | @[eu] UW
e [eu] Y UW | [eo] IY OW | _e[x]# IH | [e]^% IY | _b[e]^# IH | _d[e]^# IH | _r[e]^# IH
e _pr[e]^# IH | [e] EH
f [ff] F | [f] F
g [gh]_ - | _[gh] G | #[gh] - | [gg] G | [gn]_ N | _[gn] N | [gue]_ G | [gu]{eiy} G
g [g]+ JH | [g] G
h _[h] HH | [h]# HH | [h] -
i _[in] IH N | _[i]_ AY | [i]_ IY | [in]d AY N | [ign]_ AY N | [ign]^ AY N | [igh] AY
i [i]ld AY | _:[ies]_ AY Z | [ies]_ IY Z | _:[ie]d_ AY | [ie]d_ IY | [ie]t AY AH
i _:[ie]_ AY | [ie]_ IY | [ier] IY ER | [ie] IY | [ique] IY K | [ire]_ AY ER | [ir]# IH R
i [ir] ER | [iz]% AY Z | [i]^% AY | {ln}[io]n Y AH | [io] IY OW | [ia] IY AH | [ium] IY AH M
i [iu] IY UW | [i] IH
j [j] JH
k _[k]n - | [kk] K | [k] K
l #:^[l]e_ AH L | #:^[l]es_ AH L | [ll] L | [l] L
m [mm] M | [m] M
n m[n]_ - | [ng]_ NG | [ng]s_ NG | [ng]ing NG | [ng]er NG | [ng]+ N JH | [ng]# NG G | [ng] NG
n [nk] NG K | [nn] N | [n] N
o [of]_ AH V | [ought] AO T | _thr[ough] UW | t[ough] AH F | en[ough] AH F | [ough] OW
o [oar] AO R | [oa] OW | [ook] UH K | [oo]d UH | [oor] AO R | [oo] UW | [ould] UH D
o [our] AO R | #:[ous] AH S | [oup] UW P | [ou] AW | _^[ow]_ AW | _[own] OW N | [own] AW N
o [owl] AW L | [ow] OW | [oi] OY | [oy] OY | [old] OW L D | [olt] OW L T | [olk] OW K
o w[or] ER | #:[or]_ ER | [ore]_ AO R | [or] AO R | [oe]_ OW | [oe]d_ OW | [oe]s_ OW | [o]^% OW
o [o]^# OW
o [o]^en OW | [o]_ OW | [o]ng AO | [o]f^ AO | [o] AA
p [ph] F | [pp] P | _[ps] S | _[pn] N | [p] P
q [que]_ K | [qu] K W | [q] K
r _[rh] R | [rr] R | [r] R
s _[sch] SH | [sh] SH | [ssion] SH AH N | #[sion] ZH AH N | [sion] SH AH N | #[sure] ZH ER
s [ssure] SH ER | [sure] SH ER | [ss] S | i[sm]_ Z AH M | #[s]e Z | {yw}[s]_ Z | e[s]_ Z
s gh[s]_ Z | .[s]_ Z | [s] S
t s[tion] CH AH N | [tion] SH AH N | [tial] SH AH L | [tious] SH AH S | [tient] SH AH N T
t #[ti]a SH | [tch] CH | [th]e_ DH | #[th]er DH | [th] TH | [tt] T | [t]ure CH | s[t]en_ -
t [t] T
u _[un]i Y UW N | _[un] AH N | @[u]^% UW | [u]^% Y UW | @[u]^# UW | [u]^# Y UW | #:[ure]_ ER
u [ure] Y UH R
u [ur]# UH R | [ur] ER | [ui] UW | [uy] AY | @[ue]_ UW | [ue]_ Y UW | [u]_ UW | [u] AH
v [vv] V | [v] V
w _[wr] R | _[wh]o HH | [wh] W | [w] W
x _[x] Z | [x] K S
y _[y]# Y | _:[y]_ AY | #:[y]_ IY | [y]# Y | [y]^% AY | [y]^# AY | [y] IH
z [zz] Z | [z] Z
"""

_CLASSES = {
    "_": " ",
    "#": "[aeiouy]+",
    ":": "[b-df-hj-np-tv-xz]*",
    "^": "[b-df-hj-np-tv-xz]",
    ".": "[bdvgjlmnrwz]",
    "+": "[eiy]",
    "&": "(?:ch|sh|[scgzxj])",
    "@": "(?:th|ch|sh|[tsrdlzjn])",
    "%": "(?:e(?:s|d|r|rs|ly|ment|ments|ness|ful|less|n)?|ings?|les?)(?= )",
}

_RULE = re.compile(r"^(?P<left>[^\[]*)\[(?P<group>[a-z]+)\](?P<right>\S*) (?P<out>.+)$")
_Rule = tuple[re.Pattern[str], str, re.Pattern[str], tuple[str, ...]]


def _context(text: str) -> str:
    out = []
    i = 0
    while i < len(text):
        ch = text[i]
        if ch == "{":
            end = text.index("}", i)
            out.append(f"[{text[i + 1 : end]}]")
            i = end + 1
            continue
        out.append(_CLASSES.get(ch, re.escape(ch)))
        i += 1
    return "".join(out)


def _compile(table: str) -> MappingProxyType[str, tuple[_Rule, ...]]:
    rules: dict[str, list[_Rule]] = {}
    for line in table.strip().splitlines():
        letter, body = line.split(" ", 1)
        for text in body.split(" | "):
            m = _RULE.match(text.strip())
            if m is None:  # pragma: no cover - a typo in the table above
                raise ValueError(f"bad letter-to-sound rule {text!r}")
            out = tuple(p for p in m["out"].split() if p != "-")
            left = re.compile("(?:" + _context(m["left"]) + ")$")
            right = re.compile(_context(m["right"]))
            rules.setdefault(letter, []).append((left, m["group"], right, out))
    return MappingProxyType({k: tuple(v) for k, v in rules.items()})


RULES = _compile(_RULES)


_Candidate = tuple[re.Pattern[str] | None, str, re.Pattern[str] | None, tuple[str, ...]]


def _by_next(
    rules: MappingProxyType[str, tuple[_Rule, ...]],
) -> dict[str, dict[str, tuple[_Candidate, ...]]]:
    """Each letter's rules that can match before each next character (a-z or the word's end):
    a one-letter group always, a longer one only when its second letter is that character;
    in the table's order, so the first match is the same. An empty context is None (nothing
    to test: a search for an empty left context would scan the word up to the letter)."""
    ahead = "abcdefghijklmnopqrstuvwxyz "

    def candidate(rule: _Rule) -> _Candidate:
        left, group, right, phonemes = rule
        return (
            None if left.pattern == "(?:)$" else left,
            group,
            None if right.pattern == "" else right,
            phonemes,
        )

    return {
        letter: {
            d: tuple(candidate(r) for r in group_rules if len(r[1]) == 1 or r[1][1] == d)
            for d in ahead
        }
        for letter, group_rules in rules.items()
    }


_BY_NEXT = _by_next(RULES)

_FINAL_STRESS = ("ee", "eer", "oon", "oo", "ique", "ette", "esque", "ade")
_PENULT_STRESS = ("tion", "sion", "cian", "tial", "cial", "tious", "cious", "ic", "ics")
_REDUCIBLE = frozenset(("AE", "AA", "AO", "EH"))
_FOLD = str.maketrans({"æ": "ae", "œ": "oe", "ø": "o", "ð": "th", "þ": "th", "ł": "l", "đ": "d"})


def _normalize(word: str) -> str:
    """``word`` folded to the letters a-z (accents dropped); UnsupportedError if none remain."""
    if not isinstance(word, str) or not word.strip():
        raise ValidationError(f"word: expected a non-empty string, got {word!r}")
    folded = unicodedata.normalize("NFKD", word.casefold().translate(_FOLD))
    letters = "".join(ch for ch in folded if "a" <= ch <= "z")
    if not letters:
        raise UnsupportedError(f"word {word!r}: letter-to-sound rules read only the letters a-z")
    return letters


def _apply(letters: str) -> list[tuple[int, str]]:
    """``(letter index, phoneme)`` pairs: each phoneme with the index of its group's letter."""
    padded = f" {letters} "
    out: list[tuple[int, str]] = []
    i = 1
    while i < len(padded) - 1:
        for left, group, right, phonemes in _BY_NEXT[padded[i]][padded[i + 1]]:
            if (
                padded.startswith(group, i)
                and (left is None or left.search(padded, 0, i))
                and (right is None or right.match(padded, i + len(group)))
            ):
                out.extend((i - 1, p) for p in phonemes)
                i += len(group)
                break
        else:  # pragma: no cover - every letter's last rule matches anywhere
            i += 1
    return out


_SUFFIXES = (
    "ingly", "ings", "ing", "edly", "ed", "ers", "er", "est", "ness", "ments", "ment", "less",
    "fully", "ful", "ly", "es", "s",
)  # fmt: skip
_PREFIXES = ("be", "de", "re", "pre", "ex", "dis", "mis", "un", "con", "ad", "ob", "a")


def _stem_end(letters: str) -> int:
    end = len(letters)
    for _ in range(2):
        for suffix in _SUFFIXES:
            if not letters.endswith(suffix, 0, end):
                continue
            stem = letters[: end - len(suffix)]
            if len(stem) >= 3 and any(c in "aeiouy" for c in stem):
                end -= len(suffix)
                break
    return end


def _is_prefix(stem: str, prefix: str) -> bool:
    """``stem`` starts with the unstressed prefix ``prefix`` followed by a consonant."""
    rest = stem[len(prefix) :]
    return stem.startswith(prefix) and len(rest) > 2 and rest[0] not in "aeiouy"


def _primary(stem: str, n: int) -> int:
    """Which of the ``n`` syllables of ``stem`` (the word less its inflections) is stressed."""
    if n == 1:
        return 0
    if stem.endswith(_FINAL_STRESS):
        return n - 1
    if stem.endswith(_PENULT_STRESS):
        return n - 2
    if n == 2:
        return 1 if any(_is_prefix(stem, p) for p in _PREFIXES) else 0
    return n - 3


def _stress(letters: str, pairs: list[tuple[int, str]]) -> tuple[tuple[str, ...], tuple[int, ...]]:
    forms = [p for _, p in pairs]
    vowels = [k for k, p in enumerate(forms) if "/" in p or p in VOWEL_PHONEMES]
    if not vowels:
        return tuple(forms), tuple(-1 for _ in forms)
    end = _stem_end(letters)
    stem_vowels = [k for k in vowels if pairs[k][0] < end] or vowels
    primary = vowels.index(stem_vowels[_primary(letters[:end], len(stem_vowels))])
    levels = [0] * len(vowels)
    levels[primary] = 1
    if primary >= 2:
        levels[primary - 2] = 2
    out: list[str] = []
    stress: list[int] = []
    at = dict(zip(vowels, levels, strict=True))
    for k, form in enumerate(forms):
        level = at.get(k, -1)
        if "/" in form:
            strong, weak = form.split("/")
            form = strong if level > 0 else weak
        elif (
            level == 0
            and form in _REDUCIBLE
            and not (form == "AA" and forms[k + 1 : k + 2] == ["R"])
        ):
            form = "AH"
        for p in form.split("+"):
            out.append(p)
            stress.append(level if p in VOWEL_PHONEMES else -1)
    return tuple(out), tuple(stress)


def spell(word: str) -> tuple[tuple[str, ...], tuple[int, ...]]:
    """``word`` read letter by letter (``BVH`` -> B IY V IY EY CH), the last letter stressed."""
    letters = _normalize(word)
    phonemes: list[str] = []
    stress: list[int] = []
    for k, ch in enumerate(letters):
        level = 1 if k == len(letters) - 1 else 2
        for p in LETTER_NAMES[ch]:
            phonemes.append(p)
            stress.append(level if p in VOWEL_PHONEMES else -1)
    return tuple(phonemes), tuple(stress)


def letters_to_phonemes(word: str) -> tuple[tuple[str, ...], tuple[int, ...]]:
    """ARPAbet phonemes (no stress digits) of ``word`` and a stress per phoneme.

    Stress is 0, 1 or 2 for vowels and -1 for consonants. Accented letters are read without
    their accents; a word with no vowel letter is spelled (:func:`spell`). Never empty.
    """
    letters = _normalize(word)
    if not any(ch in "aeiouy" for ch in letters):
        return spell(letters)
    phonemes = _apply(letters)
    if not any("/" in p or p in VOWEL_PHONEMES for _, p in phonemes):
        return spell(letters)
    return _stress(letters, phonemes)
