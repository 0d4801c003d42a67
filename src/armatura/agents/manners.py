"""The comfort terms of a scene (``Scenario.manners``): what agents do so that a person is
comfortable among them. ``None`` switches them all off (plain ORCA, as RVO2).

- :class:`PlayerSpace`: the player's personal space, an egg around the player's body that is
  wider ahead of a walking player than beside or behind, its front growing with the player's
  speed (:mod:`armatura.agents.personal_space` for the shape and how ORCA keeps it,
  :mod:`armatura.agents.passing` for stepping aside early, passing behind and slowing down);
- ``agent_gap``: a personal-space margin between agents (m, surface to surface) that ORCA
  keeps where there is room (it never pushes a pair apart: see
  :func:`armatura.agents.personal_space.pair_margins`);
- ``make_way``: agents standing at their goals step aside for walkers that need to pass
  (:mod:`armatura.agents.make_way`);
- :class:`GroupTerms`: the gains of the group terms of Moussaïd et al. (2010)
  (:func:`armatura.agents.social.group_velocities`) for agents that share a group id.

All distances are meters, surface to surface (the gap between two bodies), times seconds.
Defaults, and where they come from, are in docs/agents.md ("Comfortable agents").
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields

from armatura._checks import positive
from armatura.errors import ValidationError

__all__ = ["GroupTerms", "Manners", "PlayerSpace"]


def _check(obj: object, *, nonzero: tuple[str, ...] = ()) -> None:
    """Every ``float`` field of the dataclass ``obj`` a finite number ``>= 0`` (``> 0`` for the
    ``nonzero`` ones), by :func:`armatura._checks.positive`."""
    for f in fields(obj):  # type: ignore[arg-type]
        if f.type == "float":  # the annotation as written (postponed annotations)
            positive(getattr(obj, f.name), f.name, zero=f.name not in nonzero)


@dataclass(frozen=True, slots=True)
class PlayerSpace:
    """The player's personal space (surface gaps, m) and how agents treat it.

    **Kept** (hard, by ORCA: agents never come closer once outside it): ``keep_side`` beside
    and behind the player, ``keep_front + keep_anticipation * speed`` ahead of it.
    **Preferred** (soft, by the choice of preferred velocity): ``side`` beside, ``back``
    behind, ``front + anticipation * speed`` ahead. ``horizon`` is how far ahead (s) agents
    predict the player's walk, both in ORCA's velocity obstacle against the player and in the
    choice of velocity; ``behind`` the cost of crossing the player's path ahead of the player
    (0: no preference for passing behind), ``intrusion`` the cost of a predicted entry into the
    preferred space, ``slow`` the speed factor of an agent at the edge of the kept space
    (easing back to 1 at ``slow_reach`` times the preferred space)."""

    side: float = 0.75
    back: float = 0.6
    front: float = 0.75
    anticipation: float = 1.5
    keep_side: float = 0.5
    keep_front: float = 0.5
    keep_anticipation: float = 0.5
    horizon: float = 4.0
    behind: float = 2.0
    intrusion: float = 8.0
    slow: float = 0.5
    slow_reach: float = 1.5

    def __post_init__(self) -> None:
        _check(self, nonzero=("side", "back", "front", "horizon", "slow_reach"))
        if self.keep_side > min(self.side, self.back) or self.keep_front > self.front:
            raise ValidationError(
                "PlayerSpace: the kept space must lie inside the preferred one "
                f"(keep_side {self.keep_side} <= side {self.side} and back {self.back}, "
                f"keep_front {self.keep_front} <= front {self.front})"
            )
        if self.keep_anticipation > self.anticipation:
            raise ValidationError(
                f"PlayerSpace: keep_anticipation {self.keep_anticipation} must not exceed "
                f"anticipation {self.anticipation}"
            )
        if not self.slow <= 1.0:
            raise ValidationError(f"slow: expected a speed factor in [0, 1], got {self.slow}")
        if not self.slow_reach >= 1.0:
            raise ValidationError(f"slow_reach: expected a factor >= 1, got {self.slow_reach}")


@dataclass(frozen=True, slots=True)
class GroupTerms:
    """Moussaïd et al.'s (2010) gains (m/s^2): ``gaze`` (beta1), ``cohesion`` (beta2),
    ``repulsion`` (beta3); ``vision`` the half-angle of the vision field (rad), ``margin`` the
    surface gap under which members repel (m), ``tau`` the relaxation time (s) turning the
    accelerations into velocity changes, ``max_slowdown`` the largest share of a member's
    velocity the gaze term takes (a member ahead may wait for the others), ``crowded_slowdown``
    that share for a member with more than ``crowded`` others within Hall's personal zone
    (1.2 m, centre to centre): in a crowd a member that waits blocks everyone behind, so it
    walks on slowly (groups give up walking abreast as density grows: Moussaïd et al. 2010),
    ``pull_back`` whether cohesion may point against a member's
    preferred velocity, ``slow_preferred`` whether the gaze term slows the preferred velocity
    rather than the current one (see :func:`armatura.agents.social.group_velocities`); ``fade`` (m):
    the terms fade out linearly over the last ``fade`` meters to a member's goal, so members
    with goals apart still reach them; ``rejoin``: a member that a wall cuts off from its
    group, trailing it (left behind at a door), has the right of way until it sees the group
    again: the others make way for it (:func:`armatura.agents.crowd.step`)."""

    gaze: float = 4.0
    cohesion: float = 3.0
    repulsion: float = 1.0
    vision: float = math.pi / 2
    margin: float = 0.3
    tau: float = 0.5
    max_slowdown: float = 1.0
    crowded_slowdown: float = 0.3
    crowded: float = 2.0
    pull_back: bool = False
    slow_preferred: bool = True
    fade: float = 3.0
    rejoin: bool = True

    def __post_init__(self) -> None:
        _check(self)
        if self.max_slowdown > 1.0:
            raise ValidationError(
                f"max_slowdown: expected a share in [0, 1], got {self.max_slowdown}"
            )
        if self.vision > math.pi:
            raise ValidationError(f"vision: expected a half-angle in [0, pi], got {self.vision}")


@dataclass(frozen=True, slots=True)
class Manners:
    """The comfort terms of a scene (see the module docstring); ``player`` or ``groups`` None
    switch that part off, ``agent_gap`` 0 the margin between agents; ``make_way`` (m/s, 0:
    off) how fast an agent standing within a body's width of its goal steps aside for a walker
    heading at it from within ``make_way_reach`` m (:mod:`armatura.agents.make_way`)."""

    player: PlayerSpace | None = field(default_factory=PlayerSpace)
    agent_gap: float = 0.1
    groups: GroupTerms | None = field(default_factory=GroupTerms)
    make_way: float = 0.5
    make_way_reach: float = 1.0

    def __post_init__(self) -> None:
        if self.player is not None and not isinstance(self.player, PlayerSpace):
            raise ValidationError(f"player: expected a PlayerSpace, got {self.player!r}")
        if self.groups is not None and not isinstance(self.groups, GroupTerms):
            raise ValidationError(f"groups: expected GroupTerms, got {self.groups!r}")
        _check(self, nonzero=("make_way_reach",))
