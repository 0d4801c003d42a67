"""``armatura batch``: run as a user runs it (a subprocess), on a process pool and on a Dask
``LocalCluster``; a bad file is reported, the others are done, exit code 1."""

from __future__ import annotations

import json
import logging
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from armatura.app.convert import convert
from assets import TEST_DATA
from cli_run import ROOT
from cli_run import run_cli as run

BVHS = sorted((TEST_DATA / "bvh").glob("*.bvh"))


@pytest.fixture(scope="module")
def scheduler() -> Iterator[str]:
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(
        n_workers=1, threads_per_worker=1, processes=False, protocol="tcp", dashboard_address=None,
        silence_logs=logging.CRITICAL,
    ) as local:  # fmt: skip
        yield local.scheduler_address


@pytest.fixture
def data(tmp_path: Path) -> Path:
    """The shared BVHs and one broken file, in one folder."""
    folder = tmp_path / "data"
    folder.mkdir()
    for p in BVHS:
        shutil.copy(p, folder / p.name)
    (folder / "broken.bvh").write_text("HIERARCHY\nROOT Hips\n{\n  OFSET 0 0 0\n}\n")
    return folder


def glbs(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.glob("*.glb"))}


def test_batch_pool_and_dask_same_files_bad_file_reported(
    data: Path, tmp_path: Path, scheduler: str
) -> None:
    pattern = str(data / "*.bvh")
    pool = run("batch", "convert", pattern, "--out", str(tmp_path / "pool"), "--workers", "2")
    dask = run("batch", "convert", pattern, "--out", str(tmp_path / "dask"),
               "--scheduler", scheduler)  # fmt: skip
    reference = tmp_path / "ref"
    reference.mkdir()
    for p in BVHS:
        convert(p, reference / f"{p.stem}.glb")
    for done in (pool, dask):
        assert done.returncode == 1, done.stderr
        assert "Traceback" not in done.stderr
        lines = done.stderr.strip().splitlines()
        assert lines[0].startswith("failed: broken.bvh: ") and "OFFSET" in lines[0]
        assert lines[-1].startswith("armatura: error: batch convert: 5 files: 4 done, 0 skipped")
        assert "1 failed" in lines[-1]
    assert glbs(tmp_path / "pool") == glbs(tmp_path / "dask") == glbs(reference)
    status = {
        json.loads(line)["input"]: json.loads(line)["status"]
        for line in (tmp_path / "pool" / "manifest.jsonl").read_text().splitlines()
    }
    assert status == {"broken.bvh": "error", **{p.name: "ok" for p in BVHS}}
    again = run("batch", "convert", pattern, "--out", str(tmp_path / "pool"))
    assert again.returncode == 1 and "4 skipped (done before), 1 failed" in again.stderr


def test_batch_resumes_after_a_kill(data: Path, tmp_path: Path) -> None:
    (data / "broken.bvh").unlink()
    out = tmp_path / "out"
    args = ["batch", "convert", str(data / "*.bvh"), "--out", str(out), "--workers", "1"]
    env_path = str(ROOT / "src")
    process = subprocess.Popen(
        [sys.executable, "-m", "armatura", *args], env={"PYTHONPATH": env_path, "PATH": ""},
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )  # fmt: skip
    manifest = out / "manifest.jsonl"
    deadline = time.monotonic() + 120
    while process.poll() is None and time.monotonic() < deadline:
        if manifest.exists() and manifest.read_text().count("\n") >= 1:
            process.send_signal(signal.SIGKILL)  # no chance to tidy up
            break
        time.sleep(0.01)
    process.wait()
    first = manifest.read_text().count("\n")
    assert first >= 1
    assert all(p.suffix == ".glb" or p.name == "manifest.jsonl" or p.name.startswith(".")
               for p in out.iterdir())  # fmt: skip
    done = run(*args)
    assert done.returncode == 0, done.stderr
    assert f"4 files: {4 - first} done, {first} skipped (done before), 0 failed" in done.stdout
    reference = tmp_path / "ref"
    reference.mkdir()
    for p in BVHS:
        convert(p, reference / f"{p.stem}.glb")
    assert glbs(out) == glbs(reference)


@pytest.mark.parametrize(
    ("job", "args", "message"),
    [
        ("convert", ["--set", "body"], "--set: expected key=value, got 'body'"),
        ("convert", ["--set", "colour=red"], "--set: convert takes no option 'colour'"),
        ("convert", ["--to", ".obj"], "--to: convert writes .glb, .gltf, .bvh, got '.obj'"),
        ("convert", ["--workers", "0"], "--workers: expected a positive count, got 0"),
        ("retarget", [], "--set: the retarget job needs --target or anonymous"),
        ("reduce", [], "--set: the reduce job needs --tolerance"),
    ],
)
def test_batch_bad_flags(tmp_path: Path, job: str, args: list[str], message: str) -> None:
    done = run("batch", job, str(TEST_DATA / "bvh" / "*.bvh"), "--out",
               str(tmp_path / "o"), *args)  # fmt: skip
    assert done.returncode == 1
    assert done.stderr.startswith(f"armatura: error: {message}")
    assert done.stderr.count("\n") == 1
    assert not (tmp_path / "o").exists()  # checked before anything runs
