"""Physics: ragdolls (pure data specs, MuJoCo behind one adapter) and spring bones (pure numpy).

- :class:`RagdollSpec` (:mod:`~armatura.physics.ragdoll_spec`): bodies, capsules, masses,
  joints and excluded contacts as arrays; :func:`ragdoll_from_skeleton`
  (:mod:`~armatura.physics.rig`) makes one for any humanoid the bone map reads;
  :mod:`~armatura.physics.segments` holds de Leva's mass table and the radii;
  :func:`ragdoll_from_asset` (:mod:`~armatura.physics.fit`) fits the radii to a skinned mesh.
- :func:`passive_ragdoll` (:mod:`~armatura.physics.passive`): a clip's pose and velocity let go
  and baked back to a clip; :func:`export_mjcf` writes the MuJoCo model.
- :func:`active_ragdoll` (:mod:`~armatura.physics.active`): joint servos and body pins that
  follow a clip, :class:`Hit` impulses that knock a body part and recover.
- :func:`hit_test` / :func:`segment_test` (:mod:`~armatura.physics.hits`): rays and segments
  against the capsules of a posed ragdoll, vectorized over rays.
- :mod:`~armatura.physics.coords`: poses as generalized coordinates and back.
- Spring bones (:mod:`~armatura.physics.springs`, :mod:`~armatura.physics.springs_step`,
  :mod:`~armatura.physics.springs_collide`): :func:`spring_rig` of :class:`SpringChain` and
  :class:`Collider`, :func:`bake_springs` over a clip (``springs_step.simulate`` on model
  matrices, live ``springs_step.start`` / ``step``); no tail ends inside a collider.

``mujoco`` is imported only by :mod:`armatura.physics._mujoco`, inside its functions: importing
this package does not load it (``pip install armatura[physics]`` installs it).
"""

from armatura.physics._mujoco import Push, export_mjcf
from armatura.physics.active import ActiveResult, Drive, Hit, active_ragdoll
from armatura.physics.fit import fitted_radii, ragdoll_from_asset
from armatura.physics.hits import HitTest, hit_test, segment_test
from armatura.physics.passive import PassiveResult, lowest_point, passive_ragdoll, settle_time
from armatura.physics.ragdoll_spec import RagdollSpec
from armatura.physics.rig import ragdoll_from_skeleton
from armatura.physics.settings import Prop, Settings
from armatura.physics.springs import Collider, SpringChain, SpringRig, spring_rig
from armatura.physics.springs_step import SpringResult, SpringState, bake_springs

__all__ = [
    "ActiveResult",
    "Collider",
    "Drive",
    "Hit",
    "HitTest",
    "PassiveResult",
    "Prop",
    "Push",
    "RagdollSpec",
    "Settings",
    "SpringChain",
    "SpringResult",
    "SpringRig",
    "SpringState",
    "active_ragdoll",
    "bake_springs",
    "export_mjcf",
    "fitted_radii",
    "hit_test",
    "lowest_point",
    "passive_ragdoll",
    "ragdoll_from_asset",
    "ragdoll_from_skeleton",
    "segment_test",
    "settle_time",
    "spring_rig",
]
