"""Quint export of a standard space, for ``quint run`` (a random simulator of its own).

As :mod:`mrtm.tools.promela`, the rules are not written again: the programs that
:func:`mrtm.reference_impl.kernels.traced_programs` traces from the model are printed
as Quint ``pure def``s, one per robot (pair), through :mod:`mrtm.tools.printing`.  A
Quint state is the model's, with the concrete clock (a simulator needs no finite
abstraction): every robot's schedule (``I``: task, location, previous location,
timestamp, priority per receipt; ``D``: distances), energies ``E`` and the flags
``C``, ``A``, ``R``, ``S``.  One ``step`` is one iteration: the environment's choices
(``nondet``: who falls silent, which links are up, who arrives, as mrtm's explorers
choose), then the iteration in mrtm's order.  Two more variables make a Quint trace
come back: ``env``, the choice that led to the state, and ``meta``, the space; and
``bad`` holds the safety properties the last iteration broke, with the monitors'
definitions on the same small steps (``inv_<property>`` are the invariants).

Floats are fixed point in units of 1/1000, as in the Promela export.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from mrtm.model import (
    NO_PLACE,
    TRAVEL_TASKS,
    Params,
    Profile,
    TaskType,
)
from mrtm.model.codegen import Program
from mrtm.model.receipt import initial_schedule
from mrtm.reference_impl.kernels import traced_programs

from .printing import (
    SCALE,
    Syntax,
    cases,
    conv,
    expressions,
    finite_energy,
    fixed,
    reader,
    target_kind,
)

QUINT = Syntax(
    "Quint",
    ite=lambda c, a, b: f"(if ({c}) {a} else {b})",
    and_="and",
    or_="or",
    not_=lambda x: f"not({x})",
    true="true",
    false="false",
    b2i=lambda x: f"(if ({x}) 1 else 0)",
    i2b=lambda x: f"({x} != 0)",
)

#: The safety properties the spec checks (invariants ``inv_<name>``).
SAFETY = ("no_double_pick", "owner_authority", "charger_exclusive", "no_death")

_PICK, _IDLE = int(TaskType.GO_TO_PICK), int(TaskType.IDLE)
_RECHARGING, _DEAD = int(TaskType.RECHARGING), int(TaskType.DEAD)


@dataclass(frozen=True)
class QuintSpec:
    source: str
    module: str


def _q(h: int, k: int, n: int) -> int:
    return h * n + k


#: The scalars a traced program reads or writes: the function's argument ``now``, the
#: working record's fields.
_SCALARS = {"now": "now", "threshold": "THRESHOLD", "travelled": "0", "distance": "w.hbd",
            "before": "rb", "after": "ra", "target": "rt"}  # fmt: skip


def _pure_def(name: str, prog: Program, sel: dict[str, int], n: int, what: str) -> str:
    ref = reader(sel, n, "w.", _SCALARS)
    values, kinds = expressions(prog, ref, QUINT, what)
    lines = [f"  pure def {name}(w: W, now: int): W = {{"]
    lines += [f"    val t{k} = {e}" for k, e in enumerate(values)]
    updates: dict[str, list[tuple[str, str]]] = {}
    scalars = []
    for target, idx in prog.stores:
        value = conv(QUINT, f"t{idx}", kinds[idx], target_kind(target))
        r = ref(target)
        if r.startswith("w."):
            arr, at = r[2:].split("[", 1)
            updates.setdefault(arr, []).append((at.rstrip("]"), value))
        else:
            scalars.append(f"{r}: {value}")
    fields = []
    for arr, sets in updates.items():
        chain = f"w.{arr}" + "".join(f".replaceAt({at}, {v})" for at, v in sets)
        fields.append(f"{arr}: {chain}")
    fields += scalars
    lines.append(f"    {{ ...w, {', '.join(fields)} }}" if fields else "    w")
    lines.append("  }")
    return "\n".join(lines)


def quint_spec(
    profile: Profile,
    params: Params,
    distances: Sequence[float],
    max_silent: int = 1,
    name: str = "",
) -> QuintSpec:
    """The Quint spec of ``profile``'s standard space for ``params`` (robot ``i`` at
    ``distances[i]`` from every treasure, 1.0 from chargers and the collection).

    Raises
    ------
    ConfigError
        If the parameters drain energy, or a float is not a multiple of 1/1000.
    UncompilableRule
        If a rule uses a construct the trace cannot follow.
    """
    finite_energy(params, "Quint")
    n = params.n_robots
    name = name or profile.name
    module = "mrtm_" + "".join(c if c.isalnum() else "_" for c in name) + f"_n{n}"
    threshold = -1 if params.expiration is None else params.expiration
    progs = traced_programs(profile, params)
    near = [fixed(float(distances[i]), f"robot {i}'s distance") for i in range(n)]
    pairs = [(a, b) for a in range(n) for b in range(a + 1, n)]
    init = initial_schedule(n)
    I0, D0 = [], []
    for _h in range(n):
        for r in init:
            I0 += [int(r.task), int(r.location), int(r.prev_location), int(r.timestamp),
                   int(r.priority)]  # fmt: skip
            D0.append(fixed(float(r.distance), "an initial distance"))
    E0 = fixed(float(params.initial_energy), "the initial energy")

    def lst(xs: Sequence[object]) -> str:
        return "[" + ", ".join(str(x).lower() if isinstance(x, bool) else str(x) for x in xs) + "]"

    def travelling(task: str) -> str:
        return "(" + " or ".join(f"{task} == {int(t)}" for t in TRAVEL_TASKS) + ")"

    out = [
        f"// mrtm: {name}, {n} robots, {params.n_treasures} treasure(s), {params.n_chargers} "
        f"charger(s), expiration {'off' if params.expiration is None else threshold}, at most "
        f"{max_silent} silent.  Generated from mrtm.model's rules (mrtm export --quint); "
        "do not edit.",
        f"module {module} {{",
        "  type W = { I: List[int], D: List[int], E: List[int], C: List[bool], A: List[bool], "
        "R: List[bool], rb: int, ra: int, rt: int, hbd: int, bad: Set[str] }",
        "  type Env = { silent: int, links: List[bool], arrivals: List[bool] }",
        "  type Meta = { profile: str, robots: int, treasures: int, chargers: int, "
        "threshold: int, distances: List[int], max_silent: int, scale: int }",
        f"  pure val THRESHOLD = {threshold}",
        f"  pure val MAXSIL = {max_silent}",
        "",
        "  var I: List[int]",
        "  var D: List[int]",
        "  var E: List[int]",
        "  var C: List[bool]",
        "  var A: List[bool]",
        "  var R: List[bool]",
        "  var S: List[bool]",
        "  var clock: int",
        "  var env: Env",
        "  var bad: Set[str]",
        "  var meta: Meta",
        "",
    ]
    for fn, sel, prog, what in cases(progs):
        out += [_pure_def(fn, prog, sel, n, what), ""]
    out += _checks(n)
    body = ["  pure def iterate(w0: W, now: int, silent: int, links: List[bool], "
            "arrivals: List[bool]): W = {"]  # fmt: skip
    cur = "w0"
    k = 0

    def bind(expr: str) -> None:
        nonlocal cur, k
        k += 1
        body.append(f"    val w{k} = {expr}")
        cur = f"w{k}"

    if threshold >= 0:
        for h in range(n):
            bind(f"expire_{h}({cur}, now)")
    for i in range(n):
        own = _q(i, i, n) * 5
        bind(f"if (arrivals[{i}] and {cur}.A[{i}] and {travelling(f'{cur}.I[{own}]')}) "
             f"{{ ...{cur}, R: {cur}.R.replaceAt({i}, true) }} else {cur}")  # fmt: skip
        for j in range(n):
            if j != i:
                p = pairs.index((min(i, j), max(i, j)))
                pre = cur
                bind(f"if (links[{p}]) after_exchange({pre}, merge_{i}_{j}({pre}, now), {i}, "
                     f"{j}, now) else {pre}")  # fmt: skip
        bind(f"state_checks(turn_{i}({cur}, now))")
        dist = (f"(if ({cur}.rt == {NO_PLACE}) 0 else if ({cur}.rt >= 0 and {cur}.rt < "
                f"{params.n_treasures}) {near[i]} else {SCALE})")  # fmt: skip
        bind(f"state_checks(heartbeat_{i}({{ ...{cur}, hbd: {dist} }}, now))")
    body.append(f"    {cur}")
    body.append("  }")
    out += body
    nsil = "S.foldl(0, (acc, x) => if (x) acc + 1 else acc)"
    quiet = {k: f"(S[{k}] or silent == {k + 1})" for k in range(n)}
    step = [
        "",
        "  action init = all {",
        f"    I' = {lst(I0)},",
        f"    D' = {lst(D0)},",
        f"    E' = {lst([E0] * n)},",
        f"    C' = {lst([False] * n)},",
        f"    A' = {lst([True] * n)},",
        f"    R' = {lst([False] * n)},",
        f"    S' = {lst([False] * n)},",
        "    clock' = 0,",
        f"    env' = {{ silent: 0, links: {lst([False] * len(pairs))}, arrivals: "
        f"{lst([False] * n)} }},",
        "    bad' = Set(),",
        f'    meta\' = {{ profile: "{name}", robots: {n}, treasures: {params.n_treasures}, '
        f"chargers: {params.n_chargers}, threshold: {threshold}, distances: {lst(near)}, "
        f"max_silent: {max_silent}, scale: {SCALE} }},",
        "  }",
        "",
        "  action step = {",
        f"    nondet silent = 0.to({n}).filter(k => k == 0 or ({nsil} < MAXSIL and "
        "not(S[k - 1]))).oneOf()",
    ]
    for p, (a, b) in enumerate(pairs):
        step.append(f"    nondet l{p} = (if ({quiet[a]} or {quiet[b]}) Set(false) else "
                    "Set(false, true)).oneOf()")  # fmt: skip
    for i in range(n):
        own = _q(i, i, n) * 5
        step.append(f"    nondet a{i} = (if (A[{i}] and {travelling(f'I[{own}]')}) "
                    "Set(false, true) else Set(false)).oneOf()")  # fmt: skip
    links = lst([f"l{p}" for p in range(len(pairs))])
    arrs = lst([f"a{i}" for i in range(n)])
    step += [
        "    val w = iterate({ I: I, D: D, E: E, C: C, A: A, R: R, rb: 0, ra: 0, rt: 0, "
        f"hbd: 0, bad: Set() }}, clock, silent, {links}, {arrs})",
        "    all {",
        "      I' = w.I, D' = w.D, E' = w.E, C' = w.C, A' = w.A, R' = w.R,",
        "      S' = if (silent > 0) S.replaceAt(silent - 1, true) else S,",
        "      clock' = clock + 1,",
        f"      env' = {{ silent: silent, links: {links}, arrivals: {arrs} }},",
        "      bad' = w.bad,",
        "      meta' = meta,",
        "    }",
        "  }",
        "",
    ]
    step += [f'  val inv_{p} = not(bad.contains("{p}"))' for p in SAFETY]
    step.append("}")
    return QuintSpec("\n".join(out + step) + "\n", module)


def _checks(n: int) -> list[str]:
    """The monitors' safety properties as pure defs that add to ``bad``."""

    def flag(cond: str, prop: str, w: str = "post") -> str:
        return f'if ({cond}) {{ ...{w}, bad: {w}.bad.union(Set("{prop}")) }} else {w}'

    own = {k: _q(k, k, n) * 5 for k in range(n)}
    lines = ["  pure def after_exchange(pre: W, post: W, i: int, j: int, now: int): W = {"]
    oi, oj = "((i * " + str(n) + " + i) * 5)", "((j * " + str(n) + " + j) * 5)"
    both = (f"post.I[{oi}] == {_PICK} and post.I[{oj}] == {_PICK} and "
            f"post.I[{oi} + 2] == post.I[{oj} + 2]")  # fmt: skip
    # an exchange that changes nothing is no step of the model: the monitors skip it
    lines.append(
        f"    val w1 = {flag(f'(pre.I != post.I or pre.D != post.D) and {both}', 'no_double_pick')}"
    )

    def authority(k: str, w: str) -> str:
        o = f"(({k} * {n} + {k}) * 5)"
        d = f"({k} * {n} + {k})"
        same = " and ".join(f"post.I[{o} + {f}] == pre.I[{o} + {f}]" for f in range(5))
        same += f" and post.D[{d}] == pre.D[{d}]"
        rivals = (f"Set(i, j).exists(h => 0.to({n - 1}).exists(m => m != {k} and "
                  f"pre.I[(h * {n} + m) * 5] == {_PICK} and pre.I[(h * {n} + m) * 5 + 2] == "
                  f"pre.I[{o} + 2]))")  # fmt: skip
        yielded = (f"pre.I[{o}] == {_PICK} and {rivals} and post.I[{o}] == {_IDLE} and "
                   f"post.I[{o} + 4] == 1 and post.I[{o} + 3] == now")  # fmt: skip
        return flag(f"not(({same}) or ({yielded}))", "owner_authority", w)

    lines.append(f"    val w2 = {authority('i', 'w1')}")
    lines.append(f"    {authority('j', 'w2')}")
    lines.append("  }")
    lines.append("")
    clash = (
        " or ".join(
            f"(w.I[{own[a]}] == {_RECHARGING} and w.I[{own[b]}] == {_RECHARGING} and "
            f"w.I[{own[a] + 1}] == w.I[{own[b] + 1}])"
            for a in range(n)
            for b in range(a + 1, n)
        )
        or "false"
    )
    dead = " or ".join(f"not(w.A[{k}]) or w.I[{own[k]}] == {_DEAD}" for k in range(n))
    lines += [
        "  pure def state_checks(w: W): W = {",
        f"    val w1 = {flag(clash, 'charger_exclusive', 'w')}",
        f"    {flag(dead, 'no_death', 'w1')}",
        "  }",
        "",
    ]
    return lines
