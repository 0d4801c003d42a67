"""Inverse kinematics with biomechanical joint limits.

Solvers (two-bone, CCD, FABRIK, Jacobian damped least squares, aim) take a skeleton, a pose
(the initial guess, any batch shape), the joints to solve and the targets, and return an
:class:`~armatura.ik.result.IKResult`; they never mutate their inputs. Limits are data
(:mod:`armatura.ik.limits`) projected by one vectorized function that every solver calls.
"""

from armatura.ik.result import IKResult

__all__ = ["IKResult"]
