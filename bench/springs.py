"""Spring bones: joint-frames per second, all chains in one call against one chain at a time.

Usage (from the repository root)::

    PYTHONPATH=src python bench/springs.py [--quick]

The figure: ``C`` chains of 5 links (0.1 m) hanging from roots that sway (0.3 m at 2 Hz), with
gravity; "colliders" adds a sphere (0.08 m) per 10 chains that sweeps to and fro through them
at 10 m/s, and a capsule on every root. Rows, for C = 1, 10, 100 (and 1000 without ``--quick``):
:func:`armatura.physics.springs_step.simulate` on all chains in one rig ("batched") and on one
rig per chain, called once per chain ("one at a time"), in chain-joint-frames per second (C x
5 x frames / seconds, best of a few calls); ``ratio`` = batched / one at a time. The live rows
time one :func:`~armatura.physics.springs_step.step` call (microseconds, median of many). The
plain row is VRM's reference update written as loops over joints (the pseudocode of
VRMC_springBone, without colliders), one chain: what a direct port in Python runs at.

No peer: PyPI has no Python spring-bone simulation (UniVRM and three-vrm are C# and
TypeScript; the VRM add-on for Blender, ``bpy-vrm-format``, runs inside Blender's bpy only).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from collections.abc import Callable
from functools import partial
from pathlib import Path

if __name__ == "__main__":  # run as a script: find armatura's sources if it is not installed
    try:
        import armatura  # noqa: F401
    except ImportError:
        sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "src"))

import numpy as np

from armatura.physics.springs import Collider, SpringChain, SpringRig, spring_rig
from armatura.physics.springs_step import simulate, start, step
from armatura.skeleton.pose import Pose
from armatura.skeleton.skeleton import Skeleton

__all__ = ["main"]

LINKS = 5
FPS = 30.0


def figure(chains: int, frames: int) -> tuple[Skeleton, Pose, np.ndarray, list[Collider]]:
    """``chains`` hanging chains on swaying roots, and the colliders' joints (see the doc)."""
    names, parents, offsets = [], [], []
    for c in range(chains):
        base = len(names)
        names += [f"root{c}", *(f"c{c}_{i}" for i in range(LINKS + 1))]
        parents += [-1, base, *range(base + 1, base + LINKS + 1)]
        offsets += [(0.2 * c, 1.5, 0.0), (0, 0, 0), *([(0.0, -0.1, 0.0)] * LINKS)]
    bats = max(1, chains // 10)
    for b in range(bats):
        names.append(f"bat{b}")
        parents.append(-1)
        offsets.append((-1.0, 1.25, 0.0))
    skeleton = Skeleton.from_offsets(names, parents, offsets)
    times = np.arange(frames) / FPS
    pose = skeleton.rest.broadcast_to(times.shape)
    t = pose.translation.copy()
    roots = [names.index(f"root{c}") for c in range(chains)]
    t[:, roots, 0] += 0.3 * np.sin(2 * np.pi * 2.0 * times)[:, None]
    span = 0.2 * min(chains, 10) + 0.6  # each bat goes to and fro over its 10 chains
    phase = (10.0 * times) % (2 * span)
    for b in range(bats):
        t[:, names.index(f"bat{b}"), 0] = 2.0 * b - 0.3 + np.minimum(phase, 2 * span - phase)
    colliders = [Collider(f"bat{b}", 0.08) for b in range(bats)]
    colliders += [Collider(f"root{c}", 0.03, tail=(0.0, 0.0, 0.2)) for c in range(chains)]
    return skeleton, Pose(t, pose.rotation, pose.scale), times, colliders


def _best(call: Callable[[], object], repeats: int) -> float:
    best = float("inf")
    for _ in range(repeats):
        begin = time.perf_counter()
        call()
        best = min(best, time.perf_counter() - begin)
    return best


def _rigs(
    skeleton: Skeleton, chains: int, colliders: list[Collider] | None
) -> tuple[SpringRig, list[SpringRig]]:
    def chain(c: int) -> SpringChain:
        return SpringChain(f"c{c}_0", f"c{c}_{LINKS}", gravity_power=1.0, hit_radius=0.02)

    cols = colliders or []
    batched = spring_rig(skeleton, [chain(c) for c in range(chains)], cols)
    single = [spring_rig(skeleton, [chain(c)], cols) for c in range(chains)]
    return batched, single


def _each(rigs: list[SpringRig], pose: Pose, times: np.ndarray) -> list[object]:
    return [simulate(r, pose, times) for r in rigs]


def plain_vrm(offsets: np.ndarray, root: np.ndarray, dt: float) -> np.ndarray:
    """VRM's reference update as loops over joints (no colliders), one chain of straight
    links under a root that only translates; stiffness 1, drag 0.4, gravity 1 down."""
    n = offsets.shape[0] - 1
    current = np.zeros((n, 3))
    previous = np.zeros((n, 3))
    out = np.zeros((root.shape[0], n, 3))
    for k in range(root.shape[0]):
        parent = np.eye(3)
        head = root[k] + offsets[0]
        for i in range(n):
            axis = offsets[i + 1] / np.linalg.norm(offsets[i + 1])
            length = float(np.linalg.norm(offsets[i + 1]))
            if k == 0:
                nxt = head + parent @ offsets[i + 1]
                previous[i] = nxt
            else:
                nxt = current[i] + (current[i] - previous[i]) * 0.6
                nxt = nxt + dt * (parent @ axis) + dt * np.array([0.0, -1.0, 0.0])
                nxt = head + (nxt - head) / np.linalg.norm(nxt - head) * length
                previous[i] = current[i]
            current[i] = nxt
            to = parent.T @ (nxt - head)
            to /= np.linalg.norm(to)
            v, c = np.cross(axis, to), float(axis @ to)
            vx = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])
            turn = np.eye(3) + vx + vx @ vx / (1.0 + c)
            parent = parent @ turn
            out[k, i] = nxt
            head = nxt
    return out


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer frames and chains")
    args = parser.parse_args(argv)
    frames, repeats = (60, 2) if args.quick else (300, 3)
    sizes = (1, 10, 100) if args.quick else (1, 10, 100, 1000)
    print(f"spring bones, {LINKS} links per chain, {frames} frames at {FPS:g} fps")
    print(
        f"{'chains':>7} {'colliders':>10} {'batched jf/s':>14} {'one at a time':>14} "
        f"{'ratio':>7} {'max |diff| m':>13} {'live step us':>13}"
    )
    for chains in sizes:
        skeleton, pose, times, colliders = figure(chains, frames)
        for cols in (None, colliders):
            batched, single = _rigs(skeleton, chains, cols)
            work = chains * LINKS * frames
            ours = _best(partial(simulate, batched, pose, times), repeats)
            few = single[: min(chains, 20)]  # one at a time: time 20 chains, scale up
            one = _best(partial(_each, few, pose, times), 1) * chains / len(few)
            a = simulate(batched, pose, times).tail
            b = np.concatenate([simulate(r, pose, times).tail for r in few], axis=1)
            diff = float(np.abs(a[:, : b.shape[1]] - b).max())
            state = start(batched, pose[0], times[0])
            calls = []
            for k in range(1, min(frames, 40)):
                begin = time.perf_counter()
                state = step(state, batched, pose[k], times[k])
                calls.append(time.perf_counter() - begin)
            live = statistics.median(calls) * 1e6
            label = "-" if cols is None else f"{len(cols)}"
            print(
                f"{chains:>7} {label:>10} {work / ours:>14,.0f} {work / one:>14,.0f} "
                f"{one / ours:>6.1f}x {diff:>13.1e} {live:>13,.0f}"
            )
    offsets = np.array([[0.0, 1.5, 0.0], *([[0.0, -0.1, 0.0]] * LINKS)])
    root = np.zeros((frames, 3))
    root[:, 0] = 0.3 * np.sin(2 * np.pi * 2.0 * np.arange(frames) / FPS)
    plain = _best(lambda: plain_vrm(offsets, root, 1 / FPS), repeats)
    skeleton, pose, times, _ = figure(1, frames)
    rig, _ = _rigs(skeleton, 1, None)
    ours = simulate(rig, pose, times).tail
    diff = float(np.abs(ours - plain_vrm(offsets, root, 1 / FPS)).max())
    print(
        f"plain VRM loops (1 chain, no colliders): {LINKS * frames / plain:,.0f} joint-frames/s "
        f"(max |diff| against ours {diff:.1e} m)"
    )


if __name__ == "__main__":
    main()
