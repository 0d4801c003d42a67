"""Key reduction, checked against a naive per-frame FK written here (scipy Rotation, 4x4s)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation, Slerp

from armatura.anim import Channel, Clip, Track
from armatura.anim.reduce import Reduction, reduce_clip
from armatura.errors import ValidationError
from armatura.io import bvh
from armatura.skeleton import Skeleton
from assets import TEST_DATA

WALK = TEST_DATA / "bvh" / "cmu_131_01_start_walk_stop.bvh"
CMU_TO_METERS = 0.056444


# --- the reference: evaluate each track and do FK frame by frame, joint by joint -------------


def reference_track(track: Track, t: np.ndarray, rotation: bool) -> np.ndarray:
    """Values at ``t`` (inside the keys): np.interp, scipy Slerp, or the glTF Hermite formula."""
    times, values = track.times, track.values
    if track.key_count == 1:
        return np.repeat(track.key_values[:1], t.size, axis=0)
    if track.interpolation == "step":
        return values[np.searchsorted(times, t, side="right") - 1]
    if track.interpolation == "linear":
        if rotation:
            return Slerp(times, Rotation.from_quat(values))(t).as_quat()
        return np.stack([np.interp(t, times, values[:, i]) for i in range(values.shape[1])], -1)
    assert track.interpolation == "cubicspline"
    out = []
    for ti in t:
        k = min(int(np.searchsorted(times, ti, side="right")) - 1, times.size - 2)
        dt = times[k + 1] - times[k]
        s = (ti - times[k]) / dt
        p = (
            (2 * s**3 - 3 * s**2 + 1) * values[k, 1]
            + (s**3 - 2 * s**2 + s) * dt * values[k, 2]
            + (-2 * s**3 + 3 * s**2) * values[k + 1, 1]
            + (s**3 - s**2) * dt * values[k + 1, 0]
        )
        out.append(p / np.linalg.norm(p) if rotation else p)
    return np.array(out)


def reference_points(skeleton: Skeleton, clip: Clip, t: np.ndarray) -> np.ndarray:
    """World positions ``(T, P, 3)`` of every joint and of the point one bone length beyond it
    (longest child offset; a leaf's own offset), skipping zero-length ones."""
    count = len(skeleton)
    trans = np.repeat(skeleton.rest.translation[None], t.size, axis=0)
    rot = np.repeat(skeleton.rest.rotation[None], t.size, axis=0)
    scale = np.repeat(skeleton.rest.scale[None], t.size, axis=0)
    for c in clip.channels:
        j = skeleton.names.index(c.target)
        {"translation": trans, "rotation": rot, "scale": scale}[c.path][:, j] = reference_track(
            c.track, t, c.path == "rotation"
        )
    offsets = skeleton.rest.translation
    beyond = offsets.copy()
    for j in range(count):
        kids = [k for k in range(count) if skeleton.parents[k] == j]
        if kids:
            beyond[j] = offsets[max(kids, key=lambda k: np.linalg.norm(offsets[k]))]
    keep = np.linalg.norm(beyond, axis=-1) > 1e-9
    points = []
    for f in range(t.size):
        world: list[np.ndarray] = []
        row = []
        for j in range(count):
            local = np.eye(4)
            local[:3, :3] = Rotation.from_quat(rot[f, j]).as_matrix() * scale[f, j]
            local[:3, 3] = trans[f, j]
            p = skeleton.parents[j]
            world.append(local if p < 0 else world[p] @ local)
            row.append(world[j][:3, 3])
            if keep[j]:
                row.append((world[j] @ np.append(beyond[j], 1.0))[:3])
        points.append(row)
    return np.array(points)


def world_error(skeleton: Skeleton, original: Clip, reduced: Clip, t: np.ndarray) -> float:
    a = reference_points(skeleton, original, t)
    b = reference_points(skeleton, reduced, t)
    return float(np.linalg.norm(a - b, axis=-1).max())


def key_times(clip: Clip) -> np.ndarray:
    return np.unique(np.concatenate([c.track.times for c in clip.channels]))


def chain(lengths: list[float]) -> Skeleton:
    names = [f"j{i}" for i in range(len(lengths))]
    offsets = [[0.0, length, 0.0] for length in lengths]
    return Skeleton.from_offsets(names, list(range(-1, len(lengths) - 1)), offsets)


def smooth_rotations(t: np.ndarray, rng: np.random.Generator, amplitude: float = 0.6) -> np.ndarray:
    a, w, phase = (
        rng.uniform(-amplitude, amplitude, 3),
        rng.uniform(0.5, 3, 3),
        rng.uniform(0, 6, 3),
    )
    return Rotation.from_rotvec(a * np.sin(np.outer(t, w) + phase)).as_quat()


# --- the real walk ---------------------------------------------------------------------------


@pytest.mark.parametrize("interpolation", ["linear", "cubicspline"])
def test_cmu_walk_within_one_millimetre(interpolation: str) -> None:
    data = bvh.read(WALK, scale=CMU_TO_METERS)
    result = reduce_clip(data.clip, data.skeleton, tolerance=1e-3, interpolation=interpolation)
    assert result.max_error <= 1e-3
    assert result.keys_before == sum(c.track.key_count for c in data.clip.channels)
    assert result.keys_after == sum(c.track.key_count for c in result.clip.channels)
    assert result.ratio > 2.5
    t = key_times(data.clip)
    assert world_error(data.skeleton, data.clip, result.clip, t) <= 1e-3 + 1e-9
    for before, after in zip(data.clip.channels, result.clip.channels, strict=True):
        assert (after.target, after.path) == (before.target, before.path)
        assert after.track.times[0] == before.track.times[0]
        assert after.track.times[-1] == before.track.times[-1]
        assert np.isin(after.track.times, before.track.times).all()


# --- shapes of motion ------------------------------------------------------------------------


def test_linear_motion_reduces_to_two_keys() -> None:
    t = np.linspace(0.0, 2.0, 61)
    move = Track(t, np.stack([t, 2 * t, -0.5 * t], -1))
    turn = Track(t, Rotation.from_rotvec(np.outer(t, [0.0, 0.0, 0.7])).as_quat())
    clip = Clip("line", (Channel("j0", "translation", move), Channel("j1", "rotation", turn)))
    result = reduce_clip(clip, chain([0.0, 1.0, 1.0]), tolerance=1e-6)
    assert dict(result.per_channel) == {("j0", "translation"): (61, 2), ("j1", "rotation"): (61, 2)}
    assert world_error(chain([0.0, 1.0, 1.0]), clip, result.clip, t) <= 1e-6


@pytest.mark.parametrize("interpolation", ["linear", "cubicspline"])
def test_sharp_kink_keeps_the_kink_key(interpolation: str) -> None:
    t = np.linspace(0.0, 1.0, 21)
    angle = np.where(t < 0.4, 2.0 * t, 0.8 - 1.5 * (t - 0.4))
    turn = Track(t, Rotation.from_rotvec(np.outer(angle, [0.0, 0.0, 1.0])).as_quat())
    clip = Clip("kink", (Channel("j1", "rotation", turn),))
    skeleton = chain([0.0, 1.0, 1.0])
    result = reduce_clip(clip, skeleton, tolerance=1e-4, interpolation=interpolation)
    kept = result.clip.channels[0].track.times
    assert np.any(np.isclose(kept, 0.4))
    if interpolation == "linear":
        np.testing.assert_allclose(kept, [0.0, 0.4, 1.0])
    assert world_error(skeleton, clip, result.clip, t) <= 1e-4 + 1e-12


def test_zero_tolerance_is_exact_and_drops_only_exact_keys() -> None:
    t = np.arange(9.0)  # powers of two in the key spans keep the interpolation exact
    ramp = np.where(t < 4, 2.0 * t, 8.0 - 3.0 * (t - 4))
    move = Track(t, np.stack([ramp, np.zeros(9), t], -1))
    turn = Track(t, Rotation.random(9, random_state=5).as_quat())
    clip = Clip("exact", (Channel("j0", "translation", move), Channel("j1", "rotation", turn)))
    skeleton = chain([0.0, 0.5, 0.5])
    result = reduce_clip(clip, skeleton, tolerance=0.0)
    assert result.max_error == 0.0
    np.testing.assert_array_equal(result.clip.channels[0].track.times, [0.0, 4.0, 8.0])
    assert result.clip.channels[1].track.key_count == 9  # random rotations all matter
    assert world_error(skeleton, clip, result.clip, t) <= 1e-12


def test_huge_tolerance_keeps_first_and_last() -> None:
    rng = np.random.default_rng(6)
    t = np.sort(rng.uniform(0, 3, 40))
    turn = Track(t, Rotation.random(40, random_state=7).as_quat())
    move = Track(t, rng.normal(size=(40, 3)))
    clip = Clip("big", (Channel("j0", "translation", move), Channel("j1", "rotation", turn)))
    result = reduce_clip(clip, chain([0.0, 1.0, 1.0]), tolerance=1e9)
    for channel in result.clip.channels:
        np.testing.assert_array_equal(channel.track.times, [t[0], t[-1]])
    assert result.keys_after == 4


def test_reduce_single_key_track() -> None:
    t = np.linspace(0, 1, 11)
    one = Track(np.array([0.5]), np.array([[1.0, 2.0, 3.0]]))
    turn = Track(t, Rotation.from_rotvec(np.outer(t, [1.0, 0, 0])).as_quat())
    clip = Clip("one", (Channel("j0", "translation", one), Channel("j1", "rotation", turn)))
    result = reduce_clip(clip, chain([0.0, 1.0, 1.0]), tolerance=1e-3, interpolation="cubicspline")
    assert result.clip.channels[0].track is one
    assert result.per_channel["j0", "translation"] == (1, 1)
    assert result.max_error <= 1e-3


def test_reduce_constant_track() -> None:
    t = np.linspace(0, 2, 50)
    hold = Track(t, np.tile([0.1, 0.2, 0.3], (50, 1)))
    still = Track(t, np.tile(Rotation.from_rotvec([0.3, 0, 0.1]).as_quat(), (50, 1)))
    clip = Clip("still", (Channel("j0", "translation", hold), Channel("j1", "rotation", still)))
    for interpolation in ("linear", "cubicspline"):
        result = reduce_clip(clip, chain([0.0, 1.0]), tolerance=1e-9, interpolation=interpolation)
        assert result.keys_after == 4
        for before, after in zip(clip.channels, result.clip.channels, strict=True):
            np.testing.assert_array_equal(after.track.times, [0.0, 2.0])
            np.testing.assert_allclose(after.track.key_values, before.track.key_values[[0, -1]])
        assert result.max_error <= 1e-9


def test_reduce_zero_length_bones() -> None:
    rng = np.random.default_rng(8)
    t = np.linspace(0, 2, 81)
    for lengths in ([0.0, 0.0, 0.0, 0.0], [0.0, 0.5, 0.0, 0.0, 0.4]):
        skeleton = chain(lengths)
        channels = [
            Channel(n, "rotation", Track(t, smooth_rotations(t, rng))) for n in skeleton.names
        ]
        clip = Clip("zero", tuple(channels))
        result = reduce_clip(clip, skeleton, tolerance=1e-3)
        assert np.isfinite(result.max_error) and result.max_error <= 1e-3
        assert world_error(skeleton, clip, result.clip, t) <= 1e-3 + 1e-12
        assert result.keys_after < result.keys_before


def test_cubicspline_keys_are_gltf_triplets() -> None:
    t = np.linspace(0, 1, 31)
    rng = np.random.default_rng(9)
    clip = Clip("c", (Channel("j1", "rotation", Track(t, smooth_rotations(t, rng))),))
    track = reduce_clip(clip, chain([0.0, 1.0, 1.0]), tolerance=1e-4, interpolation="cubicspline")
    out = track.clip.channels[0].track
    assert out.interpolation == "cubicspline" and out.values.shape == (out.key_count, 3, 4)
    np.testing.assert_array_equal(out.values[:, 0], out.values[:, 2])  # C1: in == out tangent
    np.testing.assert_allclose(np.linalg.norm(out.values[:, 1], axis=-1), 1.0)


def test_check_times_between_keys() -> None:
    rng = np.random.default_rng(10)
    t = np.linspace(0, 2, 41)
    skeleton = chain([0.0, 1.0, 1.0])
    clip = Clip("c", (Channel("j1", "rotation", Track(t, smooth_rotations(t, rng, 1.5))),))
    dense = np.linspace(0, 2, 401)
    result = reduce_clip(clip, skeleton, tolerance=1e-4, times=dense)
    assert world_error(skeleton, clip, result.clip, dense) <= 1e-4 + 1e-12


def test_unreachable_channel_keeps_its_original_track() -> None:
    # a step track checked between its keys: no linear fit of its keys can follow it there
    t = np.arange(6.0)
    jumps = Track(t, np.stack([t % 2, 0 * t, 0 * t], -1), "step")
    slide = Track(t, np.stack([0.1 * t, 0 * t, 0 * t], -1))
    clip = Clip("s", (Channel("j0", "translation", jumps), Channel("j1", "translation", slide)))
    skeleton = chain([0.0, 1.0])
    dense = np.linspace(0, 5, 51)
    result = reduce_clip(clip, skeleton, tolerance=1e-3, times=dense)
    assert result.clip.channels[0] is clip.channels[0]
    assert result.per_channel["j1", "translation"] == (6, 2)
    assert world_error(skeleton, clip, result.clip, dense) <= 1e-3


def test_weights_channels_pass_through() -> None:
    t = np.linspace(0, 1, 5)
    weights = Channel("face", "weights", Track(t, np.random.default_rng(0).uniform(size=(5, 2))))
    clip = Clip("w", (weights,))
    result = reduce_clip(clip, chain([0.0, 1.0]), tolerance=0.1)
    assert result.clip.channels[0] is weights and result.per_channel["face", "weights"] == (5, 5)


def test_result_is_frozen() -> None:
    result = reduce_clip(Clip("empty", ()), chain([0.0]), tolerance=1.0)
    assert isinstance(result, Reduction) and result.keys_after == 0 and result.ratio == 1.0
    with pytest.raises(AttributeError):
        result.max_error = 1.0  # type: ignore[misc]
    with pytest.raises(TypeError):
        result.per_channel["a", "b"] = (1, 1)  # type: ignore[index]


# --- the law, on random skeletons and motions ------------------------------------------------


@st.composite
def motions(draw: st.DrawFn) -> tuple[Skeleton, Clip, float, str]:
    count = draw(st.integers(1, 5))
    parents, stack = [-1], [0]
    for j in range(1, count):
        depth = draw(st.integers(0, len(stack)))  # -1 (a new root) or an ancestor of j - 1
        stack = stack[:depth]
        parents.append(stack[-1] if stack else -1)
        stack.append(j)
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    offsets = rng.normal(size=(count, 3)) * rng.choice([0.0, 0.3, 1.0], size=(count, 1))
    frames = draw(st.integers(2, 30))
    t = np.cumsum(rng.uniform(0.01, 0.1, frames))
    channels = [Channel("j0", "translation", Track(t, np.sin(np.outer(t, rng.uniform(0, 5, 3)))))]
    for j in range(count):
        if draw(st.booleans()):
            channels.append(Channel(f"j{j}", "rotation", Track(t, smooth_rotations(t, rng, 1.0))))
    if draw(st.booleans()):
        scale = 1.0 + 0.2 * np.sin(np.outer(t, rng.uniform(0, 4, 3)))
        channels.append(Channel(f"j{count - 1}", "scale", Track(t, scale)))
    skeleton = Skeleton.from_offsets([f"j{j}" for j in range(count)], parents, offsets)
    tolerance = draw(st.sampled_from([1e-4, 1e-3, 1e-2, 1e-1]))
    return (
        skeleton,
        Clip("random", tuple(channels)),
        tolerance,
        draw(st.sampled_from(["linear", "cubicspline"])),
    )


@settings(max_examples=40, deadline=None)
@given(motions())
def test_reduced_error_within_tolerance(case: tuple[Skeleton, Clip, float, str]) -> None:
    skeleton, clip, tolerance, interpolation = case
    result = reduce_clip(clip, skeleton, tolerance=tolerance, interpolation=interpolation)
    assert result.max_error <= tolerance
    t = key_times(clip)
    assert world_error(skeleton, clip, result.clip, t) <= tolerance + 1e-9


# --- broken input ----------------------------------------------------------------------------


@pytest.mark.parametrize("tolerance", [-1e-3, float("nan"), float("inf"), True, "0.1", None])
def test_bad_tolerance(tolerance: object) -> None:
    with pytest.raises(ValidationError, match="tolerance"):
        reduce_clip(Clip("c", ()), chain([0.0]), tolerance=tolerance)  # type: ignore[arg-type]


def test_bad_interpolation() -> None:
    with pytest.raises(ValidationError, match="interpolation"):
        reduce_clip(Clip("c", ()), chain([0.0]), tolerance=1.0, interpolation="step")  # type: ignore[arg-type]


def test_unknown_target() -> None:
    clip = Clip("c", (Channel("nobody", "translation", Track([0.0, 1.0], [[0, 0, 0], [1, 1, 1]])),))
    with pytest.raises(ValidationError, match="nobody"):
        reduce_clip(clip, chain([0.0]), tolerance=1.0)


@pytest.mark.parametrize("times", [[], [[0.0, 1.0]], [0.0, float("nan")]])
def test_bad_check_times(times: object) -> None:
    with pytest.raises(ValidationError, match="times"):
        reduce_clip(Clip("c", ()), chain([0.0]), tolerance=1.0, times=times)  # type: ignore[arg-type]


def test_not_a_clip() -> None:
    with pytest.raises(ValidationError, match="Clip"):
        reduce_clip("clip", chain([0.0]), tolerance=1.0)  # type: ignore[arg-type]
