"""``armatura crowd SCENE.toml | --scenario NAME``: run a crowd, write what was asked for.

The run itself is :func:`armatura.agents.run.run`; this job adds what a viewer needs:

- **gaze**: each agent's head and eyes (:mod:`armatura.agents.attention`): eye contact with the
  player for the scenario's share of the time when the player is near and in view, the path
  ahead otherwise;
- **figures**: who reached their goal and when, the closest approaches
  (:func:`armatura.agents.run.separations`) and the personal-space comfort metric
  (:func:`armatura.agents.social.intrusions`);
- **files**: trajectories as CSV (:func:`armatura.io.crowd_files.write_trajectories`),
  animated walking bodies as glTF (:func:`armatura.agents.bodies.crowd_bodies`,
  :func:`armatura.agents.asset.crowd_asset`) and a top-down preview
  (:func:`armatura.render.crowd_preview.write_crowd_preview`).
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from armatura.agents.asset import crowd_asset
from armatura.agents.attention import (
    eye_contact,
    eye_contact_schedule,
    gaze_targets,
    headings_from_velocities,
    look,
)
from armatura.agents.bodies import crowd_bodies
from armatura.agents.run import CrowdRun, Separation, run, separations
from armatura.agents.scenarios import Scenario, scenario
from armatura.agents.social import Intrusions, intrusions
from armatura.app.outputs import PREVIEW_SUFFIXES, all_or_none, check_outputs
from armatura.errors import ValidationError
from armatura.io import gltf
from armatura.io.crowd_files import read_scene, write_trajectories
from armatura.limits import MAX_FRAMES, check_max_frames
from armatura.render.crowd_preview import write_crowd_preview

__all__ = ["CrowdResult", "run_crowd"]

Progress = Callable[[str, int, int], None]


@dataclass(frozen=True, slots=True)
class CrowdResult:
    """What the job did; :meth:`summary` is what the CLI prints."""

    run: CrowdRun
    separation: Separation
    comfort: Intrusions
    contact_share: float
    files: tuple[Path, ...]

    def summary(self) -> list[str]:
        r, s = self.run, self.separation
        lines = [f"{r.scenario.name}: {r.count} agents, {r.times.size - 1} steps of "
                 f"{r.scenario.dt:g} s ({r.times[-1]:.1f} s)"]  # fmt: skip
        if r.scenario.deadline is not None:
            reached = int(np.isfinite(r.arrived).sum())
            last = float(np.nanmax(r.arrived)) if reached else math.nan
            verdict = (
                "within" if reached == r.count and last <= r.scenario.deadline else "NOT within"
            )
            lines.append(f"{reached}/{r.count} reached their goals, the last at {last:.1f} s "
                         f"({verdict} the stated {r.scenario.deadline:.1f} s)")  # fmt: skip
        lines.append(f"closest agents: {100 * s.overlap:.2f}% of their radius sum overlapping, "
                     f"smallest gap {s.distance:.3f} m")  # fmt: skip
        if math.isfinite(s.player_distance):
            lines.append(f"closest to the player: {100 * s.player_overlap:.2f}% overlapping, "
                         f"smallest gap {s.player_distance:.3f} m")  # fmt: skip
            lines.append(f"personal space: agents spent {self.comfort.player_seconds.mean():.2f} s "
                         f"each inside the player's (1.2 m); eye contact "
                         f"{100 * self.contact_share:.0f}% of the time in view")  # fmt: skip
        lines.append(f"personal space between agents: {self.comfort.seconds.mean():.2f} s each")
        lines += [f"wrote {f}" for f in self.files]
        return lines


def _frames(times: NDArray[np.float64], fps: float) -> NDArray[np.intp]:
    """Indices of the recorded steps closest to a ``fps`` grid."""
    grid = np.arange(0.0, times[-1] + 1e-9, 1.0 / fps)
    return np.unique(np.clip(np.searchsorted(times, grid - 1e-9), 0, times.size - 1))


def run_crowd(
    scene: str | os.PathLike[str] | None = None,
    *,
    name: str | None = None,
    output: str | os.PathLike[str] | None = None,
    preview: str | os.PathLike[str] | None = None,
    csv: str | os.PathLike[str] | None = None,
    fps: float = 10.0,
    bodies: int = 50,
    seed: int = 0,
    progress: Progress | None = None,
    max_frames: int = MAX_FRAMES,
) -> CrowdResult:
    """Run a scene file or a named scenario and write the requested files; the run has at
    most ``max_frames`` steps (:data:`~armatura.limits.MAX_FRAMES`)."""
    max_frames = check_max_frames(max_frames)
    paths = check_outputs(
        output=(output, (".glb", ".gltf")),
        preview=(preview, PREVIEW_SUFFIXES),
        csv=(csv, (".csv",)),
    )
    out, view, table = paths.get("output"), paths.get("preview"), paths.get("csv")
    if (scene is None) == (name is None):
        raise ValidationError("give a SCENE.toml or `name` NAME (one of them)")
    if not (math.isfinite(fps) and 1.0 <= fps <= 60.0):
        raise ValidationError(f"fps: expected frames per second in 1..60, got {fps:g}")
    if bodies < 0:
        raise ValidationError(f"bodies: expected a count >= 0, got {bodies}")
    if scene is not None:
        spec: Scenario = read_scene(scene, max_frames=max_frames)
    else:
        spec = scenario(str(name))
    rng = np.random.default_rng(seed)
    result = run(spec, rng=rng, progress=(lambda k, n: progress("simulating", k, n))
                 if progress else None, max_frames=max_frames)  # fmt: skip
    times, positions, velocities = result.times, result.positions, result.velocities
    headings = headings_from_velocities(velocities)
    looking = np.zeros(headings.shape, dtype=bool)
    in_view = looking
    gaze_yaw = headings
    has_player = bool(np.any(np.isfinite(result.player)))
    if has_player:
        schedule = eye_contact_schedule(times, result.count, share=spec.eye_contact, rng=rng)
        targets = gaze_targets(times, positions, velocities, result.player, schedule)
        seen = look(times, positions, headings, targets)
        gaze_yaw = headings + seen.head_yaw + seen.eye_yaw
        # the situation's gate (near, in view, not passing): the schedule applies inside it
        in_view = eye_contact(times, positions, velocities, result.player, np.ones_like(schedule))
        looking = in_view & schedule & seen.on_target
    player = result.player if has_player else None
    comfort = intrusions(positions, times, radii=result.radii, player=player)
    share = float(looking.sum() / max(in_view.sum(), 1))
    files: list[Path] = []
    with all_or_none(*paths.values()):
        if table is not None:
            files.append(write_trajectories(table, result))
        if out is not None or view is not None:
            keep = _frames(times, fps)
            if out is not None:
                body = crowd_bodies(times[keep], positions[keep], velocities[keep])
                asset = crowd_asset(body, radii=result.radii, name=spec.name,
                                    articulated=min(bodies, result.count))  # fmt: skip
                files.append(gltf.write(out, asset, report=lambda _note: None))
            if view is not None:
                files.append(
                    write_crowd_preview(
                        view,
                        times[keep],
                        positions[keep],
                        result.radii,
                        player=player[keep] if player is not None else None,
                        headings=headings[keep],
                        gaze_yaw=gaze_yaw[keep],
                        looking=looking[keep],
                        obstacles=spec.obstacles,
                        fps=fps,
                        title=spec.name,
                        progress=(lambda k, n: progress("rendering", k, n)) if progress else None,
                    )
                )
    return CrowdResult(result, separations(result), comfort, share, tuple(files))
