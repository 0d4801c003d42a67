"""``armatura.app.batch``: the same files serially, on a process pool and on a Dask
``LocalCluster``; resume after an interruption; a bad file recorded, the others done."""

from __future__ import annotations

import json
import logging
import shutil
from collections.abc import Iterator
from pathlib import Path

import pytest

from armatura.app.batch import MANIFEST, batch, plan
from armatura.app.convert import convert
from armatura.app.reduce import reduce_file
from armatura.app.retarget import run_retarget
from armatura.app.vr import run_eval
from armatura.errors import ValidationError
from assets import TEST_DATA

BVHS = sorted((TEST_DATA / "bvh").glob("*.bvh"))
PATTERN = str(TEST_DATA / "bvh" / "*.bvh")
WALK = TEST_DATA / "bvh" / "cmu_131_01_start_walk_stop.bvh"
BROKEN = "HIERARCHY\nROOT Hips\n{\n  OFSET 0 0 0\n}\n"


@pytest.fixture(scope="module")
def cluster() -> Iterator[str]:
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
        silence_logs=logging.CRITICAL,
    ) as local:  # fmt: skip
        yield local.scheduler_address


def files(folder: Path) -> dict[str, bytes]:
    """Every file under ``folder`` but the manifest, by relative path."""
    return {
        p.relative_to(folder).as_posix(): p.read_bytes()
        for p in sorted(folder.rglob("*"))
        if p.is_file() and p.name != MANIFEST
    }


def manifest(folder: Path) -> list[dict[str, object]]:
    return [json.loads(line) for line in (folder / MANIFEST).read_text().splitlines()]


def test_convert_same_files_serial_pool_and_dask(tmp_path: Path, cluster: str) -> None:
    # reference: the one-file job run on each file by hand
    (tmp_path / "ref").mkdir()
    for p in BVHS:
        convert(p, tmp_path / "ref" / f"{p.stem}.glb")
    expected = files(tmp_path / "ref")
    assert len(expected) == len(BVHS) == 4
    serial = batch("convert", PATTERN, tmp_path / "serial", workers=1)
    pool = batch("convert", PATTERN, tmp_path / "pool", workers=2)
    dask = batch("convert", PATTERN, tmp_path / "dask", scheduler=cluster)
    for run, name in ((serial, "serial"), (pool, "pool"), (dask, "dask")):
        assert files(tmp_path / name) == expected, name  # bytes, whichever way it ran
        assert not run.failed and not run.skipped
        lines = manifest(tmp_path / name)
        assert sorted(line["input"] for line in lines) == [p.name for p in BVHS]
        assert all(line["status"] == "ok" and line["message"] == "" for line in lines)
        assert all(line["outputs"] == [f"{Path(str(line['input'])).stem}.glb"] for line in lines)
        boxing = next(line for line in lines if line["input"] == "Boxing_Toes.bvh")
        assert "units: scale 0.01 (centimeters" in str(boxing["notes"])  # the job's notes


def test_each_job_writes_what_its_one_file_job_writes(tmp_path: Path) -> None:
    ref = tmp_path / "ref"
    ref.mkdir()
    reduce_file(WALK, ref / "reduce.bvh", tolerance=0.5)
    run_retarget(WALK, ref / "retarget.glb", anonymous=True)
    result, _ = run_eval(WALK, noise=0.01, seed=3)
    figures = result.as_json()
    batch("reduce", str(WALK), tmp_path / "r", options={"tolerance": "0.5"}, workers=1)
    batch("retarget", str(WALK), tmp_path / "t", options={"anonymous": "yes"}, workers=1)
    batch("vr-eval", str(WALK), tmp_path / "v", options={"noise": "0.01", "seed": "3"})
    stem = WALK.stem
    assert (tmp_path / "r" / f"{stem}.bvh").read_bytes() == (ref / "reduce.bvh").read_bytes()
    assert (tmp_path / "t" / f"{stem}.glb").read_bytes() == (ref / "retarget.glb").read_bytes()
    written = json.loads((tmp_path / "v" / f"{stem}.json").read_text())
    assert "avatar_frames_per_s" not in written  # a timing: left out so reruns agree
    assert written["mpjpe_cm"] == figures["mpjpe_cm"] > 0
    assert written["baseline"]["mpjpe_cm"] == figures["baseline"]["mpjpe_cm"]  # type: ignore[index]


def test_bad_file_recorded_others_done_nested_names(tmp_path: Path) -> None:
    data = tmp_path / "data"
    (data / "a").mkdir(parents=True)
    (data / "b" / "c").mkdir(parents=True)
    one, two = data / "a" / BVHS[1].name, data / "b" / "c" / BVHS[2].name
    shutil.copy(BVHS[1], one)
    shutil.copy(BVHS[2], two)
    (data / "b" / "bad.bvh").write_text(BROKEN)
    out = tmp_path / "out"
    run = batch("convert", str(data / "**" / "*.bvh"), out, workers=2)
    named = [f"a/{BVHS[1].stem}.glb", f"b/c/{BVHS[2].stem}.glb"]
    assert sorted(files(out)) == named
    assert files(out)[named[0]] == _converted(BVHS[1], tmp_path)  # the clip is named after it
    (bad,) = run.failed
    assert bad["input"] == "b/bad.bvh" and bad["outputs"] == []
    assert "OFFSET" in str(bad["message"]) and "\n" not in str(bad["message"])
    assert "1 failed" in run.summary("convert") and "2 done" in run.summary("convert")
    assert not list(out.rglob(".*"))  # no temporary left behind


def _converted(source: Path, tmp: Path) -> bytes:
    target = tmp / "single" / f"{source.stem}.glb"
    target.parent.mkdir(exist_ok=True)
    convert(source, target)
    return target.read_bytes()


def test_resume_after_interruption(tmp_path: Path) -> None:
    out = tmp_path / "out"
    seen: list[str] = []

    def stop_after_two(done: int, total: int, line: dict[str, object]) -> None:
        seen.append(str(line["input"]))
        if done == 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        batch("convert", PATTERN, out, workers=1, progress=stop_after_two)
    assert [line["input"] for line in manifest(out)] == seen == [p.name for p in BVHS[:2]]
    assert sorted(files(out)) == [f"{p.stem}.glb" for p in BVHS[:2]]
    before = {p.name: p.stat().st_mtime_ns for p in out.glob("*.glb")}
    run = batch("convert", PATTERN, out, workers=2)
    assert run.skipped == tuple(p.name for p in BVHS[:2])
    assert [line["input"] for line in run.lines] == [p.name for p in BVHS[2:]]
    assert {p.name: p.stat().st_mtime_ns for p in out.glob("*.glb") if p.name in before} == before
    assert files(out) == files(_full(tmp_path))
    assert len(manifest(out)) == 4


def _full(tmp: Path) -> Path:
    batch("convert", PATTERN, tmp / "full", workers=1)
    return tmp / "full"


def test_resume_redoes_missing_outputs_other_options_and_errors(tmp_path: Path) -> None:
    out = tmp_path / "out"
    out.mkdir()
    names = [p.name for p in BVHS]
    (out / f"{BVHS[0].stem}.glb").write_bytes(b"kept")  # ok and present: skipped
    (out / f"{BVHS[2].stem}.glb").write_bytes(b"other options")
    lines = [
        {"input": names[0], "outputs": [f"{BVHS[0].stem}.glb"], "status": "ok", "job": "convert",
         "options": {}},
        {"input": names[1], "outputs": [f"{BVHS[1].stem}.glb"], "status": "ok", "job": "convert",
         "options": {}},  # output missing: redone
        {"input": names[2], "outputs": [f"{BVHS[2].stem}.glb"], "status": "ok", "job": "convert",
         "options": {"body": False}},  # other options: redone
        {"input": names[3], "outputs": [], "status": "error", "job": "convert", "options": {}},
    ]  # fmt: skip
    text = "".join(json.dumps(line) + "\n" for line in lines) + '{"input": "cut sho'
    (out / MANIFEST).write_text(text)
    run = batch("convert", PATTERN, out, workers=1)
    assert run.skipped == (names[0],)
    assert [line["input"] for line in run.lines] == names[1:]
    assert (out / f"{BVHS[0].stem}.glb").read_bytes() == b"kept"
    assert (out / f"{BVHS[2].stem}.glb").read_bytes() == _converted(BVHS[2], tmp_path)
    raw = (out / MANIFEST).read_text().splitlines()
    assert raw[4] == '{"input": "cut sho' and [json.loads(r)["input"] for r in raw[5:]] == names[1:]


def test_outputs_inside_the_pattern_are_not_inputs(tmp_path: Path) -> None:
    shutil.copy(WALK, tmp_path / "walk.bvh")
    batch("reduce", str(tmp_path / "**" / "*.bvh"), tmp_path / "out", options={"tolerance": "1"})
    tasks = plan("reduce", str(tmp_path / "**" / "*.bvh"), tmp_path / "out",
                 options={"tolerance": "1"})  # fmt: skip
    assert [t.name for t in tasks] == ["walk.bvh"]


@pytest.mark.parametrize(
    ("job", "kwargs", "message"),
    [
        (
            "dance",
            {},
            "job: expected one of convert, retarget, reduce, vr-eval, markers-solve, got 'dance'",
        ),
        ("convert", {"suffix": ".obj"}, "to: convert writes .glb, .gltf, .bvh, got '.obj'"),
        ("convert", {"options": {"colour": "red"}}, "options: convert takes no option 'colour'"),
        ("convert", {"options": {"body": "maybe"}}, "options body=maybe: expected true or false"),
        ("convert", {"options": {"fps": "fast"}}, "options fps=fast: could not convert"),
        ("reduce", {}, "options: the reduce job needs `tolerance`"),
        ("retarget", {}, "options: the retarget job needs `target` or `anonymous`"),
        ("convert", {"pattern": "nowhere/*.bvh"}, "pattern: no file matches 'nowhere/*.bvh'"),
        ("convert", {"workers": 0}, "workers: expected a positive count, got 0"),
    ],
)
def test_bad_arguments(tmp_path: Path, job: str, kwargs: dict[str, object], message: str) -> None:
    pattern = str(kwargs.pop("pattern", PATTERN))
    with pytest.raises(ValidationError, match="^" + _escape(message)):
        batch(job, pattern, tmp_path / "out", **kwargs)  # type: ignore[arg-type]
    assert not (tmp_path / "out" / MANIFEST).exists()


def _escape(text: str) -> str:
    import re

    return re.escape(text)
