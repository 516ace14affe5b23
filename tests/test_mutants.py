"""The single-clause mutants of ``sound`` (properties/mutants.py) and their kill rate.

Fast: the mutants are well-formed named rules; the clauses they are built from give
``sound`` itself (z3 proves it); each mutant differs from ``sound`` on a pinned
concrete input (found once by z3 through the Ops layer,
``python benchmarks/bench_mutants.py --find``), shown with the Python ops; each
traces into the compiled engine's programs and into z3 terms.

Slow: ``mrtm check`` kills every mutant (some property violated), and the compiled
engine runs each mutant as the model does.  Mutants today's catalog does not kill
are listed in the kill test's failure message (they are kept on purpose: each one
shows a clause no property constrains yet).
"""

from __future__ import annotations

import doctest
from typing import Any

import pytest
import z3

from mrtm.model import (
    EXPIRY_RULES,
    MERGE_RULES,
    NO_PLACE,
    PY,
    Params,
    Profile,
    Receipt,
    Schedule,
    TaskType,
    UnknownNameError,
    get_profile,
    idle_receipt,
    resolve_rule,
)
from mrtm.model.rules import newer
from mrtm.properties import mutants
from mrtm.properties.mutants import (
    EQUIVALENT,
    MUTANTS,
    PART,
    SOUND_ORDER,
    get_mutant,
    killed_by,
    mutant_names,
)
from mrtm.properties.z3ops import (
    Z3,
    concrete_wf,
    sym_schedule,
)
from mrtm.reference_impl import kernels

SOUND = get_profile("sound")

# A receipt as text, ``Receipt.short()``'s form: "PICK T1 @0 p1 d1.5" (GO_TO_PICK
# treasure 1, timestamp 0, priority 1, distance 1.5) or "IDLE - @-1 p0 d0"; a schedule:
# its receipts joined by " | ", robot k's k-th.


#: Per mutant, an input on which its rule differs from sound's (z3, through the Ops
#: layer: ``benchmarks/bench_mutants.py --find``).  Expiry: a receipt, now, threshold.
#: Merge: schedules a (robot i's) and b (robot j's), i, j (None: a combine), now.
DIFFERING: dict[str, tuple[Any, ...]] = {
    "expire_at_threshold": ("IDLE - @0 p1 d0", 1, 1),
    "expire_late": ("IDLE - @0 p1 d0.5", 2, 1),
    "expire_printed_age": ("PICK T1 @-1 p1 d0", 1, 1),
    # outside the well-formed domain: on wf receipts (priority 0 means IDLE, no places,
    # distance 0, the very form an expiry writes) this mutant equals sound
    "expire_any_priority": ("PICK T0 @-1 p0 d1", 1, 1),
    "expire_non_idle": ("IDLE - @0 p1 d0.5", 2, 1),
    "expired_stamped_now": ("IDLE - @-1 p1 d0", 1, 1),
    "expired_no_time": ("PICK T1 @0 p1 d1", 2, 1),
    "expired_priority1": ("IDLE - @0 p1 d0", 2, 1),
    "expired_keeps_claim": ("PICK T1 @0 p1 d1.5", 2, 1),
    "expired_keeps_distance": ("PICK T1 @0 p1 d2", 2, 1),
    "newer_ts_ge": ("PICK T1 @0 p1 d1.5 | IDLE - @0 p0 d0", "PICK T0 @-1 p1 d1.5 | PICK T0 @0 p1 d0", None, None, 0),
    "older_wins": ("IDLE - @-1 p0 d0 | IDLE - @0 p0 d0", "PICK T1 @0 p1 d1 | PICK T1 @-1 p1 d0.5", None, None, 0),
    "priority_ignored": ("IDLE - @0 p0 d0 | PICK T0 @-1 p1 d2", "PICK T1 @0 p1 d0.5 | IDLE - @0 p0 d0", None, None, 0),
    "priority_higher_wins": ("IDLE - @0 p0 d0 | PICK T0 @-1 p1 d0", "PICK T1 @0 p1 d0.5 | IDLE - @0 p1 d0.5", None, None, 0),
    "expired_first": ("IDLE - @-1 p0 d0 | IDLE - @-1 p0 d0", "IDLE - @0 p1 d0 | IDLE - @0 p0 d0", None, None, 0),
    "order_not_total": ("IDLE - @0 p1 d0.5 | IDLE - @-1 p0 d0", "IDLE - @0 p1 d1 | PICK T0 @0 p1 d0.5", None, None, 0),
    "own_joined": ("IDLE - @-1 p1 d2 | IDLE - @0 p1 d1.5", "PICK T1 @0 p1 d0 | PICK T1 @-1 p1 d0.5", 0, 1, 0),
    "own_from_peer": ("IDLE - @-1 p1 d1.5 | IDLE - @0 p1 d2", "IDLE - @0 p0 d0 | IDLE - @-1 p0 d0", 0, 1, 0),
    "closest_farther_keeps": ("PICK T1 @0 p1 d1 | IDLE - @0 p1 d0.5", "PICK T0 @0 p1 d2 | PICK T1 @0 p1 d2", 0, 1, 0),
    "closest_ties_higher_id": ("PICK T1 @0 p1 d2 | IDLE - @0 p1 d0.5", "IDLE - @0 p1 d1 | PICK T1 @0 p1 d2", 0, 1, 0),
    "closest_ties_nobody_yields": ("PICK T1 @0 p1 d2 | PICK T1 @0 p1 d0.5", "PICK T0 @0 p1 d2 | PICK T1 @0 p1 d2", 0, 1, 0),
    "closest_ties_both_yield": ("PICK T1 @0 p1 d0.5 | IDLE - @0 p1 d0.5", "IDLE - @0 p1 d1 | PICK T1 @0 p1 d0.5", 0, 1, 0),
    "closest_any_treasure": ("PICK T0 @0 p1 d1 | PICK T1 @0 p1 d0.5", "PICK T1 @0 p1 d2 | PICK T1 @-1 p1 d1.5", 0, 1, 0),
    "closest_first_only": ("PICK T1 @0 p1 d2 | PICK T1 @0 p1 d1", "IDLE - @0 p1 d1.5 | PICK T1 @0 p1 d2", 0, 1, 0),
    "closest_rewrites_all": ("IDLE - @-1 p1 d0 | PICK T1 @0 p1 d0", "PICK T1 @0 p1 d2 | PICK T1 @-1 p1 d1.5", None, None, 0),
    "loser_not_reset": ("PICK T1 @-1 p1 d0.5 | PICK T1 @0 p1 d0.5", "PICK T0 @0 p1 d0.5 | PICK T1 @-1 p1 d0.5", 0, 1, 0),
    "loser_priority0": ("PICK T1 @0 p1 d0.5 | IDLE - @0 p1 d1", "IDLE - @0 p1 d0.5 | PICK T1 @0 p1 d1.5", 0, 1, 0),
    "loser_no_time": ("PICK T1 @0 p1 d0.5 | IDLE - @0 p1 d0.5", "PICK T0 @0 p1 d1.5 | PICK T1 @0 p1 d1.5", 0, 1, 1),
    "loser_old_timestamp": ("PICK T1 @0 p1 d1.5 | IDLE - @0 p1 d0.5", "IDLE - @0 p1 d1.5 | PICK T1 @-1 p1 d2", 0, 1, 0),
}  # fmt: skip


def receipt(text: str, robot: int = 0) -> Receipt:
    task, place, ts, prio, dist = text.split()
    kind = {"IDLE": TaskType.IDLE, "PICK": TaskType.GO_TO_PICK}[task]
    loc = NO_PLACE if place == "-" else int(place.removeprefix("T"))
    return Receipt(kind, loc, robot, loc, int(ts[1:]), int(prio[1:]), float(dist[1:]))


def schedule(text: str) -> Schedule:
    return Schedule(tuple(receipt(t, k) for k, t in enumerate(text.split(" | "))))


def test_the_receipt_notation_is_short() -> None:
    for r in (receipt("PICK T1 @0 p1 d1.5", 1), receipt("IDLE - @-1 p0 d0")):
        assert receipt(r.short(), r.robot_id) == r


# ------------------------------------------------------------------- the registry


def test_there_are_at_least_twenty_named_documented_mutants() -> None:
    names = mutant_names()
    assert len(names) >= 20 and len(set(names)) == len(names)
    assert sorted(names) == sorted(DIFFERING)
    for name in names:
        m = MUTANTS[name]
        assert isinstance(m, Profile) and m.name == name
        assert (
            m.doc
            and "\n" not in m.doc
            and m.doc.split(":")[0] in ("expiry", "merge", "closest-robot rule")
        )
        # one clause of one rule changed: the other rule is sound's own
        if PART[name] == "expiry":
            assert m.merge is MERGE_RULES["sound"] and m.expiry is not EXPIRY_RULES["sound"]
        else:
            assert m.expiry is EXPIRY_RULES["sound"] and m.merge is not MERGE_RULES["sound"]
        # reachable as a user rule, as mrtm check/simulate --rule resolve it
        assert resolve_rule(f"mrtm.properties.mutants:{name}") is m
        assert get_mutant(name) is m


def test_an_unknown_mutant_lists_the_available_ones() -> None:
    with pytest.raises(UnknownNameError) as info:
        get_mutant("newer_ts_gt")
    assert info.value.available == sorted(MUTANTS)
    assert "available=['closest_any_treasure'" in str(info.value)
    with pytest.raises(UnknownNameError, match="available="):
        resolve_rule("mrtm.properties.mutants:no_such_mutant")


def test_the_module_doctests_pass() -> None:
    result = doctest.testmod(mutants, optionflags=doctest.ELLIPSIS)
    assert result.attempted >= 2 and result.failed == 0


def test_killed_by_reads_the_verdict_table() -> None:
    assert killed_by({"a": "holds", "b": "vacuous", "c": "unknown"}) == []
    assert killed_by({"z": "violated", "a": "holds", "b": "violated"}) == ["b", "z"]


# ------------------------------------------------------- the clauses give sound


def _proved_equal(goal_differs: Any) -> bool:
    s = z3.Solver()
    s.set("timeout", 20000)
    s.add(goal_differs)
    return s.check() == z3.unsat


def test_sound_is_the_composition_the_mutants_change() -> None:
    # One definition: sound's rules are rule_parts' compositions with the default
    # clauses (not a second, hand-written copy), so a mutant differs from sound in
    # exactly the clause it swaps.  (When sound was moved there, z3 proved the
    # composition equal to the hand-written rules on every input, n = 1, 2, 3.)
    from mrtm.model import rule_parts

    for fn, maker in ((SOUND.expiry.expire, "expire_fn"), (SOUND.merge.merge, "merge_fn")):
        assert fn.__module__ == rule_parts.__name__
        assert fn.__qualname__.startswith(f"{maker}.<locals>.")
    assert newer(PY, rule_parts.expired_receipt(0, 5), idle_receipt(0, timestamp=5))
    assert not SOUND_ORDER(PY, idle_receipt(0, timestamp=4), idle_receipt(0, timestamp=5))
    for name, mutant in MUTANTS.items():  # each mutant swaps a clause of one rule only
        same_expiry = mutant.expiry is EXPIRY_RULES["sound"]
        same_merge = mutant.merge is SOUND.merge
        assert same_expiry != same_merge, name


# ------------------------------------------- each mutant differs from sound


@pytest.mark.parametrize("name", sorted(DIFFERING))
def test_the_mutant_differs_from_sound_on_its_pinned_input(name: str) -> None:
    m, case = get_mutant(name), DIFFERING[name]
    if PART[name] == "expiry":
        text, now, thr = case
        r = receipt(text)
        got, want = m.expiry.expire(PY, r, now, thr), SOUND.expiry.expire(PY, r, now, thr)
        assert isinstance(got, Receipt)
        # the two rules' merges are the same object, so only the expiry is at stake
        assert m.merge is SOUND.merge
    else:
        ta, tb, i, j, now = case
        a, b = schedule(ta), schedule(tb)
        got, want = m.merge.merge(PY, a, b, i, j, now), SOUND.merge.merge(PY, a, b, i, j, now)
        assert all(isinstance(s, Schedule) for s in got)
        assert m.expiry is SOUND.expiry
    assert got != want, f"{name} ({m.doc}) gives sound's answer on its pinned input"


def test_the_pinned_inputs_are_well_formed_but_one() -> None:
    # wf_receipt is the z3 domain every verdict rests on; only expire_any_priority
    # needs a receipt outside it (on the domain it is an equivalent mutant)
    outside = []
    for name, case in DIFFERING.items():
        expiry = PART[name] == "expiry"
        texts, now = (case[:1], case[1]) if expiry else (case[:2], case[4])
        rs = [r for t in texts for r in schedule(t)]
        if not all(concrete_wf(r, 2, 1) and r.timestamp <= now for r in rs):
            outside.append(name)
    assert outside == ["expire_any_priority"]


# ---------------------------------- each mutant runs in the engine and in z3


@pytest.mark.parametrize("name", mutant_names())
def test_the_mutant_traces_into_engine_programs_and_z3_terms(name: str) -> None:
    m = get_mutant(name)
    # the compiled engine's programs (what `mrtm simulate --rule` compiles), n = 3
    src = kernels.generate(m, Params(n_robots=3, n_treasures=2, n_chargers=1))
    assert src.count("Program(") >= 2
    # and z3 terms (what `mrtm check --rule` asks), n = 2, one exchange and a combine
    a, b, now = sym_schedule("a", 2), sym_schedule("b", 2), z3.Int("now")
    for i, j in ((0, 1), (None, None)):
        out = m.merge.merge(Z3, a, b, i, j, now)
        assert all(len(s) == 2 for s in out)
    assert isinstance(m.expiry.expire(Z3, a[1], now, 2), Receipt)


# ------------------------------------------------------------------ kill (slow)


@pytest.mark.slow
def test_mrtm_check_kills_every_mutant() -> None:
    """Every mutant must have some property violated (sound expects all to hold).

    A survivor is not a test bug: it names a clause of sound that no property of
    today's catalog constrains.  The failure message lists each with its clause.
    """
    from mrtm.properties import check

    killed: dict[str, list[str]] = {}
    survivors: list[str] = []
    for name in mutant_names():
        if name in EQUIVALENT:
            continue
        report = check(get_mutant(name))
        by = killed_by(report.as_table())
        if by:
            killed[name] = by
        else:
            others = {p: v for p, v in report.as_table().items() if v != "holds"}
            survivors.append(f"{name} ({get_mutant(name).doc}) verdicts not holds: {others}")
    assert len(killed) + len(survivors) == len(MUTANTS) - len(EQUIVALENT) >= 20
    assert not survivors, (
        f"{len(survivors)} of {len(MUTANTS)} mutants SURVIVE mrtm check "
        f"(kill rate {len(killed)}/{len(MUTANTS)}):\n  "
        + "\n  ".join(survivors)
        + "\nkilled: "
        + "; ".join(f"{k} by {', '.join(v)}" for k, v in killed.items())
    )


@pytest.mark.slow
@pytest.mark.parametrize("name", mutant_names())
def test_the_compiled_engine_runs_the_mutant_as_the_model_does(name: str) -> None:
    from mrtm.reference_impl.config import SimConfig
    from mrtm.reference_impl.fast import simulate_fast
    from mrtm.reference_impl.sim import simulate_model

    config = SimConfig(profile=name, rule=get_mutant(name), expiration=20, iterations=300, seed=7)
    fast, model = simulate_fast(config), simulate_model(config)
    assert fast.metrics == model.metrics
    assert (fast.own_tasks == model.own_tasks).all()
    assert fast.final_state == model.final_state


def test_the_equivalent_mutants_are_named_mutants_with_a_reason() -> None:
    assert set(EQUIVALENT) <= set(MUTANTS) and all(EQUIVALENT.values())
    assert len(MUTANTS) - len(EQUIVALENT) >= 20
