"""The z3 side of the Ops layer on its Python-value and constant edges."""

from __future__ import annotations

import pytest
import z3

from mrtm.model import COLLECTION, Receipt, TaskType, idle_receipt
from mrtm.properties.z3ops import Z3, concrete_wf, decode_value, wf_receipt


def test_ite_takes_python_and_z3_constants_as_conditions() -> None:
    a, b = idle_receipt(0), idle_receipt(0, timestamp=3)
    assert Z3.ite(True, a, b) is a and Z3.ite(False, a, b) is b
    assert Z3.ite(z3.BoolVal(True), a, b) is a and Z3.ite(z3.BoolVal(False), a, b) is b
    assert Z3.ite(z3.Bool("c"), 2, 2) == 2  # equal Python values: no If
    with pytest.raises(ValueError, match="receipts of robots 0 and 1"):
        Z3.ite(z3.Bool("c"), idle_receipt(0), idle_receipt(1))
    t = Z3.ite(z3.Bool("c"), True, z3.Bool("d"))
    assert z3.is_bool(t)
    r = Z3.ite(z3.Bool("c"), 1.5, z3.Real("x"))
    assert r.sort() == z3.RealSort()


def test_constant_junctions_fold() -> None:
    c = z3.Bool("c")
    assert Z3.and_(c, z3.BoolVal(False)) is False and Z3.and_(True, z3.BoolVal(True)) is True
    assert Z3.or_(c, z3.BoolVal(True)) is True and Z3.or_(False, z3.BoolVal(False)) is False
    assert Z3.not_(True) is False and z3.is_not(Z3.not_(c))


def test_concrete_receipts_are_judged_by_the_domain() -> None:
    good = Receipt(TaskType.GO_TO_COLLECTION, COLLECTION, 0, 0, 2, 1, 0.5)
    assert concrete_wf(good, 1, 1) is True
    bad = Receipt(TaskType.GO_TO_PICK, 7, 0, 7, 2, 1, 0.5)  # treasure 7 of 1
    assert concrete_wf(bad, 1, 1) is False
    assert z3.is_expr(wf_receipt(Receipt(z3.Int("t"), -1, 0, -1, 0, 1, 0.0), 1, 1))


def test_decoding_values() -> None:
    s = z3.Solver()
    x, y, b = z3.Int("x"), z3.Real("y"), z3.Bool("b")
    s.add(x == 3, y == z3.RealVal("1/4"), b)
    assert s.check() == z3.sat
    m = s.model()
    assert decode_value(m, x) == 3 and decode_value(m, y) == 0.25 and decode_value(m, b) is True
    assert decode_value(m, z3.Not(b)) is False and decode_value(m, 7) == 7
    with pytest.raises(ValueError, match="cannot decode"):
        decode_value(m, z3.StringVal("s"))


@pytest.mark.untraced
def test_an_unreachable_algebra_violation_is_reported_with_its_z3_witness(
    small_budgets: None,
) -> None:
    from mrtm.model import Model, Tick, get_profile
    from mrtm.properties import check

    r = check("authors", properties=["merge_idempotent"], settings="dev")
    v = r.verdict("merge_idempotent")
    assert v.verdict == "violated" and v.data["reachable"] is False
    ce = v.counterexample
    assert ce is not None and ce.actions == [] and "not reached" in ce.note
    assert ce.algebra is not None  # the operands z3 found
    # the witness is a well-formed state of the model: one schedule per robot
    assert len(ce.initial.robots) == ce.params.n_robots
    model = Model(ce.params, get_profile("authors"))
    assert model.step(ce.initial, Tick()).clock == ce.initial.clock + 1
