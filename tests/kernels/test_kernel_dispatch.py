"""The engine switch: numba loads only on the first large call (never on import, never for
small inputs, never when switched off), the switches' checks, and results that do not depend
on the thread count or on the calling thread."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import threading
from pathlib import Path

import numpy as np
import pytest
from kernel_helpers import compiled_available

import armatura._kernels as _kernels
from armatura import kernels
from armatura.anim import Track
from armatura.anim.curves import tangents
from armatura.anim.interp import evaluate
from armatura.errors import ValidationError
from armatura.math import quat
from armatura.skeleton import Pose, Skeleton, chain_to_model, local_to_model, model_rotations
from armatura.skin import skin_dqs, skin_lbs

ROOT = Path(__file__).resolve().parents[2]
WALK = ROOT / "src" / "armatura" / "data" / "walk.bvh"


def run_python(code: str, **env: str) -> dict[str, object]:
    """Run ``code`` in a fresh interpreter; it prints one JSON line last."""
    environ = dict(os.environ)
    environ.update(env)
    environ["PYTHONPATH"] = str(ROOT / "src") + os.pathsep + environ.get("PYTHONPATH", "")
    done = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=environ, timeout=300,
        check=False,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr[-3000:]
    result: dict[str, object] = json.loads(done.stdout.strip().splitlines()[-1])
    return result


SMALL_CALLS = """
import json, sys
import numpy as np
import armatura
from armatura.math import quat
from armatura.skeleton import Skeleton, local_to_model
from armatura.skin import skin_lbs
q = quat.from_rotvec(np.random.default_rng(0).normal(size=(100, 3)))
quat.slerp(q, q[::-1], 0.5)
skeleton = Skeleton.from_offsets(["a", "b"], [-1, 0], [[0, 0, 0], [0, 1, 0]])
local_to_model(skeleton)
skin_lbs(np.zeros((10, 3)), np.zeros((10, 1), np.int32), np.ones((10, 1)), np.eye(4)[None])
print(json.dumps({"numba": "numba" in sys.modules}))
"""

LARGE_CALL = """
import json, sys
import numpy as np
from armatura.math import quat
quat.from_rotvec(np.zeros((100000, 3)))
loaded = "numba" in sys.modules  # before asking anything (threads() imports numba)
from armatura import kernels
print(json.dumps({"numba": loaded, "engine": kernels.engine(), "threads": kernels.threads()}))
"""


def test_import_and_small_calls_do_not_load_numba() -> None:
    assert run_python(SMALL_CALLS)["numba"] is False


def test_switched_off_never_loads_numba() -> None:
    report = run_python(LARGE_CALL, ARMATURA_KERNELS="numpy")
    assert report["numba"] is False
    assert report["engine"] == "numpy"


def test_cli_info_does_not_load_numba() -> None:
    code = f"""
import json, sys
from armatura.cli import main
try:
    main(["info", {str(WALK)!r}])
except SystemExit:
    pass
print(json.dumps({{"numba": "numba" in sys.modules}}))
"""
    assert run_python(code)["numba"] is False


@pytest.mark.skipif(not compiled_available(), reason="numba not installed or switched off")
def test_large_call_loads_numba_and_threads_can_be_forced() -> None:
    report = run_python(LARGE_CALL, ARMATURA_THREADS="1")
    assert report == {"numba": True, "engine": "numba", "threads": 1}


def test_switch_checks(monkeypatch: pytest.MonkeyPatch) -> None:
    with pytest.raises(ValidationError, match="kernels: expected one of auto, numba, numpy"):
        kernels.use("fast")
    with pytest.raises(ValidationError, match="threads: expected an integer >= 1"):
        kernels.threads(0)
    with pytest.raises(ValidationError, match="threads: expected an integer >= 1"):
        kernels.threads(True)
    monkeypatch.setattr(_kernels._state, "mode", "fast")  # as from ARMATURA_KERNELS=fast
    with pytest.raises(ValidationError, match="ARMATURA_KERNELS"):
        quat.from_rotvec(np.zeros((100_000, 3)))
    monkeypatch.setattr(_kernels._state, "mode", "auto")
    monkeypatch.setattr(_kernels._state, "numba", None)  # as without numba
    monkeypatch.setattr(_kernels._state, "error", "ModuleNotFoundError: No module named 'numba'")
    with pytest.raises(ValidationError, match=r"pip install 'armatura\[fast\]'"):
        kernels.use("numba")
    assert kernels.engine() == "numpy"
    assert kernels.available() is False
    assert quat.from_rotvec(np.zeros((100_000, 3)))[:, 3].sum() == 100_000  # the numpy path


def workload(rng: np.random.Generator) -> list[np.ndarray]:
    """One large call per kernel family."""
    q = rng.normal(size=(40_000, 4))
    q /= np.linalg.norm(q, axis=-1, keepdims=True)
    skeleton = Skeleton.from_offsets([f"j{k}" for k in range(8)], [-1, 0, 1, 2, 0, 4, 5, 6],
                                     rng.normal(size=(8, 3)))  # fmt: skip
    pose = Pose(rng.normal(size=(3000, 8, 3)), q[:24000].reshape(3000, 8, 4), np.ones((3000, 8, 3)))
    pal = local_to_model(skeleton, pose)[:40]
    positions = rng.normal(size=(2000, 3))
    joints = rng.integers(0, 8, (2000, 4)).astype(np.int32)
    weights = rng.dirichlet(np.ones(4), 2000)
    times = np.cumsum(rng.uniform(0.01, 0.1, 50))
    track = tangents.hermite(times, rng.normal(size=(50, 40)), rng.normal(size=(50, 40)))
    return [
        quat.slerp(q, q[::-1], rng.uniform(size=40_000)),
        quat.from_rotvec(q[:, :3] * 3),
        local_to_model(skeleton, pose),
        skin_lbs(positions, joints, weights, pal, normals=positions)[1],
        skin_dqs(positions, joints, weights, pal),
        evaluate(track, rng.uniform(times[0], times[-1], 5000)),
    ]


@pytest.mark.skipif(not compiled_available(), reason="numba not installed or switched off")
def test_one_or_two_threads_and_any_calling_thread_give_identical_results(
    compiled: None, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(_kernels, "PARALLEL", dict.fromkeys(_kernels.PARALLEL, 1))
    monkeypatch.setattr(_kernels, "PREFAULT_BYTES", 0)  # its stores are overwritten
    monkeypatch.setattr(_kernels, "idle_core", lambda: True)
    if kernels.threads(2) < 2:
        pytest.skip("numba's pool has one thread on this machine")
    two = workload(np.random.default_rng(5))
    kernels.threads(1)
    one = workload(np.random.default_rng(5))
    kernels.threads(2)
    other: list[list[np.ndarray]] = []  # a worker thread: the one-thread kernels
    worker = threading.Thread(target=lambda: other.append(workload(np.random.default_rng(5))))
    worker.start()
    worker.join()
    kernels.use("numpy")
    reference = workload(np.random.default_rng(5))
    for a, b, c, d in zip(two, one, other[0], reference, strict=True):
        assert np.array_equal(a, b)
        assert np.array_equal(a, c)
        assert np.allclose(a, d, atol=1e-12, rtol=1e-12)


@pytest.mark.skipif(not compiled_available(), reason="numba not installed or switched off")
def test_every_dispatch_reaches_its_kernel(compiled: None, monkeypatch: pytest.MonkeyPatch) -> None:
    """Broadcast shapes included: a silent fall back to numpy would pass every comparison."""
    called: list[str] = []
    real = _kernels.run

    def spy(family: object, name: str, *args: object, **kw: object) -> None:
        called.append(name)
        real(family, name, *args, **kw)  # type: ignore[arg-type]

    monkeypatch.setattr(_kernels, "run", spy)
    assert isinstance(_kernels.idle_core(), bool)
    rng = np.random.default_rng(3)
    q = rng.normal(size=(50, 4))
    q /= np.linalg.norm(q, axis=-1, keepdims=True)
    v = rng.normal(size=(50, 3))
    calls = {
        "multiply": lambda: quat.multiply(q[0], q),
        "rotate": lambda: quat.rotate(q, v[0]),
        "slerp": lambda: quat.slerp(q[0], q[1], np.linspace(0, 1, 50)),
        "as_matrix": lambda: quat.as_matrix(q),
        "from_matrix": lambda: quat.from_matrix(quat.as_matrix(q)),
        "from_rotvec": lambda: quat.from_rotvec(v),
        "as_rotvec": lambda: quat.as_rotvec(q),
    }
    # the kernels workload() does not reach: per-joint rotations, the chain form, per-frame
    # skinning positions, linear tracks
    skeleton = Skeleton.from_offsets(["a", "b", "c"], [-1, 0, 1], v[:3])
    local = q[:48].reshape(16, 3, 4)
    pal = np.broadcast_to(np.eye(4), (5, 3, 4, 4))
    moving = rng.normal(size=(5, 20, 3))
    joints = rng.integers(0, 3, (20, 2)).astype(np.int32)
    weights = rng.dirichlet(np.ones(2), 20)
    times = np.cumsum(rng.uniform(0.01, 0.1, 10))
    calls |= {
        "model_rotations": lambda: model_rotations(skeleton, local),
        "chain_to_model": lambda: chain_to_model([-1, 0, 1], local, v[:48].reshape(16, 3, 3)),
        "lbs_points_batched": lambda: skin_lbs(moving, joints, weights, pal),
        "linear": lambda: evaluate(Track(times, rng.normal(size=(10, 6))), np.linspace(0, 1, 40)),
    }
    for name, call in calls.items():
        called.clear()
        call()
        assert name in called, (name, called)
    workload(rng)
    for name in ("local_to_model", "lbs_points", "lbs_normals", "dqs", "hermite", "slerp"):
        assert name in called, (name, called)


@pytest.mark.skipif(not compiled_available(), reason="numba not installed or switched off")
def test_fresh_results_are_prefaulted_before_a_parallel_launch(
    compiled: None, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A result the call allocates is mapped by the calling thread before a parallel kernel
    writes it; a caller's ``out=`` buffer and one-thread launches are left alone."""
    monkeypatch.setattr(_kernels, "PARALLEL", dict.fromkeys(_kernels.PARALLEL, 1))
    monkeypatch.setattr(_kernels, "idle_core", lambda: True)
    if kernels.threads(2) < 2:
        pytest.skip("numba's pool has one thread on this machine")
    seen: list[np.ndarray] = []
    real = _kernels.prefault
    monkeypatch.setattr(_kernels, "prefault", lambda out: (seen.append(out), real(out)))
    rng = np.random.default_rng(4)
    skeleton = Skeleton.from_offsets(["a", "b"], [-1, 0], rng.normal(size=(2, 3)))
    q = rng.normal(size=(3000, 2, 4))
    q /= np.linalg.norm(q, axis=-1, keepdims=True)
    pose = Pose(np.zeros((3000, 2, 3)), q, np.ones((3000, 2, 3)))
    result = local_to_model(skeleton, pose)
    assert len(seen) == 1 and np.shares_memory(seen[0], result)
    seen.clear()
    local_to_model(skeleton, pose, out=np.empty((3000, 2, 4, 4)))
    assert not seen
    matrices = quat.as_matrix(q)
    assert len(seen) == 1 and np.shares_memory(seen[0], matrices)
    seen.clear()
    points = rng.normal(size=(100, 3))
    joints = rng.integers(0, 2, (100, 2)).astype(np.int32)
    weights = rng.dirichlet(np.ones(2), 100)
    pal = local_to_model(skeleton, pose)[:200]
    seen.clear()
    skinned = skin_lbs(points, joints, weights, pal)
    assert len(seen) == 1 and np.shares_memory(seen[0], skinned)
    seen.clear()
    skin_lbs(points, joints, weights, pal, out=np.empty((200, 100, 3)))
    assert not seen
    kernels.threads(1)
    try:
        local_to_model(skeleton, pose)
    finally:
        kernels.threads(2)
    assert not seen


def test_aligned_tables() -> None:
    """The kernels' tables start on a cache line, whatever numpy's allocator returns."""
    for count in (0, 1, 7, 1000):
        for kind in (np.float64, np.int32, np.float32):
            arr = _kernels.aligned(count, kind)
            assert arr.shape == (count,) and arr.dtype == kind
            assert arr.flags.writeable and arr.flags.c_contiguous
            assert count == 0 or arr.ctypes.data % _kernels.ALIGN == 0  # empty: no data
    source = np.arange(24.0).reshape(2, 3, 4).transpose(2, 0, 1)  # not contiguous
    got = _kernels.flat_aligned(source)
    assert got.ctypes.data % _kernels.ALIGN == 0
    assert np.array_equal(got, np.ascontiguousarray(source).reshape(-1))
    assert np.shares_memory(_kernels.flat_aligned(got), got)  # already aligned: no copy
    assert _kernels.flat_aligned(np.arange(5), np.float64).dtype == np.float64


@pytest.mark.skipif(not compiled_available(), reason="numba not installed or switched off")
def test_skinning_kernels_read_aligned_palettes(
    compiled: None, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The palette tables every skinning kernel reads by vector loads start on a cache line."""
    seen: dict[str, list[int]] = {}
    real = _kernels.run

    def spy(family: object, name: str, *args: object, **kw: object) -> None:
        seen[name] = [a.ctypes.data % _kernels.ALIGN for a in args if isinstance(a, np.ndarray)]
        real(family, name, *args, **kw)  # type: ignore[arg-type]

    monkeypatch.setattr(_kernels, "run", spy)
    rng = np.random.default_rng(6)
    points = rng.normal(size=(300, 3))
    joints = rng.integers(0, 5, (300, 4)).astype(np.int32)
    weights = rng.dirichlet(np.ones(4), 300)
    pal = np.broadcast_to(np.eye(4), (80, 5, 4, 4)).copy()
    pal[:, :, :3, 3] = rng.normal(size=(80, 5, 3))
    skin_lbs(points, joints, weights, pal)
    kv, _, table = seen["lbs_points"][:3]
    assert kv == 0 and table == 0
    moving = points + rng.normal(scale=0.01, size=(80, 300, 3))
    skin_lbs(moving, joints, weights, pal, normals=points)
    assert seen["lbs_points_batched"][3] == 0 and seen["lbs_normals"][3] == 0
    skin_dqs(points, joints, weights, pal)
    assert seen["dqs"][0] == 0


def test_prefault_stores_one_byte_per_page(monkeypatch: pytest.MonkeyPatch) -> None:
    out = np.full(3 * 4096 // 8 + 5, np.pi)
    monkeypatch.setattr(_kernels, "PREFAULT_BYTES", 0)
    _kernels.prefault(out)
    raw = out.view(np.uint8)
    assert np.all(raw[::4096] == 0)
    changed = np.flatnonzero(raw != np.full_like(out, np.pi).view(np.uint8))
    assert set(changed.tolist()) <= set(range(0, raw.size, 4096))
    small = np.full(10, np.pi)
    monkeypatch.setattr(_kernels, "PREFAULT_BYTES", 1 << 20)
    _kernels.prefault(small)  # below the size: untouched
    assert np.all(small == np.pi)


@pytest.mark.skipif(not Path("/proc/self/task").is_dir(), reason="Linux's /proc is needed")
def test_idle_core_does_not_count_this_process_s_own_busy_threads(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """A thread of this process that is running (as a thread pool's workers spin right after
    a parallel kernel) is not another program taking the cores: with ``/proc/loadavg`` saying
    every core is taken by us, a core still counts as idle."""
    import hashlib

    stop = threading.Event()
    data = bytes(1 << 22)

    def spin() -> None:  # hashing a large buffer runs without the GIL: state R in /proc
        while not stop.is_set():
            hashlib.sha256(data).digest()

    worker = threading.Thread(target=spin)
    worker.start()
    try:
        seen = max(_kernels._own_running() for _ in range(200))
    finally:
        stop.set()
        worker.join()
    assert seen >= 1
    running = _kernels._runnable()
    assert running is not None and running >= 1  # this thread, at least
    monkeypatch.setattr(_kernels, "_runnable", lambda: os.cpu_count() or 1)
    monkeypatch.setattr(_kernels, "_own_running", lambda: 1)
    assert _kernels.idle_core()  # cores running, one of them ours
    monkeypatch.setattr(_kernels, "_own_running", lambda: 0)
    assert not _kernels.idle_core()  # cores running, none ours
