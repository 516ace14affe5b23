"""The protocol's clauses, one z3 lemma each, on the model's own rule functions.

Every clause of the paper's Algorithms 2 and 3, of the receipt rules and of the
shared state machine that no run property decides on its own is a :class:`Clause`
here (``docs/properties.md``, "Clauses", has the whole table, the clauses covered by
other properties included).  A clause is a small *scenario*: a symbolic initial
:class:`~mrtm.model.State` (receipts with z3 fields, as in :mod:`.z3ops`), a short
list of the model's actions (``Expire(h)``, ``Exchange(i, j)``, ``Heartbeat(i, d)``,
``Act(i)``, ``Drain(i, d)``), a *premise* and a *violation*, both predicates on the
states of the run.  The run is computed with the model's functions on z3 terms
(``machine.expire_schedule``, ``machine.heartbeat`` and, for the other actions,
:func:`mrtm.properties.z3bmc.successor`, which calls ``profile.merge.merge``,
``machine.act`` and ``machine.drain``), so no rule is written twice.  The premise
and the violation are written against :class:`~mrtm.model.Ops`: z3 runs them for
the lemma, Python runs them on the replay.

z3 is asked for a domain state satisfying premise and violation:

- ``unsat``: the clause is ``proved`` (for every state of the domain, at every clock
  and, unless a threshold is given, every expiration threshold >= 0); when even the
  premise is unsatisfiable the proof is *vacuous* (say, the profile's expiry never
  fires, so "a just-expired copy" never exists);
- ``sat``: a ``counterexample``; the z3 model is decoded into a concrete initial
  :class:`~mrtm.model.State` and actions, which are replayed with
  :meth:`mrtm.model.Model.step`, and the premise and the violation are evaluated on
  the replay with :data:`~mrtm.model.PY`: only a replay that shows the break is
  reported (otherwise the status is ``unknown``);
- z3's resource limit (``rlimit``: a count of z3's own steps, so the same answer on
  every machine and under any load) ran out: ``unknown``.

The domain (the assumptions every verdict rests on) is :func:`~.z3ops.wf_receipt`
for every receipt, plus what the protocol maintains in every profile whose rules
keep a robot's own receipt its own:

- a robot's own receipt is live (priority 1), DEAD exactly when the robot is dead;
- an expired copy (priority 0) is what the profile's own Check Expiration writes:
  the output of ``profile.expiry.expire`` on a live receipt at some clock <= now
  (with expiration off there are none);
- a copy of robot k is no fresher than k's own receipt (timestamp <= k's).

The last two are true of every reachable state of ``sound``, ``cbaa`` and
``lease``.  ``authors`` and ``printed`` can also reach copies *fresher* than the
owner's receipt (a third party's knock-out IDLE stamped now), and ``lww`` tombstones
stamped later than the owner's news: those states are what ``owner_authority`` and
``loser_yields_itself`` are about, and they are left out of the other clauses'
domains so that each clause is about its own rule.

>>> r = clause_results("sound", ["expiry_output"])["expiry_output"]
>>> r.status, r.verdict
('proved', 'holds')
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from itertools import combinations
from typing import Any, Literal

import z3

from mrtm.model import (
    NO_PLACE,
    PY,
    Act,
    Action,
    ConfigError,
    Drain,
    Exchange,
    Expire,
    Heartbeat,
    Model,
    Ops,
    Params,
    Profile,
    Receipt,
    RobotState,
    State,
    TaskType,
    UnknownNameError,
    charger,
    get_profile,
    machine,
)

from . import z3bmc
from .catalog import Property, get_property
from .z3ops import (
    Z3,
    decode_schedule,
    decode_value,
    receipt_eq,
    solve,
    sym_receipt,
    sym_schedule,
    wf_receipt,
)

Status = Literal["proved", "counterexample", "unknown"]

#: z3's resource limit per query: a count, so the verdicts do not depend on the
#: machine or its load.  The clause queries take at most about 5e6 (``authors``,
#: ``loser_yields_itself``: a third-party knock-out among three robots).
RLIMIT = 200_000_000

#: Domain sizes of the symbolic receipts.
N_TREASURES = 2
N_CHARGERS = 1

_FIELDS = ("task", "location", "prev_location", "timestamp", "priority", "distance")
_NICE_DISTANCES = (0, 0.5, 1, 1.5, 2)

PICK = TaskType.GO_TO_PICK
IDLE = TaskType.IDLE
DEAD = TaskType.DEAD


# ------------------------------------------------------------------- results


@dataclass
class Replay:
    """A concrete run of the model that shows a clause broken.

    ``Model(params, profile).step`` applied to ``initial`` and then each of ``actions``
    gives ``states`` (``states[0]`` is ``initial``).  A clause about ties also runs the
    exchange the other way round from the same initial state (``compare``, giving
    ``compare_states``): the break may be that the two orders disagree.
    """

    params: Params
    initial: State
    actions: list[Action]
    states: list[State] = field(default_factory=list)
    compare: list[Action] = field(default_factory=list)
    compare_states: list[State] = field(default_factory=list)


@dataclass
class ClauseResult:
    """The answer for one clause and one profile.

    ``status`` is ``proved``, ``counterexample`` or ``unknown``; ``vacuous`` marks a
    proof whose premise no domain state satisfies.  On a counterexample,
    ``operands`` holds what z3's model decodes to (``now``, ``threshold``, the
    schedules of the initial state, the scenario's own values) and ``replay`` the
    concrete run that shows the break.
    """

    clause: str
    status: Status
    detail: str
    vacuous: bool = False
    scenario: str = ""
    operands: dict[str, Any] = field(default_factory=dict)
    replay: Replay | None = None
    seconds: float = 0.0

    @property
    def verdict(self) -> str:
        """The catalog verdict: ``holds``, ``vacuous``, ``violated`` or ``unknown``."""
        if self.status == "proved":
            return "vacuous" if self.vacuous else "holds"
        return "violated" if self.status == "counterexample" else "unknown"


# ----------------------------------------------------------------- scenarios

#: ``pred(ops, values, states) -> bool term``: ``values`` holds ``now``,
#: ``threshold`` and the scenario's own named values (and, when the scenario has a
#: ``compare`` run, its states as ``values["compare"]``); ``states`` is the run,
#: ``states[0]`` the initial state.
Pred = Callable[[Ops, dict[str, Any], Sequence[Any]], Any]


@dataclass
class Scenario:
    """One symbolic run of a clause (see the module docstring)."""

    label: str
    initial: z3bmc.SymState
    actions: list[Action]
    domain: Any
    premise: Pred
    violation: Pred
    values: dict[str, Any]
    params: Params
    focus: tuple[tuple[int, int], ...] = ()  # (holder, entry) receipts the detail shows
    nice: list[Any] = field(default_factory=list)
    compare: list[Action] = field(default_factory=list)  # a second run from the same state


@dataclass
class Context:
    """What a clause builds its scenarios from."""

    profile: Profile
    expiration: Any  # "default" (symbolic threshold >= 0), None (off) or an int
    now: Any = None
    threshold: Any = None
    _fresh: int = 0

    def __post_init__(self) -> None:
        e = self.expiration
        if not (e == "default" or e is None or (type(e) is int and e >= 0)):
            raise ConfigError(f"expiration must be 'default', None or an int >= 0, got {e!r}")
        self.now = z3.Int("now")
        if self.expiration == "default":
            self.threshold = z3.Int("threshold")
        else:
            self.threshold = self.expiration

    def base(self, **changes: Any) -> dict[str, Any]:
        values: dict[str, Any] = {"now": self.now, "threshold": self.threshold}
        values.update(changes)
        return values

    def fresh(self, stem: str) -> str:
        self._fresh += 1
        return f"{stem}#{self._fresh}"

    def threshold_domain(self) -> Any:
        t = self.threshold
        return z3.And(self.now >= 0, t >= 0) if isinstance(t, z3.ExprRef) else self.now >= 0


@dataclass(frozen=True)
class Clause:
    """A protocol clause: its catalog name and the scenarios of its lemma."""

    name: str
    scenarios: Callable[[Context], list[Scenario]]

    @property
    def entry(self) -> Property:
        """The catalog entry: the clause (``doc``) and what the lemma states (``quantifies``)."""
        return get_property(self.name)


# ------------------------------------------------------------- receipt terms


def _eq(ops: Ops, x: Receipt, y: Receipt) -> Any:
    return ops.and_(*[getattr(x, f) == getattr(y, f) for f in _FIELDS])


def _picks(ops: Ops, r: Receipt, place: Any) -> Any:
    return ops.and_(r.task == PICK, r.prev_location == place)


def _is_yield(ops: Ops, r: Receipt, now: Any) -> Any:
    """The loser's fresh receipt: IDLE, no places, timestamp now, priority 1, distance 0."""
    return ops.and_(
        r.task == IDLE,
        r.location == NO_PLACE,
        r.prev_location == NO_PLACE,
        r.timestamp == now,
        r.priority == 1,
        r.distance == 0,
    )


def _is_expired(ops: Ops, r: Receipt) -> Any:
    """The expiry output of Algorithm 2: IDLE, no places, priority 0, distance 0."""
    return ops.and_(
        r.task == IDLE,
        r.location == NO_PLACE,
        r.prev_location == NO_PLACE,
        r.priority == 0,
        r.distance == 0,
    )


def _conflict_free(ops: Ops, scheds: Sequence[Any]) -> Any:
    """No two robots' receipts, in any of ``scheds``, pick the same treasure."""
    n = len(scheds[0])
    parts = []
    for e, f in combinations(range(n), 2):
        for x in scheds:
            for y in scheds:
                parts.append(
                    ops.not_(ops.and_(x[e].task == PICK, _picks(ops, y[f], x[e].prev_location)))
                )
    return ops.and_(*parts)


def _bool(x: Any) -> Any:
    return z3.BoolVal(x) if isinstance(x, bool) else x


# ------------------------------------------------------------------- domain


def _expired_image(ctx: Context, r: Receipt, n_treasures: int, n_chargers: int) -> Any:
    """``r`` is what the profile's Check Expiration writes for some live receipt."""
    if ctx.threshold is None:
        return False  # expiration off: nothing ever expires
    name = ctx.fresh(f"src{r.robot_id}")
    src = sym_receipt(name, r.robot_id)
    t0 = z3.Int(f"{name}.clock")
    out = ctx.profile.expiry.expire(Z3, src, t0, ctx.threshold)
    return Z3.and_(
        wf_receipt(src, n_treasures, n_chargers, t0),
        src.priority == 1,
        t0 >= 0,
        t0 <= ctx.now,
        out.priority == 0,
        receipt_eq(r, out),
    )


def _state_domain(ctx: Context, s: z3bmc.SymState, params: Params) -> Any:
    """Every receipt of ``s`` in the domain (module docstring)."""
    T, C = params.n_treasures, params.n_chargers
    parts = [ctx.threshold_domain(), s.clock == ctx.now]
    n = len(s.robots)
    for h, rs in enumerate(s.robots):
        own = rs.schedule[h]
        parts += [wf_receipt(own, T, C, ctx.now), own.priority == 1]
        parts.append(_bool(Z3.ite(rs.alive, own.task != DEAD, own.task == DEAD)))
        for k in range(n):
            if k == h:
                continue
            r = rs.schedule[k]
            parts.append(wf_receipt(r, T, C, ctx.now))
            parts.append(Z3.or_(r.priority == 1, _expired_image(ctx, r, T, C)))
            parts.append(r.timestamp <= s.robots[k].schedule[k].timestamp)
    return z3.And(*[_bool(p) for p in parts])


def _params(n: int, **changes: Any) -> Params:
    base: dict[str, Any] = {
        "n_robots": n,
        "n_treasures": N_TREASURES,
        "n_chargers": N_CHARGERS,
        "expiration": 1,  # a placeholder: the scenarios' Expire uses ctx.threshold
    }
    base.update(changes)
    return Params(**base)


def _state(
    n: int,
    now: Any,
    *,
    alive: Sequence[Any] | None = None,
    energy: Sequence[Any] | None = None,
    carrying: Sequence[Any] | None = None,
    links: Sequence[tuple[int, int]] | None = None,
) -> z3bmc.SymState:
    """A symbolic state: every schedule symbolic (``s<i>``), the rest as given."""
    robots = tuple(
        RobotState(
            sym_schedule(f"s{i}", n),
            50.0 if energy is None else energy[i],
            False if carrying is None else carrying[i],
            True if alive is None else alive[i],
            False,
            False,
        )
        for i in range(n)
    )
    linked = set(combinations(range(n), 2)) if links is None else set(links)
    return z3bmc.SymState(robots, now, tuple(p in linked for p in z3bmc.pairs(n)))


def _nice(ctx: Context, s: z3bmc.SymState, extra: Sequence[Any] = ()) -> list[Any]:
    parts: list[Any] = [ctx.now <= 6]
    if isinstance(ctx.threshold, z3.ExprRef):
        parts.append(ctx.threshold <= 3)
    for rs in s.robots:
        for r in rs.schedule:
            parts.append(z3.Or(*[r.distance == z3.RealVal(d) for d in _NICE_DISTANCES]))
    return [*parts, *extra]


# ----------------------------------------------------------------- execution


def _with_schedule(s: Any, i: int, schedule: Any) -> z3bmc.SymState:
    robots = list(s.robots)
    rs = robots[i]
    robots[i] = RobotState(schedule, rs.energy, rs.carrying, rs.alive, rs.arrived, rs.silent)
    return z3bmc.SymState(tuple(robots), s.clock, s.links)


def _step(ctx: Context, model: Model, s: z3bmc.SymState, a: Action) -> z3bmc.SymState:
    """The successor of a symbolic state, by the model's own functions on z3 terms."""
    if isinstance(a, Expire):  # Model._expire, with the scenario's (symbolic) threshold
        if ctx.threshold is None:
            return s
        sched = machine.expire_schedule(
            Z3, ctx.profile.expiry, s.robots[a.robot].schedule, a.robot, s.clock, ctx.threshold
        )
        return _with_schedule(s, a.robot, sched)
    if isinstance(a, Heartbeat):  # Model.step's Heartbeat
        fresh = machine.heartbeat(Z3, s.own(a.robot), s.clock, a.distance)
        return _with_schedule(s, a.robot, s.robots[a.robot].schedule.replace(a.robot, fresh))
    enabled, out = z3bmc.successor(model, s, a, ())
    assert enabled is True, f"{a!r} is not enabled in its scenario"  # links are concrete
    return out


def _decode_state(zm: z3.ModelRef, s: z3bmc.SymState) -> State:
    robots = tuple(
        RobotState(
            decode_schedule(zm, rs.schedule),
            float(decode_value(zm, rs.energy)),
            bool(decode_value(zm, rs.carrying)),
            bool(decode_value(zm, rs.alive)),
            bool(decode_value(zm, rs.arrived)),
            bool(decode_value(zm, rs.silent)),
        )
        for rs in s.robots
    )
    n = len(robots)
    links = tuple(p for p, lk in zip(z3bmc.pairs(n), s.links, strict=True) if lk is True)
    return State(robots, int(decode_value(zm, s.clock)), links)


def _decode_action(zm: z3.ModelRef, a: Action) -> Action:
    changes = {}
    for f in dataclasses.fields(a):  # type: ignore[arg-type]
        v = getattr(a, f.name)
        if isinstance(v, z3.ExprRef):
            v = decode_value(zm, v)
            changes[f.name] = float(v) if f.name == "distance" else v
    return dataclasses.replace(a, **changes) if changes else a  # type: ignore[type-var]


def _decode_values(zm: z3.ModelRef, values: dict[str, Any]) -> dict[str, Any]:
    return {k: (None if v is None else decode_value(zm, v)) for k, v in values.items()}


def _solve(assertions: Sequence[Any], rlimit: int) -> tuple[Any, z3.ModelRef | None, str]:
    s = z3.Solver()
    s.set("rlimit", rlimit)
    s.add(*assertions)
    r = solve(s)
    if r == z3.sat:
        return r, s.model(), ""
    return r, None, s.reason_unknown() if r == z3.unknown else ""


def action_text(a: Action) -> str:
    """``Exchange(0, 1)``, ``Heartbeat(0, 0.5)``: an action with its fields unnamed."""
    args = ", ".join(str(getattr(a, f.name)) for f in dataclasses.fields(a))  # type: ignore[arg-type]
    return f"{type(a).__name__}({args})"


def _fmt_state(s: State, focus: Sequence[tuple[int, int]]) -> str:
    return ", ".join(f"r{h}[{k}] {s.robots[h].schedule[k].short()}" for h, k in focus)


def _decide(ctx: Context, clause: Clause, sc: Scenario, rlimit: int) -> ClauseResult:
    t0 = time.perf_counter()
    model = Model(sc.params, ctx.profile)
    states = _run(ctx, model, sc.initial, sc.actions)
    values = dict(sc.values)
    if sc.compare:
        values["compare"] = _run(ctx, model, sc.initial, sc.compare)
    premise = _bool(sc.premise(Z3, values, states))
    violation = _bool(sc.violation(Z3, values, states))
    r, zm, why = _solve([sc.domain, premise, violation], rlimit)
    res = ClauseResult(clause.name, "unknown", "", scenario=sc.label)
    if r == z3.unknown:
        res.detail = f"{sc.label}: z3 gave no answer ({why}; rlimit {rlimit:.0e})"
    elif r == z3.unsat:
        r2, _, why2 = _solve([sc.domain, premise], rlimit)
        res.status = "proved"
        res.vacuous = r2 == z3.unsat
        res.detail = f"{sc.label}: proved" + (
            " (vacuously: the premise never holds)" if res.vacuous else ""
        )
        if r2 == z3.unknown:
            res.detail += f" (vacuity undecided: {why2})"
    else:
        assert zm is not None
        r3, zm3, _ = _solve([sc.domain, premise, violation, *sc.nice], rlimit)
        if r3 == z3.sat and zm3 is not None:
            zm = zm3
        _counterexample(ctx, sc, zm, res)
    res.seconds = time.perf_counter() - t0
    return res


def _run(ctx: Context, model: Model, s: z3bmc.SymState, actions: Sequence[Action]) -> list[Any]:
    states = [s]
    for a in actions:
        states.append(_step(ctx, model, states[-1], a))
    return states


def _replay(model: Model, initial: State, actions: Sequence[Action]) -> list[State]:
    states = [initial]
    for a in actions:
        states.append(model.step(states[-1], a))
    return states


def _counterexample(ctx: Context, sc: Scenario, zm: z3.ModelRef, res: ClauseResult) -> None:
    values = _decode_values(zm, sc.values)
    initial = _decode_state(zm, sc.initial)
    actions = [_decode_action(zm, a) for a in sc.actions]
    compare = [_decode_action(zm, a) for a in sc.compare]
    thr = values.get("threshold")
    params = dataclasses.replace(sc.params, expiration=None if thr is None else int(thr))
    model = Model(params, ctx.profile)
    run = _replay(model, initial, actions)
    other = _replay(model, initial, compare) if compare else []
    given = {**values, "compare": other} if compare else values
    shown = bool(sc.premise(PY, given, run)) and bool(sc.violation(PY, given, run))
    res.operands = {
        **values,
        "schedules": {i: rs.schedule for i, rs in enumerate(initial.robots)},
    }
    res.replay = Replay(params, initial, actions, run, compare, other)
    steps = "; ".join(action_text(a) for a in actions)
    if not shown:
        res.status = "unknown"
        res.detail = f"{sc.label}: z3 found a counterexample that did not replay on Python values"
        return
    res.status = "counterexample"
    before = _fmt_state(run[0], sc.focus)
    after = _fmt_state(run[-1], sc.focus)
    res.detail = f"{sc.label}: now {values['now']}, threshold {thr}; {before}; {steps} -> {after}"
    if compare:
        alt = "; ".join(action_text(a) for a in compare)
        res.detail += f"; but {alt} -> {_fmt_state(other[-1], sc.focus)}"


# ------------------------------------------------------------------ clauses


def _exchange_scenario(
    ctx: Context,
    label: str,
    n: int,
    actions: list[Action],
    premise: Pred,
    violation: Pred,
    focus: tuple[tuple[int, int], ...],
    compare: Sequence[Action] = (),
    **values: Any,
) -> Scenario:
    params = _params(n)
    s = _state(n, ctx.now)
    extra = [v >= 0 for v in values.values() if isinstance(v, z3.ArithRef)]
    nice = [z3.Or(*[v == z3.RealVal(d) for d in (0, 0.5, 1)]) for v in values.values()]
    return Scenario(
        label,
        s,
        actions,
        z3.And(_state_domain(ctx, s, params), *extra),
        premise,
        violation,
        ctx.base(**values),
        params,
        focus,
        _nice(ctx, s, nice),
        list(compare),
    )


def _sched(st: Any, h: int) -> Any:
    return st.robots[h].schedule


# --- Algorithm 3, the second set of conflicts: priority, then timestamp


def _priority_order(ctx: Context) -> list[Scenario]:
    # Robot h has just expired its copy of third party 2; the other participant holds
    # live news of robot 2 fresher than the news h retired.  After the exchange both
    # hold that live news: the observer's priority-0 receipt never outranks the
    # owner's newer priority-1 receipt.
    out = []
    for h, o in ((0, 1), (1, 0)):

        def premise(ops: Ops, v: dict[str, Any], st: Sequence[Any], h: int = h, o: int = o) -> Any:
            retired, news = _sched(st[0], h)[2], _sched(st[0], o)[2]
            return ops.and_(
                retired.priority == 1,
                _sched(st[1], h)[2].priority == 0,
                news.priority == 1,
                news.timestamp > retired.timestamp,
                _conflict_free(ops, [_sched(st[1], 0), _sched(st[1], 1)]),
            )

        def violation(ops: Ops, v: dict[str, Any], st: Sequence[Any], o: int = o) -> Any:
            news = _sched(st[0], o)[2]
            return ops.not_(
                ops.and_(_eq(ops, _sched(st[2], 0)[2], news), _eq(ops, _sched(st[2], 1)[2], news))
            )

        out.append(
            _exchange_scenario(
                ctx,
                f"robot {h} expires its copy of robot 2, then Exchange(0, 1)",
                3,
                [Expire(h), Exchange(0, 1)],
                premise,
                violation,
                ((0, 2), (1, 2)),
            )
        )
    return out


def _timestamp_order(ctx: Context) -> list[Scenario]:
    def premise(ops: Ops, v: dict[str, Any], st: Sequence[Any]) -> Any:
        x, y = _sched(st[0], 0)[2], _sched(st[0], 1)[2]
        return ops.and_(
            x.priority == y.priority,
            x.timestamp != y.timestamp,
            _conflict_free(ops, [_sched(st[0], 0), _sched(st[0], 1)]),
        )

    def violation(ops: Ops, v: dict[str, Any], st: Sequence[Any]) -> Any:
        x, y = _sched(st[0], 0)[2], _sched(st[0], 1)[2]
        newer = ops.ite(x.timestamp > y.timestamp, x, y)
        return ops.not_(
            ops.and_(_eq(ops, _sched(st[1], 0)[2], newer), _eq(ops, _sched(st[1], 1)[2], newer))
        )

    return [
        _exchange_scenario(
            ctx,
            "Exchange(0, 1), copies of robot 2",
            3,
            [Exchange(0, 1)],
            premise,
            violation,
            ((0, 2), (1, 2)),
        )
    ]


def _timestamp_tie(ctx: Context) -> list[Scenario]:
    # Exchange(0, 1) and, from the same state, Exchange(1, 0): whoever starts, both end
    # with the same one of the two copies.
    def premise(ops: Ops, v: dict[str, Any], st: Sequence[Any]) -> Any:
        x, y = _sched(st[0], 0)[2], _sched(st[0], 1)[2]
        return ops.and_(
            x.priority == y.priority,
            x.timestamp == y.timestamp,
            ops.not_(_eq(ops, x, y)),
            _conflict_free(ops, [_sched(st[0], 0), _sched(st[0], 1)]),
        )

    def violation(ops: Ops, v: dict[str, Any], st: Sequence[Any]) -> Any:
        x, y = _sched(st[0], 0)[2], _sched(st[0], 1)[2]
        a2, b2 = _sched(st[1], 0)[2], _sched(st[1], 1)[2]
        c2, d2 = _sched(v["compare"][1], 0)[2], _sched(v["compare"][1], 1)[2]
        one_of = ops.or_(_eq(ops, a2, x), _eq(ops, a2, y))
        same = ops.and_(_eq(ops, a2, b2), _eq(ops, c2, a2), _eq(ops, d2, a2))
        return ops.not_(ops.and_(same, one_of))

    return [
        _exchange_scenario(
            ctx,
            "Exchange(0, 1) and Exchange(1, 0), copies of robot 2",
            3,
            [Exchange(0, 1)],
            premise,
            violation,
            ((0, 2), (1, 2)),
            [Exchange(1, 0)],
        )
    ]


# --- Algorithm 3, the first set of conflicts: two picks of one treasure


def _apart(ops: Ops, st0: Any) -> Any:
    """Robot 0 and robot 1 made their current receipts apart: each one's copy of the
    other is strictly older than the other's own receipt, and does not pick the
    treasure robot 0 claims."""
    a, b = _sched(st0, 0), _sched(st0, 1)
    t = a[0].prev_location
    return ops.and_(
        b[0].timestamp < a[0].timestamp,
        a[1].timestamp < b[1].timestamp,
        ops.not_(_picks(ops, b[0], t)),
        ops.not_(_picks(ops, a[1], t)),
    )


def _pick_conflict(ops: Ops, st0: Any) -> Any:
    a, b = _sched(st0, 0), _sched(st0, 1)
    return ops.and_(a[0].task == PICK, _picks(ops, b[1], a[0].prev_location), _apart(ops, st0))


def _keeps(ops: Ops, st0: Any, st1: Any, p: int) -> Any:
    """Robot ``p``'s own receipt is still the claim it had."""
    return _eq(ops, _sched(st1, p)[p], _sched(st0, p)[p])


def _still_picks(ops: Ops, st0: Any, st1: Any, p: int) -> Any:
    return _picks(ops, _sched(st1, p)[p], _sched(st0, 0)[0].prev_location)


def _closest_keeps(ctx: Context) -> list[Scenario]:
    def premise(ops: Ops, v: dict[str, Any], st: Sequence[Any]) -> Any:
        d0, d1 = _sched(st[0], 0)[0].distance, _sched(st[0], 1)[1].distance
        return ops.and_(_pick_conflict(ops, st[0]), d0 != d1)

    def violation(ops: Ops, v: dict[str, Any], st: Sequence[Any]) -> Any:
        d0, d1 = _sched(st[0], 0)[0].distance, _sched(st[0], 1)[1].distance
        zero_wins = ops.and_(
            _keeps(ops, st[0], st[1], 0), ops.not_(_still_picks(ops, st[0], st[1], 1))
        )
        one_wins = ops.and_(
            _keeps(ops, st[0], st[1], 1), ops.not_(_still_picks(ops, st[0], st[1], 0))
        )
        return ops.not_(ops.ite(d0 < d1, zero_wins, one_wins))

    return [
        _exchange_scenario(
            ctx, f"pick conflict, {action_text(ex)}", 2, [ex], premise, violation, ((0, 0), (1, 1))
        )
        for ex in (Exchange(0, 1), Exchange(1, 0))
    ]


def _distance_tie(ctx: Context) -> list[Scenario]:
    # Exchange(0, 1) and, from the same state, Exchange(1, 0): exactly one claimant keeps
    # the treasure, the same one whoever starts.
    def premise(ops: Ops, v: dict[str, Any], st: Sequence[Any]) -> Any:
        d0, d1 = _sched(st[0], 0)[0].distance, _sched(st[0], 1)[1].distance
        return ops.and_(_pick_conflict(ops, st[0]), d0 == d1)

    def outcome(ops: Ops, st: Sequence[Any]) -> tuple[Any, Any]:
        """(robot 0 alone keeps, robot 1 alone keeps)"""
        k0 = _still_picks(ops, st[0], st[1], 0)
        k1 = _still_picks(ops, st[0], st[1], 1)
        zero = ops.and_(_keeps(ops, st[0], st[1], 0), ops.not_(k1))
        one = ops.and_(_keeps(ops, st[0], st[1], 1), ops.not_(k0))
        return zero, one

    def violation(ops: Ops, v: dict[str, Any], st: Sequence[Any]) -> Any:
        zero, one = outcome(ops, st)
        zero2, one2 = outcome(ops, v["compare"])
        return ops.not_(ops.or_(ops.and_(zero, zero2), ops.and_(one, one2)))

    return [
        _exchange_scenario(
            ctx,
            "pick conflict at equal distances, Exchange(0, 1) and Exchange(1, 0)",
            2,
            [Exchange(0, 1)],
            premise,
            violation,
            ((0, 0), (1, 1)),
            [Exchange(1, 0)],
        )
    ]


def _pick_vs_collection(ctx: Context) -> list[Scenario]:
    def premise(ops: Ops, v: dict[str, Any], st: Sequence[Any]) -> Any:
        a, b = _sched(st[0], 0), _sched(st[0], 1)
        return ops.and_(
            a[0].task == PICK,
            b[1].task == TaskType.GO_TO_COLLECTION,
            b[1].prev_location == a[0].prev_location,
            _apart(ops, st[0]),
        )

    def violation(ops: Ops, v: dict[str, Any], st: Sequence[Any]) -> Any:
        return ops.not_(ops.and_(_keeps(ops, st[0], st[1], 0), _keeps(ops, st[0], st[1], 1)))

    return [
        _exchange_scenario(
            ctx,
            f"pick vs carry of one treasure, {action_text(ex)}",
            2,
            [ex],
            premise,
            violation,
            ((0, 0), (1, 1)),
        )
        for ex in (Exchange(0, 1), Exchange(1, 0))
    ]


def _loser_yields_itself(ctx: Context) -> list[Scenario]:
    out = []
    for i, j in ((0, 1), (0, 2), (1, 2)):
        (k,) = {0, 1, 2} - {i, j}

        def violation(
            ops: Ops, v: dict[str, Any], st: Sequence[Any], i: int = i, j: int = j, k: int = k
        ) -> Any:
            x, y = _sched(st[0], i)[k], _sched(st[0], j)[k]
            ok = [
                ops.or_(_eq(ops, _sched(st[1], h)[k], x), _eq(ops, _sched(st[1], h)[k], y))
                for h in (i, j)
            ]
            return ops.not_(ops.and_(*ok))

        out.append(
            _exchange_scenario(
                ctx,
                f"Exchange({i}, {j}), third party {k}",
                3,
                [Exchange(i, j)],
                lambda ops, v, st: True,
                violation,
                ((i, k), (j, k)),
            )
        )
    return out


# --- Algorithm 2: Check Expiration


def _expiry_scenario(ctx: Context, label: str, premise: Pred, violation: Pred) -> Scenario:
    return _exchange_scenario(ctx, label, 2, [Expire(0)], premise, violation, ((0, 1),))


def _copy(st: Any) -> Receipt:
    return _sched(st, 0)[1]


def _age(v: dict[str, Any], r: Receipt) -> Any:
    return v["now"] - r.timestamp


def _stale(ops: Ops, v: dict[str, Any], r: Receipt) -> Any:
    return False if v["threshold"] is None else _age(v, r) > v["threshold"]


def _young(ops: Ops, v: dict[str, Any], r: Receipt) -> Any:
    return True if v["threshold"] is None else _age(v, r) <= v["threshold"]


def _expiry_fires(ctx: Context) -> list[Scenario]:
    def premise(ops: Ops, v: dict[str, Any], st: Sequence[Any]) -> Any:
        r = _copy(st[0])
        # with expiration off no age is "older than the threshold": the premise is
        # that the copy is older than any threshold could allow (the paper's example)
        old = _stale(ops, v, r) if v["threshold"] is not None else r.timestamp < v["now"]
        return ops.and_(r.priority == 1, old)

    def violation(ops: Ops, v: dict[str, Any], st: Sequence[Any]) -> Any:
        return _copy(st[1]).priority != 0

    return [
        _expiry_scenario(
            ctx, "robot 0 runs Check Expiration on its copy of robot 1", premise, violation
        )
    ]


def _expiry_only_live(ctx: Context) -> list[Scenario]:
    def premise(ops: Ops, v: dict[str, Any], st: Sequence[Any]) -> Any:
        return _copy(st[0]).priority == 0

    def violation(ops: Ops, v: dict[str, Any], st: Sequence[Any]) -> Any:
        return ops.not_(_eq(ops, _copy(st[1]), _copy(st[0])))

    return [_expiry_scenario(ctx, "Check Expiration on an expired copy", premise, violation)]


def _expiry_output(ctx: Context) -> list[Scenario]:
    def premise(ops: Ops, v: dict[str, Any], st: Sequence[Any]) -> Any:
        return ops.not_(_eq(ops, _copy(st[1]), _copy(st[0])))

    def violation(ops: Ops, v: dict[str, Any], st: Sequence[Any]) -> Any:
        out = _copy(st[1])
        return ops.not_(_is_expired(ops, out))

    return [_expiry_scenario(ctx, "Check Expiration changes a copy", premise, violation)]


def _expiry_spares_young(ctx: Context) -> list[Scenario]:
    def premise(ops: Ops, v: dict[str, Any], st: Sequence[Any]) -> Any:
        return _young(ops, v, _copy(st[0]))

    def violation(ops: Ops, v: dict[str, Any], st: Sequence[Any]) -> Any:
        return ops.not_(_eq(ops, _copy(st[1]), _copy(st[0])))

    return [
        _expiry_scenario(
            ctx, "Check Expiration on a copy younger than the threshold", premise, violation
        )
    ]


def _expired_copy_kept(ctx: Context) -> list[Scenario]:
    # Robot h has just expired its copy of third party 2 (retiring news of timestamp
    # t); the other participant's copy is no newer than t.  After the exchange h still
    # holds the expired receipt: only strictly newer news replaces it.
    out = []
    for h, o in ((0, 1), (1, 0)):

        def premise(ops: Ops, v: dict[str, Any], st: Sequence[Any], h: int = h, o: int = o) -> Any:
            retired, other = _sched(st[0], h)[2], _sched(st[0], o)[2]
            return ops.and_(
                retired.priority == 1,
                _sched(st[1], h)[2].priority == 0,
                other.timestamp <= retired.timestamp,
                _conflict_free(ops, [_sched(st[1], 0), _sched(st[1], 1)]),
            )

        def violation(ops: Ops, v: dict[str, Any], st: Sequence[Any], h: int = h) -> Any:
            return ops.not_(_eq(ops, _sched(st[2], h)[2], _sched(st[1], h)[2]))

        out.append(
            _exchange_scenario(
                ctx,
                f"robot {h} expires its copy of robot 2, then Exchange(0, 1)",
                3,
                [Expire(h), Exchange(0, 1)],
                premise,
                violation,
                ((0, 2), (1, 2)),
            )
        )
    return out


# --- receipts: the heartbeat, DEAD robots, chargers


def _heartbeat_news_spreads(ctx: Context) -> list[Scenario]:
    out = []
    for o in (0, 1):
        d = z3.Real(f"d{o}")

        def violation(ops: Ops, v: dict[str, Any], st: Sequence[Any], o: int = o) -> Any:
            before, beat = _sched(st[0], o)[o], _sched(st[1], o)[o]
            x, y = _sched(st[2], 0)[o], _sched(st[2], 1)[o]
            stamped = ops.and_(
                beat.timestamp == v["now"],
                beat.distance == v["distance"],
                *[
                    getattr(beat, f) == getattr(before, f)
                    for f in ("task", "location", "prev_location", "priority")
                ],
            )
            kept = ops.or_(
                _eq(ops, x, beat), ops.and_(beat.task == PICK, _is_yield(ops, x, v["now"]))
            )
            return ops.not_(ops.and_(stamped, _eq(ops, x, y), kept))

        out.append(
            _exchange_scenario(
                ctx,
                f"Heartbeat({o}), then Exchange(0, 1)",
                2,
                [Heartbeat(o, d), Exchange(0, 1)],
                lambda ops, v, st: True,
                violation,
                ((0, o), (1, o)),
                distance=d,
            )
        )
    return out


def _dead_receipt_spreads(ctx: Context) -> list[Scenario]:
    out = []
    for ex in (Exchange(0, 1), Exchange(1, 0)):
        params = _params(2)
        s = _state(2, ctx.now, alive=(True, False))

        def violation(ops: Ops, v: dict[str, Any], st: Sequence[Any], ex: Exchange = ex) -> Any:
            dead = _sched(st[0], 1)[1]
            if ex.robot == 1:  # a dead robot starts no merges: nothing changes
                same = [
                    _eq(ops, _sched(st[1], h)[k], _sched(st[0], h)[k])
                    for h in (0, 1)
                    for k in (0, 1)
                ]
                return ops.not_(ops.and_(*same))
            return ops.not_(
                ops.and_(_eq(ops, _sched(st[1], 0)[1], dead), _eq(ops, _sched(st[1], 1)[1], dead))
            )

        out.append(
            Scenario(
                f"robot 1 is DEAD, {action_text(ex)}",
                s,
                [ex],
                _state_domain(ctx, s, params),
                lambda ops, v, st: True,
                violation,
                ctx.base(),
                params,
                ((0, 1), (1, 1)),
                _nice(ctx, s),
            )
        )
    return out


def _dead_is_final(ctx: Context) -> list[Scenario]:
    params = _params(2)
    e, d = z3.Real("energy0"), z3.Real("d")
    carry, alive = z3.Bool("carrying0"), z3.Bool("alive0")
    s = _state(2, ctx.now, alive=(alive, True), energy=(e, 50.0), carrying=(carry, False))

    def premise(ops: Ops, v: dict[str, Any], st: Sequence[Any]) -> Any:
        r0 = st[0].robots[0]
        loss = (
            params.alpha
            + params.beta * v["distance"]
            + params.gamma * ops.ite(r0.carrying, 1.0, 0.0)
        )
        return ops.or_(ops.not_(r0.alive), r0.energy - loss <= 0)

    def violation(ops: Ops, v: dict[str, Any], st: Sequence[Any]) -> Any:
        drained, acted, again = st[1].robots[0], st[2].robots[0], st[3].robots[0]
        own = [x.schedule[0] for x in (drained, acted, again)]
        ok = ops.and_(
            *[r.task == DEAD for r in own],
            own[0].timestamp == v["now"],
            own[2].timestamp == v["now"],
            ops.not_(drained.alive),
            ops.not_(again.alive),
            _eq(ops, own[1], own[0]),  # Act leaves a dead robot's receipt
            acted.energy == drained.energy,
            again.energy >= 0,
        )
        return ops.not_(ok)

    nice = [
        z3.Or(*[d == z3.RealVal(x) for x in (0, 0.5, 1)]),
        z3.Or(*[e == z3.RealVal(x) for x in (0, 0.005, 1, 50)]),
    ]
    return [
        Scenario(
            "robot 0 dies (or is dead): Drain(0, d), Act(0), Drain(0, d)",
            s,
            [Drain(0, d), Act(0), Drain(0, d)],
            # a dead robot has no energy left (nothing recharges it)
            z3.And(_state_domain(ctx, s, params), e >= 0, d >= 0, z3.Or(alive, e == 0)),
            premise,
            violation,
            ctx.base(distance=d),
            params,
            ((0, 0),),
            _nice(ctx, s, nice),
        )
    ]


def _charger_least_used(ctx: Context) -> list[Scenario]:
    params = _params(3, n_chargers=2)
    e = z3.Real("energy0")
    s = _state(3, ctx.now, energy=(e, 50.0, 50.0))

    def count(ops: Ops, sched: Any, c: int) -> Any:
        return machine.charger_load(ops, sched, c)

    def premise(ops: Ops, v: dict[str, Any], st: Sequence[Any]) -> Any:
        r0 = st[0].robots[0]
        return ops.and_(r0.schedule[0].task == IDLE, r0.energy < params.low_energy)

    def violation(ops: Ops, v: dict[str, Any], st: Sequence[Any]) -> Any:
        sched, new = _sched(st[0], 0), _sched(st[1], 0)[0]
        c0, c1 = count(ops, sched, 0), count(ops, sched, 1)
        want = ops.ite(c1 < c0, charger(1), charger(0))
        return ops.not_(ops.and_(new.task == TaskType.GO_TO_RECHARGE, new.location == want))

    nice = [z3.Or(*[e == z3.RealVal(x) for x in (0, 10, 39)])]
    return [
        Scenario(
            "an IDLE robot low on energy acts (2 chargers, 3 robots)",
            s,
            [Act(0)],
            z3.And(_state_domain(ctx, s, params), e >= 0),
            premise,
            violation,
            ctx.base(),
            params,
            ((0, 0), (0, 1), (0, 2)),
            _nice(ctx, s, nice),
        )
    ]


# ------------------------------------------------------------------ registry

#: The clause lemmas by name, in catalog order.  What each one states, and which
#: clause of the paper it is, is its catalog entry (``get_property(name)``).
CLAUSE_LEMMAS: dict[str, Clause] = {
    c.name: c
    for c in (
        Clause("priority_order", _priority_order),
        Clause("timestamp_order", _timestamp_order),
        Clause("timestamp_tie", _timestamp_tie),
        Clause("closest_keeps", _closest_keeps),
        Clause("distance_tie", _distance_tie),
        Clause("pick_vs_collection", _pick_vs_collection),
        Clause("loser_yields_itself", _loser_yields_itself),
        Clause("expiry_fires", _expiry_fires),
        Clause("expiry_only_live", _expiry_only_live),
        Clause("expiry_output", _expiry_output),
        Clause("expiry_spares_young", _expiry_spares_young),
        Clause("expired_copy_kept", _expired_copy_kept),
        Clause("heartbeat_news_spreads", _heartbeat_news_spreads),
        Clause("dead_is_final", _dead_is_final),
        Clause("dead_receipt_spreads", _dead_receipt_spreads),
        Clause("charger_least_used", _charger_least_used),
    )
}


def clause_names() -> list[str]:
    """The clause lemmas' names, in catalog order."""
    return list(CLAUSE_LEMMAS)


def decide(
    clause: Clause | str,
    profile: Profile | str,
    *,
    expiration: Any = "default",
    rlimit: int = RLIMIT,
) -> ClauseResult:
    """Decide one clause for one profile (every scenario; the first counterexample wins)."""
    c = _lookup(clause) if isinstance(clause, str) else clause
    p = get_profile(profile) if isinstance(profile, str) else profile
    ctx = Context(p, expiration)
    t0 = time.perf_counter()
    results = [_decide(ctx, c, sc, rlimit) for sc in c.scenarios(ctx)]
    seconds = time.perf_counter() - t0
    for r in results:
        if r.status == "counterexample":
            r.seconds = seconds
            return r
    unknown = [r for r in results if r.status == "unknown"]
    if unknown:
        unknown[0].seconds = seconds
        return unknown[0]
    vacuous = all(r.vacuous for r in results)
    kind = "vacuously proved" if vacuous else "proved"
    detail = (
        f"{kind} ({len(results)} scenario{'s' if len(results) > 1 else ''}: "
        + "; ".join(r.scenario for r in results)
        + ")"
    )
    return ClauseResult(c.name, "proved", detail, vacuous, seconds=seconds)


def clause_results(
    profile: Profile | str,
    names: Sequence[str] | None = None,
    *,
    expiration: Any = "default",
    rlimit: int = RLIMIT,
) -> dict[str, ClauseResult]:
    """Decide the clause lemmas ``names`` (default: all) for ``profile``.

    ``expiration`` is ``"default"`` (every threshold >= 0), ``None`` (expiry off, as
    ``mrtm check --expiration off``: nothing expires) or a threshold.
    """
    wanted = clause_names() if names is None else list(names)
    for n in wanted:
        _lookup(n)
    return {n: decide(n, profile, expiration=expiration, rlimit=rlimit) for n in wanted}


def _lookup(name: str) -> Clause:
    try:
        return CLAUSE_LEMMAS[name]
    except KeyError:
        raise UnknownNameError("clause", name, CLAUSE_LEMMAS) from None


__all__ = [
    "CLAUSE_LEMMAS",
    "RLIMIT",
    "Clause",
    "ClauseResult",
    "Context",
    "Replay",
    "Scenario",
    "action_text",
    "clause_names",
    "clause_results",
    "decide",
]
