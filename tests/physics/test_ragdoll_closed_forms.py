"""The MuJoCo ragdoll against closed forms: a pendulum's period, free fall, a pose at rest."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("mujoco")

from armatura.math import quat
from armatura.motion import humanoid_skeleton
from armatura.physics import RagdollSpec, Settings, ragdoll_from_skeleton
from armatura.physics._mujoco import simulate
from armatura.physics.coords import (
    coordinate_count,
    from_coordinates,
    to_coordinates,
)
from armatura.skeleton import Pose, Skeleton, local_to_model

G = 9.81


def _pendulum(length: float, radius: float, mass: float) -> RagdollSpec:
    """A fixed pivot joint and one capsule hanging from a hinge about +X along -Y."""
    skeleton = Skeleton.from_offsets(
        ["pivot", "bob", "bob_end"], [-1, 0, 1], [[0, 2, 0], [0, 0, 0], [0, -length, 0]]
    )
    # the capsule's own inertia, written here from the solid-capsule formula
    vc, vs = np.pi * radius**2 * length, 4 / 3 * np.pi * radius**3
    mc, ms = mass * vc / (vc + vs), mass * vs / (vc + vs)
    across = mc * (length**2 / 12 + radius**2 / 4) + ms * (
        2 * radius**2 / 5 + length**2 / 4 + 3 * length * radius / 8
    )
    along = mc * radius**2 / 2 + ms * 2 * radius**2 / 5
    return RagdollSpec(
        skeleton=skeleton,
        body_joint=np.array([0, 1]),
        body_parent=np.array([-1, 0]),
        joint_type=("fixed", "hinges"),
        capsule=np.array([[[0, 0, 0], [0, 0.01, 0]], [[0, 0, 0], [0, -length, 0]]]),
        radius=np.array([0.01, radius]),
        mass=np.array([1.0, mass]),
        com=np.array([[0, 0, 0], [0, -length / 2, 0]]),
        inertia=np.array([[1e-4] * 3, [across, across, along]]),
        inertia_rotation=np.array([[0, 0, 0, 1.0], quat.from_two_vectors([0, 0, 1], [0, -1, 0])]),
        hinge_body=np.array([1]),
        hinge_axis=np.array([[1.0, 0, 0]]),
        hinge_range=np.array([[-np.pi, np.pi]]),
        ball_range=np.zeros(2),
        exclude=np.array([[0, 1]]),
    )


def test_pendulum_period_matches_closed_form() -> None:
    length, radius, mass = 0.5, 0.03, 2.0
    spec = _pendulum(length, radius, mass)
    vc, vs = np.pi * radius**2 * length, 4 / 3 * np.pi * radius**3
    mc, ms = mass * vc / (vc + vs), mass * vs / (vc + vs)
    across = mc * (length**2 / 12 + radius**2 / 4) + ms * (
        2 * radius**2 / 5 + length**2 / 4 + 3 * length * radius / 8
    )
    d = length / 2
    period = 2 * np.pi * np.sqrt((across + mass * d**2) / (mass * G * d))
    settings = Settings(timestep=1e-3, floor=False, damping=0.0, armature=0.0)
    start = spec.skeleton.rest
    rec = simulate(spec, start, np.array([np.radians(2.0)]), np.zeros(1), steps=4000,
                   settings=settings)  # fmt: skip
    angle = rec.coordinates[:, 0]
    t = np.arange(angle.size) * 1e-3
    down = np.flatnonzero((angle[:-1] > 0) & (angle[1:] <= 0))
    cross = t[down] + angle[down] / (angle[down] - angle[down + 1]) * 1e-3
    measured = float(np.mean(np.diff(cross)))
    assert abs(measured - period) / period < 0.01, (measured, period)


def _centre_of_mass(spec: RagdollSpec, pose: Pose) -> np.ndarray:
    """The ragdoll's centre of mass ``(..., 3)``, from each body's frame and its mass centre."""
    model = local_to_model(spec.skeleton, pose)[..., spec.body_joint, :, :]
    points = np.einsum("...bij,bj->...bi", model[..., :3, :3], spec.com) + model[..., :3, 3]
    return np.einsum("...bi,b->...i", points, spec.mass) / spec.mass.sum()


def test_free_fall_matches_half_g_t_squared() -> None:
    skeleton = humanoid_skeleton()
    spec = ragdoll_from_skeleton(skeleton)
    dt = 1.0 / 480.0
    settings = Settings(timestep=dt, floor=False)
    q = to_coordinates(spec, skeleton.rest)
    rec = simulate(spec, skeleton.rest, q, np.zeros(coordinate_count(spec)[1]), steps=480,
                   settings=settings)  # fmt: skip
    t = np.arange(481) * dt
    com = _centre_of_mass(spec, from_coordinates(spec, skeleton.rest, rec.coordinates))
    fall = com[0, 1] - com[:, 1]
    # semi-implicit Euler falls g dt^2 n (n + 1) / 2: 1/2 g t^2 plus 1/2 g t dt
    assert np.all(np.abs(fall - 0.5 * G * t**2) <= 0.5 * G * t * dt + 1e-6)
    assert abs(fall[-1] - 0.5 * G * 1.0) / (0.5 * G) < 0.005
    drift = np.abs(com[:, [0, 2]] - com[0, [0, 2]]).max()
    assert drift < 1e-4, drift


def test_pose_at_rest_without_gravity_round_trips() -> None:
    skeleton = humanoid_skeleton()
    spec = ragdoll_from_skeleton(skeleton)
    rng = np.random.default_rng(3)
    q = to_coordinates(spec, skeleton.rest)
    nq, nv = coordinate_count(spec)
    # a bent pose inside every range (each hinge up to 0.2 rad), nothing to collide with
    lo, hi = spec.hinge_range.T
    hinge_slots = [k for k in range(7, nq) if k not in _ball_slots(spec)]
    q[hinge_slots] = np.clip(rng.uniform(-0.2, 0.2, lo.size), lo, hi)
    pose = from_coordinates(spec, skeleton.rest, q)
    rec = simulate(spec, pose, to_coordinates(spec, pose), np.zeros(nv), steps=480,
                   settings=Settings(gravity=0.0, floor=False, self_collision=False))  # fmt: skip
    back = from_coordinates(spec, pose, rec.coordinates[-1])
    angle = quat.angle_between(back.rotation, pose.rotation)
    assert float(np.max(angle)) < 1e-6
    assert np.allclose(back.translation, pose.translation, atol=1e-6)


def _ball_slots(spec: RagdollSpec) -> set[int]:
    from armatura.physics.coords import quaternion_starts

    return {s + k for s in quaternion_starts(spec)[1:] for k in range(4)}
