"""Quint's ITF traces of a spec ``mrtm export --quint`` wrote, read back as mrtm traces.

Such a trace carries, in every state, the space it runs in (``meta``) and the
environment's choice that led there (``env``).  The choices are stepped through
mrtm's model with its monitors, each iteration's state is compared with Quint's
(the first field that differs is the error: the two models disagree), and the trace
is cut at the first step that breaks a safety property Quint flagged.
"""

from __future__ import annotations

from typing import Any

from mrtm.model import Env, State, get_profile, profile_names

from .format import Trace, TraceError, decode_trace, trace_document

_VARS = {"I", "D", "E", "C", "A", "R", "S", "clock", "env", "bad", "meta"}


def is_quint_trace(doc: Any) -> bool:
    """An ITF document of an exported spec: its variables are the spec's."""
    return (
        isinstance(doc, dict)
        and isinstance(doc.get("vars"), list)
        and set(v for v in doc["vars"] if isinstance(v, str)) == _VARS
    )


def _int(x: Any, path: str, source: str) -> int:
    if isinstance(x, dict) and set(x) == {"#bigint"} and isinstance(x["#bigint"], str):
        try:
            return int(x["#bigint"])
        except ValueError:
            pass
    if isinstance(x, int) and not isinstance(x, bool):
        return x
    raise TraceError(source, path, "not an integer")


def _list(x: Any, path: str, source: str, n: int | None = None) -> list[Any]:
    if not isinstance(x, list) or (n is not None and len(x) != n):
        raise TraceError(source, path, f"not a list{'' if n is None else f' of {n}'}")
    return x


def _bools(x: Any, path: str, source: str, n: int) -> list[bool]:
    out = _list(x, path, source, n)
    for k, b in enumerate(out):
        if not isinstance(b, bool):
            raise TraceError(source, f"{path}[{k}]", "not a bool")
    return out


def _bounded(meta: Any, key: str, lo: int, hi: int, path: str, source: str) -> int:
    """A field of ``meta``: an integer within what the export writes."""
    value = _int(_field(meta, key, path, source), f"{path}.{key}", source)
    if not lo <= value <= hi:
        raise TraceError(source, f"{path}.{key}", f"{value} is not in {lo}..{hi}")
    return value


def _field(st: Any, key: str, path: str, source: str) -> Any:
    if not isinstance(st, dict) or key not in st:
        raise TraceError(source, path, f"no {key!r}")
    return st[key]


def load_quint_trace(doc: dict[str, Any], source: str = "<data>") -> Trace:
    """The mrtm trace of a Quint ITF trace of an exported spec (see the module).

    Raises
    ------
    TraceError
        If the document is malformed, names a rule that is not built in, holds no
        violation, or its states are not the ones mrtm's model reaches on the same
        choices (the first field that differs is named).
    """
    from mrtm.properties.check import counterexample_from_envs
    from mrtm.properties.iteration import Scenario
    from mrtm.reference_impl.statespace import standard_params, standard_table

    states = _list(doc.get("states"), "$.states", source)
    if not states:
        raise TraceError(source, "$.states", "no states")
    meta = _field(states[0], "meta", "$.states[0]", source)
    mp = "$.states[0].meta"
    name = _field(meta, "profile", mp, source)
    if name not in profile_names():
        raise TraceError(
            source, f"{mp}.profile",
            f"{name!r} is not a built-in profile (a user rule's Quint trace cannot be "
            "re-executed here)",
        )  # fmt: skip
    n = _bounded(meta, "robots", 1, 4, mp, source)
    thr = _bounded(meta, "threshold", -1, 50, mp, source)  # -1: expiry off
    scale = _bounded(meta, "scale", 1, 10**6, mp, source)
    dists = _list(_field(meta, "distances", mp, source), f"{mp}.distances", source, n)
    distances = [_int(d, f"{mp}.distances[{k}]", source) / scale for k, d in enumerate(dists)]
    if any(d <= 0 for d in distances):
        raise TraceError(source, f"{mp}.distances", "a distance is not positive")
    treasures = _bounded(meta, "treasures", 1, 3, mp, source)
    chargers = _bounded(meta, "chargers", 1, 2, mp, source)
    max_silent = _bounded(meta, "max_silent", 0, n, mp, source)
    params = standard_params(n, None if thr < 0 else thr, treasures, chargers)
    pairs = [(a, b) for a in range(n) for b in range(a + 1, n)]
    envs = []
    for k, st in enumerate(states[1:], start=1):
        p = f"$.states[{k}].env"
        env = _field(st, "env", f"$.states[{k}]", source)
        silent = _int(_field(env, "silent", p, source), f"{p}.silent", source)
        links = _bools(_field(env, "links", p, source), f"{p}.links", source, len(pairs))
        arr = _bools(_field(env, "arrivals", p, source), f"{p}.arrivals", source, n)
        if not 0 <= silent <= n:
            raise TraceError(source, f"{p}.silent", f"{silent} is not a robot + 1 or 0")
        envs.append(
            Env(
                tuple(q for q, up in zip(pairs, links, strict=True) if up),
                frozenset(i for i, a in enumerate(arr) if a),
                frozenset() if silent == 0 else frozenset({silent - 1}),
            )
        )
    last = states[-1]
    flagged = _field(last, "bad", f"$.states[{len(states) - 1}]", source)
    members = _list(flagged.get("#set") if isinstance(flagged, dict) else None,
                    f"$.states[{len(states) - 1}].bad.#set", source)  # fmt: skip
    if not members:
        raise TraceError(source, "$.states", "Quint's trace breaks no property (no violation)")
    table = standard_table(distances, n, treasures)
    scenario = Scenario("quint", params, table, max_silent=max_silent)
    profile = get_profile(name)
    note = f"found by Quint, {len(envs)} iterations"
    ce, after = counterexample_from_envs(
        profile, scenario, envs, sorted(str(m) for m in members), "quint", note, name
    )
    for k, s in enumerate(after, start=1):
        _compare(states[k], s, f"$.states[{k}]", source, scale)
    if ce is None:
        raise TraceError(
            source, "$.states",
            f"Quint flags {sorted(members)}, but mrtm's monitors see no violation on the same "
            "choices: the two models disagree",
        )  # fmt: skip
    return decode_trace(trace_document(ce), source)


def _compare(st: Any, s: State, path: str, source: str, scale: int) -> None:
    """Quint's state against mrtm's: the first field that differs is the error."""
    n = len(s.robots)
    got = {
        "I": [
            v
            for rs in s.robots
            for r in rs.schedule
            for v in (int(r.task), r.location, r.prev_location, r.timestamp, r.priority)
        ],
        "D": [round(r.distance * scale) for rs in s.robots for r in rs.schedule],
        "E": [round(rs.energy * scale) for rs in s.robots],
        "C": [rs.carrying for rs in s.robots],
        "A": [rs.alive for rs in s.robots],
        "R": [rs.arrived for rs in s.robots],
        "S": [rs.silent for rs in s.robots],
    }
    for key, want in got.items():
        have = _list(_field(st, key, path, source), f"{path}.{key}", source, len(want))
        for k, (h, w) in enumerate(zip(have, want, strict=True)):
            value = h if isinstance(h, bool) else _int(h, f"{path}.{key}[{k}]", source)
            if value != w:
                raise TraceError(
                    source, f"{path}.{key}[{k}]",
                    f"is {value}, mrtm's model has {w} after the same choices "
                    f"({n} robots): the two models disagree",
                )  # fmt: skip
