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

import time
from collections.abc import Sequence
from typing import Any

import z3

from mrtm.model import (
    Act,
    Action,
    Drain,
    Exchange,
    Expire,
    Heartbeat,
    Ops,
    Profile,
    Receipt,
    TaskType,
    UnknownNameError,
    charger,
    get_profile,
    machine,
)

from .clause_engine import (
    DEAD,
    IDLE,
    PICK,
    RLIMIT,
    Clause,
    ClauseResult,
    Context,
    Pred,
    Replay,
    Scenario,
    _conflict_free,
    _decide,
    _eq,
    _is_expired,
    _is_yield,
    _nice,
    _params,
    _picks,
    _state,
    _state_domain,
    action_text,
)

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
