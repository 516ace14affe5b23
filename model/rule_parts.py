"""The ``sound`` rules as compositions of named clauses: the one definition of them.

Check Expiration is three clauses (when a receipt is old enough, which receipts may
expire, what the expired receipt says); Check Validation is six (the order on two
copies of a receipt, what a participant keeps of its own receipt, who is closer in a
pick conflict, whether the conflict needs the same treasure, who yields, what the
yielding robot writes).  :func:`expire_fn` and :func:`merge_fn` build a rule from
them; with the defaults they build ``sound``'s rules (:mod:`mrtm.model.rules`).
:mod:`mrtm.properties.mutants` swaps one clause at a time to measure the catalog.

Everything is written against :class:`~mrtm.model.ops.Ops`.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping, Sequence
from typing import Any

from .ops import Ops
from .receipt import Receipt, Schedule, TaskType, idle_receipt

# ---------------------------------------------------------------- expiry clauses

AgeFn = Callable[[Ops, Receipt, Any, int], Any]
GuardFn = Callable[[Ops, Receipt], Any]
FormFn = Callable[[Ops, Receipt, Any], Receipt]
ExpireFn = Callable[[Ops, Receipt, Any, int], Receipt]
MergeFn = Callable[
    [Ops, Schedule, Schedule, int | None, int | None, Any], tuple[Schedule, Schedule]
]


def expired_receipt(robot_id: int, timestamp: Any) -> Receipt:
    """IDLE, no places, priority 0: what an observer writes when a receipt expires."""
    return idle_receipt(robot_id, timestamp=timestamp, priority=0, distance=0.0)


def age_over(ops: Ops, r: Receipt, now: Any, threshold: int) -> Any:
    """``sound``: older than the threshold."""
    return now - r.timestamp > threshold


def guard_live(ops: Ops, r: Receipt) -> Any:
    """``sound``: only live news (priority 1) expires."""
    return r.priority > 0


def form_retired(ops: Ops, r: Receipt, now: Any) -> Receipt:
    """``sound``: the expired receipt keeps the timestamp of the news it retires, so it
    ranks above that news and every older copy, and below anything newer."""
    return expired_receipt(r.robot_id, r.timestamp)


def expire_fn(
    age: AgeFn = age_over, guard: GuardFn = guard_live, form: FormFn = form_retired
) -> ExpireFn:
    """Check Expiration from its three clauses; the defaults give ``sound``'s rule."""

    def expire(ops: Ops, r: Receipt, now: Any, threshold: int) -> Receipt:
        fire = ops.and_(age(ops, r, now, threshold), guard(ops, r))
        return ops.ite(fire, form(ops, r, now), r)

    return expire


# ----------------------------------------------------------------- merge clauses

KeyFn = Callable[[Receipt], Any]
CmpFn = Callable[[Ops, Any, Any], Any]
OrderFn = Callable[[Ops, Receipt, Receipt], Any]
OwnFn = Callable[[Receipt, Receipt, Receipt], Receipt]
CloserFn = Callable[[Ops, Receipt, int, Receipt, int], Any]
YieldersFn = Callable[[int | None, int | None, int], Iterable[int]]
LoserFn = Callable[[Ops, Receipt, int, Any], Receipt]


def gt(ops: Ops, x: Any, y: Any) -> Any:
    """``x > y``; on booleans (the expired flag) False < True."""
    if isinstance(x, bool) or isinstance(y, bool) or _is_bool_term(x):
        return ops.and_(x, ops.not_(y))
    return x > y


def _is_bool_term(x: Any) -> bool:
    # z3 BoolRef without importing z3 here: the model depends on nothing symbolic.
    sort = getattr(x, "sort", None)
    return sort is not None and str(sort()) == "Bool"


def timestamp_key(r: Receipt) -> Any:
    return r.timestamp


def expired_key(r: Receipt) -> Any:
    return r.priority == 0


def task_key(r: Receipt) -> Any:
    return r.task


def location_key(r: Receipt) -> Any:
    return r.location


def prev_location_key(r: Receipt) -> Any:
    return r.prev_location


def distance_key(r: Receipt) -> Any:
    return r.distance


#: The keys of ``sound``'s order on two copies of a receipt, most significant first:
#: fresher news first; at equal timestamps the expiry of that news ranks above it,
#: so retired news never comes back; the remaining fields only make the order total,
#: so that the join is a function of the two inputs.
SOUND_KEYS: tuple[KeyFn, ...] = (
    timestamp_key,
    expired_key,
    task_key,
    location_key,
    prev_location_key,
    distance_key,
)


def lex_order(keys: Sequence[KeyFn], compare: Mapping[KeyFn, CmpFn] | None = None) -> OrderFn:
    """``newer(ops, x, y)``: is ``x`` above ``y`` lexicographically on ``keys``?  Each
    key is compared with :func:`gt` unless ``compare`` names another comparison."""
    cmp = dict(compare or {})

    def newer(ops: Ops, x: Receipt, y: Receipt) -> Any:
        result: Any = False
        for key in reversed(keys):
            kx, ky = key(x), key(y)
            result = ops.or_(cmp.get(key, gt)(ops, kx, ky), ops.and_(kx == ky, result))
        return result

    return newer


#: ``sound``'s total order on receipts about one robot.
SOUND_ORDER: OrderFn = lex_order(SOUND_KEYS)


def own_kept(own: Receipt, peer_copy: Receipt, joined: Receipt) -> Receipt:
    """``sound``: a participant's own receipt is its own truth (a peer's copy of it is
    at most as fresh, and at equal timestamps may be an earlier version of it)."""
    return own


def _lower_id(f: int, e: int) -> bool:
    return f < e


def closer(farther: bool = False, tie: Callable[[int, int], bool] = _lower_id) -> CloserFn:
    """``closer(ops, rf, f, re, e)``: is claimant ``f`` ahead of claimant ``e``?

    ``sound``: smaller distance, ties to the lower robot id (``tie(f, e)``: ``f < e``),
    so exactly one claimant holds each treasure.
    """

    def ahead(ops: Ops, rf: Receipt, f: int, re: Receipt, e: int) -> Any:
        strictly = rf.distance > re.distance if farther else rf.distance < re.distance
        return ops.or_(strictly, rf.distance == re.distance if tie(f, e) else False)

    return ahead


SOUND_CLOSER: CloserFn = closer()


def beaten(
    ops: Ops, s: Schedule, e: int, ahead: CloserFn = SOUND_CLOSER, same_treasure: bool = True
) -> Any:
    """Does robot ``e``'s receipt in ``s`` claim a treasure that a robot ahead of it
    (``ahead``) claims too?"""
    re = s[e]
    beats = [
        ops.and_(
            rf.task == TaskType.GO_TO_PICK,
            rf.prev_location == re.prev_location if same_treasure else True,
            ahead(ops, rf, f, re, e),
        )
        for f, rf in enumerate(s)
        if f != e
    ]
    return ops.and_(re.task == TaskType.GO_TO_PICK, ops.or_(*beats))


def participants(i: int | None, j: int | None, n: int) -> Iterable[int]:
    """``sound``: the two participants, and only they, yield (none in a ``combine``):
    a rewrite of third parties' receipts inside the merge would not be monotone, so
    the merge would not be a join (docs/semantics.md, "the closest-robot rule")."""
    return [p for p in (i, j) if p is not None]


def loser_fresh_idle(ops: Ops, r: Receipt, p: int, now: Any) -> Receipt:
    """``sound``: the yielding robot writes fresh news, IDLE @now with priority 1."""
    return idle_receipt(p, timestamp=now)


def merge_fn(
    order: OrderFn = SOUND_ORDER,
    own: OwnFn = own_kept,
    ahead: CloserFn = SOUND_CLOSER,
    same_treasure: bool = True,
    yielders: YieldersFn = participants,
    loser: LoserFn = loser_fresh_idle,
) -> MergeFn:
    """Check Validation from its clauses; the defaults give ``sound``'s rule: the join
    of the two schedules entry by entry (the participants' own receipts kept), then
    each participant whose claim a robot ahead of it claims too yields."""

    def merge(
        ops: Ops, a: Schedule, b: Schedule, i: int | None, j: int | None, now: Any
    ) -> tuple[Schedule, Schedule]:
        joined: list[Receipt] = []
        for k, (ra, rb) in enumerate(zip(a, b, strict=True)):
            join = ops.ite(order(ops, rb, ra), rb, ra)
            if k == i:
                joined.append(own(ra, rb, join))
            elif k == j:
                joined.append(own(rb, ra, join))
            else:
                joined.append(join)
        s = Schedule(tuple(joined))
        for p in yielders(i, j, len(s)):
            lost = beaten(ops, s, p, ahead, same_treasure)
            s = s.replace(p, ops.ite(lost, loser(ops, s[p], p, now), s[p]))
        return s, s

    return merge
