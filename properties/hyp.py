"""Hypothesis: disconnection schedules, initial configurations, a state machine.

- :func:`disconnection_schedules` draws a *chaos* phase (links flapping at random,
  partitions into components held for a few iterations, a robot going silent for
  good, arrivals in any order) followed by a *healing* phase (one connected graph
  held, no arrivals, so that the ``eventually`` properties have a stable window).
- :func:`configurations` draws a distance table (ties on purpose).
- :func:`search` asks Hypothesis for the smallest schedule violating a property
  (``hypothesis.find``), one property set at a time.
- :func:`state_machine` builds a ``RuleBasedStateMachine`` over the model's
  small-step actions with the catalog's run properties as invariants.

Settings profiles: ``dev`` (few examples), ``ci`` (derandomized: the same examples
on every run and machine) and ``thorough`` (many examples); they are also
registered with Hypothesis as ``mrtm-dev``, ``mrtm-ci`` and ``mrtm-thorough``.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from itertools import combinations, permutations
from typing import Any

from hypothesis import HealthCheck, Phase, find, settings
from hypothesis import strategies as st
from hypothesis.errors import Flaky, NoSuchExample, Unsatisfiable
from hypothesis.internal.conjecture import engine as _hypothesis_engine
from hypothesis.stateful import RuleBasedStateMachine, invariant, precondition, rule

from mrtm.model import (
    TRAVEL_TASKS,
    Act,
    Action,
    Arrive,
    Drain,
    Exchange,
    Expire,
    Heartbeat,
    LinkDown,
    LinkUp,
    Model,
    Params,
    Profile,
    Silence,
    State,
    Tick,
)

from .explore import Found
from .iteration import Env, IterationModel, Scenario, distance_table
from .monitors import Monitor, Observations

# Every phase but explain: it annotates a failure's report (which arguments could
# vary) and re-runs the shrunk example dozens of times to do so, 3-4x the cost of
# finding and shrinking it (authors' owner_authority: 13 s instead of 5 s).  It
# could adopt a smaller failing example it meets; on every search mrtm pins it
# found none (the same counterexamples with and without it).
_PHASES = tuple(p for p in Phase if p is not Phase.explain)

_COMMON: dict[str, Any] = {
    "database": None,
    "phases": _PHASES,
    "deadline": None,
    "suppress_health_check": list(HealthCheck),
    "report_multiple_bugs": False,
}

SETTINGS: dict[str, settings] = {
    "dev": settings(max_examples=60, **_COMMON),
    "ci": settings(max_examples=250, derandomize=True, **_COMMON),
    "thorough": settings(max_examples=3000, **_COMMON),
}
for _name, _s in SETTINGS.items():
    settings.register_profile(f"mrtm-{_name}", _s)

# Hypothesis stops shrinking after 300 s of wall-clock time (made monkeypatchable for
# this): on a slow or loaded machine a counterexample would come out longer.  mrtm's
# results must not depend on the clock, so shrinking is bounded by Hypothesis's count
# of shrinks (MAX_SHRINKS) alone; mrtm check's own cap (--budget) still applies.
_hypothesis_engine.MAX_SHRINKING_SECONDS = 10**9


def get_settings(name: str) -> settings:
    from mrtm.model import UnknownNameError

    try:
        return SETTINGS[name]
    except KeyError:
        raise UnknownNameError("settings profile", name, SETTINGS) from None


# ------------------------------------------------------------------ strategies


@dataclass(frozen=True)
class DisconnectionSchedule:
    """A drawn disconnection schedule: the iterations' environment choices."""

    distances: tuple[tuple[float, ...], ...]
    envs: tuple[Env, ...]
    heal_from: int  # index of the first healing iteration


def configurations(n: int, n_treasures: int) -> st.SearchStrategy[tuple[tuple[float, ...], ...]]:
    """Robot-to-treasure distance tables; values from {0.5, 1.0, 1.5} (ties on purpose)."""
    row = st.tuples(*[st.sampled_from((1.0, 0.5, 1.5)) for _ in range(n_treasures)])
    return st.tuples(*[row for _ in range(n)])


def _partition_links(n: int, labels: Sequence[int]) -> tuple[tuple[int, int], ...]:
    return tuple((a, b) for a, b in combinations(range(n), 2) if labels[a] == labels[b])


@st.composite
def disconnection_schedules(
    draw: Any,
    n: int,
    n_treasures: int = 1,
    max_segments: int = 5,
    heal: tuple[int, int] = (4, 8),
    allow_silence: bool = True,
) -> DisconnectionSchedule:
    """A chaos phase of segments, then a healing phase on one connected graph."""
    pairs = list(combinations(range(n), 2))
    robots = st.integers(0, n - 1)
    envs: list[Env] = []
    silence_at = None
    silent_robot = 0
    if allow_silence and draw(st.booleans()):
        silence_at = draw(st.integers(0, 6))
        silent_robot = draw(robots)
    for _ in range(draw(st.integers(0, max_segments))):
        kind = draw(st.sampled_from(("flapping", "partition")))
        length = draw(st.integers(1, 4))
        labels = draw(st.lists(st.integers(0, 2), min_size=n, max_size=n))
        for _ in range(length):
            if kind == "flapping":
                links = tuple(sorted(draw(st.sets(st.sampled_from(pairs)))))
            else:
                links = _partition_links(n, labels)
            arrivals = draw(st.frozensets(robots))
            envs.append(Env(links, arrivals))
    heal_from = len(envs)
    tree = draw(st.sampled_from(("complete", "path")))
    healed = tuple(pairs) if tree == "complete" else tuple((k, k + 1) for k in range(n - 1))
    for _ in range(draw(st.integers(*heal))):
        envs.append(Env(healed))
    if silence_at is not None and silence_at < len(envs):
        e = envs[silence_at]
        envs[silence_at] = Env(e.links, e.arrivals, frozenset({silent_robot}))
    return DisconnectionSchedule(draw(configurations(n, n_treasures)), tuple(envs), heal_from)


# ---------------------------------------------------------------------- search


@dataclass
class HypResult:
    found: dict[str, Found] = field(default_factory=dict)
    examples: int = 0
    seconds: float = 0.0
    obs: Observations = field(default_factory=Observations)
    exhausted_budget: bool = False


def run_schedule(
    profile: Profile,
    params: Params,
    sched: DisconnectionSchedule,
    monitor_args: dict[str, Any],
    monitor_memo: dict[Any, Any] | None = None,
) -> tuple[IterationModel, State, list[Action], dict[str, int], Monitor]:
    """Execute a drawn schedule; return the run and the first violating step per property.

    ``monitor_memo``: the steps the runs of other schedules monitored (with the same
    ``monitor_args``).  The model's steps are not shared between runs: a rule that
    is not a function must show as flaky to Hypothesis, not be hidden by a memo.
    """
    n = params.n_robots
    sc = Scenario("hypothesis", params, distance_table(n, sched.distances, params.n_chargers))
    im = IterationModel.of(profile, sc)
    mon = Monitor(im.model, memo=monitor_memo, **monitor_args)
    s = im.init_states()[0]
    ghost = mon.init(s)
    actions: list[Action] = []
    first: dict[str, int] = {}
    for env in sched.envs:
        for action, post in im.steps(s, env):
            ghost, bad = mon.step(ghost, s, action, post)
            for name in bad:
                first.setdefault(name, len(actions))
            actions.append(action)
            s = post
    return im, im.init_states()[0], actions, first, mon


class _OutOfTime(Exception):
    """The search budget ran out inside Hypothesis's ``find``."""


def search(
    profile: Profile,
    params: Params,
    properties: Sequence[str],
    settings_name: str = "ci",
    deadline: float | None = None,
    monitor_args: dict[str, Any] | None = None,
    max_segments: int = 5,
) -> HypResult:
    """Shrunk counterexamples for ``properties`` from Hypothesis disconnection schedules."""
    t0 = time.perf_counter()
    margs = dict(monitor_args or {})
    margs.setdefault("properties", list(properties))
    res = HypResult()
    todo = set(properties)
    base = get_settings(settings_name)
    strategy = disconnection_schedules(params.n_robots, params.n_treasures, max_segments)

    hits: list[DisconnectionSchedule] = []
    monitor_memo: dict[Any, Any] = {}

    def violates(sched: DisconnectionSchedule) -> bool:
        res.examples += 1
        if deadline is not None and time.perf_counter() > deadline:
            # Answering False for an input that was True makes Hypothesis raise
            # FlakyFailure; stop the search instead and keep the last hit.
            res.exhausted_budget = True
            raise _OutOfTime
        *_, first, mon = run_schedule(profile, params, sched, margs, monitor_memo)
        res.obs.merge(mon.obs)
        hit = bool(todo & set(first))
        if hit:
            hits.append(sched)  # during shrinking, the latest hit is the smallest so far
        return hit

    while todo:
        if deadline is not None and time.perf_counter() > deadline:
            res.exhausted_budget = True
            break
        hits.clear()
        try:
            sched = find(strategy, violates, settings=base)
        except (NoSuchExample, Unsatisfiable):
            break
        except (_OutOfTime, Flaky):
            if not hits:
                break
            sched = hits[-1]
        _im, init, actions, first, _mon = run_schedule(profile, params, sched, margs, monitor_memo)
        hit = todo & set(first)
        if not hit:  # the deadline cut the search while shrinking
            break
        for name in sorted(hit):
            res.found[name] = Found(name, init, tuple(actions), first[name], len(sched.envs))
            todo.discard(name)
    res.seconds = time.perf_counter() - t0
    return res


# ---------------------------------------------------------------- state machine


class Violation(AssertionError):
    """A run property violated by the state machine's last step; ``trace`` are the model
    actions from the initial state (the shrunk run when Hypothesis reports it)."""

    def __init__(self, properties: Sequence[str], trace: Sequence[Action]) -> None:
        self.properties = list(properties)
        self.trace = list(trace)
        super().__init__(f"{self.properties} violated after {self.trace!r}")


def state_machine(
    profile: Profile, params: Params, properties: Sequence[str] | None = None
) -> type[RuleBasedStateMachine]:
    """A ``RuleBasedStateMachine`` over the model's small-step actions.

    Its invariant is "no run property in ``properties`` is violated by the last step"
    (:class:`Violation`); the failing run Hypothesis shrinks to is a list of model
    actions.  Pass safety properties: the ``eventually`` ones count iterations, and
    in a free interleaving a robot need not get a turn between two ticks.

    The rules are shaped so that the interleavings that break a merge rule are
    likely.  A first design (one rule per action, ``tick()`` the only rule without
    arguments, separate link rules, ``silence`` as likely as any rule) did not find
    ``printed``'s 4-step double pick in 300 examples: Hypothesis orders rules with no
    arguments first and favours the first rule when it makes simple choices, so 57%
    of all steps were ticks; a robot went silent about twice a run, after which it
    has no links; and a double pick needs both robots to act *before they ever
    exchange* (with one treasure, the one that hears of the other's pick stays
    IDLE), which separate ``LinkUp`` and ``Exchange`` rules made rare: only 53
    exchanges in the 300 runs happened while both robots were picking.  Now:

    - ``act(i)`` is the first rule (every rule takes an argument), and ``all_act``
      lets every robot act in a drawn order in one rule: decisions taken apart;
    - ``talk(i, j)`` is two robots meeting: ``LinkUp`` if they are not linked, then
      ``Exchange(i, j)`` (ordered pairs, so both directions);
    - going silent and dropping a link are one ``environment`` rule, enabled while
      no robot is silent; ``arrive`` draws a travelling robot; ``tick`` advances 1 or 2.

    With the ``ci`` settings this finds ``printed``'s double pick and shrinks it to
    ``Act(0), Act(1), LinkUp(0, 1), Exchange(0, 1)``, and ``authors``' owner
    authority violation in 5-6 steps (``tests/test_hyp_machine.py``, also on
    random seeds).
    """
    model = Model(params, profile)
    n = params.n_robots
    robots = st.integers(0, n - 1)
    ordered = list(permutations(range(n), 2))
    talks = st.sampled_from(ordered) if n > 1 else st.nothing()
    disturbances = [LinkDown(*p) for p in combinations(range(n), 2)] + [
        Silence(k) for k in range(n)
    ]

    class ProtocolMachine(RuleBasedStateMachine):
        def __init__(self) -> None:
            super().__init__()
            self.monitor = Monitor(model, properties)
            self.state = model.init_state()
            self.ghost = self.monitor.init(self.state)
            self.trace: list[Action] = []
            self.bad: list[str] = []

        def _do(self, action: Action) -> None:
            post = model.step(self.state, action)
            self.ghost, bad = self.monitor.step(self.ghost, self.state, action, post)
            self.bad = self.bad or bad
            self.trace.append(action)
            self.state = post

        def _run(self, *actions: Action) -> None:
            self.bad = []
            for a in actions:
                self._do(a)
                if self.bad:
                    break

        @rule(i=robots)
        def act(self, i: int) -> None:
            self._run(Act(i))

        @rule(order=st.permutations(range(n)))
        def all_act(self, order: list[int]) -> None:
            self._run(*[Act(i) for i in order])

        @rule(ij=talks)
        def talk(self, ij: tuple[int, int]) -> None:
            i, j = ij
            if self.state.robots[i].silent or self.state.robots[j].silent:
                return
            first = () if self.state.linked(i, j) else (LinkUp(i, j),)
            self._run(*first, Exchange(i, j))

        @rule(i=robots, d=st.sampled_from((0.5, 1.0, 1.5)))
        def beat(self, i: int, d: float) -> None:
            self._run(Heartbeat(i, d))

        @rule(data=st.data())
        def arrive(self, data: Any) -> None:
            s = self.state
            moving = [k for k in range(n) if s.robots[k].alive and s.own(k).task in TRAVEL_TASKS]
            if moving:
                self._run(Arrive(data.draw(st.sampled_from(moving))))

        @rule(i=robots)
        def expire(self, i: int) -> None:
            self._run(Expire(i))

        @rule(i=robots, d=st.sampled_from((0.0, 1.0)))
        def drain(self, i: int, d: float) -> None:
            self._run(Drain(i, d))

        @rule(k=st.integers(1, 2))
        def tick(self, k: int) -> None:
            self._run(*[Tick()] * k)

        @precondition(lambda self: not any(r.silent for r in self.state.robots))
        @rule(what=st.sampled_from(disturbances))
        def environment(self, what: Action) -> None:
            self._run(what)

        @invariant()
        def catalog(self) -> None:
            if self.bad:
                raise Violation(self.bad, self.trace)

    ProtocolMachine.__name__ = f"ProtocolMachine_{profile.name}"
    return ProtocolMachine
