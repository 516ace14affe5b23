"""Compile a traced :class:`~mrtm.model.codegen.Program` to machine code, via numba.

A program becomes a numba *intrinsic*: at compile time its instructions are
emitted as LLVM instructions, one each (``add``/``fadd``, ``icmp``/``fcmp``,
``select``, ...), so numba's Python front end sees a single call however long the
trace is, and a rule of thousands of operations compiles in a fraction of a
second.  The arithmetic is IEEE double and 64-bit integer arithmetic in the order
of the trace, without fast-math flags, so the results are the bits Python computes
(for integers below 2**53, which is where receipts live).

Inputs and targets are written ``NAME`` (a scalar parameter) or ``NAME[a, b, ...]``
(an element of an array parameter; each index a parameter name or a literal).
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from typing import Any

from llvmlite import ir
from numba.core import cgutils, types

from mrtm.model.codegen import Program, UncompilableRule

_I64 = ir.IntType(64)
_F64 = ir.DoubleType()
_I1 = ir.IntType(1)
_LLVM = {"i": _I64, "f": _F64, "b": _I1}
_NUMBA = {"i": types.int64, "f": types.float64, "b": types.boolean}
_REF = re.compile(r"^(\w+)(?:\[([\w\s,-]+)\])?$")
_ICMP = {"<": "<", "<=": "<=", ">": ">", ">=": ">=", "==": "==", "!=": "!="}


def _parse(ref: str) -> tuple[str, tuple[str | int, ...] | None]:
    m = _REF.match(ref)
    if m is None:
        raise ValueError(f"bad reference {ref!r}")
    if m.group(2) is None:
        return m.group(1), None
    idx: list[str | int] = []
    for part in m.group(2).split(","):
        part = part.strip()
        idx.append(int(part) if re.fullmatch(r"-?\d+", part) else part)
    return m.group(1), tuple(idx)


class _Emitter:
    def __init__(
        self,
        context: Any,
        builder: Any,
        names: Sequence[str],
        tys: Sequence[Any],
        args: Sequence[Any],
    ) -> None:
        self.context = context
        self.builder = builder
        self.types = dict(zip(names, tys, strict=True))
        self.values = dict(zip(names, args, strict=True))
        # One program is one basic block, so what is computed once serves the whole
        # program: an array's shape and strides, an element's address (each element
        # is loaded once and often stored back).  Building the IR, not compiling it,
        # was most of a first compile's time in here.
        self.arrays: dict[str, tuple[Any, Any, Any]] = {}
        self.pointers: dict[tuple[str, tuple[str | int, ...]], tuple[Any, Any]] = {}

    def _scalar(self, name: str, kind: str) -> Any:
        ty = self.types[name]
        if isinstance(ty, types.Array):
            raise ValueError(f"{name} is an array")
        return self.context.cast(self.builder, self.values[name], ty, _NUMBA[kind])

    def _index(self, part: str | int) -> Any:
        if isinstance(part, int):
            return ir.Constant(_I64, part)
        return self._scalar(part, "i")

    def _pointer(self, name: str, idx: tuple[str | int, ...]) -> tuple[Any, Any]:
        found = self.pointers.get((name, idx))
        if found is not None:
            return found
        aryty = self.types[name]
        if not isinstance(aryty, types.Array) or aryty.ndim != len(idx):
            raise ValueError(f"{name} is not a {len(idx)}-d array")
        parts = self.arrays.get(name)
        if parts is None:
            ary = self.context.make_array(aryty)(
                self.context, self.builder, value=self.values[name]
            )
            parts = (
                ary.data,
                cgutils.unpack_tuple(self.builder, ary.shape, aryty.ndim),
                cgutils.unpack_tuple(self.builder, ary.strides, aryty.ndim),
            )
            self.arrays[name] = parts
        data, shape, strides = parts
        ptr = cgutils.get_item_pointer2(
            self.context,
            self.builder,
            data=data,
            shape=shape,
            strides=strides,
            layout=aryty.layout,
            inds=[self._index(p) for p in idx],
            wraparound=False,
            boundscheck=False,
        )
        self.pointers[(name, idx)] = (ptr, aryty.dtype)
        return ptr, aryty.dtype

    def load(self, ref: str, kind: str) -> Any:
        name, idx = _parse(ref)
        if idx is None:
            return self._scalar(name, kind)
        ptr, dtype = self._pointer(name, idx)
        value = self.context.unpack_value(self.builder, dtype, ptr)
        return self.context.cast(self.builder, value, dtype, _NUMBA[kind])

    def store(self, ref: str, value: Any, kind: str) -> None:
        name, idx = _parse(ref)
        if idx is None:
            raise ValueError(f"cannot store to scalar {name}")
        ptr, dtype = self._pointer(name, idx)
        value = self.context.cast(self.builder, value, _NUMBA[kind], dtype)
        self.context.pack_value(self.builder, dtype, value, ptr)

    def convert(self, value: Any, have: str, want: str) -> Any:
        if have == want:
            return value
        b = self.builder
        if have == "b":
            value = b.zext(value, _I64)
            have = "i"
            if want == "i":
                return value
        if have == "i" and want == "f":
            return b.sitofp(value, _F64)
        raise UncompilableRule(f"cannot convert a {have} value to {want}")

    def run(self, prog: Program) -> list[tuple[Any, str]]:
        vals: list[tuple[Any, str]] = []
        for ins in prog.instructions:
            op, kind = ins[0], ins[1]
            if op == "in":
                vals.append((self.load(ins[2], kind), kind))
                continue
            if op == "c":
                v = float.fromhex(ins[2]) if kind == "f" else ins[2]
                vals.append((ir.Constant(_LLVM[kind], int(v) if kind != "f" else v), kind))
                continue
            args = [vals[k] for k in ins[2:]]
            vals.append((self.operation(op, kind, args), kind))
        return vals

    def operation(self, op: str, kind: str, args: list[tuple[Any, str]]) -> Any:
        b = self.builder
        if op in ("+", "-", "*", "/"):
            want = "f" if op == "/" else kind
            x, y = (self.convert(v, k, want) for v, k in args)
            if want == "f":
                return {"+": b.fadd, "-": b.fsub, "*": b.fmul, "/": b.fdiv}[op](x, y)
            return {"+": b.add, "-": b.sub, "*": b.mul}[op](x, y)
        if op in _ICMP:
            kinds = {k for _, k in args}
            want = "f" if "f" in kinds else "i"
            x, y = (self.convert(v, k, want) for v, k in args)
            if want == "f":
                # Python: comparisons with NaN are False, except != which is True.
                return b.fcmp_unordered(op, x, y) if op == "!=" else b.fcmp_ordered(op, x, y)
            return b.icmp_signed(_ICMP[op], x, y)
        if op == "neg":
            ((v, k),) = args
            v = self.convert(v, k, kind)
            return b.fneg(v) if kind == "f" else b.neg(v)
        if op == "abs":
            ((v, k),) = args
            v = self.convert(v, k, kind)
            if kind == "f":
                fabs = self.builder.module.declare_intrinsic("llvm.fabs", [_F64])
                return b.call(fabs, [v])
            return b.select(b.icmp_signed("<", v, ir.Constant(_I64, 0)), b.neg(v), v)
        if op in ("and", "or"):
            out = args[0][0]
            for v, _ in args[1:]:
                out = b.and_(out, v) if op == "and" else b.or_(out, v)
            return out
        if op == "not":
            return b.not_(args[0][0])
        if op == "ite":
            (c, _), (t, tk), (e, ek) = args
            return b.select(c, self.convert(t, tk, kind), self.convert(e, ek, kind))
        raise UncompilableRule(
            f"the operation {op!r} is not compiled (use + - * / and comparisons)"
        )


def switched(
    names: Sequence[str],
    selector: Sequence[str],
    cases: Sequence[tuple[tuple[int, ...], int]],
    progs: Sequence[Program],
    returns: Sequence[str],
    argtys: Sequence[Any],
) -> tuple[Any, Any]:
    """``(signature, codegen)`` of an intrinsic that runs ``progs[k]`` for the case
    whose ``selector`` parameters equal the case's key (nothing, or zeros, otherwise).

    Each program is emitted once, however many cases share it, so a rule that
    ignores who merges is compiled once, not once per pair.
    """
    if len(argtys) != len(names):
        raise TypeError(f"expected {len(names)} arguments, got {len(argtys)}")
    ret = types.UniTuple(types.int64, len(returns)) if returns else types.void
    sig = ret(*argtys)

    def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
        retll = ir.LiteralStructType([_I64] * len(returns)) if returns else ir.VoidType()
        slot = cgutils.alloca_once_value(builder, ir.Constant(retll, None)) if returns else None
        em = _Emitter(context, builder, names, signature.args, args)
        done = builder.append_basic_block("cases.done")
        # key -> flat index: the selector values in a mixed radix that fits every key
        radix = [max((key[d] for key, _ in cases), default=0) + 1 for d in range(len(selector))]
        flat = ir.Constant(_I64, 0)
        for d, par in enumerate(selector):
            flat = builder.add(builder.mul(flat, ir.Constant(_I64, radix[d])), em.load(par, "i"))
        sw = builder.switch(flat, done)
        # Each program is emitted once, in a block of the caller that its cases jump
        # to: no copy per case, and no call (whose arguments, every array's fields,
        # cost as much as a short program).
        blocks = [builder.append_basic_block(f"body.{k}") for k in range(len(progs))]
        for key, k in cases:
            code = 0
            for d, v in enumerate(key):
                code = code * radix[d] + v
            sw.add_case(ir.Constant(_I64, code), blocks[k])
        for k, prog in enumerate(progs):
            with builder.goto_block(blocks[k]):
                body = _Emitter(context, builder, names, signature.args, args)
                vals = body.run(prog)
                out: dict[str, Any] = {}
                for target, idx in prog.stores:
                    value, kind = vals[idx]
                    if target in returns:
                        out[target] = body.convert(value, kind, "i")
                    else:
                        body.store(target, value, kind)
                if slot is not None:
                    agg = ir.Constant(retll, ir.Undefined)
                    for pos, r in enumerate(returns):
                        agg = builder.insert_value(agg, out[r], pos)
                    builder.store(agg, slot)
                builder.branch(done)
        builder.position_at_end(done)
        if slot is None:
            return context.get_dummy_value()
        agg = builder.load(slot)
        items = [builder.extract_value(agg, pos) for pos in range(len(returns))]
        return context.make_tuple(builder, signature.return_type, items)

    return sig, codegen
