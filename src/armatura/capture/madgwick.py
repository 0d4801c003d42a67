"""Madgwick's filter (Madgwick, Harrison and Vaidyanathan 2011) as the ``ahrs`` package
implements it, on armatura's IMU readings: the peer :func:`armatura.capture.fusion.fuse` is
compared with (``tests/capture/test_imu_sim.py``, ``bench/imu.py``). The only import of
``ahrs`` (the ``test`` extra), inside :func:`madgwick`."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from armatura._checks import Float, as_float, positive
from armatura.capture.imu import ImuReadings
from armatura.errors import ValidationError
from armatura.math import quat

__all__ = ["madgwick"]

#: ahrs's earth frame (x north, y west, z up) in armatura's world (north -Z, west -X, up +Y).
_NWU_TO_WORLD = np.array([-0.5, 0.5, 0.5, 0.5])


def madgwick(
    readings: ImuReadings, *, gain: float | None = None, initial: ArrayLike | None = None
) -> Float:
    """Orientations ``(..., T, 4)`` from Madgwick's filter (Madgwick, Harrison and Vaidyanathan
    2011) as the ``ahrs`` package implements it (``ahrs.filters.Madgwick``, MARG form), on
    the same ``readings``, turned from ahrs's north-west-up earth frame into armatura's world.
    ``gain`` is its beta (default: ahrs's, 0.041); ``initial (..., 4)`` its first orientation
    (default: ahrs's own, from the first accelerometer and magnetometer sample). Needs
    ``ahrs`` (the ``test`` extra); each headset runs ahrs's own per-sample Python loop at the
    mean sample rate."""
    if not isinstance(readings, ImuReadings):
        raise ValidationError(f"readings: expected ImuReadings, got {type(readings).__name__}")
    from ahrs.filters import Madgwick

    options = {} if gain is None else {"gain": positive(gain, "gain")}
    batch = readings.gyro.shape[:-2]
    gyro = readings.gyro.reshape(-1, readings.times.size, 3)
    accel = readings.accel.reshape(gyro.shape)
    magnet = readings.magnet.reshape(gyro.shape)
    starts = None
    if initial is not None:
        start = quat.normalize(as_float(initial, "initial", (4,)))
        start = quat.multiply(quat.conjugate(_NWU_TO_WORLD), np.broadcast_to(start, (*batch, 4)))
        starts = start.reshape(-1, 4)[:, [3, 0, 1, 2]]  # ahrs is w-first
    out = np.empty((gyro.shape[0], readings.times.size, 4))
    for n in range(gyro.shape[0]):  # one headset at a time: ahrs takes (T, 3) arrays
        if starts is None:
            run = Madgwick(
                gyr=gyro[n], acc=accel[n], mag=magnet[n], frequency=readings.rate, **options
            )
            found = np.asarray(run.Q)
        else:  # ahrs 0.4.0 ignores q0 with a magnetometer: run its own update from ours
            run = Madgwick(frequency=readings.rate, **options)
            found = np.empty((readings.times.size, 4))
            found[0] = starts[n]
            for k in range(1, readings.times.size):
                found[k] = run.updateMARG(found[k - 1], gyro[n, k], accel[n, k], magnet[n, k])
        out[n] = quat.multiply(_NWU_TO_WORLD, found[:, [1, 2, 3, 0]])
    return quat.normalize(out.reshape((*batch, readings.times.size, 4)))
