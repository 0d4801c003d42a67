"""Rows of the kernel benchmarks: ours under each engine, the peers, and the floors.

Every row of a kernel case is timed once per engine (``[numba]``: the compiled kernels;
``[numpy]``: the pure-numpy path, ``ARMATURA_KERNELS=numpy``), against the same peers (timed
once) on the same inputs. Its note gives the floors measured in this run on an array of the
output's size and dtype:

- ``write``: filling a preallocated output-sized array (the least any kernel must do);
- ``copy``: copying an output-sized array into another (one read and one write of it);
- ``gemm`` (compute-bound cases): the case's multiply-adds at the machine's float64 matrix
  product rate (numpy's BLAS on a 1000 x 1000 product, all cores).

``x/write`` is ours divided by the write floor: within 3x means ``x/write <= 3``.

Ours and the floors are the best of up to :data:`REPEATS` calls (within the run's time
budget), not the five of the peers: a call of a few milliseconds on the shared 2-core
machine swings by a fifth from one second to the next (a 1000 x 1000 matrix product ran at
30 to 46 GFLOP/s within ten seconds), and the best of five often missed a quiet moment for
one side of a ratio and found one for the other.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from _timing import Config, Peer, Row, Timed, best_of, best_seconds, max_abs
from armatura import kernels

__all__ = ["ENGINES", "Floors", "engine_rows", "floor_rows", "floors", "timed_engines"]


def _engines() -> tuple[str, ...]:
    return ("numba", "numpy") if kernels.available() else ("numpy",)


ENGINES = _engines()
#: the most calls ours and the floors are timed over (each a best of these, within the budget)
REPEATS = 20
_GEMM: list[float] = []


def gemm_rate(config: Config) -> float:
    """Multiply-adds per second of a float64 1000 x 1000 matrix product (best of a few)."""
    if not _GEMM:
        rng = config.rng()
        a, b = rng.normal(size=(1000, 1000)), rng.normal(size=(1000, 1000))
        _GEMM.append(1e9 / best_seconds(lambda: a @ b, 5))
    return _GEMM[0]


class Floors:
    """The floors of one output shape and dtype (and, if given, a multiply-add count)."""

    def __init__(
        self, config: Config, shape: tuple[int, ...], dtype: Any = np.float64, madds: float = 0
    ) -> None:
        out = np.empty(shape, dtype=dtype)
        source = np.ones(shape, dtype=dtype)
        self.nbytes = out.nbytes
        repeats = _repeats(config)
        self.write = best_of(lambda: out.fill(0.5), config, repeats=repeats).seconds
        self.copy = best_of(lambda: np.copyto(out, source), config, repeats=repeats).seconds
        self.gemm = madds / gemm_rate(config) if madds else None

    def note(self, ours: float) -> str:
        text = (
            f"floors ({self.nbytes / 1e6:.0f} MB out): write {self.write * 1e3:.2f} ms "
            f"(x/write {ours / self.write:.1f}), copy {self.copy * 1e3:.2f} ms"
        )
        if self.gemm is not None:
            text += f", gemm {self.gemm * 1e3:.2f} ms"
        return text


def _repeats(config: Config) -> int:
    return config.repeats if config.quick else max(config.repeats, REPEATS)


def floors(config: Config, out: np.ndarray, madds: float = 0) -> Floors:
    return Floors(config, out.shape, out.dtype, madds)


def timed_engines(
    fn: Callable[[], Any], config: Config, engines: tuple[str, ...] = ENGINES
) -> dict[str, Timed]:
    """``fn`` timed under each engine (``"numba 1 thread"``: the compiled path on one thread)."""
    out = {}
    for engine in engines:
        single = engine.endswith("1 thread")
        kernels.use(engine.split()[0])
        count = kernels.threads()
        if single:
            kernels.threads(1)
        try:
            out[engine] = best_of(fn, config, repeats=_repeats(config))
        finally:
            kernels.threads(count)
            kernels.use("auto")
    return out


def engine_rows(
    group: str,
    name: str,
    config: Config,
    ours: Callable[[], Any],
    peers: list[Peer],
    diff: Callable[[Any, Any], float] = max_abs,
    *,
    madds: float = 0,
    output: Callable[[Any], np.ndarray] = np.asarray,
) -> list[Row]:
    """One row per (engine, peer); the note names the floors of ``output(result)``."""
    mine = timed_engines(ours, config)
    theirs = [(peer, best_of(peer.fn, config)) for peer in peers]
    floor = floors(config, output(next(iter(mine.values())).result), madds)
    rows = []
    for engine, timed in mine.items():
        for peer, other in theirs:
            note = "; ".join(n for n in (peer.note, floor.note(timed.seconds)) if n)
            rows.append(
                Row(
                    group,
                    f"{name} [{engine}]",
                    peer.label,
                    timed.seconds,
                    other.seconds,
                    diff(timed.result, peer.result(other.result)),
                    note,
                    (timed.runs, other.runs),
                )
            )
    return rows


def floor_rows(
    group: str, name: str, mine: dict[str, Timed], floor: Floors, note: str = ""
) -> list[Row]:
    """Explicit rows of ours against the floors (ratio = floor / ours: 0.33 is within 3x)."""
    rows = []
    labels = [
        ("write floor: fill an output-sized array", floor.write),
        ("copy floor: read + write an output-sized array", floor.copy),
    ]
    if floor.gemm is not None:
        labels.append(("gemm floor: its multiply-adds at the BLAS rate", floor.gemm))
    for engine, timed in mine.items():
        for label, seconds in labels:
            rows.append(
                Row(
                    group,
                    f"{name} [{engine}]",
                    label,
                    timed.seconds,
                    seconds,
                    None,
                    note or "a floor, not a peer: ratio < 1 says how far above it we are",
                    (timed.runs, 0),
                )
            )
    return rows
