"""The physics, written once: scalar kinematics, controller and distances in numba.

Both simulators reach the transcendental functions only through this module:
the compiled engine calls these functions inside its loop, and the array functions
of :mod:`mrtm.reference_impl.world` (the model-driven simulator's) run them over
arrays.  ``math.atan2``, ``math.sin`` and ``math.cos`` compile to the C library's
scalar functions here, whatever vector kernels numpy would pick on this CPU
(numpy's own AVX-512 ``arctan2`` differs from the C library's by an ulp on about
8% of inputs, which once made the two simulators disagree).  Intel SVML is
switched off before numba loads (``reference_impl/__init__.py``) so that no loop is
vectorised into another maths library.

Operation order follows the Robotarium simulator (``rps``) as the authors ran it:
``x + dt*cos(theta)*v`` is ``(dt*cos(theta))*v``, gains multiply left to right, so
the bits are the ones :mod:`~mrtm.reference_impl.world` documents.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

#: Simulator time step in seconds.
TIME_STEP = 0.033
_WHEEL_RADIUS = 0.016
_ROBOT_DIAMETER = 0.11
#: Linear speed limit of ``Robotarium.set_velocities`` (m/s).
MAX_LINEAR_VELOCITY = 0.2
#: Angular speed limit, in the simulator's own evaluation order (a reordered
#: product can differ in the last bit).
MAX_ANGULAR_VELOCITY = 2 * (_WHEEL_RADIUS / _ROBOT_DIAMETER) * (MAX_LINEAR_VELOCITY / _WHEEL_RADIUS)
#: Gains of ``create_clf_unicycle_position_controller()`` (its defaults).
LINEAR_GAIN = 0.8
ANGULAR_GAIN = 3.0


@njit(cache=True)
def wrap(theta):  # type: ignore[no-untyped-def]
    """A heading wrapped into (-pi, pi] as the simulator does: atan2(sin, cos)."""
    return math.atan2(math.sin(theta), math.cos(theta))


@njit(cache=True)
def distance(x, y, px, py):  # type: ignore[no-untyped-def]
    """Euclidean distance, ``sqrt(dx*dx + dy*dy)`` (bit-equal to the authors' norms)."""
    dx = x - px
    dy = y - py
    return math.sqrt(dx * dx + dy * dy)


@njit(cache=True)
def clf(x, y, theta, tx, ty, linear_gain, angular_gain):  # type: ignore[no-untyped-def]
    """Robotarium's CLF unicycle position controller (unclipped): ``(v, omega)``."""
    ex = tx - x
    ey = ty - y
    bearing = math.atan2(ey, ex)
    d = math.sqrt(ex * ex + ey * ey)
    err = bearing - theta
    return linear_gain * d * math.cos(err), angular_gain * d * math.sin(err)


@njit(cache=True)
def clip(value, limit):  # type: ignore[no-untyped-def]
    """``set_velocities`` thresholding: above the limit in magnitude, the signed limit."""
    if abs(value) > limit:
        return limit * np.sign(value)
    return value


@njit(cache=True)
def unicycle(x, y, theta, v, omega, dt):  # type: ignore[no-untyped-def]
    """One forward-Euler step of ``Robotarium.step``; the heading is then wrapped."""
    return (
        x + dt * math.cos(theta) * v,
        y + dt * math.sin(theta) * v,
        wrap(theta + dt * omega),
    )


@njit(cache=True)
def drive(poses, tx, ty):  # type: ignore[no-untyped-def]
    """Move every robot one step toward its target, in place (poses ``(3, N)``)."""
    for i in range(poses.shape[1]):
        x, y, th = poses[0, i], poses[1, i], poses[2, i]
        v, w = clf(x, y, th, tx[i], ty[i], LINEAR_GAIN, ANGULAR_GAIN)
        v = clip(v, MAX_LINEAR_VELOCITY)
        w = clip(w, MAX_ANGULAR_VELOCITY)
        poses[0, i], poses[1, i], poses[2, i] = unicycle(x, y, th, v, w, TIME_STEP)


@njit(cache=True)
def travelled(prev_x, prev_y, poses, out):  # type: ignore[no-untyped-def]
    """Each robot's step length into ``out``; returns their sum, added in id order."""
    total = 0.0
    for i in range(poses.shape[1]):
        out[i] = distance(poses[0, i], poses[1, i], prev_x[i], prev_y[i])
        total += out[i]
    return total


# ------------------------------------------------------------ array kernels
# World's array functions flatten any leading batch axes to rows and call these.


@njit(cache=True)
def clf_rows(poses, targets, linear_gain, angular_gain):  # type: ignore[no-untyped-def]
    rows, n = poses.shape[0], poses.shape[2]
    out = np.empty((rows, 2, n))
    for b in range(rows):
        for i in range(n):
            v, w = clf(
                poses[b, 0, i],
                poses[b, 1, i],
                poses[b, 2, i],
                targets[b, 0, i],
                targets[b, 1, i],
                linear_gain,
                angular_gain,
            )
            out[b, 0, i] = v
            out[b, 1, i] = w
    return out


@njit(cache=True)
def clip_rows(dxu, max_linear, max_angular):  # type: ignore[no-untyped-def]
    rows, n = dxu.shape[0], dxu.shape[2]
    out = np.empty((rows, 2, n))
    for b in range(rows):
        for i in range(n):
            out[b, 0, i] = clip(dxu[b, 0, i], max_linear)
            out[b, 1, i] = clip(dxu[b, 1, i], max_angular)
    return out


@njit(cache=True)
def unicycle_rows(poses, dxu, dt):  # type: ignore[no-untyped-def]
    rows, n = poses.shape[0], poses.shape[2]
    out = np.empty((rows, 3, n))
    for b in range(rows):
        for i in range(n):
            x, y, th = unicycle(
                poses[b, 0, i], poses[b, 1, i], poses[b, 2, i], dxu[b, 0, i], dxu[b, 1, i], dt
            )
            out[b, 0, i] = x
            out[b, 1, i] = y
            out[b, 2, i] = th
    return out


@njit(cache=True)
def wrap_flat(theta):  # type: ignore[no-untyped-def]
    out = np.empty(theta.shape[0])
    for k in range(theta.shape[0]):
        out[k] = wrap(theta[k])
    return out


@njit(cache=True)
def distance_rows(positions, targets):  # type: ignore[no-untyped-def]
    rows, n = positions.shape[0], positions.shape[2]
    out = np.empty((rows, n))
    for b in range(rows):
        for i in range(n):
            out[b, i] = distance(
                positions[b, 0, i], positions[b, 1, i], targets[b, 0, i], targets[b, 1, i]
            )
    return out
