"""``armatura lipsync``: real files out, read back independently (pygltflib, Blender, imageio,
the Khronos validator), and one-line errors."""

from __future__ import annotations

import json
import math
import shutil
import subprocess
import wave
from pathlib import Path
from typing import Any

import imageio.v3 as iio
import numpy as np
import pytest
from pygltflib import GLTF2

from armatura.face.visemes import OCULUS_ARKIT, PHONEME_VISEME
from armatura.io.gltf.writer import write
from armatura.scene.model import Asset, Mesh, MorphTarget, Primitive
from armatura.skeleton import Skeleton
from assets import TEST_DATA
from cli_run import run_cli

SENTENCE = "Hello there, welcome to the lab"
DATA = TEST_DATA / "gltf"
FPS = 30


def _accessor(gltf: GLTF2, blob: bytes, index: int) -> np.ndarray:
    acc = gltf.accessors[index]
    view = gltf.bufferViews[acc.bufferView]
    width = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4}[acc.type]
    assert acc.componentType == 5126  # FLOAT
    start = (view.byteOffset or 0) + (acc.byteOffset or 0)
    data = np.frombuffer(blob, dtype="<f4", count=acc.count * width, offset=start)
    return data.reshape(acc.count, width).astype(np.float64)


def weight_track(path: Path) -> tuple[list[str], np.ndarray, np.ndarray]:
    """``(target names, times (K,), weights (K, M))`` of the first weights channel, read with
    pygltflib (not armatura's reader)."""
    gltf = GLTF2().load(str(path))
    blob = gltf.binary_blob()
    animation = gltf.animations[0]
    channel = next(c for c in animation.channels if c.target.path == "weights")
    sampler = animation.samplers[channel.sampler]
    mesh = gltf.meshes[gltf.nodes[channel.target.node].mesh]
    names = list(mesh.extras["targetNames"])
    times = _accessor(gltf, blob, sampler.input)[:, 0]
    weights = _accessor(gltf, blob, sampler.output).reshape(times.size, len(names))
    return names, times, weights


@pytest.fixture(scope="module")
def talk(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    out = tmp_path_factory.mktemp("talk")
    files = {"glb": out / "talk.glb", "mp4": out / "talk.mp4", "timings": out / "t.json"}
    done = run_cli(
        "lipsync", SENTENCE, "-o", str(files["glb"]), "--preview", str(files["mp4"]),
        "--save-timings", str(files["timings"]), "--emotion", "joy:0.4",
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    return {"done": done, **files}


def _midpoints(timings: Path) -> list[tuple[str, float, float]]:
    rows = json.loads(timings.read_text())["phonemes"]
    return [(r["phoneme"], r["start"], r["end"]) for r in rows]


def test_lipsync_summary(talk: dict[str, Any]) -> None:
    out = talk["done"].stdout
    assert "text (6 words at 150 words/min)" in out and "phonemes" in out
    assert f"wrote {talk['glb']}" in out and f"wrote {talk['mp4']}" in out


def test_lipsync_passes_the_validator(talk: dict[str, Any], gltf_validator: Any) -> None:
    report = gltf_validator.reports([talk["glb"]])[talk["glb"]]
    assert gltf_validator.problems(report) == []


def test_dominant_viseme_at_each_phoneme_midpoint(talk: dict[str, Any]) -> None:
    names, times, weights = weight_track(talk["glb"])
    visemes = [n for n in names if n.startswith("viseme_")]
    columns = [names.index(v) for v in visemes]
    checked = 0
    for phoneme, start, end in _midpoints(talk["timings"]):
        if end - start < 0.04 or phoneme == "sil":
            continue
        mid = 0.5 * (start + end)
        row = np.array([np.interp(mid, times, weights[:, c]) for c in columns])
        assert visemes[int(np.argmax(row))] == "viseme_" + PHONEME_VISEME["oculus"][phoneme]
        checked += 1
    assert checked >= 15


def test_weights_never_jump_between_frames(talk: dict[str, Any]) -> None:
    names, times, weights = weight_track(talk["glb"])
    np.testing.assert_allclose(np.diff(times), 1 / FPS, atol=1e-6)
    visemes = [names.index(n) for n in names if n.startswith("viseme_")]
    assert np.abs(np.diff(weights[:, visemes], axis=0)).max() <= 0.5  # lipsync.MAX_STEP
    assert weights.min() >= 0.0 and weights.max() <= 1.0


def test_emotion_and_blinks_are_animated(talk: dict[str, Any]) -> None:
    names, _, weights = weight_track(talk["glb"])
    smile = weights[:, names.index("mouthSmileLeft")]
    assert smile.max() > 0.2  # joy at 0.4: AU12
    assert weights[:, names.index("eyeBlinkLeft")].max() > 0.9  # 3.5 s: blinks are likely
    assert weights[:, names.index("cheekPuff")].max() == 0.0


def test_preview_mouth_opens_with_the_jaw(talk: dict[str, Any]) -> None:
    names, times, weights = weight_track(talk["glb"])
    frames = iio.imread(talk["mp4"])
    assert len(frames) == times.size
    # how far each frame opens the jaw: jawOpen plus each viseme's jawOpen share
    jaw = weights[:, names.index("jawOpen")].copy()
    for viseme, pose in OCULUS_ARKIT.items():
        jaw += weights[:, names.index("viseme_" + viseme)] * pose.get("jawOpen", 0.0)
    # dark pixels (the mouth cavity) in the lower middle of the picture
    box = frames[:, 150:260, 60:260].astype(float)
    dark = (box.sum(axis=-1) < 200).sum(axis=(1, 2))
    assert np.corrcoef(jaw, dark)[0, 1] > 0.6


def test_blender_imports_animated_shape_keys(
    talk: dict[str, Any], blender: Any, tmp_path: Path
) -> None:
    names, _, weights = weight_track(talk["glb"])
    frames = [0.0, 10.0, 25.0, 40.0, 61.0]
    got = blender.import_gltf(
        [{"path": str(talk["glb"]), "fps": FPS, "frames": frames, "shape_key_values": True}],
        tmp_path,
    )[str(talk["glb"])]
    assert sorted(got["shape_keys"].values()) == [len(names)]
    for frame in frames:
        (keys,) = got["shape_key_values"][repr(frame)].values()
        k = int(frame)
        for name in ("viseme_aa", "viseme_PP", "jawOpen", "mouthSmileLeft", "eyeBlinkRight"):
            assert keys[name] == pytest.approx(weights[k, names.index(name)], abs=1e-4)


def _asset_with_targets(names: list[str]) -> Asset:
    rng = np.random.default_rng(0)
    positions = rng.normal(size=(30, 3))
    targets = tuple(MorphTarget(rng.normal(scale=0.01, size=(30, 3))) for _ in names)
    prim = Primitive(positions, indices=np.arange(30), targets=targets)
    mesh = Mesh("face", (prim,), np.zeros(len(names)), tuple(names))
    skeleton = Skeleton.from_offsets(["face"], [-1], [[0.0, 0.0, 0.0]])
    return Asset("arkit", skeleton, np.array([0]), meshes=(mesh,), node_mesh=(0,))


def test_drive_a_users_arkit_face(tmp_path: Path, gltf_validator: Any) -> None:
    face = write(tmp_path / "arkit.glb", _asset_with_targets(
        ["jawOpen", "mouthPucker", "mouthFunnel", "eyeBlinkLeft", "eyeLookOutLeft", "x"]
    ))  # fmt: skip
    out, preview = tmp_path / "out.glb", tmp_path / "out.mp4"
    done = run_cli("lipsync", "You too", "--face", str(face), "-o", str(out),
                   "--preview", str(preview))  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert "visemes as ARKit shapes" in done.stdout
    names, _, weights = weight_track(out)
    assert names[:3] == ["jawOpen", "mouthPucker", "mouthFunnel"]
    assert weights[:, 1].max() > 0.5  # "you too": UW rounds the lips (ou: pucker 0.8)
    assert not weights[:, 5].any()  # "x" matches nothing
    assert gltf_validator.problems(gltf_validator.reports([out])[out]) == []
    assert len(iio.imread(preview)) == len(weights)


def test_redrive_the_head_it_wrote(talk: dict[str, Any], tmp_path: Path) -> None:
    out = tmp_path / "again.glb"
    done = run_cli("lipsync", "Bye", "--face", str(talk["glb"]), "-o", str(out))
    assert done.returncode == 0, done.stderr
    assert "drove face (face)" in done.stdout
    names, _, weights = weight_track(out)
    assert weights[:, names.index("viseme_PP")].max() > 0.5  # the B of "bye" closes the lips


def _tone_bursts(path: Path, bursts: list[tuple[float, float]], rate: int = 16000) -> None:
    t = np.arange(int(rate * 2.0)) / rate
    signal = np.zeros_like(t)
    for a, b in bursts:
        signal[(t >= a) & (t < b)] = 0.5 * np.sin(2 * math.pi * 700 * t[(t >= a) & (t < b)])
    with wave.open(str(path), "wb") as w:
        w.setnchannels(1)
        w.setsampwidth(2)
        w.setframerate(rate)
        w.writeframes((signal * 32767).astype("<i2").tobytes())


def test_audio_loudness_drives_the_jaw(tmp_path: Path) -> None:
    wav, out = tmp_path / "beep.wav", tmp_path / "beep.glb"
    _tone_bursts(wav, [(0.5, 0.9), (1.3, 1.6)])
    done = run_cli("lipsync", "--audio", str(wav), "--loudness", "-o", str(out))
    assert done.returncode == 0, done.stderr
    assert "loudness drives the jaw" in done.stdout
    names, times, weights = weight_track(out)
    jaw = weights[:, names.index("jawOpen")]
    assert jaw[(times > 0.6) & (times < 0.85)].min() > 0.5
    assert jaw[(times > 1.0) & (times < 1.2)].max() < 0.1
    assert jaw[times < 0.35].max() < 0.1


@pytest.mark.skipif(shutil.which("espeak-ng") is None, reason="espeak-ng speaks the test audio")
def test_audio_with_text_is_aligned(tmp_path: Path) -> None:
    wav, out, saved = tmp_path / "hello.wav", tmp_path / "hello.glb", tmp_path / "t.json"
    subprocess.run(["espeak-ng", "-w", str(wav), "hello world"], check=True, timeout=60)
    done = run_cli("lipsync", "hello world", "--audio", str(wav), "-o", str(out),
                   "--save-timings", str(saved))  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert "aligned to the text" in done.stdout
    labels = [p for p, _, _ in _midpoints(saved) if p != "sil"]
    assert labels == ["HH", "AH", "L", "OW", "W", "ER", "L", "D"]


def test_rhubarb_timings_drive_the_head(tmp_path: Path) -> None:
    tsv, out = tmp_path / "cues.tsv", tmp_path / "cues.glb"
    tsv.write_text("0.00\tX\n0.20\tD\n0.60\tA\n0.80\tF\n1.10\tX\n")
    done = run_cli("lipsync", "--phonemes", str(tsv), "--visemes", "rhubarb", "-o", str(out))
    assert done.returncode == 0, done.stderr
    names, times, weights = weight_track(out)
    jaw = weights[:, names.index("jawOpen")]  # D (wide open) spelled as ARKit: jawOpen 0.6
    assert jaw[np.argmin(np.abs(times - 0.4))] == pytest.approx(0.6, abs=0.05)
    assert weights[np.argmin(np.abs(times - 0.95)), names.index("mouthPucker")] > 0.5


def _fails(tmp_path: Path, *args: str, match: str) -> None:
    out = tmp_path / "never.glb"
    done = (
        run_cli("lipsync", *args, "-o", str(out)) if "-o" not in args else run_cli("lipsync", *args)
    )
    assert done.returncode == 1, done.stdout + done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("armatura: error: "), done.stderr
    assert match in lines[0]
    assert "Traceback" not in done.stderr
    assert not out.exists()


def test_nothing_to_say(tmp_path: Path) -> None:
    _fails(tmp_path, match="nothing to say")


def test_text_and_phonemes_together(tmp_path: Path) -> None:
    (tmp_path / "t.json").write_text("[]")
    _fails(tmp_path, "hi", "--phonemes", str(tmp_path / "t.json"), match="not both")


def test_bad_output_suffix(tmp_path: Path) -> None:
    _fails(tmp_path, "hi", "-o", str(tmp_path / "talk.fbx"), match="expected a .glb or .gltf")


@pytest.mark.parametrize(("spec", "match"), [("glee", "glee"), ("joy:-1", "joy")])
def test_bad_emotion(tmp_path: Path, spec: str, match: str) -> None:
    _fails(tmp_path, "hi", "--emotion", spec, match=match)


def test_broken_timings_file_names_the_pointer(tmp_path: Path) -> None:
    bad = tmp_path / "bad.json"
    bad.write_text('[{"phoneme": "AA", "start": 0.0, "end": "soon"}]')
    _fails(tmp_path, "--phonemes", str(bad), match="bad.json:/0/end")


def test_face_without_matching_targets(tmp_path: Path) -> None:
    stress = DATA / "MorphStressTest" / "MorphStressTest.gltf"
    _fails(tmp_path, "hi", "--face", str(stress), match="match viseme, ARKit or blink names")


def test_face_without_target_names(tmp_path: Path) -> None:
    cube = DATA / "AnimatedMorphCube" / "AnimatedMorphCube.gltf"
    _fails(tmp_path, "hi", "--face", str(cube), match="no mesh has named morph targets")


def test_missing_audio(tmp_path: Path) -> None:
    _fails(tmp_path, "--audio", str(tmp_path / "none.wav"), match="none.wav")


@pytest.mark.skipif(shutil.which("espeak-ng") is None, reason="espeak-ng speaks the test audio")
def test_audio_the_aligner_cannot_follow_falls_back_to_the_voice(tmp_path: Path) -> None:
    # PocketSphinx's sub-word alignment fails on this recording ("Failed to set up sub-word
    # alignment"); the job stretches the text's own timings onto the voiced span instead
    wav, out = tmp_path / "lab.wav", tmp_path / "lab.glb"
    subprocess.run(["espeak-ng", "-w", str(wav), "welcome to the lab"], check=True, timeout=60)
    done = run_cli("lipsync", "welcome to the lab", "--audio", str(wav), "-o", str(out))
    assert done.returncode == 0, done.stderr
    assert "Traceback" not in done.stderr
    first = done.stdout.strip().splitlines()[0]
    assert first.startswith(("text stretched onto the voice", "lab.wav (aligned")), first
    names, _, weights = weight_track(out)
    assert weights[:, names.index("viseme_PP")].max() > 0.5  # the M of "welcome", the B of "lab"
