"""Behaviour machines: loader errors, transitions (chance, timers, arrival), and the motion each
state asks for, checked by integrating the goals with a plain kinematic model in the test."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from armatura.agents.behaviour import BehaviourState, behaviour_step
from armatura.agents.behaviour_model import load_behaviours, parse_behaviours
from armatura.agents.crowd import CrowdState
from armatura.agents.crowd import step as crowd_step
from armatura.errors import ParseError, ValidationError

SHIPPED = Path(__file__).resolve().parents[2] / "src" / "armatura" / "data" / "agents.toml"


def machine(states: dict, transitions: list | None = None, **top: object):  # type: ignore[no-untyped-def]
    return parse_behaviours({"states": states, "transitions": transitions or [], **top})


def crowd(positions: np.ndarray, velocities: np.ndarray | None = None) -> CrowdState:
    c = CrowdState.create(np.asarray(positions, float), np.asarray(positions, float))
    return c if velocities is None else replace(c, velocities=velocities)


def simulate(m, positions, steps, dt=0.05, speed=1.0, player=None, seed=0, bstate=None):  # type: ignore[no-untyped-def]
    """Kinematic agents: move toward the goal at ``speed * scale`` without overshooting."""
    rng = np.random.default_rng(seed)
    pos = np.asarray(positions, float)
    b = BehaviourState.initial(m, len(pos)) if bstate is None else bstate
    history = []
    for _ in range(steps):
        b, goals, scale = behaviour_step(m, b, crowd(pos), dt, player=player, rng=rng)
        off = goals - pos
        dist = np.linalg.norm(off, axis=1)
        move = np.minimum(dist, speed * scale * dt)
        pos = pos + off * (move / np.maximum(dist, 1e-12))[:, None]
        history.append((b, pos))
    return b, pos, history


# ---- loading -----------------------------------------------------------------------------------


def test_shipped_agents_toml_loads() -> None:
    m = load_behaviours(SHIPPED)
    assert {"idle", "wander", "approach_player", "avoid_player"} <= {s.kind for s in m.states}
    assert m.states[m.initial].name == "idle"
    _, goals, scale = behaviour_step(
        m, BehaviourState.initial(m, 3), crowd(np.zeros((3, 2))), 0.1, rng=np.random.default_rng(0)
    )
    assert goals.shape == (3, 2) and scale.shape == (3,)


GOOD = """initial = "idle"
[states.idle]
kind = "idle"
[states.walk]
kind = "wander"
radius = 2.0
[[transitions]]
from = "idle"
to = "walk"
when = "chance 0.5"
"""


@pytest.mark.parametrize(
    ("old", "new", "line", "pointer", "words"),
    [
        ('kind = "wander"', 'kind = "wandr"', 5, "/states/walk/kind", "unknown kind"),
        ("radius = 2.0", "radius = -2.0", 6, "/states/walk/radius", "> 0"),
        ("radius = 2.0", 'radius = "far"', 6, "/states/walk/radius", "number"),
        ("radius = 2.0", "radus = 2.0", 6, "/states/walk/radus", "no 'radus'"),
        ('to = "walk"', 'to = "run"', 9, "/transitions/0/to", "missing state"),
        ('from = "idle"', 'from = "sit"', 8, "/transitions/0/from", "unknown state"),
        ('"chance 0.5"', '"boredom > 3"', 10, "/transitions/0/when", "unknown variable"),
        ('"chance 0.5"', '"sleepy"', 10, "/transitions/0/when", "unknown condition"),
        ('"chance 0.5"', '"chance -1"', 10, "/transitions/0/when", "rate"),
        ('"chance 0.5"', '"arrived or chance 1"', 10, "/transitions/0/when", "'or'"),
        ('initial = "idle"', 'initial = "nap"', 1, "/initial", "unknown initial"),
    ],
)
def test_load_errors_name_line_and_pointer(
    tmp_path: Path, old: str, new: str, line: int, pointer: str, words: str
) -> None:
    assert old in GOOD
    path = tmp_path / "agents.toml"
    path.write_text(GOOD.replace(old, new, 1))
    with pytest.raises(ParseError) as err:
        load_behaviours(path)
    assert err.value.line == line and err.value.pointer == pointer
    assert words in err.value.message
    assert str(err.value).startswith(f"{path}:{line}:{pointer}: ")


def test_load_good_file(tmp_path: Path) -> None:
    path = tmp_path / "agents.toml"
    path.write_text(GOOD)
    m = load_behaviours(path)
    assert m.state_names == ("idle", "walk") and m.states[1].radius == 2.0


def test_load_toml_syntax_error_has_line(tmp_path: Path) -> None:
    path = tmp_path / "agents.toml"
    path.write_text(GOOD.replace("radius = 2.0", "radius = = 2"))
    with pytest.raises(ParseError) as err:
        load_behaviours(path)
    assert err.value.line == 6


def test_load_json_errors_use_pointers(tmp_path: Path) -> None:
    data = {
        "states": {"idle": {}, "q": {"kind": "queue", "head": [0, 0], "spacing": 0}},
        "transitions": [{"from": "idle", "to": "q"}],
    }
    path = tmp_path / "agents.json"
    path.write_text(json.dumps(data))
    with pytest.raises(ParseError) as err:
        load_behaviours(path)
    assert err.value.pointer == "/states/q/spacing" and err.value.line is None
    path.write_text('{"states": {"idle": {}},}')
    with pytest.raises(ParseError) as err:
        load_behaviours(path)
    assert err.value.line == 1


def test_load_missing_file(tmp_path: Path) -> None:
    with pytest.raises(ParseError, match="no such file"):
        load_behaviours(tmp_path / "none.toml")


@pytest.mark.parametrize(
    ("states", "pointer"),
    [
        ({"g": {"kind": "go_to"}}, "/states/g/target"),
        ({"g": {"kind": "go_to", "target": [1, float("nan")]}}, "/states/g/target/1"),
        ({"f": {"kind": "follow", "leader": -1}}, "/states/f/leader"),
        ({"q": {"kind": "queue", "points": [[0, 0], [0, 0]]}}, "/states/q/points/1"),
        ({"q": {"kind": "queue", "head": [0, 0], "direction": [0, 0]}}, "/states/q/direction"),
        ({"q": {"kind": "queue"}}, "/states/q"),
        ({}, "/states"),
    ],
)
def test_parse_errors_name_pointer(states: dict, pointer: str) -> None:
    with pytest.raises(ParseError) as err:
        parse_behaviours({"states": states}, source="scene.toml")
    assert err.value.pointer == pointer and str(err.value).startswith("scene.toml:")


# ---- transitions -------------------------------------------------------------------------------


def test_chance_matches_exponential_survival() -> None:
    rate, dt, n = 0.2, 0.1, 4000
    m = machine(
        {"idle": {}, "wander": {}}, [{"from": "idle", "to": "wander", "when": f"chance {rate}"}]
    )
    rng = np.random.default_rng(1)
    c = crowd(np.zeros((n, 2)))
    b = BehaviourState.initial(m, n)
    for k in range(1, 51):
        b, _, _ = behaviour_step(m, b, c, dt, rng=rng)
        if k % 10 == 0:
            p = np.exp(-rate * k * dt)  # closed-form survival of a memoryless hazard
            idle = np.mean(b.state == 0)
            assert abs(idle - p) < 4 * np.sqrt(p * (1 - p) / n)


def test_time_in_state_and_first_matching_transition_wins() -> None:
    m = machine(
        {"a": {"kind": "idle"}, "b": {"kind": "idle"}, "c": {"kind": "idle"}},
        [{"from": "a", "to": "b", "when": "time_in_state > 1"},
         {"from": "a", "to": "c", "when": "time_in_state > 1"},
         {"from": "b", "to": "a", "when": "time_in_state >= 0.5"}],
    )  # fmt: skip
    _, _, hist = simulate(m, np.zeros((1, 2)), 40, dt=0.1)
    states = [h[0].state[0] for h in hist]
    assert states[9] == 0 and states[10] == 1  # leaves after t > 1 s (at 1.1 s)
    assert states[14] == 1 and states[15] == 0  # and back after 0.5 s in b
    assert 2 not in states


def test_arrived_condition_fires_within_arrival_distance() -> None:
    m = machine(
        {"go": {"kind": "go_to", "target": [3.0, 0.0]}, "rest": {"kind": "idle"}},
        [{"from": "go", "to": "rest", "when": "arrived"}],
        arrival_distance=0.25,
    )
    _, _, hist = simulate(m, [[0.0, 0.0]], 80, dt=0.05, speed=1.0)
    first = next(i for i, h in enumerate(hist) if h[0].state[0] == 1)
    x_before = hist[first - 1][1][0, 0]  # where the agent was when the condition was tested
    assert abs(3.0 - x_before) <= 0.25 and abs(3.0 - hist[first - 2][1][0, 0]) > 0.25


def test_player_distance_condition_and_no_player() -> None:
    m = machine({"idle": {}, "avoid_player": {}}, [{"from": "idle", "to": "avoid_player",
                                                     "when": "player_distance < 3"}])  # fmt: skip
    c = crowd(np.array([[0.0, 0.0], [5.0, 0.0]]))
    b0 = BehaviourState.initial(m, 2)
    b, _, _ = behaviour_step(m, b0, c, 0.1, player=[1.0, 0.0], rng=np.random.default_rng(0))
    assert b.state.tolist() == [1, 0]
    b, goals, _ = behaviour_step(m, b0, c, 0.1, player=None, rng=np.random.default_rng(0))
    assert b.state.tolist() == [0, 0] and np.allclose(goals, c.positions)


# ---- motion per state --------------------------------------------------------------------------


def test_approach_stops_at_configured_distance() -> None:
    m = machine({"approach_player": {"distance": 1.6}})
    rng = np.random.default_rng(3)
    start = rng.uniform(-8, 8, (30, 2))
    player = np.array([0.5, -0.5])
    _, pos, _ = simulate(m, start, 300, dt=0.05, speed=1.3, player=player)
    assert np.allclose(np.linalg.norm(pos - player, axis=1), 1.6, atol=1e-6)
    # and it did not circle around: it stayed on the ray from the player through its start
    d0 = (start - player) / np.linalg.norm(start - player, axis=1)[:, None]
    d1 = (pos - player) / np.linalg.norm(pos - player, axis=1)[:, None]
    assert np.allclose(d0, d1, atol=1e-9)


def test_avoid_moves_away_to_distance_and_leaves_far_agents() -> None:
    m = machine({"avoid_player": {"distance": 2.0}})
    player = np.zeros(2)
    start = np.array([[0.5, 0.0], [0.0, -1.0], [-1.0, 1.0], [4.0, 0.0]])
    _, pos, hist = simulate(m, start, 100, dt=0.05, speed=1.0, player=player)
    d = np.linalg.norm(pos, axis=1)
    assert np.allclose(d[:3], 2.0, atol=1e-6) and np.allclose(pos[3], start[3])
    dist_t = np.array([np.linalg.norm(h[1], axis=1) for h in hist])
    assert np.all(np.diff(dist_t[:, :3], axis=0) >= -1e-12)  # never toward the player


def test_agent_coincident_with_player() -> None:
    m = machine({"avoid_player": {"distance": 1.0}})
    _, goals, _ = behaviour_step(
        m, BehaviourState.initial(m, 2), crowd(np.zeros((2, 2))), 0.1,
        player=[0.0, 0.0], rng=np.random.default_rng(0),
    )  # fmt: skip
    assert np.all(np.isfinite(goals)) and np.allclose(np.linalg.norm(goals, axis=1), 1.0)


def test_wander_stays_in_disc_around_center() -> None:
    m = machine({"wander": {"radius": 2.0, "center": [5.0, 5.0]}})
    _, _, hist = simulate(m, np.full((20, 2), 5.0), 400, dt=0.05, speed=1.5)
    targets = np.array([h[0].targets for h in hist])
    assert np.all(np.linalg.norm(targets - 5.0, axis=-1) <= 2.0 + 1e-12)
    assert len(np.unique(targets[:, 0, 0])) > 5  # it keeps drawing new targets as it arrives


def test_follow_keeps_distance_behind_leader() -> None:
    m = machine({"go": {"kind": "go_to", "target": [10.0, 0.0]}, "f": {"kind": "follow"}})
    b = BehaviourState.initial(m, 3, states=["go", "f", "f"])
    pos = np.array([[0.0, 0.0], [-3.0, 1.0], [-5.0, -1.0]])
    rng = np.random.default_rng(0)
    for _ in range(400):
        b, goals, _ = behaviour_step(m, b, crowd(pos), 0.05, rng=rng, leaders=np.array([-1, 0, 1]))
        off = goals - pos
        dist = np.linalg.norm(off, axis=1)
        pos = pos + off * (np.minimum(dist, 0.06) / np.maximum(dist, 1e-12))[:, None]
    assert np.allclose(pos[0], [10.0, 0.0])
    assert np.isclose(np.linalg.norm(pos[1] - pos[0]), 1.0, atol=1e-6)
    assert np.isclose(np.linalg.norm(pos[2] - pos[1]), 1.0, atol=1e-6)


def test_follow_bad_leader_index() -> None:
    m = machine({"f": {"kind": "follow"}})
    with pytest.raises(ValidationError, match="leader"):
        behaviour_step(m, BehaviourState.initial(m, 2), crowd(np.zeros((2, 2))), 0.1,
                       rng=np.random.default_rng(0), leaders=np.array([5, 0]))  # fmt: skip


QUEUE = {
    "wait": {"kind": "idle"},
    "q": {"kind": "queue", "head": [0.0, 0.0], "direction": [1.0, 0.0], "spacing": 0.8},
    "done": {"kind": "go_to", "target": [0.0, 10.0]},
}


def test_queue_slots_spaced_ordered_and_advance() -> None:
    m = machine(QUEUE, [{"from": "wait", "to": "q", "when": "time_in_state > 0.5"},
                        {"from": "q", "to": "done", "when": "queue_front and arrived"
                         " and time_in_state > 6"}])  # fmt: skip
    # agents reach the queue state at staggered times: their arrival order is 2, 0, 3, 1
    clocks = np.array([0.3, 0.0, 0.45, 0.2])
    b0 = BehaviourState.initial(m, 4)
    b0 = replace(b0, time_in_state=clocks)
    start = np.array([[3.0, 2.0], [1.0, 3.0], [6.0, -2.0], [2.0, -3.0]])
    _, _, hist = simulate(m, start, 200, dt=0.05, speed=2.0, bstate=b0)
    b, pos = hist[100]  # t = 5 s: everyone queued, nobody served yet
    assert b.queue_slot.tolist() == [1, 3, 0, 2]
    expected = np.stack([0.8 * b.queue_slot, np.zeros(4)], axis=1)  # head + k spacing along +x
    assert np.allclose(pos, expected, atol=1e-9)
    left = next(i for i, (b, _) in enumerate(hist) if b.state[2] == 2)  # the head is served
    b, pos = hist[left]
    assert b.queue_slot[2] == -1 and b.queue_slot[[0, 3, 1]].tolist() == [0, 1, 2]
    assert np.allclose(pos[[0, 3, 1], 0], [0.7, 1.5, 2.3])  # one step (0.1 m) toward new slots
    b, pos = hist[left + 5]  # 0.25 s later at 2 m/s: everyone 0.6 m closer to the head
    assert np.all(b.state[[0, 1, 3]] == 1)
    assert np.allclose(pos[[0, 3, 1]], [[0.2, 0.0], [1.0, 0.0], [1.8, 0.0]], atol=1e-9)


def test_queue_along_polyline_points() -> None:
    m = machine({"q": {"kind": "queue", "points": [[0, 0], [0, 1], [1, 1]], "spacing": 0.75}})
    _, pos, _ = simulate(m, np.array([[0.0, -1.0], [0.0, -2.0], [0.0, -3.0], [0.0, -4.0]]), 200,
                         speed=2.0)  # fmt: skip
    # slots at arc length 0, 0.75, 1.5, 2.25 along (0,0)->(0,1)->(1,1), extended along +x
    assert np.allclose(pos, [[0, 0], [0, 0.75], [0.5, 1.0], [1.25, 1.0]], atol=1e-9)


# ---- validation and degenerate cases ------------------------------------------------------------


def test_zero_agents() -> None:
    m = load_behaviours(SHIPPED)
    c = CrowdState.create(np.zeros((0, 2)), np.zeros((0, 2)))
    b, goals, scale = behaviour_step(m, BehaviourState.initial(m, 0), c, 0.1,
                                     player=[0.0, 0.0], rng=np.random.default_rng(0))  # fmt: skip
    assert b.count == 0 and goals.shape == (0, 2) and scale.shape == (0,)


def test_step_rejects_bad_arguments() -> None:
    m = load_behaviours(SHIPPED)
    c = crowd(np.zeros((2, 2)))
    b = BehaviourState.initial(m, 2)
    rng = np.random.default_rng(0)
    with pytest.raises(ValidationError, match="dt"):
        behaviour_step(m, b, c, 0.0, rng=rng)
    with pytest.raises(ValidationError, match="player"):
        behaviour_step(m, b, c, 0.1, player=[0.0, 0.0, 0.0], rng=rng)
    with pytest.raises(ValidationError, match="bstate"):
        behaviour_step(m, BehaviourState.initial(m, 3), c, 0.1, rng=rng)
    with pytest.raises(ValidationError, match="rng"):
        behaviour_step(m, b, c, 0.1, rng=0)  # type: ignore[arg-type]


def test_behaviour_state_validation() -> None:
    m = load_behaviours(SHIPPED)
    with pytest.raises(ValidationError, match="time_in_state"):
        BehaviourState(np.zeros(2, int), np.array([0.0, -1.0]), np.zeros((2, 2)), np.full(2, -1))
    with pytest.raises(ValidationError, match="targets"):
        BehaviourState(np.zeros(2, int), np.zeros(2), np.zeros((3, 2)), np.full(2, -1))
    with pytest.raises(ValidationError, match="no state named"):
        BehaviourState.initial(m, 2, states=["idle", "nap"])
    b = BehaviourState.initial(m, 2)
    assert not b.state.flags.writeable


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 2**31 - 1), st.floats(0.1, 3.0), st.floats(0.1, 3.0))
def test_queue_slots_stay_a_packed_ordered_line(seed: int, join: float, leave: float) -> None:
    m = machine(QUEUE, [{"from": "wait", "to": "q", "when": f"chance {join}"},
                        {"from": "q", "to": "wait", "when": f"chance {leave}"}])  # fmt: skip
    rng = np.random.default_rng(seed)
    pos = rng.uniform(-5, 5, (12, 2))
    b = BehaviourState.initial(m, 12)
    for _ in range(40):
        old = b
        b, goals, _ = behaviour_step(m, b, crowd(pos), 0.1, rng=rng)
        queued = b.state == 1
        assert sorted(b.queue_slot[queued]) == list(range(int(queued.sum())))
        assert np.all(b.queue_slot[~queued] == -1)
        stay = queued & (old.state == 1)
        order_before = np.argsort(old.queue_slot[stay])
        assert np.array_equal(np.argsort(b.queue_slot[stay]), order_before)  # nobody overtakes
        assert np.allclose(goals[queued], np.stack([0.8 * b.queue_slot[queued],
                                                    np.zeros(queued.sum())], 1))  # fmt: skip


def test_shipped_default_with_the_crowd_step() -> None:
    """The default machine driving ORCA agents around a standing player: curious agents end up
    in the social zone, nobody inside the personal zone for long, no NaN."""
    m = load_behaviours(SHIPPED)
    rng = np.random.default_rng(5)
    n = 16
    start = rng.uniform(-3.5, 3.5, (n, 2))
    start = start[np.linalg.norm(start, axis=1) > 1.5][:12]
    pos = np.vstack([start, [[0.0, 0.0]]])
    c = CrowdState.create(pos, pos, preferred_speed=np.r_[np.full(len(start), 1.3), 0.0],
                          yields=np.r_[np.ones(len(start), bool), False])  # fmt: skip
    k = len(start)
    b = BehaviourState.initial(m, k)
    approached, close = 0, 0
    for _ in range(600):
        agents = CrowdState(c.positions[:k], c.velocities[:k], c.radii[:k], c.preferred_speeds[:k],
                            c.max_speeds[:k], c.goals[:k], c.yields[:k], c.time)  # fmt: skip
        b, goals, scale = behaviour_step(m, b, agents, 0.1, player=[0.0, 0.0], rng=rng)
        c = replace(c, goals=np.vstack([goals, [[0.0, 0.0]]]),
                    preferred_speeds=np.r_[1.3 * scale, 0.0])  # fmt: skip
        c = crowd_step(c, 0.1)
        d = np.linalg.norm(c.positions[:k], axis=1)
        settled = (b.state == m.index("approach")) & (b.time_in_state > 5)
        approached += int(settled.sum())
        assert np.all(np.abs(d[settled] - 1.6) < 0.35)
        close += int(np.sum(d < 0.8))
    assert np.all(np.isfinite(c.positions)) and approached > 0
    assert close < 0.02 * 600 * k  # under 2 % of agent-steps inside 0.8 m
