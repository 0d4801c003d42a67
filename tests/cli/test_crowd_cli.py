"""``armatura crowd``: scenarios and scene files to CSV, glTF and previews, checked from the
files themselves (csv, pygltflib-free validator, imageio)."""

from __future__ import annotations

import csv
import json
from pathlib import Path
from typing import Any

import imageio.v3 as iio
import numpy as np
import pytest
from scipy.spatial import cKDTree

from cli_run import run_cli


def _rows(path: Path) -> tuple[list[str], np.ndarray]:
    with path.open(newline="") as f:
        rows = list(csv.reader(f))
    return rows[0], np.array(rows[1:], dtype=float)


def _deepest_overlap(table: np.ndarray) -> float:
    """Largest (r_i + r_j - |p_i - p_j|) / (r_i + r_j) over agent pairs and times (not -1)."""
    worst = 0.0
    agents = table[table[:, 1] >= 0]
    for t in np.unique(agents[:, 0]):
        frame = agents[agents[:, 0] == t]
        pairs = cKDTree(frame[:, 2:4]).query_pairs(1.0, output_type="ndarray")
        if pairs.size:
            gap = np.linalg.norm(frame[pairs[:, 0], 2:4] - frame[pairs[:, 1], 2:4], axis=-1)
            total = frame[pairs[:, 0], 6] + frame[pairs[:, 1], 6]
            worst = max(worst, float(np.max((total - gap) / total)))
    return worst


def test_circle_100_csv(tmp_path: Path) -> None:
    out = tmp_path / "circle.csv"
    done = run_cli("crowd", "--scenario", "circle-100", "--csv", str(out))
    assert done.returncode == 0, done.stderr
    assert "100/100 reached their goals" in done.stdout and "(within the stated" in done.stdout
    header, table = _rows(out)
    assert header == ["t", "agent", "x", "z", "vx", "vz", "radius"]
    assert set(np.unique(table[:, 1])) == set(range(100))
    assert _deepest_overlap(table) < 0.01
    last = table[table[:, 0] == table[:, 0].max()]
    first = table[table[:, 0] == 0.0]
    np.testing.assert_allclose(last[:, 2:4], -first[:, 2:4], atol=0.15)  # the antipodes


def test_player_room_glb_preview_csv(tmp_path: Path, gltf_validator: Any) -> None:
    glb, mp4, table_path = tmp_path / "room.glb", tmp_path / "room.mp4", tmp_path / "room.csv"
    done = run_cli("crowd", "--scenario", "player-room", "-o", str(glb), "--preview", str(mp4),
                   "--csv", str(table_path))  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert "closest to the player" in done.stdout and "eye contact" in done.stdout
    assert gltf_validator.problems(gltf_validator.reports([glb])[glb]) == []
    assert len(iio.imread(mp4)) == 201  # 20 s at 10 fps
    _, table = _rows(table_path)
    player = table[table[:, 1] == -1]
    agents = table[table[:, 1] >= 0]
    assert player.shape[0] == 401 and agents.shape[0] == 401 * 30
    for t in player[::20, 0]:  # nobody walks into the player
        p = player[player[:, 0] == t][0]
        here = agents[agents[:, 0] == t]
        gap = np.linalg.norm(here[:, 2:4] - p[2:4], axis=-1) - here[:, 6] - p[6]
        assert gap.min() > -0.01 * (0.25 + 0.3)


def _player_measures(table: np.ndarray, substeps: int = 40) -> tuple[float, float, float]:
    """From the CSV alone: the smallest surface gap between the player (agent -1) and any
    agent, and the mean seconds per agent within 0.45 m and 1.2 m of the player centre to
    centre, on the rows linearly resampled ``substeps`` times per recorded step (a Riemann sum
    of the piecewise-linear trajectory, independent of the library's closed form)."""
    times = np.unique(table[:, 0])
    player = table[table[:, 1] == -1]
    player = player[np.argsort(player[:, 0])]
    agents = table[table[:, 1] >= 0]
    n = int(agents[:, 1].max()) + 1
    order = np.lexsort((agents[:, 1], agents[:, 0]))
    pos = agents[order, 2:4].reshape(times.size, n, 2)
    radii = agents[order, 6].reshape(times.size, n)[0]
    s = (np.arange(substeps) + 0.5) / substeps  # midpoints of the sub-steps
    rel = pos - player[:, None, 2:4]
    fine = rel[:-1, None] + s[None, :, None, None] * (rel[1:] - rel[:-1])[:, None]  # (T-1,S,N,2)
    dist = np.linalg.norm(fine, axis=-1)
    width = (np.diff(times) / substeps)[:, None, None]
    gap = float(np.min(np.linalg.norm(rel, axis=-1) - radii - player[0, 6]))
    gap = min(gap, float(np.min(dist - radii - player[0, 6])))
    inside = [float(np.mean(np.sum((dist < e) * width, axis=(0, 1)))) for e in (0.45, 1.2)]
    return gap, inside[0], inside[1]


def test_player_room_comfort_json_matches_csv(tmp_path: Path) -> None:
    table_path = tmp_path / "room.csv"
    done = run_cli("crowd", "--scenario", "player-room", "--csv", str(table_path), "--json")
    assert done.returncode == 0, done.stderr
    out = json.loads(done.stdout)
    c = out["comfort"]
    _, table = _rows(table_path)
    gap, intimate, personal = _player_measures(table)
    player = c["player"]
    assert player["smallest_gap_m"] == pytest.approx(gap, abs=2e-4)  # the CSV's 5 decimals
    centre = lambda zone: player[zone]["centre_to_centre"]["mean_s"]  # noqa: E731
    assert centre("intimate") == pytest.approx(intimate, abs=0.01)
    assert centre("personal") == pytest.approx(personal, abs=0.01)
    assert out["files"] == [str(table_path)]
    # issue 20's targets, from the CSV: outside the intimate zone, under 0.5 s within 1.2 m
    assert out["comfort_terms"] and gap >= 0.45 and personal < 0.5
    plain = out["without_comfort_terms"]["player"]  # the same run without the terms, beside
    assert plain["smallest_gap_m"] < gap


SCENE = """
duration = 6.0
dt = 0.1
[[spawn]]
count = 8
area = [[-5.0, -1.5], [-2.0, 1.5]]
goal_area = [[3.0, -1.0], [4.0, 1.0]]
[[obstacles]]
polygon = [[-0.5, -0.5], [0.5, -0.5], [0.5, 0.5], [-0.5, 0.5]]
"""


def test_scene_file(tmp_path: Path) -> None:
    scene = tmp_path / "pillar.toml"
    scene.write_text(SCENE)
    out = tmp_path / "pillar.csv"
    done = run_cli("crowd", str(scene), "--csv", str(out))
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip().startswith("pillar: 8 agents")
    assert "0.0" in done.stdout.split("closest agents: ")[1][:4]  # no overlap to speak of
    _, table = _rows(out)
    # distance from each centre to the 1 m square pillar, exactly
    outside = np.maximum(np.abs(table[:, 2:4]) - 0.5, 0.0)
    inside = np.linalg.norm(outside, axis=-1) < table[:, 6] * 0.99
    assert not inside.any()  # no agent's body enters the pillar


COMFORT_SCENE = """
duration = 8.0
dt = 0.1
[[agents]]
position = [0.0, -0.1]
goal = [0.0, -0.1]
[[agents]]
position = [3.0, 1.5]
goal = [3.0, -3.0]
group = 1
[[agents]]
position = [3.6, 1.5]
goal = [3.6, -3.0]
group = 1
[player]
path = [[0.0, -4.0, 0.0], [8.0, 6.0, 0.0]]
[comfort]
agent_gap = 0.15
[comfort.player]
side = 0.9
keep_side = 0.6
"""


def test_scene_asks_for_comfort_terms(tmp_path: Path) -> None:
    scene = tmp_path / "comfort.toml"
    scene.write_text(COMFORT_SCENE)
    done = run_cli("crowd", str(scene), "--json")
    assert done.returncode == 0, done.stderr
    out = json.loads(done.stdout)
    assert out["comfort_terms"] and out["without_comfort_terms"] is not None
    # the standing agent in the player's path keeps the scene's 0.6 m; without: brushed past
    assert out["comfort"]["player"]["smallest_gap_m"] >= 0.6 - 0.01
    assert out["without_comfort_terms"]["player"]["smallest_gap_m"] < 0.3
    assert out["comfort"]["groups"]["groups"] == 1
    off = json.loads(run_cli("crowd", str(scene), "--json", "--no-comfort").stdout)
    assert not off["comfort_terms"] and off["without_comfort_terms"] is None
    assert off["comfort"]["player"]["smallest_gap_m"] < 0.3
    bad = scene.with_name("bad.toml")
    bad.write_text(COMFORT_SCENE.replace("side = 0.9", "side = 0.9\nwide = 2"))
    assert "bad.toml:/comfort/player/wide: unknown setting" in _error(tmp_path, str(bad))
    bad.write_text(COMFORT_SCENE.replace("keep_side = 0.6", "keep_side = 1.6"))
    assert "bad.toml:/comfort/player" in _error(tmp_path, str(bad))
    bad.write_text(COMFORT_SCENE.replace("agent_gap = 0.15", "make_way_reach = 0"))
    assert "bad.toml:/comfort/make_way_reach: expected a positive" in _error(tmp_path, str(bad))
    bad.write_text(COMFORT_SCENE.replace("agent_gap = 0.15", "make_way = -1"))
    assert "bad.toml:/comfort/make_way" in _error(tmp_path, str(bad))


def _error(tmp_path: Path, *args: str) -> str:
    done = run_cli("crowd", *args)
    assert done.returncode == 1, done.stdout + done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("armatura: error: ")
    assert "Traceback" not in done.stderr
    return lines[0]


def test_crowd_errors(tmp_path: Path) -> None:
    scene = tmp_path / "s.toml"
    scene.write_text(SCENE)
    assert "one of them" in _error(tmp_path)
    assert "one of them" in _error(tmp_path, str(scene), "--scenario", "crossing")
    assert "circle-100" in _error(tmp_path, "--scenario", "circle-7")
    assert "expected a .csv" in _error(tmp_path, str(scene), "--csv", str(tmp_path / "t.txt"))
    broken = tmp_path / "broken.toml"
    broken.write_text("duration = 3\n[[agents]]\nposition = [0]\n")
    assert "broken.toml:/agents/0/position" in _error(tmp_path, str(broken))
    assert not (tmp_path / "t.txt").exists()
