"""The LLVM emitter: the operations it compiles give Python's bits; anything else is refused.

The kernels of `mrtm simulate` are cached on disk, so on a warm cache the emitter
does not run at all; these tests compile small programs afresh (uncached njit) so
that every run of the suite exercises it.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from numba import njit
from numba.extending import intrinsic

from mrtm.model.codegen import Graph, Program, program
from mrtm.reference_impl import llvmgen


def _compiled(prog: Program, names=("A", "B", "h"), returns=()):
    @intrinsic
    def kernel(typingctx, A, B, h):  # type: ignore[no-untyped-def]
        return llvmgen.switched(names, ("h",), (((0,), 0),), (prog,), returns, (A, B, h))

    @njit
    def run(A, B):  # type: ignore[no-untyped-def]
        return kernel(A, B, 0)

    return run


def _bits(x: float) -> tuple[float, str]:
    return math.copysign(1.0, x), float(x).hex()


@pytest.mark.parametrize("x", [1.5, -2.25, 0.0, -0.0, math.inf, -math.inf, math.nan, 5e-324])
@pytest.mark.parametrize("n", [7, -7, 0, 2**62])
def test_negation_abs_and_conversions_give_pythons_bits(x: float, n: int) -> None:
    g = Graph()
    fx, ni, c = g.input("A[0]", "f"), g.input("B[0]", "i"), g.input("B[1]", "i") > 0
    outputs = [
        ("A[1]", -fx),
        ("A[2]", abs(fx)),
        ("A[3]", ni + 0.0),  # int -> float
        ("A[4]", fx * c),  # bool -> float through int
        ("B[2]", -ni),
        ("B[3]", abs(ni)),
        ("B[4]", ni + c),  # bool -> int
    ]
    run = _compiled(program(g, outputs))
    A = np.array([x, 0, 0, 0, 0], dtype=np.float64)
    B = np.array([n, 1, 0, 0, 0], dtype=np.int64)
    run(A, B)
    want_f = [-x, abs(x), n + 0.0, x * True]
    for got, want in zip(A[1:].tolist(), want_f, strict=True):
        assert (math.isnan(got) and math.isnan(want)) or _bits(got) == _bits(want)
    assert B[2:].tolist() == [-n, abs(n), n + 1]


@pytest.mark.parametrize("x", [1.0, 2.0, math.nan, -0.0])
@pytest.mark.parametrize("y", [1.0, math.nan, 0.0])
def test_comparisons_and_logic_read_nan_as_python_does(x: float, y: float) -> None:
    from mrtm.model.codegen import TRACE

    g = Graph()
    fx, fy = g.input("A[h]", "f"), g.input("A[1]", "f")  # an index by parameter, and a literal
    lt, eq, ne = fx < fy, fx == fy, fx != fy
    outputs = [
        ("B[0]", TRACE.ite(lt, 1, 0)),
        ("B[1]", TRACE.ite(eq, 1, 0)),
        ("B[2]", TRACE.ite(ne, 1, 0)),
        ("B[3]", TRACE.ite(TRACE.and_(ne, TRACE.not_(lt)), 1, 0)),
        ("B[4]", TRACE.ite(TRACE.or_(eq, lt), 1, 0)),
        ("A[2]", TRACE.ite(lt, fx, fy)),
    ]
    run = _compiled(program(g, outputs))
    A, B = np.array([x, y, 0.0]), np.zeros(5, np.int64)
    run(A, B)
    want = [x < y, x == y, x != y, x != y and not x < y, x == y or x < y]
    assert B.tolist() == [int(w) for w in want]
    got, exp = A[2], (x if x < y else y)
    assert (math.isnan(got) and math.isnan(exp)) or _bits(got) == _bits(exp)


def test_one_program_shared_by_several_cases_runs_for_each() -> None:
    g = Graph()
    prog = program(g, [("B[h]", g.input("B[h]", "i") + 10)])

    @intrinsic
    def kernel(typingctx, A, B, h):  # type: ignore[no-untyped-def]
        cases = (((0,), 0), ((2,), 0))  # h = 1 has no case: nothing happens
        return llvmgen.switched(("A", "B", "h"), ("h",), cases, (prog,), (), (A, B, h))

    @njit
    def run(A, B, h):  # type: ignore[no-untyped-def]
        kernel(A, B, h)

    B = np.zeros(3, np.int64)
    for h in range(3):
        run(np.zeros(1), B, h)
    assert B.tolist() == [10, 0, 10]


def test_returned_values_come_back_as_int64() -> None:
    g = Graph()
    x = g.input("B[0]", "i")
    run = _compiled(program(g, [("r", x * 3), ("s", x < 0)]), returns=("r", "s"))
    assert run(np.zeros(1), np.array([-4], np.int64)) == (-12, 1)


def _hand(instructions, stores) -> Program:
    return Program(tuple(instructions), tuple(stores))


@pytest.mark.parametrize(
    "prog, returns, message",
    [
        (_hand([("in", "f", "A[0]")], [("h", 0)]), (), "cannot store to scalar h"),
        (_hand([("in", "f", "A[")], [("A[1]", 0)]), (), "bad reference 'A\\['"),
        (_hand([("in", "i", "h[0]")], [("B[0]", 0)]), (), "h is not a 1-d array"),
        (_hand([("in", "f", "A")], [("A[0]", 0)]), (), "A is an array"),
        (
            _hand([("c", "i", 3), ("c", "i", 2), ("%", "i", 0, 1)], [("B[0]", 2)]),
            (),
            "the operation '%' is not compiled",
        ),
        (_hand([("in", "f", "A[0]")], [("r", 0)]), ("r",), "cannot convert a f value to i"),
    ],
    ids=["store-scalar", "bad-ref", "scalar-as-array", "array-as-scalar", "op", "float-return"],
)
def test_a_malformed_program_is_refused_by_name(prog, returns, message) -> None:
    run = _compiled(prog, returns=returns)
    with pytest.raises(Exception, match=message):
        run(np.zeros(2), np.zeros(2, np.int64))


def test_a_call_with_the_wrong_number_of_arguments_is_a_type_error() -> None:
    with pytest.raises(TypeError, match="expected 3 arguments, got 2"):
        llvmgen.switched(("A", "B", "h"), ("h",), (), (), (), (object(), object()))
