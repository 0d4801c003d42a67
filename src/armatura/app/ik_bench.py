"""One IK comparison: armatura's FABRIK, CCD and DLS, and ikpy, on the same chain and targets.

The setup (:func:`setup`), stated once so every solver gets exactly the same problem:

- **Chain.** ``joints`` joints in a row (default 10: 9 solved ball joints and the end
  effector), bones of equal length ``1 / (joints - 1)`` so the chain is 1 unit long, bent in
  the y-z plane by 5 degrees more at every bone (a gentle arc: the rest pose is not the
  singular straight line). The initial pose of every solve is this rest pose.
- **Targets.** Each solved joint gets a random rotation (uniform axis, angle uniform in
  ``[0, 90]`` degrees); the target is where that pose puts the end effector, so every target
  is reachable by construction. Seeded by ``seed`` (``numpy.random.default_rng``).
- **Tolerance.** ``1e-4`` times the chain length (the solvers' default), passed explicitly to
  each solver; no joint limits; at most 100 iterations.
- **Judging.** The error of every solution is measured the same way for every solver: the
  returned local rotations go through :func:`armatura.skeleton.local_to_model` and the end
  effector's distance to the target is taken; *reached* means error <= tolerance.
- **Timing.** armatura solves all targets in one batched call (a warm-up call on a few targets
  first, then the best of ``repeats`` calls); ``us_per_solve`` is that time over the number of
  targets. ikpy solves one target per call, so it is timed on the first ``ikpy_targets``
  targets and its row says so.

ikpy has only one-degree-of-freedom joints, so each ball joint becomes three revolute links
about x, y and z at the same point (intrinsic x-y-z Euler angles, which reach every rotation):
27 active links for 9 ball joints, an inactive origin link and a fixed tip link. Its scipy
``least_squares`` is given a callback (through ikpy's ``optimizer_kwargs``) that counts
iterations and stops it as soon as the end effector is within the tolerance: the same stopping
rule as ours, which can only make ikpy faster. ikpy is imported here only, lazily, when its
row is run (``pip install 'armatura[bench]'``).
"""

from __future__ import annotations

import importlib.util
import inspect
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from armatura._checks import Float
from armatura.errors import UnsupportedError, ValidationError
from armatura.ik.ccd import ccd
from armatura.ik.fabrik import fabrik
from armatura.ik.jacobian import dls
from armatura.ik.result import IKResult
from armatura.ik.two_bone import two_bone
from armatura.math import euler, quat
from armatura.skeleton import Pose, Skeleton, local_to_model

__all__ = [
    "MAX_ITERATIONS",
    "SOLVERS",
    "Comparison",
    "Row",
    "Setup",
    "chain_skeleton",
    "compare",
    "end_effector_error",
    "ikpy_available",
    "ikpy_chain",
    "ikpy_rotations",
    "latency",
    "run_ikpy",
    "run_solver",
    "setup",
]

SOLVERS = ("fabrik", "ccd", "dls")
MAX_ITERATIONS = 100
BEND_DEG = 5.0
MAX_ANGLE_DEG = 90.0
_WARMUP = 8
_INSTALL = "pip install 'armatura[bench]'"

Solver = Callable[..., IKResult]
_SOLVERS: dict[str, Solver] = {"fabrik": fabrik, "ccd": ccd, "dls": dls}


@dataclass(frozen=True, slots=True)
class Setup:
    """The problem every solver gets: the skeleton (one chain, joint 0 the root, the last
    joint the end effector), the initial (rest) pose, the targets ``(N, 3)`` and the
    tolerance."""

    skeleton: Skeleton
    targets: Float
    tolerance: float

    @property
    def joints(self) -> int:
        return len(self.skeleton)

    @property
    def chain(self) -> tuple[int, ...]:
        return tuple(range(len(self.skeleton)))

    @property
    def length(self) -> float:
        return float(self.skeleton.bone_lengths().sum())


@dataclass(frozen=True, slots=True)
class Row:
    """One solver's results on ``targets`` targets (``median_iterations`` is None when the
    solver cannot report it)."""

    solver: str
    reached_fraction: float
    max_error: float
    median_iterations: float | None
    us_per_solve: float
    targets: int
    note: str = ""
    us_per_call: float | None = None

    def as_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {
            "solver": self.solver,
            "reached_fraction": self.reached_fraction,
            "max_error": self.max_error,
            "median_iterations": self.median_iterations,
            "us_per_solve": self.us_per_solve,
        }
        if self.us_per_call is not None:
            out["us_per_call"] = self.us_per_call
        if self.note:
            out["note"] = self.note
        return out


@dataclass(frozen=True, slots=True)
class Comparison:
    """Every row of one comparison, and the setup it ran on."""

    setup: Setup
    rows: tuple[Row, ...]

    def as_json(self) -> dict[str, Any]:
        """``{"joints", "targets", "results": [row, ...]}`` (plain numbers, JSON-ready)."""
        return {
            "joints": self.setup.joints,
            "targets": len(self.setup.targets),
            "results": [r.as_dict() for r in self.rows],
        }

    def row(self, solver: str) -> Row | None:
        return next((r for r in self.rows if r.solver == solver), None)


def _check_count(value: object, name: str, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < minimum:
        raise ValidationError(f"{name}: expected an integer >= {minimum}, got {value!r}")
    return int(value)


def chain_skeleton(joints: int = 10) -> Skeleton:
    """``joints`` joints in a row, 1 unit long in all, bent by ``BEND_DEG`` more per bone."""
    n = _check_count(joints, "joints", 2)
    angle = np.radians(BEND_DEG) * np.arange(n - 1)
    offsets = np.zeros((n, 3))
    offsets[1:, 1] = np.cos(angle) / (n - 1)
    offsets[1:, 2] = np.sin(angle) / (n - 1)
    names = [f"joint{j}" for j in range(n)]
    return Skeleton.from_offsets(names, np.arange(-1, n - 1), offsets)


def _posed(skeleton: Skeleton, solved: Float) -> Pose:
    """The rest pose with the solved joints' rotations ``(N, J - 1, 4)`` put in."""
    pose = skeleton.rest.broadcast_to(solved.shape[:1])
    rotation = pose.rotation.copy()
    rotation[:, :-1] = solved
    return Pose(pose.translation, rotation, pose.scale)


def end_effector_error(setup: Setup, solved: Float, targets: Float) -> Float:
    """Distance ``(N,)`` from the end effector of the rest pose with rotations ``solved``
    ``(N, J - 1, 4)`` to ``targets (N, 3)``, through :func:`local_to_model`."""
    tip = local_to_model(setup.skeleton, _posed(setup.skeleton, solved))[:, -1, :3, 3]
    return np.asarray(np.linalg.norm(tip - targets, axis=-1))


def setup(joints: int = 10, targets: int = 1000, seed: int = 0) -> Setup:
    """The chain, ``targets`` reachable targets and the tolerance (see the module docstring)."""
    count = _check_count(targets, "targets", 1)
    skeleton = chain_skeleton(joints)
    rng = np.random.default_rng(_check_count(seed, "seed", 0))
    n = len(skeleton) - 1
    axis = rng.normal(size=(count, n, 3))
    axis /= np.linalg.norm(axis, axis=-1, keepdims=True)
    angle = rng.uniform(0.0, np.radians(MAX_ANGLE_DEG), size=(count, n))
    rotations = quat.from_axis_angle(axis, angle)
    tip = local_to_model(skeleton, _posed(skeleton, rotations))[:, -1, :3, 3]
    length = float(skeleton.bone_lengths().sum())
    return Setup(skeleton, np.ascontiguousarray(tip), 1e-4 * length)


def _row(
    solver: str,
    setup: Setup,
    solved: Float,
    targets: Float,
    iterations: np.ndarray | None,
    seconds: float,
    note: str = "",
) -> Row:
    error = end_effector_error(setup, solved, targets)
    return Row(
        solver=solver,
        reached_fraction=float(np.mean(error <= setup.tolerance)),
        max_error=float(error.max()),
        median_iterations=None if iterations is None else float(np.median(iterations)),
        us_per_solve=seconds / len(targets) * 1e6,
        targets=len(targets),
        note=note,
    )


def _solver(setup: Setup, solver: str) -> tuple[Solver, dict[str, Any]]:
    """The function and the options of ``solver`` (fabrik, ccd, dls, or two_bone on a
    3-joint setup) under the comparison's rules."""
    if solver == "two_bone":
        if setup.joints != 3:
            raise ValidationError(f"solver: two_bone needs a 3-joint chain, got {setup.joints}")
        return two_bone, {"tolerance": setup.tolerance}
    if solver not in _SOLVERS:
        raise ValidationError(f"solver: expected one of {', '.join(SOLVERS)}, got {solver!r}")
    return _SOLVERS[solver], {"tolerance": setup.tolerance, "max_iterations": MAX_ITERATIONS}


def run_solver(setup: Setup, solver: str, *, repeats: int = 3) -> Row:
    """Time armatura's ``solver`` (fabrik, ccd, dls; two_bone on a 3-joint setup) on every
    target in one batched call."""
    fn, options = _solver(setup, solver)
    runs = _check_count(repeats, "repeats", 1)
    targets = setup.targets
    pose = setup.skeleton.rest.broadcast_to((len(targets),))
    warm = min(len(targets), _WARMUP)
    fn(setup.skeleton, pose[:warm], setup.chain, targets[:warm], **options)
    best = np.inf
    result: IKResult | None = None
    for _ in range(runs):
        start = time.perf_counter()
        result = fn(setup.skeleton, pose, setup.chain, targets, **options)
        best = min(best, time.perf_counter() - start)
    assert result is not None  # runs >= 1
    return _row(solver, setup, result.rotations_local, targets, result.iterations, best)


def latency(setup: Setup, solver: str, *, calls: int = 200, rounds: int = 5) -> float:
    """Microseconds of one call of ``solver`` for one target (a batch of one: the rest pose,
    ``targets[k]`` as a ``(3,)`` array), called as a user would, with the solver's defaults
    (the same tolerance and iteration cap as the batched rows): the median of ``calls``
    calls cycling through the targets, the lowest of ``rounds`` such medians (after a few
    warm-up calls), so that other work on a shared machine weighs less."""
    fn, _ = _solver(setup, solver)
    count = _check_count(calls, "calls", 1)
    skeleton, rest, chain = setup.skeleton, setup.skeleton.rest, setup.chain
    targets = [np.array(t) for t in setup.targets[: min(len(setup.targets), count)]]
    for t in targets[:_WARMUP]:
        fn(skeleton, rest, chain, t)
    best = np.inf
    times = np.empty(count)
    for _ in range(_check_count(rounds, "rounds", 1)):
        for k in range(count):
            t = targets[k % len(targets)]
            start = time.perf_counter()
            fn(skeleton, rest, chain, t)
            times[k] = time.perf_counter() - start
        best = min(best, float(np.median(times)))
    return best * 1e6


def ikpy_available() -> bool:
    """Whether ikpy can be imported (without importing it)."""
    return importlib.util.find_spec("ikpy") is not None


def ikpy_chain(setup: Setup) -> Any:
    """The equivalent ikpy chain: origin link, three revolute links (x, y, z) per solved
    joint, a fixed tip link."""
    try:
        from ikpy.chain import Chain
        from ikpy.link import OriginLink, URDFLink
    except ImportError:
        raise UnsupportedError(
            f"the ikpy comparison needs ikpy: {_INSTALL} (or pass --no-ikpy)"
        ) from None
    offsets = setup.skeleton.rest.translation
    links: list[Any] = [OriginLink()]
    for j in range(setup.joints - 1):
        for a, axis in enumerate(np.eye(3)):
            links.append(
                URDFLink(
                    f"{setup.skeleton.names[j]}_{'xyz'[a]}",
                    origin_translation=offsets[j] if a == 0 else np.zeros(3),
                    origin_orientation=np.zeros(3),
                    rotation=axis,
                )
            )
    links.append(
        URDFLink(
            setup.skeleton.names[-1],
            origin_translation=offsets[-1],
            origin_orientation=np.zeros(3),
            joint_type="fixed",
        )
    )
    mask = [False] + [True] * (3 * (setup.joints - 1)) + [False]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return Chain(links, active_links_mask=mask, name="armatura-bench")


def ikpy_rotations(angles: Float) -> Float:
    """ikpy joint values ``(N, 1 + 3 (J - 1) + 1)`` to local rotations ``(N, J - 1, 4)``."""
    a = np.asarray(angles, dtype=np.float64)[:, 1:-1]
    return euler.from_euler(a.reshape(len(a), -1, 3), "xyz")


def _can_stop_early() -> bool:
    """Whether scipy's least_squares takes a callback (scipy >= 1.16) and ikpy forwards one
    (its ``optimizer_kwargs``)."""
    import scipy.optimize
    from ikpy.inverse_kinematics import inverse_kinematic_optimization

    ikpy_options = inspect.signature(inverse_kinematic_optimization).parameters
    scipy_options = inspect.signature(scipy.optimize.least_squares).parameters
    return "callback" in scipy_options and "optimizer_kwargs" in ikpy_options


def run_ikpy(setup: Setup, *, count: int = 100) -> Row:
    """Time ikpy on the first ``count`` targets, one ``inverse_kinematics`` call each."""
    n = min(_check_count(count, "ikpy targets", 1), len(setup.targets))
    chain = ikpy_chain(setup)
    targets = setup.targets[:n]
    tolerance = setup.tolerance
    initial = np.zeros(len(chain.links))
    iterations = np.zeros(n)
    stop_early = _can_stop_early()
    current = [0]

    def callback(intermediate_result: Any) -> None:
        iterations[current[0]] += 1
        if np.sqrt(2.0 * float(intermediate_result.cost)) <= tolerance:
            raise StopIteration

    options: dict[str, Any] = {"optimizer_kwargs": {"callback": callback}} if stop_early else {}
    solutions = np.empty((n, len(chain.links)))
    per_call = np.empty(n)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        chain.inverse_kinematics(targets[0], initial_position=initial)  # warm-up
        for k in range(n):
            current[0] = k
            start = time.perf_counter()
            solutions[k] = chain.inverse_kinematics(targets[k], initial_position=initial, **options)
            per_call[k] = time.perf_counter() - start
        seconds = float(per_call.sum())
    from ikpy import __version__ as ikpy_version

    parts = [
        f"ikpy {ikpy_version}: {3 * (setup.joints - 1)} revolute links (x, y, z per ball joint)",
        "least_squares stopped at the tolerance"
        if stop_early
        else "least_squares with its own stopping rule (no callback: scipy < 1.16 or old ikpy)",
    ]
    if n < len(setup.targets):
        parts.append(f"one target per call: timed on the first {n} of {len(setup.targets)}")
    row = _row(
        "ikpy",
        setup,
        ikpy_rotations(solutions),
        targets,
        iterations if stop_early else None,
        seconds,
        "; ".join(parts),
    )
    return replace(row, us_per_call=float(np.median(per_call)) * 1e6)


def compare(
    joints: int = 10,
    targets: int = 1000,
    seed: int = 0,
    *,
    ikpy: bool | None = None,
    ikpy_targets: int = 100,
    repeats: int = 3,
    solvers: tuple[str, ...] = SOLVERS,
    progress: Callable[[str], None] | None = None,
) -> Comparison:
    """Run ``solvers`` and ikpy on one :func:`setup`.

    ``ikpy=None`` runs the ikpy row when ikpy is installed and leaves it out otherwise;
    ``True`` requires it (:class:`~armatura.errors.UnsupportedError` naming the install
    command when it is missing); ``False`` leaves it out.
    """
    problem = setup(joints, targets, seed)
    rows = []
    for name in solvers:
        if progress is not None:
            progress(name)
        rows.append(run_solver(problem, name, repeats=repeats))
    if ikpy or (ikpy is None and ikpy_available()):
        if progress is not None:
            progress("ikpy")
        rows.append(run_ikpy(problem, count=ikpy_targets))
    return Comparison(problem, tuple(rows))
