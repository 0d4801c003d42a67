"""Deep input: load time per N of a glTF parent chain and of BVH chains / siblings.

``PYTHONPATH=src python bench/deep.py [N ...]`` (default 1000 2000 4000 8000 20000) prints, per
N, the seconds of ``armatura.io.gltf.read`` on an N-node chain, of pygltflib's own load of the
same JSON (``GLTF2.from_json``, which the reader runs as its last-guard check; ``json.loads``
beside it), and of ``armatura.io.bvh.read`` on an N-joint chain and on N siblings. The files
come from the generators of ``tests/io/test_deep_input.py``. A benchmark prints, never asserts.
"""

from __future__ import annotations

import json
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT / "src"), str(ROOT / "tests"), str(ROOT / "tests" / "io")]

import pygltflib  # noqa: E402
from test_deep_input import bvh_chain, bvh_siblings, gltf_chain  # noqa: E402

from armatura.io import bvh, gltf  # noqa: E402


def _seconds(call: Callable[..., object], *args: object, **kwargs: object) -> float:
    start = time.perf_counter()
    call(*args, **kwargs)
    return time.perf_counter() - start


def main(sizes: list[int]) -> None:
    head = ("N", "gltf.read", "pygltflib", "json", "bvh chain", "bvh flat")
    print(" ".join(f"{h:>10}" for h in head))
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        for n in sizes:
            g = gltf_chain(folder / f"chain{n}.gltf", n)
            text = g.read_text()
            b = bvh_chain(folder / f"chain{n}.bvh", n)
            s = bvh_siblings(folder / f"flat{n}.bvh", n)
            ours = _seconds(gltf.read, g)
            peer = _seconds(pygltflib.GLTF2.from_json, text, infer_missing=True)
            plain = _seconds(json.loads, text)
            chain = _seconds(bvh.read, b)
            flat = _seconds(bvh.read, s)
            print(f"{n:>10}", " ".join(f"{t:>10.3f}" for t in (ours, peer, plain, chain, flat)))
            sys.stdout.flush()


if __name__ == "__main__":
    main([int(a) for a in sys.argv[1:]] or [1000, 2000, 4000, 8000, 20000])
