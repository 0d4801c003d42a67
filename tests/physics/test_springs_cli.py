"""``armatura springs``: real files in and out (a humanoid with hair written as BVH in the
test, the Fox's tail), read back, checked by the Khronos validator and imported by Blender."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest
from test_springs import hair_rig, segment_distance

from armatura.anim.clip import Channel, Clip
from armatura.anim.sample import sample
from armatura.anim.track import Track
from armatura.io import bvh, gltf
from armatura.skeleton.fk import local_to_model
from assets import TEST_DATA
from cli_run import run_cli

FOX = TEST_DATA / "gltf" / "Fox" / "Fox.glb"
FPS = 30.0
HAIR = ("Hair0", "Hair1", "Hair2", "Hair2_End")  # BVH: the leaf is an end site
COLLIDERS = ("Head:0.1", "Chest:0.12:Neck")


@pytest.fixture(scope="module")
def hair_bvh(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The humanoid with hair, running at 10 m/s for a second, then stopping dead."""
    skeleton, _ = hair_rig()
    times = np.arange(46) / FPS
    hips = skeleton.rest.translation[0]
    forward = 10.0 * np.minimum(times, 1.0)
    clip = Clip(
        "run", (Channel("Hips", "translation", Track(times, hips + np.outer(forward, [0, 0, 1]))),)
    )
    path = tmp_path_factory.mktemp("springs") / "hair.bvh"
    bvh.write(path, skeleton, clip, frame_time=1 / FPS)
    return path


@pytest.fixture(scope="module")
def outputs(hair_bvh: Path, tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    work = tmp_path_factory.mktemp("springs_out")
    hair, fox = work / "hair.glb", work / "fox.glb"
    args = ["--chain", "Hair0:Hair2_End", "--gravity", "1", "--stiffness", "0.5", "--drag", "0.1"]
    for c in COLLIDERS:
        args += ["--collider", c]
    done = run_cli(
        "springs", str(hair_bvh), *args, "-o", str(hair), "--preview", str(work / "hair.gif")
    )
    assert done.returncode == 0, done.stderr
    assert "3 joints swung over 46 frames at 30 fps" in done.stdout
    done = run_cli(
        "springs", str(FOX), "--clip", "Walk", "--chain", "b_Tail01_012:b_Tail03_014",
        "--collider", "b_Hip_01:12", "--stiffness", "20", "--gravity", "50", "-o", str(fox),
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    return {"hair": hair, "fox": fox, "gif": work / "hair.gif"}


def model_of(path: Path) -> tuple[Any, np.ndarray, np.ndarray]:
    asset = gltf.read(path)
    clip = asset.clips[0]
    times = clip.channels[0].track.times
    return asset, times, local_to_model(asset.skeleton, sample(clip, asset.skeleton, times))


def test_hair_read_back_never_inside_head_or_chest(
    outputs: dict[str, Path], hair_bvh: Path
) -> None:
    asset, times, model = model_of(outputs["hair"])
    skeleton = asset.skeleton
    assert times.size == 46
    tails = model[:, [skeleton.index(n) for n in HAIR[1:]]][..., :3, 3]
    head = model[:, skeleton.index("Head")]
    centre = head[:, :3, 3][:, None]
    assert (np.linalg.norm(tails - centre, axis=-1) - 0.12).min() >= -1e-4  # float32 in glTF
    chest, neck = model[:, skeleton.index("Chest"), :3, 3], model[:, skeleton.index("Neck"), :3, 3]
    gap = segment_distance(tails, chest[:, None], neck[:, None]) - 0.14
    assert gap.min() >= -1e-4
    # the hair swung: the stop throws it forward, past where the input keeps it
    source = bvh.read(hair_bvh)
    still = local_to_model(source.skeleton, sample(source.clip, source.skeleton, times))
    tip = source.skeleton.index("Hair2_End")
    swing = np.linalg.norm(tails[:, -1] - still[:, tip, :3, 3], axis=-1)
    assert swing.max() > 0.05
    # the body keeps its run
    np.testing.assert_allclose(model[:, 0, 2, 3], still[:, 0, 2, 3], atol=1e-5)
    assert outputs["gif"].stat().st_size > 0


def test_fox_tail_swung_the_rest_unchanged(outputs: dict[str, Path]) -> None:
    source = gltf.read(FOX)
    _, walk = source.clip("Walk")
    asset, times, model = model_of(outputs["fox"])
    original = local_to_model(source.skeleton, sample(walk, source.skeleton, times))
    moved = [asset.skeleton.index(n) for n in ("b_Tail02_013", "b_Tail03_014")]
    assert np.abs(model[:, moved, :3, 3] - original[:, moved, :3, 3]).max() > 1.0
    others = [j for j in range(len(asset.skeleton)) if j not in moved]
    np.testing.assert_allclose(model[:, others, :3, 3], original[:, others, :3, 3], atol=1e-3)


def test_outputs_pass_the_khronos_validator(outputs: dict[str, Path], gltf_validator: Any) -> None:
    paths = [outputs["hair"], outputs["fox"]]
    reports = gltf_validator.reports(paths)
    for path in paths:
        assert gltf_validator.problems(reports[path]) == [], path


def test_blender_imports_the_swung_hair(
    outputs: dict[str, Path], blender: Any, tmp_path: Path
) -> None:
    path = outputs["hair"]
    frames = [0, 20, 35]
    got = blender.import_gltf([{"path": str(path), "fps": 30, "frames": frames}], tmp_path)[
        str(path)
    ]
    assert got["actions"]
    _, _, model = model_of(path)
    asset = gltf.read(path)
    for frame in frames:
        heads = got["heads"][repr(float(frame))]
        for name in HAIR[1:]:
            x, y, z = model[frame, asset.skeleton.index(name), :3, 3]
            assert np.allclose(heads[name], [x, -z, y], atol=1e-3), (frame, name)


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--chain", "Hair0:Nope"], "--chain 'Hair0:Nope': joint 'Nope' not found"),
        (["--chain", "Hair0:Hair2_End", "--collider", "Head:nan"], "--collider 'Head:nan': radius"),
        (["--chain", "Hair0:Hair2_End", "--collider", "Hair1:0.1"], "moved by a spring chain"),
        (["--chain", "Hair0:Hair2_End", "--drag", "2"], "--drag: expected a number in [0, 1]"),
    ],
)
def test_errors_one_line_and_no_output(
    hair_bvh: Path, tmp_path: Path, args: list[str], message: str
) -> None:
    out = tmp_path / "out.glb"
    done = run_cli("springs", str(hair_bvh), *args, "-o", str(out))
    assert done.returncode == 1
    assert done.stderr.count("\n") == 1 and done.stderr.startswith("armatura: error: ")
    assert message in done.stderr
    assert not out.exists()


def test_nan_in_the_input_is_refused(hair_bvh: Path, tmp_path: Path) -> None:
    lines = hair_bvh.read_text().splitlines()
    first = lines.index(next(line for line in lines if line.startswith("Frame Time"))) + 1
    values = lines[first].split()
    values[1] = "nan"
    lines[first] = " ".join(values)
    broken = tmp_path / "nan.bvh"
    broken.write_text("\n".join(lines) + "\n")
    out = tmp_path / "out.glb"
    done = run_cli("springs", str(broken), "--chain", "Hair0:Hair2_End", "-o", str(out))
    assert done.returncode == 1 and "expected a finite number, got nan" in done.stderr
    assert done.stderr.count("\n") == 1 and not out.exists()
