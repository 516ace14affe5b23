"""How a clause of :mod:`.clauses` is decided: its scenario, the symbolic domain,
the run on z3 terms with the model's own functions, and the decoded, replayed
counterexample.

:mod:`.clauses` holds the clauses themselves (one lemma each) and their registry;
this module is the machinery they share (its module docstring says what a verdict
rests on).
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
    Action,
    ConfigError,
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
