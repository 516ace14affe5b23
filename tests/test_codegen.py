"""The tracer follows Python exactly, or says which construct it cannot follow.

Found by a review that compared compiled programs with PY on edge values: zero signs,
int/float branches, non-bool conditions, integers beyond 64 bits, and operators the
engine does not implement.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from mrtm.model import MERGE_RULES, PY, ExpiryRule, Profile, Receipt
from mrtm.model.codegen import TRACE, Graph, UncompilableRule, program
from mrtm.reference_impl import llvmgen
from mrtm.reference_impl.config import SimConfig
from mrtm.reference_impl.fast import simulate_fast
from mrtm.reference_impl.sim import simulate_model


def test_zero_and_negative_zero_are_two_constants() -> None:
    g = Graph()
    c = g.input("c", "b")
    out = TRACE.ite(c, 0.0, -0.0)
    consts = [ins[2] for ins in program(g, [("y", out)]).instructions if ins[0] == "c"]
    assert sorted(consts) == ["-0x0.0p+0", "0x0.0p+0"]
    x = g.input("x", "f")
    assert (x * 0.0).index != (x * -0.0).index


def test_an_ite_between_an_int_and_a_float_is_refused() -> None:
    g = Graph()
    c = g.input("c", "b")
    with pytest.raises(UncompilableRule, match="integer and a float"):
        TRACE.ite(c, 0, 2.5)
    assert TRACE.ite(c, 0, True).kind == "i"  # bool and int: Python arithmetic agrees


@pytest.mark.parametrize(
    "make",
    [
        lambda x: x // 2,
        lambda x: 7 % x,
        lambda x: x**2,
        lambda x: x & 1,
        lambda x: ~x,
        lambda x: round(x),
        lambda x: divmod(x, 2),
        lambda x: math.trunc(x),
        lambda x: x + 2**64,
    ],
)
def test_what_the_engine_does_not_implement_is_named_at_trace_time(make) -> None:
    x = Graph().input("x", "i")
    with pytest.raises(UncompilableRule):
        make(x)


def test_numbers_as_conditions_read_as_python_reads_them() -> None:
    g = Graph()
    f = g.input("f", "f")
    out = TRACE.ite(f, 1, 2)
    ops = [ins[0] for ins in program(g, [("y", out), ("z", TRACE.not_(f))]).instructions]
    assert "!=" in ops  # nonzero is true, NaN included (an unordered compare)
    assert PY.ite(float("nan"), 1, 2) == 1


def _expire_on_truthiness(ops, r: Receipt, now, threshold) -> Receipt:
    # an int used as a condition and negated: PY reads it as Python does
    old = now - r.timestamp - threshold
    fire = ops.and_(ops.not_(ops.not_(r.priority)), ops.ite(old > 0, old, 0))
    return ops.ite(fire, Receipt(0, -1, r.robot_id, -1, r.timestamp, 0, -0.0), r)


@pytest.mark.untraced
def test_a_rule_with_numeric_conditions_compiles_to_the_same_bits() -> None:
    rule = Profile(
        "truthy",
        ExpiryRule("truthy", _expire_on_truthiness, "numeric conditions"),
        MERGE_RULES["sound"],
        "",
    )
    config = SimConfig(profile="truthy", rule=rule, expiration=30, iterations=600, seed=17)
    a, b = simulate_fast(config), simulate_model(config)
    assert a.metrics == b.metrics and a.final_state == b.final_state
    # the distances are bit for bit (== would take -0.0 for 0.0)
    da = [r.distance for rs in a.final_state.robots for r in rs.schedule]
    db = [r.distance for rs in b.final_state.robots for r in rs.schedule]
    assert [math.copysign(1, x) for x in da] == [math.copysign(1, x) for x in db]
    assert any(math.copysign(1, x) < 0 for x in db)  # the -0.0 of the rule is there


def test_the_emitter_reads_every_input_before_it_writes() -> None:
    # a target that is also an input location: y <- x, x <- y is a swap, not a copy
    from numba import njit
    from numba.extending import intrinsic

    g = Graph()
    x, y = g.input("A[0]", "f"), g.input("A[1]", "f")
    prog = program(g, [("A[0]", y), ("A[1]", x)])

    @intrinsic
    def swap(typingctx, A, h):  # type: ignore[no-untyped-def]
        return llvmgen.switched(("A", "h"), ("h",), (((0,), 0),), (prog,), (), (A, h))

    @njit
    def run(A):  # type: ignore[no-untyped-def]
        swap(A, 0)

    a = np.array([1.5, -2.0])
    run(a)
    assert a.tolist() == [-2.0, 1.5]


@pytest.mark.untraced
def test_every_registered_rule_traces_under_the_strict_tracer() -> None:
    from mrtm.model.rules import PROFILES
    from mrtm.reference_impl import kernels

    for n_treasures in (1, 5):
        params = SimConfig(n_treasures=n_treasures).params
        assert "Program(" in kernels.generate_world(params)
        for profile in PROFILES.values():
            assert kernels.generate(profile, params).count("Program(") >= 2, profile.name


@pytest.mark.parametrize(
    "build, message",
    [
        (lambda g, x: TRACE.ite(x > 0, (1, 2), (1,)), "tuples of different lengths"),
        (lambda g, x: TRACE.ite(x > 0, (1,), 1), "between a tuple and a int"),
        (lambda g, x: g.const("text"), "computes with a str"),
        (lambda g, x: int(x), "int()"),
        (lambda g, x: float(x), "float()"),
        (lambda g, x: [0, 1][x], "index"),
        (lambda g, x: x + Graph().input("y", "i"), "another trace"),
    ],
)
def test_the_tracer_names_each_construct(build, message) -> None:
    g = Graph()
    x = g.input("x", "i")
    with pytest.raises(UncompilableRule, match=message):
        build(g, x)


def test_constant_folding_and_identities_follow_python() -> None:
    g = Graph()
    assert g.node("neg", (g.const(True),)).args == (-1,)
    assert g.node("abs", (g.const(-2.5),)).args == (2.5,)
    assert g.node("and", (g.const(True), g.const(0))).args == (False,)
    assert g.node("or", (g.const(0), g.const(3))).args == (True,)
    assert g.node("not", (g.const(0.0),)).args == (True,)
    x = g.input("x", "b")
    assert TRACE.and_() is True and TRACE.or_() is False
    assert TRACE.and_(x, False) is False and TRACE.or_(x, True) is True
    assert TRACE.and_(x, x) is x  # a repeated operand counts once
    assert TRACE.not_(False) is True and TRACE.abs_(-3) == 3
    assert (+x).kind == "i" and (-x).kind == "i" and abs(g.input("b", "b")).kind == "i"
    with pytest.raises(ValueError):
        g.input("y", "q")
