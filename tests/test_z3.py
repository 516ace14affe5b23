"""z3 on the model's own rule code: Z3Ops, the algebra, double pick, expiry lemmas."""

from __future__ import annotations

import z3
from hypothesis import given, settings
from hypothesis import strategies as st

from mrtm.model import (
    NO_PLACE,
    PY,
    Receipt,
    Schedule,
    TaskType,
    get_profile,
    idle_receipt,
    join_receipt,
)
from mrtm.properties import z3checks
from mrtm.properties.z3ops import (
    Z3,
    decode_receipt,
    receipt_eq,
    sym_receipt,
    sym_schedule,
    wf_receipt,
)

LAWS = ("merge_commutative", "merge_associative", "merge_idempotent")


def test_z3ops_ite_and_connectives() -> None:
    r, q = sym_receipt("r", 0), sym_receipt("q", 0)
    assert Z3.ite(z3.Bool("c"), r, r) is r  # same object: no term
    assert Z3.ite(True, r, q) is r and Z3.ite(False, r, q) is q
    mixed = Z3.ite(z3.Bool("c"), r, idle_receipt(0))
    assert isinstance(mixed, Receipt) and mixed.robot_id == 0 and z3.is_expr(mixed.task)
    assert Z3.and_() is True and Z3.or_() is False
    assert Z3.and_(True, False) is False and Z3.or_(False, True) is True
    assert z3.is_expr(Z3.and_(True, z3.Bool("x")))
    assert Z3.not_(True) is False
    s = z3.Solver()
    x = z3.Int("x")
    s.add(Z3.abs_(x) < 0)
    assert s.check() == z3.unsat
    assert Z3.abs_(-3) == 3


def test_same_rule_code_on_python_and_z3_values() -> None:
    """join_receipt evaluated by z3 on constants equals the Python evaluation."""
    x = Receipt(TaskType.GO_TO_PICK, 0, 1, 0, 3, 1, 0.5)
    y = idle_receipt(1, timestamp=3, priority=0)
    want = join_receipt(PY, x, y)
    a, b = sym_receipt("a", 1), sym_receipt("b", 1)
    s = z3.Solver()
    s.add(receipt_eq(a, x), receipt_eq(b, y))
    assert s.check() == z3.sat
    got = decode_receipt(s.model(), join_receipt(Z3, a, b))
    assert got == want


@settings(max_examples=40, deadline=None, derandomize=True)
@given(
    ts=st.lists(st.integers(-1, 5), min_size=4, max_size=4),
    prio=st.lists(st.integers(0, 1), min_size=4, max_size=4),
    profile=st.sampled_from(["printed", "authors", "sound"]),
)
def test_z3_combine_agrees_with_python(ts: list[int], prio: list[int], profile: str) -> None:
    """Differential: the rule run on z3 terms and decoded equals the rule run on Python."""

    def rec(k: int, t: int, p: int, task: TaskType) -> Receipt:
        place = 0 if task == TaskType.GO_TO_PICK else NO_PLACE
        return Receipt(task, place, k, place, t, p, float(t % 2))

    tasks = [TaskType.GO_TO_PICK if p else TaskType.IDLE for p in prio]
    a = Schedule((rec(0, ts[0], prio[0], tasks[0]), rec(1, ts[1], 1, TaskType.GO_TO_PICK)))
    b = Schedule((rec(0, ts[2], prio[2], tasks[2]), rec(1, ts[3], 1, TaskType.IDLE)))
    merge = get_profile(profile).merge
    want = merge.combine(PY, a, b, 6)
    sa, sb = sym_schedule("a", 2), sym_schedule("b", 2)
    s = z3.Solver()
    for sym, con in ((sa, a), (sb, b)):
        for r1, r2 in zip(sym, con, strict=True):
            s.add(receipt_eq(r1, r2))
    assert s.check() == z3.sat
    got = Schedule(tuple(decode_receipt(s.model(), r) for r in merge.combine(Z3, sa, sb, 6)))
    assert got == want


def test_wf_domain_is_satisfiable_and_excludes_junk() -> None:
    r = sym_receipt("r", 0)
    s = z3.Solver()
    s.add(wf_receipt(r, 2, 1, 5), r.task == int(TaskType.GO_TO_PICK), r.location == 1)
    assert s.check() == z3.sat
    s = z3.Solver()
    s.add(wf_receipt(r, 2, 1, 5), r.task == int(TaskType.GO_TO_PICK), r.location == 200)
    assert s.check() == z3.unsat


def test_sound_algebra_is_proved_within_the_count_budget() -> None:
    # "proved" means within the query's rlimit (a count); seconds are a benchmark's
    merge = get_profile("sound").merge
    for law in LAWS:
        for n in (1, 2, 3):
            res = z3checks.algebra(merge, law, n)
            assert res.status == "proved", res.query


def test_authors_commutativity_counterexample_is_concrete() -> None:
    merge = get_profile("authors").merge
    res = z3checks.algebra(merge, "merge_commutative", 2)
    assert res.status == "counterexample"
    a, b = res.operands
    assert isinstance(a, Schedule) and isinstance(b, Schedule)
    assert merge.combine(PY, a, b, res.now) != merge.combine(PY, b, a, res.now)
    assert res.data["lhs"] != res.data["rhs"]
    res3 = z3checks.algebra(merge, "merge_associative", 2)
    assert res3.status == "counterexample" and len(res3.operands) == 3


def test_printed_and_authors_lose_idempotence_to_conflicts() -> None:
    for profile in ("printed", "authors"):
        res = z3checks.algebra(get_profile(profile).merge, "merge_idempotent", 2)
        assert res.status == "counterexample"
        (a,) = res.operands
        picks = [r.prev_location for r in a if r.task == TaskType.GO_TO_PICK]
        assert len(picks) != len(set(picks))  # the schedule holds a pick conflict


def test_double_pick_query() -> None:
    for i, j in ((0, 1), (2, 0)):
        assert z3checks.double_pick(get_profile("sound").merge, 3, i, j).status == "proved"
    res = z3checks.double_pick(get_profile("printed").merge, 2, 0, 1)
    assert res.status == "counterexample"
    a2, b2 = res.data["a_after"], res.data["b_after"]
    assert a2[0].task == b2[1].task == TaskType.GO_TO_PICK
    assert a2[0].prev_location == b2[1].prev_location


def test_double_pick_catches_the_broken_example() -> None:
    from mrtm.properties.examples import farther_keeps

    res = z3checks.double_pick(farther_keeps.merge, 2, 0, 1)
    assert res.status == "counterexample"
    a, b = res.operands
    assert res.data["a_after"][0].task == res.data["b_after"][1].task == TaskType.GO_TO_PICK
    # nobody yields on a tie, or the closer one yields to the farther
    assert a[0].distance == b[1].distance or res.data["a_after"][0] == a[0]


def test_expiry_lemmas() -> None:
    printed, sound = get_profile("printed").expiry, get_profile("sound").expiry
    assert z3checks.expiry_bound(sound, 2).status == "proved"
    assert z3checks.expiry_bound(get_profile("authors").expiry, 2).status == "proved"
    res = z3checks.expiry_bound(printed, 2)
    assert res.status == "counterexample"
    (r,) = res.operands
    assert res.data["after"] == r  # the printed rule leaves the old claim alive
    assert z3checks.expiry_can_fire(printed, 2).data.get("never") is True
    assert z3checks.expiry_can_fire(sound, 2).status == "proved"
