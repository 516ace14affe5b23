"""Well-known alternatives to the paper's rules, as profiles the whole toolkit runs.

Each is an :class:`~mrtm.model.rules.ExpiryRule` and a
:class:`~mrtm.model.rules.MergeRule` written against :class:`~mrtm.model.ops.Ops`, so the
z3 queries, the explicit checkers and the reference simulator all run this one
definition.  ``docs/rules.md`` gives the source of each rule, how it is mapped onto the
receipt schedule and what the mapping loses.

``lww``
    Last-writer-wins per entry: the receipt with the larger timestamp wins; equal
    timestamps are broken by the receipt's contents.  Priorities rank nothing.  An
    expiry is a delete: the observer writes a tombstone stamped with its own clock.
``cbaa``
    The consensus phase of the consensus-based auction algorithm (bundle size 1):
    information about a robot is taken only if it is strictly newer (leave on equal
    timestamps), the sender's information about itself is always taken, and each
    participant releases its claim when its own winner table says it is outbid
    (bid = closeness to the treasure; equal bids go to the lower robot id).  With the
    ``sound`` expiry.
``lease``
    A claim (GO_TO_PICK) is a lease that only the owner's own news renews; a claim not
    renewed within the lease (the expiration threshold) is void.  Nothing else expires.
    An owner that comes back after its lease lapsed yields to the robot holding the
    treasure now.
``authors_noexp``
    The authors' rules with expiration switched off (the paper's experiments 3, 4
    and 6).

This module imports only from :mod:`mrtm.model`; :mod:`mrtm.model.rules` adds
:data:`ALTERNATIVES` to its ``PROFILES`` registry.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from .ops import Ops
from .receipt import Receipt, Schedule, TaskType, idle_receipt
from .rule_parts import expired_receipt
from .rules import (
    EXPIRY_RULES,
    MERGE_RULES,
    ExpiryRule,
    MergeRule,
    Profile,
    beaten_claim,
)

# ------------------------------------------------------------------ helpers


def _lex_gt(ops: Ops, pairs: list[tuple[Any, Any]]) -> Any:
    """Is the left column lexicographically above the right one (numeric keys)?"""
    result: Any = False
    for x, y in reversed(pairs):
        result = ops.or_(x > y, ops.and_(x == y, result))
    return result


def _same_claim(ops: Ops, x: Receipt, y: Receipt) -> Any:
    """Do two receipts both pick the same treasure?"""
    return ops.and_(
        x.task == TaskType.GO_TO_PICK,
        y.task == TaskType.GO_TO_PICK,
        x.prev_location == y.prev_location,
    )


def _closer(ops: Ops, rf: Receipt, f: int, re: Receipt, e: int) -> Any:
    """Is claimant ``f`` ahead of claimant ``e``: smaller (distance, robot id)?"""
    return ops.or_(rf.distance < re.distance, rf.distance == re.distance if f < e else False)


def _iff(ops: Ops, x: Any, y: Any) -> Any:
    return ops.or_(ops.and_(x, y), ops.and_(ops.not_(x), ops.not_(y)))


# ---------------------------------------------------------------------- lww


def lww_newer(ops: Ops, x: Receipt, y: Receipt) -> Any:
    """The last-writer-wins order: is ``x`` above ``y``?

    Timestamp first; equal timestamps are broken by the contents (task, location,
    previous location, distance, priority), larger wins.  The priority field is
    plain data here, compared last like any other field: it never lets an older
    receipt beat a newer one.
    """
    return _lex_gt(
        ops,
        [
            (x.timestamp, y.timestamp),
            (x.task, y.task),
            (x.location, y.location),
            (x.prev_location, y.prev_location),
            (x.distance, y.distance),
            (x.priority, y.priority),
        ],
    )


def _expire_lww(ops: Ops, r: Receipt, now: Any, threshold: int) -> Receipt:
    # A delete is a write: the tombstone (IDLE, no places) carries the observer's clock,
    # so it beats every write older than now, the owner's own receipt included.
    fire = ops.and_(now - r.timestamp > threshold, r.task != TaskType.IDLE)
    return ops.ite(fire, expired_receipt(r.robot_id, now), r)


def _merge_lww(
    ops: Ops, a: Schedule, b: Schedule, i: int | None, j: int | None, now: Any
) -> tuple[Schedule, Schedule]:
    # Every entry, the participants' own included, is a last-writer-wins register.
    # Nothing relates two entries: there is no closest-robot rule.
    del i, j, now
    out = Schedule(
        tuple(ops.ite(lww_newer(ops, rb, ra), rb, ra) for ra, rb in zip(a, b, strict=True))
    )
    return out, out


# --------------------------------------------------------------------- cbaa


def _cbaa_receive(ops: Ops, mine: Receipt, theirs: Receipt) -> Receipt:
    # CBBA's rule for information about a third agent: update if the sender's
    # timestamp is strictly newer, else leave.
    return ops.ite(theirs.timestamp > mine.timestamp, theirs, mine)


def _merge_cbaa(
    ops: Ops, a: Schedule, b: Schedule, i: int | None, j: int | None, now: Any
) -> tuple[Schedule, Schedule]:
    # Consensus: each side receives the other's table.  A robot's own receipt is
    # always its own, and the sender's receipt of itself is always taken.  Without
    # participants (combine) a keeps its copy unless b's is strictly newer.
    new_a: list[Receipt] = []
    new_b: list[Receipt] = []
    for k, (ra, rb) in enumerate(zip(a, b, strict=True)):
        if k == i:
            new_a.append(ra)
            new_b.append(ra)
        elif k == j:
            new_a.append(rb)
            new_b.append(rb)
        else:
            new_a.append(_cbaa_receive(ops, ra, rb))
            new_b.append(_cbaa_receive(ops, rb, ra))
    sa, sb = Schedule(tuple(new_a)), Schedule(tuple(new_b))
    if i is None or j is None:
        return sa, sb
    # Release: each participant reads its own winner table (for every treasure the
    # claimant with the highest bid, i.e. the smallest distance, then the lower id)
    # and drops its claim when it is outbid.  Both decide on the tables they just
    # built; both views then carry the released receipts.
    lost_i = beaten_claim(ops, sa, i)
    lost_j = beaten_claim(ops, sb, j)
    ri = ops.ite(lost_i, idle_receipt(i, timestamp=now), sa[i])
    rj = ops.ite(lost_j, idle_receipt(j, timestamp=now), sb[j])
    return sa.replace(i, ri).replace(j, rj), sb.replace(i, ri).replace(j, rj)


# -------------------------------------------------------------------- lease


def _expire_lease(ops: Ops, r: Receipt, now: Any, threshold: int) -> Receipt:
    # Only a claim is leased; it is void once its last renewal is older than the
    # lease.  The void claim keeps the timestamp of that renewal, so only fresher
    # news from the owner replaces it (the sound order ranks it above that news).
    fire = ops.and_(r.task == TaskType.GO_TO_PICK, now - r.timestamp > threshold, r.priority > 0)
    return ops.ite(fire, expired_receipt(r.robot_id, r.timestamp), r)


def _merge_lease(
    ops: Ops, a: Schedule, b: Schedule, i: int | None, j: int | None, now: Any
) -> tuple[Schedule, Schedule]:
    # The sound join, each participant's own receipt kept; then the participants
    # resolve their own contested claims: a claimant whose lease lapsed in the other's
    # view yields to the other's live claim on the same treasure (the treasure was
    # legitimately reassigned); otherwise the closer claimant (then the lower id) keeps
    # it, and a closer third-party claim beats either.
    s = MERGE_RULES["sound"].combine(ops, a, b, now)
    if i is None or j is None:
        return s, s
    s = s.replace(i, a[i]).replace(j, b[j])
    lapsed = {i: b[i].priority == 0, j: a[j].priority == 0}
    for p, q in ((i, j), (j, i)):
        rp, rq = s[p], s[q]
        by_third = [
            ops.and_(_same_claim(ops, s[f], rp), _closer(ops, s[f], f, rp, p))
            for f in range(len(s))
            if f not in (p, q)
        ]
        by_peer = ops.and_(
            _same_claim(ops, rq, rp),
            ops.or_(
                ops.and_(lapsed[p], ops.not_(lapsed[q])),
                ops.and_(_iff(ops, lapsed[p], lapsed[q]), _closer(ops, rq, q, rp, p)),
            ),
        )
        lost = ops.and_(rp.task == TaskType.GO_TO_PICK, ops.or_(*by_third, by_peer))
        s = s.replace(p, ops.ite(lost, idle_receipt(p, timestamp=now), rp))
    return s, s


# ---------------------------------------------------------------- expiry off


def _expire_off(ops: Ops, r: Receipt, now: Any, threshold: int) -> Receipt:
    del ops, now, threshold
    return r


# ----------------------------------------------------------------- registry

ALTERNATIVE_EXPIRY_RULES: Mapping[str, ExpiryRule] = {
    "lww": ExpiryRule(
        "lww", _expire_lww, "now - ts > threshold on a non-IDLE receipt; tombstone stamped now."
    ),
    "lease": ExpiryRule(
        "lease", _expire_lease, "a GO_TO_PICK claim not renewed within the lease is void."
    ),
    "off": ExpiryRule("off", _expire_off, "never fires (expiration switched off)."),
}

ALTERNATIVE_MERGE_RULES: Mapping[str, MergeRule] = {
    "lww": MergeRule("lww", _merge_lww, "Last-writer-wins per entry; contents break ties."),
    "cbaa": MergeRule(
        "cbaa", _merge_cbaa, "CBAA consensus: strictly newer wins; the outbid release."
    ),
    "lease": MergeRule(
        "lease", _merge_lease, "Sound join; a lapsed lease yields, else the closer claimant."
    ),
}

#: Where each alternative comes from (docs/rules.md has the mapping and what it loses).
SOURCES: Mapping[str, str] = {
    "lww": "LWW-register (Shapiro, Preguica, Baquero, Zawirski, A comprehensive study of "
    "Convergent and Commutative Replicated Data Types, INRIA RR-7506, 2011)",
    "cbaa": "CBAA/CBBA consensus (Choi, Brunet, How, Consensus-Based Decentralized Auctions "
    "for Robust Task Allocation, IEEE T-RO 25(4), 2009)",
    "lease": "Leases (Gray, Cheriton, Leases: An Efficient Fault-Tolerant Mechanism for "
    "Distributed File Cache Consistency, SOSP 1989)",
    "authors_noexp": "The paper's experiments 3, 4 and 6 (expiration off)",
}

ALTERNATIVES: dict[str, Profile] = {
    "lww": Profile(
        "lww",
        ALTERNATIVE_EXPIRY_RULES["lww"],
        ALTERNATIVE_MERGE_RULES["lww"],
        "Last-writer-wins per entry, no priorities; expiry writes a tombstone stamped now.",
    ),
    "cbaa": Profile(
        "cbaa",
        EXPIRY_RULES["sound"],
        ALTERNATIVE_MERGE_RULES["cbaa"],
        "CBAA conflict resolution (bid = closeness) with the sound expiry.",
    ),
    "lease": Profile(
        "lease",
        ALTERNATIVE_EXPIRY_RULES["lease"],
        ALTERNATIVE_MERGE_RULES["lease"],
        "Claims are leases renewed by the owner; a lapsed lease is void and yields.",
    ),
    "authors_noexp": Profile(
        "authors_noexp",
        ALTERNATIVE_EXPIRY_RULES["off"],
        MERGE_RULES["authors"],
        "The authors' rules with expiration switched off.",
    ),
}

__all__ = [
    "ALTERNATIVES",
    "ALTERNATIVE_EXPIRY_RULES",
    "ALTERNATIVE_MERGE_RULES",
    "SOURCES",
    "lww_newer",
]
