"""The z3 side of the expression layer: the model's rules, run on z3 terms.

:class:`Z3Ops` implements :class:`mrtm.model.ops.Ops` so that the *same* rule
functions the model runs (``profile.merge.merge``, ``profile.merge.combine``,
``profile.expiry.expire``, ``beaten_claim``, ``newer``, ``join_receipt``) build z3
terms.  A symbolic receipt is an ordinary :class:`~mrtm.model.Receipt` whose fields
are z3 terms (its ``robot_id`` stays a Python int: :class:`~mrtm.model.Schedule`
validates it).  There is no second, hand-written z3 copy of any rule.

Domain of the symbolic receipts (the assumptions every z3 verdict rests on), see
:func:`wf_receipt`:

- ``task`` in 0..6; ``priority`` in {0, 1}; ``timestamp`` in ``-1..now``; ``distance >= 0``.
- places follow the encoding: ``-1`` none, treasures ``0..T-1``, chargers ``100..100+C-1``,
  collection ``200``;
- the task fixes the places: IDLE and DEAD have none; GO_TO_PICK has
  ``location == prev_location`` a treasure; GO_TO_COLLECTION goes to the collection
  point carrying the treasure in ``prev_location``; the three charger tasks have
  ``location == prev_location`` a charger;
- priority 0 (an expired receipt) is IDLE with distance 0.

:func:`wf_receipt` is also checked on every state the explicit checkers reach
(``tests/test_z3.py``), so the domain is known to contain the reachable receipts.
"""

from __future__ import annotations

from collections.abc import Sequence
from fractions import Fraction
from typing import Any, TypeVar

import z3

from mrtm.model import (
    COLLECTION,
    NO_PLACE,
    PY,
    Receipt,
    Schedule,
    TaskType,
    charger,
)

T = TypeVar("T")

_FIELDS = ("task", "location", "prev_location", "timestamp", "priority", "distance")


#: What z3 answers when a Ctrl-C lands inside a query: it catches SIGINT itself and
#: returns ``unknown``, so Python never sees the interrupt.
_KEYBOARD = "interrupted from keyboard"


def solve(solver: z3.Solver, *assumptions: Any) -> Any:
    """``solver.check(*assumptions)``, with a Ctrl-C raised as :class:`KeyboardInterrupt`.

    z3 swallows a SIGINT that lands during a query and answers ``unknown``; left
    alone, an interrupted ``mrtm check`` carries on and reports the query as
    unanswered, so a verdict would depend on when the user pressed Ctrl-C.  Every
    query of the project goes through here.
    """
    r = solver.check(*assumptions)
    if r == z3.unknown and solver.reason_unknown() == _KEYBOARD:
        raise KeyboardInterrupt
    return r


def _is_expr(x: Any) -> bool:
    return isinstance(x, z3.ExprRef)


def _bool(x: Any) -> Any:
    """A z3 Bool (Python bools are coerced)."""
    if isinstance(x, bool):
        return z3.BoolVal(x)
    return x


def _num(x: Any) -> Any:
    """Python numbers (IntEnum included) as plain ints/floats; z3 terms unchanged."""
    if _is_expr(x):
        return x
    if isinstance(x, bool):
        return x
    if isinstance(x, int):
        return int(x)
    return x


class Z3Ops:
    """:class:`~mrtm.model.ops.Ops` building z3 terms (Python values pass through)."""

    def ite(self, cond: Any, then: T, other: T) -> T:
        if then is other:
            return then
        if isinstance(cond, bool):
            return then if cond else other
        if z3.is_true(cond):
            return then
        if z3.is_false(cond):
            return other
        if isinstance(then, Receipt) and isinstance(other, Receipt):
            if then.robot_id != other.robot_id:
                raise ValueError(f"ite on receipts of robots {then.robot_id} and {other.robot_id}")
            vals = {f: self.ite(cond, getattr(then, f), getattr(other, f)) for f in _FIELDS}
            return Receipt(  # type: ignore[return-value]
                vals["task"],
                vals["location"],
                then.robot_id,
                vals["prev_location"],
                vals["timestamp"],
                vals["priority"],
                vals["distance"],
            )
        a, b = _num(then), _num(other)
        if not _is_expr(a) and not _is_expr(b) and a == b and type(a) is type(b):
            return then
        if isinstance(a, bool) or isinstance(b, bool):
            a, b = _bool(a), _bool(b)
        elif isinstance(a, float) or isinstance(b, float):
            a = z3.RealVal(a) if not _is_expr(a) else a
            b = z3.RealVal(b) if not _is_expr(b) else b
        return z3.If(cond, a, b)  # type: ignore[no-any-return]

    def and_(self, *conds: Any) -> Any:
        rest = []
        for c in conds:
            if isinstance(c, bool) or z3.is_false(c) or z3.is_true(c):
                if c is False or z3.is_false(_bool(c)):
                    return False
                continue
            rest.append(c)
        if not rest:
            return True
        return rest[0] if len(rest) == 1 else z3.And(*rest)

    def or_(self, *conds: Any) -> Any:
        rest = []
        for c in conds:
            if isinstance(c, bool) or z3.is_false(c) or z3.is_true(c):
                if c is True or z3.is_true(_bool(c)):
                    return True
                continue
            rest.append(c)
        if not rest:
            return False
        return rest[0] if len(rest) == 1 else z3.Or(*rest)

    def not_(self, cond: Any) -> Any:
        if isinstance(cond, bool):
            return not cond
        return z3.Not(cond)

    def abs_(self, x: Any) -> Any:
        if not _is_expr(x):
            return abs(x)
        return z3.If(x >= 0, x, -x)


#: The instance every caller shares.
Z3 = Z3Ops()


# --------------------------------------------------------------- symbolic data


def sym_receipt(name: str, robot_id: int) -> Receipt:
    """A receipt about ``robot_id`` whose fields are fresh z3 constants ``name.field``."""
    return Receipt(
        z3.Int(f"{name}.task"),  # type: ignore[arg-type]
        z3.Int(f"{name}.location"),  # type: ignore[arg-type]
        robot_id,
        z3.Int(f"{name}.prev"),  # type: ignore[arg-type]
        z3.Int(f"{name}.ts"),  # type: ignore[arg-type]
        z3.Int(f"{name}.prio"),  # type: ignore[arg-type]
        z3.Real(f"{name}.dist"),  # type: ignore[arg-type]
    )


def sym_schedule(name: str, n: int) -> Schedule:
    """A schedule of ``n`` symbolic receipts named ``name[k]``."""
    return Schedule(tuple(sym_receipt(f"{name}[{k}]", k) for k in range(n)))


def _one_of(x: Any, values: Sequence[int]) -> Any:
    return z3.Or(*[x == v for v in values])


def wf_receipt(r: Receipt, n_treasures: int, n_chargers: int, now: Any | None = None) -> Any:
    """The domain constraint of one (symbolic or concrete) receipt; see the module doc."""
    ops = Z3
    treasures = list(range(n_treasures))
    chargers = [charger(k) for k in range(n_chargers)]
    task = r.task
    is_ = {t: task == int(t) for t in TaskType}
    no_places = ops.and_(r.location == NO_PLACE, r.prev_location == NO_PLACE)
    parts = [
        ops.and_(task >= 0, task <= 6),
        ops.or_(r.priority == 0, r.priority == 1),
        r.timestamp >= -1,
        r.distance >= 0,
        ops.or_(ops.not_(is_[TaskType.IDLE]), no_places),
        ops.or_(ops.not_(is_[TaskType.DEAD]), no_places),
        ops.or_(
            ops.not_(is_[TaskType.GO_TO_PICK]),
            ops.and_(r.location == r.prev_location, _in(r.location, treasures)),
        ),
        ops.or_(
            ops.not_(is_[TaskType.GO_TO_COLLECTION]),
            ops.and_(r.location == COLLECTION, _in(r.prev_location, treasures)),
        ),
        *[
            ops.or_(
                ops.not_(is_[t]),
                ops.and_(r.location == r.prev_location, _in(r.location, chargers)),
            )
            for t in (TaskType.GO_TO_RECHARGE, TaskType.RECHARGING, TaskType.WAIT_FOR_RECHARGING)
        ],
        ops.or_(r.priority == 1, ops.and_(is_[TaskType.IDLE], r.distance == 0)),
    ]
    if now is not None:
        parts.append(r.timestamp <= now)
    return ops.and_(*parts)


def _in(x: Any, values: Sequence[int]) -> Any:
    if not _is_expr(x):
        return x in values
    return _one_of(x, values) if values else False


def wf_schedule(s: Schedule, n_treasures: int, n_chargers: int, now: Any | None = None) -> Any:
    return Z3.and_(*[wf_receipt(r, n_treasures, n_chargers, now) for r in s])


def receipt_eq(x: Receipt, y: Receipt) -> Any:
    return Z3.and_(*[getattr(x, f) == getattr(y, f) for f in _FIELDS])


def schedule_eq(x: Schedule, y: Schedule) -> Any:
    return Z3.and_(*[receipt_eq(a, b) for a, b in zip(x, y, strict=True)])


# ------------------------------------------------------------------- decoding


def _value(model: z3.ModelRef, term: Any) -> Any:
    if not _is_expr(term):
        return term
    v = model.eval(term, model_completion=True)
    if z3.is_int_value(v):
        return v.as_long()
    if z3.is_rational_value(v):
        return float(Fraction(v.numerator_as_long(), v.denominator_as_long()))
    if z3.is_true(v):
        return True
    if z3.is_false(v):
        return False
    raise ValueError(f"cannot decode z3 value {v}")


def decode_receipt(model: z3.ModelRef, r: Receipt) -> Receipt:
    """The concrete receipt a z3 model assigns to a symbolic one."""
    vals = {f: _value(model, getattr(r, f)) for f in _FIELDS}
    return Receipt(
        TaskType(vals["task"]),
        vals["location"],
        r.robot_id,
        vals["prev_location"],
        vals["timestamp"],
        vals["priority"],
        float(vals["distance"]),
    )


def decode_schedule(model: z3.ModelRef, s: Schedule) -> Schedule:
    return Schedule(tuple(decode_receipt(model, r) for r in s))


def decode_value(model: z3.ModelRef, term: Any) -> Any:
    return _value(model, term)


def concrete_wf(r: Receipt, n_treasures: int, n_chargers: int) -> bool:
    """:func:`wf_receipt` on a concrete receipt, as a Python bool."""
    v = wf_receipt(r, n_treasures, n_chargers)
    if isinstance(v, bool):
        return v
    return bool(z3.is_true(z3.simplify(v)))


__all__ = [
    "PY",
    "Z3",
    "Z3Ops",
    "concrete_wf",
    "decode_receipt",
    "decode_schedule",
    "decode_value",
    "receipt_eq",
    "schedule_eq",
    "solve",
    "sym_receipt",
    "sym_schedule",
    "wf_receipt",
    "wf_schedule",
]
