"""Example user rules for ``mrtm check --rule``: the protocol a user rule follows.

A user rule is an importable attribute ``module:attr`` holding either a
:class:`mrtm.model.Profile` (an expiry rule and a merge rule) or a
:class:`mrtm.model.MergeRule` (checked with the ``sound`` expiry rule).  Rules are
written against :class:`mrtm.model.Ops` (``ops.ite``, ``ops.and_``, ``ops.or_``,
``ops.not_``, ``ops.abs_`` and comparison operators, never a Python ``if`` on
receipt data) so that z3 can run them too.  The expectation for a user rule is
that every property holds.

``farther_keeps`` is deliberately broken: in a pick conflict between the two
merging robots, the *closer* robot yields, so the farther keeps the treasure; and
on equal distances nobody yields.  ``mrtm check --rule
mrtm.properties.examples:farther_keeps`` catches it (``no_double_pick``).
"""

from __future__ import annotations

from typing import Any

from mrtm.model import (
    EXPIRY_RULES,
    MERGE_RULES,
    ExpiryRule,
    MergeRule,
    Ops,
    Profile,
    Schedule,
    TaskType,
    idle_receipt,
)


def _merge_farther_keeps(
    ops: Ops, a: Schedule, b: Schedule, i: int | None, j: int | None, now: Any
) -> tuple[Schedule, Schedule]:
    # The sound join for everything (pure combine), each participant's own entry kept...
    s, _ = MERGE_RULES["sound"].merge(ops, a, b, None, None, now)
    if i is None or j is None:
        return s, s
    s = s.replace(i, a[i]).replace(j, b[j])
    ri, rj = s[i], s[j]
    same = ops.and_(
        ri.task == TaskType.GO_TO_PICK,
        rj.task == TaskType.GO_TO_PICK,
        ri.prev_location == rj.prev_location,
    )
    # ...but BUG: the closer robot yields (and on a tie nobody does).
    i_yields = ops.and_(same, ri.distance < rj.distance)
    j_yields = ops.and_(same, rj.distance < ri.distance)
    s = s.replace(i, ops.ite(i_yields, idle_receipt(i, timestamp=now), ri))
    s = s.replace(j, ops.ite(j_yields, idle_receipt(j, timestamp=now), rj))
    return s, s


farther_keeps_rule = MergeRule(
    "farther_keeps",
    _merge_farther_keeps,
    "BROKEN example: the closer robot yields; on a tie nobody yields.",
)

#: The broken example as a profile (sound expiry).
farther_keeps = Profile(
    "farther_keeps", EXPIRY_RULES["sound"], farther_keeps_rule, farther_keeps_rule.doc
)

#: A correct user rule: the built-in sound merge under another name.
sound_copy = MergeRule("sound_copy", MERGE_RULES["sound"].merge, "The sound merge, as a user rule.")


def _expire_after_four(ops: Ops, r: Any, now: Any, threshold: int) -> Any:
    # BUG for the checker: a fixed threshold of 4 iterations, whatever the configured
    # one: the time abstraction (ages ranked beyond the configured threshold + 1)
    # merges states this rule tells apart, and ``mrtm check`` must say so.
    return EXPIRY_RULES["sound"].expire(ops, r, now, 4)


#: An expiry rule that reads ages beyond the configured threshold (sound merge).
fixed_four = Profile(
    "fixed_four",
    ExpiryRule("fixed_four", _expire_after_four, "sound expiry with a fixed threshold of 4"),
    MERGE_RULES["sound"],
    "Sound merge; expiry after 4 iterations whatever the threshold (inexact abstraction).",
)


def _deaf(ops: Ops, a: Any, b: Any, i: Any, j: Any, now: Any) -> Any:
    # BROKEN on purpose: the schedules never learn anything from a peer, so a robot
    # believes a stale task of another forever: eventual_consistency's lasso.
    return a, b


#: A rule that never merges (eventual_consistency fails as a lasso, nothing else does).
deaf = MergeRule("deaf", _deaf, "BROKEN: hears nothing; schedules never learn from a peer.")
