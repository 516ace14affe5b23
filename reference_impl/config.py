"""Run configurations of the reference simulator and their validation."""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from dataclasses import dataclass, fields
from functools import cached_property
from typing import TYPE_CHECKING, Any

from mrtm.model import ConfigError, Params, Profile, get_profile
from mrtm.model.outputs import MAX_COUNT, MAX_ITERATIONS
from mrtm.model.receipt import CHARGER_BASE, COLLECTION

if TYPE_CHECKING:  # the world imports numba (seconds): the command line's parsers need
    from .world import Layout, World  # only this module's limits

#: The grid of Robotarium's initial-condition generator has 12 x 7 cells and wants more
#: cells than robots.
MAX_ROBOTS = 83
#: The largest swarm (``--world swarm``) a configuration may ask for.
MAX_SWARM_ROBOTS = 10_000
#: Table 2's robots: the ``swarm`` world keeps their density of treasures and chargers.
AUTHORS_ROBOTS = 5
#: Place codes: treasures are ``0..CHARGER_BASE-1`` and chargers ``CHARGER_BASE..COLLECTION-1``
#: (``mrtm.model.receipt``), so a world holds at most this many of each.
MAX_TREASURES = CHARGER_BASE
MAX_CHARGERS = COLLECTION - CHARGER_BASE
#: Number of trials behind each column of Table 2, and iterations of a trial.
PAPER_TRIALS = 20
PAPER_ITERATIONS = 10_000

#: The standard scenario's distances (robot i to the treasure): the checker's trio,
#: robot 1 the closest, then a fourth robot between.
STANDARD_DISTANCES = (1.0, 0.5, 1.0, 0.75)


@dataclass(frozen=True)
class SimConfig:
    """One simulator run: protocol profile, world, world size, seed.

    ``expiration=None`` switches expiry off.  ``rule``, when given, is the protocol
    (any :class:`~mrtm.model.Profile`, e.g. a user's rule) and ``profile`` is only
    its label.  ``world`` is a preset name (``"authors"``, ``"swarm"``), the path of a
    TOML world file, a :class:`~mrtm.reference_impl.world.World`, or the data
    :meth:`to_dict` wrote for one; a file or data is read once, here, into a ``World``.
    ``n_treasures=None`` takes all of the world's treasures and ``sensing_range=None``
    the world's range; both are concrete numbers once constructed (so
    ``dataclasses.replace`` carries them over: pass ``None`` again for another world's).
    Every field is validated; a bad value
    raises :class:`~mrtm.model.ConfigError` (or ``UnknownNameError`` for the profile)
    with a one-line message.

    Examples
    --------
    >>> SimConfig(sensing_range=-1)
    Traceback (most recent call last):
    ...
    mrtm.model.errors.ConfigError: sensing range must be a non-negative number, got -1
    >>> SimConfig(n_treasures=6)
    Traceback (most recent call last):
    ...
    mrtm.model.errors.ConfigError: the authors' layout has 5 treasures; n_treasures must be 1..5, got 6
    >>> c = SimConfig(world="swarm", n_robots=1000)
    >>> c.n_treasures, c.params.n_chargers, c.to_dict()["world"]
    (100, 100, 'swarm')
    """

    profile: str = "authors"
    n_robots: int = 5
    n_treasures: int | None = None
    sensing_range: float | None = None
    expiration: int | None = 300
    iterations: int = PAPER_ITERATIONS
    seed: int = 101
    initial_energy: float = 50.0
    rule: Profile | None = None
    world: str | World = "authors"

    def __post_init__(self) -> None:
        if self.rule is None:
            get_profile(self.profile)
        elif not isinstance(self.rule, Profile):
            raise ConfigError(f"rule must be a mrtm.model.Profile, got {type(self.rule).__name__}")
        elif not isinstance(self.profile, str) or not self.profile:
            raise ConfigError("a config with a rule needs a non-empty profile label")
        self._check_world()
        r = self.sensing_range
        if isinstance(r, bool) or not isinstance(r, int | float) or not math.isfinite(r) or r < 0:
            raise ConfigError(f"sensing range must be a non-negative number, got {r!r}")
        if self.expiration is not None and (
            not _is_int(self.expiration) or not 0 <= self.expiration <= MAX_COUNT
        ):
            raise ConfigError(
                f"expiration must be an integer in 0..{MAX_COUNT} or None, got {self.expiration!r}"
            )
        if not _is_int(self.iterations) or not 0 <= self.iterations <= MAX_ITERATIONS:
            raise ConfigError(
                f"iterations must be an integer in 0..{MAX_ITERATIONS:,}, got {self.iterations!r}"
            )
        e = self.initial_energy
        if isinstance(e, bool) or not isinstance(e, int | float) or not math.isfinite(e) or e <= 0:
            raise ConfigError(f"initial energy must be a positive number, got {e!r}")
        if not _is_int(self.seed) or not 0 <= self.seed < 2**32:
            raise ConfigError(f"seed must be an integer in 0..2**32-1, got {self.seed!r}")

    def _check_world(self) -> None:
        """Read the world and fill in its defaults; the robot and treasure limits are its."""
        object.__setattr__(self, "world", read_world(self.world))
        count = check_sizes(self.world, self.n_robots, self.n_treasures)
        if self.n_treasures is None:
            object.__setattr__(self, "n_treasures", count)
        if self.sensing_range is None:
            object.__setattr__(self, "sensing_range", self.resolved_world.sensing_range)

    @cached_property
    def resolved_world(self) -> World:
        """The :class:`~mrtm.reference_impl.world.World` this run is in (built once)."""
        from .world import build_world

        return build_world(self.world, self.n_robots)

    @property
    def params(self) -> Params:
        return Params(
            n_robots=self.n_robots,
            n_treasures=self.n_treasures,  # type: ignore[arg-type]
            n_chargers=len(self.resolved_world.chargers),
            expiration=self.expiration,
            initial_energy=float(self.initial_energy),
        )

    @property
    def protocol(self) -> Profile:
        return self.rule if self.rule is not None else get_profile(self.profile)

    @property
    def layout(self) -> Layout:
        """The places of the run: the world's chargers, its first ``n_treasures`` treasures."""
        return self.resolved_world.layout(self.n_treasures)

    def to_dict(self) -> dict[str, Any]:
        """The fields as JSON-ready data; a rule object is named by its label, a preset
        world by its name and any other world by its data (``SimConfig(**d)`` reads it).

        Examples
        --------
        >>> d = SimConfig(n_robots=3).to_dict()
        >>> d["world"], d["n_treasures"], d["sensing_range"]
        ('authors', 5, 0.5)
        >>> SimConfig(**d) == SimConfig(n_robots=3)
        True
        """
        out = {f.name: getattr(self, f.name) for f in fields(self) if f.name != "rule"}
        if not isinstance(self.world, str):
            out["world"] = self.world.to_data()
        return out


#: World names a configuration takes instead of a file (``reference_impl.world.PRESETS``).
WORLD_PRESETS = ("authors", "swarm")


def read_world(spec: Any) -> str | World:
    """A configuration's world: a preset's name as it is, a file or data read into a World.

    Raises
    ------
    ConfigError
        An unknown name, an unreadable or malformed file (one line naming the field).

    Examples
    --------
    >>> read_world("swarm")
    'swarm'
    >>> read_world("moon")
    Traceback (most recent call last):
    ...
    mrtm.model.errors.ConfigError: unknown world 'moon': a preset (authors, swarm) or a TOML file
    """
    if isinstance(spec, str) and spec in WORLD_PRESETS:
        return spec
    from .world import World  # numba: only when a world is more than a preset's name

    if isinstance(spec, World):
        return spec
    if isinstance(spec, Mapping):
        return World.from_data(spec, "world data")
    if isinstance(spec, str) and not spec.endswith(".toml") and not os.path.exists(spec):
        raise ConfigError(
            f"unknown world {spec!r}: a preset ({', '.join(WORLD_PRESETS)}) or a TOML file"
        )
    if isinstance(spec, str | os.PathLike):
        return World.load(spec)
    raise ConfigError(
        f"world must be a preset name, a TOML file or a World, got {type(spec).__name__}"
    )


def check_sizes(
    world: str | World,
    n: Any,
    t: Any,
    robots: str = "n_robots",
    treasures: str = "n_treasures",
) -> int:
    """Validate a robot and a treasure count (``None``: all) against a world.

    Returns the world's treasure count.  A preset's limits are known here, without
    building the world (nor loading numba: the command line checks its flags with it).
    ``robots`` and ``treasures`` name the counts in the messages (the command line's
    flags, ``--robots``, read ``--robots: must be in 1..83``).

    Examples
    --------
    >>> check_sizes("swarm", 50, None)
    50
    >>> check_sizes("swarm", 50, 5)
    Traceback (most recent call last):
    ...
    mrtm.model.errors.ConfigError: the swarm world of 50 robots has 50 treasures (the authors' density); n_treasures must be 50 or left out, got 5 (a world file can have any)
    """
    if world == "authors":
        most, where = MAX_ROBOTS, ""
    elif world == "swarm":
        most, where = MAX_SWARM_ROBOTS, " in the swarm world"
    else:
        most = world.max_robots  # type: ignore[union-attr]
        where = f" in world {world.name!r} (the room its start placement has)"  # type: ignore[union-attr]
    if not _is_int(n) or not 1 <= n <= most:
        raise ConfigError(f"{_must(robots)} 1..{most:,}{where}, got {n!r}")
    if world == "authors":
        count = 5
    elif world == "swarm":
        count = swarm_counts(n)[0]
    else:
        count = len(world.treasures)  # type: ignore[union-attr]
    if t is None:
        return count
    if world == "swarm":
        # the density fixes the count: a free one would outlive a dataclasses.replace of
        # n_robots silently
        if t != count or not _is_int(t):
            raise ConfigError(
                f"the swarm world of {n} robots has {count} treasures (the authors' density); "
                f"{treasures} must be {count} or left out, got {t!r} (a world file can have any)"
            )
    elif not _is_int(t) or not 1 <= t <= count:
        head = "the authors' layout" if world == "authors" else f"world {world.name!r}"  # type: ignore[union-attr]
        raise ConfigError(f"{head} has {count} treasures; {_must(treasures)} 1..{count}, got {t!r}")
    return count


def swarm_counts(n: int) -> tuple[int, int]:
    """Treasures and chargers of a swarm world of ``n`` robots: Table 2's 5 : 5 : 2
    (robots : treasures : chargers, chargers rounded half up, at least one), each capped
    at what the model's place codes hold (``docs/worlds.md`` derives it).

    Examples
    --------
    >>> swarm_counts(5), swarm_counts(1), swarm_counts(3), swarm_counts(1000)
    ((5, 2), (1, 1), (3, 1), (100, 100))
    """
    treasures = min(n * 5 // AUTHORS_ROBOTS, MAX_TREASURES)
    chargers = min(max(1, (2 * n + AUTHORS_ROBOTS // 2) // AUTHORS_ROBOTS), MAX_CHARGERS)
    return treasures, chargers


def _must(name: str) -> str:
    # a flag's message reads as argparse's own ("--robots: must be in 1..83")
    return f"{name}: must be in" if name.startswith("--") else f"{name} must be"


def _is_int(x: object) -> bool:
    return isinstance(x, int) and not isinstance(x, bool)
