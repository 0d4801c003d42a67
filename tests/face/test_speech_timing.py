"""Speaking-rate model: Klatt durations by hand, rate scaling, pauses, errors."""

from __future__ import annotations

import numpy as np
import pytest

from armatura.errors import ValidationError
from armatura.face.lipsync import viseme_weights
from armatura.face.speech_timing import klatt_durations, timings_from_words
from armatura.face.timings import Word
from armatura.face.visemes import PHONEME_VISEME, VISEME_SETS


def W(text: str, phonemes: str, stress: tuple[int, ...], punctuation: str = "") -> Word:
    return Word(text, tuple(phonemes.split()), stress, punctuation=punctuation)


# "The quick brown fox jumps over the lazy dog, and then it runs far away into the
# dark green woods." (20 words), CMUdict pronunciations and stress
SENTENCE = [
    W("the", "DH AH", (-1, 0)),
    W("quick", "K W IH K", (-1, -1, 1, -1)),
    W("brown", "B R AW N", (-1, -1, 1, -1)),
    W("fox", "F AA K S", (-1, 1, -1, -1)),
    W("jumps", "JH AH M P S", (-1, 1, -1, -1, -1)),
    W("over", "OW V ER", (1, -1, 0)),
    W("the", "DH AH", (-1, 0)),
    W("lazy", "L EY Z IY", (-1, 1, -1, 0)),
    W("dog", "D AO G", (-1, 1, -1), ","),
    W("and", "AH N D", (0, -1, -1)),
    W("then", "DH EH N", (-1, 1, -1)),
    W("it", "IH T", (1, -1)),
    W("runs", "R AH N Z", (-1, 1, -1, -1)),
    W("far", "F AA R", (-1, 1, -1)),
    W("away", "AH W EY", (0, -1, 1)),
    W("into", "IH N T UW", (1, -1, -1, 0)),
    W("the", "DH AH", (-1, 0)),
    W("dark", "D AA R K", (-1, 1, -1, -1)),
    W("green", "G R IY N", (-1, -1, 1, -1)),
    W("woods", "W UH D Z", (-1, 1, -1, -1), "."),
]


def _speech_time(timings) -> float:
    spoken = np.array([label != "sil" for label in timings.labels])
    return float(np.sum((timings.ends - timings.starts)[spoken]))


def _pauses(timings) -> list[float]:
    return [
        float(e - s)
        for label, s, e in zip(timings.labels, timings.starts, timings.ends, strict=True)
        if label == "sil"
    ]


def test_klatt_single_syllable_by_hand() -> None:
    # "pat", phrase-final: P word-initial 90; AE stressed, final rhyme x1.4: 80 + 150*1.4;
    # T non-initial x0.85, final rhyme x1.4: 50 + 25*0.85*1.4 (Klatt 1979 table and rules)
    got = klatt_durations(W("pat", "P AE T", (-1, 1, -1)), phrase_final=True)
    np.testing.assert_allclose(got, [90.0, 290.0, 79.75])
    # not phrase-final: no lengthening
    got = klatt_durations(W("pat", "P AE T", (-1, 1, -1)))
    np.testing.assert_allclose(got, [90.0, 230.0, 71.25])


def test_klatt_two_syllables_by_hand() -> None:
    # "hello" HH AH0 L OW1, phrase-final
    got = klatt_durations(W("hello", "HH AH L OW", (-1, 0, -1, 1)), phrase_final=True)
    hh = 80.0
    ah = 30.0 + (140.0 - 30.0) * 0.85 * 0.8 * 0.7  # non-final, polysyllabic, unstressed:
    # Klatt halves MINDUR (60 -> 30) and applies PRCNT to INHDUR - MINDUR
    ll = 40.0 + 40.0 * 0.85  # non-initial consonant
    ow = 80.0 + 140.0 * 0.8 * 1.4  # polysyllabic, phrase-final rhyme
    np.testing.assert_allclose(got, [hh, ah, ll, ow])


def test_klatt_cluster_shortening_by_hand() -> None:
    # "fox" F AA1 K S: K and S are a cluster (x0.7) and non-initial (x0.85)
    got = klatt_durations(W("fox", "F AA K S", (-1, 1, -1, -1)))
    np.testing.assert_allclose(got, [100.0, 240.0, 60 + 20 * 0.85 * 0.7, 60 + 45 * 0.85 * 0.7])


@pytest.mark.parametrize("rate", [100.0, 150.0, 200.0])
def test_speaking_rate_matches_words_per_minute(rate) -> None:
    timings = timings_from_words(SENTENCE, rate=rate)
    expected = 60.0 * len(SENTENCE) / rate
    assert _speech_time(timings) == pytest.approx(expected, rel=0.03)


def test_stressed_vowel_longer_than_unstressed() -> None:
    stressed = timings_from_words([W("a", "AH", (1,))], lead=0, tail=0, rate=150)
    unstressed = timings_from_words([W("a", "AH", (0,)), W("a", "AH", (1,))], lead=0, tail=0)
    # within one utterance the two AHs share the rate scale; compare there
    durations = unstressed.ends - unstressed.starts
    assert durations[1] > 1.3 * durations[0]
    assert stressed.labels == ("AH",)


def test_long_vowels_longer_than_lax_and_stops_short() -> None:
    word = W("x", "T IH T IY T AY", (-1, 1, -1, 1, -1, 1))
    d = klatt_durations(word)
    t_, ih, iy, ay = d[2], d[1], d[3], d[5]
    assert ay > iy > ih > t_


def test_pause_after_comma_and_period() -> None:
    words = [W("yes", "Y EH S", (-1, 1, -1), ","), W("no", "N OW", (-1, 1), "."),
             W("ok", "OW K EY", (1, -1, 1))]  # fmt: skip
    timings = timings_from_words(words, rate=150, lead=0.1, tail=0.2)
    pauses = _pauses(timings)
    assert pauses[0] == pytest.approx(0.1)  # lead
    assert 0.2 <= pauses[1] <= 0.3  # comma
    assert 0.4 <= pauses[2] <= 0.5  # period
    assert pauses[3] == pytest.approx(0.2)  # tail
    assert len(pauses) == 4


def test_no_pause_without_punctuation_and_none_after_last_word() -> None:
    words = [W("go", "G OW", (-1, 1)), W("now", "N AW", (-1, 1), "!")]
    timings = timings_from_words(words, lead=0.0, tail=0.0)
    assert "sil" not in timings.labels


def test_pauses_scale_mildly_with_rate() -> None:
    words = [W("yes", "Y EH S", (-1, 1, -1), ","), W("no", "N OW", (-1, 1))]
    slow = _pauses(timings_from_words(words, rate=150, lead=0, tail=0))[0]
    fast = _pauses(timings_from_words(words, rate=300, lead=0, tail=0))[0]
    assert fast == pytest.approx(slow * np.sqrt(0.5))


def test_phrase_final_lengthening_before_punctuation() -> None:
    plain = timings_from_words([W("dog", "D AO G", (-1, 1, -1)), W("a", "AH", (1,))])
    comma = timings_from_words([W("dog", "D AO G", (-1, 1, -1), ","), W("a", "AH", (1,))])
    i = plain.labels.index("AO")
    d_plain = plain.ends[i] - plain.starts[i]
    d_comma = comma.ends[i] - comma.starts[i]
    # the same relative durations except the lengthened rhyme; compare against the onset D
    ratio_plain = d_plain / (plain.ends[i - 1] - plain.starts[i - 1])
    ratio_comma = d_comma / (comma.ends[i - 1] - comma.starts[i - 1])
    assert ratio_comma == pytest.approx(ratio_plain * (100 + 140 * 1.4) / 240)


def test_start_lead_and_contiguity() -> None:
    timings = timings_from_words(SENTENCE[:3], start=1.5, lead=0.25, tail=0.5)
    assert timings.starts[0] == pytest.approx(1.5)
    assert timings.labels[0] == "sil" and timings.ends[0] == pytest.approx(1.75)
    assert timings.labels[-1] == "sil"
    assert timings.ends[-1] - timings.starts[-1] == pytest.approx(0.5)
    np.testing.assert_allclose(timings.starts[1:], timings.ends[:-1])
    assert timings.alphabet == "arpabet"


def test_words_without_phonemes_do_not_count() -> None:
    words = [W("hi", "HH AY", (-1, 1)), Word("--", (), ()), W("you", "Y UW", (-1, 1))]
    timings = timings_from_words(words, rate=120)
    assert _speech_time(timings) == pytest.approx(60.0 * 2 / 120)


def test_lipsync_of_generated_timings_hits_every_phoneme() -> None:
    timings = timings_from_words(SENTENCE, rate=150)
    durations = timings.ends - timings.starts
    rows = viseme_weights(timings, timings.midpoints)
    names = VISEME_SETS["oculus"]
    long_enough = durations >= 0.04
    assert long_enough.mean() > 0.9
    for row, label, ok in zip(rows, timings.labels, long_enough, strict=True):
        if ok:
            assert names[int(np.argmax(row))] == PHONEME_VISEME["oculus"][label]


@pytest.mark.parametrize("rate", [float("nan"), float("inf"), 39.0, 401.0, -150.0])
def test_bad_rate(rate) -> None:
    with pytest.raises(ValidationError, match="rate"):
        timings_from_words(SENTENCE, rate=rate)


def test_no_words() -> None:
    with pytest.raises(ValidationError, match="words"):
        timings_from_words([])


def test_only_empty_words() -> None:
    with pytest.raises(ValidationError, match="phonemes"):
        timings_from_words([Word("", (), ())])


def test_not_a_word() -> None:
    with pytest.raises(ValidationError, match=r"words\[1\]"):
        timings_from_words([SENTENCE[0], "fox"])  # type: ignore[list-item]


def test_unknown_phoneme() -> None:
    with pytest.raises(ValidationError, match="'QQ'"):
        timings_from_words([W("odd", "AA QQ", (1, -1))])


@pytest.mark.parametrize("name", ["start", "lead", "tail"])
@pytest.mark.parametrize("value", [-0.1, float("nan")])
def test_bad_seconds(name, value) -> None:
    with pytest.raises(ValidationError, match=name):
        timings_from_words(SENTENCE, **{name: value})
