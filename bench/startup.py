"""Start-up time of the command line: ``armatura --help`` and ``armatura info`` on the bundled
walk, as subprocesses, against a bare interpreter and one that imports numpy.

Usage (from the repository root)::

    python bench/startup.py [--runs N]

Each command runs ``N`` times (default 7) after one warm-up run (the file cache); the table
shows the median wall-clock seconds and the ratios to ``python -c pass`` and to
``python -c "import numpy"``. Targets on the 2-core dev machine: ``--help`` under 0.5 s and
``info`` under 1 s. A benchmark reports; it never asserts (tests/cli/test_startup.py checks
which modules load).
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
WALK = ROOT / "src" / "armatura" / "data" / "walk.bvh"
TARGETS = {"armatura --help": 0.5, "armatura info walk.bvh": 1.0}


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT / "src") + os.pathsep + env.get("PYTHONPATH", "")
    return env


def median_seconds(command: list[str], runs: int) -> float:
    """Median wall-clock seconds of ``command`` over ``runs`` runs, after one warm-up."""
    env = _env()
    subprocess.run(command, capture_output=True, env=env, check=False)
    times = []
    for _ in range(runs):
        start = time.perf_counter()
        subprocess.run(command, capture_output=True, env=env, check=False)
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=7, help="timed runs per command")
    runs = parser.parse_args().runs
    py = sys.executable
    commands = {
        "python -c pass": [py, "-c", "pass"],
        'python -c "import numpy"': [py, "-c", "import numpy"],
        "armatura --help": [py, "-m", "armatura", "--help"],
        "armatura info walk.bvh": [py, "-m", "armatura", "info", str(WALK)],
    }
    seconds = {name: median_seconds(cmd, runs) for name, cmd in commands.items()}
    bare, numpy = seconds["python -c pass"], seconds['python -c "import numpy"']
    print(f"start-up, median of {runs} runs ({os.cpu_count()} CPUs, Python "
          f"{sys.version.split()[0]})")  # fmt: skip
    print(f"{'command':<28} {'seconds':>8} {'/ pass':>7} {'/ numpy':>8} {'target':>8}")
    for name, s in seconds.items():
        target = TARGETS.get(name)
        mark = "" if target is None else f"< {target:g} s" + (" ok" if s < target else " MISS")
        print(f"{name:<28} {s:8.3f} {s / bare:6.1f}x {s / numpy:7.1f}x {mark:>8}")


if __name__ == "__main__":
    main()
