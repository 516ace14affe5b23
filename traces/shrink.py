"""Shrink a trace: delta debugging (ddmin), the same violation kept, a protocol run out.

A shrunk trace is always a run the protocol can make.  The shrinker never
deletes a small step: it removes only what the *environment* decides (a link up
in iteration k, robot i arriving in iteration k, robot i falling silent in
iteration k) and whole iterations, and re-derives every candidate's small steps
from those choices with :func:`mrtm.model.iteration_steps`
(:class:`mrtm.traces.environment.Expander`: the travelled and reported distances
of each iteration as the trace recorded them).  So every robot still takes every
mandated step (Expire, Exchange with each neighbour, Drain, Act, Heartbeat) in
every iteration, in the authors' order; deleting small steps instead finds
"violations" the protocol cannot have (a deadlock in which the waiting robot
never runs its state machine, an inconsistency between linked robots that never
exchange), which the correct rule "violates" as well.

A candidate *passes* when

* the trace's property is violated on it (the run is cut right after that step),
* it is a protocol run: re-deriving its steps from its *own* environment
  (:func:`mrtm.traces.environment.environment`, then ``iteration_steps``) gives
  exactly its steps (:func:`protocol_problem`), and
* it is no longer than the run it started from.

Two modes.

``fair`` (default)
    ddmin over whole iterations, then over the single choices of the iterations
    that stay; 1-minimal over the choices (removing any one remaining choice
    fails the test above).
``all``
    ``fair``'s round, then rounds over whole iterations and choices together
    (an iteration removable at the finest level too) until a round removes
    nothing, each never longer than the one before: 1-minimal over iterations
    and choices together, at most as long as ``fair``, 1.5 to 3 times the tests.
    (It used to delete single small steps, mandated ones included: its results
    were not runs of the protocol.)

The result is re-checked before it is returned: it replays in the model, its
violation reproduces at its last step under the trace's own rule, and it is a
protocol run.  A trace that is not a protocol run (a z3 BMC trace of arbitrary
small-step interleavings, a hand-edited one) is shrunk from the re-expansion of
its environment when that still violates the property (noted), and refused
(:class:`~mrtm.model.ConfigError`) when it does not: there is no protocol run to
return.  Runs are cached by prefix (two candidates sharing their first k
iterations share the states and monitor ghosts after them).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from typing import Any, Generic, TypeVar

from mrtm.model import Action, ConfigError, Model, Profile, State
from mrtm.properties.monitors import Ghost

from .environment import Choice, Environment, Expander, environment, expand
from .format import Trace, describe_action, verify_digests, with_actions
from .replay import first_violation, monitor_for, replay, trace_profile

T = TypeVar("T")
U = TypeVar("U")
MODES = ("fair", "all")


@dataclass
class ShrinkResult:
    trace: Trace
    original: int  # actions of the input (up to its violation)
    tests: int
    seconds: float
    minimal: bool  # ddmin ran to the end (1-minimal); False: the budget stopped it
    mode: str = "fair"
    notes: tuple[str, ...] = ()

    def summary(self) -> str:
        n = len(self.trace.actions)
        ratio = n / self.original if self.original else 1.0
        done = "1-minimal" if self.minimal else "budget reached, not minimal"
        return (
            f"{self.trace.property}: {self.original} -> {n} actions ({ratio:.1%}, "
            f"{self.trace.iterations()} iterations), {self.tests} tests in "
            f"{self.seconds:.1f}s, {self.mode}, {done}"
        )


# ----------------------------------------------------------------------- ddmin


def _chunks(items: list[int], n: int) -> list[list[int]]:
    size, rest = divmod(len(items), n)
    out, start = [], 0
    for k in range(n):
        end = start + size + (1 if k < rest else 0)
        if end > start:
            out.append(items[start:end])
        start = end
    return out


def ddmin(
    items: list[T],
    removable: Callable[[list[T]], list[int]],
    test: Callable[[list[T]], list[T] | None],
    deadline: float | None = None,
    on_progress: Callable[[list[T]], None] | None = None,
) -> tuple[list[T], bool]:
    """Zeller's ddmin over the removable items; True when it ended 1-minimal.

    ``removable(items)`` lists the indices that may go (the others always stay);
    ``test(candidate)`` returns the items a passing candidate comes down to (it
    may cut more, e.g. after the violation), or None when it fails.
    """
    n = 2
    rem = removable(items)
    while rem:
        if deadline is not None and time.perf_counter() > deadline:
            return items, False
        chunks = _chunks(rem, min(n, len(rem)))
        current = items

        def without(drop: set[int], current: list[T] = current) -> list[T]:
            return [x for k, x in enumerate(current) if k not in drop]

        kept = None
        if len(chunks) > 1:
            for c in chunks:  # keep one chunk only
                kept = test(without(set(rem) - set(c)))
                if kept is not None:
                    n = 2
                    break
        if kept is None:
            for c in chunks:  # remove one chunk
                kept = test(without(set(c)))
                if kept is not None:
                    n = max(n - 1, 2)
                    break
        if kept is not None:
            items = kept
            rem = removable(items)
            if on_progress is not None:
                on_progress(items)
            continue
        if n >= len(rem):
            return items, True
        n = min(len(rem), 2 * n)
    return items, True


# ---------------------------------------------------------------- the runner


class Runner(Generic[U]):
    """Runs candidates (lists of units) from the initial state, with a prefix cache.

    ``expand(state, unit)`` gives the small steps one unit (an iteration's
    environment choice) makes from ``state``.  Two candidates that share their
    first k units share the states and monitor ghosts after them, so a test
    re-executes only its tail.
    """

    def __init__(
        self,
        trace: Trace,
        model: Model,
        expand: Callable[[State, U], list[tuple[Action, State]]],
    ) -> None:
        self.trace = trace
        self.monitor = monitor_for(trace, model)
        self.expand = expand
        self.tests = 0
        self.last: list[Action] = []
        self._prev: list[U] = []
        self._snaps: list[tuple[State, Ghost, tuple[Action, ...]]] = []

    def run(self, units: Sequence[U]) -> tuple[int, list[Action]] | None:
        """(units used, small steps up to the violation) if ``units`` violate, else None."""
        self.tests += 1
        name = self.trace.property
        common = 0
        limit = min(len(units), len(self._prev))
        while common < limit and units[common] == self._prev[common]:
            common += 1
        if not self._snaps:
            s0 = self.trace.initial
            if name in self.monitor.violations_at_start(s0):
                return 0, []
            self._snaps = [(s0, self.monitor.init(s0), ())]
        self._snaps = self._snaps[: common + 1]
        self._prev = list(units[:common])
        state, ghost, acts = self._snaps[-1]
        for k in range(common, len(units)):
            for action, post in self.expand(state, units[k]):
                ghost, bad = self.monitor.step(ghost, state, action, post)
                acts = (*acts, action)
                state = post
                if name in bad:
                    self.last = list(acts)
                    return k + 1, list(acts)
            self._prev.append(units[k])
            self._snaps.append((state, ghost, acts))
        return None


def _all_indices(items: list[Any]) -> list[int]:
    return list(range(len(items)))


# ---------------------------------------------------------- environment level

#: (iteration, kind, what): kind "iteration" (what: its Choice, distances included),
#: "link" (a pair), "arrive" or "silence" (a robot).
Atom = tuple[int, str, Any]


def atoms_of(choices: Sequence[Choice]) -> list[Atom]:
    out: list[Atom] = []
    for k, c in enumerate(choices):
        out.append((k, "iteration", c))
        out += [(k, "silence", r) for r in sorted(c.silence)]
        out += [(k, "link", lk) for lk in c.links]
        out += [(k, "arrive", r) for r in sorted(c.arrivals)]
    return out


def choices_of(atoms: Sequence[Atom]) -> list[Choice]:
    """The iterations the atoms describe; the choices of a removed iteration go with it."""
    base: dict[int, Choice] = {}
    parts: dict[int, dict[str, list[Any]]] = {}
    for k, kind, what in atoms:
        slot = parts.setdefault(k, {"link": [], "arrive": [], "silence": []})
        if kind == "iteration":
            base[k] = what
        else:
            slot[kind].append(what)
    return [
        replace(
            base[k],
            links=tuple(sorted(p["link"])),
            arrivals=frozenset(p["arrive"]),
            silence=frozenset(p["silence"]),
        )  # fmt: skip
        for k, p in sorted(parts.items())
        if k in base
    ]


def choice_runner(trace: Trace, profile: Profile, env: Environment) -> Runner[Choice]:
    """Units are iterations, re-expanded from their environment choices."""
    ex = Expander(profile, trace.params, env)
    return Runner(trace, ex.model, ex.iteration)


def _removable_atoms(atoms: list[Atom]) -> list[int]:
    return [k for k, a in enumerate(atoms) if a[1] != "iteration"]


# ------------------------------------------------------------- protocol runs


def _states(model: Model, initial: State, actions: Sequence[Action]) -> list[State]:
    states = [initial]
    for a in actions:
        states.append(model.step(states[-1], a))
    return states


def _rederive(trace: Trace, profile: Profile, states: Sequence[State]) -> str | None:
    env = environment(trace, states)
    again, _ = expand(env, profile, trace.params, trace.initial)
    for k, a in enumerate(trace.actions):
        if k >= len(again) or again[k] != a:
            got = "nothing more" if k >= len(again) else describe_action(again[k])
            return f"step {k} is {describe_action(a)} where the protocol's turn order gives {got}"
    return None


def protocol_problem(trace: Trace, profile: Profile) -> str | None:
    """None when ``trace`` is a run the protocol can make, else why not (one phrase).

    A protocol run is one whose small steps are exactly what its own environment
    (the links, arrivals, silences and distances of each iteration,
    :func:`~mrtm.traces.environment.environment`) re-derives with
    :func:`mrtm.model.iteration_steps`, no-op steps dropped; a last iteration cut
    at the violation is a prefix of its re-derivation.  Raises
    :class:`~mrtm.traces.format.TraceError` when the actions do not replay.
    """
    return _rederive(trace, profile, verify_digests(trace, profile))


# ---------------------------------------------------------------------- shrink


def shrink(
    trace: Trace,
    rule: str | None = None,
    mode: str = "fair",
    budget: float | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> ShrinkResult:
    """A shorter protocol run violating the same property, from ``trace``.

    1-minimal (see the module docstring) unless the budget stopped it.  Raises
    :class:`~mrtm.model.ConfigError` when the trace does not reproduce its
    violation (nothing to keep), has no actions, or is not a protocol run and the
    re-expansion of its environment does not violate the property either.
    """
    if mode not in MODES:
        raise ConfigError(f"shrink mode must be one of {list(MODES)}, got {mode!r}")
    t0 = time.perf_counter()
    profile = trace_profile(trace, rule)
    if not trace.actions:
        raise ConfigError(f"{trace.source}: no actions; nothing to shrink")
    rep = replay(trace, rule=rule)
    if rep.violated_at is None:
        raise ConfigError(
            f"{trace.source}: {trace.property} is not violated on replay; nothing to shrink"
        )
    cut = replace(trace, actions=trace.actions[: rep.violated_at + 1],
                  digests=trace.digests[: rep.violated_at + 1])  # fmt: skip
    total = len(cut.actions)
    deadline = None if budget is None else t0 + budget
    notes: list[str] = []
    actions, minimal, tests = _shrink(cut, profile, mode, deadline, progress, notes)
    if progress is not None:
        progress(total - len(actions), total)
    how = f"{trace.method}; shrunk ({mode}) by ddmin from {total} to {len(actions)} actions"
    out = with_actions(
        trace, profile, actions, len(actions) - 1, method=how,
        note=(trace.note + "; " if trace.note else "") + f"shrunk (mrtm shrink --mode {mode})",
    )  # fmt: skip
    _recheck(out, profile, rule)
    return ShrinkResult(out, total, tests, time.perf_counter() - t0, minimal, mode, tuple(notes))


def _recheck(out: Trace, profile: Profile, rule: str | None) -> None:
    """The result replays, reproduces at its last step, and is a protocol run."""
    rep = replay(out, rule=rule)
    problem = None if rep.reproduced else f"{out.property} does not reproduce on replay"
    problem = problem or protocol_problem(out, profile)
    if problem is not None:  # only a rule that is not a function of its inputs gets here
        raise ConfigError(
            f"{out.source}: the shrunk trace fails its re-check ({problem}); is the rule "
            "deterministic?"
        )


def _shrink(
    trace: Trace,
    profile: Profile,
    mode: str,
    deadline: float | None,
    progress: Callable[[int, int], None] | None,
    notes: list[str],
) -> tuple[list[Action], bool, int]:
    states = verify_digests(trace, profile)
    env = environment(trace, states)
    runner = choice_runner(trace, profile, env)
    model = runner.monitor.model
    start = runner.run(list(env.choices))
    problem = _rederive(trace, profile, states)
    if problem is not None:
        if start is None:
            raise ConfigError(
                f"{trace.source}: not a run of the protocol ({problem}; mrtm.model."
                f"iteration_steps, from the trace's own links, arrivals and silences), and that "
                f"protocol run does not violate {trace.property}: no protocol run to shrink to"
            )
        notes.append(
            f"not a run of the protocol ({problem}); shrank the protocol run of its links, "
            f"arrivals and silences instead ({len(start[1])} steps up to the violation)"
        )
    assert start is not None  # a protocol run re-derives itself, violation included
    # ``bound``: no candidate may be longer than this (the start, then in ``all``'s
    # extra rounds the current length); ``now``: the length of the current
    # candidate (ddmin adopts every passing candidate at once).
    bound, now = len(start[1]), len(start[1])
    total = len(trace.actions)

    def passes(hit: tuple[int, list[Action]] | None) -> bool:
        """Violated (the runner said so), not longer than ``bound``, and a protocol run."""
        nonlocal now
        if hit is None or len(hit[1]) > bound:
            return False
        cand = replace(trace, actions=tuple(hit[1]), digests=())
        if _rederive(cand, profile, _states(model, trace.initial, hit[1])) is not None:
            return False
        now = len(hit[1])
        return True

    def iterations(candidate: list[Choice]) -> list[Choice] | None:
        hit = runner.run(candidate)
        return candidate[: hit[0]] if hit is not None and passes(hit) else None

    def choices(atoms: list[Atom]) -> list[Atom] | None:
        cs = choices_of(atoms)
        hit = runner.run(cs)
        return atoms_of(cs[: hit[0]]) if hit is not None and passes(hit) else None

    def report(items: list[Any]) -> None:
        if progress is not None:
            progress(total - len(runner.last), total)

    kept = list(env.choices)[: start[0]]
    finest: Callable[[list[Atom]], list[int]] = _removable_atoms
    while True:  # fair: one round; all: rounds until one removes nothing
        before = atoms_of(kept)
        kept, minimal = ddmin(kept, _all_indices, iterations, deadline, report)
        if minimal:
            atoms, minimal = ddmin(atoms_of(kept), finest, choices, deadline, report)
            kept = choices_of(atoms)
        if mode == "fair" or not minimal or (finest is _all_indices and atoms_of(kept) == before):
            break
        finest, bound = _all_indices, now  # never longer than the round before
    hit = runner.run(kept)
    assert hit is not None and passes(hit)
    return hit[1], minimal, runner.tests


__all__ = [
    "MODES",
    "ShrinkResult",
    "ddmin",
    "first_violation",
    "protocol_problem",
    "shrink",
]
