"""Tests for armatura.agents.bodies: walk cycles driven by crowd velocities.

References: world feet by forward kinematics (planted feet do not slide), Alexander's stride rule
``2.3 L (v^2 / g L)^0.3`` with the humanoid's leg (hip joint 0.90 m above the toes), foot strikes
counted from the feet's heights, headings against ``atan2(vx, vz)``.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from armatura.agents.bodies import CrowdBodies, crowd_bodies
from armatura.errors import ValidationError
from armatura.motion import humanoid_skeleton
from armatura.skeleton.fk import local_to_model

FPS = 30.0
LEG = 0.90  # humanoid_skeleton(1.75): hips 0.95, upper legs 0.05 below, toes on the ground


def walk(velocity: np.ndarray, frames: int = 240) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Constant velocities ``(N, 2)``: times, positions, velocities."""
    t = np.arange(frames) / FPS
    v = np.broadcast_to(np.asarray(velocity, dtype=float), (frames, *np.shape(velocity))).copy()
    p = t[:, None, None] * v + np.arange(v.shape[1])[None, :, None] * 3.0
    return t, p, v


def world_joint(bodies: CrowdBodies, agent: int, joint: str) -> np.ndarray:
    model = local_to_model(bodies.skeleton, bodies.pose(agent))
    return model[:, bodies.skeleton.index(joint), :3, 3]


def alexander_cadence(v: np.ndarray, leg: float = LEG) -> np.ndarray:
    return 2.0 * v / (2.3 * leg * (v * v / (9.81 * leg)) ** 0.3)


def test_shapes() -> None:
    t, p, v = walk(np.array([[0.0, 1.2], [0.5, 0.0], [0.0, 0.0]]), frames=20)
    b = crowd_bodies(t, p, v)
    j = len(b.skeleton)
    assert b.rotations.shape == (20, 3, j, 4)
    assert b.root_translation.shape == (20, 3, 3)
    assert b.headings.shape == b.speeds.shape == b.phases.shape == (20, 3)
    assert np.allclose(np.linalg.norm(b.rotations, axis=-1), 1.0)


@pytest.mark.parametrize("speed", [0.9, 1.2, 1.65])
def test_feet_planted_at_constant_speed(speed: float) -> None:
    direction = np.array([np.sin(0.7), np.cos(0.7)])  # any heading, not only +Z
    t, p, v = walk((speed * direction)[None], frames=180)
    b = crowd_bodies(t, p, v)
    for foot in ("LeftFoot", "RightFoot"):
        world = world_joint(b, 0, foot)[30:]
        planted = world[:, 1] < world[:, 1].min() + 0.002
        both = planted[1:] & planted[:-1]
        horizontal = np.linalg.norm(np.diff(world[:, [0, 2]], axis=0), axis=1) * FPS
        assert both.sum() > 20
        assert np.mean(horizontal[both]) / speed < 0.2


@pytest.mark.parametrize("speed", [0.6, 1.0, 1.4, 1.8])
def test_cadence_follows_alexander(speed: float) -> None:
    t, p, v = walk(np.array([[0.0, speed]]), frames=360)
    b = crowd_bodies(t, p, v)
    rate = np.diff(b.phases[:, 0])[20:] * FPS * 2.0  # steps per second
    assert np.allclose(rate, alexander_cadence(np.array(speed)), rtol=1e-9)
    # the feet agree: strikes of the left foot over 12 s, two steps each
    y = world_joint(b, 0, "LeftFoot")[:, 1]
    planted = y < y.min() + 0.002
    strikes = np.flatnonzero(planted[1:] & ~planted[:-1]) + 1
    measured = 2.0 * (strikes.size - 1) / (t[strikes[-1]] - t[strikes[0]])
    assert measured == pytest.approx(float(alexander_cadence(np.array(speed))), rel=0.05)


def test_cadence_grows_with_speed() -> None:
    speeds = np.array([0.3, 0.6, 0.9, 1.2, 1.5, 1.8])
    t, p, v = walk(np.stack([np.zeros(6), speeds], -1), frames=60)
    rate = np.diff(crowd_bodies(t, p, v).phases, axis=0)[-1]
    assert np.all(np.diff(rate) > 0)


def test_agents_stopped_stand_still() -> None:
    t, p, v = walk(np.zeros((2, 2)), frames=30)
    b = crowd_bodies(t, p, v)
    assert np.all(b.rotations == b.rotations[:1])
    assert np.all(b.root_translation == b.root_translation[:1])
    assert np.all(np.isfinite(b.rotations)) and np.all(b.headings == 0.0)
    # the standing pose is the rest pose, hips at their rest height over the agent's position
    assert np.allclose(b.rotations[0, 0, 1:], b.skeleton.rest.rotation[1:])
    assert np.allclose(b.root_translation[0, :, 1], 0.95)


def test_stop_blends_to_standing() -> None:
    t = np.arange(150) / FPS
    v = np.zeros((150, 1, 2))
    v[:60, 0, 1] = 1.2  # walks 2 s, then stops dead
    p = np.cumsum(v, axis=0) / FPS
    b = crowd_bodies(t, p, v)
    after = b.rotations[80:]
    assert np.all(after == after[:1])  # still frames are identical
    hips = b.root_translation[:, 0, 1]
    rise = hips[-1] - hips[55:].min()  # the hips rise from the walk's crouch to standing
    assert rise > 0.03  # the walk with heel-toe rolls crouches about 4 cm (was 6 before them)
    # spread over frames, no pop: no step larger than 1.5x the walk's own bob per frame
    walking = np.max(np.abs(np.diff(hips[10:55])))
    assert np.max(np.abs(np.diff(hips[55:]))) < 1.5 * walking < 0.5 * rise
    assert b.headings[-1, 0] == pytest.approx(0.0)  # heading held


def test_zero_velocity_from_frame_zero_takes_first_heading() -> None:
    t = np.arange(60) / FPS
    v = np.zeros((60, 1, 2))
    v[30:, 0] = [1.0, 0.0]  # stands a second, then walks toward +X
    p = np.cumsum(v, axis=0) / FPS
    b = crowd_bodies(t, p, v)
    assert np.all(np.isfinite(b.rotations)) and np.all(np.isfinite(b.root_translation))
    assert np.allclose(b.headings[:, 0], np.pi / 2)


@settings(max_examples=15, deadline=None)
@given(st.floats(-np.pi, np.pi), st.floats(0.3, 2.0))
def test_heading_follows_velocity(angle: float, speed: float) -> None:
    t, p, v = walk((speed * np.array([np.sin(angle), np.cos(angle)]))[None], frames=12)
    b = crowd_bodies(t, p, v)
    assert np.allclose(np.angle(np.exp(1j * (b.headings[:, 0] - angle))), 0.0, atol=1e-9)
    toes = world_joint(b, 0, "LeftToes") - world_joint(b, 0, "LeftFoot")
    facing = np.arctan2(toes[:, 0], toes[:, 2])
    assert np.allclose(np.angle(np.exp(1j * (facing - angle))), 0.0, atol=0.35)


def test_turn_blends_without_snapping() -> None:
    t = np.arange(90) / FPS
    v = np.zeros((90, 1, 2))
    v[:45, 0] = [0.0, 1.2]
    v[45:, 0] = [-1.2, 0.0]  # an instant quarter turn toward -X
    p = np.cumsum(v, axis=0) / FPS
    h = crowd_bodies(t, p, v, smoothing=0.3).headings[:, 0]
    assert h[0] == pytest.approx(0.0) and h[-1] == pytest.approx(-np.pi / 2)
    # spread over the 0.3 s window (9 frames): no frame turns more than a ninth of it (+ rounding)
    assert np.max(np.abs(np.diff(h))) <= np.pi / 2 / 9 * 1.2


def test_reversal_turns_through_the_short_way() -> None:
    t = np.arange(60) / FPS
    v = np.zeros((60, 1, 2))
    v[:, 0, 1] = np.where(np.arange(60) < 30, 1.0, -1.0)
    v[28:32, 0, 0] = 0.3  # turning through +X
    p = np.cumsum(v, axis=0) / FPS
    h = crowd_bodies(t, p, v).headings[:, 0]
    assert np.all(np.isfinite(h)) and np.max(np.abs(np.diff(h))) < 0.6


def test_heights_scale_the_body() -> None:
    t, p, v = walk(np.array([[0.0, 1.2], [0.0, 1.2]]), frames=150)
    b = crowd_bodies(t, p, v, heights=np.array([1.75, 1.96]))
    assert b.scales == pytest.approx([1.0, 1.12])
    head = [world_joint(b, n, "Head")[:, 1].max() for n in (0, 1)]
    assert head[1] / head[0] == pytest.approx(1.12, rel=0.02)
    # the taller agent takes longer strides at a lower cadence (leg 1.12 L), feet still planted
    rate = np.diff(b.phases, axis=0)[-1] * FPS * 2.0
    assert rate[1] == pytest.approx(float(alexander_cadence(np.array(1.2), 1.12 * LEG)))
    world = world_joint(b, 1, "LeftFoot")[30:]
    planted = world[:, 1] < world[:, 1].min() + 0.002
    both = planted[1:] & planted[:-1]
    slide = np.linalg.norm(np.diff(world[:, [0, 2]], axis=0), axis=1) * FPS
    assert np.mean(slide[both]) / 1.2 < 0.2


def test_root_at_agent_position() -> None:
    t, p, v = walk(np.array([[0.8, 0.8], [0.0, 0.0]]), frames=40)
    b = crowd_bodies(t, p, v)
    # the hips sway a few centimetres about the trajectory, never more
    assert np.max(np.linalg.norm(b.root_translation[..., [0, 2]] - p, axis=-1)) < 0.05


# --- validation ---------------------------------------------------------------------------------


def test_rejects_bad_shapes() -> None:
    t, p, v = walk(np.zeros((2, 2)), frames=5)
    with pytest.raises(ValidationError, match="positions"):
        crowd_bodies(t, p[..., :1], v)
    with pytest.raises(ValidationError, match="velocities"):
        crowd_bodies(t, p, v[:, :1])
    with pytest.raises(ValidationError, match="positions"):
        crowd_bodies(t[:-1], p, v)


def test_rejects_nan_and_bad_times() -> None:
    t, p, v = walk(np.zeros((1, 2)), frames=5)
    bad = v.copy()
    bad[2, 0, 0] = np.nan
    with pytest.raises(ValidationError, match="velocities"):
        crowd_bodies(t, p, bad)
    with pytest.raises(ValidationError, match="times"):
        crowd_bodies(t[::-1], p, v)


def test_rejects_bad_options() -> None:
    t, p, v = walk(np.zeros((2, 2)), frames=5)
    with pytest.raises(ValidationError, match="heights"):
        crowd_bodies(t, p, v, heights=np.array([1.7, -1.0]))
    with pytest.raises(ValidationError, match="skeleton_height"):
        crowd_bodies(t, p, v, skeleton=humanoid_skeleton(1.6), heights=np.array([1.7, 1.8]))
    with pytest.raises(ValidationError, match="reference_speeds"):
        crowd_bodies(t, p, v, reference_speeds=(1.2, 0.6))
    with pytest.raises(ValidationError, match="stop_speed"):
        crowd_bodies(t, p, v, stop_speed=1.0)
    with pytest.raises(ValidationError, match="skeleton"):
        crowd_bodies(t, p, v, skeleton="humanoid")  # type: ignore[arg-type]


def test_single_frame() -> None:
    t, p, v = walk(np.array([[0.0, 1.0]]), frames=1)
    b = crowd_bodies(t, p, v)
    assert b.frame_count == 1 and np.all(np.isfinite(b.rotations))
