"""The pure runtime of :class:`~armatura.anim.statemachine.model.Machine`: step, evaluate, run.

Import everything from :mod:`armatura.anim.statemachine`. Conventions: ``docs/conventions.md``.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike

from armatura._checks import Float
from armatura.anim.clip import Clip
from armatura.anim.sample import sample
from armatura.anim.statemachine.model import Machine, State
from armatura.errors import ValidationError
from armatura.math import quat
from armatura.skeleton.pose import Pose
from armatura.skeleton.skeleton import Skeleton

__all__ = ["Fade", "MachineState", "evaluate", "initial_state", "run", "step"]

Curve = Literal["linear", "smoothstep"]
_DEPTH = 3  # fades interrupting fades are kept this deep, older ones are dropped
_SLOTS = 2 * (_DEPTH + 1)  # each state in a fade chain plays at most two clips


@dataclass(frozen=True, slots=True)
class Fade:
    """An active crossfade out of ``source`` into the machine's current state."""

    source: str
    elapsed: float
    duration: float
    interruptible: bool = True
    previous: Fade | None = None  # the fade ``source`` was in when this one interrupted it

    def chain(self) -> list[str]:
        """Every state this fade (and the fades it interrupted) still blends from."""
        return [self.source, *(self.previous.chain() if self.previous else [])]


def _advance(fade: Fade | None, dt: float, depth: int = 0) -> Fade | None:
    if fade is None or depth >= _DEPTH:
        return None
    elapsed = fade.elapsed + dt
    if elapsed >= fade.duration:
        return None
    return replace(fade, elapsed=elapsed, previous=_advance(fade.previous, dt, depth + 1))


@dataclass(frozen=True, slots=True)
class MachineState:
    """Where a machine is: ``current`` state, ``time`` in it, the active ``fade`` (or None),
    each state's clip time in seconds and the last parameter values."""

    current: str
    time: float
    fade: Fade | None
    clip_times: tuple[tuple[str, float], ...]
    parameters: tuple[tuple[str, float | bool], ...]


def initial_state(machine: Machine) -> MachineState:
    """The machine at rest in its initial state, parameters at their defaults."""
    return MachineState(
        machine.initial,
        0.0,
        None,
        tuple((s.name, 0.0) for s in machine.states),
        machine.parameters,
    )


def _merge(machine: Machine, state: MachineState, params: Mapping[str, float | bool]) -> dict:
    values = dict(state.parameters)
    for k, v in params.items():
        if k not in values:
            raise ValidationError(f"step: unknown parameter {k!r}; the machine has {list(values)}")
        values[k] = v
    return values


def _within(name: str, group: str) -> bool:
    """Whether state ``name`` is ``group`` or inside the nested machine ``group``."""
    return name == group or name.startswith(group + "/")


def step(
    machine: Machine,
    state: MachineState,
    params: Mapping[str, float | bool],
    dt: float,
    *,
    durations: Mapping[str, float] | None = None,
) -> MachineState:
    """Advance ``state`` by ``dt`` seconds under ``params`` and fire at most one transition.

    Transitions are tried in definition order; ``"*"`` matches any other state. During a
    non-interruptible fade nothing fires. ``exit_time`` (normalized time in the state's first
    clip) needs the clip ``durations``. Pure: returns a new state, changes nothing.
    """
    if dt < 0:
        raise ValidationError(f"dt: expected >= 0, got {dt}")
    values = _merge(machine, state, params)
    times = dict(state.clip_times)
    playing = {state.current, *(state.fade.chain() if state.fade else [])}
    for name in playing:
        times[name] += dt
    fade = _advance(state.fade, dt)
    current, time = state.current, state.time + dt
    if fade is None or fade.interruptible:
        for t in machine.transitions:
            if not (t.source == "*" or _within(current, t.source)) or _within(current, t.target):
                continue
            if not t.condition(values):
                continue
            if t.exit_time is not None:
                first = machine.state(current).clips[0]
                if durations is None or first not in durations:
                    raise ValidationError(
                        f"step: transition {t.source!r} -> {t.target!r} has an exit_time; "
                        f"pass durations= with clip {first!r}"
                    )
                length = durations[first]
                if length > 0 and time / length < t.exit_time:
                    continue
            if t.duration > 0:
                fade = Fade(current, 0.0, t.duration, t.interruptible, _advance(fade, 0.0, 1))
            else:
                fade = None
            still = {current, *(fade.chain() if fade else [])}
            current, time = machine.entry(t.target), 0.0
            if current not in still:  # restart the clip unless it is still blending out
                times[current] = 0.0
            break
    return MachineState(current, time, fade, tuple(times.items()), tuple(values.items()))


def _curve(x: float, curve: Curve) -> float:
    x = min(max(x, 0.0), 1.0)
    return x if curve == "linear" else x * x * (3.0 - 2.0 * x)


def _state_weights(s: State, value: float | bool) -> list[tuple[str, float]]:
    if s.parameter is None or len(s.clips) == 1:
        return [(s.clips[0], 1.0)]
    x, th = float(value), s.thresholds
    if x <= th[0]:
        return [(s.clips[0], 1.0)]
    if x >= th[-1]:
        return [(s.clips[-1], 1.0)]
    k = int(np.searchsorted(th, x, side="right")) - 1
    a = (x - th[k]) / (th[k + 1] - th[k])
    return [(s.clips[k], 1.0 - a), (s.clips[k + 1], a)]


def _active(machine: Machine, state: MachineState, curve: Curve) -> list[tuple[str, float, float]]:
    """``(clip name, clip time, weight)`` of every clip contributing to the pose."""
    values = dict(state.parameters)
    times = dict(state.clip_times)

    def entries(name: str, scale: float) -> list[tuple[str, float, float]]:
        s = machine.state(name)
        value = values.get(s.parameter, 0.0) if s.parameter else 0.0
        return [(c, times[name], w * scale) for c, w in _state_weights(s, value)]

    def chain(name: str, fade: Fade | None, scale: float) -> list[tuple[str, float, float]]:
        if fade is None:
            return entries(name, scale)
        w = _curve(fade.elapsed / fade.duration, curve)
        return chain(fade.source, fade.previous, scale * (1.0 - w)) + entries(name, scale * w)

    return chain(state.current, state.fade, 1.0)


def _sample_all(
    clips: Mapping[str, Clip],
    skeleton: Skeleton,
    names: list[str],
    index: np.ndarray,
    times: Float,
    weights: Float,
) -> Pose:
    """Sample slot ``k`` of every frame once per clip, then blend the slots by ``weights``."""
    frames, slots = index.shape
    rest = skeleton.rest.broadcast_to((frames, slots))
    t_arr, r_arr, s_arr = rest.translation, rest.rotation, rest.scale
    for c, name in enumerate(names):
        clip = clips[name]
        mask = index == c
        if np.any(mask):
            pose = sample(clip, skeleton, times[mask], extrapolation="loop", strict=False)
            t_arr[mask], r_arr[mask], s_arr[mask] = pose.translation, pose.rotation, pose.scale
    total = np.sum(weights, axis=1)
    w = (weights / np.where(total > 0, total, 1.0)[:, None])[:, :, None, None]
    translation = np.sum(w * t_arr, axis=1)
    scale = np.sum(w * s_arr, axis=1)
    rotation = r_arr[:, 0]
    cumulative = weights[:, 0].copy()
    for k in range(1, slots):
        wk = weights[:, k]
        both = cumulative + wk
        frac = np.where(both > 0, wk / np.where(both > 0, both, 1.0), 0.0)
        rotation = quat.slerp(rotation, r_arr[:, k], frac[:, None])
        cumulative = both
    return Pose(translation, quat.normalize(rotation), scale)


def _record(
    entries: list[tuple[str, float, float]], lookup: dict[str, int], row: int, out: tuple
) -> None:
    index, times, weights = out
    for k, (name, t, w) in enumerate(entries[:_SLOTS]):
        if name not in lookup:
            raise ValidationError(f"clips: no clip named {name!r} (a state plays it)")
        index[row, k], times[row, k], weights[row, k] = lookup[name], t, w


def evaluate(
    machine: Machine,
    state: MachineState,
    clips: Mapping[str, Clip],
    skeleton: Skeleton,
    *,
    curve: Curve = "smoothstep",
) -> Pose:
    """The pose ``(J, .)`` of ``state``: its clips sampled (looping) at their times, 1-D blends
    weighted by their parameter, a crossfade blended by ``curve`` of its progress."""
    names = list(clips)
    lookup = {n: i for i, n in enumerate(names)}
    out = (np.full((1, _SLOTS), -1), np.zeros((1, _SLOTS)), np.zeros((1, _SLOTS)))
    _record(_active(machine, state, curve), lookup, 0, out)
    return _sample_all(clips, skeleton, names, *out)[0]


def run(
    machine: Machine,
    clips: Mapping[str, Clip],
    skeleton: Skeleton,
    timeline: tuple[ArrayLike, Mapping[str, ArrayLike]],
    *,
    state: MachineState | None = None,
    curve: Curve = "smoothstep",
) -> tuple[Pose, list[str]]:
    """Run the machine over ``timeline = (times (T,), {parameter: (T,) values})``.

    Frame ``i`` steps by ``times[i] - times[i - 1]`` (frame 0 by 0) with the parameters of
    frame ``i``. Returns poses ``(T, J, .)`` and the current state's name per frame. The loop
    only records which clips, times and weights are active; sampling is vectorized at the end.
    """
    t = np.asarray(timeline[0], dtype=np.float64)
    if t.ndim != 1 or t.size == 0 or np.any(np.diff(t) < 0):
        raise ValidationError(f"timeline times: expected increasing (T,), got shape {t.shape}")
    columns: dict[str, list[float | bool]] = {}
    for k, v in timeline[1].items():
        arr = np.asarray(v)
        if arr.shape != t.shape:
            raise ValidationError(f"timeline {k!r}: expected shape {t.shape}, got {arr.shape}")
        columns[k] = arr.tolist()
    durations = {n: c.end - c.start for n, c in clips.items()}
    names = list(clips)
    lookup = {n: i for i, n in enumerate(names)}
    frames = t.size
    out = (
        np.full((frames, _SLOTS), -1),
        np.zeros((frames, _SLOTS)),
        np.zeros((frames, _SLOTS)),
    )
    current = initial_state(machine) if state is None else state
    visited: list[str] = []
    previous = float(t[0])
    for i, now in enumerate(t.tolist()):
        params = {k: col[i] for k, col in columns.items()}
        current = step(machine, current, params, now - previous, durations=durations)
        previous = now
        _record(_active(machine, current, curve), lookup, i, out)
        visited.append(current.current)
    return _sample_all(clips, skeleton, names, *out), visited
