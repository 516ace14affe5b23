"""Bounded model checking of the small-step system with z3.

The system is :class:`mrtm.model.Model` itself, unrolled over ``k`` steps for a
few robots.  A *symbolic state* (:class:`SymState`) holds the model's own
:class:`~mrtm.model.RobotState`\\ s whose receipts are :class:`~mrtm.model.Receipt`\\ s
with z3 fields (as in :mod:`~mrtm.properties.z3ops`), energies as z3 Reals and the
flags as Bools; the clock is an Int and the links are one Bool per pair of robots.

Each step chooses, symbolically, one action of a finite *menu* of the model's
actions (:func:`menu`): ``Tick``, ``Expire(i)``, ``Exchange(i, j)`` for every ordered
pair (enabled only over a link), ``Act(i)``, ``Drain(i, d)`` and ``Heartbeat(i, d)``
for ``d`` from small sets, ``Arrive(i)``, ``Silence(i)`` and ``SetLinks(L)`` whose link
set ``L`` is one free Bool per pair (so the environment's choice of links is
symbolic too).  The successor under each menu entry is computed by
:func:`successor`, which calls the model's own rule functions with
:data:`~mrtm.properties.z3ops.Z3`: ``mrtm.model.machine.act`` / ``drain``,
``profile.expiry.expire`` and ``profile.merge.merge``.  There is no second copy
of any rule.  What :func:`successor` does write is the *plumbing* of
:meth:`Model.step` around those calls (which fields an action touches, the
``alive`` test of an exchange, the heartbeat's fresh receipt, silence dropping
links); that plumbing is plain Python on concrete values in ``model/system.py``,
so it is mirrored here with ``ops`` calls, and every counterexample is replayed
with ``Model.step`` (:func:`replay_check`) so a divergence would be caught.

The unrolling uses fresh z3 constants for every step's state and constrains
them to the successor chosen (an ``If`` chain over the choice, only on the fields
an action touches), so terms do not grow with the depth.  Properties are
predicates on ``(pre, choice, post)`` mirroring the run monitors
(:mod:`~mrtm.properties.monitors`): ``no_double_pick``, ``owner_authority``,
``charger_exclusive`` and ``no_stale_resurrection`` (with ghost variables for the
retired timestamps).  ``no_death`` and the ``eventually`` properties are not
checked here: in free small-step interleavings a robot can be drained without
ever taking its turn, and the bounded responses need whole iterations.

Deepening is iterative, so a counterexample is a shortest one in small steps; a
satisfying model is decoded into the model's initial state and a concrete action
list (:class:`BmcTrace`), replayed with ``Model.step`` and the run monitors.  The vacuity witnesses of the properties
(``pick_conflict``, ``expiry_happens``, ``treasure_completed``,
``recharge_happens``) are searched the same way: the depth at which each first
becomes reachable is reported.
"""

from __future__ import annotations

import os
import signal
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from itertools import combinations, permutations
from typing import Any

import z3

from mrtm.model import (
    Act,
    Action,
    Arrive,
    Drain,
    Exchange,
    Expire,
    Heartbeat,
    Model,
    Params,
    Profile,
    Receipt,
    RobotState,
    Schedule,
    SetLinks,
    Silence,
    State,
    TaskType,
    Tick,
    machine,
)

from .explore import Found
from .monitors import Monitor, run_monitor
from .z3ops import Z3, decode_value, receipt_eq, schedule_eq, solve, sym_schedule

#: Properties the BMC decides, and the witnesses it looks for.
BMC_PROPERTIES = ("no_double_pick", "owner_authority", "charger_exclusive", "no_stale_resurrection")
BMC_WITNESSES = ("pick_conflict", "expiry_happens", "treasure_completed", "recharge_happens")

#: Menu distances: heartbeats report one of these, drains cover one of these.
HEARTBEAT_DISTANCES = (0.5, 1.0)
DRAIN_DISTANCES = (0.0, 1.0)
#: The expiration threshold of the BMC parameters (small, so expiry is reachable).
BMC_THRESHOLD = 1


def bmc_params(n: int, expiration: Any = "default") -> Params:
    """The parameters of a BMC run: ``n`` robots, one treasure, one charger, threshold
    :data:`BMC_THRESHOLD` (``expiration`` as in :func:`~mrtm.properties.check`), and
    energies just above the low mark so that recharging is reachable in a few steps."""
    return Params(
        n_robots=n,
        n_treasures=1,
        n_chargers=1,
        expiration=BMC_THRESHOLD if expiration == "default" else expiration,
        initial_energy=40.035,
        low_energy=40.0,
        high_energy=40.1,
    )


# ---------------------------------------------------------------- symbolic state


def pairs(n: int) -> list[tuple[int, int]]:
    return list(combinations(range(n), 2))


@dataclass(frozen=True)
class SymState:
    """A state whose leaves may be z3 terms: the model's ``RobotState``\\ s, the clock,
    and one link Bool per pair of :func:`pairs`."""

    robots: tuple[RobotState, ...]
    clock: Any
    links: tuple[Any, ...]

    def own(self, i: int) -> Receipt:
        return self.robots[i].schedule[i]

    def link(self, i: int, j: int) -> Any:
        return self.links[pairs(len(self.robots)).index((min(i, j), max(i, j)))]


def lift(state: State) -> SymState:
    """A concrete state as a :class:`SymState` (Python values as leaves)."""
    n = len(state.robots)
    return SymState(state.robots, state.clock, tuple(p in state.links for p in pairs(n)))


def fresh_state(name: str, n: int) -> SymState:
    """A state of fresh z3 constants named ``name...``."""
    robots = tuple(
        RobotState(
            sym_schedule(f"{name}.s{i}", n),
            z3.Real(f"{name}.e{i}"),  # type: ignore[arg-type]
            z3.Bool(f"{name}.carry{i}"),  # type: ignore[arg-type]
            z3.Bool(f"{name}.alive{i}"),  # type: ignore[arg-type]
            z3.Bool(f"{name}.arrived{i}"),  # type: ignore[arg-type]
            z3.Bool(f"{name}.silent{i}"),  # type: ignore[arg-type]
        )
        for i in range(n)
    )
    links = tuple(z3.Bool(f"{name}.L{a}{b}") for a, b in pairs(n))
    return SymState(robots, z3.Int(f"{name}.clock"), links)


_RFIELDS = ("task", "location", "prev_location", "timestamp", "priority", "distance")
_SFIELDS = ("energy", "carrying", "alive", "arrived", "silent")


def leaves(s: SymState) -> list[Any]:
    """Every leaf of ``s`` in a fixed order: per robot its receipts' fields and its
    local fields, then the clock and the links."""
    out: list[Any] = []
    for rs in s.robots:
        for r in rs.schedule:
            out += [getattr(r, f) for f in _RFIELDS]
        out += [getattr(rs, f) for f in _SFIELDS]
    out.append(s.clock)
    out += list(s.links)
    return out


def _ite_schedule(cond: Any, x: Schedule, y: Schedule) -> Schedule:
    return Schedule(tuple(Z3.ite(cond, a, b) for a, b in zip(x, y, strict=True)))


def _robot(rs: RobotState, **changes: Any) -> RobotState:
    vals = {f: getattr(rs, f) for f in ("schedule", *_SFIELDS)}
    vals.update(changes)
    return RobotState(**vals)


def _with(s: SymState, i: int, rs: RobotState) -> SymState:
    robots = list(s.robots)
    robots[i] = rs
    return SymState(tuple(robots), s.clock, s.links)


# ------------------------------------------------------------------------ menu


#: The placeholder of the menu's symbolic ``SetLinks``: its links are the step's Bools.
SET_LINKS = SetLinks(())


def menu(
    n: int,
    heartbeats: Sequence[float] = HEARTBEAT_DISTANCES,
    drains: Sequence[float] = DRAIN_DISTANCES,
) -> list[Action]:
    """The actions a step chooses from (``SET_LINKS`` stands for a symbolic link set)."""
    out: list[Action] = [Tick()]
    out += [Expire(i) for i in range(n)]
    out += [Exchange(i, j) for i, j in permutations(range(n), 2)]
    out += [Act(i) for i in range(n)]
    out += [Drain(i, d) for i in range(n) for d in drains]
    out += [Heartbeat(i, d) for i in range(n) for d in heartbeats]
    out += [Arrive(i) for i in range(n)]
    out += [Silence(i) for i in range(n)]
    if n > 1:
        out.append(SET_LINKS)
    return out


def successor(
    model: Model, s: SymState, action: Action, links: Sequence[Any]
) -> tuple[Any, SymState]:
    """``(enabled, successor)`` of ``s`` under ``action`` with z3 terms.

    The decisions are the model's functions run with :data:`Z3`; the structure (which
    fields an action touches) mirrors :meth:`mrtm.model.Model.step`.  ``links`` are the
    step's free link Bools, used by ``SetLinks``.
    """
    ops = Z3
    p = model.params
    n = p.n_robots
    now = s.clock
    match action:
        case Tick():
            return True, SymState(s.robots, now + 1, s.links)
        case Expire(robot=i):
            if p.expiration is None:
                return True, s
            sched = s.robots[i].schedule
            rule = model.profile.expiry.expire
            new = tuple(
                r if k == i else rule(ops, r, now, p.expiration) for k, r in enumerate(sched)
            )
            return True, _with(s, i, _robot(s.robots[i], schedule=Schedule(new)))
        case Exchange(robot=i, peer=j):
            ri, rj = s.robots[i], s.robots[j]
            a, b = model.profile.merge.merge(ops, ri.schedule, rj.schedule, i, j, now)
            go = ri.alive  # a dead robot starts no merges (Model._exchange)
            out = _with(s, i, _robot(ri, schedule=_ite_schedule(go, a, ri.schedule)))
            out = _with(out, j, _robot(rj, schedule=_ite_schedule(go, b, rj.schedule)))
            return s.link(i, j), out
        case Drain(robot=i, distance=d):
            rs = s.robots[i]
            own, energy, died = machine.drain(
                ops, p, rs.schedule[i], rs.energy, rs.carrying, d, now
            )
            alive = ops.and_(rs.alive, ops.not_(died))
            return True, _with(
                s, i, _robot(rs, schedule=rs.schedule.replace(i, own), energy=energy, alive=alive)
            )
        case Act(robot=i):
            rs = s.robots[i]
            owns = [s.own(k) for k in range(n)]
            own, energy, carrying = machine.act(
                ops, p, i, rs.schedule, rs.energy, rs.carrying, rs.alive, rs.arrived, owns, now
            )
            return True, _with(
                s,
                i,
                _robot(
                    rs,
                    schedule=rs.schedule.replace(i, own),
                    energy=energy,
                    carrying=carrying,
                    arrived=False,
                ),
            )
        case Heartbeat(robot=i, distance=d):
            r = s.own(i)
            fresh = Receipt(r.task, r.location, i, r.prev_location, now, r.priority, d)
            rs = s.robots[i]
            return True, _with(s, i, _robot(rs, schedule=rs.schedule.replace(i, fresh)))
        case Arrive(robot=i):
            return True, _with(s, i, _robot(s.robots[i], arrived=True))
        case Silence(robot=i):
            out = _with(s, i, _robot(s.robots[i], silent=True))
            kept = tuple(False if i in pr else lk for pr, lk in zip(pairs(n), s.links, strict=True))
            return True, SymState(out.robots, now, kept)
        case SetLinks():
            kept = tuple(
                ops.and_(lk, ops.not_(s.robots[a].silent), ops.not_(s.robots[b].silent))
                for (a, b), lk in zip(pairs(n), links, strict=True)
            )
            return True, SymState(s.robots, now, kept)
    raise ValueError(f"not a menu action: {action!r}")


# ------------------------------------------------------------------ properties


@dataclass
class StepView:
    """What a property predicate sees of one step."""

    pre: SymState
    post: SymState
    choice: Any
    menu: list[Action]

    def chose(self, pred: Callable[[Action], bool]) -> Any:
        return Z3.or_(*[self.choice == m for m, a in enumerate(self.menu) if pred(a)])

    def chose_action(self, action: Action) -> Any:
        return self.choice == self.menu.index(action)


def _is(r: Receipt, task: TaskType) -> Any:
    return r.task == int(task)


def _same_pick(x: Receipt, y: Receipt) -> Any:
    return Z3.and_(
        _is(x, TaskType.GO_TO_PICK), _is(y, TaskType.GO_TO_PICK), x.prev_location == y.prev_location
    )


def bad_no_double_pick(v: StepView) -> Any:
    n = len(v.pre.robots)
    return Z3.or_(
        *[
            Z3.and_(v.chose_action(Exchange(i, j)), _same_pick(v.post.own(i), v.post.own(j)))
            for i, j in permutations(range(n), 2)
        ]
    )


def bad_charger_exclusive(v: StepView) -> Any:
    n = len(v.pre.robots)
    out = []
    for k, m in combinations(range(n), 2):
        a, b = v.post.own(k), v.post.own(m)
        out.append(
            Z3.and_(
                _is(a, TaskType.RECHARGING), _is(b, TaskType.RECHARGING), a.location == b.location
            )
        )
    return Z3.or_(*out)


def bad_owner_authority(v: StepView) -> Any:
    n = len(v.pre.robots)
    out = []
    for k in range(n):
        before, after = v.pre.own(k), v.post.own(k)
        own_step = v.chose(lambda a, k=k: isinstance(a, Act | Heartbeat | Drain) and a.robot == k)
        yields = []
        for i, j in permutations(range(n), 2):
            if k not in (i, j):
                continue
            contested = Z3.or_(
                *[
                    Z3.and_(_is(r, TaskType.GO_TO_PICK), r.prev_location == before.prev_location)
                    for q in (i, j)
                    for m, r in enumerate(v.pre.robots[q].schedule)
                    if m != k
                ]
            )
            yields.append(
                Z3.and_(
                    v.chose_action(Exchange(i, j)),
                    _is(before, TaskType.GO_TO_PICK),
                    contested,
                    _is(after, TaskType.IDLE),
                    after.priority == 1,
                    after.timestamp == v.pre.clock,
                )
            )
        changed = Z3.not_(receipt_eq(before, after))
        out.append(Z3.and_(changed, Z3.not_(Z3.or_(own_step, *yields))))
    return Z3.or_(*out)


def _bool(x: Any) -> Any:
    return z3.BoolVal(x) if isinstance(x, bool) else x


Ghost = dict[tuple[int, int], tuple[Any, Any]]


def ghost_step(v: StepView, ghost: Ghost) -> tuple[Ghost, Any]:
    """The retired-timestamp ghost of ``no_stale_resurrection`` (as
    ``Monitor._resurrection``): ``(ghost after the step, stale?)``, where
    ``ghost[(k, m)] = (k's copy of m is retired, the retired timestamp)``."""
    ops = Z3
    out: Ghost = {}
    stale = []
    for (k, m), (flag, ts) in ghost.items():
        old, new = v.pre.robots[k].schedule[m], v.post.robots[k].schedule[m]
        retire = ops.and_(v.chose_action(Expire(k)), old.priority > 0, new.priority == 0)
        flag1 = ops.or_(flag, retire)
        ts1 = ops.ite(retire, old.timestamp, ts)
        live = new.priority > 0
        direct = ops.or_(v.chose_action(Exchange(k, m)), v.chose_action(Exchange(m, k)))
        from_owner = ops.and_(direct, receipt_eq(new, v.pre.own(m)))
        stale.append(ops.and_(flag1, live, ops.not_(from_owner), new.timestamp <= ts1))
        out[(k, m)] = (ops.and_(flag1, ops.not_(live)), ts1)
    return out, ops.or_(*stale)


def witness(name: str, v: StepView) -> Any:
    n = len(v.pre.robots)
    if name == "pick_conflict":
        return Z3.or_(
            *[_same_pick(v.post.own(k), v.post.own(m)) for k, m in combinations(range(n), 2)]
        )
    if name == "recharge_happens":
        return Z3.or_(*[_is(v.post.own(k), TaskType.RECHARGING) for k in range(n)])
    if name == "treasure_completed":
        return Z3.or_(
            *[
                Z3.and_(
                    v.chose_action(Act(k)),
                    _is(v.pre.own(k), TaskType.GO_TO_COLLECTION),
                    _is(v.post.own(k), TaskType.IDLE),
                )
                for k in range(n)
            ]
        )
    if name == "expiry_happens":
        changed = [
            Z3.and_(
                v.chose_action(Expire(k)),
                Z3.not_(schedule_eq(v.pre.robots[k].schedule, v.post.robots[k].schedule)),
            )
            for k in range(n)
        ]
        return Z3.or_(*changed)
    raise ValueError(f"not a BMC witness: {name}")


_BAD: dict[str, Callable[[StepView], Any]] = {
    "no_double_pick": bad_no_double_pick,
    "charger_exclusive": bad_charger_exclusive,
    "owner_authority": bad_owner_authority,
}


# ------------------------------------------------------------------- unrolling


@dataclass
class BmcTrace:
    """A decoded counterexample: replay ``actions`` from ``initial``; the state after
    ``actions[step]`` (the last) violates ``property``."""

    property: str
    initial: State
    actions: tuple[Action, ...]
    step: int
    replayed: bool  # Model.step + the run monitor show the same violation at ``step``


@dataclass
class BmcResult:
    profile: str
    n: int
    params: Params
    properties: tuple[str, ...]
    depth: int = 0  # every run of this many steps was checked for every open property
    found: dict[str, BmcTrace] = field(default_factory=dict)
    holds_to: dict[str, int] = field(default_factory=dict)  # no violation in <= k steps
    witnesses: dict[str, int] = field(default_factory=dict)  # first depth reachable
    unknown: dict[str, str] = field(default_factory=dict)
    seconds: float = 0.0
    depth_seconds: list[float] = field(default_factory=list)  # cumulative, per depth
    capped: bool = False  # the wall-clock cap stopped the run before its depth
    error: str = ""  # the rule could not run on z3 terms, or the job failed
    finished: bool = False  # the run is over (depth cap, all decided, or no answer)


class Choice:
    """One step's choice of a menu entry: one Bool per entry, exactly one true (a
    little faster for z3 than an Int index).  ``choice == m`` is "entry m chosen"."""

    def __init__(self, name: str, size: int) -> None:
        self.flags = [z3.Bool(f"{name}={m}") for m in range(size)]

    def __eq__(self, m: object) -> Any:  # type: ignore[override]
        assert isinstance(m, int)
        return self.flags[m]

    __hash__ = None  # type: ignore[assignment]

    def constraint(self) -> Any:
        return z3.PbEq([(f, 1) for f in self.flags], 1)

    def decode(self, zm: z3.ModelRef) -> int:
        return next(m for m, f in enumerate(self.flags) if decode_value(zm, f))


class Unrolling:
    """The transition relation unrolled step by step: ``assertions`` define each step's
    fresh state from the previous one and the step's :class:`Choice`."""

    def __init__(
        self,
        model: Model,
        properties: Sequence[str] = BMC_PROPERTIES,
        initial: State | None = None,
        heartbeats: Sequence[float] = HEARTBEAT_DISTANCES,
        drains: Sequence[float] = DRAIN_DISTANCES,
    ) -> None:
        self.model = model
        self.n = model.params.n_robots
        self.menu = menu(self.n, heartbeats, drains)
        self.initial = model.init_state() if initial is None else initial
        self.states: list[SymState] = [lift(self.initial)]
        self.choices: list[Any] = []
        self.link_vars: list[tuple[Any, ...]] = []
        self.assertions: list[Any] = []
        self.properties = tuple(properties)
        stale = "no_stale_resurrection" in self.properties
        pairs_km = [(k, m) for k in range(self.n) for m in range(self.n) if k != m]
        self.ghost: dict[tuple[int, int], tuple[Any, Any]] = (
            {km: (False, -1) for km in pairs_km} if stale else {}
        )

    @property
    def depth(self) -> int:
        return len(self.choices)

    def extend(self, witnesses: Sequence[str] = ()) -> tuple[dict[str, Any], dict[str, Any]]:
        """Add one step; return the step's violation predicates and witness predicates."""
        t = self.depth
        pre = self.states[-1]
        choice = Choice(f"a{t}", len(self.menu))
        links = tuple(z3.Bool(f"set{t}.L{a}{b}") for a, b in pairs(self.n))
        post = fresh_state(f"x{t + 1}", self.n)
        s = self.assertions
        s.append(choice.constraint())
        cur = leaves(pre)
        value = list(cur)
        for m in reversed(range(len(self.menu))):
            enabled, succ = successor(self.model, pre, self.menu[m], links)
            if enabled is not True:
                s.append(z3.Implies(choice == m, enabled))
            for f, (old, new) in enumerate(zip(cur, leaves(succ), strict=True)):
                if new is not old:
                    value[f] = Z3.ite(choice == m, new, value[f])
        for var, val in zip(leaves(post), value, strict=True):
            s.append(var == val)
        self.states.append(post)
        self.choices.append(choice)
        self.link_vars.append(links)
        view = StepView(pre, post, choice, self.menu)
        bad = {p: _BAD[p](view) for p in self.properties if p in _BAD}
        if self.ghost:
            ghost, bad["no_stale_resurrection"] = ghost_step(view, self.ghost)
            self.ghost = {}
            for (k, m), (flag, ts) in ghost.items():  # fresh constants keep terms small
                fv, tv = z3.Bool(f"g{t + 1}.{k}{m}"), z3.Int(f"g{t + 1}.ts{k}{m}")
                s += [fv == _bool(flag), tv == ts]
                self.ghost[(k, m)] = (fv, tv)
        wit = {w: witness(w, view) for w in witnesses}
        return {p: _bool(b) for p, b in bad.items()}, {w: _bool(x) for w, x in wit.items()}

    def decode(self, zm: z3.ModelRef) -> tuple[Action, ...]:
        out: list[Action] = []
        for choice, links in zip(self.choices, self.link_vars, strict=True):
            a = self.menu[choice.decode(zm)]
            if a is SET_LINKS:
                chosen = [
                    pr for pr, v in zip(pairs(self.n), links, strict=True) if decode_value(zm, v)
                ]
                a = SetLinks(tuple(chosen))
            out.append(a)
        return tuple(out)


def replay_check(model: Model, initial: State, actions: Sequence[Action], prop: str) -> bool:
    """Does ``Model.step`` + the run monitor show ``prop`` violated first at the last action?"""
    first = run_monitor(Monitor(model, [prop]), initial, actions)
    return first.get(prop) == len(actions) - 1


class BmcRun:
    """Iterative deepening on one :class:`Unrolling`; :meth:`advance` checks one more depth.

    At depth ``t`` the open properties are asked together "is one violated at step t?";
    unsat makes them all hold up to ``t`` (the negation is kept as a lemma); sat asks
    each one, and a satisfying model is a shortest counterexample (decoded and replayed
    with ``Model.step``).  The witnesses are asked the same way, up to
    ``witness_depth`` steps.  A query without an answer (its ``rlimit``, a count of
    z3's own resource units and so the same on every machine, ran out; or the
    wall-clock ``deadline`` passed) leaves its property ``unknown`` and ends the run.
    """

    def __init__(
        self,
        profile: Profile,
        n: int,
        depth: int,
        properties: Sequence[str] = BMC_PROPERTIES,
        witnesses: Sequence[str] = BMC_WITNESSES,
        params: Params | None = None,
        rlimit: int | None = None,
        witness_depth: int = 6,
    ) -> None:
        for p in properties:
            if p not in BMC_PROPERTIES:
                raise ValueError(f"BMC does not check {p!r}; it checks {list(BMC_PROPERTIES)}")
        params = params or bmc_params(n)
        self.model = Model(params, profile)
        self.unrolling = Unrolling(self.model, properties)
        self.result = BmcResult(profile.name, n, params, tuple(properties))
        self.max_depth = depth
        self.rlimit = RLIMIT if rlimit is None else rlimit
        self.witness_depth = witness_depth
        self.open_props = list(properties)
        self.open_wits = list(witnesses)
        self.done = False

    def advance(self, deadline: float | None = None) -> bool:
        """Check the next depth; False once the run is over."""
        u, res = self.unrolling, self.result
        t = u.depth + 1
        if self.done or t > self.max_depth or not (self.open_props or self.open_wits):
            self.done = res.finished = True
            return False
        t0 = time.perf_counter()
        bad, wit = u.extend(self.open_wits)
        complete = True
        for goals, todo, is_prop in ((bad, self.open_props, True), (wit, self.open_wits, False)):
            if not todo:
                continue
            r, zm = self._ask(z3.Or(*[goals[p] for p in todo]), deadline)
            single = len(todo) == 1
            for p in list(todo):
                if r == z3.unsat or (r == z3.sat and single):
                    r1, zm1 = r, zm
                else:
                    r1, zm1 = self._ask(goals[p], deadline)
                if r1 == z3.unsat:
                    if is_prop:
                        res.holds_to[p] = t
                        u.assertions.append(z3.Not(goals[p]))
                    continue
                todo.remove(p)
                if r1 == z3.sat and not is_prop:
                    res.witnesses[p] = t
                elif r1 == z3.sat:
                    assert zm1 is not None
                    actions = u.decode(zm1)
                    ok = replay_check(self.model, u.initial, actions, p)
                    res.found[p] = BmcTrace(p, u.initial, actions, t - 1, ok)
                elif is_prop:
                    res.unknown[p] = f"{_why(deadline, self.rlimit)} at depth {t}"
                    complete = False
            if not is_prop and t >= self.witness_depth:
                todo.clear()
        res.seconds += time.perf_counter() - t0
        res.depth_seconds.append(res.seconds)
        if complete:
            res.depth = t
        self.done = res.finished = not complete
        return complete

    def _ask(self, goal: Any, deadline: float | None) -> tuple[Any, z3.ModelRef | None]:
        return _solve(self.unrolling.assertions, goal, deadline, self.rlimit)


def bmc(
    profile: Profile,
    n: int,
    depth: int,
    properties: Sequence[str] = BMC_PROPERTIES,
    witnesses: Sequence[str] = BMC_WITNESSES,
    params: Params | None = None,
    deadline: float | None = None,
    rlimit: int | None = None,
) -> BmcResult:
    """Check ``properties`` on every run of up to ``depth`` small steps from the initial
    state of ``Model(params or bmc_params(n), profile)`` (see :class:`BmcRun`)."""
    run = BmcRun(profile, n, depth, properties, witnesses, params, rlimit)
    while run.advance(deadline):
        if deadline is not None and time.perf_counter() > deadline:
            break
    return run.result


#: The solver: preprocessing that eliminates the unrolling's definitions (each step's
#: state is defined by equations), then the SMT core.  About 3x faster than z3's
#: incremental solver on these queries (benchmarks/bench_check.py).
_TACTIC = ("simplify", "propagate-values", "solve-eqs", "elim-uncnstr", "smt")


#: z3's resource limit per BMC query (a count, deterministic for one z3 version): the
#: deepest query of ``mrtm check`` (authors, n = 3, depth 5) takes about 9e7.
RLIMIT = 500_000_000


def _solve(
    assertions: Sequence[Any], goal: Any, deadline: float | None, rlimit: int
) -> tuple[Any, z3.ModelRef | None]:
    s = z3.Then(*_TACTIC).solver()
    s.set("rlimit", rlimit)
    if deadline is not None:  # the wall-clock cap: it may only leave a query unanswered
        ms = int((deadline - time.perf_counter()) * 1000)
        if ms <= 0:
            return z3.unknown, None
        s.set("timeout", ms)
    s.add(*assertions)
    r = solve(s, goal)
    return r, (s.model() if r == z3.sat else None)


def _why(deadline: float | None, rlimit: int) -> str:
    if deadline is not None and time.perf_counter() >= deadline:
        return "the time cap passed"
    return f"z3's resource limit ({rlimit:.0e}) ran out"


# ------------------------------------------------------------- mrtm check


#: The depths of the BMC runs of ``mrtm check`` (small steps, n robots): counts, so
#: the same on every machine.  They reach the known shortest counterexamples (printed's
#: double pick: 4 steps at n = 2; authors' stale resurrection: 4 steps at n = 3).
CHECK_DEPTHS = {2: 8, 3: 4}


def check_witnesses(properties: Sequence[str]) -> list[str]:
    """The BMC witnesses that some of ``properties`` name (catalog ``witnesses``)."""
    from .catalog import get_property

    return [w for w in BMC_WITNESSES if any(w in get_property(p).witnesses for p in properties)]


Snapshot = list[BmcResult]


def run_for_check(
    profile: Profile,
    properties: Sequence[str],
    expiration: Any,
    seconds: float,
    report: Callable[[Snapshot], Any] | None = None,
    stop: Callable[[Snapshot], bool] | None = None,
) -> Snapshot:
    """The BMC runs of ``mrtm check``, n = 2 and n = 3, each to its :data:`CHECK_DEPTHS`.

    The runs take turns one depth at a time, the shallower first (n = 2 on a tie), so
    the order of the queries and every answer are the same on any machine.  A property
    violated in one run is dropped from the other once that can no longer change the
    reported counterexample.  ``seconds`` is a wall-clock cap: past it the runs stop
    and are marked ``capped`` (their open properties are then undecided, never
    decided by the clock).  ``report`` gets a snapshot after every depth; ``stop`` (on
    the snapshot) ends the runs early.
    """
    deadline = time.perf_counter() + seconds
    props = [p for p in properties if p in BMC_PROPERTIES]
    # building a run calls no rule: a rule that cannot run on z3 terms fails in
    # advance(), and that failure is reported below
    runs = [
        BmcRun(profile, n, depth, props, check_witnesses(props), bmc_params(n, expiration))
        for n, depth in CHECK_DEPTHS.items()
    ]

    def snapshot() -> Snapshot:
        return sorted((r.result for r in runs), key=lambda r: r.n)

    live = list(runs)
    while live:
        if time.perf_counter() >= deadline:
            for r in live:
                r.result.capped = True
            break
        run = min(live, key=lambda r: (r.unrolling.depth, r.result.n))
        try:
            if not run.advance(deadline):
                live.remove(run)
                run.result.capped = time.perf_counter() >= deadline and not run.result.finished
        except Exception as exc:
            run.result.error = _error(exc)
            live.remove(run)
        for other in runs:
            other.open_props = [
                p for p in other.open_props if not _settled_for(other.result, p, runs)
            ]
        if report is not None:
            report(snapshot())
        if stop is not None and stop(snapshot()):
            break
    return snapshot()


def _best(results: Sequence[BmcResult], p: str) -> BmcResult | None:
    """The run with the shortest counterexample of ``p`` (fewer robots on a tie)."""
    found = [r for r in results if p in r.found and r.found[p].replayed]
    return min(found, key=lambda r: (len(r.found[p].actions), r.n), default=None)


def _settled_for(r: BmcResult, p: str, runs: Sequence[Any]) -> bool:
    """Can run ``r`` no longer change which counterexample of ``p`` is reported?  True
    once a run has one and ``r`` has checked every shorter run (and, with fewer
    robots, the equally long ones, which win a tie): so the report does not depend
    on which run got there first."""
    best = _best([getattr(x, "result", x) for x in runs], p)
    if best is None:
        return False
    if best is r:
        return True
    length = len(best.found[p].actions)
    need = length if r.n < best.n else length - 1
    return r.holds_to.get(p, 0) >= need


def enough(snapshot: Snapshot) -> bool:
    """Is there nothing more ``check`` waits for?  Every run is over (finished, failed
    or capped), or every property's counterexample is settled (:func:`_settled_for`)."""

    def over(r: BmcResult) -> bool:
        return bool(r.error) or r.finished or r.capped

    if all(over(r) for r in snapshot):
        return True
    props = {p for r in snapshot for p in r.properties}
    return bool(props) and all(
        _best(snapshot, p) is not None
        and all(over(r) or p in r.found or _settled_for(r, p, snapshot) for r in snapshot)
        for p in props
    )


def _error(exc: BaseException) -> str:
    return f"{type(exc).__name__}: {exc}"[:300]


class BmcJob:
    """:func:`run_for_check` on the second core, while ``check`` runs its searches.

    A forked process runs the BMC until its time is over and sends a snapshot of the
    results after every depth over a pipe (the searches are single-threaded Python and
    z3 is single-threaded C, so the two run side by side).  Where ``fork`` is not
    available the runs happen in this process, in :meth:`result`, up to :func:`enough`.
    """

    def __init__(
        self, profile: Profile, properties: Sequence[str], expiration: Any, seconds: float
    ) -> None:
        import multiprocessing as mp

        self.args = (profile, list(properties), expiration, seconds)
        self.deadline = time.perf_counter() + seconds
        self.proc: Any = None
        self.latest: Snapshot = []
        if "fork" in mp.get_all_start_methods():
            ctx = mp.get_context("fork")
            self.conn, child = ctx.Pipe(duplex=False)
            self.proc = ctx.Process(
                target=_orphan_safe, args=(os.getpid(), child, *self.args), daemon=True
            )
            # a Ctrl-C during the fork would leave a child the exit does not know of
            # (and it inherits our stdout); blocked here, it lands once the child is
            # registered, and the child keeps it blocked: stopping it is our job
            mask = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
            try:
                self.proc.start()
            finally:
                signal.pthread_sigmask(signal.SIG_SETMASK, mask)
            child.close()

    def result(self, grace: float = 1.0) -> Snapshot:
        """The latest snapshot once it is :func:`enough` (or the job's time is over, or the
        job ended); then the job is stopped."""
        if self.proc is None:
            return run_for_check(*self.args, stop=enough)
        final = False
        while True:
            while not final and self.conn.poll():
                final = self._receive()
            done = final or (self.latest and enough(self.latest))
            if done or time.perf_counter() > self.deadline + grace:
                break
            self.conn.poll(0.05)
        if self.proc.is_alive():
            self.proc.terminate()
        self.proc.join()
        return self.latest

    def _receive(self) -> bool:
        """Read one message; True when it is the last one."""
        try:
            msg = self.conn.recv()
        except EOFError:
            return True
        if isinstance(msg, str):
            p = self.args[0]
            self.latest = [BmcResult(p.name, 0, bmc_params(2), (), error=msg)]
            return True
        self.latest, final = msg
        return bool(final)


def _orphan_safe(parent: int, conn: Any, *args: Any) -> None:
    """:func:`_child`, ended as soon as ``parent`` is gone (killed with -9, say): a
    query can run for many seconds between two snapshots, and an orphan would burn a
    core until its time cap."""

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(0.2)
        os._exit(0)

    threading.Thread(target=watch, daemon=True).start()
    _child(conn, *args)


def _child(conn: Any, *args: Any) -> None:
    try:
        snap = run_for_check(*args, report=lambda s: conn.send((s, False)))
        conn.send((snap, True))
    except BaseException as exc:
        conn.send(_error(exc))
    finally:
        conn.close()


def hits(results: Sequence[BmcResult]) -> list[tuple[str, Found, Params, str]]:
    """The shortest replayed counterexample of each property (fewer robots on a tie),
    as ``(property, Found, params, method)``."""
    out = []
    for name in dict.fromkeys(p for r in results for p in r.found):
        r = _best(results, name)
        if r is not None:
            tr = r.found[name]
            f = Found(name, tr.initial, tr.actions, tr.step, len(tr.actions))
            out.append((name, f, r.params, f"z3 BMC (n={r.n}), {len(tr.actions)} small steps"))
    return out


def summary(results: Sequence[BmcResult], name: str) -> str:
    """One line: how far the BMC got on ``name`` (``n=2: no counterexample up to depth 10``...)."""
    parts = []
    if any(name in r.found for r in results):  # the other run stopped looking
        results = [r for r in results if name in r.found]
    for r in results:
        if r.error:
            parts.append(f"not run ({r.error})" if not r.n else f"n={r.n}: not run ({r.error})")
        elif name in r.found:
            tr = r.found[name]
            ok = "" if tr.replayed else " (did not replay: not used)"
            parts.append(f"n={r.n}: counterexample of {len(tr.actions)} steps{ok}")
        elif name in r.properties:
            k = r.holds_to.get(name, 0)
            why = f", {r.unknown[name]}" if name in r.unknown else ""
            parts.append(f"n={r.n}: no counterexample up to depth {k}{why}")
    return "; ".join(parts)


def annotate(v: Any, results: Sequence[BmcResult]) -> None:
    """Say in a run property's verdict (``method``, ``details``, ``data``) what the BMC
    found: a ``holds`` verdict's method starts with the bounded depths."""
    if not results or v.property not in BMC_PROPERTIES:
        return
    text = summary(results, v.property)
    if not text:
        return
    v.data["bmc"] = text
    v.data["bmc_seconds"] = {f"n={r.n}": round(r.seconds, 3) for r in results if r.n}
    wits = {w: d for r in results for w, d in r.witnesses.items()}
    if wits:
        text += "; witnesses reachable: " + ", ".join(f"{w} at depth {d}" for w, d in wits.items())
    v.details += f"; z3 BMC over every small-step run: {text}"
    if v.verdict == "holds":
        depths = [
            f"{r.holds_to.get(v.property, 0)} (n={r.n})"
            for r in results
            if r.n and not r.error and v.property in r.properties
        ]
        if depths:
            v.method = f"z3 BMC: no counterexample up to depth {', '.join(depths)}; " + v.method


__all__ = [
    "BMC_PROPERTIES",
    "BMC_WITNESSES",
    "BmcJob",
    "BmcResult",
    "BmcRun",
    "BmcTrace",
    "SymState",
    "Unrolling",
    "bmc",
    "annotate",
    "bmc_params",
    "fresh_state",
    "hits",
    "lift",
    "menu",
    "replay_check",
    "run_for_check",
    "successor",
]
