"""Run configurations of the reference simulator and their validation."""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import TYPE_CHECKING, Any

from mrtm.model import ConfigError, Params, Profile, get_profile
from mrtm.model.outputs import MAX_COUNT, MAX_ITERATIONS

if TYPE_CHECKING:  # the world imports numba (seconds): the command line's parsers need
    from .world import Layout  # only this module's limits

#: The grid of Robotarium's initial-condition generator has 12 x 7 cells and wants more
#: cells than robots.
MAX_ROBOTS = 83
#: Number of trials behind each column of Table 2, and iterations of a trial.
PAPER_TRIALS = 20
PAPER_ITERATIONS = 10_000

#: The standard scenario's distances (robot i to the treasure): the checker's trio,
#: robot 1 the closest, then a fourth robot between.
STANDARD_DISTANCES = (1.0, 0.5, 1.0, 0.75)


@dataclass(frozen=True)
class SimConfig:
    """One simulator run: protocol profile, world size, seed.

    ``expiration=None`` switches expiry off.  ``rule``, when given, is the protocol
    (any :class:`~mrtm.model.Profile`, e.g. a user's rule) and ``profile`` is only
    its label.  Every field is validated; a bad value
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
    """

    profile: str = "authors"
    n_robots: int = 5
    n_treasures: int = 5
    sensing_range: float = 0.5
    expiration: int | None = 300
    iterations: int = PAPER_ITERATIONS
    seed: int = 101
    initial_energy: float = 50.0
    rule: Profile | None = None

    def __post_init__(self) -> None:
        if self.rule is None:
            get_profile(self.profile)
        elif not isinstance(self.rule, Profile):
            raise ConfigError(f"rule must be a mrtm.model.Profile, got {type(self.rule).__name__}")
        elif not isinstance(self.profile, str) or not self.profile:
            raise ConfigError("a config with a rule needs a non-empty profile label")
        if not _is_int(self.n_robots) or not 1 <= self.n_robots <= MAX_ROBOTS:
            raise ConfigError(f"n_robots must be 1..{MAX_ROBOTS}, got {self.n_robots!r}")
        if not _is_int(self.n_treasures) or not 1 <= self.n_treasures <= 5:
            raise ConfigError(
                f"the authors' layout has 5 treasures; n_treasures must be 1..5, got {self.n_treasures!r}"
            )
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

    @property
    def params(self) -> Params:
        return Params(
            n_robots=self.n_robots,
            n_treasures=self.n_treasures,
            n_chargers=2,
            expiration=self.expiration,
            initial_energy=float(self.initial_energy),
        )

    @property
    def protocol(self) -> Profile:
        return self.rule if self.rule is not None else get_profile(self.profile)

    @property
    def layout(self) -> Layout:
        from .world import Layout

        return Layout.authors(self.n_treasures)

    def to_dict(self) -> dict[str, Any]:
        """The fields as JSON-ready data; a rule object is named by its label."""
        return {f.name: getattr(self, f.name) for f in fields(self) if f.name != "rule"}


def _is_int(x: object) -> bool:
    return isinstance(x, int) and not isinstance(x, bool)
