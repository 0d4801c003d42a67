"""Spring bones: the closed-form rest of one joint, VRM's reference update, and no tail inside
a collider however fast the collider or the character moves."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation
from spring_reference import vrm_chain

from armatura.anim.clip import Channel, Clip
from armatura.anim.sample import sample
from armatura.anim.track import Track
from armatura.errors import ValidationError
from armatura.motion import humanoid_skeleton
from armatura.physics.springs import Collider, SpringChain, spring_rig
from armatura.physics.springs_step import bake_springs, simulate, start, step
from armatura.skeleton.fk import local_to_model
from armatura.skeleton.pose import Pose
from armatura.skeleton.skeleton import Skeleton

LINK = 0.1


def hanging(links: int = 4, extra: list[tuple[str, tuple[float, float, float]]] = ()) -> Skeleton:
    """``base`` at 1.5 m, a chain ``h0 .. h<links>`` hanging down, then extra roots."""
    names = ["base", *(f"h{i}" for i in range(links + 1)), *(n for n, _ in extra)]
    parents = [-1, 0, *range(1, links + 1), *([-1] * len(extra))]
    offsets = [(0, 1.5, 0), (0, 0, 0), *([(0, -LINK, 0)] * links), *(o for _, o in extra)]
    return Skeleton.from_offsets(names, parents, offsets)


def animated(skeleton: Skeleton, times: np.ndarray, moves: dict[str, np.ndarray]) -> Pose:
    """The rest pose at ``times`` with the named joints' translations replaced."""
    pose = skeleton.rest.broadcast_to(times.shape)
    translation = pose.translation.copy()
    for name, path in moves.items():
        translation[:, skeleton.index(name)] = path
    return Pose(translation, pose.rotation, pose.scale)


def segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance of points ``p (..., 3)`` to segments ``a, b (..., 3)``, written plainly."""
    ab = b - a
    t = np.clip(np.sum((p - a) * ab, -1) / np.maximum(np.sum(ab * ab, -1), 1e-300), 0, 1)
    return np.linalg.norm(p - (a + t[..., None] * ab), axis=-1)


@pytest.mark.parametrize(
    ("stiffness", "power", "gravity_dir"),
    [(2.0, 1.0, (0, -1, 0)), (0.5, 3.0, (0, -1, 0)), (1.0, 1.0, (0, 0, 1)), (4.0, 0.5, (1, -1, 0))],
)
def test_one_joint_settles_where_stiffness_and_gravity_balance(
    stiffness: float, power: float, gravity_dir: tuple[float, float, float]
) -> None:
    # a bone along +x: at rest the step adds nothing but a radial push, so the tail points
    # along stiffness * x + gravity_power * g (the fixed point of VRM's update)
    skeleton = Skeleton.from_offsets(
        ["base", "a", "b"], [-1, 0, 1], [[0, 1, 0], [0, 0, 0], [0.3, 0, 0]]
    )
    chain = SpringChain("a", "b", stiffness=stiffness, drag=0.3, gravity_power=power,
                        gravity_dir=gravity_dir)  # fmt: skip
    times = np.arange(3000) / 60.0
    result = simulate(spring_rig(skeleton, [chain]), skeleton.rest.broadcast_to(times.shape), times)
    g = np.asarray(gravity_dir, float) / np.linalg.norm(gravity_dir)
    want = stiffness * np.array([1.0, 0, 0]) + power * g
    want = np.array([0, 1, 0]) + 0.3 * want / np.linalg.norm(want)
    np.testing.assert_allclose(result.tail[-1, 0], want, atol=1e-9)
    # and the joint's rotation points the bone there: tan(angle) = power sin / (s + power cos)
    turned = Rotation.from_quat(result.rotation[-1, 0]).apply([0.3, 0, 0])
    np.testing.assert_allclose(turned + np.array([0.0, 1.0, 0.0]), want, atol=1e-9)


@pytest.mark.parametrize("center", [False, True])
def test_matches_vrm_reference_update_without_colliders(center: bool) -> None:
    skeleton = hanging()
    times = np.arange(90) / 30.0
    root = np.stack([0.4 * np.sin(5 * times), 1.5 + 0.1 * np.cos(3 * times), 2 * times], -1)
    stiffness, drag = np.array([1.0, 2.0, 0.5, 3.0]), np.array([0.4, 0.2, 0.6, 0.1])
    power = np.array([1.0, 0.0, 2.0, 0.5])
    chain = SpringChain("h0", "h4", stiffness=stiffness, drag=drag, gravity_power=power,
                        center="base" if center else None)  # fmt: skip
    result = simulate(
        spring_rig(skeleton, [chain]), animated(skeleton, times, {"base": root}), times
    )
    offsets = np.array([[0, 0, 0], *([[0, -LINK, 0]] * 4)], float)
    tails, rots = vrm_chain(
        offsets, root, 1 / 30.0, stiffness=stiffness, drag=drag,
        gravity=power[:, None] * [0, -1, 0], center=center,
    )  # fmt: skip
    np.testing.assert_allclose(result.tail, tails, atol=1e-9)
    dots = np.abs(np.sum(result.rotation * rots, -1))
    np.testing.assert_allclose(dots, 1.0, atol=1e-9)


def test_center_takes_the_run_out_of_the_sway() -> None:
    skeleton = hanging()
    times = np.arange(60) / 30.0
    run = np.stack([np.zeros_like(times), np.full_like(times, 1.5), 6.0 * times], -1)
    run[times > 1.0, 2] = 6.0  # a stop
    pose = animated(skeleton, times, {"base": run})
    for center, sways in ((None, True), ("base", False)):
        rig = spring_rig(skeleton, [SpringChain("h0", "h4", center=center)])
        result = simulate(rig, pose, times)
        angle = 2 * np.arccos(np.clip(np.abs(result.rotation[..., 3]), 0, 1))
        assert (angle.max() > 0.05) == sways


def swept(fps: float, speed: float, tail: tuple[float, float, float] | None = None):
    skeleton = hanging(extra=[("bat", (-1.0, 1.33, 0.0))])
    times = np.arange(int(2.0 / speed * fps) + 1) / fps
    path = np.array([-1.0, 1.33, 0.0]) + np.outer(speed * times, [1.0, 0.0, 0.0])
    collider = (
        Collider("bat", 0.08, offset=(0, 0, -0.1), tail=tail) if tail else Collider("bat", 0.08)
    )
    chain = SpringChain("h0", "h4", gravity_power=1.0, hit_radius=0.02)
    rig = spring_rig(skeleton, [chain], [collider])
    return skeleton, rig, times, path, collider


@pytest.mark.parametrize("fps", [30.0, 60.0])
@pytest.mark.parametrize("tail", [None, (0.0, 0.0, 0.1)])
def test_collider_swept_at_10_m_s_never_holds_a_tail(fps: float, tail) -> None:
    skeleton, rig, times, path, collider = swept(fps, 10.0, tail)
    result = simulate(rig, animated(skeleton, times, {"bat": path}), times)
    a = path[:, None] + collider.offset
    b = path[:, None] + (collider.offset if tail is None else np.asarray(tail))
    gap = segment_distance(result.tail, a, b) - (0.08 + 0.02)
    assert gap.min() >= -1e-9
    assert gap.min() < 1e-3  # it did hit the chain
    assert not result.inside.any()
    # VRM's reference update, at the same speed, leaves tails inside the sphere
    if tail is None:
        offsets = np.array([[0, 1.5, 0], *([[0, -LINK, 0]] * 4)], float)
        naive, _ = vrm_chain(
            offsets, np.zeros_like(path), 1 / fps, stiffness=np.ones(4), drag=np.full(4, 0.4),
            gravity=np.tile([0, -1.0, 0], (4, 1)), spheres=path[:, None], radii=np.array([0.08]),
            hit_radius=0.02,
        )  # fmt: skip
        assert (np.linalg.norm(naive - path[:, None], axis=-1) - 0.1).min() < -0.01


@pytest.mark.parametrize("speed", [100.0, 1000.0])
def test_any_speed(speed: float) -> None:
    skeleton, rig, times, path, _ = swept(30.0, speed)
    times = np.arange(8) / 30.0
    path = np.array([-1.0, 1.33, 0.0]) + np.outer(speed * (times - 0.1), [1.0, 0, 0])
    result = simulate(rig, animated(skeleton, times, {"bat": path}), times)
    gap = np.linalg.norm(result.tail - path[:, None], axis=-1) - 0.1
    assert gap.min() >= -1e-9 and result.substeps.max() > 10


def hair_rig() -> tuple[Skeleton, list[Collider]]:
    """The humanoid with a 4-joint hair chain behind the head."""
    body = humanoid_skeleton()
    head = body.index("Head")
    names = [*body.names[: head + 1], "Hair0", "Hair1", "Hair2", "Hair3", *body.names[head + 1 :]]
    shift = lambda p: p + 4 if p > head else p  # noqa: E731
    parents = [*(shift(p) for p in body.parents[: head + 1]), head, head + 1, head + 2, head + 3]
    parents += [shift(p) for p in body.parents[head + 1 :]]
    rest = body.rest
    hair = np.array([[0, 0.12, -0.1], [0, -0.06, -0.02], [0, -0.06, -0.02], [0, -0.06, -0.02]])
    t = np.concatenate([rest.translation[: head + 1], hair, rest.translation[head + 1 :]])
    skeleton = Skeleton.from_offsets(names, parents, t)
    colliders = [Collider("Head", 0.1, offset=(0, 0.08, 0)),
                 Collider("Chest", 0.12, offset=(0, 0.0, 0), tail=(0, 0.25, 0))]  # fmt: skip
    return skeleton, colliders


def test_hair_on_a_character_at_10_m_s_stays_out_of_head_and_chest() -> None:
    skeleton, colliders = hair_rig()
    times = np.arange(61) / 30.0
    hips = skeleton.rest.translation[0]
    forward = np.where(times < 1.0, 10.0 * times, 10.0 - 10.0 * (times - 1.0))  # out and back
    spin = Rotation.from_euler("y", 12.0 * times[:, None]).as_quat()
    clip = Clip("run", (
        Channel("Hips", "translation", Track(times, hips + np.outer(forward, [0, 0, 1]))),
        Channel("Hips", "rotation", Track(times, spin)),
    ))  # fmt: skip
    chain = SpringChain(
        "Hair0", "Hair3", stiffness=0.5, drag=0.1, gravity_power=1.0, hit_radius=0.02
    )
    rig = spring_rig(skeleton, [chain], colliders)
    baked, result = bake_springs(rig, clip, times)
    assert not result.inside.any()
    # read back through the baked clip: the hair joints' positions against the colliders
    model = local_to_model(skeleton, sample(baked, skeleton, times))
    hair = model[:, [skeleton.index(f"Hair{i}") for i in (1, 2, 3)]][..., :3, 3]
    for col in colliders:
        m = model[:, skeleton.index(col.joint)]
        end = col.offset if col.tail is None else col.tail
        a = (m[:, :3, :3] @ np.asarray(col.offset) + m[:, :3, 3])[:, None]
        b = (m[:, :3, :3] @ np.asarray(end) + m[:, :3, 3])[:, None]
        assert (segment_distance(hair, a, b) - col.radius - 0.02).min() >= -1e-7
    # the baked clip keeps the run and swings the hair
    np.testing.assert_allclose(model[:, 0, 2, 3], hips[2] + forward, atol=1e-9)
    assert not np.allclose(result.rotation, result.rotation[:1])


def test_live_steps_give_the_batch_result() -> None:
    skeleton, colliders = hair_rig()
    times = np.arange(20) / 30.0
    pose = animated(
        skeleton, times, {"Hips": skeleton.rest.translation[0] + np.outer(8 * times, [1, 0, 0])}
    )
    rig = spring_rig(skeleton, [SpringChain("Hair0", "Hair3", gravity_power=1.0)], colliders)
    batch = simulate(rig, pose, times)
    state = start(rig, pose[0], times[0])
    for k in range(1, times.size):
        state = step(state, rig, pose[k], times[k])
        np.testing.assert_allclose(state.rotation, batch.rotation[k], atol=1e-12)
        np.testing.assert_allclose(state.tail, batch.tail[k], atol=1e-12)


def test_many_chains_in_one_call_equal_one_chain_at_a_time() -> None:
    two = Skeleton.from_offsets(
        ["base", "h0", "h1", "h2", "h3", "h4", "base2", "k0", "k1", "k2", "bat"],
        [-1, 0, 1, 2, 3, 4, -1, 6, 7, 8, -1],
        [(0, 1.5, 0), (0, 0, 0), *([(0, -LINK, 0)] * 4), (0.0, 1.5, 0.05), (0, 0, 0),
         (0, -LINK, 0), (0, -LINK, 0), (-1.0, 1.33, 0.0)],
    )  # fmt: skip
    times = np.arange(60) / 30.0
    pose = animated(
        two, times, {"bat": np.array([-1.0, 1.33, 0.0]) + np.outer(5 * times, [1, 0, 0])}
    )
    chains = [
        SpringChain("h0", "h4", gravity_power=1.0),
        SpringChain("k0", "k2", stiffness=3.0, drag=0.1),
    ]
    colliders = [Collider("bat", 0.08)]
    both = simulate(spring_rig(two, chains, colliders), pose, times)
    first = simulate(spring_rig(two, chains[:1], colliders), pose, times)
    second = simulate(spring_rig(two, chains[1:], colliders), pose, times)
    np.testing.assert_allclose(both.tail, np.concatenate([first.tail, second.tail], 1), atol=1e-12)


def test_tail_aimed_at_the_collider_centre_leaves_sideways() -> None:
    # a sphere on the hanging chain's line: the tail points straight at its centre
    skeleton = hanging(1, extra=[("ball", (0.0, 1.35, 0.0))])
    rig = spring_rig(skeleton, [SpringChain("h0", "h1")], [Collider("ball", 0.04)])
    state = start(rig, skeleton.rest)
    gap = np.linalg.norm(state.tail[0] - [0, 1.35, 0]) - 0.06
    assert gap >= -1e-12 and not state.inside.any()
    assert np.linalg.norm(state.tail[0] - [0, 1.5, 0]) == pytest.approx(LINK)


def test_bone_inside_a_collider_is_reported() -> None:
    skeleton = hanging(1, extra=[("ball", (0.0, 1.5, 0.0))])
    rig = spring_rig(skeleton, [SpringChain("h0", "h1")], [Collider("ball", 0.5)])
    assert start(rig, skeleton.rest).inside.all()


def test_tail_trapped_between_two_colliders_finds_a_way_out() -> None:
    skeleton = hanging(1, extra=[("left", (-0.03, 1.4, 0.0)), ("right", (0.03, 1.4, 0.0))])
    rig = spring_rig(skeleton, [SpringChain("h0", "h1", hit_radius=0.0)],
                     [Collider("left", 0.04), Collider("right", 0.04)])  # fmt: skip
    tail = start(rig, skeleton.rest).tail[0]
    for x in (-0.03, 0.03):
        assert np.linalg.norm(tail - [x, 1.4, 0]) >= 0.04 - 1e-12


@pytest.mark.parametrize(
    ("chains", "colliders", "message"),
    [
        ([SpringChain("h0", "nope")], [], "joint 'nope' not found"),
        ([SpringChain("h3", "h1")], [], "is not a descendant"),
        ([SpringChain("h2", "h2")], [], "expected a tip below the root"),
        ([SpringChain("h0", "h4"), SpringChain("h2", "h4")], [], "already in chain h0:h4"),
        ([SpringChain("h0", "h4")], [Collider("h3", 0.1)], "moved by a spring chain"),
        ([SpringChain("h0", "h4")], [Collider("ghost", 0.1)], "joint 'ghost' not found"),
        ([SpringChain("h1", "h4", center="h2")], [], "must be the chain's root or an ancestor"),
        ([SpringChain("h0", "h4", stiffness=[1.0, 2.0])], [], "expected one value or 4"),
        ([SpringChain("h0", "h4", colliders=(3,))], [Collider("base", 0.1)], "out of range"),
        ([], [], "at least one spring chain"),
    ],
)
def test_bad_rigs(chains, colliders, message: str) -> None:
    with pytest.raises(ValidationError, match=message):
        spring_rig(hanging(), chains, colliders)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"drag": 1.5}, "drag: expected values"),
        ({"stiffness": float("nan")}, "stiffness: expected finite"),
        ({"hit_radius": -0.1}, "hit_radius: expected values"),
        ({"gravity_dir": (0, 0, 0)}, "gravity_dir: expected finite non-zero"),
        ({"gravity_dir": (0, 1)}, "gravity_dir: expected shape"),
    ],
)
def test_bad_chain_settings(kwargs, message: str) -> None:
    with pytest.raises(ValidationError, match=message):
        SpringChain("h0", "h4", **kwargs)


def test_bad_collider_and_times() -> None:
    with pytest.raises(ValidationError, match="radius"):
        Collider("bat", float("nan"))
    with pytest.raises(ValidationError, match="offset"):
        Collider("bat", 0.1, offset=(0, float("nan"), 0))
    skeleton = hanging()
    rig = spring_rig(skeleton, [SpringChain("h0", "h4")])
    with pytest.raises(ValidationError, match="strictly increasing"):
        simulate(rig, skeleton.rest.broadcast_to((3,)), [0.0, 0.1, 0.1])
    with pytest.raises(ValidationError, match="one per time"):
        simulate(rig, skeleton.rest.broadcast_to((2,)), [0.0, 0.1, 0.2])
    with pytest.raises(ValidationError, match="time: expected a time after"):
        step(start(rig, skeleton.rest, 1.0), rig, skeleton.rest, 1.0)


@settings(max_examples=25, deadline=None)
@given(
    speed=st.floats(0.5, 60.0),
    heading=st.floats(0.0, 2 * np.pi),
    height=st.floats(1.05, 1.5),
    radius=st.floats(0.02, 0.15),
    capsule=st.booleans(),
    stiffness=st.floats(0.0, 4.0),
    drag=st.floats(0.0, 1.0),
)
def test_no_tail_inside_whatever_the_sweep(
    speed: float, heading: float, height: float, radius: float, capsule: bool,
    stiffness: float, drag: float,
) -> None:  # fmt: skip
    # a collider crossing the hanging chain's vertical line in any horizontal direction, at
    # any height along it below the fixed head h0 (a bone whose head lies inside a collider
    # cannot leave it), at up to 60 m/s (2 m per frame)
    assume(height < 1.5 - radius - 0.03)
    skeleton = hanging(extra=[("bat", (0.0, 0.0, 0.0))])
    times = np.arange(31) / 30.0
    direction = np.array([np.cos(heading), 0.0, np.sin(heading)])
    path = np.array([0.0, height, 0.0]) + np.outer(speed * (times - 0.5), direction)
    tail = (0.0, 0.0, 0.0) if not capsule else tuple(0.15 * np.cross(direction, [0, 1, 0]))
    collider = Collider("bat", radius, tail=tail if capsule else None)
    chain = SpringChain("h0", "h4", stiffness=stiffness, drag=drag, gravity_power=1.0)
    rig = spring_rig(skeleton, [chain], [collider])
    result = simulate(rig, animated(skeleton, times, {"bat": path}), times)
    b = path[:, None] + np.asarray(tail)
    gap = segment_distance(result.tail, path[:, None], b) - (radius + 0.02)
    assert gap.min() >= -1e-9
    assert not result.inside.any()


def test_ball_that_jumps_past_the_chain_between_frames_still_hits_it() -> None:
    # at 60 m/s the ball is 1 m before the chain at one frame and 1 m past it at the next: it
    # went through where the chain hangs, so the chain must have been knocked forward (+x);
    # collisions tested at the frames only would miss it and leave the chain hanging
    skeleton = hanging(extra=[("ball", (0.0, 0.0, 0.0))])
    times = np.arange(4) / 30.0
    path = np.array([-3.0, 1.3, 0.0]) + np.outer(60.0 * times, [1.0, 0, 0])
    rig = spring_rig(
        skeleton, [SpringChain("h0", "h4", gravity_power=1.0)], [Collider("ball", 0.08)]
    )
    result = simulate(rig, animated(skeleton, times, {"ball": path}), times)
    assert result.substeps[2] > 10
    rest = np.array([[0, 1.4, 0], [0, 1.3, 0], [0, 1.2, 0], [0, 1.1, 0]])
    np.testing.assert_allclose(result.tail[1], rest, atol=1e-12)  # the ball is still far
    knocked = result.tail[2] - rest
    assert knocked[1:, 0].min() > 0.05  # pushed ahead of the ball, the way it went
    gap = np.linalg.norm(result.tail - path[:, None], axis=-1) - 0.1
    assert gap.min() >= -1e-9
