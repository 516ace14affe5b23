"""z3 queries on the rules themselves (the model's rule code run on z3 terms).

Each query returns a :class:`Z3Result`: ``proved`` (the negation is unsat),
``counterexample`` (with concrete, decoded receipts/schedules, re-checked by
running the same rule on Python values) or ``unknown`` (z3's resource limit, a
count, ran out).

- :func:`algebra`: commutativity, associativity, idempotence of ``combine`` on
  symbolic schedules of ``n`` robots (``n = 1`` is the single-entry case).
- :func:`double_pick`: after ``merge(a, b, i, j)``, are the own receipts of ``i``
  (in ``a'``) and ``j`` (in ``b'``) both GO_TO_PICK on one treasure?
- :func:`expiry_bound`: is every live peer receipt written at ``t`` expired
  (IDLE) once ``now >= t + threshold + 1``?
- :func:`expiry_can_fire`: can Check Expiration change any receipt at all?
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any, Literal

import z3

from mrtm.model import PY, MergeRule, Receipt, Schedule, TaskType
from mrtm.model.rules import ExpiryRule

from .z3ops import (
    Z3,
    decode_receipt,
    decode_schedule,
    decode_value,
    schedule_eq,
    solve,
    sym_receipt,
    sym_schedule,
    wf_receipt,
    wf_schedule,
)

Status = Literal["proved", "counterexample", "unknown"]

#: Domain sizes of the symbolic receipts in the algebra queries.
N_TREASURES = 2
N_CHARGERS = 1


@dataclass
class Z3Result:
    query: str
    status: Status
    seconds: float
    n: int = 0
    operands: list[Any] = field(default_factory=list)  # decoded Schedules / Receipts
    now: int | None = None
    note: str = ""
    data: dict[str, Any] = field(default_factory=dict)


#: z3's resource limit per query (a count: the same answer on every machine and under
#: any load; the catalog's queries take at most about 4e7: lease, n = 3).
RLIMIT = 200_000_000


def _solve(goal_negation: Any, rlimit: int, nice: Any) -> tuple[str, z3.ModelRef | None, float]:
    """Check ``goal_negation``; on sat, try once more under ``nice`` (small, readable
    values) so that a counterexample reads well.  The time reported is the first query's."""
    s = z3.Solver()
    s.set("rlimit", rlimit)
    s.add(goal_negation)
    t0 = time.perf_counter()
    r = solve(s)
    dt = time.perf_counter() - t0
    if r == z3.sat:
        model = s.model()
        s.add(nice)
        if solve(s) == z3.sat:
            model = s.model()
        return "sat", model, dt
    if r == z3.unsat:
        return "unsat", None, dt
    return "unknown", None, dt


def _nice(receipts: list[Receipt], now: Any) -> Any:
    """Readable values: clock <= 6, distances in {0, 0.5, 1, 1.5, 2}."""
    parts = [now >= 0, now <= 6]
    for r in receipts:
        parts.append(z3.Or(*[r.distance == z3.RealVal(d) for d in (0, 0.5, 1, 1.5, 2)]))
    return z3.And(*parts)


def algebra(
    merge: MergeRule,
    law: str,
    n: int,
    rlimit: int = RLIMIT,
    n_treasures: int = N_TREASURES,
    n_chargers: int = N_CHARGERS,
) -> Z3Result:
    """Decide one merge-algebra law (``merge_commutative`` / ``_associative`` / ``_idempotent``)."""
    now = z3.Int("now")
    a, b, c = (sym_schedule(x, n) for x in "abc")

    def comb(ops: Any, x: Schedule, y: Schedule, t: Any) -> Schedule:
        return merge.combine(ops, x, y, t)

    if law == "merge_commutative":
        operands = [a, b]
        lhs, rhs = comb(Z3, a, b, now), comb(Z3, b, a, now)
    elif law == "merge_associative":
        operands = [a, b, c]
        lhs = comb(Z3, comb(Z3, a, b, now), c, now)
        rhs = comb(Z3, a, comb(Z3, b, c, now), now)
    elif law == "merge_idempotent":
        operands = [a]
        lhs, rhs = comb(Z3, a, a, now), a
    else:
        raise ValueError(f"not an algebra law: {law}")
    dom = z3.And(*[wf_schedule(x, n_treasures, n_chargers, now) for x in operands])
    nice = _nice([r for x in operands for r in x], now)
    status, model, dt = _solve(z3.And(dom, z3.Not(schedule_eq(lhs, rhs))), rlimit, nice)
    res = Z3Result(f"{law} n={n}", _status(status), dt, n)
    if model is not None:
        ops = [decode_schedule(model, x) for x in operands]
        t = decode_value(model, now)
        res.operands, res.now = ops, t
        lhs_c, rhs_c = _concrete_sides(merge, law, ops, t)
        res.data = {"lhs": lhs_c, "rhs": rhs_c}
        if lhs_c == rhs_c:  # decoding lost precision: should never happen
            res.status = "unknown"
            res.note = "z3 model did not replay on Python values"
    return res


def _concrete_sides(
    merge: MergeRule, law: str, ops: list[Schedule], now: int
) -> tuple[Schedule, Schedule]:
    if law == "merge_commutative":
        a, b = ops
        return merge.combine(PY, a, b, now), merge.combine(PY, b, a, now)
    if law == "merge_associative":
        a, b, c = ops
        return (
            merge.combine(PY, merge.combine(PY, a, b, now), c, now),
            merge.combine(PY, a, merge.combine(PY, b, c, now), now),
        )
    (a,) = ops
    return merge.combine(PY, a, a, now), a


def double_pick(
    merge: MergeRule,
    n: int,
    i: int,
    j: int,
    rlimit: int = RLIMIT,
    n_treasures: int = N_TREASURES,
    n_chargers: int = N_CHARGERS,
) -> Z3Result:
    """Can ``merge(a, b, i, j)`` leave the own receipts of ``i`` and ``j`` on one treasure?"""
    now = z3.Int("now")
    a, b = sym_schedule("a", n), sym_schedule("b", n)
    a2, b2 = merge.merge(Z3, a, b, i, j, now)
    ri, rj = a2[i], b2[j]
    bad = z3.And(
        ri.task == int(TaskType.GO_TO_PICK),
        rj.task == int(TaskType.GO_TO_PICK),
        ri.prev_location == rj.prev_location,
    )
    dom = z3.And(
        wf_schedule(a, n_treasures, n_chargers, now), wf_schedule(b, n_treasures, n_chargers, now)
    )
    status, model, dt = _solve(z3.And(dom, bad), rlimit, _nice([*a, *b], now))
    # sat means a counterexample exists: the negated goal is "bad"
    res = Z3Result(f"no_double_pick n={n} i={i} j={j}", _status(status), dt, n)
    if model is not None:
        sa, sb = decode_schedule(model, a), decode_schedule(model, b)
        t = decode_value(model, now)
        res.operands, res.now = [sa, sb], t
        ca, cb = merge.merge(PY, sa, sb, i, j, t)
        res.data = {"a_after": ca, "b_after": cb, "i": i, "j": j}
        ok = (
            ca[i].task == TaskType.GO_TO_PICK
            and cb[j].task == TaskType.GO_TO_PICK
            and ca[i].prev_location == cb[j].prev_location
        )
        if not ok:
            res.status, res.note = "unknown", "z3 model did not replay on Python values"
    return res


def expiry_bound(expiry: ExpiryRule, threshold: int, rlimit: int = RLIMIT) -> Z3Result:
    """Is a live GO_TO_PICK claim written at ``t`` IDLE after expiry at every
    ``now >= t + threshold + 1``?"""
    r = sym_receipt("r", 0)
    now = z3.Int("now")
    out = expiry.expire(Z3, r, now, threshold)
    dom = z3.And(
        wf_receipt(r, N_TREASURES, N_CHARGERS),
        r.priority == 1,
        r.task == int(TaskType.GO_TO_PICK),
        now >= r.timestamp + threshold + 1,
    )
    nice = z3.And(_nice([r], now), now <= r.timestamp + threshold + 1, r.timestamp >= 0)
    status, model, dt = _solve(z3.And(dom, z3.Not(_is_idle(out))), rlimit, nice)
    res = Z3Result(f"expiry_bound threshold={threshold}", _status(status), dt, 1)
    if model is not None:
        rc = decode_receipt(model, r)
        t = decode_value(model, now)
        res.operands, res.now = [rc], t
        res.data = {"after": expiry.expire(PY, rc, t, threshold)}
    return res


def expiry_can_fire(expiry: ExpiryRule, threshold: int, rlimit: int = RLIMIT) -> Z3Result:
    """Witness query: is there a receipt from the past that Check Expiration changes?

    ``proved`` here means "it can fire" (a witness was found); ``counterexample`` is
    not used; a proof that it never fires has status ``"never"`` in ``data``.
    """
    r = sym_receipt("r", 0)
    now = z3.Int("now")
    out = expiry.expire(Z3, r, now, threshold)
    dom = z3.And(wf_receipt(r, N_TREASURES, N_CHARGERS, now), now >= 0)
    changed = z3.Not(z3.And(*[getattr(out, f) == getattr(r, f) for f in _FIELDS]))
    status, model, dt = _solve(z3.And(dom, changed), rlimit, _nice([r], now))
    res = Z3Result(f"expiry_can_fire threshold={threshold}", "unknown", dt, 1)
    if status == "sat" and model is not None:
        res.status = "proved"
        res.operands, res.now = [decode_receipt(model, r)], decode_value(model, now)
    elif status == "unsat":
        res.status = "counterexample"
        res.data = {"never": True}
        res.note = "no receipt with timestamp <= now is ever changed by Check Expiration"
    return res


_FIELDS = ("task", "location", "prev_location", "timestamp", "priority", "distance")


def _is_idle(r: Receipt) -> Any:
    v = r.task == int(TaskType.IDLE)
    return z3.BoolVal(v) if isinstance(v, bool) else v


def _status(s: str) -> Status:
    return {"sat": "counterexample", "unsat": "proved"}.get(s, "unknown")  # type: ignore[return-value]
