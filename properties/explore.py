"""Bounded exhaustive search (breadth first) over any Stateright-style model.

A model exposes ``init_states()``, ``actions(state)`` and ``next_state(state,
action)``; if it also has ``steps(state, action)`` (a list of ``(small action,
state)`` pairs, as :class:`~mrtm.properties.iteration.IterationModel` has), the
monitors see every small step and a counterexample is a list of the model's
small-step actions.  Breadth first, so the first counterexample found for a
property is a shortest one (in the model's steps).

The budgets are counts (depth, distinct states), so a search visits the same states
in the same order on every machine; the wall-clock ``deadline`` is a cap that can
only stop a search early, and a stopped search says so (``capped``): whoever reads
its result must then leave undecided what it did not finish.

With :func:`abstract_key` the visited set is finite: timestamps are kept as ages
relative to the clock, and ages the rules cannot tell apart are merged, so that a
search can *exhaust* a scenario (no new state at some depth: every reachable state
was seen).
"""

from __future__ import annotations

import copy
import dataclasses
import time
from collections.abc import Callable, Hashable, Sequence
from dataclasses import dataclass, field
from typing import Any, NamedTuple, Protocol

from mrtm.model import NO_TIME, Action, State

from .monitors import Ghost, Monitor, Observations


class StatefulModel(Protocol):
    def init_states(self) -> list[State]: ...

    def actions(self, state: State) -> Sequence[Any]: ...

    def next_state(self, state: State, action: Any) -> State: ...


@dataclass(frozen=True)
class Found:
    """A counterexample: the small-step actions from ``initial``; ``step`` violates."""

    property: str
    initial: State
    actions: tuple[Action, ...]
    step: int
    depth: int  # in the searched model's steps (iterations)
    loop: int | None = None  # a lasso: actions[loop:] repeat forever


@dataclass
class SearchResult:
    found: dict[str, Found] = field(default_factory=dict)
    depth: int = 0  # every path of this many steps was explored
    states: int = 0
    transitions: int = 0  # (state, environment choice) pairs expanded
    exhausted: bool = False  # no new state at the last level: the space is covered
    capped: bool = False  # the wall-clock cap stopped the search before its budget
    # the first (state, environment choice) at which another member of the state's
    # class stepped to another key or other violations: the abstraction is not exact
    inexact: tuple[State, Any] | None = None
    seconds: float = 0.0
    obs: Observations = field(default_factory=Observations)


def _substeps(model: Any, state: State, action: Any) -> list[tuple[Action, State]]:
    steps = getattr(model, "steps", None)
    if steps is not None:
        return list(steps(state, action))
    return [(action, model.next_state(state, action))]


def _key(state: State, ghost: Ghost) -> Hashable:
    # The links are rewritten at the start of every iteration: states that differ only
    # in them behave alike from here on (the ghost keeps what the links mattered for).
    return (State(state.robots, state.clock, ()), ghost)


class GhostKey(NamedTuple):
    """The monitors' part of :func:`abstract_key` (the :class:`Ghost`, abstracted)."""

    retired: tuple[tuple[int, int, int], ...]  # (holder, owner, age code)
    idle_wait: tuple[int, ...]  # capped at the deadlock bound + 1
    busy: tuple[bool, ...]
    window: int  # capped at the largest consistency bound
    window_links: tuple[tuple[int, int], ...]
    task_changed: bool
    unstable: bool
    working: bool


class AbstractKey(NamedTuple):
    """A key of :func:`abstract_key`: per robot ``(schedule, energy, carrying, alive,
    arrived, silent)``, a schedule's receipts as ``(task, location, prev_location, age
    code, priority, distance)``; then the ghost."""

    robots: tuple[tuple[Any, ...], ...]
    ghost: GhostKey


_KEY_SCHEDULE = 0  # a robot's schedule in AbstractKey.robots[i]
_KEY_TASK = 0  # a receipt's task in it


def abstract_key(
    threshold: int, wait_cap: int, window_cap: int
) -> Callable[[State, Ghost], AbstractKey]:
    """A key under which states the rules and monitors cannot tell apart coincide.

    Timestamps become ages ``clock - ts``; ages above ``threshold + 1`` are replaced
    by ``threshold + 2 + rank`` among the distinct ages above it, so their order (and
    equalities) is kept but not their distance.  This is exact for rules that read
    time only by comparing timestamps with one another and ages with the threshold
    (every built-in rule: ``tests/test_exhaustive.py`` checks, on every reachable
    state, that the successors' keys do not depend on which member of a key's class
    is stepped).  The monitors' counters are capped where their tests saturate
    (``wait_cap``: the deadlock bound + 1; ``window_cap``: the largest consistency
    bound).  The clock and the links (rewritten every iteration) are dropped.
    """
    cap = threshold + 1

    def key(state: State, ghost: Ghost) -> Hashable:
        clock = state.clock
        ages = {clock - r.timestamp for rs in state.robots for r in rs.schedule}
        ages.update(clock - ts for _, _, ts in ghost.retired)
        ages.discard(clock - NO_TIME)
        old = sorted(a for a in ages if a > cap)
        code = {a: cap + 1 + k for k, a in enumerate(old)}

        def age(ts: int) -> int:
            if ts == NO_TIME:  # an absolute time rules write: keep it apart, its age capped
                return -1 - min(clock - NO_TIME, cap + 1)
            a = clock - ts
            return a if a <= cap else code[a]

        robots = tuple(
            (
                tuple(
                    (r.task, r.location, r.prev_location, age(r.timestamp), r.priority, r.distance)
                    for r in rs.schedule
                ),
                rs.energy,
                rs.carrying,
                rs.alive,
                rs.arrived,
                rs.silent,
            )
            for rs in state.robots
        )
        g = GhostKey(
            tuple((h, o, age(ts)) for h, o, ts in ghost.retired),
            tuple(min(w, wait_cap) for w in ghost.idle_wait),
            ghost.busy,
            min(ghost.window, window_cap),
            ghost.window_links,
            ghost.task_changed,
            ghost.unstable,
            ghost.working,
        )
        return AbstractKey(robots, g)

    return key


def class_member(
    state: State, ghost: Ghost, cap: int, shift: int = 5, stretch: int = 3
) -> tuple[State, Ghost]:
    """Another member of ``state``'s class under :func:`abstract_key` (ages above
    ``cap`` are ranked): ages beyond ``cap`` spread ``stretch`` apart and, once the age
    of ``NO_TIME`` (an absolute time) is beyond ``cap`` too, the clock shifted by
    ``shift``.  An exact abstraction steps both to one key."""
    clock = state.clock
    ages = {clock - r.timestamp for rs in state.robots for r in rs.schedule}
    ages |= {clock - ts for _, _, ts in ghost.retired}
    rank = {a: k for k, a in enumerate(sorted(a for a in ages if a > cap))}
    # (with no age beyond cap there is nothing to stretch; otherwise the shift keeps
    # every stretched time above NO_TIME)
    shift = shift + stretch * (len(rank) + 1) if clock - NO_TIME > cap else 0

    def ts(t: int) -> int:
        if t == NO_TIME:  # an absolute time: it does not move
            return t
        a = clock - t
        return t + shift - (stretch * (rank[a] + 1) if a > cap else 0)

    robots = tuple(
        dataclasses.replace(
            rs,
            schedule=type(rs.schedule)(
                tuple(dataclasses.replace(r, timestamp=ts(r.timestamp)) for r in rs.schedule)
            ),
        )
        for rs in state.robots
    )
    retired = tuple((h, o, ts(t)) for h, o, t in ghost.retired)
    return State(robots, clock + shift, state.links), dataclasses.replace(ghost, retired=retired)


def waiting(key: AbstractKey, robot: int) -> bool:
    """Under :func:`abstract_key`: has ``robot`` waited, IDLE under the deadlock
    condition, through the iteration that ended in this state?"""
    return key.ghost.idle_wait[robot] >= 1


def stably_disagreeing(key: AbstractKey, n: int) -> bool:
    """Under :func:`abstract_key`: did the links stay the same connected graph through
    the iteration that ended here and the one before it (the monitor's stable window
    is running and did not restart), while some robot believes another's task to be
    what it is not (``monitors.agree`` fails)?

    A cycle of such states keeps one link graph throughout, so the window grows until
    the monitor's bound: a cycle whose links change every iteration restarts the
    window each time, and the bounded monitor never fires on it (the key must cap the
    window at 2 or more)."""
    if key.ghost.window < 2:  # the stable window (capped count of stable iterations)
        return False
    robots = key.robots
    return any(
        robots[h][_KEY_SCHEDULE][m][_KEY_TASK] != robots[m][_KEY_SCHEDULE][m][_KEY_TASK]
        for h in range(n)
        for m in range(n)
    )


def bfs(
    model: Any,
    monitor: Monitor,
    max_depth: int | None,
    deadline: float,
    max_states: int = 200_000,
    key: Callable[[State, Ghost], Hashable] = _key,
    stop_when: Callable[[dict[str, Found]], bool] | None = None,
    graph: Graph | None = None,
    member: Callable[[State, Ghost], tuple[State, Ghost]] | None = None,
) -> SearchResult:
    """Explore every path of up to ``max_depth`` steps (``None``: until exhausted), at
    most ``max_states`` distinct states; ``deadline`` (``time.perf_counter()``) caps it.

    ``graph``, if given, receives the explored transition graph (for :func:`find_lasso`).
    ``member``, if given, maps a state to another member of its class under ``key``:
    each expansion is repeated on it, and the first difference (successor key or
    violations) is recorded in ``inexact`` (the check that the abstraction is exact
    for this model, on every transition the search takes; it doubles the work).
    """
    t0 = time.perf_counter()
    res = SearchResult(obs=monitor.obs)
    twin_monitor = copy.copy(monitor)  # the twins' observations are not the search's
    twin_monitor.obs = Observations()
    parents: dict[Hashable, tuple[Hashable | None, Any, State]] = {}
    frontier: list[tuple[State, Ghost, Hashable]] = []
    for s in model.init_states():
        g = monitor.init(s)
        k = key(s, g)
        parents[k] = (None, None, s)
        frontier.append((s, g, k))
        for name in monitor.violations_at_start(s):
            res.found.setdefault(name, Found(name, s, (), -1, 0))

    def path(k: Hashable) -> tuple[State, list[Any]]:
        envs = []
        while True:
            parent, env, s = parents[k]
            if parent is None:
                return s, envs[::-1]
            envs.append(env)
            k = parent

    stopped = False
    depth = 0
    while max_depth is None or depth < max_depth:
        depth += 1
        nxt: list[tuple[State, Ghost, Hashable]] = []
        for s, g, k in frontier:
            if len(parents) > max_states:
                stopped = True
                break
            if time.perf_counter() > deadline:
                stopped = res.capped = True
                break
            twin = member(s, g) if member is not None and res.inexact is None else None
            for env in model.actions(s):
                res.transitions += 1
                g2 = g
                state = s
                viol: list[tuple[str, int]] = []
                every_bad: set[str] = set()
                subs = _substeps(model, s, env)
                for idx, (action, post) in enumerate(subs):
                    g2, bad = monitor.step(g2, state, action, post)
                    viol += [(b, idx) for b in bad if b not in res.found]
                    every_bad.update(bad)
                    state = post
                if twin is not None and res.inexact is None:
                    tw_s, tw_g, tw_bad = twin[0], twin[1], set()
                    for action, post in _substeps(model, twin[0], env):
                        tw_g, bad = twin_monitor.step(tw_g, tw_s, action, post)
                        tw_bad.update(bad)
                        tw_s = post
                    if key(tw_s, tw_g) != key(state, g2) or tw_bad != every_bad:
                        res.inexact = (s, env)
                for name, idx in viol:
                    if name in res.found:
                        continue
                    init, envs = path(k)
                    actions = _flatten(model, init, [*envs, env])
                    offset = len(actions) - len(subs)
                    res.found[name] = Found(name, init, tuple(actions), offset + idx, depth)
                k2 = key(state, g2)
                if graph is not None:
                    graph.edges.setdefault(k, []).append((env, k2))
                if k2 not in parents:
                    parents[k2] = (k, env, state)
                    nxt.append((state, g2, k2))
            if stop_when is not None and stop_when(res.found):
                stopped = True
                break
        if stopped:
            break
        res.depth = depth
        frontier = nxt
        if not frontier:
            res.exhausted = True
            break
    res.states = len(parents)
    res.seconds = time.perf_counter() - t0
    if graph is not None:
        graph.parents = parents
    return res


def reachable(
    model: Any, key: Callable[[State], Hashable], max_depth: int | None = None
) -> tuple[list[Hashable], tuple[int, ...], int]:
    """The model's own reachable states, without monitors, breadth first:
    ``(keys in discovery order, distinct states up to each depth, transitions)``.

    The reference the compiled explorer
    (:func:`mrtm.reference_impl.statespace.explore_space`) is checked against.
    """
    s0 = model.init_states()[0]
    order = [key(s0)]
    seen = set(order)
    frontier, levels, transitions, depth = [s0], [1], 0, 0
    while frontier and (max_depth is None or depth < max_depth):
        depth += 1
        nxt = []
        for s in frontier:
            for env in model.actions(s):
                transitions += 1
                t = model.next_state(s, env)
                k = key(t)
                if k not in seen:
                    seen.add(k)
                    order.append(k)
                    nxt.append(t)
        frontier = nxt
        levels.append(len(order))
    return order, tuple(levels), transitions


@dataclass
class Graph:
    """The transition graph of a search (keys, environment choices), for liveness."""

    edges: dict[Hashable, list[tuple[Any, Hashable]]] = field(default_factory=dict)
    parents: dict[Hashable, tuple[Hashable | None, Any, State]] = field(default_factory=dict)


@dataclass(frozen=True)
class Lasso:
    """An infinite run: ``prefix`` environment choices from the initial state, then
    ``cycle`` repeated forever (the state after the cycle has the key of the state
    before it)."""

    initial: State
    prefix: tuple[Any, ...]
    cycle: tuple[Any, ...]


def find_lasso(graph: Graph, holds: Callable[[Hashable], bool]) -> Lasso | None:
    """A reachable cycle all of whose states satisfy ``holds`` (an SCC of the explored
    graph restricted to them), with the shortest prefix to it; ``None`` if there is none.

    Only meaningful on an exhausted search: otherwise a cycle may run through states
    the search did not expand.
    """
    import networkx as nx

    order = {k: n for n, k in enumerate(graph.parents)}  # discovery order: deterministic
    sub = nx.DiGraph()
    for k, outs in graph.edges.items():
        if holds(k):
            for _env, k2 in outs:
                if holds(k2):
                    sub.add_edge(k, k2)
    best: Hashable | None = None
    for comp in nx.strongly_connected_components(sub):
        entry = min(comp, key=order.__getitem__)
        if len(comp) == 1 and not sub.has_edge(entry, entry):
            continue
        if best is None or order[entry] < order[best]:
            best, members = entry, comp
    if best is None:
        return None
    # the cycle: breadth first inside the component, from the entry back to it
    back: dict[Hashable, tuple[Hashable, Any]] = {}
    frontier, cycle = [best], None
    while frontier and cycle is None:
        nxt = []
        for k in frontier:
            for env, k2 in graph.edges.get(k, []):
                if k2 == best:
                    cycle = [env]
                    while k != best:
                        k, e = back[k]
                        cycle.append(e)
                    cycle.reverse()
                    break
                if k2 in members and k2 not in back:
                    back[k2] = (k, env)
                    nxt.append(k2)
            if cycle is not None:
                break
        frontier = nxt
    assert cycle is not None  # best lies on a cycle of its component
    prefix = []
    k = best
    while True:
        parent, env, s = graph.parents[k]
        if parent is None:
            return Lasso(s, tuple(reversed(prefix)), tuple(cycle))
        prefix.append(env)
        k = parent


def _flatten(model: Any, initial: State, envs: Sequence[Any]) -> list[Action]:
    actions: list[Action] = []
    s = initial
    for env in envs:
        for action, post in _substeps(model, s, env):
            actions.append(action)
            s = post
    return actions
