"""Timing, result rows and cross-check helpers shared by every benchmark group.

Times are wall-clock (``time.perf_counter``): one warm-up call, then the best of ``repeats``
timed calls. Calls slower than ``budget_s`` get fewer repeats (at least one) so a slow peer
cannot blow the run's time budget. Nothing here asserts on a time: benchmarks report, tests
check.
"""

from __future__ import annotations

import gc
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "Case",
    "Config",
    "Peer",
    "Row",
    "Timed",
    "best_of",
    "best_seconds",
    "compare",
    "max_abs",
    "quat_max_abs",
    "skipped",
    "wxyz",
    "xyzw",
]


@dataclass(frozen=True, slots=True)
class Config:
    """Sizes and repeat counts for one run (``quick`` shrinks everything)."""

    quick: bool
    repeats: int
    budget_s: float
    seed: int = 0

    @classmethod
    def make(cls, *, quick: bool) -> Config:
        return cls(quick=quick, repeats=3 if quick else 5, budget_s=1.0 if quick else 3.0)

    def rng(self) -> np.random.Generator:
        return np.random.default_rng(self.seed)


@dataclass(frozen=True, slots=True)
class Timed:
    """Best wall-clock seconds over ``runs`` timed calls, and the last call's result."""

    seconds: float
    runs: int
    result: Any


def best_seconds(call: Callable[[], object], repeats: int, *, warm_up: bool = True) -> float:
    """The best wall-clock seconds of ``repeats`` calls of ``call`` (after one untimed call
    when ``warm_up``): the plain form the stand-alone benchmarks use."""
    if warm_up:
        call()
    best = math.inf
    for _ in range(max(1, repeats)):
        start = time.perf_counter()
        call()
        best = min(best, time.perf_counter() - start)
    return best


def best_of(fn: Callable[[], Any], config: Config, *, repeats: int | None = None) -> Timed:
    """One warm-up call of ``fn``, then the best of up to ``repeats`` timed calls.

    The warm-up is timed too; if it shows that the repeats would take longer than
    ``config.budget_s``, fewer are run (never fewer than one). The garbage collector runs
    once before the warm-up and is off during the timed calls, as in :mod:`timeit` (a
    collection before every call, as here before, walked every object of the benchmark
    process and left the caches cold for the next call: 0.4-0.5 ms on a 3 ms skinning call).
    """
    want = config.repeats if repeats is None else repeats
    gc.collect()
    start = time.perf_counter()
    result = fn()
    warm = time.perf_counter() - start
    runs = max(1, min(want, math.floor(config.budget_s / max(warm, 1e-9))))
    best = math.inf
    enabled = gc.isenabled()
    gc.disable()
    try:
        for _ in range(runs):
            start = time.perf_counter()
            result = fn()
            best = min(best, time.perf_counter() - start)
    finally:
        if enabled:
            gc.enable()
    return Timed(best, runs, result)


@dataclass(slots=True)
class Row:
    """One line of the table: our time against one peer's on the same inputs.

    ``ratio`` is ``peer / ours``: above 1 means we are faster. ``diff`` is the largest
    absolute difference between the two results (``None`` when not comparable).
    """

    group: str
    name: str
    peer: str
    ours_s: float | None
    peer_s: float | None
    diff: float | None = None
    note: str = ""
    runs: tuple[int, int] = field(default=(0, 0))

    @property
    def ratio(self) -> float | None:
        if self.ours_s is None or self.peer_s is None or self.ours_s <= 0:
            return None
        return self.peer_s / self.ours_s


@dataclass(frozen=True, slots=True)
class Case:
    """A named benchmark that produces one or more rows when run."""

    group: str
    name: str
    run: Callable[[Config], list[Row]]


def skipped(group: str, name: str, peer: str, note: str, peer_timed: Timed | None = None) -> Row:
    """A row for a benchmark whose one side could not run, with the reason (and the peer's
    time when it did run)."""
    if peer_timed is None:
        return Row(group, name, peer, None, None, None, note)
    return Row(group, name, peer, None, peer_timed.seconds, None, note, (0, peer_timed.runs))


def max_abs(a: ArrayLike, b: ArrayLike) -> float:
    """Largest absolute elementwise difference."""
    return float(np.max(np.abs(np.asarray(a, dtype=np.float64) - np.asarray(b, dtype=np.float64))))


def quat_max_abs(a: ArrayLike, b: ArrayLike) -> float:
    """Largest absolute difference between quaternions, insensitive to sign (``q == -q``)."""
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    same = np.max(np.abs(a - b), axis=-1)
    flipped = np.max(np.abs(a + b), axis=-1)
    return float(np.max(np.minimum(same, flipped)))


def wxyz(q: NDArray[np.float64]) -> NDArray[np.float64]:
    """Scalar-last ``(x, y, z, w)`` to scalar-first ``(w, x, y, z)`` (pytransform3d), contiguous."""
    return np.ascontiguousarray(q[..., [3, 0, 1, 2]])


def xyzw(q: NDArray[np.float64]) -> NDArray[np.float64]:
    """Scalar-first ``(w, x, y, z)`` to scalar-last ``(x, y, z, w)``."""
    return np.ascontiguousarray(q[..., [1, 2, 3, 0]])


@dataclass(frozen=True, slots=True)
class Peer:
    """A peer's way of computing the same thing: ``fn`` is timed; ``result`` turns its output
    into our convention outside the timed region (e.g. w-first to w-last)."""

    label: str
    fn: Callable[[], Any]
    result: Callable[[Any], Any] = lambda out: out
    note: str = ""


def compare(
    group: str,
    name: str,
    config: Config,
    ours: Callable[[], Any],
    peers: list[Peer],
    diff: Callable[[Any, Any], float] = max_abs,
) -> list[Row]:
    """Time ``ours`` once and every peer on the same inputs; one row per peer."""
    mine = best_of(ours, config)
    rows = []
    for peer in peers:
        theirs = best_of(peer.fn, config)
        rows.append(
            Row(
                group,
                name,
                peer.label,
                mine.seconds,
                theirs.seconds,
                diff(mine.result, peer.result(theirs.result)),
                peer.note,
                (mine.runs, theirs.runs),
            )
        )
    return rows
