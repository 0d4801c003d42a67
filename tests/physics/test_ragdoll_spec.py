"""RagdollSpec and ragdoll_from_skeleton: every rig the bone map reads, masses and inertias
against closed forms and a numerical integral, the coordinates' round trip, broken input."""

from __future__ import annotations

import dataclasses
import warnings
from pathlib import Path

import numpy as np
import pytest

from armatura.app.units import read_bvh_in_meters
from armatura.errors import ValidationError
from armatura.motion import humanoid_skeleton
from armatura.physics import Settings, ragdoll_from_skeleton
from armatura.physics.coords import (
    clamp_coordinates,
    from_coordinates,
    quaternion_starts,
    to_coordinates,
)
from armatura.physics.segments import SEGMENT_MASS, capsule_inertia
from armatura.skeleton import Skeleton
from armatura.skeleton.bone_map import find_bone_map
from assets import TEST_DATA

CAPTURES = sorted((TEST_DATA / "bvh").glob("*.bvh"))

# role -> name in a tool's convention ({s}: the side as the tool writes it)
RENAMES = {
    "mixamo": ("mixamorig:{}", {"hips": "Hips", "spine": "Spine", "chest": "Spine1",
               "neck": "Neck", "head": "Head", "Shoulder": "{S}Shoulder", "UpperArm": "{S}Arm",
               "LowerArm": "{S}ForeArm", "Hand": "{S}Hand", "UpperLeg": "{S}UpLeg",
               "LowerLeg": "{S}Leg", "Foot": "{S}Foot", "Toes": "{S}ToeBase"}),
    "rigify": ("DEF-{}", {"hips": "spine", "spine": "spine.001", "chest": "spine.002",
               "neck": "spine.004", "head": "spine.006", "Shoulder": "shoulder.{s}",
               "UpperArm": "upper_arm.{s}", "LowerArm": "forearm.{s}", "Hand": "hand.{s}",
               "UpperLeg": "thigh.{s}", "LowerLeg": "shin.{s}", "Foot": "foot.{s}",
               "Toes": "toe.{s}"}),
}  # fmt: skip


def _renamed(convention: str) -> Skeleton:
    skeleton = humanoid_skeleton()
    pattern, table = RENAMES[convention]
    names = list(skeleton.names)
    for role, j in find_bone_map(skeleton).roles.items():
        side = next((s for s in ("left", "right") if role.startswith(s)), None)
        key = role if side is None else role[len(side) :]
        name = table[key].format(S=(side or "").capitalize(), s=(side or "")[:1].upper())
        names[j] = pattern.format(name)
    return Skeleton(tuple(names), skeleton.parents, skeleton.rest)


def _skeletons() -> list[tuple[str, Skeleton]]:
    out = [("humanoid", humanoid_skeleton()), *((c, _renamed(c)) for c in RENAMES)]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        out += [(p.stem, read_bvh_in_meters(p)[0].skeleton) for p in CAPTURES]
    return out


@pytest.mark.parametrize(
    ("label", "skeleton"), _skeletons(), ids=lambda x: x if isinstance(x, str) else ""
)
def test_every_rig_the_bone_map_reads(label: str, skeleton: Skeleton) -> None:
    spec = ragdoll_from_skeleton(skeleton, total_mass=80.0)
    assert spec.total_mass == pytest.approx(80.0)
    assert 17 <= spec.body_count <= 21
    pairs = {tuple(p) for p in spec.exclude.tolist()}
    assert all((int(spec.body_parent[b]), b) in pairs for b in range(1, spec.body_count))
    # the elbows and knees are single hinges with their anatomical ranges
    roles = find_bone_map(skeleton).roles
    for role, top in (("leftLowerArm", 150), ("rightLowerLeg", 135)):
        b = list(spec.body_joint).index(roles[role])
        assert spec.joint_type[b] == "hinges" and spec.hinges_of(b).size == 1
        assert np.degrees(spec.hinge_range[spec.hinges_of(b)[0]]) == pytest.approx([0, top])


def test_renamed_rigs_give_the_same_ragdoll() -> None:
    plain = ragdoll_from_skeleton(humanoid_skeleton())
    for convention in RENAMES:
        other = ragdoll_from_skeleton(_renamed(convention))
        assert np.allclose(other.mass, plain.mass) and np.allclose(other.capsule, plain.capsule)
        assert np.allclose(other.hinge_range, plain.hinge_range)


def test_segment_shares_sum_to_one() -> None:
    sided = {"upper_arm", "forearm", "hand", "thigh", "shank", "foot"}
    total = sum(v * (2 if k in sided else 1) for k, v in SEGMENT_MASS.items())
    assert total == pytest.approx(1.0, abs=1e-4)


def test_capsule_inertia_against_a_numerical_integral() -> None:
    radius, length, mass = 0.05, 0.3, 2.0
    n = 120
    x = np.linspace(-radius, radius, n)
    z = np.linspace(-length / 2 - radius, length / 2 + radius, 3 * n)
    gx, gy, gz = np.meshgrid(x, x, z, indexing="ij")
    axial = np.maximum(np.abs(gz) - length / 2, 0.0)
    inside = gx**2 + gy**2 + axial**2 <= radius**2
    density = mass / np.count_nonzero(inside)
    across = density * np.sum((gy**2 + gz**2)[inside])
    along = density * np.sum((gx**2 + gy**2)[inside])
    assert capsule_inertia(mass, radius, length) == pytest.approx([across, across, along], rel=0.01)


def test_coordinates_round_trip_inside_the_ranges() -> None:
    skeleton = humanoid_skeleton()
    spec = ragdoll_from_skeleton(skeleton)
    rng = np.random.default_rng(7)
    q = np.tile(to_coordinates(spec, skeleton.rest), (50, 1))
    balls = {s + k for s in quaternion_starts(spec)[1:] for k in range(4)}
    slots = [k for k in range(7, q.shape[1]) if k not in balls]
    lo, hi = spec.hinge_range.T
    q[:, slots] = lo + rng.uniform(0, 1, (50, lo.size)) * (hi - lo)
    back = to_coordinates(spec, from_coordinates(spec, skeleton.rest, q))
    assert np.allclose(back[:, slots], q[:, slots], atol=1e-9)
    clamped, moved = clamp_coordinates(spec, q)
    assert moved == 0 and np.array_equal(clamped, q)


def test_not_a_humanoid_is_a_clear_error() -> None:
    chain = Skeleton.from_offsets(["a", "b", "c"], [-1, 0, 1], [[0, 0, 0], [0, 1, 0], [0, 1, 0]])
    with pytest.raises(
        ValidationError, match=r"cannot rig this skeleton as a humanoid: bone map: no joint for"
    ):
        ragdoll_from_skeleton(chain)
    with pytest.raises(ValidationError, match="total_mass"):
        ragdoll_from_skeleton(humanoid_skeleton(), total_mass=-1.0)


def test_spec_refuses_broken_arrays() -> None:
    spec = ragdoll_from_skeleton(humanoid_skeleton())
    for change, message in (
        ({"body_parent": np.r_[-1, 5, spec.body_parent[2:]]}, "body_parent"),
        ({"mass": np.r_[0.0, spec.mass[1:]]}, "positive"),
        ({"radius": spec.radius[:-1]}, "radius"),
        ({"joint_type": ("hinges", *spec.joint_type[1:])}, "joint_type"),
        ({"hinge_range": spec.hinge_range[:, ::-1] + [0, -0.1]}, "hinge_range"),
        ({"capsule": np.full_like(spec.capsule, np.nan)}, "finite"),
    ):
        with pytest.raises(ValidationError, match=message):
            dataclasses.replace(spec, **change)


def test_settings_refuse_bad_numbers() -> None:
    for change in ({"timestep": 0.0}, {"timestep": float("nan")}, {"damping": -1.0},
                   {"timestep": 0.1}):  # fmt: skip
        with pytest.raises(ValidationError):
            Settings(**change)  # type: ignore[arg-type]


def test_spec_is_plain_data_without_mujoco() -> None:
    """Building a spec never imports the simulator (the adapter imports it lazily)."""
    import subprocess
    import sys

    code = (
        "import sys; from armatura.motion import humanoid_skeleton;"
        "from armatura.physics import ragdoll_from_skeleton;"
        "ragdoll_from_skeleton(humanoid_skeleton()); print('mujoco' in sys.modules)"
    )
    src = str(Path(__file__).resolve().parents[2] / "src")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         env={"PYTHONPATH": src}, check=True, timeout=60)  # fmt: skip
    assert out.stdout.strip() == "False"
