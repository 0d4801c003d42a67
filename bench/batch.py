"""``armatura batch convert`` over 40 files: serial, a process pool and a Dask ``LocalCluster``.

The shared BVH set (tests/data/bvh, 4 CMU and Mixamo takes, 0.7 to 2.7 MB) is copied ten
times into a temporary folder and converted to GLB three ways, each into a fresh folder:
in this process (``workers=1``), on a process pool of ``--workers`` processes, and on a Dask
``LocalCluster`` of as many single-threaded worker processes (its start-up is timed on its own
and left out of its files/s). Each way must write the same bytes; the script checks that and
prints files/s and the ratio to serial. Run: ``python3 bench/batch.py [--workers N]``.
"""

from __future__ import annotations

import argparse
import logging
import shutil
import tempfile
import time
from pathlib import Path

from armatura.app.batch import MANIFEST, batch

DATA = Path(__file__).resolve().parents[1] / "tests" / "data" / "bvh"
COPIES = 10


def _outputs(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in folder.iterdir() if p.name != MANIFEST}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--workers", type=int, default=2)
    workers = parser.parse_args().workers
    from distributed import LocalCluster

    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        (root / "in").mkdir()
        for k in range(COPIES):
            for p in sorted(DATA.glob("*.bvh")):
                shutil.copy(p, root / "in" / f"{p.stem}_{k:02d}.bvh")
        pattern = str(root / "in" / "*.bvh")
        count = len(list((root / "in").iterdir()))
        rows: list[tuple[str, float]] = []
        start = time.perf_counter()
        batch("convert", pattern, root / "serial", workers=1)
        rows.append(("serial (this process)", time.perf_counter() - start))
        start = time.perf_counter()
        batch("convert", pattern, root / "pool", workers=workers)
        rows.append((f"process pool, {workers} workers", time.perf_counter() - start))
        start = time.perf_counter()
        with LocalCluster(
            n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None,
            silence_logs=logging.CRITICAL,
        ) as cluster:  # fmt: skip
            started = time.perf_counter() - start
            start = time.perf_counter()
            batch("convert", pattern, root / "dask", scheduler=cluster.scheduler_address)
            rows.append((f"Dask LocalCluster, {workers} workers", time.perf_counter() - start))
        same = _outputs(root / "serial") == _outputs(root / "pool") == _outputs(root / "dask")
        print(f"armatura batch convert: {count} BVH files -> GLB; identical outputs: {same}")
        serial = rows[0][1]
        for name, seconds in rows:
            print(f"  {name:<32} {seconds:7.2f} s  {count / seconds:6.1f} files/s  "
                  f"x{serial / seconds:.2f} vs serial")  # fmt: skip
        print(f"  (LocalCluster start-up {started:.2f} s, not counted)")


if __name__ == "__main__":
    main()
