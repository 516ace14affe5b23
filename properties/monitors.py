"""Run monitors: the catalog evaluated step by step on small-step runs.

A run is an initial :class:`~mrtm.model.State` and a list of actions.  A
:class:`Monitor` walks it with a small, hashable *ghost* state (what a property
must remember: retired timestamps, how long a robot has waited, how long the
links have been stable), reports the properties violated at each step, and
records which vacuity witnesses fired.  ``Tick`` ends an iteration: the
``eventually`` properties are sampled there.

The explicit checkers put the ghost into their search state, so a state is
visited once per ghost.
"""

from __future__ import annotations

import functools
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from itertools import permutations
from typing import NamedTuple

import networkx as nx

from mrtm.model import (
    PY,
    Act,
    Action,
    Drain,
    Exchange,
    Expire,
    Heartbeat,
    LinkDown,
    LinkUp,
    Model,
    Receipt,
    SetLinks,
    Silence,
    State,
    TaskType,
    Tick,
    imposed_graph,
)

from .catalog import RUN_PROPERTIES, WITNESSES


@dataclass(frozen=True, slots=True)
class Ghost:
    """What the monitors remember between steps (hashable)."""

    retired: tuple[tuple[int, int, int], ...] = ()  # (holder, owner, retired timestamp)
    idle_wait: tuple[int, ...] = ()  # per robot: iterations IDLE under the deadlock condition
    busy: tuple[bool, ...] = ()  # per robot: left IDLE at some step of this iteration
    window: int = 0  # complete stable iterations on window_links
    window_links: tuple[tuple[int, int], ...] = ()
    task_changed: bool = False  # some own task changed in this iteration
    unstable: bool = False  # links changed after the iteration's work began
    working: bool = False  # the iteration's work (anything but link/silence steps) began


@dataclass
class Observations:
    """What fired during a search (not part of the search state)."""

    witnesses: dict[str, int] = field(default_factory=lambda: dict.fromkeys(WITNESSES, 0))
    antecedents: dict[str, int] = field(default_factory=dict)
    max_window: int = 0
    max_idle_wait: int = 0
    min_energy: float = float("inf")

    def merge(self, other: Observations) -> None:
        for k, v in other.witnesses.items():
            self.witnesses[k] = self.witnesses.get(k, 0) + v
        for k, v in other.antecedents.items():
            self.antecedents[k] = self.antecedents.get(k, 0) + v
        self.max_window = max(self.max_window, other.max_window)
        self.max_idle_wait = max(self.max_idle_wait, other.max_idle_wait)
        self.min_energy = min(self.min_energy, other.min_energy)


def diameter(n: int, links: Iterable[tuple[int, int]]) -> int | None:
    """Diameter of the link graph on robots ``0..n-1``, or None if it is not connected."""
    return _diameter(n, tuple(links))


@functools.lru_cache(maxsize=4096)  # the monitors ask at every iteration's end
def _diameter(n: int, links: tuple[tuple[int, int], ...]) -> int | None:
    g = imposed_graph(n, links)
    if n == 1:
        return 0
    if not nx.is_connected(g):
        return None
    return int(nx.diameter(g))


def deadlock_bound(threshold: int) -> int:
    """Iterations an IDLE robot may wait on an orphaned treasure (``threshold + 2``)."""
    return threshold + 2


def consistency_bound(diam: int) -> int:
    """Stable iterations after which all schedules must agree (``diam + 1``)."""
    return diam + 1


#: The most steps :meth:`Monitor._local` keeps (a bound on its memory).
_MEMO_LIMIT = 400_000


class _Local(NamedTuple):
    """The ghost-free part of a monitor step (:meth:`Monitor._local`)."""

    fired: tuple[str, ...]  # witnesses
    min_energy: float  # of the alive robots after the step
    bad: tuple[str, ...]  # state and step properties violated
    task_changed: bool  # some own task changed
    busy: tuple[bool, ...]  # per robot: not IDLE after the step
    link_step: bool
    links_changed: bool
    tick: bool
    reach: list[str]  # merge-algebra laws broken by the schedules an exchange merges


class Monitor:
    """Evaluates the run properties of the catalog on small steps.

    Parameters
    ----------
    model :
        The model whose runs are monitored (its profile supplies ``combine`` for the
        algebra reachability checks).
    properties :
        Run properties to evaluate (default: all).
    reach :
        Merge-algebra property names whose *reachability* is searched: a state in
        which two (three) robots' current schedules break the law.
    threshold :
        The expiration threshold the deadlock bound is computed from (the model's, or
        the one given when expiry is off).
    memo :
        The ghost-free results of steps already monitored, to share with monitors of
        equal arguments (the runs of one Hypothesis search).
    """

    def __init__(
        self,
        model: Model,
        properties: Sequence[str] | None = None,
        reach: Sequence[str] = (),
        threshold: int | None = None,
        memo: dict[tuple[State, Action, State], _Local] | None = None,
    ) -> None:
        self.model = model
        self.n = model.params.n_robots
        self.props = frozenset(RUN_PROPERTIES if properties is None else properties)
        self.reach = frozenset(reach)
        thr = model.params.expiration if threshold is None else threshold
        self.threshold = 3 if thr is None else thr
        self.obs = Observations()
        # shared only by monitors of equal arguments (see _local)
        self._memo = {} if memo is None else memo

    # ------------------------------------------------------------------ api
    def init(self, state: State) -> Ghost:
        self._witness(state)
        return Ghost(idle_wait=(0,) * self.n, busy=(False,) * self.n)

    def violations_at_start(self, state: State) -> list[str]:
        return self._state_violations(state)

    def step(
        self, ghost: Ghost, pre: State, action: Action, post: State
    ) -> tuple[Ghost, list[str]]:
        """The ghost after ``pre --action--> post`` and the properties violated there."""
        loc = self._local(pre, action, post)
        wit = self.obs.witnesses
        for name in loc.fired:
            wit[name] += 1
        if loc.min_energy < self.obs.min_energy:
            self.obs.min_energy = loc.min_energy
        bad = list(loc.bad)
        retired = ghost.retired
        if "no_stale_resurrection" in self.props and (retired or isinstance(action, Expire)):
            retired, stale = self._resurrection(retired, pre, action, post)
            if stale:
                bad.append("no_stale_resurrection")
        # iteration bookkeeping
        g = Ghost(
            retired,
            ghost.idle_wait,
            tuple(b or r for b, r in zip(ghost.busy, loc.busy, strict=True)),
            ghost.window,
            ghost.window_links,
            ghost.task_changed or loc.task_changed,
            ghost.unstable or (ghost.working and loc.links_changed),
            ghost.working or not loc.link_step,
        )
        if loc.tick:
            g, more = self._end_iteration(g, post)
            bad += more
        return g, bad + loc.reach

    def _local(self, pre: State, action: Action, post: State) -> _Local:
        """What a step shows whatever the ghost: computed once per step.

        A search takes a step once per ghost the monitors give its state (and a
        state's environment choices share their first steps), so this is memoized.
        """
        key = (pre, action, post)
        found = self._memo.get(key)
        if found is not None:
            return found
        props = self.props
        own_pre = _owns(pre)
        own_post = _owns(post)
        fired = self._witness_names(post, own_post)
        if isinstance(action, Expire) and post != pre:
            fired.append("expiry_happens")
        if (
            isinstance(action, Act)
            and own_pre[action.robot].task == TaskType.GO_TO_COLLECTION
            and own_post[action.robot].task == TaskType.IDLE
        ):
            fired.append("treasure_completed")
        bad = self._state_violations(post, own_post)
        if "no_double_pick" in props and isinstance(action, Exchange):
            ri, rj = own_post[action.robot], own_post[action.peer]
            if (
                ri.task == TaskType.GO_TO_PICK
                and rj.task == TaskType.GO_TO_PICK
                and ri.prev_location == rj.prev_location
            ):
                bad.append("no_double_pick")
        if (
            "owner_authority" in props
            and own_pre != own_post
            and not self._authority_ok(pre, action, own_pre, own_post)
        ):
            bad.append("owner_authority")
        loc = _Local(
            tuple(fired),
            _min_energy(post),
            tuple(bad),
            any(a.task != b.task for a, b in zip(own_pre, own_post, strict=True)),
            tuple(r.task != TaskType.IDLE for r in own_post),
            isinstance(action, SetLinks | LinkUp | LinkDown | Silence),
            pre.links != post.links,
            isinstance(action, Tick),
            self._reach(pre, action) if self.reach and isinstance(action, Exchange) else [],
        )
        if len(self._memo) < _MEMO_LIMIT:
            self._memo[key] = loc
        return loc

    # ------------------------------------------------------------ witnesses
    def _witness(self, s: State) -> None:
        for name in self._witness_names(s, _owns(s)):
            self.obs.witnesses[name] += 1
        self.obs.min_energy = min(self.obs.min_energy, _min_energy(s))

    @staticmethod
    def _witness_names(s: State, own: Sequence[Receipt]) -> list[str]:
        """The state witnesses ``s`` shows."""
        fired = []
        picks = [r.prev_location for r in own if r.task == TaskType.GO_TO_PICK]
        if len(picks) != len(set(picks)):
            fired.append("pick_conflict")
        if any(r.task == TaskType.RECHARGING for r in own):
            fired.append("recharge_happens")
        return fired

    # ----------------------------------------------------------- properties
    def _state_violations(self, s: State, own: Sequence[Receipt] | None = None) -> list[str]:
        own = _owns(s) if own is None else own
        bad = []
        if "charger_exclusive" in self.props:
            places = [r.location for r in own if r.task == TaskType.RECHARGING]
            if len(places) != len(set(places)):
                bad.append("charger_exclusive")
        if "no_death" in self.props and any(
            not rs.alive or r.task == TaskType.DEAD for rs, r in zip(s.robots, own, strict=True)
        ):
            bad.append("no_death")
        return bad

    def _authority_ok(
        self, pre: State, action: Action, own_pre: Sequence[Receipt], own_post: Sequence[Receipt]
    ) -> bool:
        for k in range(self.n):
            before, after = own_pre[k], own_post[k]
            if before == after:
                continue
            if isinstance(action, Act | Heartbeat | Drain) and action.robot == k:
                continue
            if isinstance(action, Exchange) and k in (action.robot, action.peer):
                contested = any(
                    m != k
                    and r.task == TaskType.GO_TO_PICK
                    and r.prev_location == before.prev_location
                    for p in (action.robot, action.peer)
                    for m, r in enumerate(pre.robots[p].schedule)
                )
                if (
                    before.task == TaskType.GO_TO_PICK
                    and contested
                    and after.task == TaskType.IDLE
                    and after.priority == 1
                    and after.timestamp == pre.clock
                ):
                    continue
            return False
        return True

    def _resurrection(
        self,
        retired: tuple[tuple[int, int, int], ...],
        pre: State,
        action: Action,
        post: State,
    ) -> tuple[tuple[tuple[int, int, int], ...], bool]:
        table = {(k, m): ts for k, m, ts in retired}
        if isinstance(action, Expire):
            k = action.robot
            for m in range(self.n):
                old, new = pre.robots[k].schedule[m], post.robots[k].schedule[m]
                if old.priority > 0 and new.priority == 0:
                    table[(k, m)] = old.timestamp
        stale = False
        direct = (action.robot, action.peer) if isinstance(action, Exchange) else ()
        for (k, m), ts in list(table.items()):
            r = post.robots[k].schedule[m]
            if r.priority > 0:
                if k in direct and m in direct and r == pre.own(m):
                    del table[(k, m)]  # the owner's own current receipt, from the owner
                elif r.timestamp <= ts:
                    stale = True
                else:
                    del table[(k, m)]  # fresher news: legitimately live again
        return tuple(sorted((k, m, ts) for (k, m), ts in table.items())), stale

    def _end_iteration(self, g: Ghost, s: State) -> tuple[Ghost, list[str]]:
        bad: list[str] = []
        n = self.n
        # no_permanent_deadlock
        waits = []
        for i in range(n):
            w = g.idle_wait[i] + 1 if self._deadlock_condition(s, i) and not g.busy[i] else 0
            waits.append(w)
        if any(waits):
            self.obs.antecedents["no_permanent_deadlock"] = (
                self.obs.antecedents.get("no_permanent_deadlock", 0) + 1
            )
        self.obs.max_idle_wait = max(self.obs.max_idle_wait, *waits)
        if "no_permanent_deadlock" in self.props and max(waits) > deadlock_bound(self.threshold):
            bad.append("no_permanent_deadlock")
        # eventual_consistency
        diam = diameter(n, s.links)
        stable = diam is not None and not g.task_changed and not g.unstable
        window = (g.window + 1 if s.links == g.window_links else 1) if stable else 0
        self.obs.max_window = max(self.obs.max_window, window)
        if diam is not None and window >= consistency_bound(diam):
            self.obs.antecedents["eventual_consistency"] = (
                self.obs.antecedents.get("eventual_consistency", 0) + 1
            )
            if "eventual_consistency" in self.props and not agree(s):
                bad.append("eventual_consistency")
        g = Ghost(
            retired=g.retired,
            idle_wait=tuple(waits),
            busy=(False,) * n,
            window=window,
            window_links=s.links if stable else (),
        )
        return g, bad

    def _deadlock_condition(self, s: State, i: int) -> bool:
        rs = s.robots[i]
        if not rs.alive or s.own(i).task != TaskType.IDLE:
            return False
        if rs.energy < self.model.params.low_energy:
            return False
        worked = {
            s.own(k).prev_location
            for k in range(self.n)
            if k != i
            and s.robots[k].alive
            and not s.robots[k].silent
            and s.own(k).task == TaskType.GO_TO_PICK
        }
        return any(t not in worked for t in range(self.model.params.n_treasures))

    # --------------------------------------------------------- reachability
    def _reach(self, s: State, ex: Exchange) -> list[str]:
        """Merge-algebra laws broken by the schedules present when ``ex`` merges."""
        combine = self.model.profile.merge.combine
        scheds = [rs.schedule for rs in s.robots]
        now = s.clock
        a, b = scheds[ex.robot], scheds[ex.peer]
        bad = []
        if "merge_idempotent" in self.reach and any(combine(PY, x, x, now) != x for x in (a, b)):
            bad.append("merge_idempotent")
        if "merge_commutative" in self.reach and combine(PY, a, b, now) != combine(PY, b, a, now):
            bad.append("merge_commutative")
        if "merge_associative" in self.reach and self.n >= 3:
            for i, j, k in permutations(range(self.n), 3):
                x, y, z = scheds[i], scheds[j], scheds[k]
                lhs = combine(PY, combine(PY, x, y, now), z, now)
                rhs = combine(PY, x, combine(PY, y, z, now), now)
                if lhs != rhs:
                    bad.append("merge_associative")
                    break
        return bad


def _min_energy(s: State) -> float:
    """The least energy of an alive robot (infinite when none is alive)."""
    return min((rs.energy for rs in s.robots if rs.alive), default=float("inf"))


def _owns(s: State) -> tuple[Receipt, ...]:
    return tuple(rs.schedule.receipts[k] for k, rs in enumerate(s.robots))


def agree(s: State) -> bool:
    """Every schedule shows every robot's true (own) task."""
    n = len(s.robots)
    return all(s.robots[m].schedule[k].task == s.own(k).task for m in range(n) for k in range(n))


def run_monitor(monitor: Monitor, initial: State, actions: Sequence[Action]) -> dict[str, int]:
    """First violating step index of each property on a concrete run (-1: the start).

    The actions are executed with ``monitor.model.step``.
    """
    first: dict[str, int] = {}
    for name in monitor.violations_at_start(initial):
        first.setdefault(name, -1)
    ghost = monitor.init(initial)
    state = initial
    for idx, action in enumerate(actions):
        post = monitor.model.step(state, action)
        ghost, bad = monitor.step(ghost, state, action, post)
        for name in bad:
            first.setdefault(name, idx)
        state = post
    return first
