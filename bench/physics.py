"""The ragdoll: simulation steps per second in armatura/MuJoCo and in PyBullet; hit tests.

Usage (from the repository root)::

    PYTHONPATH=src python bench/physics.py [--quick]

One ragdoll, one process: :func:`armatura.physics.ragdoll_from_skeleton` on the built-in
humanoid (21 bodies, 75 kg) dropped from its rest pose 0.3 m above the floor, 1/480 s steps,
gravity along -Y. Rows:

- ``armatura passive_ragdoll``: the whole job (start state, MuJoCo model built from MjSpec,
  the stepping loop with its per-frame records, the bake back to a clip at 120 fps);
- ``mujoco mj_step``: the bare MuJoCo step on the model armatura exports (``export_mjcf``);
- ``pybullet stepSimulation``: the same bodies, capsules, masses and inertias built with
  ``createMultiBody`` (a one-hinge joint is a revolute joint; a ball or a set of hinges is a
  spherical joint, which PyBullet leaves unlimited; no self-collision, PyBullet's default),
  joint motors switched off. PyBullet is optional (``pip install pybullet``); without it the
  row says so.

- ``armatura active_ragdoll``: the active ragdoll (servos and pins, their torques and forces
  computed in numpy every step) holding the same pose.

Each row: the best of a few runs of 2 s of simulated time (0.5 s with ``--quick``): steps per
second and microseconds per step (the live budget: one call per step), and the ratio to the
bare MuJoCo step.

**Hit tests**: 10,000 rays (1,000 with ``--quick``) from random points 2 to 4 m around the
figure towards random points of its capsules, against the 21 capsules of the posed humanoid:

- ``armatura hit_test``: the closed form over rays x capsules in numpy (one call);
- ``per-ray loop``: the same closed form called once per ray (a Python loop);
- ``mujoco mj_ray``: MuJoCo's own ray cast on armatura's model at the same pose, once per ray
  (the floor excluded), a check that both find the same hits and distances;
- ``armatura hit_test`` / ``mujoco mj_multiRay`` from one point (MuJoCo's batched call casts
  only from a single origin).

Rays per second and microseconds per ray, and the ratio to armatura's call.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from functools import partial
from pathlib import Path

if __name__ == "__main__":  # run as a script: find armatura's sources if it is not installed
    try:
        import armatura  # noqa: F401
    except ImportError:
        sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "src"))

import numpy as np

from _timing import best_seconds
from armatura.anim.record import record
from armatura.motion import humanoid_skeleton
from armatura.physics import (
    RagdollSpec,
    active_ragdoll,
    export_mjcf,
    passive_ragdoll,
    ragdoll_from_skeleton,
)
from armatura.physics.coords import to_coordinates
from armatura.skeleton import Pose, local_to_model

__all__ = ["main"]

cold = partial(best_seconds, warm_up=False)  # the first call is timed too

DT = 1.0 / 480.0
LIFT = 0.3


def _lifted(pose: Pose) -> Pose:
    t = pose.translation.copy()
    t[..., 0, 1] += LIFT
    return Pose(t, pose.rotation, pose.scale)


def _mujoco_steps(spec: RagdollSpec, pose: Pose, steps: int) -> Callable[[], object]:
    import mujoco

    model = mujoco.MjModel.from_xml_string(export_mjcf(spec, pose))
    data = mujoco.MjData(model)
    q = to_coordinates(spec, pose)

    def run() -> None:
        mujoco.mj_resetData(model, data)
        data.qpos[:3] = q[:3]
        data.qpos[3:7] = np.roll(q[3:7], 1)
        for _ in range(steps):
            mujoco.mj_step(model, data)

    return run


def _pybullet_steps(spec: RagdollSpec, pose: Pose, steps: int) -> Callable[[], object] | str:
    try:
        import pybullet as p
    except ImportError:
        return "not installed (pip install pybullet)"
    client = p.connect(p.DIRECT)
    p.setGravity(0, -9.81, 0, physicsClientId=client)
    p.setTimeStep(DT, physicsClientId=client)
    plane = p.createCollisionShape(p.GEOM_PLANE, planeNormal=[0, 1, 0], physicsClientId=client)
    p.createMultiBody(0, plane, physicsClientId=client)
    model = local_to_model(spec.skeleton, pose)
    shapes = []
    for b in range(spec.body_count):
        a, z = spec.capsule[b]
        length = float(np.linalg.norm(z - a))
        shapes.append(
            p.createCollisionShape(
                p.GEOM_CAPSULE, radius=float(spec.radius[b]), height=max(length, 1e-4),
                collisionFramePosition=((a + z) / 2).tolist(),
                collisionFrameOrientation=spec.inertia_rotation[b].tolist(),
                physicsClientId=client,
            )
        )  # fmt: skip
    frames = model[spec.body_joint]
    rel = [
        np.linalg.inv(frames[spec.body_parent[b]]) @ frames[b] for b in range(1, spec.body_count)
    ]
    kinds = []
    axes = []
    for b in range(1, spec.body_count):
        hinges = spec.hinges_of(b)
        single = spec.joint_type[b] == "hinges" and hinges.size == 1
        kinds.append(p.JOINT_REVOLUTE if single else p.JOINT_SPHERICAL)
        axes.append(spec.hinge_axis[hinges[0]].tolist() if single else [0, 0, 1])
    from armatura.math import quat

    body = p.createMultiBody(
        baseMass=float(spec.mass[0]), baseCollisionShapeIndex=shapes[0],
        basePosition=frames[0, :3, 3].tolist(),
        baseOrientation=quat.from_matrix(frames[0, :3, :3]).tolist(),
        linkMasses=spec.mass[1:].tolist(), linkCollisionShapeIndices=shapes[1:],
        linkVisualShapeIndices=[-1] * (spec.body_count - 1),
        linkPositions=[r[:3, 3].tolist() for r in rel],
        linkOrientations=[quat.from_matrix(r[:3, :3]).tolist() for r in rel],
        linkInertialFramePositions=spec.com[1:].tolist(),
        linkInertialFrameOrientations=spec.inertia_rotation[1:].tolist(),
        linkParentIndices=[int(x) for x in spec.body_parent[1:]],
        linkJointTypes=kinds, linkJointAxis=axes, physicsClientId=client,
    )  # fmt: skip
    for j in range(spec.body_count - 1):
        p.changeDynamics(body, j, localInertiaDiagonal=spec.inertia[j + 1].tolist(),
                         physicsClientId=client)  # fmt: skip
        if kinds[j] == p.JOINT_REVOLUTE:
            p.setJointMotorControl2(body, j, p.VELOCITY_CONTROL, force=0, physicsClientId=client)
        else:
            p.setJointMotorControlMultiDof(body, j, p.POSITION_CONTROL, targetPosition=[0, 0, 0, 1],
                                           force=[0, 0, 0], physicsClientId=client)  # fmt: skip
    state = p.saveState(physicsClientId=client)

    def run() -> None:
        p.restoreState(state, physicsClientId=client)
        for _ in range(steps):
            p.stepSimulation(physicsClientId=client)

    return run


def _rays(spec: RagdollSpec, pose: Pose, count: int, rng: np.random.Generator) -> tuple:
    from armatura.physics.hits import capsules_world

    a, b = capsules_world(spec, pose)
    pick = rng.integers(0, spec.body_count, count)
    aim = a[pick] + rng.uniform(0, 1, (count, 1)) * (b - a)[pick] + rng.normal(0, 0.1, (count, 3))
    centre = local_to_model(spec.skeleton, pose)[0, :3, 3]
    away = rng.normal(size=(count, 3))
    away /= np.linalg.norm(away, axis=-1, keepdims=True)
    origin = centre + away * rng.uniform(2.0, 4.0, (count, 1))
    return origin, aim - origin


def _mujoco_rays(spec: RagdollSpec, pose: Pose) -> tuple:
    import mujoco

    model = mujoco.MjModel.from_xml_string(export_mjcf(spec, pose))
    data = mujoco.MjData(model)
    q = to_coordinates(spec, pose)
    data.qpos[:3] = q[:3]
    data.qpos[3:7] = np.roll(q[3:7], 1)
    mujoco.mj_forward(model, data)
    return mujoco, model, data


def hit_rows(count: int) -> None:
    """Print the hit-test table (module doc)."""
    from armatura.physics.hits import capsules_world, hit_test, ray_capsule

    skeleton = humanoid_skeleton()
    spec = ragdoll_from_skeleton(skeleton)
    pose = skeleton.rest
    rng = np.random.default_rng(0)
    origin, direction = _rays(spec, pose, count, rng)
    unit = direction / np.linalg.norm(direction, axis=-1, keepdims=True)
    a, b = capsules_world(spec, pose)
    ours = hit_test(spec, pose, origin, direction)
    mj, model, data = _mujoco_rays(spec, pose)
    geom = np.zeros(1, dtype=np.int32)

    def per_ray() -> None:
        for k in range(count):
            ray_capsule(origin[k : k + 1], direction[k : k + 1], a, b, spec.radius)

    def mj_rays() -> np.ndarray:
        out = np.empty(count)
        for k in range(count):
            out[k] = mj.mj_ray(model, data, origin[k], unit[k], None, True, 0, geom)
        return out

    theirs = mj_rays()
    found = theirs >= 0
    agree = np.array_equal(found, ours.hit)
    gap = np.abs(theirs[found] - ours.distance[found]).max() if found.any() else 0.0
    point = origin[0]
    fan = direction + origin - point  # the same targets, from one point
    fan_unit = (fan / np.linalg.norm(fan, axis=-1, keepdims=True)).ravel()
    ids, dist = np.zeros(count, dtype=np.int32), np.zeros(count)

    def multi() -> None:
        mj.mj_multiRay(model, data, point, fan_unit, None, True, 0, ids, dist, None, count, 1e9)

    repeats = 5
    rows = [
        ("armatura hit_test", cold(lambda: hit_test(spec, pose, origin, direction), repeats)),
        ("per-ray loop (same closed form)", cold(per_ray, 1)),
        ("mujoco mj_ray, one call per ray", cold(mj_rays, 1)),
        ("armatura hit_test, from one point",
         cold(lambda: hit_test(spec, pose, np.broadcast_to(point, fan.shape), fan), repeats)),
        ("mujoco mj_multiRay, from one point", cold(multi, repeats)),
    ]  # fmt: skip
    print(f"\nhit tests: {count} rays, {spec.body_count} capsules; {int(ours.hit.sum())} hit; "
          f"mj_ray finds the same hits: {agree}, distances within {gap:.1e} m")  # fmt: skip
    print(f"{'':40s} {'rays/s':>12s} {'us/ray':>9s} {'vs armatura':>12s}")
    base = rows[0][1]
    for name, value in rows:
        print(f"{name:40s} {count / value:12.0f} {value / count * 1e6:9.2f} {value / base:11.2f}x")


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="0.5 s of simulated time per run")
    args = parser.parse_args(argv)
    seconds = 0.5 if args.quick else 2.0
    steps = round(seconds / DT)
    skeleton = humanoid_skeleton()
    spec = ragdoll_from_skeleton(skeleton)
    pose = _lifted(skeleton.rest)
    hold = record("hold", skeleton, np.array([0.0, 1.0]), pose.broadcast_to((2,)))

    def job() -> None:
        passive_ragdoll(spec, hold, 0.5, duration=seconds, fps=120.0)

    def active() -> None:
        active_ragdoll(spec, hold, 0.5, duration=seconds, fps=120.0)

    rows: list[tuple[str, float | str]] = [
        ("armatura passive_ragdoll (whole job)", cold(job, 3)),
        ("armatura active_ragdoll (whole job)", cold(active, 3)),
        ("mujoco mj_step (armatura's model)", cold(_mujoco_steps(spec, pose, steps), 3)),
    ]
    bullet = _pybullet_steps(spec, pose, steps)
    rows.append(("pybullet stepSimulation", bullet if isinstance(bullet, str) else cold(bullet, 3)))
    bare = rows[2][1]
    print(f"ragdoll: {spec.body_count} bodies, {spec.hinge_body.size} hinges, "
          f"{spec.joint_type.count('ball')} balls; {steps} steps of {DT * 1e3:.3f} ms")  # fmt: skip
    print(f"{'':40s} {'steps/s':>10s} {'us/step':>9s} {'vs mj_step':>11s}")
    for name, value in rows:
        if isinstance(value, str):
            print(f"{name:40s} {value}")
            continue
        ratio = value / bare if isinstance(bare, float) else float("nan")
        print(f"{name:40s} {steps / value:10.0f} {value / steps * 1e6:9.1f} {ratio:10.2f}x")
    hit_rows(1000 if args.quick else 10000)


if __name__ == "__main__":
    main()
