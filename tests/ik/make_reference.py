"""Write ``tests/ik/reference_outputs.npz``: solver outputs recorded from the batched code
before the single-call fast paths existed (commit cbc2faa), for fixed seeds. Run from the
repository root (``python3 tests/ik/make_reference.py``) only to record a deliberate change of
the solvers' results; ``test_single_call.py`` compares today's outputs against the file."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from ik_helpers import limits_for, random_pose

from armatura.app.ik_bench import setup
from armatura.ik.ccd import ccd
from armatura.ik.fabrik import fabrik
from armatura.ik.jacobian import dls
from armatura.ik.two_bone import two_bone
from armatura.skeleton import Skeleton

OUT = Path(__file__).resolve().parent / "reference_outputs.npz"
BATCH = 24


def leg() -> Skeleton:
    return Skeleton.from_offsets(
        ["hips", "thigh", "shin", "foot"],
        [-1, 0, 1, 2],
        [[0, 1, 0], [0.1, 0, 0], [0, -0.45, 0.02], [0, -0.42, 0]],
    )


def problems() -> dict[str, np.ndarray]:
    """Every recorded case: inputs and outputs, by name."""
    out: dict[str, np.ndarray] = {}
    problem = setup(10, BATCH, 7)
    sk = problem.skeleton
    rng = np.random.default_rng(11)
    far = problem.targets.copy()
    far[::4] *= 1.7  # some unreachable
    start = random_pose(sk, BATCH, rng, spread=0.4)
    out["chain_targets"] = far
    out["chain_rotation"] = start.rotation
    limits = limits_for(10)
    for name, fn in (("fabrik", fabrik), ("dls", dls), ("ccd", ccd)):
        for tag, pose, kw in (
            ("rest", sk.rest, {}),
            ("posed", start, {}),
            ("limits", start, {"limits": limits}),
        ):
            res = fn(sk, pose, problem.chain, far, **kw)
            for field in ("rotations_local", "positions", "error", "iterations"):
                out[f"{name}_{tag}_{field}"] = np.asarray(getattr(res, field))
    sk2 = leg()
    targets = rng.normal(size=(BATCH, 3)) * 0.4 + np.array([0.1, 0.5, 0.1])
    poles = rng.normal(size=(BATCH, 3)) + np.array([0.0, 0.5, 2.0])
    swivel = rng.uniform(-1, 1, BATCH)
    pose2 = random_pose(sk2, BATCH, rng, spread=0.6)
    out["two_bone_targets"], out["two_bone_poles"], out["two_bone_swivel"] = targets, poles, swivel
    out["two_bone_rotation"] = pose2.rotation
    chain = ("thigh", "shin", "foot")
    for tag, pose, kw in (
        ("plain", sk2.rest, {}),
        ("pole", pose2, {"pole": poles}),
        ("swivel_soft", pose2, {"swivel": swivel, "soft": 0.1}),
    ):
        res = two_bone(sk2, pose, chain, targets, **kw)
        for field in ("rotations_local", "positions", "error"):
            out[f"two_bone_{tag}_{field}"] = np.asarray(getattr(res, field))
    return out


if __name__ == "__main__":
    np.savez_compressed(OUT, **problems())
    print(f"wrote {OUT}")
