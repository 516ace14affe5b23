"""Export to ITF, the Informal Trace Format of Apalache and Quint (ADR-015).

An ITF trace is ``{"#meta": {...}, "vars": [...], "states": [...]}``; each state
is ``{"#meta": {"index": k}, var: value, ...}``.  Values are JSON strings and
booleans, integers as ``{"#bigint": "..."}``, lists (sequences), records (JSON
objects), ``{"#tup": [...]}``, ``{"#set": [...]}`` and ``{"#map": [[k, v], ...]}``.
ITF has no real numbers, so energies and distances are written as decimal
strings (``"40.035"``, Python's shortest round-trip form).

The variables: ``clock`` (int), ``links`` (set of tuples), ``robots`` (a
sequence indexed by robot id of records: energy, carrying, alive, arrived,
silent, schedule: a sequence of receipt records), and ``action``, the action
that led to the state as a Quint-style variant ``{"tag": "Exchange", "value":
{"robot": .., "peer": ..}}`` (``{"tag": "init", "value": {"#tup": []}}`` in state
0), plus ``mbt::actionTaken`` (its name, as Quint's model-based testing writes it).
The state after the violating step has ``"violation": true`` in its ``#meta``.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from typing import Any

from mrtm.model import Action, State, action_to_dict, state_digest, state_to_dict

from .format import Trace, params_to_dict

ITF_DESCRIPTION = "https://apalache-mc.org/docs/adr/015adr-trace.html"
VARS = ["clock", "links", "robots", "action", "mbt::actionTaken"]
MAX_SAFE = 2**53 - 1


def value(x: Any) -> Any:
    """A plain JSON value as an ITF expression (floats as decimal strings)."""
    if isinstance(x, bool | str):
        return x
    if isinstance(x, int):
        return {"#bigint": str(x)}
    if isinstance(x, float):
        return repr(x)
    if isinstance(x, list | tuple):
        return [value(v) for v in x]
    if isinstance(x, dict):
        return {k: value(v) for k, v in x.items()}
    if x is None:
        return {"tag": "None", "value": {"#tup": []}}
    raise TypeError(f"no ITF form for {type(x).__name__}")


def _state(s: State) -> dict[str, Any]:
    d = state_to_dict(s)
    return {
        "clock": value(d["clock"]),
        "links": {"#set": [{"#tup": value(lk)} for lk in d["links"]]},
        "robots": value(d["robots"]),
    }


def _action(a: Action | None) -> tuple[dict[str, Any], str]:
    if a is None:
        return {"tag": "init", "value": {"#tup": []}}, "init"
    d = action_to_dict(a)
    name = d.pop("type")
    if "links" in d:
        d["links"] = {"#set": [{"#tup": value(lk)} for lk in d["links"]]}
    body = {k: (v if k == "links" else value(v)) for k, v in d.items()}
    return {"tag": name, "value": body if body else {"#tup": []}}, name


def to_itf(trace: Trace, states: Sequence[State]) -> dict[str, Any]:
    """The ITF document of ``trace``; ``states`` are its replayed states, initial first."""
    out_states = []
    for k, s in enumerate(states):
        act, name = _action(trace.actions[k - 1] if k else None)
        meta: dict[str, Any] = {"index": k, "digest": state_digest(s)}
        if k and k - 1 == trace.step:
            meta["violation"] = True
        out_states.append({"#meta": meta, **_state(s), "action": act, "mbt::actionTaken": name})
    meta = {
        "format": "ITF",
        "format-description": ITF_DESCRIPTION,
        "source": trace.source,
        "description": (
            f"mrtm {trace.mrtm_version} counterexample: {trace.property} violated by "
            f"{trace.target} ({trace.method}); "
            + (
                "state 0 violates"
                if trace.step < 0
                else f"the state after action {trace.step} (ITF state {trace.step + 1}) violates"
            )
        ),
        "mrtm": {
            "target": trace.target,
            "property": trace.property,
            "step": trace.step,
            "params": params_to_dict(trace.params),
            "reals": "energies and distances are decimal strings (ITF has no reals)",
        },
    }
    if trace.algebra is not None:
        meta["mrtm"]["algebra"] = {"law": trace.algebra["law"], "now": trace.algebra["now"]}
    doc: dict[str, Any] = {"#meta": meta, "vars": list(VARS), "states": out_states}
    if trace.loop is not None:
        # ITF's loop: the index of the state the last one returns to (here: equal up to
        # the time abstraction, timestamps and clock shifted)
        doc["loop"] = trace.loop
        meta["mrtm"]["loop"] = "a lasso: equal up to the time abstraction (explore.abstract_key)"
    return doc


# ----------------------------------------------------------------- validation

_BIGINT = re.compile(r"^-?[0-9]+$")


def itf_problems(doc: Any) -> list[str]:
    """Where ``doc`` departs from the ITF shape (ADR-015); empty when it is an ITF trace."""
    bad: list[str] = []
    if not isinstance(doc, dict):
        return ["$: a trace is an object"]
    extra = set(doc) - {"#meta", "params", "vars", "states", "loop"}
    if extra:
        bad.append(f"$: unexpected keys {sorted(extra)}")
    if "#meta" in doc and not isinstance(doc["#meta"], dict):
        bad.append("$.#meta: not an object")
    names = doc.get("vars")
    if not isinstance(names, list) or not all(isinstance(v, str) for v in names):
        return [*bad, "$.vars: not a list of strings"]
    states = doc.get("states")
    if not isinstance(states, list):
        return [*bad, "$.states: not a list"]
    for k, st in enumerate(states):
        p = f"$.states[{k}]"
        if not isinstance(st, dict):
            bad.append(f"{p}: not an object")
            continue
        keys = set(st) - {"#meta"}
        if keys != set(names):
            bad.append(f"{p}: variables {sorted(keys)} are not vars {sorted(names)}")
        for var in sorted(keys):
            _expr(st[var], f"{p}.{var}", bad)
    loop = doc.get("loop")
    if "loop" in doc and not (
        isinstance(loop, int) and not isinstance(loop, bool) and 0 <= loop < len(states)
    ):
        bad.append("$.loop: not a state index")
    return bad


def _expr(x: Any, p: str, bad: list[str]) -> None:
    if isinstance(x, bool | str):
        return
    if isinstance(x, int):
        if abs(x) > MAX_SAFE:
            bad.append(f"{p}: integer outside the JSON-safe range (use #bigint)")
        return
    if isinstance(x, float):
        bad.append(f"{p}: {x!r} is a real; ITF has none")
        return
    if isinstance(x, list):
        for k, v in enumerate(x):
            _expr(v, f"{p}[{k}]", bad)
        return
    if not isinstance(x, dict):
        bad.append(f"{p}: {type(x).__name__} is not an ITF expression")
        return
    special = [k for k in x if k.startswith("#")]
    if special:
        if len(x) != 1:
            bad.append(f"{p}: {special[0]} must be the only key")
            return
        (k,) = special
        v = x[k]
        if k == "#bigint":
            if not (isinstance(v, str) and _BIGINT.match(v)):
                bad.append(f"{p}: #bigint takes a string of digits")
        elif k in ("#tup", "#set"):
            if not isinstance(v, list):
                bad.append(f"{p}: {k} takes a list")
            else:
                for m, e in enumerate(v):
                    _expr(e, f"{p}.{k}[{m}]", bad)
        elif k == "#map":
            if not isinstance(v, list) or not all(isinstance(e, list) and len(e) == 2 for e in v):
                bad.append(f"{p}: #map takes a list of [key, value] pairs")
            else:
                for m, (a, b) in enumerate(v):
                    _expr(a, f"{p}.#map[{m}][0]", bad)
                    _expr(b, f"{p}.#map[{m}][1]", bad)
        elif k == "#unserializable":
            if not isinstance(v, str):
                bad.append(f"{p}: #unserializable takes a string")
        else:
            bad.append(f"{p}: unknown form {k}")
        return
    for k, v in x.items():
        _expr(v, f"{p}.{k}", bad)
