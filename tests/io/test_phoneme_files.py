"""Phoneme timing files: hand-written fixtures in the published formats, and every broken input.

Fixtures follow Praat's "TextGrid file formats" page (long and short text formats, its
example with an IntervalTier and a TextTier "bell"), the Montreal Forced Aligner's TextGrid
output (tiers "words" and "phones", stress-marked ARPAbet, "" and "spn" for silence) and the
TSV and JSON examples of Rhubarb Lip Sync's README. Expected values are read off the fixtures.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from armatura.errors import ParseError, ValidationError
from armatura.face.timings import Timings
from armatura.face.visemes import ARPABET
from armatura.io.phoneme_files import read_timings, write_timings_json

MFA_LONG = """File type = "ooTextFile"
Object class = "TextGrid"

xmin = 0
xmax = 0.9
tiers? <exists>
size = 2
item []:
    item [1]:
        class = "IntervalTier"
        name = "words"
        xmin = 0
        xmax = 0.9
        intervals: size = 3
        intervals [1]:
            xmin = 0
            xmax = 0.12
            text = ""
        intervals [2]:
            xmin = 0.12
            xmax = 0.71
            text = "hello"
        intervals [3]:
            xmin = 0.71
            xmax = 0.9
            text = ""
    item [2]:
        class = "IntervalTier"
        name = "phones"
        xmin = 0
        xmax = 0.9
        intervals: size = 6
        intervals [1]:
            xmin = 0
            xmax = 0.12
            text = ""
        intervals [2]:
            xmin = 0.12
            xmax = 0.2
            text = "HH"
        intervals [3]:
            xmin = 0.2
            xmax = 0.31
            text = "AH0"
        intervals [4]:
            xmin = 0.31
            xmax = 0.45
            text = "L"
        intervals [5]:
            xmin = 0.45
            xmax = 0.71
            text = "OW1"
        intervals [6]:
            xmin = 0.71
            xmax = 0.9
            text = "spn"
"""
# Praat ends each "name = value" line of the long format with a space
MFA_LONG = "\n".join(line + " " if " = " in line else line for line in MFA_LONG.split("\n"))

PRAAT_SHORT = """File type = "ooTextFile"
Object class = "TextGrid"

0
2.3
<exists>
2
"TextTier"
"bell"
0
2.3
2
0.9
"ding"
1.3
"dong ""q"" bell"
"IntervalTier"
"Mary"
0
2.3
3
0
0.7
""
0.7
1.8
"M"
1.8
2.3
"EH1"
"""

RHUBARB_TSV = "0.00\tX\n0.05\tD\n0.27\tC\n0.31\tB\n0.43\tX\n0.47\tX\n"
RHUBARB_JSON = """{
  "metadata": {
    "soundFile": "C:\\\\Users\\\\Daniel\\\\Desktop\\\\av\\\\sounds\\\\hello.wav",
    "duration": 0.47
  },
  "mouthCues": [
    { "start": 0.00, "end": 0.05, "value": "X" },
    { "start": 0.05, "end": 0.27, "value": "D" },
    { "start": 0.27, "end": 0.31, "value": "C" },
    { "start": 0.31, "end": 0.43, "value": "B" },
    { "start": 0.43, "end": 0.47, "value": "X" }
  ]
}
"""


def write(tmp_path: Path, name: str, body: str | bytes) -> Path:
    path = tmp_path / name
    path.write_bytes(body.encode("utf-8") if isinstance(body, str) else body)
    return path


def test_mfa_long_textgrid_reads_phones_tier(tmp_path: Path) -> None:
    t = read_timings(write(tmp_path, "hello.TextGrid", MFA_LONG))
    assert t.labels == ("sil", "HH", "AH", "L", "OW", "sil")
    np.testing.assert_array_equal(t.starts, [0, 0.12, 0.2, 0.31, 0.45, 0.71])
    np.testing.assert_array_equal(t.ends, [0.12, 0.2, 0.31, 0.45, 0.71, 0.9])
    assert t.alphabet == "arpabet"


def test_textgrid_utf16_as_praat_writes_it(tmp_path: Path) -> None:
    t = read_timings(write(tmp_path, "hello.TextGrid", MFA_LONG.encode("utf-16")))
    assert t.labels == ("sil", "HH", "AH", "L", "OW", "sil")


def test_praat_short_textgrid_skips_text_tier(tmp_path: Path) -> None:
    t = read_timings(write(tmp_path, "mary.TextGrid", PRAAT_SHORT))
    assert t.labels == ("sil", "M", "EH")
    np.testing.assert_array_equal(t.starts, [0, 0.7, 1.8])
    np.testing.assert_array_equal(t.ends, [0.7, 1.8, 2.3])


def test_textgrid_named_tier(tmp_path: Path) -> None:
    text = MFA_LONG.replace('"hello"', '"HH"')
    t = read_timings(write(tmp_path, "a.TextGrid", text), tier="words")
    assert t.labels == ("sil", "HH", "sil")


def test_textgrid_unknown_tier(tmp_path: Path) -> None:
    with pytest.raises(ParseError, match="no IntervalTier named 'syllables'"):
        read_timings(write(tmp_path, "a.TextGrid", MFA_LONG), tier="syllables")


def test_textgrid_unknown_tier_class(tmp_path: Path) -> None:
    text = PRAAT_SHORT.replace('"TextTier"', '"PointTier"')
    with pytest.raises(ParseError, match=r"a\.TextGrid:8: expected \"IntervalTier\""):
        read_timings(write(tmp_path, "a.TextGrid", text))


def test_textgrid_truncated(tmp_path: Path) -> None:
    text = MFA_LONG[: MFA_LONG.index("intervals [5]")]
    with pytest.raises(ParseError, match="size") as err:
        read_timings(write(tmp_path, "a.TextGrid", text))
    assert err.value.line == 32  # the 'intervals: size = 6' line that promises too much


def test_textgrid_truncated_mid_interval(tmp_path: Path) -> None:
    text = PRAAT_SHORT[: PRAAT_SHORT.rindex('"EH1"')]
    with pytest.raises(ParseError, match=r"size|end of file"):
        read_timings(write(tmp_path, "a.TextGrid", text))


def test_textgrid_huge_size(tmp_path: Path) -> None:
    text = MFA_LONG.replace("intervals: size = 6", "intervals: size = 999999999")
    with pytest.raises(ParseError, match="999999999, but the file holds at most") as err:
        read_timings(write(tmp_path, "a.TextGrid", text))
    assert err.value.line == 32


def test_textgrid_huge_tier_count(tmp_path: Path) -> None:
    text = MFA_LONG.replace("size = 2", "size = 123456789012")
    with pytest.raises(ParseError, match="number of tiers"):
        read_timings(write(tmp_path, "a.TextGrid", text))


def test_textgrid_not_text_file(tmp_path: Path) -> None:
    text = MFA_LONG.replace('"ooTextFile"', '"ooBinaryFile"')
    with pytest.raises(ParseError, match="ooTextFile"):
        read_timings(write(tmp_path, "a.TextGrid", text))


def test_textgrid_non_number(tmp_path: Path) -> None:
    text = MFA_LONG.replace("xmax = 0.31", 'xmax = "soon"')
    with pytest.raises(ParseError, match="expected an interval's xmax") as err:
        read_timings(write(tmp_path, "a.TextGrid", text))
    assert err.value.line == 43


def test_textgrid_end_before_start(tmp_path: Path) -> None:
    text = MFA_LONG.replace("xmax = 0.31", "xmax = 0.1")
    with pytest.raises(ParseError, match="before it starts") as err:
        read_timings(write(tmp_path, "a.TextGrid", text))
    assert err.value.line == 44  # the interval's text line


def test_textgrid_unknown_phoneme(tmp_path: Path) -> None:
    with pytest.raises(ParseError, match="expected an ARPAbet phoneme or silence, got 'ɑː'"):
        read_timings(write(tmp_path, "a.TextGrid", MFA_LONG.replace('"OW1"', '"ɑː"')))


def test_textgrid_unterminated_string(tmp_path: Path) -> None:
    with pytest.raises(ParseError, match="unterminated string"):
        read_timings(write(tmp_path, "a.TextGrid", PRAAT_SHORT + '"open'))


def test_rhubarb_tsv_matches_its_json_export(tmp_path: Path) -> None:
    tsv = read_timings(write(tmp_path, "hello.tsv", RHUBARB_TSV))
    js = read_timings(write(tmp_path, "hello.json", RHUBARB_JSON))
    assert tsv.alphabet == js.alphabet == "rhubarb"
    assert tsv.labels == ("X", "D", "C", "B", "X", "X")
    # the final end-of-recording cue lasts zero seconds; the rest is Rhubarb's JSON
    assert (tsv.starts[-1], tsv.ends[-1]) == (0.47, 0.47)
    assert tsv.labels[:-1] == js.labels
    np.testing.assert_array_equal(tsv.starts[:-1], js.starts)
    np.testing.assert_array_equal(tsv.ends[:-1], js.ends)


def test_rhubarb_tsv_bad_shape(tmp_path: Path) -> None:
    with pytest.raises(ParseError, match=r"a\.tsv:3:6: expected A-H or X, got 'Q'"):
        read_timings(write(tmp_path, "a.tsv", "0.00\tX\n0.05\tD\n0.27\tQ\n"))


def test_rhubarb_tsv_non_number(tmp_path: Path) -> None:
    with pytest.raises(ParseError, match=r"a\.tsv:2:1: expected a time in seconds, got 'abc'"):
        read_timings(write(tmp_path, "a.tsv", "0.00\tX\nabc\tD\n"))


def test_rhubarb_tsv_time_backwards(tmp_path: Path) -> None:
    with pytest.raises(ParseError, match=r"a\.tsv:3:1: time 0.1 s is before"):
        read_timings(write(tmp_path, "a.tsv", "0.00\tX\n0.2\tD\n0.1\tC\n"))


def test_rhubarb_tsv_extra_field(tmp_path: Path) -> None:
    with pytest.raises(ParseError, match=r"a\.tsv:1:8: expected 'time<TAB>mouth shape'"):
        read_timings(write(tmp_path, "a.tsv", "0.00\tX\tY\n"))


def test_json_list_with_words(tmp_path: Path) -> None:
    doc = [
        {"word": "hi", "start": 0.1, "end": 0.4},
        {"phoneme": "HH", "start": 0.1, "end": 0.2},
        {"label": "AY1", "start": 0.2, "end": 0.4},
    ]
    t = read_timings(write(tmp_path, "hi.json", json.dumps(doc)))
    assert t.labels == ("HH", "AY")
    np.testing.assert_array_equal(t.starts, [0.1, 0.2])


@pytest.mark.parametrize(
    ("entry", "pointer", "message"),
    [
        ({"start": 0, "end": 1}, "/phonemes/1", "missing field 'phoneme'"),
        ({"phoneme": "AA", "end": 1}, "/phonemes/1", "missing field 'start'"),
        ({"phoneme": "AA", "start": "0.5", "end": 1}, "/phonemes/1/start", "expected a number"),
        ({"phoneme": "AA", "start": True, "end": 1}, "/phonemes/1/start", "expected a number"),
        ({"phoneme": 7, "start": 0.5, "end": 1}, "/phonemes/1/phoneme", "expected a string"),
        ({"phoneme": "AA", "start": 0.5, "end": 0.4}, "/phonemes/1/start", "before it starts"),
        ({"phoneme": "AA", "start": 0.05, "end": 1}, "/phonemes/1/start", "overlapping"),
        ({"phoneme": "QQ", "start": 0.5, "end": 1}, "/phonemes/1/start", "got 'QQ'"),
        ("AA", "/phonemes/1", "expected an object"),
    ],
    ids=["no-label", "no-start", "string-time", "bool-time", "number-label", "end-before-start",
         "overlapping", "unknown-phoneme", "not-object"],
)  # fmt: skip
def test_json_bad_entry(tmp_path: Path, entry: object, pointer: str, message: str) -> None:
    doc = {"phonemes": [{"phoneme": "M", "start": 0.0, "end": 0.1}, entry]}
    with pytest.raises(ParseError, match=message) as err:
        read_timings(write(tmp_path, "a.json", json.dumps(doc)))
    assert err.value.pointer == pointer


def test_json_negative_time(tmp_path: Path) -> None:
    doc = [{"phoneme": "M", "start": -0.1, "end": 0.1}]
    with pytest.raises(ParseError, match="negative start time") as err:
        read_timings(write(tmp_path, "a.json", json.dumps(doc)))
    assert err.value.pointer == "/0/start"


def test_json_nan_time(tmp_path: Path) -> None:
    with pytest.raises(ParseError, match="NaN is not a number"):
        read_timings(write(tmp_path, "a.json", '[{"phoneme": "M", "start": NaN, "end": 1}]'))


def test_json_malformed(tmp_path: Path) -> None:
    with pytest.raises(ParseError, match=r"a\.json:2:\d+: malformed JSON"):
        read_timings(write(tmp_path, "a.json", '[{"phoneme": "M",\n "start": 0,, "end": 1}]'))


def test_json_wrong_top_level(tmp_path: Path) -> None:
    with pytest.raises(ParseError, match='an object with "phonemes"'):
        read_timings(write(tmp_path, "a.json", '{"cues": []}'))


def test_json_phonemes_not_array(tmp_path: Path) -> None:
    with pytest.raises(ParseError, match="expected an array") as err:
        read_timings(write(tmp_path, "a.json", '{"phonemes": {"a": 1}}'))
    assert err.value.pointer == "/phonemes"


def test_json_bad_alphabet(tmp_path: Path) -> None:
    with pytest.raises(ParseError, match="expected 'arpabet' or 'rhubarb'"):
        read_timings(write(tmp_path, "a.json", '{"alphabet": "ipa", "phonemes": []}'))


@pytest.mark.parametrize("name", ["a.json", "a.tsv", "a.TextGrid"])
def test_empty_file(tmp_path: Path, name: str) -> None:
    with pytest.raises(ParseError, match="empty file"):
        read_timings(write(tmp_path, name, " \n"))


def test_missing_file(tmp_path: Path) -> None:
    with pytest.raises(ParseError, match="no such file"):
        read_timings(tmp_path / "nothing.json")


def test_non_utf8(tmp_path: Path) -> None:
    with pytest.raises(ParseError, match=r"a\.tsv:2:6: expected UTF-8 text, got byte 0xff"):
        read_timings(write(tmp_path, "a.tsv", b"0.00\tX\n0.05\t\xff\n"))


def test_nul_bytes(tmp_path: Path) -> None:
    with pytest.raises(ParseError, match=r"a\.TextGrid:2:\d+: NUL character"):
        read_timings(write(tmp_path, "a.TextGrid", MFA_LONG.replace("Object", "Ob\x00ject")))


def test_content_sniffing_without_suffix(tmp_path: Path) -> None:
    assert len(read_timings(write(tmp_path, "grid", MFA_LONG))) == 6
    assert read_timings(write(tmp_path, "cues", RHUBARB_JSON)).alphabet == "rhubarb"
    assert read_timings(write(tmp_path, "cues2", RHUBARB_TSV)).labels[1] == "D"


def test_write_rejects_non_timings(tmp_path: Path) -> None:
    with pytest.raises(ValidationError, match="timings: expected Timings"):
        write_timings_json(tmp_path / "a.json", [("AA", 0, 1)])  # type: ignore[arg-type]


def test_write_rhubarb_is_rhubarb_json(tmp_path: Path) -> None:
    t = read_timings(write(tmp_path, "in.json", RHUBARB_JSON))
    out = write_timings_json(tmp_path / "out.json", t)
    doc = json.loads(out.read_text())
    assert doc["mouthCues"][1] == {"start": 0.05, "end": 0.27, "value": "D"}


times = st.lists(st.floats(0, 100, allow_nan=False), min_size=0, max_size=20).map(sorted)


@settings(max_examples=40, deadline=None)
@given(times, st.data(), st.sampled_from(["arpabet", "rhubarb"]))
def test_json_round_trip_is_exact(edges: list[float], data: st.DataObject, alphabet: str) -> None:
    import tempfile

    names = [*sorted(ARPABET), "sil"] if alphabet == "arpabet" else list("ABCDEFGHX")
    n = len(edges) // 2
    labels = tuple(data.draw(st.sampled_from(names)) for _ in range(n))
    t = Timings(labels, np.array(edges[0 : 2 * n : 2]), np.array(edges[1 : 2 * n : 2]), alphabet)  # type: ignore[arg-type]
    with tempfile.TemporaryDirectory() as tmp:
        back = read_timings(write_timings_json(Path(tmp) / "t.json", t))
    assert back.labels == t.labels and back.alphabet == t.alphabet
    np.testing.assert_array_equal(back.starts, t.starts)
    np.testing.assert_array_equal(back.ends, t.ends)
