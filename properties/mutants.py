"""Single-clause mutants of the ``sound`` profile: how good is the property catalog?

Each mutant is a :class:`~mrtm.model.Profile` that differs from ``sound`` in exactly
one clause of its expiry rule or its merge rule (closest-robot rule included): a
slip a developer could make.  ``mrtm check --rule mrtm.properties.mutants:NAME``
should then report some property ``violated`` (the mutant is *killed*); a mutant
every property survives shows a clause the catalog does not constrain.

The mutants are not copies of ``sound``'s code.  ``sound``'s two rules are defined
once, as compositions of named clauses, in :mod:`mrtm.model.rule_parts`; each mutant
swaps one clause of that composition (:func:`expiry_rule`, :func:`merge_rule`), and
only the swapped-in clauses are written here.
Everything is written against :class:`~mrtm.model.Ops`, so z3, the explicit
checkers and the compiled engine run the mutants like any other rule.

Two notes.  A robot never expiring its own receipt is not a clause of the rules
(:func:`mrtm.model.machine.expire_schedule` skips the holder's entry), so the slip
"the own receipt expires" is not expressible as a rule; ``own_joined`` and
``own_from_peer`` are the rule-level slips that let a peer's (possibly expired) copy
replace a participant's own receipt.  ``expire_any_priority`` is an *equivalent*
mutant on the well-formed receipts (an expired receipt re-expires into itself): it
differs from ``sound`` only on a priority-0 receipt that is not IDLE, which no run
reaches, so no property can kill it.

>>> get_mutant("closest_farther_keeps").merge.doc
'closest-robot rule: the farther claimant keeps the treasure (distance comparison reversed).'
>>> get_mutant("no_such_mutant")
Traceback (most recent call last):
...
mrtm.model.errors.UnknownNameError: unknown mutant 'no_such_mutant'; available=[...]
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import Any

from mrtm.model import (
    EXPIRY_RULES,
    MERGE_RULES,
    NO_TIME,
    ExpiryRule,
    MergeRule,
    Ops,
    Profile,
    Receipt,
    TaskType,
    UnknownNameError,
    idle_receipt,
)
from mrtm.model.rule_parts import (
    SOUND_KEYS,
    SOUND_ORDER,
    beaten,
    closer,
    expire_fn,
    expired_key,
    expired_receipt,
    lex_order,
    merge_fn,
    timestamp_key,
)

# ================================================================ expiry clauses
#
# sound (mrtm.model.rule_parts): fire = (now - ts > threshold) and (priority > 0);
# expired receipt = IDLE, no places, priority 0, distance 0, the retired news' ts


def expiry_rule(name: str, doc: str, **clauses: Any) -> ExpiryRule:
    """Check Expiration from its clauses (``age``, ``guard``, ``form``); the defaults
    of :func:`mrtm.model.rule_parts.expire_fn` give ``sound``'s rule."""
    return ExpiryRule(name, expire_fn(**clauses), doc)


def _age_at_least(ops: Ops, r: Receipt, now: Any, threshold: int) -> Any:
    return now - r.timestamp >= threshold


def _age_one_late(ops: Ops, r: Receipt, now: Any, threshold: int) -> Any:
    return now - r.timestamp > threshold + 1


def _age_printed(ops: Ops, r: Receipt, now: Any, threshold: int) -> Any:
    return r.timestamp - now > threshold


def _guard_none(ops: Ops, r: Receipt) -> Any:
    return True


def _guard_not_idle(ops: Ops, r: Receipt) -> Any:
    return r.task != TaskType.IDLE


def _form_now(ops: Ops, r: Receipt, now: Any) -> Receipt:
    return expired_receipt(r.robot_id, now)


def _form_no_time(ops: Ops, r: Receipt, now: Any) -> Receipt:
    return expired_receipt(r.robot_id, NO_TIME)


def _form_priority1(ops: Ops, r: Receipt, now: Any) -> Receipt:
    return idle_receipt(r.robot_id, timestamp=r.timestamp, priority=1, distance=0.0)


def _form_keeps_claim(ops: Ops, r: Receipt, now: Any) -> Receipt:
    return Receipt(r.task, r.location, r.robot_id, r.prev_location, r.timestamp, 0, r.distance)


def _form_keeps_distance(ops: Ops, r: Receipt, now: Any) -> Receipt:
    return idle_receipt(r.robot_id, timestamp=r.timestamp, priority=0, distance=r.distance)


# ================================================================= merge clauses
#
# sound (mrtm.model.rule_parts): entry k = the participant's own receipt if k is i or
# j, else the larger of the two copies in the lexicographic order SOUND_ORDER; then
# each participant whose claim a closer robot (smaller (distance, id)) claims too
# yields: IDLE @now, priority 1.


def merge_rule(name: str, doc: str, **clauses: Any) -> MergeRule:
    """Check Validation from its clauses (``order``, ``own``, ``ahead``,
    ``same_treasure``, ``yielders``, ``loser``); the defaults of
    :func:`mrtm.model.rule_parts.merge_fn` give ``sound``'s rule."""
    return MergeRule(name, merge_fn(**clauses), doc)


def _priority(r: Receipt) -> Any:
    return r.priority


def _ge(ops: Ops, x: Any, y: Any) -> Any:
    return x >= y


def _lt(ops: Ops, x: Any, y: Any) -> Any:
    return x < y


def _own_joined(own: Receipt, peer_copy: Receipt, joined: Receipt) -> Receipt:
    return joined


def _own_from_peer(own: Receipt, peer_copy: Receipt, joined: Receipt) -> Receipt:
    return peer_copy


def _first_participant(i: int | None, j: int | None, n: int) -> Iterable[int]:
    return [] if i is None else [i]


def _every_entry(i: int | None, j: int | None, n: int) -> Iterable[int]:
    return range(n)


def _loser_kept(ops: Ops, r: Receipt, p: int, now: Any) -> Receipt:
    return r


def _loser_priority0(ops: Ops, r: Receipt, p: int, now: Any) -> Receipt:
    return idle_receipt(p, timestamp=now, priority=0)


def _loser_no_time(ops: Ops, r: Receipt, p: int, now: Any) -> Receipt:
    return idle_receipt(p)


def _loser_old_timestamp(ops: Ops, r: Receipt, p: int, now: Any) -> Receipt:
    return idle_receipt(p, timestamp=r.timestamp)


# ============================================================================ mutants

#: Every mutant by name (:func:`get_mutant`).
MUTANTS: dict[str, Profile] = {}

#: Which part of ``sound`` each mutant changes: ``expiry``, ``merge`` or ``closest``.
PART: dict[str, str] = {}


def _expiry_mutant(name: str, doc: str, **clause: Any) -> Profile:
    rule = expiry_rule(name, doc, **clause)
    MUTANTS[name], PART[name] = Profile(name, rule, MERGE_RULES["sound"], doc), "expiry"
    return MUTANTS[name]


def _merge_mutant(name: str, doc: str, part: str = "merge", **clause: Any) -> Profile:
    rule = merge_rule(name, doc, **clause)
    MUTANTS[name], PART[name] = Profile(name, EXPIRY_RULES["sound"], rule, doc), part
    return MUTANTS[name]


# ---- Check Expiration: when it fires
expire_at_threshold = _expiry_mutant(
    "expire_at_threshold",
    "expiry: >= for > in the age test, so a receipt exactly threshold old expires.",
    age=_age_at_least,
)
expire_late = _expiry_mutant(
    "expire_late",
    "expiry: off by one the other way (age > threshold + 1), one tick late.",
    age=_age_one_late,
)
expire_printed_age = _expiry_mutant(
    "expire_printed_age",
    "expiry: age written ts - now (Algorithm 2 as printed), so it never fires.",
    age=_age_printed,
)
expire_any_priority = _expiry_mutant(
    "expire_any_priority",
    "expiry: the priority > 0 guard dropped, so expired (priority 0) receipts expire again.",
    guard=_guard_none,
)
expire_non_idle = _expiry_mutant(
    "expire_non_idle",
    "expiry: the guard tests task != IDLE instead of priority > 0 (live IDLE news never expires).",
    guard=_guard_not_idle,
)
# ---- Check Expiration: what an expired receipt is
expired_stamped_now = _expiry_mutant(
    "expired_stamped_now",
    "expiry: the expired receipt is stamped now, not with the retired news' timestamp.",
    form=_form_now,
)
expired_no_time = _expiry_mutant(
    "expired_no_time",
    "expiry: the expired receipt is stamped NO_TIME (-1), as the authors' code does.",
    form=_form_no_time,
)
expired_priority1 = _expiry_mutant(
    "expired_priority1",
    "expiry: the expired receipt keeps priority 1 (it reads as the owner's own news).",
    form=_form_priority1,
)
expired_keeps_claim = _expiry_mutant(
    "expired_keeps_claim",
    "expiry: only the priority is set to 0; the task, places and distance are kept.",
    form=_form_keeps_claim,
)
expired_keeps_distance = _expiry_mutant(
    "expired_keeps_distance",
    "expiry: the expired receipt keeps the retired receipt's distance instead of 0.",
    form=_form_keeps_distance,
)
# ---- Check Validation: the order of two copies of one robot's receipt
newer_ts_ge = _merge_mutant(
    "newer_ts_ge",
    "merge: >= for > on timestamps, so on equal timestamps b's copy wins.",
    order=lex_order(SOUND_KEYS, {timestamp_key: _ge}),
)
older_wins = _merge_mutant(
    "older_wins",
    "merge: < for > on timestamps, so the older copy wins.",
    order=lex_order(SOUND_KEYS, {timestamp_key: _lt}),
)
priority_ignored = _merge_mutant(
    "priority_ignored",
    "merge: the expired flag dropped from the order (priority ignored).",
    order=lex_order(tuple(k for k in SOUND_KEYS if k is not expired_key)),
)
priority_higher_wins = _merge_mutant(
    "priority_higher_wins",
    "merge: the flag read as 'higher priority wins', so live news beats its own expiry.",
    order=lex_order(tuple(_priority if k is expired_key else k for k in SOUND_KEYS)),
)
expired_first = _merge_mutant(
    "expired_first",
    "merge: the expired flag ranked before the timestamp, so an expiry beats newer news.",
    order=lex_order((expired_key, timestamp_key, *SOUND_KEYS[2:])),
)
order_not_total = _merge_mutant(
    "order_not_total",
    "merge: the tie-break keys (task, places, distance) dropped; equal keys keep a's copy.",
    order=lex_order(SOUND_KEYS[:2]),
)
# ---- Check Validation: the participants' own receipts
own_joined = _merge_mutant(
    "own_joined",
    "merge: a participant's own receipt joined like a peer's (a newer-ranked copy replaces it).",
    own=_own_joined,
)
own_from_peer = _merge_mutant(
    "own_from_peer",
    "merge: a participant takes the other robot's copy of its own receipt.",
    own=_own_from_peer,
)
# ---- the closest-robot rule
closest_farther_keeps = _merge_mutant(
    "closest_farther_keeps",
    "closest-robot rule: the farther claimant keeps the treasure (distance comparison reversed).",
    part="closest",
    ahead=closer(farther=True),
)
closest_ties_higher_id = _merge_mutant(
    "closest_ties_higher_id",
    "closest-robot rule: equal distances go to the higher robot id.",
    part="closest",
    ahead=closer(tie=lambda f, e: f > e),
)
closest_ties_nobody_yields = _merge_mutant(
    "closest_ties_nobody_yields",
    "closest-robot rule: no tie-break, so on equal distances nobody yields.",
    part="closest",
    ahead=closer(tie=lambda f, e: False),
)
closest_ties_both_yield = _merge_mutant(
    "closest_ties_both_yield",
    "closest-robot rule: <= for <, so on equal distances both claimants yield.",
    part="closest",
    ahead=closer(tie=lambda f, e: True),
)
closest_any_treasure = _merge_mutant(
    "closest_any_treasure",
    "closest-robot rule: the same-treasure test dropped; a closer claim on any treasure wins.",
    part="closest",
    same_treasure=False,
)
closest_first_only = _merge_mutant(
    "closest_first_only",
    "closest-robot rule: only robot i checks its claim; the neighbour j never yields.",
    part="closest",
    yielders=_first_participant,
)
closest_rewrites_all = _merge_mutant(
    "closest_rewrites_all",
    "closest-robot rule: every beaten entry yields (third parties, and in combine).",
    part="closest",
    yielders=_every_entry,
)
loser_not_reset = _merge_mutant(
    "loser_not_reset",
    "closest-robot rule: the beaten participant's receipt is not reset (it keeps its claim).",
    part="closest",
    loser=_loser_kept,
)
loser_priority0 = _merge_mutant(
    "loser_priority0",
    "closest-robot rule: the loser's fresh IDLE receipt gets priority 0.",
    part="closest",
    loser=_loser_priority0,
)
loser_no_time = _merge_mutant(
    "loser_no_time",
    "closest-robot rule: the loser's IDLE receipt is stamped NO_TIME instead of now.",
    part="closest",
    loser=_loser_no_time,
)
loser_old_timestamp = _merge_mutant(
    "loser_old_timestamp",
    "closest-robot rule: the loser's IDLE receipt keeps its old timestamp instead of now.",
    part="closest",
    loser=_loser_old_timestamp,
)


#: Mutants no property can kill, and why: they differ from ``sound`` only where the
#: protocol leaves the choice open or on inputs no run reaches.  The kill rate is
#: measured over the others.
EQUIVALENT: dict[str, str] = {
    "expire_any_priority": "differs only on a priority-0 receipt that is not IDLE, which "
    "no run reaches (an expired receipt re-expires into itself)",
    "closest_ties_higher_id": "the paper leaves equal-distance ties open; sound gives "
    "them to the lower id, this mutant to the higher one: both satisfy distance_tie",
}


def get_mutant(name: str) -> Profile:
    """A mutant by name; :class:`~mrtm.model.UnknownNameError` lists ``available=[...]``."""
    try:
        return MUTANTS[name]
    except KeyError:
        raise UnknownNameError("mutant", name, MUTANTS) from None


def mutant_names() -> list[str]:
    """The mutants' names, in the order they are defined (expiry, merge, closest)."""
    return list(MUTANTS)


def killed_by(table: Mapping[str, str]) -> list[str]:
    """The properties a check's verdict table (``Report.as_table()``) reports violated:
    a mutant is killed when this is not empty (``sound`` expects every one to hold)."""
    return sorted(p for p, v in table.items() if v == "violated")


__all__ = [
    "MUTANTS",
    "PART",
    "SOUND_KEYS",
    "SOUND_ORDER",
    "beaten",
    "closer",
    "expiry_rule",
    "get_mutant",
    "killed_by",
    "lex_order",
    "merge_rule",
    "mutant_names",
    *MUTANTS,
]
