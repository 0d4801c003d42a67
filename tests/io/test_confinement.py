"""Assets from strangers name only files beside them (issue 14, confinement).

A glTF buffer ``uri`` resolves to a regular file inside the asset's folder, after
percent-decoding, ``..`` and symbolic links; an absolute path, a path out of the folder, a
device or a FIFO is refused with a ParseError naming the pointer, and nothing outside the
folder is opened. A file that is not BVH is refused without quoting what it holds.
"""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path
from typing import Any

import pytest
from gltf_fixtures.builder import Builder, slide, write_gltf

from armatura.errors import ParseError
from armatura.io import gltf
from armatura.io.bvh import read as read_bvh
from armatura.io.crowd_files import read_scene
from armatura.io.files import read_bytes, resolve_inside
from cli_run import run_cli

SECRET = b"root:x:0:0:root:/root:/bin/bash\n" * 8


def _keys() -> tuple[dict[str, Any], bytes]:
    """A one-node glTF sliding from the origin to (1, 2, 3), and its buffer's bytes."""
    b = Builder()
    animation = slide(b, to=(1.0, 2.0, 3.0))
    doc, payload = b.finish()
    doc.update(scene=0, scenes=[{"nodes": [0]}], nodes=[{"name": "box"}], animations=[animation])
    return doc, payload


def _gltf(folder: Path, uri: str) -> Path:
    """The sliding glTF with its buffer ``uri`` set to ``uri`` (nothing written there)."""
    doc, _ = _keys()
    doc["buffers"][0]["uri"] = uri
    path = folder / "asset.gltf"
    path.write_text(json.dumps(doc))
    return path


def _message(path: Path) -> str:
    with pytest.raises(ParseError) as info:
        gltf.read(path)
    text = str(info.value)
    assert "\n" not in text
    return text


@pytest.fixture
def asset_dir(tmp_path: Path) -> Path:
    folder = tmp_path / "assets" / "model"
    folder.mkdir(parents=True)
    (tmp_path / "secret.bin").write_bytes(SECRET)
    return folder


@pytest.mark.parametrize(
    "uri",
    [
        "../../secret.bin",
        "..%2F..%2Fsecret.bin",
        "sub/../../../secret.bin",
        "/etc/passwd",
        "%2Fetc%2Fpasswd",
        "/proc/self/environ",
        "/dev/zero",
    ],
)
def test_gltf_buffer_uri_outside_the_folder_is_refused(asset_dir: Path, uri: str) -> None:
    text = _message(_gltf(asset_dir, uri))
    assert "/buffers/0/uri" in text and "outside the asset's folder" in text
    assert "root:x" not in text


def test_gltf_buffer_symlink_out_of_the_folder_is_refused(asset_dir: Path) -> None:
    (asset_dir / "data.bin").symlink_to(asset_dir.parent.parent / "secret.bin")
    text = _message(_gltf(asset_dir, "data.bin"))
    assert "outside the asset's folder" in text


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="FIFOs are POSIX")
def test_gltf_buffer_fifo_is_refused_without_blocking(asset_dir: Path) -> None:
    os.mkfifo(asset_dir / "pipe.bin")
    path = _gltf(asset_dir, "pipe.bin")
    done = run_cli("sample", str(path), "--at", "0", cwd=asset_dir)  # a hang would time out
    assert done.returncode == 1
    assert done.stderr.count("\n") == 1 and "not a regular file" in done.stderr
    assert "/buffers/0/uri" in done.stderr


def test_gltf_buffer_inside_the_folder_reads_only_its_byte_length(asset_dir: Path) -> None:
    doc, payload = _keys()
    sub = asset_dir / "bin"
    sub.mkdir()
    (sub / "keys.bin").write_bytes(payload + b"\0" * 4096)  # longer than its byteLength
    doc["buffers"][0]["uri"] = "bin/keys.bin"
    (asset_dir / "asset.gltf").write_text(json.dumps(doc))
    asset = gltf.read(asset_dir / "asset.gltf")
    track = asset.clips[0].channels[0].track
    assert track.values.tolist() == [[0.0, 0.0, 0.0], [1.0, 2.0, 3.0]]


def test_gltf_data_uri_still_works(asset_dir: Path) -> None:
    doc, payload = _keys()
    asset = gltf.read(write_gltf(asset_dir / "asset.gltf", doc, payload, embed=True))
    assert asset.clips[0].channels[0].track.times.tolist() == [0.0, 1.0]


def test_sample_does_not_print_another_files_bytes(asset_dir: Path) -> None:
    """The fuzzer's case: ``sample`` printed /etc/passwd as translations, exit 0."""
    done = run_cli("sample", str(_gltf(asset_dir, "../../secret.bin")), "--at", "0")
    assert done.returncode == 1 and done.stdout == ""
    assert done.stderr.startswith("armatura: error: ") and done.stderr.count("\n") == 1


def test_resolve_inside() -> None:
    here = Path(__file__).resolve().parent
    assert resolve_inside(here, Path(__file__).name) == Path(__file__).resolve()
    for name in ("", "/etc/passwd", "../conftest.py", "..", ".", "C:/x", "\\\\host\\share"):
        assert resolve_inside(here, name) is None, name


@pytest.mark.skipif(sys.platform != "linux", reason="Linux device files")
def test_read_bytes_refuses_devices_and_folders(tmp_path: Path) -> None:
    for path, words in (("/dev/zero", "not a regular file"), (str(tmp_path), "is a directory")):
        with pytest.raises(ParseError, match=words):
            read_bytes(path, "a BVH file")


def test_not_a_bvh_is_refused_without_quoting_it(tmp_path: Path) -> None:
    path = tmp_path / "passwd.bvh"
    path.write_bytes(SECRET)
    with pytest.raises(ParseError) as info:
        read_bvh(path)
    assert "root" not in info.value.message
    assert info.value.message == "expected HIERARCHY: this is not a BVH file"


MACHINE = """initial = "walk"
[clips]
walk = "{clip}"
[states.walk]
clip = "walk"
"""


@pytest.mark.parametrize("clip", ["../secret.bvh", "/etc/passwd", "sub/../../secret.bvh"])
def test_machine_clip_outside_its_folder_is_refused(tmp_path: Path, clip: str) -> None:
    """The fuzzer's case: a machine's ``[clips]`` path read /etc/passwd and echoed its first
    line in the error."""
    (tmp_path / "secret.bvh").write_bytes(SECRET)
    folder = tmp_path / "machines"
    folder.mkdir()
    machine = folder / "m.toml"
    machine.write_text(MACHINE.format(clip=clip))
    script = folder / "s.csv"
    script.write_text("time\n0\n1\n")
    done = run_cli("machine", str(machine), "--script", str(script), "-o", str(folder / "o.glb"))
    assert done.returncode == 1 and done.stderr.count("\n") == 1
    assert "/clips/walk" in done.stderr and "outside the machine file's folder" in done.stderr
    assert "root:x" not in done.stderr and not (folder / "o.glb").exists()


def test_machine_clip_that_is_not_bvh_is_not_quoted(tmp_path: Path) -> None:
    (tmp_path / "walk.bvh").write_bytes(SECRET)
    machine = tmp_path / "m.toml"
    machine.write_text(MACHINE.format(clip="walk.bvh"))
    script = tmp_path / "s.csv"
    script.write_text("time\n0\n1\n")
    done = run_cli("machine", str(machine), "--script", str(script), "-o", str(tmp_path / "o.glb"))
    assert done.returncode == 1 and "root:x" not in done.stderr
    assert "this is not a BVH file" in done.stderr


@pytest.mark.parametrize("name", ["../agents.toml", "/etc/passwd", "sub/../../agents.toml"])
def test_scene_behaviours_outside_its_folder_is_refused(tmp_path: Path, name: str) -> None:
    """The fuzzer's case: a crowd scene's ``behaviours =`` named any file on the machine."""
    (tmp_path / "agents.toml").write_text("initial = 'idle'\n")
    folder = tmp_path / "scenes"
    folder.mkdir()
    scene = folder / "scene.toml"
    scene.write_text(f"duration = 4\nbehaviours = '{name}'\n[[agents]]\nposition = [0, 0]\n")
    with pytest.raises(ParseError) as info:
        read_scene(scene)
    assert "/behaviours" in str(info.value)
    assert "outside the scene file's folder" in str(info.value)
