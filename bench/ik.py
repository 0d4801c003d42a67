"""Inverse kinematics: armatura's FABRIK, CCD and DLS against ikpy, FABRIK-paper style, and the
latency of one call (a batch of one, as a game calls IK per character per frame).

Usage (from the repository root)::

    PYTHONPATH=src python bench/ik.py [--quick] [--targets N] [--ikpy-targets M]

or as the ``ik`` group of ``bench/run.py``. The problem is :func:`armatura.app.ik_bench.setup`:
a 10-joint chain (9 solved ball joints and the end effector, 1 unit long, gently bent), 10,000
random reachable targets (1,000 with ``--quick``), tolerance ``1e-4`` of the chain length, no
limits, at most 100 iterations, every solve starting from the rest pose. As in Table 1 of
Aristidou & Lasenby's FABRIK paper, each solver gets its median iterations and its time per
solve; ``reached`` and the largest end-effector error are measured the same way for all
(armatura FK of the returned rotations).

armatura solves all targets in one batched call; ikpy solves one target per call, so it is
timed on the first 300 targets (30 quick), each ball joint being three revolute links (x, y,
z) and its ``least_squares`` stopped as soon as it is within the tolerance (see
:mod:`armatura.app.ik_bench`). ``ratio = ikpy / ours`` per solve: the target is >= 100x at equal or
better error.

The second table is per call: the median of many single calls (one target, the rest pose, each
solver's defaults) in microseconds, the lowest of 5 such medians (the machine may be shared),
beside the batched time per solve and solves per second, and ikpy's median per call on the same
chain; two-bone runs on a 3-joint chain of the same setup (:func:`armatura.app.ik_bench.setup`
with 3 joints), against ikpy on that chain (6 revolute links). Targets per call: two-bone <= 50
us, FABRIK and DLS <= 200 us.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

if __name__ == "__main__":  # run as a script: find _timing and, if needed, armatura's sources
    HERE = Path(__file__).resolve().parent
    sys.path.insert(0, str(HERE))
    try:
        import armatura  # noqa: F401
    except ImportError:
        sys.path.insert(0, str(HERE.parent / "src"))

from dataclasses import dataclass

from _timing import Case, Config, Row
from armatura.app.ik_bench import (
    SOLVERS,
    Comparison,
    compare,
    ikpy_available,
    latency,
    run_ikpy,
    run_solver,
    setup,
)

__all__ = ["cases", "main"]

GROUP = "ik"
JOINTS = 10
REPEATS = 3  # armatura's batched call: best of 3 after a warm-up; ikpy: one timed pass


def _sizes(quick: bool) -> tuple[int, int]:
    """(targets, targets ikpy is timed on)."""
    return (1_000, 30) if quick else (10_000, 300)


def run(quick: bool, *, targets: int | None = None, ikpy_targets: int | None = None) -> Comparison:
    n, m = _sizes(quick)
    return compare(
        JOINTS,
        n if targets is None else targets,
        0,
        ikpy=ikpy_available(),
        ikpy_targets=m if ikpy_targets is None else ikpy_targets,
        repeats=REPEATS,
    )


@dataclass(frozen=True, slots=True)
class Latency:
    """One solver's single-call latency beside its batched cost (microseconds) and ikpy's
    median per call on the same chain (None without ikpy)."""

    solver: str
    joints: int
    us_per_call: float
    batched_us_per_solve: float
    ikpy_us_per_call: float | None

    @property
    def batched_solves_per_s(self) -> float:
        return 1e6 / self.batched_us_per_solve


def latencies(comparison: Comparison, quick: bool) -> list[Latency]:
    """Single-call latency of two-bone (3-joint chain) and of the chain solvers (the
    comparison's chain), with the batched figures and ikpy per call."""
    calls = 100 if quick else 200
    chain_peer = comparison.row("ikpy")
    out = []
    small = setup(3, 1_000 if quick else 10_000, 0)
    batched = run_solver(small, "two_bone", repeats=REPEATS)
    peer = run_ikpy(small, count=20 if quick else 100) if ikpy_available() else None
    out.append(
        Latency(
            "two_bone",
            3,
            latency(small, "two_bone", calls=10 * calls),
            batched.us_per_solve,
            None if peer is None else peer.us_per_call,
        )
    )
    for solver in ("fabrik", "dls", "ccd"):
        mine = comparison.row(solver)
        assert mine is not None
        out.append(
            Latency(
                solver,
                comparison.setup.joints,
                latency(comparison.setup, solver, calls=calls),
                mine.us_per_solve,
                None if chain_peer is None else chain_peer.us_per_call,
            )
        )
    return out


def rows(comparison: Comparison) -> list[Row]:
    """One ``bench/run.py`` row per armatura solver against ikpy; times are for all targets
    (ikpy's extrapolated from the targets it was timed on)."""
    n = len(comparison.setup.targets)
    peer = comparison.row("ikpy")
    out = []
    for solver in SOLVERS:
        mine = comparison.row(solver)
        assert mine is not None
        name = f"ik {solver} {comparison.setup.joints} joints x {n:,}"
        ours_s = mine.us_per_solve * 1e-6 * n
        if peer is None:
            out.append(
                Row(GROUP, name, "ikpy", ours_s, None, None, "ikpy not installed", (REPEATS, 0))
            )
            continue
        iterations = "-" if peer.median_iterations is None else f"{peer.median_iterations:g}"
        note = (
            f"reached {mine.reached_fraction:.1%} vs {peer.reached_fraction:.1%}, max err "
            f"{mine.max_error:.1e} vs {peer.max_error:.1e}, median iters "
            f"{mine.median_iterations:g} vs {iterations}; ikpy timed on {peer.targets:,} "
            f"targets, x{n / peer.targets:.3g}"
        )
        peer_s = peer.us_per_solve * 1e-6 * n
        out.append(Row(GROUP, name, "ikpy least_squares", ours_s, peer_s, None, note, (REPEATS, 1)))
    return out


def latency_rows(found: list[Latency]) -> list[Row]:
    """One ``bench/run.py`` row per solver: one call against one ikpy call."""
    out = []
    for item in found:
        name = f"ik {item.solver} {item.joints} joints, one call (batch 1, median)"
        peer = None if item.ikpy_us_per_call is None else item.ikpy_us_per_call * 1e-6
        note = (
            f"batched {item.batched_us_per_solve:,.1f} us/solve "
            f"({item.batched_solves_per_s:,.0f} solves/s); one call / batched "
            f"{item.us_per_call / item.batched_us_per_solve:,.1f}x"
        )
        out.append(Row(GROUP, name, "ikpy per call", item.us_per_call * 1e-6, peer, None, note))
    return out


def _all(config: Config) -> list[Row]:
    comparison = run(config.quick)
    return rows(comparison) + latency_rows(latencies(comparison, config.quick))


def cases(config: Config) -> list[Case]:
    return [Case(GROUP, "ik", _all)]


def _print(comparison: Comparison) -> None:
    from rich.console import Console
    from rich.table import Table

    problem = comparison.setup
    peer = comparison.row("ikpy")
    table = Table(
        title=f"IK, {problem.joints}-joint chain, {len(problem.targets):,} reachable targets, "
        f"tolerance {problem.tolerance:.0e} (chain length {problem.length:g})"
    )
    for column in ("solver", "reached", "max error", "median iterations", "us / solve"):
        table.add_column(column, justify="left" if column == "solver" else "right")
    table.add_column("ikpy / ours", justify="right")
    table.add_column("targets", justify="right")
    for row in comparison.rows:
        ratio = "-" if peer is None else f"{peer.us_per_solve / row.us_per_solve:,.0f}x"
        iterations = "-" if row.median_iterations is None else f"{row.median_iterations:g}"
        table.add_row(
            row.solver,
            f"{row.reached_fraction:.1%}",
            f"{row.max_error:.2e}",
            iterations,
            f"{row.us_per_solve:,.1f}",
            ratio,
            f"{row.targets:,}",
        )
    console = Console(width=max(120, Console().width))
    console.print(table)
    for row in comparison.rows:
        if row.note:
            console.print(f"{row.solver}: {row.note}", highlight=False)
    if peer is None:
        console.print("ikpy not installed (pip install 'armatura[bench]'): no ratios")
        return
    for solver in SOLVERS:
        mine = comparison.row(solver)
        assert mine is not None
        ratio = peer.us_per_solve / mine.us_per_solve
        equal = mine.reached_fraction >= peer.reached_fraction and mine.max_error <= max(
            peer.max_error, problem.tolerance
        )
        verdict = "meets" if ratio >= 100 and equal else "misses"
        console.print(
            f"{solver}: {ratio:,.0f}x faster per solve than ikpy; reached "
            f"{mine.reached_fraction:.1%} vs {peer.reached_fraction:.1%}, max error "
            f"{mine.max_error:.1e} vs {peer.max_error:.1e} -> {verdict} the target "
            "(>= 100x at equal or better error)",
            highlight=False,
        )


def _print_latency(found: list[Latency]) -> None:
    from rich.console import Console
    from rich.table import Table

    table = Table(
        title="IK, one call (batch 1, rest pose, the solver's defaults): median, best of 5 rounds"
    )
    columns = (
        "solver", "joints", "us / call", "batched us / solve", "batched solves / s",
        "call / batched", "ikpy us / call", "ikpy / ours (per call)",
    )  # fmt: skip
    for column in columns:
        table.add_column(column, justify="left" if column == "solver" else "right")
    for item in found:
        peer = item.ikpy_us_per_call
        table.add_row(
            item.solver,
            str(item.joints),
            f"{item.us_per_call:,.1f}",
            f"{item.batched_us_per_solve:,.1f}",
            f"{item.batched_solves_per_s:,.0f}",
            f"{item.us_per_call / item.batched_us_per_solve:,.1f}x",
            "-" if peer is None else f"{peer:,.0f}",
            "-" if peer is None else f"{peer / item.us_per_call:,.0f}x",
        )
    console = Console(width=max(120, Console().width))
    console.print(table)
    goals = {"two_bone": 50.0, "fabrik": 200.0, "dls": 200.0}
    for item in found:
        if item.solver in goals:
            goal = goals[item.solver]
            verdict = "meets" if item.us_per_call <= goal else "misses"
            console.print(
                f"{item.solver}: {item.us_per_call:,.1f} us per call -> {verdict} the target "
                f"(<= {goal:g} us)",
                highlight=False,
            )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="1,000 targets, ikpy on 30")
    parser.add_argument("--targets", type=int, help="number of targets (default 10,000)")
    parser.add_argument("--ikpy-targets", type=int, help="targets ikpy is timed on (300)")
    args = parser.parse_args(argv)
    comparison = run(args.quick, targets=args.targets, ikpy_targets=args.ikpy_targets)
    _print(comparison)
    _print_latency(latencies(comparison, args.quick))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
