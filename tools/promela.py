"""Promela export of a standard state space, for SPIN as an independent oracle.

The model is generated from the rules' one definition: the programs
:mod:`mrtm.reference_impl.kernels` traces from :mod:`mrtm.model.machine` (Check
Expiration, the exchange, drain and Act, the heartbeat) are printed as Promela
statements, one ``inline`` per robot (pair), instead of being compiled to machine
code.  What is written here by hand is the plumbing the compiled explorer
(:mod:`mrtm.reference_impl.statespace`) has around those programs: the environment's
choices (who falls silent, which links are up, who arrives), the order of one
iteration, and the time abstraction of a state.

One SPIN state is one explorer row: each receipt's task, location, previous
location, age code, priority and distance, and per robot its energy, carrying,
alive, arrived and silent flags, as scalars initialised to the initial row (so
that SPIN's initial state is the explorer's).  One iteration is one ``atomic``
sequence: the choices, then a ``d_step`` that decodes the row into ``hidden``
working variables (not part of the state), steps it and encodes it again.  SPIN
stores no state inside an atomic sequence, so its stored states are the explorer's
distinct states, and its transitions the explorer's (state, choice) pairs plus one
(``tests/test_promela.py``).

Floats (distances, energies) are fixed point in units of 1/1000: every constant
must be a multiple of that (the export refuses one that is not), and the standard
spaces have no drain, so no product or sum leaves that grid.  SPIN's state count
equal to the explorer's is what shows that nothing was lost.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from mrtm.model import (
    NO_PLACE,
    NO_TIME,
    TRAVEL_TASKS,
    ConfigError,
    Params,
    Profile,
    TaskType,
    UnknownNameError,
)
from mrtm.model.codegen import Program
from mrtm.model.receipt import initial_schedule
from mrtm.reference_impl.kernels import traced_programs
from mrtm.reference_impl.statespace import FAR  # the clock a saturated row is stepped at

from .printing import (
    Syntax,
    cases,
    conv,
    expressions,
    finite_energy,
    fixed,
    reader,
    target_kind,
)

#: The catalog's safety properties the model asserts, each with the tag its
#: assertions carry (``assert(T != T || ok)``: pan prints the expression, the tag
#: names the property).  The monitors' definitions (properties/monitors.py), on the
#: same small steps: after every exchange, and after every step for the state ones.
SAFETY = {"no_double_pick": 101, "owner_authority": 102, "charger_exclusive": 103, "no_death": 104}

#: The catalog's liveness properties, as LTL formulas over ghost flags the model
#: sets at the end of every iteration (the monitors' per-iteration conditions):
#: ``wait_<i>``, robot ``i`` waited, IDLE under the deadlock condition, through the
#: iteration; ``disagree``, the links stayed one connected graph, no own task changed
#: and some schedule shows another robot's task wrongly.  A violation is a cycle on
#: which the flag holds in every iteration: the lasso ``properties.check`` looks for.
LIVENESS = ("no_permanent_deadlock", "eventual_consistency")

_PICK, _IDLE = int(TaskType.GO_TO_PICK), int(TaskType.IDLE)
_RECHARGING, _DEAD = int(TaskType.RECHARGING), int(TaskType.DEAD)

_FIELDS = ("tk", "lc", "pv", "ag", "pr")  # the integer fields of a receipt, in I's order


@dataclass(frozen=True)
class PromelaModel:
    """The source and what it was made of."""

    source: str
    profile: str
    n: int
    threshold: int | None
    cap: int


def _q(h: int, k: int, n: int) -> int:
    return h * n + k


#: The scalars a traced program reads or writes, as the model's working variables.
_SCALARS = {"now": "wnow", "threshold": "THRESHOLD", "travelled": "0", "distance": "hbd",
            "before": "rb", "after": "ra", "target": "rt"}  # fmt: skip


#: Promela's forms: bools are the integers 0 and 1 already.
PROMELA = Syntax(
    "Promela",
    ite=lambda c, a, b: f"({c} -> {a} : {b})",
    and_="&&",
    or_="||",
    not_=lambda x: f"!{x}",
    true="1",
    false="0",
    b2i=lambda x: x,
    i2b=lambda x: f"({x} != 0)",
)


def _statements(prog: Program, sel: dict[str, int], n: int, what: str) -> list[str]:
    """Promela statements computing ``prog`` into temporaries, then its stores."""
    ref = reader(sel, n, "w", _SCALARS)
    values, kinds = expressions(prog, ref, PROMELA, what)
    out = [f"t{k} = {e};" for k, e in enumerate(values)]
    for target, idx in prog.stores:
        value = conv(PROMELA, f"t{idx}", kinds[idx], target_kind(target))
        out.append(f"{ref(target)} = {value};")
    return out


def _inline(name: str, body: list[str]) -> str:
    body = body or ["skip"]  # a step that changes nothing (SPIN refuses an empty body)
    return f"inline {name}() {{\n" + "\n".join(f"  {s}" for s in body) + "\n}\n"


def promela_model(
    profile: Profile,
    params: Params,
    distances: Sequence[float],
    max_silent: int = 1,
    properties: Sequence[str] = (*SAFETY, *LIVENESS),
) -> PromelaModel:
    """The Promela model of ``profile``'s standard space for ``params`` (robot ``i`` at
    ``distances[i]`` from every treasure, 1.0 from chargers and the collection).

    The liveness properties' ghost flags are state variables only when the model is
    compiled with ``-DLIVENESS`` (``spin -DLIVENESS -a``), which also brings in their
    LTL formulas; otherwise they are ``hidden``, so that the safety search's states
    stay the explorer's rows.

    Raises
    ------
    ConfigError
        If the parameters drain energy (the space is not finite), or a float of the
        rules or the scenario is not a multiple of 1/1000.
    UncompilableRule
        If a rule uses a construct the trace cannot follow.
    """
    known = (*SAFETY, *LIVENESS)
    for name in properties:
        if name not in known:
            raise UnknownNameError("property of the Promela export", name, known)
    live = [p for p in LIVENESS if p in properties]
    finite_energy(params, "Promela")
    n = params.n_robots
    horizon = params.expiration or 0
    cap = horizon + 1
    threshold = -1 if params.expiration is None else params.expiration
    progs = traced_programs(profile, params)
    nn = n * n
    lines: list[str] = [
        f"/* mrtm: {profile.name}, {n} robots, {params.n_treasures} treasure(s), "
        f"{params.n_chargers} charger(s), expiration "
        f"{'off' if params.expiration is None else params.expiration}, at most {max_silent} "
        "silent.  Generated from mrtm.model's rules (python -m mrtm export --promela); "
        "do not edit. */",
        f"#define THRESHOLD {threshold}",
        f"#define CAP {cap}",
        f"#define FAR {FAR}",
        f"#define NO_TIME ({NO_TIME})",
        f"#define MAXSIL {max_silent}",
        "",
        "/* the state: the explorer's row */",
    ]
    init = initial_schedule(n)
    init_age = -1 - min(0 - NO_TIME, cap + 1)
    for h in range(n):
        for k, r in enumerate(init):
            vals = (int(r.task), int(r.location), int(r.prev_location), init_age, int(r.priority))
            if r.timestamp != NO_TIME:
                raise ConfigError("the initial schedule must carry no timestamp")
            for f, v in zip(_FIELDS, vals, strict=True):
                lines.append(f"short {f}_{h}_{k} = {v};")
            lines.append(f"int ds_{h}_{k} = {fixed(float(r.distance), 'an initial distance')};")
    for i in range(n):
        lines.append(f"int en_{i} = {fixed(float(params.initial_energy), 'the initial energy')};")
        lines += [f"bit C_{i} = 0;", f"bit A_{i} = 1;", f"bit R_{i} = 0;", f"bit S_{i} = 0;"]
    temps = max(len(p.instructions) for cases in progs.values() for _, p in cases)
    lines += [
        "",
        "/* working variables of one iteration (d_step only): not part of the state */",
        f"hidden int wI[{nn * 5}];",
        f"hidden int wD[{nn}];",
        f"hidden int wE[{n}];",
        f"hidden byte wC[{n}];",
        f"hidden byte wA[{n}];",
        f"hidden byte wR[{n}];",
        f"hidden int wa[{nn}];",
        f"hidden byte wold[{nn}];",
        f"hidden byte wfirst[{nn}];",
        f"hidden int pI[{nn * 5}];  /* the exchanging pair's schedules before it */",
        f"hidden int pD[{nn}];",
        "hidden byte contested;",
        "hidden int wnow, clk, rb, ra, rt, hbd, p, q, rank;",
        "hidden int " + ", ".join(f"t{k}" for k in range(temps)) + ";",
        "",
    ]
    if live:
        lines += [
            "/* the liveness ghost: state under -DLIVENESS (spin -DLIVENESS -a), else hidden */",
            "#ifdef LIVENESS",
            "#define GHOST",
            "#else",
            "#define GHOST hidden",
            "#endif",
            *(f"GHOST byte wait_{i} = 0;" for i in range(n)),
            "GHOST byte disagree = 0;",
            "GHOST byte ps = 0;  /* the last iteration was stable (window running) */",
            *(f"GHOST byte pl_{a}_{b} = 0;" for a in range(n) for b in range(a + 1, n)),
            f"hidden byte wB[{n}];  /* own receipt not IDLE after some step of this iteration */",
            f"hidden byte wP[{n}];  /* own task after the last step */",
            "hidden byte wT;  /* some own task changed in this iteration */",
            "",
        ]
    for name, sel, prog, what in cases(progs):
        lines.append(_inline(name, _statements(prog, sel, n, what)))

    def travelling(task: str) -> str:
        return " || ".join(f"{task} == {int(t)}" for t in TRAVEL_TASKS)

    # the heartbeat's distance: to the target place (the treasures at distances[i],
    # the chargers and the collection at 1.0, standing still 0), as the explorer's
    near = {i: fixed(float(distances[i]), f"robot {i}'s distance") for i in range(n)}
    far = fixed(1.0, "a distance")
    lines.append(_decode(n))
    lines.append(_encode(n, nn))
    # several d_steps (SPIN bounds the length of one); no choice comes between them,
    # so the working variables they pass on are always those of this very pass
    # the environment's choice, printed when SPIN replays a trail (pan prints nothing):
    # spin_counterexample reads it back, one line per iteration
    shown = ["ns", *(f"l_{a}_{b}" for a in range(n) for b in range(a + 1, n))]
    shown += [f"arr_{i}" for i in range(n)]
    fmt = " ".join("%d" for _ in shown)
    first = [f'printf("MRTM_ENV {fmt}\\n", {", ".join(shown)});', "decode();"]
    first += [f"expire_{h}();" for h in range(n)] if threshold >= 0 else []
    if live:
        first += [f"wB[{k}] = 0; wP[{k}] = wI[{_own(k, n)}];" for k in range(n)] + ["wT = 0;"]
    blocks = [first]
    after = _ghost_step(n) if live else []
    for i in range(n):
        own = f"wI[{_q(i, i, n) * 5}]"  # its own task after the earlier robots' turns
        arrive = (
            f"if :: arr_{i} && wA[{i}] && ({travelling(own)}) -> wR[{i}] = 1 :: else -> skip fi;"
        )
        blocks[-1] += [arrive, *after]
        for j in range(n):
            if j != i:
                a, b = min(i, j), max(i, j)
                exchange = [*_save_pair(i, j, n, properties), f"merge_{i}_{j}();"]
                exchange += _after_exchange(i, j, n, properties)
                blocks.append([f"if :: l_{a}_{b} -> {' '.join(exchange)} :: else -> skip fi;"])
                blocks[-1] += [*_state_checks(n, properties), *after]
        blocks.append([
            f"turn_{i}();",
            *_state_checks(n, properties),
            *after,
            f"if :: rt == {NO_PLACE} -> hbd = 0 :: rt >= 0 && rt < {params.n_treasures} -> "
            f"hbd = {near[i]} :: else -> hbd = {far} fi;",
            f"heartbeat_{i}();",
            *_state_checks(n, properties),
            *after,
        ])  # fmt: skip
        blocks.append([])
    stamp = " ".join(f"if :: ns == {k + 1} -> S_{k} = 1 :: else -> skip fi;" for k in range(n))
    if live:
        blocks[-1] += _ghost_flags(params, n)
    blocks[-1] += [
        "encode();",
        *(f"arr_{i} = 0;" for i in range(n)),
        *(f"l_{a}_{b} = 0;" for a in range(n) for b in range(a + 1, n)),
        f"if :: ns > 0 -> {stamp} :: else -> skip fi;",
        "ns = 0",
    ]
    body = []
    for block in blocks:
        if block:
            body += ["d_step {", *(f"  {x}" for x in block), "};"]
    choose = []
    nsil = " + ".join(f"S_{k}" for k in range(n))
    opts = " ".join(f":: ({nsil}) < MAXSIL && !S_{k} -> ns = {k + 1}" for k in range(n))
    choose.append(f"if {opts} :: true -> ns = 0 fi;")
    for a in range(n):
        for b in range(a + 1, n):
            quiet = f"S_{a} || S_{b} || ns == {a + 1} || ns == {b + 1}"
            choose.append(f"if :: !({quiet}) -> l_{a}_{b} = 1 :: true -> l_{a}_{b} = 0 fi;")
    for i in range(n):
        trav = travelling(f"tk_{i}_{i}")  # Check Expiration never changes an own receipt
        choose.append(f"if :: A_{i} && ({trav}) -> arr_{i} = 1 :: true -> arr_{i} = 0 fi;")
    locals_ = ["byte ns = 0;"] + [f"bit arr_{i} = 0;" for i in range(n)]
    locals_ += [f"bit l_{a}_{b} = 0;" for a in range(n) for b in range(a + 1, n)]
    lines += [
        "active proctype world() {",
        *(f"  {s}" for s in locals_),
        "  do",
        "  :: atomic {",
        *(f"       {s}" for s in choose),
        *(f"       {s}" for s in body),
        "     }",
        "  od",
        "}",
    ]
    if live:
        lines += ["", "#ifdef LIVENESS", *_formulas(live, n), "#endif"]
    src = "\n".join(lines) + "\n"
    return PromelaModel(src, profile.name, n, params.expiration, cap)


def _assert(name: str, ok: str) -> str:
    tag = SAFETY[name]
    return f"assert({tag} != {tag} || ({ok}));"


def _own(k: int, n: int) -> int:
    return _q(k, k, n) * 5


def _save_pair(i: int, j: int, n: int, properties: Sequence[str]) -> list[str]:
    if "owner_authority" not in properties and "no_double_pick" not in properties:
        return []
    out = []
    for h in (i, j):
        for k in range(n):
            q = _q(h, k, n)
            out += [f"pI[{q * 5 + f}] = wI[{q * 5 + f}];" for f in range(5)]
            out.append(f"pD[{q}] = wD[{q}];")
    return out


def _after_exchange(i: int, j: int, n: int, properties: Sequence[str]) -> list[str]:
    """The step checks after Exchange(i, j): the monitors' no_double_pick (the two own
    receipts are not both GO_TO_PICK on the same treasure) and owner_authority (an
    own receipt changes here only by yielding a contested pick to a fresh IDLE one)."""
    out = []
    oi, oj = _own(i, n), _own(j, n)
    if "no_double_pick" in properties:
        # an exchange that changes nothing is no step of the model (IterationModel.steps
        # drops it), so the monitors do not check after it
        same = " && ".join(
            f"wI[{q * 5 + f}] == pI[{q * 5 + f}]" for h in (i, j) for k in range(n)
            for q in [_q(h, k, n)] for f in range(5)
        ) + "".join(f" && wD[{_q(h, k, n)}] == pD[{_q(h, k, n)}]" for h in (i, j)
                    for k in range(n))  # fmt: skip
        both = f"wI[{oi}] == {_PICK} && wI[{oj}] == {_PICK} && wI[{oi + 2}] == wI[{oj + 2}]"
        out.append(_assert("no_double_pick", f"({same}) || !({both})"))
    if "owner_authority" in properties:
        for k in (i, j):
            o = _own(k, n)
            same = " && ".join(f"wI[{o + f}] == pI[{o + f}]" for f in range(5))
            same += f" && wD[{_q(k, k, n)}] == pD[{_q(k, k, n)}]"
            rivals = [
                f"(pI[{_q(h, m, n) * 5}] == {_PICK} && pI[{_q(h, m, n) * 5 + 2}] == pI[{o + 2}])"
                for h in (i, j)
                for m in range(n)
                if m != k
            ]
            out.append(f"contested = ({' || '.join(rivals) or '0'});")
            yielded = (
                f"pI[{o}] == {_PICK} && contested && wI[{o}] == {_IDLE} && wI[{o + 4}] == 1 "
                f"&& wI[{o + 3}] == wnow"
            )
            out.append(_assert("owner_authority", f"({same}) || ({yielded})"))
    return out


def _state_checks(n: int, properties: Sequence[str]) -> list[str]:
    """The monitors' state properties on the own receipts: at most one robot
    RECHARGING at each charger, and no robot dead."""
    out = []
    if "charger_exclusive" in properties:
        for a in range(n):
            for b in range(a + 1, n):
                oa, ob = _own(a, n), _own(b, n)
                clash = f"wI[{oa}] == {_RECHARGING} && wI[{ob}] == {_RECHARGING} && " \
                    f"wI[{oa + 1}] == wI[{ob + 1}]"  # fmt: skip
                out.append(_assert("charger_exclusive", f"!({clash})"))
    if "no_death" in properties:
        for k in range(n):
            out.append(_assert("no_death", f"wA[{k}] && wI[{_own(k, n)}] != {_DEAD}"))
    return out


def _ghost_step(n: int) -> list[str]:
    """The monitors' per-step bookkeeping (``Ghost.busy``, ``task_changed``), after a
    step that can change an own receipt.  A step that changes nothing (one
    ``IterationModel.steps`` drops) leaves both as they were, so it may be counted."""
    return [
        f"wB[{k}] = (wB[{k}] || wI[{_own(k, n)}] != {_IDLE}); "
        f"wT = (wT || wI[{_own(k, n)}] != wP[{k}]); wP[{k}] = wI[{_own(k, n)}];"
        for k in range(n)
    ]


def _ghost_flags(params: Params, n: int) -> list[str]:
    """The liveness flags at the iteration's end, with the monitors' definitions
    (``Monitor._end_iteration``): ``wait_i`` is ``idle_wait[i] >= 1``, ``disagree``
    a stable window of at least 2 iterations on the same links (``window >= 2``:
    :func:`mrtm.properties.explore.stably_disagreeing`) while ``monitors.agree``
    fails."""
    low = fixed(float(params.low_energy), "the low-energy mark")
    out = []
    for i in range(n):
        o = _own(i, n)
        # the deadlock condition: some treasure no other alive, talking robot picks
        orphaned = " || ".join(
            "(" + " && ".join(
                f"!(wA[{k}] && !S_{k} && ns != {k + 1} && wI[{_own(k, n)}] == {_PICK} && "
                f"wI[{_own(k, n) + 2}] == {t})"
                for k in range(n) if k != i
            ) + ")" if n > 1 else "1"
            for t in range(params.n_treasures)
        )  # fmt: skip
        out.append(
            f"wait_{i} = (wA[{i}] && wI[{o}] == {_IDLE} && wE[{i}] >= {low} && !wB[{i}] && "
            f"({orphaned}));"
        )
    wrong = " || ".join(
        f"wI[{_q(h, m, n) * 5}] != wI[{_own(m, n)}]" for h in range(n) for m in range(n) if h != m
    ) or "0"
    # window >= 2: stable in this iteration and the last, on the same links (a cycle
    # of such iterations keeps one link graph, so the bounded monitor fires on it)
    pairs = [(a, b) for a in range(n) for b in range(a + 1, n)]
    same = " && ".join(f"l_{a}_{b} == pl_{a}_{b}" for a, b in pairs) or "1"
    out.append(f"t0 = ({_connected(n)} && !wT);")  # stable (t0: a free temporary here)
    out.append(f"disagree = (t0 && ps && {same} && ({wrong}));")
    out.append("ps = t0;")
    out += [f"pl_{a}_{b} = l_{a}_{b};" for a, b in pairs]
    return out


def _connected(n: int) -> str:
    """The links (``l_a_b``, none touching a silent robot) connect all ``n`` robots:
    every set of robots with robot 0 but not all of them has a link leaving it."""
    cuts = []
    for mask in range(1 << (n - 1)):
        side = {0} | {k + 1 for k in range(n - 1) if mask >> k & 1}
        if len(side) == n:
            continue
        cross = [f"l_{a}_{b}" for a in range(n) for b in range(a + 1, n) if (a in side) != (b in side)]
        cuts.append("(" + " || ".join(cross) + ")")
    return "(" + (" && ".join(cuts) or "1") + ")"


def _formulas(live: Sequence[str], n: int) -> list[str]:
    """The LTL formulas: each flag is false again and again (``[]<> !flag``)."""
    out = []
    if "no_permanent_deadlock" in live:
        each = " && ".join(f"([] (<> (!wait_{i})))" for i in range(n))
        out.append(f"ltl no_permanent_deadlock {{ {each} }}")
    if "eventual_consistency" in live:
        out.append("ltl eventual_consistency { [] (<> (!disagree)) }")
    return out


def _decode(n: int) -> str:
    """The row into the working variables, at the clock the explorer steps it at."""
    body = ["wnow = FAR;"]
    for h in range(n):
        for k in range(n):
            body.append(
                f"if :: ag_{h}_{k} < 0 && -1 - ag_{h}_{k} <= CAP -> wnow = -1 - ag_{h}_{k} "
                "+ NO_TIME :: else -> skip fi;"
            )
    for h in range(n):
        for k in range(n):
            q = _q(h, k, n)
            body += [
                f"wI[{q * 5}] = tk_{h}_{k}; wI[{q * 5 + 1}] = lc_{h}_{k}; "
                f"wI[{q * 5 + 2}] = pv_{h}_{k}; wI[{q * 5 + 4}] = pr_{h}_{k};",
                f"wI[{q * 5 + 3}] = (ag_{h}_{k} < 0 -> NO_TIME : wnow - ag_{h}_{k}); "
                f"wD[{q}] = ds_{h}_{k};",
            ]
    for i in range(n):
        body.append(f"wE[{i}] = en_{i}; wC[{i}] = C_{i}; wA[{i}] = A_{i}; wR[{i}] = R_{i};")
    return _inline("decode", body)


def _encode(n: int, nn: int) -> str:
    """The working variables back into the row, at the next clock: ages up to the
    cap exact, older ones ranked, the initial timestamp's age capped."""
    body = [
        "clk = wnow + 1;",
        "q = 0;",
        f"do :: q < {nn} -> wold[q] = (wI[q * 5 + 3] != NO_TIME && clk - wI[q * 5 + 3] > CAP);"
        " wa[q] = clk - wI[q * 5 + 3]; q++ :: else -> break od;",
        "q = 0;",
        f"do :: q < {nn} -> wfirst[q] = wold[q]; p = 0;",
        "   do :: p < q -> if :: wold[p] && wa[p] == wa[q] -> wfirst[q] = 0 :: else -> skip fi;"
        " p++ :: else -> break od;",
        "   q++ :: else -> break od;",
    ]
    for h in range(n):
        for k in range(n):
            q = _q(h, k, n)
            body += [
                f"tk_{h}_{k} = wI[{q * 5}]; lc_{h}_{k} = wI[{q * 5 + 1}]; "
                f"pv_{h}_{k} = wI[{q * 5 + 2}]; pr_{h}_{k} = wI[{q * 5 + 4}]; "
                f"ds_{h}_{k} = wD[{q}];",
                f"if :: wI[{q * 5 + 3}] == NO_TIME -> ag_{h}_{k} = -1 - (clk - NO_TIME < CAP + 1"
                f" -> clk - NO_TIME : CAP + 1)",
                f"   :: else -> if :: wold[{q}] -> rank = 0; p = 0;",
                f"        do :: p < {nn} -> if :: wfirst[p] && wa[p] < wa[{q}] -> rank++ "
                ":: else -> skip fi; p++ :: else -> break od;",
                f"        ag_{h}_{k} = CAP + 1 + rank",
                f"      :: else -> ag_{h}_{k} = wa[{q}] fi",
                "fi;",
            ]
    for i in range(n):
        body.append(f"en_{i} = wE[{i}]; C_{i} = wC[{i}]; A_{i} = wA[{i}]; R_{i} = wR[{i}];")
    return _inline("encode", body)


@dataclass(frozen=True)
class SpinResult:
    """What SPIN's exhaustive safety search reported (``pan``'s own figures)."""

    states: int  # states, stored
    transitions: int  # stored + matched
    depth: int  # depth reached (SPIN searches depth first)
    errors: int  # assertion violations, all of them (pan -c0 searches on past each)
    violated: tuple[str, ...]  # the safety properties whose assertions failed
    seconds: float  # pan's elapsed time (the search, not the C compile)
    memory_mb: float  # pan's total actual memory usage
    output: str


class SpinError(ConfigError):
    """SPIN or the C compiler is missing or failed (the message says which)."""


def spin_tools() -> str | None:
    """Why SPIN cannot run here (``None``: ``spin`` and ``gcc`` are on the PATH)."""
    import shutil

    missing = [t for t in ("spin", "gcc") if shutil.which(t) is None]
    if missing:
        return f"{' and '.join(missing)} not found (Debian: apt-get install spin gcc)"
    return None


_PAN_FIGURES = {
    "states": r"(\d+) states, stored",
    "transitions": r"(\d+) transitions \(= stored\+matched\)",
    "depth": r"depth reached (\d+)",
    "errors": r"errors: (\d+)",
    "seconds": r"pan: elapsed time ([0-9.e+]+) seconds",
    "memory_mb": r"([0-9.]+)\s+total actual memory usage",
}


def run_spin(
    model: PromelaModel, workdir: str, max_depth: int = 4_000_000, optimize: bool = True
) -> SpinResult:
    """SPIN's exhaustive search of ``model`` (``spin -a``, ``gcc -O2``, ``pan``), run in
    ``workdir``.  Budgets are counts: ``max_depth`` is pan's ``-m`` (a search that
    needs more is an error, never a partial count).  ``optimize=False`` compiles pan
    without optimisation: 5x quicker to build (0.8 s against 4 s), for small spaces.

    Raises
    ------
    SpinError
        If spin or gcc is missing, a step fails, or the search was truncated.
    """
    _build(model, workdir, optimize, liveness=False)
    out = _run(["./pan", f"-m{max_depth}", "-w24", "-c0"], workdir)
    if "max search depth too small" in out:
        raise SpinError(f"SPIN's search went deeper than {max_depth} steps: raise the depth")
    got: dict[str, float] = {}
    for name, pattern in _PAN_FIGURES.items():
        m = re.search(pattern, out)
        if m is None:
            raise SpinError(f"pan's output has no {name!r} figure")
        got[name] = float(m.group(1))
    tags = {int(t) for t in re.findall(r"assertion violated \(\((\d+)!=\1\)\|\|", out)}
    violated = tuple(name for name, tag in SAFETY.items() if tag in tags)
    return SpinResult(
        int(got["states"]), int(got["transitions"]), int(got["depth"]), int(got["errors"]),
        violated, got["seconds"], got["memory_mb"], out,
    )  # fmt: skip


@dataclass(frozen=True)
class SpinLiveness:
    """What SPIN's acceptance-cycle searches (``pan -a``, one per LTL formula) found."""

    violated: tuple[str, ...]  # the liveness properties with an acceptance cycle
    states: dict[str, int]  # per property: the states of its product with the claim
    seconds: float  # pan's elapsed time, all the searches
    output: str


def _build(model: PromelaModel, workdir: str, optimize: bool, liveness: bool) -> None:
    from pathlib import Path

    why = spin_tools()
    if why is not None:
        raise SpinError(why)
    Path(workdir, "model.pml").write_text(model.source)
    _run(["spin", *(["-DLIVENESS"] if liveness else []), "-a", "model.pml"], workdir)
    opt = "-O2" if optimize else "-O0"
    _run(["gcc", opt, *([] if liveness else ["-DSAFETY"]), "-DNOREDUCE", "-o", "pan", "pan.c"],
         workdir)  # fmt: skip


def run_spin_liveness(
    model: PromelaModel,
    workdir: str,
    properties: Sequence[str] = LIVENESS,
    max_depth: int = 4_000_000,
    optimize: bool = True,
) -> SpinLiveness:
    """SPIN's search for acceptance cycles of each liveness property's LTL formula
    (``spin -DLIVENESS -a``, ``pan -a -A -N <property>``: assertions are ignored, they
    are the safety search's), without fairness: the model is one process whose every
    iteration lets each robot act, as mrtm's explorer's do.

    Raises
    ------
    SpinError
        If a tool fails, the search was truncated, or the model has no formula for
        one of ``properties``.
    """
    for name in properties:
        if f"ltl {name} " not in model.source:
            raise SpinError(f"the model has no LTL formula for {name}")
    _build(model, workdir, optimize, liveness=True)
    violated, states, seconds, outs = [], {}, 0.0, []
    for name in properties:
        out = _run(["./pan", "-a", "-A", "-N", name, f"-m{max_depth}", "-w24"], workdir)
        if "max search depth too small" in out:
            raise SpinError(f"SPIN's search went deeper than {max_depth} steps: raise the depth")
        m = re.search(_PAN_FIGURES["states"], out)
        t = re.search(_PAN_FIGURES["seconds"], out)
        if m is None or t is None:
            raise SpinError("pan's output has no 'states' or no 'seconds' figure")
        states[name] = int(m.group(1))
        seconds += float(t.group(1))
        if "acceptance cycle" in out:
            violated.append(name)
        outs.append(out)
    return SpinLiveness(tuple(violated), states, seconds, "\n".join(outs))


def _run(cmd: list[str], workdir: str) -> str:
    import subprocess

    r = subprocess.run(cmd, cwd=workdir, capture_output=True, text=True, check=False)
    out = r.stdout + r.stderr
    if r.returncode != 0:
        last = (out.strip().splitlines() or ["(no output)"])[-1]
        raise SpinError(f"{cmd[0]} failed (exit {r.returncode}): {last}")
    return out


def spin_counterexample(  # type: ignore[no-untyped-def]
    profile: Profile,
    params: Params,
    distances: Sequence[float],
    prop: str,
    workdir: str,
    max_silent: int = 1,
    label: str = "",
    max_depth: int = 4_000_000,
    optimize: bool = True,
):
    """SPIN's counterexample to property ``prop``, replayed by ``spin -t`` and turned
    into an mrtm counterexample: the environment choices SPIN made, run through
    mrtm's model.  ``None``: SPIN finds no violation.

    A safety property: pan's shortest path to a failed assertion (its iterative
    shortening of the depth-first search), cut at the first step the monitors flag.
    A liveness property: pan's acceptance cycle, the iterations before SPIN's
    ``START OF CYCLE`` and the cycle, repeated until the bounded monitor fires (a
    lasso: ``loop`` marks the cycle).

    Raises
    ------
    SpinError
        If a tool fails, or mrtm's model does not see what SPIN found on the same
        choices (the two disagree: a bug in one of them).
    """
    from mrtm.properties.check import counterexample_from_envs, lasso_from_envs
    from mrtm.properties.iteration import Scenario
    from mrtm.reference_impl.statespace import standard_table

    live = prop in LIVENESS
    model = promela_model(profile, params, distances, max_silent, (prop,))
    _build(model, workdir, optimize, liveness=live)
    if live:
        out = _run(["./pan", "-a", "-A", f"-m{max_depth}", "-w24"], workdir)
        if "acceptance cycle" not in out:
            return None
    else:
        # (pan's breadth-first search refuses hidden variables: depth first, with -i,
        # which searches again for shorter paths to the error until none is left)
        out = _run(["./pan", "-c1", "-i", f"-m{max_depth}", "-w24"], workdir)
        if "assertion violated" not in out:
            return None
    replay = _run(["spin", *(["-DLIVENESS"] if live else []), "-t", "-T", "model.pml"], workdir)
    envs, cycle_at = _trail_envs(replay, params.n_robots)
    table = standard_table(distances, params.n_robots, params.n_treasures)
    scenario = Scenario("spin", params, table, max_silent=max_silent)
    if live:
        if cycle_at is None:
            raise SpinError("SPIN's trail of an acceptance cycle marks no cycle")
        note = f"found by SPIN: {cycle_at} iterations, then a cycle of {len(envs) - cycle_at}"
        lasso = lasso_from_envs(
            profile, scenario, envs[:cycle_at], envs[cycle_at:], prop, "spin", note, label
        )
        if lasso is not None:
            return lasso
        what = "a cycle on which the bounded monitor fires"
    else:
        note = f"found by SPIN, {len(envs)} iterations"
        ce, _ = counterexample_from_envs(profile, scenario, envs, [prop], "spin", note, label)
        if ce is not None:
            return ce
        what = "a violation"
    raise SpinError(
        f"SPIN found a violation of {prop} in {len(envs)} iterations that mrtm does not see "
        f"as {what} on the same choices: the two models disagree (please report it)"
    )


def _trail_envs(replay: str, n: int) -> tuple[list[Any], int | None]:
    """The environment choices ``spin -t`` printed, one per iteration, and how many
    came before SPIN's ``START OF CYCLE`` mark (``None``: no mark)."""
    from mrtm.model import Env

    pairs = [(a, b) for a in range(n) for b in range(a + 1, n)]
    envs: list[Any] = []
    cycle_at = None
    for line in replay.splitlines():
        if "START OF CYCLE" in line:
            cycle_at = len(envs)
        if not line.strip().startswith("MRTM_ENV"):
            continue
        vals = [int(x) for x in line.split()[1:]]
        ns, links, arr = vals[0], vals[1 : 1 + len(pairs)], vals[1 + len(pairs) :]
        envs.append(
            Env(
                tuple(p for p, up in zip(pairs, links, strict=True) if up),
                frozenset(i for i, a in enumerate(arr) if a),
                frozenset() if ns == 0 else frozenset({ns - 1}),
            )
        )
    return envs, cycle_at
