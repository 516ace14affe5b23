"""Traced programs printed as expressions of another language (Promela, Quint).

A :class:`~mrtm.model.codegen.Program` is straight-line code over three kinds of
value (bool, int, float); this module walks it once for every backend, which only
says how its language writes each operation (:class:`Syntax`).  Floats become fixed
point, in units of ``1/SCALE``: neither SPIN nor Quint has them.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from dataclasses import dataclass

from mrtm.model import ConfigError, Params
from mrtm.model.codegen import Program

#: Fixed point: a float ``x`` is the integer ``x * SCALE``.
SCALE = 1000

#: The largest float the export accepts: a sum of two stays within 32 bits (Promela's
#: int) in fixed point.
LARGEST = 1_000_000


@dataclass(frozen=True)
class Syntax:
    """How one language writes the operations of a program."""

    language: str
    ite: Callable[[str, str, str], str]
    and_: str  # the infix operators
    or_: str
    not_: Callable[[str], str]
    true: str
    false: str
    b2i: Callable[[str], str]  # a bool as the integer 0 or 1
    i2b: Callable[[str], str]  # an integer as a bool (nonzero)


_NAME = re.compile(r"^([IDECAR])\[([^\]]*)\]$")


def reader(
    sel: dict[str, int], n: int, prefix: str, scalars: dict[str, str]
) -> Callable[[str], str]:
    """How a program's inputs and targets are written: an array element (``I[hi, 0,
    3]``, ``E[hi]``, the selector names bound to robots ``sel``) as an element of the
    flat working arrays ``{prefix}I``, ``{prefix}D`` ...; any other name through
    ``scalars``."""

    def ref(name: str) -> str:
        m = _NAME.match(name)
        if m is None:
            return scalars[name]
        arr, idx = m.group(1), [s.strip() for s in m.group(2).split(",")]
        at = [sel[s] if s in sel else int(s) for s in idx]
        if arr == "I":
            return f"{prefix}I[{(at[0] * n + at[1]) * 5 + at[2]}]"
        if arr == "D":
            return f"{prefix}D[{at[0] * n + at[1]}]"
        return f"{prefix}{arr}[{at[0]}]"

    return ref


#: The robot parameters each traced step's programs are selected by (as the kernels
#: name them).
SELECTORS = {"expire": ("h",), "merge": ("hi", "hj"), "turn": ("hi",), "heartbeat": ("hi",)}


def cases(
    progs: dict[str, list[tuple[tuple[int, ...], Program]]],
) -> list[tuple[str, dict[str, int], Program, str]]:
    """``(function name, selector bound to robots, program, what)`` for every case of
    :func:`mrtm.reference_impl.kernels.traced_programs`: one function per robot (pair)."""
    out = []
    for step, keyed in progs.items():
        for key, prog in keyed:
            name = f"{step}_" + "_".join(str(x) for x in key)
            out.append((name, dict(zip(SELECTORS[step], key, strict=True)), prog, f"{step} {key}"))
    return out


def fixed(value: float, what: str) -> int:
    """``value`` in units of ``1/SCALE``; refused when that is not exact."""
    if not abs(value) <= LARGEST:
        raise ConfigError(
            f"{what} {value!r} is beyond {LARGEST:,}: the export's fixed point (1/{SCALE} in a "
            "32-bit int) cannot hold it"
        )
    m = round(value * SCALE)
    if float(m) / SCALE != value:
        raise ConfigError(
            f"{what} {value!r} is not a multiple of 1/{SCALE}: the export keeps floats in "
            "fixed point (use such values, or check this scenario with mrtm)"
        )
    return m


def target_kind(name: str) -> str:
    """The kind of an array a program stores to (``D``, ``E``: float; flags: bool)."""
    if name.startswith(("D[", "E[")):
        return "f"
    if name.startswith(("C[", "A[", "R[")):
        return "b"
    return "i"


def conv(syntax: Syntax, expr: str, have: str, want: str) -> str:
    """``expr`` of kind ``have`` as kind ``want``."""
    if have == want:
        return expr
    if want == "f":
        return f"({syntax.b2i(expr) if have == 'b' else expr} * {SCALE})"
    if want == "i" and have == "b":
        return syntax.b2i(expr)
    if want == "b" and have == "i":
        return syntax.i2b(expr)
    raise ConfigError(f"the {syntax.language} export cannot convert a {have} value to {want}")


def _exact(
    op: str,
    want: str,
    args: tuple[int, ...],
    kinds: list[str],
    consts: dict[int, float],
    syntax: Syntax,
    what: str,
) -> None:
    """Refuse the float arithmetic fixed point would not give exactly: a product is
    exact only by a whole-number constant, and a quotient never."""
    if want != "f":
        return
    whole = [a for a in args if a in consts and float(consts[a]).is_integer()]
    if op == "/" or (op == "*" and not whole):
        raise ConfigError(
            f"{what}: a float {'division' if op == '/' else 'product'} of the rule; the "
            f"{syntax.language} export's fixed point would round it (check this rule with mrtm)"
        )


def expressions(
    prog: Program, ref: Callable[[str], str], syntax: Syntax, what: str
) -> tuple[list[str], list[str]]:
    """``(expression, kind)`` lists: instruction ``k``'s value, written over the
    temporaries ``t0 .. t{k-1}``; ``ref`` writes an input's name."""
    kinds: list[str] = []
    out: list[str] = []
    consts: dict[int, float] = {}  # float constants, by instruction
    for k, ins in enumerate(prog.instructions):
        op, kind = ins[0], ins[1]
        args = ins[2:]
        if op == "in":
            e = ref(args[0])
            if kind == "f" and e.lstrip("-").isdigit():  # an input the export fixes
                consts[k] = int(e) / SCALE
        elif op == "c":
            if kind == "f":
                consts[k] = float.fromhex(args[0])
                e = str(fixed(consts[k], f"{what}: the constant"))
            elif kind == "b":
                e = syntax.true if args[0] else syntax.false
            else:
                e = str(int(args[0]))
        else:
            a = [f"t{x}" for x in args]
            ak = [kinds[x] for x in args]
            if "f" in ak or op == "/" or kind == "f":
                for x in args:
                    if kinds[x] == "i" and prog.instructions[x][0] != "c":
                        raise ConfigError(
                            f"{what}: an integer of the rule (a time, a place) used as a float; "
                            f"the {syntax.language} export's fixed point could overflow"
                        )
            if op in ("+", "-", "*", "/"):
                want = "f" if op == "/" else kind
                _exact(op, want, args, ak, consts, syntax, what)
                x, y = (conv(syntax, v, h, want) for v, h in zip(a, ak, strict=True))
                if want == "f" and op == "*":  # (by a whole number: exact)
                    e = f"(({x} * {y}) / {SCALE})"
                elif op == "/":
                    e = f"(({x} * {SCALE}) / {y})"
                else:
                    e = f"({x} {op} {y})"
            elif op in ("<", "<=", ">", ">=", "==", "!="):
                want = "f" if "f" in ak else "b" if set(ak) == {"b"} else "i"
                x, y = (conv(syntax, v, h, want) for v, h in zip(a, ak, strict=True))
                e = f"({x} {op} {y})"
            elif op == "neg":
                e = f"(-{a[0]})"
            elif op == "abs":
                e = syntax.ite(f"{a[0]} < 0", f"-{a[0]}", a[0])
            elif op in ("and", "or"):
                joint = syntax.and_ if op == "and" else syntax.or_
                e = (
                    "("
                    + f" {joint} ".join(conv(syntax, v, h, "b") for v, h in zip(a, ak, strict=True))
                    + ")"
                )
            elif op == "not":
                e = syntax.not_(conv(syntax, a[0], ak[0], "b"))
            elif op == "ite":
                x, y = conv(syntax, a[1], ak[1], kind), conv(syntax, a[2], ak[2], kind)
                e = syntax.ite(conv(syntax, a[0], ak[0], "b"), x, y)
            else:
                raise ConfigError(f"{what}: the {syntax.language} export has no form for {op!r}")
        kinds.append(kind)
        out.append(e)
    return out, kinds


def finite_energy(params: Params, language: str) -> None:
    """Refuse spaces whose energies change: without drain, and never below the low
    mark (so nobody recharges), no energy sum is ever made, whose fixed point would
    differ from the float's (0.1 + 0.1 + 0.1 > 0.3 in floats, not in 1/1000)."""
    if params.alpha != 0.0 or params.gamma != 0.0:
        raise ConfigError(f"the {language} export needs a space without drain (alpha = gamma = 0)")
    if params.initial_energy < params.low_energy:
        raise ConfigError(
            f"the {language} export needs initial_energy >= low_energy (robots that recharge "
            "add energies, which fixed point does not round as floats do)"
        )
