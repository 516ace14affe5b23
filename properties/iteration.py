"""The iteration model: one authors' iteration per step, the environment choosing.

:class:`IterationModel` wraps a :class:`~mrtm.model.Model` in the Stateright
style (``init_states``, ``actions``, ``next_state``).  Its actions are environment
choices (:class:`Env`): which links are up this iteration, which travelling robots
arrive, who goes silent for good.  ``steps`` expands one choice into the model's
small steps with :func:`mrtm.model.iteration_steps` (the authors' order, written
once in the model).

Steps that leave the state unchanged are dropped, so a trace holds only steps that
do something.  There is no geometry: a robot's distance to a place is a fixed table
(``Scenario.distances``) and a drain covers no distance, so energy falls by
``alpha`` (+ ``gamma`` while carrying) per iteration.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import cast

from mrtm.model import (
    COLLECTION,
    NO_PLACE,
    TRAVEL_TASKS,
    Action,
    Env,
    Model,
    Params,
    Profile,
    State,
    Tick,
    charger,
    environment_choices,
    iteration_steps,
)


@dataclass(frozen=True)
class Scenario:
    """Parameters of an explicit search: the model's and the environment's.

    ``distances[i]`` maps a place code to robot ``i``'s distance to it (default 1.0).
    """

    name: str
    params: Params
    distances: tuple[tuple[tuple[int, float], ...], ...] = ()
    max_silent: int = 1
    initial_links: tuple[tuple[int, int], ...] = ()
    doc: str = ""

    def distance(self, robot: int, place: int) -> float:
        if place == NO_PLACE:
            return 0.0
        if robot < len(self.distances):
            for p, d in self.distances[robot]:
                if p == place:
                    return d
        return 1.0


def distance_table(
    n: int, treasure_rows: Sequence[Sequence[float]], n_chargers: int = 1
) -> tuple[tuple[tuple[int, float], ...], ...]:
    """A distance table from per-robot treasure distances (chargers and collection 1.0)."""
    rows = []
    for i in range(n):
        row = [(t, float(d)) for t, d in enumerate(treasure_rows[i])]
        row += [(charger(c), 1.0) for c in range(n_chargers)] + [(COLLECTION, 1.0)]
        rows.append(tuple(row))
    return tuple(rows)


class StepMemo:
    """``model.step``, each ``(state, action)`` computed once.

    A step is a pure function, and a search repeats many: the environment choices of
    a state share their first small steps (silence, links, Check Expiration, the
    first robots' turns), and a search expands a state once per monitor ghost.
    Measured on ``check("sound")``'s searches: 177k distinct steps of 372k.
    """

    __slots__ = ("model", "params", "_step", "_memo")

    #: The most steps kept (a bound on its memory); later ones are computed, not kept.
    LIMIT = 400_000

    def __init__(self, model: Model) -> None:
        self.model = model
        self.params = model.params
        self._step = model.step
        self._memo: dict[tuple[State, Action], State] = {}

    def step(self, state: State, action: Action) -> State:
        key = (state, action)
        found = self._memo.get(key)
        if found is None:
            found = self._step(state, action)
            if len(self._memo) < self.LIMIT:
                self._memo[key] = found
        return found


@dataclass
class IterationModel:
    """A model whose steps are whole iterations and whose actions are :class:`Env` choices."""

    model: Model
    scenario: Scenario
    memo: StepMemo | None = field(default=None, init=False, repr=False, compare=False)

    @staticmethod
    def of(profile: Profile, scenario: Scenario) -> IterationModel:
        return IterationModel(Model(scenario.params, profile), scenario)

    # -------------------------------------------------------- stateright api
    def init_states(self) -> list[State]:
        return [self.model.init_state(self.scenario.initial_links)]

    def actions(self, state: State) -> list[Env]:
        return environment_choices(state, self.scenario.max_silent)

    def next_state(self, state: State, env: Env) -> State:
        steps = self.steps(state, env)
        return steps[-1][1] if steps else state

    def steps(self, state: State, env: Env) -> list[tuple[Action, State]]:
        """The small steps of one iteration under ``env`` (no-op steps dropped)."""
        out: list[tuple[Action, State]] = []
        prev = state
        world = _ScenarioWorld(self.scenario, env)
        if self.memo is None or self.memo.model is not self.model:  # identity: per iteration
            self.memo = StepMemo(self.model)
        memo = cast(Model, self.memo)  # iteration_steps reads .params and .step only
        for action, nxt in iteration_steps(memo, state, world, env.links, env.silence):
            if nxt != prev or isinstance(action, Tick):
                out.append((action, nxt))
            prev = nxt
        return out


@dataclass(frozen=True)
class _ScenarioWorld:
    """The environment of an explicit search: arrivals are chosen, distances are a table."""

    scenario: Scenario
    env: Env

    def arrives(self, state: State, i: int) -> bool:
        return (
            i in self.env.arrivals and state.robots[i].alive and state.own(i).task in TRAVEL_TASKS
        )

    def travelled(self, i: int) -> float:
        return 0.0

    def target_distance(self, i: int, place: int) -> float:
        return self.scenario.distance(i, place)


def flatten(model: IterationModel, initial: State, envs: Sequence[Env]) -> list[Action]:
    """The small-step action list of a sequence of iterations."""
    actions: list[Action] = []
    s = initial
    for env in envs:
        for action, nxt in model.steps(s, env):
            actions.append(action)
            s = nxt
    return actions
