"""Worlds and physics: the authors' Robotarium world, the ``swarm`` preset, world files.

A :class:`World` is data: the arena, the treasures, chargers and collection point, the
arrival radius, how robots are placed at the start and the default sensing range.  It
comes from a preset (:meth:`World.authors`, :meth:`World.swarm`) or from a TOML file a
user writes (:meth:`World.load`); ``docs/worlds.md`` describes both.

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

import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from mrtm.model import ConfigError

from . import physics
from .config import (
    AUTHORS_ROBOTS,
    MAX_CHARGERS,
    MAX_SWARM_ROBOTS,
    MAX_TREASURES,
    WORLD_PRESETS,
    swarm_counts,
)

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
    "Start",
    "World",
    "WorldError",
    "PRESETS",
    "MAX_SWARM_ROBOTS",
    "build_world",
    "closest_pair",
    "initial_poses",
    "scatter_poses",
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


# --- worlds ----------------------------------------------------------------------------

#: The names a world may be given by instead of a file, and the largest swarm a
#: ``swarm`` world is built for (kept in the configuration: its parsers load no numba).
PRESETS: tuple[str, ...] = WORLD_PRESETS
#: How robots may be placed at the start (see :class:`Start`).
PLACEMENTS: tuple[str, ...] = ("robotarium", "scatter", "fixed")

#: Table 2's setting, the density a ``swarm`` world keeps: 5 robots, 5 treasures and 2
#: chargers in the Robotarium's 3.2 m x 2 m arena.
AUTHORS_SENSING_RANGE = 0.5
#: Seed of a swarm world's places: fixed, so that every trial of a world (every seed)
#: has the same treasures, chargers and collection point, as the authors' trials do.
SWARM_SEED = 2022
#: Places of a swarm world sit on distinct nodes of this lattice (metres), at least
#: ``PLACE_MARGIN`` inside the arena: the authors' closest two places are 0.51 m apart.
PLACE_SPACING = 0.5
PLACE_MARGIN = 0.2
#: Starts of a swarm world: the Robotarium grid's spacing.
START_SPACING = 0.2

_WORLD_FIELDS = (
    "name", "arena", "treasures", "chargers", "collection", "arrival", "sensing_range", "start",
)  # fmt: skip
_START_FIELDS = {
    "robotarium": ("placement", "spacing", "width", "height"),
    "scatter": ("placement", "spacing"),
    "fixed": ("placement", "spacing", "poses"),
}


class WorldError(ConfigError):
    """A world that breaks an invariant, or world data of the wrong shape; ``detail`` is
    the message without its source (``world 'x': `` or ``world file my.toml: ``)."""

    def __init__(self, message: str, detail: str) -> None:
        super().__init__(message)
        self.detail = detail


@dataclass(frozen=True)
class Start:
    """How a world places its robots at the start of a run.

    Parameters
    ----------
    placement : {"robotarium", "scatter", "fixed"}
        ``robotarium``: the authors' generator (:func:`initial_poses`), distinct cells of
        a ``spacing`` grid over a ``width`` x ``height`` area centred on the origin.
        ``scatter``: distinct nodes, drawn from the run's seed, of a ``spacing`` lattice
        centred in the arena at least ``spacing`` from its walls
        (:func:`scatter_poses`).  ``fixed``: robot i starts at ``poses[i]``.
    spacing : float
        Metres between grid nodes: no two starts are closer (``fixed`` is checked).
    width, height : float
        The ``robotarium`` area.
    poses : tuple of (x, y, heading)
        The ``fixed`` starts.

    Examples
    --------
    >>> Start("scatter").spacing
    0.2
    """

    placement: str = "scatter"
    spacing: float = START_SPACING
    width: float = 2.5
    height: float = 1.5
    poses: tuple[tuple[float, float, float], ...] = ()

    def to_data(self) -> dict[str, Any]:
        """The fields this placement uses, as TOML- and JSON-ready data."""
        out: dict[str, Any] = {}
        for name in _START_FIELDS.get(self.placement, ("placement",)):
            value = getattr(self, name)
            out[name] = [list(p) for p in value] if name == "poses" else value
        return out


@dataclass(frozen=True)
class World:
    """A foraging world as data; validated on construction.

    Parameters
    ----------
    name : str
        What the world is called in messages and pictures.
    arena_x, arena_y : (low, high)
        Arena bounds in metres; every place and start lies within them.
    treasures, chargers : tuple of (x, y)
        In id order (at most 100 of each: the model's place codes).
    collection : (x, y)
        The single collection point.
    start : Start
        How robots are placed at the start.
    arrival : float
        Arrival radius; no two places are closer than twice it (a robot would be at both).
    sensing_range : float
        The range a run uses when its configuration names none.

    Raises
    ------
    ConfigError
        Naming the first field that breaks an invariant.

    Examples
    --------
    >>> w = World.authors()
    >>> w.arena_x, w.max_robots, len(w.chargers)
    ((-1.6, 1.6), 83, 2)
    >>> World.swarm(5).arena_x == w.arena_x
    True
    >>> World("x", (0.0, 1.0), (0.0, 1.0), ((2.0, 0.5),), ((0.2, 0.2),), (0.8, 0.8))
    Traceback (most recent call last):
    ...
    mrtm.reference_impl.world.WorldError: world 'x': treasures[0] (2, 0.5) is outside the arena (x 0..1, y 0..1)
    """

    name: str
    arena_x: tuple[float, float]
    arena_y: tuple[float, float]
    treasures: tuple[Point, ...]
    chargers: tuple[Point, ...]
    collection: Point
    start: Start = field(default_factory=Start)
    arrival: float = ARRIVAL_RADIUS
    sensing_range: float = AUTHORS_SENSING_RANGE

    def __post_init__(self) -> None:
        problem = _problem(self)
        if problem is not None:
            raise WorldError(f"world {self.name!r}: {problem}", problem)

    @classmethod
    def authors(cls) -> World:
        """The authors' world: Robotarium arena, their five treasures, two chargers, grid starts."""
        return _AUTHORS_WORLD

    @classmethod
    def swarm(cls, n_robots: int) -> World:
        """A world for ``n_robots`` at the density of the authors' Table 2 setting.

        The arena keeps the Robotarium's 1.6 : 1 shape and grows to 6.4/5 m^2 per robot;
        it has one treasure per robot and two chargers per five robots (at least one),
        each at most 100 (the model's place codes), and one collection point.  The
        places are drawn from :data:`SWARM_SEED`, so every trial sees the same world;
        the starts are scattered from the trial's seed.  ``docs/worlds.md`` derives it.

        Examples
        --------
        >>> w = World.swarm(1000)
        >>> round(w.arena_x[1] - w.arena_x[0], 2), round(w.arena_y[1] - w.arena_y[0], 2)
        (45.25, 28.28)
        >>> len(w.treasures), len(w.chargers)
        (100, 100)
        """
        if (
            isinstance(n_robots, bool)
            or not isinstance(n_robots, (int, np.integer))
            or not 1 <= n_robots <= MAX_SWARM_ROBOTS
        ):
            raise ConfigError(f"a swarm world has 1..{MAX_SWARM_ROBOTS} robots, got {n_robots!r}")
        return _swarm(int(n_robots))

    @classmethod
    def load(cls, path: str | Path) -> World:
        """The world a TOML file describes (format: ``docs/worlds.md``).

        Raises
        ------
        ConfigError
            One line, ``world file PATH: ...``, naming the field at fault.
        """
        where = f"world file {path}"
        try:
            text = Path(path).read_bytes().decode("utf-8")
        except OSError as exc:
            raise ConfigError(f"{where}: cannot read it ({exc.strerror})") from None
        except UnicodeDecodeError:
            raise ConfigError(f"{where}: not UTF-8 text") from None
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise ConfigError(f"{where}: not TOML: {' '.join(str(exc).split())}") from None
        return cls.from_data(data, where, default_name=Path(path).stem)

    @classmethod
    def from_data(
        cls, data: Mapping[str, Any], where: str = "world data", default_name: str = "world"
    ) -> World:
        """The world of TOML-shaped data (a file's tables, or :meth:`to_data`'s output).

        Examples
        --------
        >>> World.from_data(World.authors().to_data()) == World.authors()
        True
        >>> World.from_data({"arena": {"x": [0, 1], "y": [0, 1]}}, "my.toml")
        Traceback (most recent call last):
        ...
        mrtm.model.errors.ConfigError: my.toml: missing field 'treasures'
        """
        try:
            return _from_data(data, default_name)
        except WorldError as exc:
            raise ConfigError(f"{where}: {exc.detail}") from None

    @property
    def max_robots(self) -> int:
        """How many robots the start placement has room for."""
        s = self.start
        if s.placement == "robotarium":
            # the generator wants strictly more cells than robots
            return int(np.floor(s.width / s.spacing)) * int(np.floor(s.height / s.spacing)) - 1
        if s.placement == "fixed":
            return len(s.poses)
        xs, ys = _lattice(self.arena_x, self.arena_y, s.spacing, s.spacing)
        return len(xs) * len(ys)

    def layout(self, n_treasures: int | None = None) -> Layout:
        """The places a run uses: the first ``n_treasures`` treasures (default all)."""
        n = len(self.treasures) if n_treasures is None else n_treasures
        return Layout(self.treasures[:n], self.chargers, self.collection, self.arrival)

    def initial_poses(self, n: int, seed: int) -> FloatArray:
        """Start poses of ``n`` robots, shape (3, n), drawn from ``seed`` (``fixed``: not).

        Examples
        --------
        >>> w = World.authors()
        >>> bool(np.array_equal(w.initial_poses(5, 101), initial_poses(5, 101)))
        True
        """
        s = self.start
        if not 1 <= n <= self.max_robots:
            raise ConfigError(
                f"world {self.name!r} has room for 1..{self.max_robots} robots, got {n}"
            )
        if s.placement == "robotarium":
            return initial_poses(n, seed, s.spacing, s.width, s.height)
        if s.placement == "fixed":
            return np.array(s.poses[:n], dtype=np.float64).T.copy()
        return scatter_poses(n, seed, self.arena_x, self.arena_y, s.spacing)

    def to_data(self) -> dict[str, Any]:
        """The world as TOML- and JSON-ready data (:meth:`from_data` reads it back)."""
        return {
            "name": self.name,
            "arena": {"x": list(self.arena_x), "y": list(self.arena_y)},
            "treasures": [list(p) for p in self.treasures],
            "chargers": [list(p) for p in self.chargers],
            "collection": list(self.collection),
            "arrival": self.arrival,
            "sensing_range": self.sensing_range,
            "start": self.start.to_data(),
        }

    def to_toml(self) -> str:
        """The world as a TOML file :meth:`load` reads back.

        Examples
        --------
        >>> print(World.authors().to_toml().splitlines()[1])
        arena = { x = [-1.6, 1.6], y = [-1.0, 1.0] }
        """
        data = self.to_data()
        start = data.pop("start")
        lines = [f"{k} = {_toml_value(v)}" for k, v in data.items()]
        lines += ["", "[start]"] + [f"{k} = {_toml_value(v)}" for k, v in start.items()]
        return "\n".join(lines) + "\n"


def build_world(spec: str | World, n_robots: int) -> World:
    """The world a configuration names: a preset built for ``n_robots``, or itself.

    Examples
    --------
    >>> build_world("swarm", 20).name
    'swarm'
    >>> build_world("moon", 5)
    Traceback (most recent call last):
    ...
    mrtm.model.errors.ConfigError: unknown world 'moon': a preset (authors, swarm) or a TOML file
    """
    if isinstance(spec, World):
        return spec
    if spec == "authors":
        return World.authors()
    if spec == "swarm":
        return World.swarm(n_robots)
    raise ConfigError(f"unknown world {spec!r}: a preset ({', '.join(PRESETS)}) or a TOML file")


def scatter_poses(
    n: int,
    seed: int,
    arena_x: tuple[float, float],
    arena_y: tuple[float, float],
    spacing: float = START_SPACING,
) -> FloatArray:
    """``n`` starts on distinct nodes of a ``spacing`` lattice, drawn from ``seed``.

    The lattice is centred in the arena, at least ``spacing`` from its walls, so no two
    starts are closer than ``spacing`` and every start is inside; headings are uniform
    in [-pi, pi).  One permutation of the nodes: 10,000 robots in milliseconds.

    Examples
    --------
    >>> p = scatter_poses(3, 7, (-1.6, 1.6), (-1.0, 1.0))
    >>> p.shape, closest_pair(p[:2].T, 0.2 - 1e-9)
    ((3, 3), None)
    """
    xs, ys = _lattice(arena_x, arena_y, spacing, spacing)
    cells = len(xs) * len(ys)
    if not 1 <= n <= cells:
        raise ConfigError(f"the arena has room for 1..{cells} robots {spacing:g} m apart, got {n}")
    rng = np.random.RandomState(seed)
    gx, gy = np.divmod(rng.choice(cells, n, replace=False), len(ys))
    poses = np.empty((3, n))
    poses[0], poses[1] = xs[gx], ys[gy]
    poses[2] = rng.rand(n) * 2 * np.pi - np.pi
    return poses


def closest_pair(points: Any, d: float) -> tuple[int, int] | None:
    """The first pair ``(i, j)``, ``i < j`` (by ``j``, then ``i``), closer than ``d``.

    A hash of ``d``-sized cells: near-linear in the number of points.

    Examples
    --------
    >>> closest_pair([(0.0, 0.0), (1.0, 0.0), (1.05, 0.0)], 0.1)
    (1, 2)
    """
    pts = [(float(x), float(y)) for x, y in points]
    cells: dict[tuple[int, int], list[int]] = {}
    for j, (x, y) in enumerate(pts):
        cx, cy = math.floor(x / d), math.floor(y / d)
        near = [
            i
            for ox in (-1, 0, 1)
            for oy in (-1, 0, 1)
            for i in cells.get((cx + ox, cy + oy), ())
            if math.hypot(pts[i][0] - x, pts[i][1] - y) < d
        ]
        if near:
            return min(near), j
        cells.setdefault((cx, cy), []).append(j)
    return None


def _lattice(
    arena_x: tuple[float, float], arena_y: tuple[float, float], spacing: float, margin: float
) -> tuple[FloatArray, FloatArray]:
    """Node coordinates of a ``spacing`` lattice centred in the arena, ``margin`` inside."""

    def axis(lo: float, hi: float) -> FloatArray:
        room = hi - lo - 2 * margin
        if room < 0:
            return np.zeros(0)
        k = int(math.floor(room / spacing + 1e-9)) + 1
        first = lo + (hi - lo - (k - 1) * spacing) / 2
        return first + spacing * np.arange(k)  # type: ignore[no-any-return]

    return axis(*arena_x), axis(*arena_y)


def _swarm(n: int) -> World:
    scale = math.sqrt(n / AUTHORS_ROBOTS)
    ax = (ARENA_X[0] * scale, ARENA_X[1] * scale)
    ay = (ARENA_Y[0] * scale, ARENA_Y[1] * scale)
    n_t, n_c = swarm_counts(n)
    xs, ys = _lattice(ax, ay, PLACE_SPACING, PLACE_MARGIN)
    # the world's own seed, not the trial's: the same places in every trial
    nodes = np.random.RandomState(SWARM_SEED).choice(
        len(xs) * len(ys), n_t + n_c + 1, replace=False
    )
    gx, gy = np.divmod(nodes, len(ys))
    places = [(float(x), float(y)) for x, y in zip(xs[gx], ys[gy], strict=True)]
    return World(
        "swarm", ax, ay, tuple(places[:n_t]), tuple(places[n_t:-1]), places[-1], Start("scatter")
    )


def _problem(w: World) -> str | None:
    """The first broken invariant of ``w``, as ``field: what is wrong``; None when sound."""
    for name, (lo, hi) in (("arena.x", w.arena_x), ("arena.y", w.arena_y)):
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
            return f"{name} must be [low, high] with low < high, got [{lo:g}, {hi:g}]"
    if not (math.isfinite(w.arrival) and w.arrival > 0):
        return f"arrival must be a positive number, got {w.arrival!r}"
    if not (math.isfinite(w.sensing_range) and w.sensing_range >= 0):
        return f"sensing_range must be a non-negative number, got {w.sensing_range!r}"
    for name, pts, most in (
        ("treasures", w.treasures, MAX_TREASURES),
        ("chargers", w.chargers, MAX_CHARGERS),
    ):
        if not 1 <= len(pts) <= most:
            return f"{name} must list 1..{most} places, got {len(pts)}"
    named = [(f"treasures[{k}]", p) for k, p in enumerate(w.treasures)]
    named += [(f"chargers[{k}]", p) for k, p in enumerate(w.chargers)]
    named.append(("collection", w.collection))
    arena = f"(x {w.arena_x[0]:g}..{w.arena_x[1]:g}, y {w.arena_y[0]:g}..{w.arena_y[1]:g})"
    for name, (x, y) in named:
        if not _inside(w, x, y):
            return f"{name} ({x:g}, {y:g}) is outside the arena {arena}"
    pair = closest_pair([p for _, p in named], 2 * w.arrival)
    if pair is not None:
        (a, pa), (b, pb) = named[pair[0]], named[pair[1]]
        gap = math.hypot(pa[0] - pb[0], pa[1] - pb[1])
        return (
            f"{b} overlaps {a}: {gap:.3g} m apart, places need twice the arrival radius "
            f"({2 * w.arrival:g} m)"
        )
    return _start_problem(w, arena)


def _start_problem(w: World, arena: str) -> str | None:
    s = w.start
    if s.placement not in PLACEMENTS:
        return f"start.placement must be one of {', '.join(PLACEMENTS)}, got {s.placement!r}"
    if not (math.isfinite(s.spacing) and s.spacing > 0):
        return f"start.spacing must be a positive number, got {s.spacing!r}"
    if s.placement == "robotarium":
        for name, size in (("width", s.width), ("height", s.height)):
            if not (math.isfinite(size) and size > 0):
                return f"start.{name} must be a positive number, got {size!r}"
        # the generator's nodes: k * spacing - size / 2 for k = 0 .. floor(size / spacing) - 1
        far_x = (math.floor(s.width / s.spacing) - 1) * s.spacing - s.width / 2
        far_y = (math.floor(s.height / s.spacing) - 1) * s.spacing - s.height / 2
        if not (_inside(w, -s.width / 2, -s.height / 2) and _inside(w, far_x, far_y)):
            return f"start: the robotarium grid ({s.width:g} x {s.height:g} m) is outside the arena {arena}"
        if w.max_robots < 1:
            return "start: the robotarium grid has room for no robot"
    elif s.placement == "scatter":
        if w.max_robots < 1:
            return f"start.spacing {s.spacing:g} m leaves no room for a robot in the arena {arena}"
    else:
        if not s.poses:
            return "start.poses must list at least one [x, y, heading]"
        for k, (x, y, _) in enumerate(s.poses):
            if not _inside(w, x, y):
                return f"start.poses[{k}] ({x:g}, {y:g}) is outside the arena {arena}"
        # a relative tolerance: starts written exactly ``spacing`` apart are not overlaps
        pair = closest_pair([p[:2] for p in s.poses], s.spacing * (1 - 1e-9))
        if pair is not None:
            return (
                f"start.poses[{pair[1]}] overlaps start.poses[{pair[0]}]: starts need "
                f"start.spacing ({s.spacing:g} m) between them"
            )
    return None


def _inside(w: World, x: float, y: float) -> bool:
    return w.arena_x[0] <= x <= w.arena_x[1] and w.arena_y[0] <= y <= w.arena_y[1]


def _from_data(data: Mapping[str, Any], default_name: str) -> World:
    """Parse TOML-shaped data: types first (one message per field), then :class:`World`."""
    if not isinstance(data, Mapping):
        raise _bad(f"must be a table of fields, got {type(data).__name__}")
    _known(data, _WORLD_FIELDS, "")
    for name in ("arena", "treasures", "chargers", "collection"):
        if name not in data:
            raise _bad(f"missing field {name!r}")
    arena = data["arena"]
    if not isinstance(arena, Mapping):
        raise _bad("arena must be a table { x = [low, high], y = [low, high] }")
    _known(arena, ("x", "y"), "arena.")
    for axis in ("x", "y"):
        if axis not in arena:
            raise _bad(f"missing field 'arena.{axis}'")
    name = data.get("name", default_name)
    if not isinstance(name, str) or not name:
        raise _bad(f"name must be a non-empty string, got {name!r}")
    kwargs: dict[str, Any] = {}
    for key in ("arrival", "sensing_range"):
        if key in data:
            kwargs[key] = _number(data[key], key)
    return World(
        name,
        _point(arena["x"], "arena.x"),
        _point(arena["y"], "arena.y"),
        _points(data["treasures"], "treasures"),
        _points(data["chargers"], "chargers"),
        _point(data["collection"], "collection"),
        _start(data.get("start", {"placement": "scatter"})),
        **kwargs,
    )


def _start(data: Any) -> Start:
    if not isinstance(data, Mapping):
        raise _bad("start must be a table (placement = ..., spacing = ...)")
    placement = data.get("placement", "scatter")
    if placement not in _START_FIELDS:
        raise _bad(f"start.placement must be one of {', '.join(PLACEMENTS)}, got {placement!r}")
    _known(data, _START_FIELDS[placement], "start.", f" with placement {placement!r}")
    kwargs: dict[str, Any] = {"placement": placement}
    for key in ("spacing", "width", "height"):
        if key in data:
            kwargs[key] = _number(data[key], f"start.{key}")
    if placement == "fixed":
        if "poses" not in data:
            raise _bad("missing field 'start.poses' (placement 'fixed')")
        poses = data["poses"]
        if not isinstance(poses, list | tuple):
            raise _bad("start.poses must be an array of [x, y, heading]")
        kwargs["poses"] = tuple(
            _numbers(p, f"start.poses[{k}]", 3, "[x, y, heading]") for k, p in enumerate(poses)
        )
    return Start(**kwargs)


def _known(data: Mapping[str, Any], fields: tuple[str, ...], prefix: str, why: str = "") -> None:
    for key in data:
        if key not in fields:
            names = ", ".join(prefix + f for f in fields)
            raise _bad(f"unknown field {prefix + str(key)!r}{why} (fields: {names})")


def _number(value: Any, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise _bad(f"{where} must be a finite number, got {value!r}")
    return float(value)


def _numbers(value: Any, where: str, k: int, shape: str) -> Any:
    if not isinstance(value, list | tuple) or len(value) != k:
        raise _bad(f"{where} must be {shape}, got {value!r}")
    return tuple(_number(v, where) for v in value)


def _point(value: Any, where: str) -> Point:
    return _numbers(value, where, 2, "[x, y]" if "arena" not in where else "[low, high]")  # type: ignore[no-any-return]


def _points(value: Any, where: str) -> tuple[Point, ...]:
    if not isinstance(value, list | tuple):
        raise _bad(f"{where} must be an array of [x, y]")
    return tuple(_point(p, f"{where}[{k}]") for k, p in enumerate(value))


def _bad(detail: str) -> WorldError:
    return WorldError(detail, detail)


def _toml_value(v: Any) -> str:
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{k} = {_toml_value(x)}" for k, x in v.items()) + " }"
    return repr(float(v))


_AUTHORS_WORLD = World(
    "authors",
    ARENA_X,
    ARENA_Y,
    _AUTHORS_TREASURES,
    _AUTHORS_CHARGERS,
    _AUTHORS_COLLECTION,
    Start("robotarium", 0.2, 2.5, 1.5),
)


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
