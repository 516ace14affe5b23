"""What the environment chose in a trace, per iteration, and re-expanding it.

Every trace ``mrtm check`` writes, and every simulated run saved with ``mrtm
replay --world sim --trace-out``, is a sequence of whole iterations in the
authors' order (:func:`mrtm.model.iteration_steps`), with the steps that changed
nothing left out.  In it, the *environment's* part is: who falls silent, which
links are up, who arrives, how far each robot travelled (``Drain``) and the
distance it reports (``Heartbeat``).  :func:`environment` recovers those
choices, one :class:`Choice` per iteration; :func:`expand` turns them back into
small steps under any profile, through ``iteration_steps`` again.

Replaying a counterexample *as another profile* goes through the environment, not
the small steps: a step the first profile dropped as a no-op (an ``Expire`` that
never fires under ``printed``) is not in the trace, but the other profile needs
it.  Under another profile a robot may head somewhere else than in the trace; its
heartbeat then reports the distance the trace shows for that robot and place (a
trace of the iteration model has a fixed table), else 1.0.

:func:`link_schedule` is the part a replay in the simulator imposes: the link set
of each iteration and who fell silent when.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from mrtm.model import (
    NO_PLACE,
    TRAVEL_TASKS,
    Action,
    Arrive,
    Drain,
    Heartbeat,
    LinkDown,
    LinkUp,
    Model,
    Params,
    Profile,
    SetLinks,
    Silence,
    State,
    Tick,
    iteration_steps,
    movement_target,
)

from .format import Trace, TraceError

LINK_STEPS = (SetLinks, LinkUp, LinkDown, Silence)


@dataclass(frozen=True)
class Choice:
    """One iteration's environment: links, arrivals, silences, and the distances.

    ``drains`` are ``(robot, travelled)``, ``beats`` ``(robot, place, reported
    distance)``, as the trace recorded them.
    """

    links: tuple[tuple[int, int], ...] = ()
    arrivals: frozenset[int] = frozenset()
    silence: frozenset[int] = frozenset()
    drains: tuple[tuple[int, float], ...] = ()
    beats: tuple[tuple[int, int, float], ...] = ()


@dataclass(frozen=True)
class Environment:
    """The environment's choices, one per iteration, and the distance table they imply."""

    choices: tuple[Choice, ...]
    table: tuple[tuple[tuple[int, int], float], ...]  # ((robot, place), first distance seen)
    complete: bool  # the last iteration ends with its Tick
    fixed_distances: bool  # one distance per robot and place: a run of the iteration model


@dataclass(frozen=True)
class TraceWorld:
    """An :class:`mrtm.model.Environment` answering as a recorded iteration did."""

    choice: Choice
    table: dict[tuple[int, int], float]

    def arrives(self, state: State, i: int) -> bool:
        return (
            i in self.choice.arrivals
            and state.robots[i].alive
            and state.own(i).task in TRAVEL_TASKS
        )

    def travelled(self, i: int) -> float:
        return next((d for r, d in self.choice.drains if r == i), 0.0)

    def target_distance(self, i: int, place: int) -> float:
        if place == NO_PLACE:
            return 0.0
        for r, p, d in self.choice.beats:
            if r == i and p == place:
                return d
        return self.table.get((i, place), 1.0)


def segments(actions: Sequence[Action]) -> list[tuple[int, int]]:
    """``(start, end)`` index ranges of the iterations (each ends after a ``Tick``)."""
    out = []
    start = 0
    for k, a in enumerate(actions):
        if isinstance(a, Tick):
            out.append((start, k + 1))
            start = k + 1
    if start < len(actions):
        out.append((start, len(actions)))
    return out


def environment(trace: Trace, states: Sequence[State]) -> Environment:
    """The per-iteration choices of ``trace`` (``states``: its replayed states, initial first)."""
    choices = []
    table: dict[tuple[int, int], float] = {}
    fixed = True
    for start, end in segments(trace.actions):
        k = start
        while k < end and isinstance(trace.actions[k], LINK_STEPS):
            k += 1
        span = range(start, end)
        acts = [trace.actions[idx] for idx in span]
        beats = []
        for idx in span:
            a = trace.actions[idx]
            if isinstance(a, Heartbeat):
                place = movement_target(states[idx + 1].own(a.robot))
                beats.append((a.robot, place, a.distance))
                if place != NO_PLACE:
                    fixed &= table.setdefault((a.robot, place), a.distance) == a.distance
        choices.append(
            Choice(
                links=states[k].links,
                arrivals=frozenset(a.robot for a in acts if isinstance(a, Arrive)),
                silence=frozenset(a.robot for a in acts if isinstance(a, Silence)),
                drains=tuple((a.robot, a.distance) for a in acts if isinstance(a, Drain)),
                beats=tuple(beats),
            )
        )
    complete = bool(trace.actions) and isinstance(trace.actions[-1], Tick)
    return Environment(tuple(choices), tuple(sorted(table.items())), complete, fixed)


class Expander:
    """Expands choices into small steps under a profile (no-op steps dropped, as the
    checkers and ``--trace-out`` do)."""

    def __init__(self, profile: Profile, params: Params, env: Environment) -> None:
        self.model = Model(params, profile)
        self.table = dict(env.table)

    def iteration(self, state: State, choice: Choice) -> list[tuple[Action, State]]:
        out = []
        prev = state
        world = TraceWorld(choice, self.table)
        for action, nxt in iteration_steps(self.model, state, world, choice.links, choice.silence):
            if nxt != prev or isinstance(action, Tick):
                out.append((action, nxt))
            prev = nxt
        return out


def expand(
    env: Environment,
    profile: Profile,
    params: Params,
    initial: State,
    choices: Sequence[Choice] | None = None,
) -> tuple[list[Action], list[State]]:
    """The small steps (and states, initial first) of the choices under ``profile``."""
    ex = Expander(profile, params, env)
    actions: list[Action] = []
    states = [initial]
    s = initial
    for c in env.choices if choices is None else choices:
        for action, post in ex.iteration(s, c):
            actions.append(action)
            states.append(post)
            s = post
    return actions, states


def check_expansion(
    trace: Trace, profile: Profile, env: Environment, states: Sequence[State]
) -> None:
    """Re-expanding ``env`` under the trace's own profile must give the trace back.

    Otherwise the trace is not a sequence of whole iterations (a hand-made trace,
    or a z3 BMC counterexample, which interleaves small steps freely) and cannot be
    re-targeted;
    :class:`TraceError` names the first step that differs.
    """
    again, _ = expand(env, profile, trace.params, states[0])
    for k, a in enumerate(trace.actions):
        if k >= len(again) or again[k] != a:
            got = "nothing" if k >= len(again) else repr(again[k])
            raise TraceError(
                trace.source,
                f"$.actions[{k}]",
                f"not a sequence of whole iterations (re-expanding its environment gives "
                f"{got} here), so it cannot be replayed as another profile",
            )


@dataclass(frozen=True)
class LinkSchedule:
    """The link set in force in each iteration and the iterations robots fell silent."""

    links: tuple[tuple[tuple[int, int], ...], ...]
    silences: dict[int, tuple[int, ...]]
    notes: tuple[str, ...] = ()


def link_schedule(trace: Trace, states: Sequence[State]) -> LinkSchedule:
    """The links of each iteration of ``trace``: those in force when its work begins.

    Any trace has one, whole iterations or not; a link change in the middle of an
    iteration is noted (the simulator holds one link set per iteration).
    """
    links = []
    silences: dict[int, tuple[int, ...]] = {}
    notes = []
    for it, (start, end) in enumerate(segments(trace.actions)):
        k = start
        while k < end and isinstance(trace.actions[k], LINK_STEPS):
            k += 1
        links.append(states[k].links)
        quiet = tuple(a.robot for a in trace.actions[start:end] if isinstance(a, Silence))
        if quiet:
            silences[it] = quiet
        late = [
            idx
            for idx in range(k, end)
            if isinstance(trace.actions[idx], LINK_STEPS)
            and states[idx + 1].links != states[idx].links
        ]
        if late:
            notes.append(
                f"iteration {it}: links change at step {late[0]} after the iteration's work "
                f"began; the simulator uses the links in force at its start"
            )
    if not links:
        links.append(trace.initial.links)
    return LinkSchedule(tuple(links), silences, tuple(notes))
