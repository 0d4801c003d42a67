"""Scene files in, trajectory CSV out."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest

from armatura.agents.crowd import CrowdState
from armatura.agents.run import run
from armatura.agents.scenarios import Player, Scenario
from armatura.errors import ParseError
from armatura.io.crowd_files import TRAJECTORY_HEADER, read_scene, write_trajectories

SCENE = """
duration = 4.0
dt = 0.1
eye_contact = 0.4

[crowd]
time_horizon = 1.5

[[agents]]
position = [0.0, 0.0]
goal = [3.0, 0.0]
radius = 0.3
speed = 1.0
group = 2

[[spawn]]
count = 12
area = [[-5.0, -5.0], [-1.0, -1.0]]
goal = [4.0, 4.0]
seed = 4

[[obstacles]]
polygon = [[1.0, 1.0], [2.0, 1.0], [2.0, 2.0], [1.0, 2.0]]

[player]
path = [[0.0, -3.0, 3.0], [4.0, 3.0, 3.0]]
radius = 0.35
"""


def test_read_scene(tmp_path: Path) -> None:
    path = tmp_path / "scene.toml"
    path.write_text(SCENE)
    spec = read_scene(path)
    assert spec.name == "scene" and spec.duration == 4.0 and spec.dt == 0.1
    assert spec.state.count == 13 and spec.eye_contact == 0.4
    assert spec.params.time_horizon == 1.5
    np.testing.assert_allclose(spec.state.positions[0], [0.0, 0.0])
    np.testing.assert_allclose(spec.state.goals[0], [3.0, 0.0])
    assert spec.state.radii[0] == 0.3 and spec.state.preferred_speeds[0] == 1.0
    assert spec.groups is not None and spec.groups[0] == 2 and np.all(spec.groups[1:] == -1)
    spawned = spec.state.positions[1:]
    assert np.all((spawned > -5.0) & (spawned < -1.0))
    gaps = np.linalg.norm(spawned[:, None] - spawned[None], axis=-1) + np.eye(12) * 9
    assert gaps.min() > 2 * 0.25  # the jittered grid never overlaps
    np.testing.assert_allclose(spec.state.goals[1:], np.tile([4.0, 4.0], (12, 1)))
    assert len(spec.obstacles) == 1 and spec.player is not None
    np.testing.assert_allclose(spec.player.at(2.0)[0], [0.0, 3.0])
    np.testing.assert_allclose(spec.player.at(2.0)[1], [1.5, 0.0])


@pytest.mark.parametrize(
    ("text", "where"),
    [
        ("duration = 4\n[[agents]\nposition = [0, 0]", ":"),  # TOML syntax: line and column
        ("dt = 0.1\n[[agents]]\nposition = [0, 0]\n", ":/duration"),
        ("duration = 4\nspeed = 3\n[[agents]]\nposition = [0, 0]\n", ":/speed"),
        ("duration = 4\n[[agents]]\nposition = [0, 0, 1]\n", ":/agents/0/position"),
        ("duration = 4\n[[agents]]\nposition = [0, 'a']\n", ":/agents/0/position/0/1"),
        ("duration = 4\n[[spawn]]\ncount = 99999999\narea = [[0, 0], [1, 1]]\ngoal = [1, 1]\n",
         ":/spawn/0/count"),
        ("duration = 4\n[[spawn]]\ncount = 3\narea = [[1, 1], [0, 0]]\ngoal = [1, 1]\n",
         ":/spawn/0/area"),
        ("duration = 4\n[[agents]]\nposition = [0, 0]\n[[obstacles]]\npolygon = [[0, 0], [1, 0]]\n",
         ":/obstacles/0/polygon"),
        ("duration = 4\n[[agents]]\nposition = [0, 0]\n[player]\npath = [[1, 0, 0], [0, 1, 1]]\n",
         ":/player/path"),
        ("duration = 4\nbehaviours = 'missing.toml'\n[[agents]]\nposition = [0, 0]\n",
         ":/behaviours"),
        ("duration = 4\n", ":/agents"),
        ("duration = 4\n[[spawn]]\ncount = 50\narea = [[0, 0], [1, 1]]\ngoal = [1, 1]\n",
         ":/spawn/0"),
        ("duration = 4\n[crowd]\nhorizon = 3\n[[agents]]\nposition = [0, 0]\n", ":/crowd"),
    ],
)  # fmt: skip
def test_broken_scenes(tmp_path: Path, text: str, where: str) -> None:
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ParseError) as err:
        read_scene(path)
    message = str(err.value)
    assert message.startswith(f"{path}{where}") and "\n" not in message


def test_toml_syntax_error_has_the_line(tmp_path: Path) -> None:
    path = tmp_path / "bad.toml"
    path.write_text("duration = 4\n[[agents]\n")
    with pytest.raises(ParseError, match="line 2"):
        read_scene(path)


def test_not_utf8_and_missing(tmp_path: Path) -> None:
    path = tmp_path / "bin.toml"
    path.write_bytes(b"duration = \xff\xfe\n")
    with pytest.raises(ParseError, match="not UTF-8"):
        read_scene(path)
    with pytest.raises(ParseError, match="no such file"):
        read_scene(tmp_path / "none.toml")


def test_trajectories_csv(tmp_path: Path) -> None:
    state = CrowdState.create(
        np.array([[0.0, 0.0], [4.0, 0.0]]), np.array([[4.0, 0.0], [0.0, 0.0]])
    )
    player = Player(np.array([[0.0, 0.0, 3.0], [1.0, 1.0, 3.0]]))
    spec = Scenario("two", state, duration=0.5, dt=0.1, player=player)
    result = run(spec)
    path = write_trajectories(tmp_path / "t.csv", result)
    with path.open(newline="") as f:
        rows = list(csv.reader(f))
    assert ",".join(rows[0]) == TRAJECTORY_HEADER
    body = np.array(rows[1:], dtype=float)
    assert body.shape == (result.times.size * 3, 7)
    player_rows = body[body[:, 1] == -1]
    np.testing.assert_allclose(player_rows[:, 2:4], result.player, atol=1e-5)
    agent1 = body[body[:, 1] == 1]
    np.testing.assert_allclose(agent1[:, 0], result.times, atol=1e-4)
    np.testing.assert_allclose(agent1[:, 2:4], result.positions[:, 1], atol=1e-5)
    np.testing.assert_allclose(agent1[:, 4:6], result.velocities[:, 1], atol=1e-5)
    np.testing.assert_allclose(agent1[:, 6], 0.25)
