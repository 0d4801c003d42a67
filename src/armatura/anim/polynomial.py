"""Piecewise polynomials: the fast evaluation path for ``linear`` and ``cubicspline`` tracks.

A track's segments become power-basis coefficients ``(K - 1, degree + 1, C)`` in the local time
``x = t - times[k]`` (``C`` is the flattened value size). Evaluation is one interval search and
one small matrix product per block of query times, ``[1, x, x^2, x^3] @ coefficients[k]``;
blocks of 128 times keep the gathered coefficients in cache, which is what makes this as fast
as scipy's compiled ``PPoly`` on many channels.
"""

from __future__ import annotations

import numpy as np

from armatura._checks import Float

__all__ = ["cubic_coefficients", "evaluate_polynomial", "linear_coefficients"]

BLOCK = 128


def linear_coefficients(times: Float, values: Float) -> Float:
    """``(K - 1, 2, C)`` coefficients of linear interpolation between keys ``values (K, C)``."""
    dt = np.diff(times)[:, None]
    return np.stack([values[:-1], (values[1:] - values[:-1]) / dt], axis=1)


def cubic_coefficients(times: Float, keys: Float) -> Float:
    """``(K - 1, 4, C)`` coefficients of the glTF cubic Hermite spline ``keys (K, 3, C)``
    (in-tangent, value, out-tangent; tangents as time derivatives)."""
    dt = np.diff(times)[:, None]
    p0, p1 = keys[:-1, 1], keys[1:, 1]
    m0, m1 = keys[:-1, 2], keys[1:, 0]
    slope = (p1 - p0) / dt
    return np.stack(
        [p0, m0, (3.0 * slope - 2.0 * m0 - m1) / dt, (m0 + m1 - 2.0 * slope) / (dt * dt)], axis=1
    )


def evaluate_polynomial(coefficients: Float, k: np.ndarray, x: Float) -> Float:
    """Values ``(N, C)`` at segment ``k (N,)`` and local time ``x (N,)``."""
    degree = coefficients.shape[1] - 1
    n = x.size
    powers = np.empty((n, 1, degree + 1))
    powers[:, 0, 0] = 1.0
    for p in range(1, degree + 1):
        powers[:, 0, p] = powers[:, 0, p - 1] * x
    out = np.empty((n, 1, coefficients.shape[2]))
    for start in range(0, n, BLOCK):  # blocks of query times, not a loop per time
        stop = start + BLOCK
        np.matmul(powers[start:stop], coefficients[k[start:stop]], out=out[start:stop])
    return out[:, 0]
