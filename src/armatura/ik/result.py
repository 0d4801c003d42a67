"""What every IK solver returns: :class:`IKResult` (an unreachable target is a result)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from armatura._checks import Float, as_float
from armatura.errors import ValidationError

__all__ = ["IKResult"]


@dataclass(frozen=True, slots=True)
class IKResult:
    """A solved chain (or tree) for a batch of targets.

    - ``rotations_local (..., J, 4)``: local joint rotations (x, y, z, w) of the solved joints,
      in the order the solver was given them;
    - ``positions (..., J + 1, 3)`` for a chain (the joints and the end effector tip) or
      ``(..., J, 3)`` for a tree: model-space positions after the solve;
    - ``reached (...)``: whether every goal is within the solver's tolerance;
    - ``error (...)``: distance from the end effector(s) to the target(s) (the largest, for
      several goals), in the skeleton's length unit;
    - ``iterations (...)``: iterations used (0 for analytic solvers).
    """

    rotations_local: Float
    positions: Float
    reached: NDArray[np.bool_]
    error: Float
    iterations: NDArray[np.int32]

    def __post_init__(self) -> None:
        r = as_float(self.rotations_local, "rotations_local", (4,))
        p = as_float(self.positions, "positions", (3,))
        batch = r.shape[:-2]
        if p.shape[:-2] != batch:
            raise ValidationError(
                f"IKResult: positions batch {p.shape[:-2]} differs from rotations batch {batch}"
            )
        reached = np.asarray(self.reached, dtype=bool)
        error = as_float(self.error, "error")
        iterations = np.asarray(self.iterations, dtype=np.int32)
        for name, arr in (("reached", reached), ("error", error), ("iterations", iterations)):
            if arr.shape != batch:
                raise ValidationError(f"IKResult: {name} has shape {arr.shape}, expected {batch}")
        object.__setattr__(self, "rotations_local", r)
        object.__setattr__(self, "positions", p)
        object.__setattr__(self, "reached", reached)
        object.__setattr__(self, "error", error)
        object.__setattr__(self, "iterations", iterations)

    @property
    def reached_fraction(self) -> float:
        return float(np.mean(self.reached)) if self.reached.size else 1.0
