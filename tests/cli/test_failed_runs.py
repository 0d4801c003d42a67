"""Failed runs (issue 14, hostile input): one line on stderr, and no output files left behind.

Each case runs ``armatura`` as a user does (a subprocess) and checks that it exits 1 with
exactly one stderr line, ``armatura: error: ...`` (no warnings before it, no line broken by a
newline in the message), and that no file the run was asked to write exists afterwards.
"""

from __future__ import annotations

import subprocess
from pathlib import Path

import numpy as np
import pytest

from armatura.io.gltf.writer import write
from armatura.scene.model import Asset, Mesh, MorphTarget, Primitive
from armatura.skeleton import Skeleton
from assets import TEST_DATA
from cli_run import run_cli

WALK = TEST_DATA / "bvh" / "cmu_131_01_start_walk_stop.bvh"
BOXING = TEST_DATA / "bvh" / "Boxing_Toes.bvh"


def failed(done: subprocess.CompletedProcess[str], *absent: Path) -> str:
    """The one error line of a run that failed (exit 1, nothing else on stderr); none of
    ``absent`` exists."""
    assert done.returncode == 1, (done.returncode, done.stderr)
    lines = done.stderr.splitlines()
    assert len(lines) == 1, done.stderr
    assert lines[0].startswith("armatura: error: "), done.stderr
    assert done.stderr == lines[0] + "\n"
    for path in absent:
        assert not path.exists(), f"{path} left behind"
    return lines[0]


def no_litter(folder: Path, *expected: str) -> None:
    """``folder`` holds only ``expected`` (no temporary or backup files)."""
    assert sorted(p.name for p in folder.iterdir()) == sorted(expected)


@pytest.fixture(scope="module")
def trace(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("trace") / "trace.csv"
    done = run_cli("vr", "trace", str(WALK), "-o", str(path))
    assert done.returncode == 0, done.stderr
    return path


# outputs checked before any work ------------------------------------------------------------


def test_lipsync_preview_in_a_missing_folder(tmp_path: Path) -> None:
    out = tmp_path / "out.glb"
    done = run_cli("lipsync", "hello", "-o", "out.glb", "--preview", "nodir/p.mp4", cwd=tmp_path)
    line = failed(done, out, tmp_path / "nodir")
    assert "--preview nodir/p.mp4" in line and "nodir" in line
    no_litter(tmp_path)


def test_vr_solve_preview_in_a_missing_folder(tmp_path: Path, trace: Path) -> None:
    done = run_cli(
        "vr", "solve", str(trace), "-o", "a.glb", "--preview", "nodir/p.mp4", cwd=tmp_path
    )
    assert "--preview nodir/p.mp4" in failed(done, tmp_path / "a.glb")
    no_litter(tmp_path)


def test_lipsync_save_timings_in_a_missing_folder(tmp_path: Path) -> None:
    done = run_cli(
        "lipsync", "hello", "-o", "out.glb", "--save-timings", "nodir/t.json", cwd=tmp_path
    )
    assert "--save-timings nodir/t.json" in failed(done, tmp_path / "out.glb")
    no_litter(tmp_path)


def test_output_is_an_existing_folder(tmp_path: Path) -> None:
    (tmp_path / "out.glb").mkdir()
    done = run_cli("lipsync", "hello", "-o", "out.glb", cwd=tmp_path)
    assert "is a folder" in failed(done)
    assert (tmp_path / "out.glb").is_dir()


def test_folder_of_an_output_is_a_file(tmp_path: Path) -> None:
    (tmp_path / "file").write_text("not a folder")
    done = run_cli("gait", "-o", "file/g.glb", cwd=tmp_path)
    assert "not a folder" in failed(done)
    no_litter(tmp_path, "file")


def test_gait_preview_in_a_missing_folder(tmp_path: Path) -> None:
    done = run_cli("gait", "-o", "g.glb", "--preview", "nodir/p.gif", cwd=tmp_path)
    assert "--preview nodir/p.gif" in failed(done, tmp_path / "g.glb")
    no_litter(tmp_path)


def test_gait_preview_of_an_unsupported_type(tmp_path: Path) -> None:
    done = run_cli("gait", "-o", "g.glb", "--preview", "p.png", cwd=tmp_path)
    assert "--preview p.png" in failed(done, tmp_path / "g.glb", tmp_path / "p.png")


@pytest.mark.parametrize(
    "args",
    [
        ["-o", "c.glb", "--preview", "c.gif", "--csv", "nodir/t.csv"],
        ["-o", "nodir/c.glb", "--preview", "c.gif", "--csv", "t.csv"],
        ["-o", "c.glb", "--preview", "nodir/c.gif", "--csv", "t.csv"],
    ],
)
def test_crowd_any_output_in_a_missing_folder(tmp_path: Path, args: list[str]) -> None:
    done = run_cli("crowd", "--scenario", "crossing", *args, cwd=tmp_path)
    failed(done, tmp_path / "c.glb", tmp_path / "c.gif", tmp_path / "t.csv")
    no_litter(tmp_path)


def test_demo_out_is_a_file(tmp_path: Path) -> None:
    (tmp_path / "d").write_text("a file")
    assert "d: is a file" in failed(run_cli("demo", "--out", "d", cwd=tmp_path))
    no_litter(tmp_path, "d")


def test_demo_bad_fps_makes_no_folder(tmp_path: Path) -> None:
    assert "--fps" in failed(run_cli("demo", "--out", "d/e", "--fps", "0", cwd=tmp_path))
    no_litter(tmp_path)


def test_machine_output_in_a_missing_folder(tmp_path: Path) -> None:
    done = run_cli("machine", "--example", "-o", "nodir/m.glb", cwd=tmp_path)
    assert "-o nodir/m.glb" in failed(done)
    no_litter(tmp_path)


def test_blend_output_in_a_missing_folder(tmp_path: Path) -> None:
    done = run_cli("blend", str(WALK), str(WALK), "--weight", "0.5", "-o", "nodir/b.glb",
                   cwd=tmp_path)  # fmt: skip
    assert "-o nodir/b.glb" in failed(done)
    no_litter(tmp_path)


def test_convert_target_in_a_missing_folder(tmp_path: Path) -> None:
    assert "nodir/w.glb" in failed(run_cli("convert", str(WALK), "nodir/w.glb", cwd=tmp_path))
    no_litter(tmp_path)


# a failure after the first file was written -------------------------------------------------


def _point_face(path: Path) -> Path:
    """A face whose one mesh is points (morph targets by ARKit name, no triangles): it drives,
    and its preview fails after the glTF is written."""
    rng = np.random.default_rng(0)
    names = ("jawOpen", "mouthPucker", "eyeBlinkLeft")
    targets = tuple(MorphTarget(rng.normal(scale=0.01, size=(30, 3))) for _ in names)
    prim = Primitive(rng.normal(size=(30, 3)), indices=np.arange(30), targets=targets, mode=0)
    mesh = Mesh("face", (prim,), np.zeros(len(names)), names)
    skeleton = Skeleton.from_offsets(["face"], [-1], [[0.0, 0.0, 0.0]])
    return write(path, Asset("points", skeleton, np.array([0]), meshes=(mesh,), node_mesh=(0,)))


def test_failure_after_writing_removes_what_the_run_wrote(tmp_path: Path) -> None:
    face = _point_face(tmp_path / "face.glb")
    done = run_cli("lipsync", "hi", "--face", str(face), "-o", "out.glb", "--preview", "p.gif",
                   "--save-timings", "t.json", cwd=tmp_path)  # fmt: skip
    assert "no triangle meshes" in failed(done, tmp_path / "out.glb", tmp_path / "t.json")
    no_litter(tmp_path, "face.glb")


def test_failure_after_writing_keeps_the_files_it_would_replace(tmp_path: Path) -> None:
    face = _point_face(tmp_path / "face.glb")
    (tmp_path / "out.glb").write_bytes(b"the old output")
    (tmp_path / "t.json").write_text("[]")
    done = run_cli("lipsync", "hi", "--face", str(face), "-o", "out.glb", "--preview", "p.gif",
                   "--save-timings", "t.json", cwd=tmp_path)  # fmt: skip
    failed(done, tmp_path / "p.gif")
    assert (tmp_path / "out.glb").read_bytes() == b"the old output"
    assert (tmp_path / "t.json").read_text() == "[]"
    no_litter(tmp_path, "face.glb", "out.glb", "t.json")


# no warnings before an error ------------------------------------------------------------------


def _extra_line(tmp_path: Path) -> Path:
    """The walk with one motion line more than it declares (an ArmaturaWarning)."""
    text = WALK.read_text().rstrip("\n").split("\n")
    extra = tmp_path / "extra.bvh"
    extra.write_text("\n".join([*text, text[-1]]) + "\n")
    return extra


def test_armatura_warning_before_an_error_is_dropped(tmp_path: Path) -> None:
    extra = _extra_line(tmp_path)
    done = run_cli("vr", "trace", str(extra), "-o", "t.csv", "--scale", "-1", cwd=tmp_path)
    assert "--scale" in failed(done, tmp_path / "t.csv")
    done = run_cli("blend", str(extra), str(BOXING), "--weight", "0.5", "-o", "b.glb",
                   cwd=tmp_path)  # fmt: skip
    assert "joint tree differs" in failed(done, tmp_path / "b.glb")


def test_numpy_warnings_before_an_error_are_dropped(tmp_path: Path) -> None:
    # overflow in numpy on the way to the error (RuntimeWarning: overflow encountered ...)
    done = run_cli("gait", "-o", "g.glb", "--speed", "1e308", cwd=tmp_path)
    assert "RuntimeWarning" not in failed(done, tmp_path / "g.glb")


def test_warning_of_a_run_that_succeeds_is_printed(tmp_path: Path) -> None:
    done = run_cli("vr", "trace", str(_extra_line(tmp_path)), "-o", "t.csv", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    (line,) = done.stderr.splitlines()
    assert line.startswith("armatura: warning: ") and "extra" in line
    assert (tmp_path / "t.csv").is_file()


# every error on one line ----------------------------------------------------------------------


def test_newline_in_a_crowd_scene_key(tmp_path: Path) -> None:
    scene = tmp_path / "scene.toml"
    scene.write_text('"a\\nb" = 1\n')  # a TOML key with a newline in it
    line = failed(run_cli("crowd", str(scene), "-o", "c.glb", cwd=tmp_path), tmp_path / "c.glb")
    assert "/a\\nb" in line


def test_newline_in_a_state_machine_key(tmp_path: Path) -> None:
    machine = tmp_path / "m.toml"
    machine.write_text('[states."a\\nb"]\nloop = true\n')
    script = tmp_path / "s.csv"
    script.write_text("time,speed\n0,1\n")
    done = run_cli("machine", str(machine), "--script", str(script), "-o", "m.glb", cwd=tmp_path)
    assert "a\\nb" in failed(done, tmp_path / "m.glb")


def test_control_characters_in_an_output_name(tmp_path: Path) -> None:
    done = run_cli("gait", "-o", "a\nb\x1b[31m.txt", cwd=tmp_path)
    line = failed(done)
    assert "a\\nb\\x1b[31m.txt" in line
    no_litter(tmp_path)
