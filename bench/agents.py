"""Crowd steps: armatura's ORCA against RVO2 (pyrvo) and PySocialForce on the same scenario.

The scenario is the circle swap (``circle-N``: N agents on a circle, each to the antipodal
point, radius 0.25 m, preferred speed 1.3 m/s, time step 0.1 s, 10 neighbours within 5 m, time
horizon 2 s), advanced 40 steps from the start so the agents are moving and meeting, then one
step is timed (best of several on copies of the same state). N = 100, 1,000 and 10,000
(quick: 100 and 1,000).

- **pyrvo** (the RVO2 library's C++ ORCA, Python bindings): ``do_step``, and ``do_step`` plus
  the per-agent ``set_agent_pref_velocity`` loop a Python user must write each step.
- **PySocialForce** (social force model, numpy): ``Simulator.step``; it is timed up to 1,000
  agents (its pairwise forces are N^2 in memory and time).

The ratio is peer / ours; the growth of our step time from 100 to 10,000 agents is printed
beside the 11.1 ms of a 90 Hz frame.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
import time
from collections.abc import Iterator

import numpy as np

from _timing import Case, Config, Row, best_of, skipped
from armatura.agents.crowd import CrowdParams, CrowdState, preferred_velocities, step
from armatura.agents.scenarios import scenario

__all__ = ["cases"]

GROUP = "agents"
DT = 0.1
WARM_STEPS = 40


@contextlib.contextmanager
def _elsewhere() -> Iterator[None]:
    """PySocialForce writes ``file.log`` into the working directory when imported."""
    here = os.getcwd()
    with tempfile.TemporaryDirectory() as folder:
        os.chdir(folder)
        try:
            yield
        finally:
            os.chdir(here)


def _warm(count: int) -> tuple[CrowdState, CrowdParams]:
    spec = scenario("circle-100") if count == 100 else None
    if spec is None:
        from armatura.agents.scenarios import _circle

        spec = _circle(count)
    state, params = spec.state, spec.params
    for _ in range(WARM_STEPS):
        state = step(state, DT, params, preferred=preferred_velocities(state, params=params))
    return state, params


def _ours(state: CrowdState, params: CrowdParams) -> CrowdState:
    return step(state, DT, params, preferred=preferred_velocities(state, params=params))


def _rvo(state: CrowdState, params: CrowdParams) -> tuple[float, float] | None:
    try:
        import pyrvo
    except ImportError:
        return None
    sim = pyrvo.RVOSimulator(
        DT, params.neighbor_distance, params.max_neighbors, params.time_horizon,
        params.obstacle_time_horizon, 0.25, 1.95,
    )  # fmt: skip
    for p, v in zip(state.positions, state.velocities, strict=True):
        i = sim.add_agent((float(p[0]), float(p[1])))
        sim.set_agent_velocity(i, (float(v[0]), float(v[1])))
    preferred = preferred_velocities(state, params=params)
    n = state.count

    def with_loop() -> None:
        for i in range(n):
            sim.set_agent_pref_velocity(i, (float(preferred[i, 0]), float(preferred[i, 1])))
        sim.do_step()

    with_loop()
    best_step, best_loop = np.inf, np.inf
    for _ in range(5):
        start = time.perf_counter()
        sim.do_step()
        best_step = min(best_step, time.perf_counter() - start)
        start = time.perf_counter()
        with_loop()
        best_loop = min(best_loop, time.perf_counter() - start)
    return best_step, best_loop


def _social_force(state: CrowdState) -> float | None:
    try:
        with _elsewhere():
            import pysocialforce as psf
    except ImportError:
        return None
    initial = np.concatenate([state.positions, state.velocities, state.goals], axis=1)
    with _elsewhere():
        sim = psf.Simulator(initial)
        sim.step(1)
        best = np.inf
        for _ in range(3):
            start = time.perf_counter()
            sim.step(1)
            best = min(best, time.perf_counter() - start)
    return best


def _case(count: int) -> Case:
    def run(config: Config) -> list[Row]:
        state, params = _warm(count)
        ours = best_of(lambda: _ours(state, params), config)
        name = f"crowd step, circle-{count}"
        note = f"ours {1e3 * ours.seconds:.2f} ms per step (90 Hz frame: 11.1 ms)"
        rows: list[Row] = []
        rvo = _rvo(state, params)
        if rvo is None:
            rows.append(skipped(GROUP, name, "pyrvo (RVO2)", "pyrvo not installed"))
        else:
            rows.append(Row(GROUP, name, "pyrvo do_step (C++)", ours.seconds, rvo[0], None, note,
                            (ours.runs, 5)))  # fmt: skip
            rows.append(Row(GROUP, name, "pyrvo do_step + pref-velocity loop", ours.seconds,
                            rvo[1], None, note, (ours.runs, 5)))  # fmt: skip
        if count <= 1_000:
            force = _social_force(state)
            if force is None:
                rows.append(skipped(GROUP, name, "PySocialForce", "pysocialforce not installed"))
            else:
                rows.append(Row(GROUP, name, "PySocialForce Simulator.step", ours.seconds, force,
                                None, note, (ours.runs, 3)))  # fmt: skip
        return rows

    return Case(GROUP, f"crowd_{count}", run)


def cases(config: Config) -> list[Case]:
    sizes = (100, 1_000) if config.quick else (100, 1_000, 10_000)
    return [_case(n) for n in sizes]
