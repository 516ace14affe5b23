"""Trace an ``Ops``-written rule into a program: plain data a backend compiles.

The rules, the task state machine and the step plumbing of :mod:`mrtm.model` are
written against :class:`~mrtm.model.ops.Ops`.  :class:`TraceOps` runs them on
symbolic values (:class:`Sym`) and records every operation in a hash-consed
expression graph; :func:`program` turns what the outputs need into plain data (a
list of instructions, then the stores).  The compiled engine
(:mod:`mrtm.reference_impl.kernels`) compiles those programs to machine code, so
the engine runs the very definitions the model steps with: there is no second
rendering of any rule.

A program computes with the same IEEE operations in the same order as the Python
evaluation (every ``a + b`` of the rule is one addition), so a compiled rule gives
the same bits as :data:`~mrtm.model.ops.PY`.  What a trace cannot follow is
reported as :class:`UncompilableRule` naming the construct: a Python ``if``,
``and``/``or``, ``in`` or ``bool()`` on receipt data (use ``ops.ite``,
``ops.and_``, ``ops.or_``), an ``ite`` between receipts about different robots, or a
value that is not a number, a bool or a receipt, an integer beyond 64 bits, an
``ite`` between an integer and a float, and ``//``, ``%``, ``**`` and bit operations.
One difference is left, by design: a division by zero is ``inf`` or ``nan`` compiled,
where Python raises ``ZeroDivisionError`` (``ops.ite`` evaluates both branches, so a
guard does not help either way: keep divisors non-zero).

Examples
--------
>>> g = Graph()
>>> x, y = g.input("x", "f"), g.input("y", "f")
>>> z = TRACE.ite(x < y, y - x, 0.0)
>>> for ins in program(g, [("out", z)]).instructions:
...     print(ins)
('in', 'f', 'x')
('in', 'f', 'y')
('<', 'b', 0, 1)
('-', 'f', 1, 0)
('c', 'f', '0x0.0p+0')
('ite', 'f', 2, 3, 4)
>>> if x < y: pass
Traceback (most recent call last):
...
mrtm.model.codegen.UncompilableRule: the rule branches on receipt data in Python (an if, and/or, `in`, max/min or bool() on a field); write it with ops.ite/ops.and_/ops.or_
"""

from __future__ import annotations

import operator
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, TypeVar

from .errors import MrtmError
from .receipt import Receipt, Schedule

T = TypeVar("T")

#: Value kinds of the generated code: bool, 64-bit int, float64.
Kind = str
_KINDS = ("b", "i", "f")


class UncompilableRule(MrtmError):
    """A rule does something the compiled engine cannot follow.

    The message names the construct and the fix; ``--engine model`` runs such a
    rule in the model-driven simulator instead.
    """


@dataclass(frozen=True, slots=True, eq=False)
class Sym:
    """A node of the expression graph: an input, a constant or an operation.

    Comparison and arithmetic operators build new nodes; ``bool()`` raises
    :class:`UncompilableRule`, since the rule would branch on data in Python.
    """

    graph: Graph
    op: str
    args: tuple[Any, ...]
    kind: Kind
    index: int

    # Python's data model: == and != build nodes, so identity is the hash.
    def __hash__(self) -> int:
        return self.index

    def __bool__(self) -> bool:
        raise UncompilableRule(
            "the rule branches on receipt data in Python (an if, and/or, `in`, "
            "max/min or bool() on a field); write it with ops.ite/ops.and_/ops.or_"
        )

    def __index__(self) -> int:
        raise UncompilableRule(
            "the rule uses receipt data as a Python index or count; select with ops.ite instead"
        )

    def __float__(self) -> float:
        raise UncompilableRule("the rule converts receipt data with float(); keep it symbolic")

    def __int__(self) -> int:
        raise UncompilableRule("the rule converts receipt data with int(); keep it symbolic")

    def _bin(self, op: str, other: Any, swap: bool = False) -> Sym:
        o = self.graph.lift(other)
        return self.graph.node(op, (o, self) if swap else (self, o))

    def __add__(self, o: Any) -> Sym:
        return self._bin("+", o)

    def __radd__(self, o: Any) -> Sym:
        return self._bin("+", o, True)

    def __sub__(self, o: Any) -> Sym:
        return self._bin("-", o)

    def __rsub__(self, o: Any) -> Sym:
        return self._bin("-", o, True)

    def __mul__(self, o: Any) -> Sym:
        return self._bin("*", o)

    def __rmul__(self, o: Any) -> Sym:
        return self._bin("*", o, True)

    def __truediv__(self, o: Any) -> Sym:
        return self._bin("/", o)

    def __rtruediv__(self, o: Any) -> Sym:
        return self._bin("/", o, True)

    def __floordiv__(self, o: Any) -> Sym:
        raise UncompilableRule(_NOT_COMPILED.format("//"))

    __rfloordiv__ = __floordiv__

    def __mod__(self, o: Any) -> Sym:
        raise UncompilableRule(_NOT_COMPILED.format("%"))

    __rmod__ = __mod__

    def __pow__(self, o: Any) -> Sym:
        raise UncompilableRule(_NOT_COMPILED.format("**"))

    __rpow__ = __pow__

    def __and__(self, o: Any) -> Sym:
        raise UncompilableRule(_NOT_COMPILED.format("& (use ops.and_)"))

    __rand__ = __and__

    def __or__(self, o: Any) -> Sym:
        raise UncompilableRule(_NOT_COMPILED.format("| (use ops.or_)"))

    __ror__ = __or__

    def __xor__(self, o: Any) -> Sym:
        raise UncompilableRule(_NOT_COMPILED.format("^"))

    __rxor__ = __xor__

    def __lshift__(self, o: Any) -> Sym:
        raise UncompilableRule(_NOT_COMPILED.format("<<"))

    __rlshift__ = __rrshift__ = __rshift__ = __lshift__

    def __divmod__(self, o: Any) -> Sym:
        raise UncompilableRule(_NOT_COMPILED.format("divmod"))

    __rdivmod__ = __divmod__

    def __round__(self, ndigits: Any = None) -> Sym:
        raise UncompilableRule(_NOT_COMPILED.format("round()"))

    def __trunc__(self) -> Sym:
        raise UncompilableRule(_NOT_COMPILED.format("math.trunc()"))

    def __invert__(self) -> Sym:
        raise UncompilableRule(_NOT_COMPILED.format("~ (use ops.not_)"))

    def __pos__(self) -> Sym:
        return self + 0 if self.kind == "b" else self

    def __neg__(self) -> Sym:
        return self.graph.node("neg", (self,))

    def __abs__(self) -> Sym:
        return self.graph.node("abs", (self,))

    def __lt__(self, o: Any) -> Sym:
        return self._bin("<", o)

    def __le__(self, o: Any) -> Sym:
        return self._bin("<=", o)

    def __gt__(self, o: Any) -> Sym:
        return self._bin(">", o)

    def __ge__(self, o: Any) -> Sym:
        return self._bin(">=", o)

    def __eq__(self, o: Any) -> Sym:  # type: ignore[override]
        return self._bin("==", o)

    def __ne__(self, o: Any) -> Sym:  # type: ignore[override]
        return self._bin("!=", o)


_NOT_COMPILED = (
    "the rule uses {} on receipt data, which the compiled engine does not implement "
    "(+ - * / abs and comparisons are)"
)
#: Integer constants must fit the engine's 64-bit integers.
_INT_RANGE = (-(2**63), 2**63 - 1)

_PY_BIN: dict[str, Callable[[Any, Any], Any]] = {
    "+": operator.add,
    "-": operator.sub,
    "*": operator.mul,
    "/": operator.truediv,
    "<": operator.lt,
    "<=": operator.le,
    ">": operator.gt,
    ">=": operator.ge,
    "==": operator.eq,
    "!=": operator.ne,
}
_COMPARE = ("<", "<=", ">", ">=", "==", "!=")


def _kind_of(value: Any) -> Kind:
    if isinstance(value, bool):
        return "b"
    if isinstance(value, int):
        return "i"
    if isinstance(value, float):
        return "f"
    raise UncompilableRule(
        f"the rule computes with a {type(value).__name__} ({value!r}); "
        "only numbers, bools and receipts can be compiled"
    )


def _arith_kind(op: str, a: Kind, b: Kind) -> Kind:
    if op == "/" or "f" in (a, b):
        return "f"
    return "i"


class Graph:
    """A hash-consed expression graph: equal operations on equal nodes are one node."""

    def __init__(self) -> None:
        self.nodes: list[Sym] = []
        self._table: dict[tuple[Any, ...], Sym] = {}

    def _make(self, op: str, args: tuple[Any, ...], kind: Kind) -> Sym:
        # float constants by their bits: 0.0 and -0.0 compare equal but are not the same
        key = (op, kind, *(a.index if isinstance(a, Sym) else _const_key(a) for a in args))
        found = self._table.get(key)
        if found is not None:
            return found
        s = Sym(self, op, args, kind, len(self.nodes))
        self.nodes.append(s)
        self._table[key] = s
        return s

    def input(self, name: str, kind: Kind) -> Sym:
        """A named input of the generated function (``kind`` in ``b``, ``i``, ``f``)."""
        if kind not in _KINDS:
            raise ValueError(f"kind must be one of {_KINDS}, got {kind!r}")
        return self._make("in", (name,), kind)

    def const(self, value: Any) -> Sym:
        kind = _kind_of(value)
        value = {"b": bool, "i": int, "f": float}[kind](value)
        if kind == "i" and not _INT_RANGE[0] <= value <= _INT_RANGE[1]:
            raise UncompilableRule(f"the integer {value} does not fit the engine's 64 bits")
        return self._make("c", (value,), kind)

    def lift(self, x: Any) -> Sym:
        if isinstance(x, Sym):
            if x.graph is not self:
                raise UncompilableRule("a value from another trace reached this one")
            return x
        return self.const(x)

    def node(self, op: str, args: tuple[Sym, ...]) -> Sym:
        """An operation on nodes, folded when every argument is a constant."""
        if all(a.op == "c" for a in args):
            vals = [a.args[0] for a in args]
            return self.const(_evaluate(op, vals))
        if op in _PY_BIN:
            a, b = args
            if op in _COMPARE:
                return self._make(op, args, "b")
            return self._make(op, args, _arith_kind(op, a.kind, b.kind))
        if op == "neg":
            return self._make(op, args, "i" if args[0].kind == "b" else args[0].kind)
        if op == "abs":
            return self._make(op, args, "i" if args[0].kind == "b" else args[0].kind)
        if op == "not":
            return self._make(op, args, "b")
        if op in ("and", "or"):
            return self._make(op, args, "b")
        if op == "ite":
            c, t, e = args
            if t.index == e.index:
                return t
            if (t.kind == "f") != (e.kind == "f"):
                # Python keeps the chosen branch's type (0 stays an int, so -0 is 0);
                # one compiled type for both cannot follow that.
                raise UncompilableRule(
                    "ops.ite between an integer and a float (write 0.0, not 0, where a "
                    "float is meant)"
                )
            kind = t.kind if t.kind == e.kind else "i"
            return self._make(op, args, kind)
        raise ValueError(f"unknown operation {op!r}")


def _const_key(a: Any) -> tuple[Any, ...]:
    if isinstance(a, float):
        return (float, a.hex())
    return (type(a), a)


def _evaluate(op: str, vals: list[Any]) -> Any:
    if op in _PY_BIN:
        return _PY_BIN[op](vals[0], vals[1])
    if op == "neg":
        return -vals[0]
    if op == "abs":
        return abs(vals[0])
    if op == "not":
        return not vals[0]
    if op == "and":
        return all(vals)
    if op == "or":
        return any(vals)
    if op == "ite":
        return vals[1] if vals[0] else vals[2]
    raise ValueError(f"unknown operation {op!r}")


_RECEIPT_FIELDS = ("task", "location", "prev_location", "timestamp", "priority", "distance")


class TraceOps:
    """:class:`~mrtm.model.ops.Ops` recording into the graph of its symbolic arguments.

    Python values pass through as in :data:`~mrtm.model.ops.PY` (so a rule's
    Python-level decisions on robot ids and sizes are taken at trace time); receipts,
    schedules and tuples are selected field by field.
    """

    def ite(self, cond: Any, then: T, other: T) -> T:
        if then is other:
            return then
        if not isinstance(cond, Sym):
            return then if cond else other
        if cond.op == "c":
            return then if cond.args[0] else other
        return self._select(_truth(cond), then, other)  # type: ignore[no-any-return]

    def _select(self, cond: Sym, then: Any, other: Any) -> Any:
        if isinstance(then, Receipt) and isinstance(other, Receipt):
            if then.robot_id != other.robot_id:
                raise UncompilableRule(
                    f"ops.ite between receipts about robots {then.robot_id} and "
                    f"{other.robot_id}; a receipt's robot id must not depend on data"
                )
            vals = [
                self._select(cond, getattr(then, f), getattr(other, f)) for f in _RECEIPT_FIELDS
            ]
            task, loc, prev, ts, prio, dist = vals
            return Receipt(task, loc, then.robot_id, prev, ts, prio, dist)
        if isinstance(then, Schedule) and isinstance(other, Schedule):
            if len(then) != len(other):
                raise UncompilableRule("ops.ite between schedules of different sizes")
            return Schedule(
                tuple(self._select(cond, a, b) for a, b in zip(then, other, strict=True))
            )
        if isinstance(then, tuple) and isinstance(other, tuple):
            if len(then) != len(other):
                raise UncompilableRule("ops.ite between tuples of different lengths")
            return tuple(self._select(cond, a, b) for a, b in zip(then, other, strict=True))
        if isinstance(then, Receipt | Schedule | tuple) or isinstance(
            other, Receipt | Schedule | tuple
        ):
            raise UncompilableRule(
                f"ops.ite between a {type(then).__name__} and a {type(other).__name__}"
            )
        g = cond.graph
        return g.node("ite", (cond, g.lift(then), g.lift(other)))

    def and_(self, *conds: Any) -> Any:
        return self._junction("and", conds, absorbing=False)

    def or_(self, *conds: Any) -> Any:
        return self._junction("or", conds, absorbing=True)

    def _junction(self, op: str, conds: Sequence[Any], absorbing: bool) -> Any:
        rest: list[Sym] = []
        for c in conds:
            if isinstance(c, Sym) and c.op != "c":
                c = _truth(c)
                if all(r.index != c.index for r in rest):
                    rest.append(c)
                continue
            value = bool(c.args[0]) if isinstance(c, Sym) else bool(c)
            if value is absorbing:
                return absorbing
        if not rest:
            return not absorbing
        if len(rest) == 1:
            return rest[0]
        return rest[0].graph.node(op, tuple(rest))

    def not_(self, cond: Any) -> Any:
        if isinstance(cond, Sym):
            return cond.graph.node("not", (_truth(cond),))
        return not cond

    def abs_(self, x: Any) -> Any:
        return abs(x)


def _truth(c: Sym) -> Sym:
    """A number used as a condition, as Python reads it: nonzero (NaN included) is true."""
    if c.kind == "b":
        return c
    return c.graph.node("!=", (c, c.graph.const(0.0 if c.kind == "f" else 0)))


#: The tracing instance every caller shares (it holds no state of its own).
TRACE = TraceOps()


def symbolic_receipt(graph: Graph, robot_id: int, read: Callable[[str], str]) -> Receipt:
    """A receipt about ``robot_id`` whose fields are inputs read by ``read(field)``.

    Integer fields are kind ``i``, the distance ``f``.
    """
    # The fields are symbolic: the dataclass does not check types (see Receipt).
    fields: dict[str, Any] = {
        f: graph.input(read(f), "f" if f == "distance" else "i") for f in _RECEIPT_FIELDS
    }
    return Receipt(
        fields["task"],
        fields["location"],
        robot_id,
        fields["prev_location"],
        fields["timestamp"],
        fields["priority"],
        fields["distance"],
    )


def receipt_fields(r: Receipt) -> list[tuple[str, Any]]:
    """``(field, value)`` of a receipt's data fields (all but its robot id)."""
    return [(f, getattr(r, f)) for f in _RECEIPT_FIELDS]


def field_kind(value: Any) -> Kind:
    """The kind of a traced value: a node's, or a Python constant's."""
    if isinstance(value, Sym):
        return value.kind
    return _kind_of(value)


#: One instruction of a :func:`program`: ``(op, kind, *operands)``; an operand is the
#: index of an earlier instruction.  ``("in", kind, name)`` reads an input, ``("c",
#: kind, value)`` is a constant (a float as its exact ``float.hex()`` text).
Instruction = tuple[Any, ...]


@dataclass(frozen=True)
class Program:
    """A trace as plain data: instructions in order, then ``(target, index)`` stores.

    It holds only strings, numbers and tuples, so a backend can compile it without
    running any code that came with it.
    """

    instructions: tuple[Instruction, ...]
    stores: tuple[tuple[str, int], ...]


def program(graph: Graph, outputs: Sequence[tuple[str, Any]]) -> Program:
    """The instructions computing ``outputs`` (``(target, value)`` pairs), as data.

    Only what an output needs is kept; a target whose value is the input read from
    that same target is dropped (nothing changed).  A backend reads every input
    before it writes any target, so a target may also be an input's location.

    Examples
    --------
    >>> g = Graph()
    >>> x = g.input("x", "i")
    >>> program(g, [("y", x + 1), ("x", x)]).instructions
    (('in', 'i', 'x'), ('c', 'i', 1), ('+', 'i', 0, 1))
    """
    needed: set[int] = set()
    values: list[tuple[str, Sym]] = []
    for target, value in outputs:
        sym = graph.lift(value)
        if sym.op == "in" and sym.args[0] == target:
            continue
        values.append((target, sym))
        stack = [sym]
        while stack:
            node = stack.pop()
            if node.index in needed:
                continue
            needed.add(node.index)
            stack.extend(a for a in node.args if isinstance(a, Sym))
    order = sorted(needed)
    position = {idx: k for k, idx in enumerate(order)}
    out: list[Instruction] = []
    for idx in order:
        node = graph.nodes[idx]
        if node.op == "in":
            out.append(("in", node.kind, node.args[0]))
        elif node.op == "c":
            v = node.args[0]
            out.append(("c", node.kind, float(v).hex() if node.kind == "f" else v))
        else:
            out.append((node.op, node.kind, *(position[a.index] for a in node.args)))
    stores = tuple((t, position[v.index]) for t, v in values)
    return Program(tuple(out), stores)
