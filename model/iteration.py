"""One iteration of the protocol, in the authors' order: the canonical turn structure.

Both the reference simulator (geometry decides arrivals and distances) and the
explicit-state checkers (the environment is a choice) expand an iteration with
:func:`iteration_steps`, so the order is written once::

    Silence(k) for newly silent k; SetLinks(links); Expire(0..n-1);
    for i in 0..n-1: Arrive(i) if it arrives; Exchange(i, j) per neighbour ascending;
                     Drain(i, travelled); Act(i); Heartbeat(i, distance to target)
    Tick
"""

from __future__ import annotations

import functools
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass
from itertools import combinations
from typing import Protocol

from .connectivity import neighbours
from .receipt import TRAVEL_TASKS, movement_target
from .system import (
    Act,
    Action,
    Arrive,
    Drain,
    Exchange,
    Expire,
    Heartbeat,
    Model,
    SetLinks,
    Silence,
    State,
    Tick,
)


class Environment(Protocol):
    """What the world decides during one iteration."""

    def arrives(self, state: State, i: int) -> bool:
        """Is robot ``i`` within clearance of its task location (judged before merging)?"""
        ...

    def travelled(self, i: int) -> float:
        """Distance robot ``i`` covered since the last iteration."""
        ...

    def target_distance(self, i: int, place: int) -> float:
        """Robot ``i``'s distance to ``place`` (``NO_PLACE``: 0), for the heartbeat."""
        ...


def iteration_steps(
    model: Model,
    state: State,
    env: Environment,
    links: Iterable[tuple[int, int]],
    silence: Iterable[int] = (),
) -> Iterator[tuple[Action, State]]:
    """The small steps of one iteration and the state after each, in order."""
    s = state
    for k in sorted(silence):
        s = model.step(s, Silence(k))
        yield Silence(k), s
    action: Action = SetLinks(tuple(links))
    s = model.step(s, action)
    yield action, s
    n = model.params.n_robots
    for i in range(n):
        s = model.step(s, Expire(i))
        yield Expire(i), s
    for i in range(n):
        if env.arrives(s, i):
            s = model.step(s, Arrive(i))
            yield Arrive(i), s
        for j in neighbours(s.links, i):
            s = model.step(s, Exchange(i, j))
            yield Exchange(i, j), s
        action = Drain(i, env.travelled(i))
        s = model.step(s, action)
        yield action, s
        s = model.step(s, Act(i))
        yield Act(i), s
        action = Heartbeat(i, env.target_distance(i, movement_target(s.own(i))))
        s = model.step(s, action)
        yield action, s
    s = model.step(s, Tick())
    yield Tick(), s


# ------------------------------------------------- the checkers' environment choices


@dataclass(frozen=True, slots=True)
class Env:
    """One iteration's environment choice, as the explicit-state checkers make it:
    which links are up, which travelling robots arrive, who falls silent for good."""

    links: tuple[tuple[int, int], ...] = ()
    arrivals: frozenset[int] = frozenset()
    silence: frozenset[int] = frozenset()


def subsets(items: Sequence[int]) -> list[tuple[int, ...]]:
    """Every subset of ``items``, by size, then in :func:`itertools.combinations` order
    (the order every explorer enumerates choices in, so that breadth-first searches
    discover states in one order)."""
    return [c for r in range(len(items) + 1) for c in combinations(items, r)]


@functools.cache  # asked for in every state the explorers expand: computed once per n
def link_choices(n: int) -> tuple[tuple[tuple[int, int], ...], ...]:
    """Every link set of ``n`` robots (:func:`subsets` of the pairs ``i < j``)."""
    return tuple(subsets(list(combinations(range(n), 2))))  # type: ignore[arg-type]


def environment_choices(state: State, max_silent: int) -> list[Env]:
    """Every environment choice in ``state``, in the explorers' order: silence (none
    first, then one more robot, while fewer than ``max_silent`` are silent), then the
    links (none touching a silent robot), then the arrivals (travelling robots)."""
    n = len(state.robots)
    silent = [k for k in range(n) if state.robots[k].silent]
    talking = [k for k in range(n) if not state.robots[k].silent]
    travelling = [
        k for k in range(n) if state.robots[k].alive and state.own(k).task in TRAVEL_TASKS
    ]
    silences: list[frozenset[int]] = [frozenset()]
    if len(silent) < max_silent:
        silences += [frozenset({k}) for k in talking]
    arrival_sets = [frozenset(c) for c in subsets(travelling)]
    out = []
    for sil in silences:
        quiet = set(silent) | sil
        for links in link_choices(n):
            if any(a in quiet or b in quiet for a, b in links):
                continue
            out += [Env(links, arr, sil) for arr in arrival_sets]
    return out
