"""Inverse kinematics: armatura's FABRIK, CCD and DLS against ikpy, FABRIK-paper style.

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

from _timing import Case, Config, Row
from armatura.app.ik_bench import SOLVERS, Comparison, compare, ikpy_available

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


def _all(config: Config) -> list[Row]:
    return rows(run(config.quick))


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


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="1,000 targets, ikpy on 30")
    parser.add_argument("--targets", type=int, help="number of targets (default 10,000)")
    parser.add_argument("--ikpy-targets", type=int, help="targets ikpy is timed on (300)")
    args = parser.parse_args(argv)
    _print(run(args.quick, targets=args.targets, ikpy_targets=args.ikpy_targets))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
