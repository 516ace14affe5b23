"""Physics of the authors' Robotarium world: poses, controller, dynamics, links, layout.

This module holds no protocol logic.  It reproduces, bit for bit, the numerics of the
Robotarium python simulator (``rps`` at commit 019e21a, barrier certificates off) as the
authors of "Message Expiration-Based Distributed Multi-Robot Task Management" (Gui, Latif,
Parasuraman, SWARM 2022) used it, so that a run driven by the model can be compared with
the authors' own run iteration for iteration.

Every array function accepts an optional leading batch axis of independent trials:
poses are ``(3, N)`` or ``(B, 3, N)``, planar positions and velocity commands ``(2, N)`` or
``(B, 2, N)``.  Only element-wise IEEE operations are used (no reductions whose summation
order could depend on the shape), so a trial stepped inside a batch gives exactly the same
bits as the same trial stepped alone.

Examples
--------
>>> poses = initial_poses(5, seed=101)
>>> poses.shape
(3, 5)
>>> targets = np.zeros((2, 5))
>>> dxu = clip_velocities(clf_controller(poses, targets))
>>> bool(np.all(np.abs(dxu[0]) <= MAX_LINEAR_VELOCITY))
True
>>> unicycle_step(poses, dxu).shape
(3, 5)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from . import physics

__all__ = [
    "ARENA_X",
    "ARENA_Y",
    "TIME_STEP",
    "MAX_LINEAR_VELOCITY",
    "MAX_ANGULAR_VELOCITY",
    "LINEAR_GAIN",
    "ANGULAR_GAIN",
    "ARRIVAL_RADIUS",
    "Layout",
    "initial_poses",
    "wrap_angles",
    "clf_controller",
    "clip_velocities",
    "unicycle_step",
    "zero_velocity_step",
    "distance_to",
    "arrived",
    "step_lengths",
    "distances",
]

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]
Point = tuple[float, float]

#: Arena bounds in metres (Robotarium ``boundaries = [-1.6, -1, 3.2, 2]``).
ARENA_X: tuple[float, float] = (-1.6, 1.6)
ARENA_Y: tuple[float, float] = (-1.0, 1.0)

#: Simulator time step, speed limits and controller gains live with the physics.
TIME_STEP: float = physics.TIME_STEP
MAX_LINEAR_VELOCITY: float = physics.MAX_LINEAR_VELOCITY
MAX_ANGULAR_VELOCITY: float = physics.MAX_ANGULAR_VELOCITY
LINEAR_GAIN: float = physics.LINEAR_GAIN
ANGULAR_GAIN: float = physics.ANGULAR_GAIN

#: A robot has arrived when its distance to the goal is strictly below this (metres).
ARRIVAL_RADIUS: float = 0.1

_AUTHORS_TREASURES: tuple[Point, ...] = (
    (0.0, 0.0),
    (0.0, 0.8),
    (0.0, -0.8),
    (0.8, 0.0),
    (-0.8, 0.0),
)
_AUTHORS_CHARGERS: tuple[Point, ...] = ((-1.3, 0.8), (1.3, 0.8))
_AUTHORS_COLLECTION: Point = (-0.5, -0.7)


@dataclass(frozen=True)
class Layout:
    """Fixed locations of the foraging world.

    Parameters
    ----------
    treasures : tuple of (x, y)
        Treasure locations; their order is the treasure id order.
    chargers : tuple of (x, y)
        Recharging stations; their order is the charger id order.
    collection : (x, y)
        The single collection (drop-off) point.
    arrival : float
        Arrival radius: a robot is at a location when its distance is strictly below it.

    Examples
    --------
    >>> Layout.authors(2).treasures
    ((0.0, 0.0), (0.0, 0.8))
    >>> Layout.authors(6)
    Traceback (most recent call last):
    ...
    ValueError: n_treasures must be 1..5, got 6
    """

    treasures: tuple[Point, ...]
    chargers: tuple[Point, ...]
    collection: Point
    arrival: float = ARRIVAL_RADIUS

    def __post_init__(self) -> None:
        if not self.treasures:
            raise ValueError("a layout needs at least one treasure")
        if not self.chargers:
            raise ValueError("a layout needs at least one charger")
        if not self.arrival > 0:
            raise ValueError(f"arrival radius must be positive, got {self.arrival}")

    @classmethod
    def authors(cls, n_treasures: int) -> Layout:
        """The authors' layout with the first ``n_treasures`` treasure locations.

        Parameters
        ----------
        n_treasures : int
            Number of treasures T, 1..5 (the paper uses 5 and 2).

        Raises
        ------
        ValueError
            If ``n_treasures`` is not an integer in 1..5.
        """
        # bool is an int subclass; True treasures is a caller bug, not T=1.
        if (
            isinstance(n_treasures, bool)
            or not isinstance(n_treasures, (int, np.integer))
            or not 1 <= n_treasures <= len(_AUTHORS_TREASURES)
        ):
            raise ValueError(
                f"n_treasures must be 1..{len(_AUTHORS_TREASURES)}, got {n_treasures!r}"
            )
        return cls(
            treasures=_AUTHORS_TREASURES[: int(n_treasures)],
            chargers=_AUTHORS_CHARGERS,
            collection=_AUTHORS_COLLECTION,
        )


def initial_poses(
    n: int, seed: int, spacing: float = 0.2, width: float = 2.5, height: float = 1.5
) -> FloatArray:
    """Robotarium's ``generate_initial_conditions`` driven by ``RandomState(seed)``.

    Robots sit on distinct cells of a ``spacing`` grid over a ``width`` x ``height``
    area centred on the origin, with uniformly random headings in [-pi, pi).

    Parameters
    ----------
    n : int
        Number of robots.
    seed : int
        Seed of the ``numpy.random.RandomState`` the simulator draws from.
    spacing, width, height : float
        The Robotarium's arguments (its defaults are 0.2, 2.5, 1.5).

    Returns
    -------
    ndarray, shape (3, n)
        Rows x, y, heading.

    Raises
    ------
    ValueError
        If the grid has no room for ``n`` robots (the simulator asks for strictly
        more cells than robots).

    Examples
    --------
    >>> initial_poses(2, seed=0)[:2]
    array([[-0.45, -0.25],
           [-0.15,  0.45]])
    """
    if n <= 0:
        raise ValueError(f"n must be positive, got {n}")
    x_range = int(np.floor(width / spacing))
    y_range = int(np.floor(height / spacing))
    if not x_range * y_range > n:
        raise ValueError(f"cannot place {n} robots on a {x_range}x{y_range} grid")
    rng = np.random.RandomState(seed)
    # Cell 0 is never drawn: the simulator shifts its choice by one.
    choices = rng.choice(x_range * y_range, n, replace=False) + 1
    poses = np.zeros((3, n))
    # One rand() per robot, interleaved in this loop: the draw order fixes the headings.
    for i, c in enumerate(choices):
        gx, gy = divmod(c, y_range)
        poses[0, i] = gx * spacing - width / 2
        poses[1, i] = gy * spacing - height / 2
        poses[2, i] = rng.rand() * 2 * np.pi - np.pi
    return poses


def wrap_angles(theta: FloatArray) -> FloatArray:
    """Wrap headings into (-pi, pi] the way the simulator does, via ``arctan2(sin, cos)``.

    The result is not always bit-equal to the input even when it is already in range
    (about 4% of uniform headings move by an ulp), which is why the authors' extra
    zero-velocity step matters.

    Examples
    --------
    >>> bool(np.isclose(wrap_angles(np.array([3 * np.pi / 2]))[0], -np.pi / 2))
    True
    """
    theta = np.asarray(theta, dtype=np.float64)
    flat = np.ascontiguousarray(theta).reshape(-1)
    return physics.wrap_flat(flat).reshape(theta.shape)  # type: ignore[no-any-return]


def clf_controller(
    poses: FloatArray,
    targets: FloatArray,
    linear_gain: float = LINEAR_GAIN,
    angular_gain: float = ANGULAR_GAIN,
) -> FloatArray:
    """Robotarium's CLF unicycle position controller (unclipped).

    Parameters
    ----------
    poses : ndarray, shape (..., 3, N)
        Current poses.
    targets : ndarray, shape (..., 2, N)
        Goal positions; a robot without a goal takes its own position, which yields
        a zero command.

    Returns
    -------
    ndarray, shape (..., 2, N)
        Rows: linear velocity v and angular velocity omega.

    Examples
    --------
    >>> p = np.array([[0.0], [0.0], [0.0]])
    >>> clf_controller(p, np.array([[1.0], [0.0]]))
    array([[0.8],
           [0. ]])
    """
    poses = np.asarray(poses, dtype=np.float64)
    targets = np.asarray(targets, dtype=np.float64)
    lead = np.broadcast_shapes(poses.shape[:-2], targets.shape[:-2])
    n = poses.shape[-1]
    p = _rows(np.broadcast_to(poses, lead + (3, n)))
    t = _rows(np.broadcast_to(targets, lead + (2, n)))
    out = physics.clf_rows(p, t, float(linear_gain), float(angular_gain))
    return out.reshape(lead + (2, n))  # type: ignore[no-any-return]


def _rows(a: FloatArray) -> FloatArray:
    """A contiguous ``(rows, k, N)`` copy of an array with any leading batch axes."""
    return np.ascontiguousarray(a, dtype=np.float64).reshape((-1,) + a.shape[-2:])


def clip_velocities(
    dxu: FloatArray,
    max_linear: float = MAX_LINEAR_VELOCITY,
    max_angular: float = MAX_ANGULAR_VELOCITY,
) -> FloatArray:
    """``Robotarium.set_velocities`` thresholding, returning a new array.

    Each component whose magnitude is strictly above its limit is replaced by the
    limit with the component's sign; others pass unchanged (NaN passes too).

    Examples
    --------
    >>> clip_velocities(np.array([[0.5, -0.1], [-9.0, 1.0]]))
    array([[ 0.2       , -0.1       ],
           [-3.63636364,  1.        ]])
    """
    dxu = np.asarray(dxu, dtype=np.float64)
    out = physics.clip_rows(_rows(dxu), float(max_linear), float(max_angular))
    return out.reshape(dxu.shape)  # type: ignore[no-any-return]


def unicycle_step(poses: FloatArray, dxu: FloatArray, dt: float = TIME_STEP) -> FloatArray:
    """One forward-Euler step of ``Robotarium.step`` (velocities already clipped).

    Position uses the heading before the step; the heading is then advanced and
    wrapped.  Products are formed as the simulator writes them,
    ``x + dt*cos(theta)*v`` i.e. ``(dt*cos(theta))*v``; ``dt*v*cos(theta)`` rounds
    differently.

    Parameters
    ----------
    poses : ndarray, shape (..., 3, N)
    dxu : ndarray, shape (..., 2, N)
        Clipped commands (see :func:`clip_velocities`).
    dt : float
        Time step.

    Returns
    -------
    ndarray, shape (..., 3, N)
        New poses (the input is not modified).

    Examples
    --------
    >>> unicycle_step(np.array([[0.0], [0.0], [0.0]]), np.array([[0.2], [0.0]]))[:, 0]
    array([0.0066, 0.    , 0.    ])
    """
    poses = np.asarray(poses, dtype=np.float64)
    dxu = np.asarray(dxu, dtype=np.float64)
    n = poses.shape[-1]
    lead = np.broadcast_shapes(poses.shape[:-2], dxu.shape[:-2])
    p = _rows(np.broadcast_to(poses, lead + (3, n)))
    d = _rows(np.broadcast_to(dxu, lead + (2, n)))
    return physics.unicycle_rows(p, d, float(dt)).reshape(lead + (3, n))  # type: ignore[no-any-return]


def zero_velocity_step(poses: FloatArray, dt: float = TIME_STEP) -> FloatArray:
    """The authors' ``robotarium.step()`` before their first iteration.

    With zero commands positions are unchanged and only the headings pass once through
    the ``arctan2`` wrap; callers must do it to match the authors' run bit for bit.
    """
    poses = np.asarray(poses, dtype=np.float64)
    return unicycle_step(poses, np.zeros(poses.shape[:-2] + (2, poses.shape[-1])), dt)


def distance_to(positions: FloatArray, targets: FloatArray) -> FloatArray:
    """Per-robot Euclidean distance from ``positions`` to ``targets``, shape (..., N).

    Bit-equal to the authors' ``np.linalg.norm(x[:2, i] - target)`` of a 1-D vector,
    which goes through ``dot``: on the machines checked, a two-element ``ddot`` is
    ``a*a + b*b`` without a fused multiply-add.

    Examples
    --------
    >>> distance_to(np.array([[0.0], [0.0]]), np.array([[3.0], [4.0]]))
    array([5.])
    """
    positions = np.asarray(positions, dtype=np.float64)
    targets = np.asarray(targets, dtype=np.float64)
    n = positions.shape[-1]
    lead = np.broadcast_shapes(positions.shape[:-2], targets.shape[:-2])
    p = _rows(np.broadcast_to(positions[..., :2, :], lead + (2, n)))
    t = _rows(np.broadcast_to(targets[..., :2, :], lead + (2, n)))
    return physics.distance_rows(p, t).reshape(lead + (n,))  # type: ignore[no-any-return]


def arrived(
    positions: FloatArray, targets: FloatArray, arrival: float = ARRIVAL_RADIUS
) -> BoolArray:
    """Whether each robot is strictly within ``arrival`` of its target, shape (..., N).

    Examples
    --------
    >>> arrived(np.array([[0.0, 0.0]]).T, np.array([[0.1, 0.0]]).T)
    array([False])
    """
    return distance_to(positions, targets) < arrival


def step_lengths(previous: FloatArray, current: FloatArray) -> FloatArray:
    """Distance each robot moved between two position arrays, shape (..., N).

    Same bits as the authors' ``np.linalg.norm(x[:2] - prev_x[:2], axis=0)``.
    """
    return distance_to(current, previous)


def distances(positions: FloatArray) -> FloatArray:
    """Pairwise robot distances, shape (..., N, N), symmetric with a zero diagonal.

    Bit-equal to ``scipy.spatial.distance.cdist(p.T, p.T)``, which the authors use.

    Examples
    --------
    >>> distances(np.array([[0.0, 3.0], [0.0, 4.0]]))
    array([[0., 5.],
           [5., 0.]])
    """
    positions = np.asarray(positions, dtype=np.float64)
    x = positions[..., 0, :]
    y = positions[..., 1, :]
    dx = x[..., :, None] - x[..., None, :]
    dy = y[..., :, None] - y[..., None, :]
    return np.sqrt(dx * dx + dy * dy)
