"""Gait parameters: :class:`GaitParams` (what the caller sets) and :class:`ResolvedGait`."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from armatura.errors import ValidationError

__all__ = ["RUN_SPEED", "GaitParams", "ResolvedGait"]

RUN_SPEED = 2.2
"""Speeds above this (m/s) run: duty factor below 0.5, so the cycle has flight phases."""
_G = 9.81


@dataclass(frozen=True, slots=True)
class GaitParams:
    """Gait parameters; ``None`` means "derived from speed and leg length".

    ``speed`` m/s; ``stride_length`` m per full cycle (two steps), by default Alexander's
    Froude rule ``2.3 L (v^2 / g L)^0.3``; ``cadence`` steps/s (``2 speed / stride``);
    ``step_height`` m: the swing foot's extra lift at mid-swing, on top of ``swing_clearance``
    m, the height the lowest point of the swing foot (toe, then heel) keeps through the swing;
    ``heel_strike_angle`` rad: the foot's toe-up pitch as the heel lands; ``toe_off_angle``
    rad: its heel-up pitch as the toe leaves; ``arm_swing`` rad (amplitude at the shoulder);
    ``torso_lean`` rad forward; ``bounce`` m (vertical hip amplitude); ``sway`` m (lateral);
    ``head_flexion`` rad (head forward / down); ``shoulder_raise`` rad; ``in_place`` removes
    the forward root motion.
    """

    speed: float = 1.4
    stride_length: float | None = None
    cadence: float | None = None
    step_height: float | None = None
    swing_clearance: float | None = None
    heel_strike_angle: float | None = None
    toe_off_angle: float | None = None
    arm_swing: float = 0.35
    torso_lean: float | None = None
    bounce: float | None = None
    sway: float | None = None
    head_flexion: float = 0.0
    shoulder_raise: float = 0.0
    in_place: bool = False

    def __post_init__(self) -> None:
        if not np.isfinite(self.speed) or self.speed <= 0.0:
            raise ValidationError(f"speed: expected a positive number, got {self.speed}")
        for name in ("stride_length", "cadence"):
            v = getattr(self, name)
            if v is not None and (not np.isfinite(v) or v <= 0.0):
                raise ValidationError(f"{name}: expected a positive number, got {v}")
        for name in ("step_height", "swing_clearance"):
            v = getattr(self, name)
            if v is not None and (not np.isfinite(v) or v < 0.0):
                raise ValidationError(f"{name}: expected a number >= 0, got {v}")
        for name in ("heel_strike_angle", "toe_off_angle"):
            v = getattr(self, name)
            if v is not None and (not np.isfinite(v) or not 0.0 <= v <= 1.2):
                raise ValidationError(f"{name}: expected an angle in [0, 1.2] rad, got {v}")
        if self.stride_length is not None and self.cadence is not None:
            implied = 2.0 * self.speed / self.stride_length
            if abs(implied - self.cadence) > 1e-6 * self.cadence:
                raise ValidationError(
                    f"cadence: {self.cadence} steps/s disagrees with speed / stride "
                    f"({implied:.4g} steps/s); give one of stride_length and cadence"
                )

    @property
    def running(self) -> bool:
        return self.speed > RUN_SPEED

    def resolve(self, leg_length: float) -> ResolvedGait:
        """Every parameter as a number, for a leg (hip to ground) of ``leg_length`` m."""
        v, leg = float(self.speed), float(leg_length)
        if self.stride_length is not None:
            stride = float(self.stride_length)
        elif self.cadence is not None:
            stride = 2.0 * v / float(self.cadence)
        else:
            stride = 2.3 * leg * (v * v / (_G * leg)) ** 0.3
        if self.running:
            duty = float(np.clip(0.45 - 0.03 * (v - RUN_SPEED), 0.3, 0.45))
        else:
            duty = float(np.clip(0.67 - 0.05 * v, 0.55, 0.65))
        run = self.running

        def pick(value: float | None, default: float) -> float:
            return default if value is None else float(value)

        return ResolvedGait(
            speed=v,
            stride_length=stride,
            cadence=2.0 * v / stride,
            duty_factor=duty,
            step_height=pick(self.step_height, (0.06 if run else 0.03) * leg),
            swing_clearance=pick(self.swing_clearance, (0.07 if run else 0.05) * leg),
            heel_strike_angle=pick(self.heel_strike_angle, 0.15 if run else 0.3 + 0.03 * v),
            toe_off_angle=pick(self.toe_off_angle, 0.5 if run else 0.5 + 0.1 * v),
            arm_swing=float(self.arm_swing) * (1.3 if run else 1.0),
            torso_lean=pick(self.torso_lean, 0.03 + 0.04 * v),
            bounce=pick(self.bounce, (0.05 if run else 0.022) * leg),
            sway=pick(self.sway, (0.01 if run else 0.025) * leg),
            head_flexion=float(self.head_flexion),
            shoulder_raise=float(self.shoulder_raise),
            running=run,
        )


@dataclass(frozen=True, slots=True)
class ResolvedGait:
    """:class:`GaitParams` with every value derived (see :meth:`GaitParams.resolve`)."""

    speed: float
    stride_length: float
    cadence: float
    duty_factor: float
    step_height: float
    swing_clearance: float
    heel_strike_angle: float
    toe_off_angle: float
    arm_swing: float
    torso_lean: float
    bounce: float
    sway: float
    head_flexion: float
    shoulder_raise: float
    running: bool

    @property
    def period(self) -> float:
        """Seconds per full cycle (two steps)."""
        return self.stride_length / self.speed
