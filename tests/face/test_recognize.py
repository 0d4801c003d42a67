"""Phoneme recognition with PocketSphinx, on speech synthesized by espeak-ng.

The reference is what was said: "hello world" is HH AH L OW W ER L D in the CMU pronouncing
dictionary. Recognition without a transcript is a guess, so those tests assert only robust
facts (silence at the padded ends, speech phones inside the speech, some expected classes);
forced alignment must return exactly the dictionary phonemes, in order, inside the speech.
Skipped where pocketsphinx or the espeak-ng program is missing.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
import wave
from pathlib import Path

import numpy as np
import pytest

from armatura.errors import UnsupportedError, ValidationError
from armatura.face.recognize import recognize_phonemes
from armatura.face.visemes import viseme_of

PAD = 0.3  # seconds of silence added before and after the synthesized speech


@pytest.fixture(scope="module")
def hello(tmp_path_factory: pytest.TempPathFactory) -> tuple[np.ndarray, float]:
    pytest.importorskip("pocketsphinx")
    if shutil.which("espeak-ng") is None:
        pytest.skip("espeak-ng is not installed (apt-get install espeak-ng)")
    path = tmp_path_factory.mktemp("speech") / "hello.wav"
    subprocess.run(["espeak-ng", "-w", str(path), "hello world"], check=True, timeout=60)
    with wave.open(str(path), "rb") as w:
        assert w.getsampwidth() == 2 and w.getnchannels() == 1
        rate = float(w.getframerate())
        x = np.frombuffer(w.readframes(w.getnframes()), "<i2") / 32768.0
    pad = np.zeros(int(PAD * rate))
    return np.concatenate([pad, x, pad]), rate


def speech_span(x: np.ndarray, rate: float) -> tuple[float, float]:
    loud = np.flatnonzero(np.abs(x) > 0.01)
    return loud[0] / rate, (loud[-1] + 1) / rate


def test_recognized_phones_lie_in_the_speech(hello: tuple[np.ndarray, float]) -> None:
    x, rate = hello
    t = recognize_phonemes(x, rate)
    first, last = speech_span(x, rate)
    assert len(t) >= 5
    assert t.labels[0] == "sil" and t.labels[-1] == "sil"
    assert 0 <= t.starts[0] and t.duration <= x.size / rate + 1e-9
    spoken = [i for i, p in enumerate(t.labels) if p != "sil"]
    assert len(spoken) >= 4
    assert t.starts[spoken[0]] >= first - 0.1 and t.ends[spoken[-1]] <= last + 0.1
    visemes = {viseme_of(t.labels[i]) for i in spoken}
    assert visemes & {"nn", "ou", "oh"}  # the L, W and OW of "hello world"


def test_forced_alignment_gives_the_dictionary_phonemes(hello: tuple[np.ndarray, float]) -> None:
    x, rate = hello
    t = recognize_phonemes(x, rate, text="Hello, world!")
    spoken = [(p, s, e) for p, s, e in zip(t.labels, t.starts, t.ends, strict=True) if p != "sil"]
    assert [p for p, _s, _e in spoken] in (
        ["HH", "AH", "L", "OW", "W", "ER", "L", "D"],
        ["HH", "EH", "L", "OW", "W", "ER", "L", "D"],
    )
    first, last = speech_span(x, rate)
    assert spoken[0][1] >= first - 0.1 and spoken[-1][2] <= last + 0.1
    assert all(e > s for _p, s, e in spoken)
    assert {viseme_of(p) for p, _s, _e in spoken} >= {"nn", "ou", "RR", "DD"}


def test_resampling_does_not_change_alignment(hello: tuple[np.ndarray, float]) -> None:
    from scipy.signal import resample_poly

    x, rate = hello
    a = recognize_phonemes(x, rate, text="hello world")
    b = recognize_phonemes(resample_poly(x, 320, 147), 48000.0, text="hello world")
    assert a.labels == b.labels
    np.testing.assert_allclose(a.starts, b.starts, atol=0.03)


def test_silence_only() -> None:
    pytest.importorskip("pocketsphinx")
    t = recognize_phonemes(np.zeros(16000), 16000.0)
    assert t.labels == ("sil",) and (t.starts[0], t.ends[0]) == (0.0, 1.0)


def test_empty_samples() -> None:
    pytest.importorskip("pocketsphinx")
    assert len(recognize_phonemes(np.zeros(0), 16000.0)) == 0


def test_unknown_word() -> None:
    pytest.importorskip("pocketsphinx")
    with pytest.raises(ValidationError, match=r"text: expected words of the CMU.*'qxzvbn'"):
        recognize_phonemes(np.zeros(16000), 16000.0, text="hello qxzvbn")


def test_missing_pocketsphinx(monkeypatch: pytest.MonkeyPatch) -> None:
    import armatura.face

    monkeypatch.delitem(sys.modules, "armatura.face._sphinx", raising=False)
    monkeypatch.delattr(armatura.face, "_sphinx", raising=False)
    monkeypatch.setitem(sys.modules, "pocketsphinx", None)
    with pytest.raises(UnsupportedError, match=r'pip install "armatura\[speech\]"'):
        recognize_phonemes(np.zeros(100), 16000.0)


@pytest.mark.parametrize(
    ("samples", "rate", "text", "message"),
    [
        (np.zeros((10, 2)), 16000.0, None, "samples: expected shape"),
        (np.array([0.0, np.inf]), 16000.0, None, "samples: expected finite"),
        (np.zeros(10), 100.0, None, "rate: expected a sample rate >= 1000"),
        (np.zeros(10), float("nan"), None, "rate: expected"),
        (np.zeros(10), 16000.0, " ,.! ", "text: expected at least one word"),
    ],
    ids=["stereo", "inf", "low-rate", "nan-rate", "no-words"],
)
def test_bad_arguments(samples: np.ndarray, rate: float, text: str | None, message: str) -> None:
    with pytest.raises(ValidationError, match=message):
        recognize_phonemes(samples, rate, text=text)


def test_module_is_the_only_pocketsphinx_importer() -> None:
    src = Path(__file__).resolve().parents[2] / "src" / "armatura"
    importers = [
        p.name
        for p in src.rglob("*.py")
        if "from pocketsphinx" in p.read_text() or "import pocketsphinx" in p.read_text()
    ]
    assert importers == ["_sphinx.py"]
