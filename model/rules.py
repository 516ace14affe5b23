"""Check Expiration and Check Validation as named, swappable rule values.

Three built-in profiles differ exactly where the paper is ambiguous or wrong
(``docs/semantics.md`` lists every difference and why):

``printed``
    Algorithms 2 and 3 as printed.
``authors``
    The behaviour of the authors' simulation code (YikangGui/MRS, ``final_project.py``).
``sound``
    A corrected protocol whose schedule merge is a join.

Every rule is written against :class:`~mrtm.model.ops.Ops`, so the z3 encodings run
the same definitions.  A rule never uses Python ``if`` on receipt data.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from .errors import InvalidScheduleError, UnknownNameError
from .ops import Ops
from .receipt import NO_PLACE, NO_TIME, Receipt, Schedule, TaskType, idle_receipt
from .rule_parts import (
    SOUND_ORDER,
    ExpireFn,
    MergeFn,
    beaten,
    expire_fn,
    expired_receipt,
    merge_fn,
)

# --------------------------------------------------------------------------- types

# ``ExpireFn``: ``expire(ops, receipt, now, threshold) -> receipt``; only called on
# receipts of robots other than the schedule's holder (a robot never expires its own
# receipt).  ``MergeFn``: ``merge(ops, a, b, i, j, now) -> (a', b')``: robot ``i``
# holding ``a`` merges with neighbour ``j`` holding ``b``; both results are written
# back.  ``i`` and ``j`` are ``None`` for a participant-free *combine* (the binary
# operation whose algebra the property catalog checks).  Both live in rule_parts.


@dataclass(frozen=True)
class ExpiryRule:
    """Check Expiration: when does a peer's receipt expire, and into what."""

    name: str
    expire: ExpireFn
    doc: str


@dataclass(frozen=True)
class MergeRule:
    """Check Validation: how two schedules merge, closest-robot rule included."""

    name: str
    merge: MergeFn
    doc: str

    def combine(self, ops: Ops, a: Schedule, b: Schedule, now: Any) -> Schedule:
        """The binary schedule merge as a third party would compute it: ``a``'s result.

        Raises
        ------
        InvalidScheduleError
            If the two schedules are of different sizes (one receipt per robot: two
            robots of one swarm always hold the same number).
        """
        if len(a) != len(b):
            raise InvalidScheduleError(
                f"cannot merge a schedule of {len(a)} robots with one of {len(b)}: "
                "both hold one receipt per robot of the same swarm"
            )
        return self.merge(ops, a, b, None, None, now)[0]


@dataclass(frozen=True)
class Profile:
    """A named protocol variant: one expiry rule and one merge rule."""

    name: str
    expiry: ExpiryRule
    merge: MergeRule
    doc: str


# ------------------------------------------------------------------ expiry rules


def _expire_printed(ops: Ops, r: Receipt, now: Any, threshold: int) -> Receipt:
    # Algorithm 2 line 3 as printed: timestamp - current > EXPIRATION.  A receipt
    # from the past has a negative left side, so this never fires.
    fire = ops.and_(r.timestamp - now > threshold, r.priority > 0)
    return ops.ite(fire, expired_receipt(r.robot_id, now), r)


def _expire_authors(ops: Ops, r: Receipt, now: Any, threshold: int) -> Receipt:
    # The authors wrote abs(timestamp - now); the expired receipt gets timestamp -1,
    # so any peer's live copy, however old, later beats it again.
    fire = ops.and_(ops.abs_(r.timestamp - now) > threshold, r.priority > 0)
    return ops.ite(fire, expired_receipt(r.robot_id, NO_TIME), r)


#: ``now - ts > threshold`` on live news; the expired receipt keeps the retired
#: news' timestamp (the composition of its clauses in :mod:`.rule_parts`).
_expire_sound = expire_fn()


EXPIRY_RULES: Mapping[str, ExpiryRule] = {
    "printed": ExpiryRule("printed", _expire_printed, "Algorithm 2 as printed (never fires)."),
    "authors": ExpiryRule(
        "authors", _expire_authors, "abs(ts - now) > threshold; expired receipt gets ts -1."
    ),
    "sound": ExpiryRule(
        "sound", _expire_sound, "now - ts > threshold; expired receipt keeps the retired ts."
    ),
}


# ------------------------------------------------------------------- merge rules


def _claim(ops: Ops, r: Receipt) -> Any:
    """The treasure a receipt claims (its previous-task location), or NO_PLACE."""
    return ops.ite(r.task == TaskType.GO_TO_PICK, r.prev_location, NO_PLACE)


def _merge_printed(
    ops: Ops, a: Schedule, b: Schedule, i: int | None, j: int | None, now: Any
) -> tuple[Schedule, Schedule]:
    del i, j  # Algorithm 3 does not know who merges
    out_a: list[Receipt] = []
    out_b: list[Receipt] = []
    for ra, rb in zip(a, b, strict=True):
        a_hi = ra.priority > rb.priority
        a_lo = ra.priority < rb.priority
        # The third branch (A newer) is empty as printed: A keeps A, and B keeps B.
        new_a = ops.ite(a_hi, ra, ops.ite(a_lo, rb, ops.ite(ra.timestamp < rb.timestamp, rb, ra)))
        new_b = ops.ite(a_hi, ra, rb)
        out_a.append(new_a)
        out_b.append(new_b)
    return _closest_printed(ops, out_a, now), _closest_printed(ops, out_b, now)


def _closest_printed(ops: Ops, s: list[Receipt], now: Any) -> Schedule:
    # "While several receipts PICK the same treasure, keep the closest; the rest IDLE."
    # Printed leaves ties open; the loop only terminates if a tie is broken, so the
    # lowest robot id wins one.  A strict total order makes the loop's outcome the same
    # as one simultaneous pass against the unchanged schedule.
    out: list[Receipt] = []
    for e, re in enumerate(s):
        beaten = [
            ops.and_(
                re.task == TaskType.GO_TO_PICK,
                rf.task == TaskType.GO_TO_PICK,
                rf.prev_location == re.prev_location,
                ops.or_(rf.distance < re.distance, rf.distance == re.distance if f < e else False),
            )
            for f, rf in enumerate(s)
            if f != e
        ]
        out.append(ops.ite(ops.or_(*beaten), idle_receipt(e, timestamp=now), re))
    return Schedule(tuple(out))


def _merge_authors(
    ops: Ops, a: Schedule, b: Schedule, i: int | None, j: int | None, now: Any
) -> tuple[Schedule, Schedule]:
    del i, j  # the authors' check_task_schedule_by_distance treats every entry alike
    out_a: list[Receipt] = []
    out_b: list[Receipt] = []
    for ra, rb in zip(a, b, strict=True):
        a0 = ra.priority == 0
        b0 = rb.priority == 0
        both = ops.and_(ops.not_(a0), ops.not_(b0))
        a_newer = ra.timestamp > rb.timestamp
        # a takes b: a expired and b live; or both live and a not strictly newer
        # (so on equal timestamps b's copy wins, even for robot i's own entry).
        a_takes = ops.or_(ops.and_(a0, rb.priority >= 1), ops.and_(both, ops.not_(a_newer)))
        b_takes = ops.or_(ops.and_(ops.not_(a0), b0, ra.priority >= 1), ops.and_(both, a_newer))
        out_a.append(ops.ite(a_takes, rb, ra))
        out_b.append(ops.ite(b_takes, ra, rb))
    return _closest_authors(ops, out_a, out_b, now)


def _closest_authors(
    ops: Ops, sa: list[Receipt], sb: list[Receipt], now: Any
) -> tuple[Schedule, Schedule]:
    # The authors' loop, branch for branch: e runs in id order over a's view and is
    # skipped once knocked out; its rivals f come from b's view, listed once before
    # e's comparisons; e keeps its original distance even after losing, so one e can
    # knock out several f; on equal distances f loses.  The loser gets a fresh IDLE
    # (timestamp now, priority 1) in both schedules.
    n = len(sa)
    tgt_a = [_claim(ops, r) for r in sa]
    tgt_b = [_claim(ops, r) for r in sb]
    for e in range(n):
        cur = tgt_a[e]
        active = cur != NO_PLACE
        re = sa[e]
        rivals = [ops.and_(active, tgt_b[f] == cur) for f in range(n)]
        for f in range(n):
            if f == e:
                continue
            rf = sb[f]
            e_far = re.distance > rf.distance
            e_loses = ops.and_(rivals[f], e_far)
            f_loses = ops.and_(rivals[f], ops.not_(e_far))
            idle_e = idle_receipt(e, timestamp=now)
            idle_f = idle_receipt(f, timestamp=now)
            sa[e] = ops.ite(e_loses, idle_e, sa[e])
            sb[e] = ops.ite(e_loses, idle_e, sb[e])
            tgt_a[e] = ops.ite(e_loses, NO_PLACE, tgt_a[e])
            tgt_b[e] = ops.ite(e_loses, NO_PLACE, tgt_b[e])
            sa[f] = ops.ite(f_loses, idle_f, sa[f])
            sb[f] = ops.ite(f_loses, idle_f, sb[f])
            tgt_a[f] = ops.ite(f_loses, NO_PLACE, tgt_a[f])
            tgt_b[f] = ops.ite(f_loses, NO_PLACE, tgt_b[f])
    return Schedule(tuple(sa)), Schedule(tuple(sb))


def newer(ops: Ops, x: Receipt, y: Receipt) -> Any:
    """The ``sound`` total order on receipts about one robot: is ``x`` above ``y``?

    Lexicographic on (timestamp, expired, task, location, previous location,
    distance) (:data:`.rule_parts.SOUND_KEYS`).
    """
    return SOUND_ORDER(ops, x, y)


def join_receipt(ops: Ops, x: Receipt, y: Receipt) -> Receipt:
    """The larger of two receipts about one robot in the :func:`newer` order."""
    return ops.ite(newer(ops, y, x), y, x)


def beaten_claim(ops: Ops, s: Schedule, e: int) -> Any:
    """Does robot ``e``'s receipt in ``s`` claim a treasure that a closer robot claims too?

    The ``sound`` closest-robot rule: among the receipts of ``s`` picking one
    treasure, the smallest (distance, robot id) holds it.  Ties on distance go to the
    lower robot id, so exactly one claimant holds each treasure.
    """
    return beaten(ops, s, e)


#: The entry-wise join, the participants' own receipts kept, then the participants
#: yield beaten claims with fresh news (the composition of :mod:`.rule_parts`).
_merge_sound = merge_fn()


MERGE_RULES: Mapping[str, MergeRule] = {
    "printed": MergeRule(
        "printed", _merge_printed, "Algorithm 3 as printed, empty branch keeps A; closest wins."
    ),
    "authors": MergeRule(
        "authors", _merge_authors, "The authors' check_task_schedule_by_distance."
    ),
    "sound": MergeRule("sound", _merge_sound, "Entry-wise join; participants yield beaten claims."),
}

PROFILES: dict[str, Profile] = {
    name: Profile(name, EXPIRY_RULES[name], MERGE_RULES[name], MERGE_RULES[name].doc)
    for name in ("printed", "authors", "sound")
}


def get_profile(name: str) -> Profile:
    """Look up a built-in profile by name.

    Raises
    ------
    UnknownNameError
        With ``available=[...]`` when the name is not registered.

    Examples
    --------
    >>> get_profile("sound").merge.name
    'sound'
    >>> get_profile("sond")
    Traceback (most recent call last):
    ...
    mrtm.model.errors.UnknownNameError: unknown profile 'sond'; available=['authors', 'authors_noexp', 'cbaa', 'lease', 'lww', 'printed', 'sound']
    """
    try:
        return PROFILES[name]
    except KeyError:
        raise UnknownNameError("profile", name, PROFILES) from None


def profile_names() -> list[str]:
    """Names of the built-in profiles, sorted."""
    return sorted(PROFILES)


# The alternative rules (model/alternatives.py) are built from the definitions above,
# so they are imported last and join the registry here.
from .alternatives import ALTERNATIVES  # noqa: E402

PROFILES.update(ALTERNATIVES)
