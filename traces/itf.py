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

import json
import math
import re
from collections.abc import Sequence
from dataclasses import replace
from typing import Any

from mrtm import __version__
from mrtm.model import (
    Action,
    DecodeError,
    Model,
    MrtmError,
    Params,
    State,
    action_from_dict,
    action_to_dict,
    get_profile,
    profile_names,
    state_digest,
    state_from_dict,
    state_to_dict,
)

from .format import (
    FORMAT,
    FORMAT_VERSION,
    Trace,
    TraceError,
    _short,
    decode_trace,
    digests_of,
    params_to_dict,
    trace_document,
    verify_digests,
)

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
    header = trace_document(trace)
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
        # the mrtm trace's header, plain JSON (ITF leaves #meta free): with the states,
        # all an import needs to give back the same trace
        "mrtm": {
            "target": trace.target,
            "property": trace.property,
            "step": trace.step,
            "params": params_to_dict(trace.params),
            "reals": "energies and distances are decimal strings (ITF has no reals)",
            **{k: header[k] for k in ("format_version", "mrtm_version", "seed", "violation")},
        },
    }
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


# ------------------------------------------------------------------- import

#: The fields whose values are reals (ITF writes them as decimal strings).
REAL_KEYS = frozenset({"energy", "distance"})
_DECIMAL = re.compile(r"^-?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][-+]?[0-9]+)?$")
#: The variables an imported trace needs (``mbt::actionTaken`` is optional).
NEEDED = ("clock", "links", "robots", "action")


def is_itf(doc: Any) -> bool:
    """Whether a parsed JSON document is an ITF trace rather than an mrtm trace."""
    return isinstance(doc, dict) and "states" in doc and "vars" in doc and "format" not in doc


def plain(x: Any, path: str, source: str, key: str | None = None) -> Any:
    """An ITF expression as the plain JSON of mrtm's trace format: ``#bigint`` an
    integer, ``#tup`` and ``#set`` lists (a set sorted), the variant ``None`` null,
    the decimal string of a real (a field of :data:`REAL_KEYS`) its float."""
    if isinstance(x, bool):
        return x
    if isinstance(x, str):
        if key not in REAL_KEYS:
            return x
        if not _DECIMAL.match(x):
            raise TraceError(source, path, f"{_short(x)} is not a decimal number")
        value = float(x)
        if not math.isfinite(value):
            raise TraceError(source, path, f"{_short(x)} is out of the range of a float")
        return value
    if isinstance(x, int):
        return float(x) if key in REAL_KEYS else x
    if isinstance(x, list):
        return [plain(v, f"{path}[{k}]", source, key) for k, v in enumerate(x)]
    if not isinstance(x, dict):
        raise TraceError(source, path, f"{type(x).__name__} is not an ITF expression")
    if "#bigint" in x:
        digits = x["#bigint"]
        if len(digits) > 40:  # beyond any integer or float of a trace (and int()'s limit)
            raise TraceError(source, path, f"#bigint of {len(digits)} digits is out of range")
        n = int(digits)
        return float(n) if key in REAL_KEYS else n
    if "#tup" in x:
        return plain(x["#tup"], f"{path}.#tup", source, key)
    if "#set" in x:
        items = plain(x["#set"], f"{path}.#set", source, key)
        try:  # by value, as the model orders its sets ([0, 2] before [0, 10])
            return sorted(items)
        except TypeError:  # mixed kinds: no model set is, the comparison will say where
            return sorted(items, key=lambda v: json.dumps(v, sort_keys=True))
    if "#map" in x or "#unserializable" in x:
        raise TraceError(source, path, f"{next(iter(x))} has no counterpart in an mrtm trace")
    if set(x) == {"tag", "value"} and x["tag"] == "None" and x["value"] == {"#tup": []}:
        return None
    return {k: plain(v, f"{path}.{k}", source, k) for k, v in x.items()}


def _read_action(x: Any, path: str, source: str) -> tuple[str, dict[str, Any]]:
    """The name and fields of an ITF action variant ``{"tag": name, "value": record}``."""
    if not (isinstance(x, dict) and set(x) == {"tag", "value"} and isinstance(x["tag"], str)):
        raise TraceError(source, path, 'an action is a variant {"tag": name, "value": record}')
    body = x["value"]
    if body == {"#tup": []}:
        return x["tag"], {}
    if not isinstance(body, dict) or any(k.startswith("#") for k in body):
        raise TraceError(source, f"{path}.value", "an action's value is a record of its fields")
    fields_ = plain(body, f"{path}.value", source)
    if "type" in fields_:
        raise TraceError(
            source, f"{path}.value.type", "unexpected field (the tag names the action)"
        )
    return x["tag"], fields_


def _read_state(st: dict[str, Any], path: str, source: str) -> dict[str, Any]:
    return {v: plain(st[v], f"{path}.{v}", source) for v in ("clock", "links", "robots")}


def itf_document(doc: Any, source: str = "<data>") -> tuple[dict[str, Any], list[dict[str, Any]]]:
    """The mrtm trace document an ITF trace stands for, and its states as plain JSON.

    The header (target, parameters, seed, the violation) is the ``mrtm`` record of
    the trace's ``#meta``, as :func:`to_itf` writes it; the initial state and the
    actions come from the ITF states.  Digests are taken from the states' ``#meta``
    where every state has one, else left for :func:`load_itf` to compute.
    """
    bad = itf_problems(doc)
    if bad:
        path, _, message = bad[0].partition(": ")
        raise TraceError(source, path, message)
    missing = [v for v in NEEDED if v not in doc["vars"]]
    if missing:
        raise TraceError(
            source, "$.vars", f"no variable {missing[0]!r}: an mrtm trace needs {list(NEEDED)}"
        )
    states = doc["states"]
    if not states:
        raise TraceError(source, "$.states", "no states (the initial state is state 0)")
    mrtm = doc.get("#meta", {}).get("mrtm")  # (itf_problems: #meta is an object)
    if not isinstance(mrtm, dict):
        raise TraceError(
            source, "$.#meta.mrtm",
            "no mrtm header (target, params, violation): not a trace `mrtm trace export` wrote",
        )  # fmt: skip
    for key in ("target", "params", "violation"):
        if key not in mrtm:
            raise TraceError(
                source, f"$.#meta.mrtm.{key}",
                "missing (an older export? export the trace again with this mrtm)",
            )  # fmt: skip
    plain_states, actions = [], []
    for k, st in enumerate(states):
        p = f"$.states[{k}]"
        plain_states.append(_read_state(st, p, source))
        tag, body = _read_action(st["action"], f"{p}.action", source)
        taken = st.get("mbt::actionTaken", tag)
        if taken != tag:
            raise TraceError(
                source, f'{p}["mbt::actionTaken"]', f"{_short(repr(taken))} but the action is {tag}"
            )
        if k == 0:
            if tag != "init":
                raise TraceError(
                    source, f"{p}.action.tag", f"state 0 is reached by init, not {tag}"
                )
            continue
        actions.append({"type": tag, **body})
    metas = [st.get("#meta", {}) for st in states]
    for k, m in enumerate(metas):
        if not isinstance(m, dict):
            raise TraceError(source, f"$.states[{k}].#meta", "not an object")
    digests = [m.get("digest") for m in metas]
    violation = mrtm["violation"]
    flagged = [k for k, m in enumerate(metas) if m.get("violation") is True]
    step = violation.get("step") if isinstance(violation, dict) else None
    if flagged and isinstance(step, int) and flagged != [step + 1]:
        raise TraceError(
            source, f"$.states[{flagged[0]}].#meta.violation",
            f"flags state {flagged[0]} but the violation is after action {step} (state {step + 1})",
        )  # fmt: skip
    loop = doc.get("loop")
    if loop is not None and isinstance(violation, dict) and violation.get("loop") != loop:
        raise TraceError(
            source, "$.loop", f"loop {loop} but the header's is {violation.get('loop')}"
        )
    out: dict[str, Any] = {
        "format": FORMAT,
        "format_version": mrtm.get("format_version", FORMAT_VERSION),
        "mrtm_version": mrtm.get("mrtm_version", __version__),
        "target": mrtm["target"],
        "params": mrtm["params"],
        "seed": mrtm.get("seed"),
        "violation": violation,
        "initial": plain_states[0],
        "actions": actions,
    }
    if all(isinstance(d, str) for d in digests):
        out["initial_digest"] = digests[0]
        out["digests"] = digests[1:]
    return out, plain_states


def load_itf(doc: Any, source: str = "<data>", verify: bool = True) -> Trace:
    """An ITF trace as a loaded, validated :class:`~mrtm.traces.format.Trace`.

    Everything :func:`~mrtm.traces.format.decode_trace` checks is checked; then, for
    a built-in profile, the trace is re-executed in the model and every ITF state
    compared with the model's (an ITF trace carries each state, an mrtm trace only
    their digests): the first field that differs is the error.
    """
    from .quint_itf import is_quint_trace, load_quint_trace

    if is_quint_trace(doc):  # Quint's run of a spec mrtm export --quint wrote
        return load_quint_trace(doc, source)
    try:
        return _load_itf(doc, source, verify)
    except RecursionError:
        raise TraceError(source, "$", "not a trace (nested too deeply)") from None


def _load_itf(doc: Any, source: str, verify: bool) -> Trace:
    out, plain_states = itf_document(doc, source)
    builtin = isinstance(out["target"], str) and out["target"] in profile_names()
    if "digests" not in out:
        if not builtin:
            raise TraceError(
                source, "$.states[0].#meta.digest",
                "no digests, and a user rule's trace cannot be re-executed to compute them",
            )  # fmt: skip
        out["digests"] = _replayed_digests(out, source)
    # a built-in profile's trace is re-executed once, below: digests and states
    trace = decode_trace(out, source, verify and not builtin)
    if not builtin:  # not re-executed: each ITF state must at least be its own digest
        recorded = [out.get("initial_digest"), *out["digests"]]
        for k, expect in enumerate(plain_states):
            try:
                got_digest = state_digest(state_from_dict(expect, f"$.states[{k}]"))
            except DecodeError as exc:
                raise TraceError(source, exc.path, str(exc).split(": ", 1)[-1]) from None
            if got_digest != recorded[k]:
                raise TraceError(
                    source, f"$.states[{k}]",
                    f"its digest is {got_digest}, its #meta says {recorded[k]} (an edited state?)",
                )  # fmt: skip
    if verify and builtin:
        replayed = verify_digests(trace, get_profile(trace.target))
        for k, (expect, s) in enumerate(zip(plain_states, replayed, strict=True)):
            got = state_to_dict(s)
            if got != expect:
                where = _first_difference(expect, got, f"$.states[{k}]")
                raise TraceError(
                    source,
                    where,
                    f"differs from the model's state {k} (the file's value is not the replay's)",
                )
        trace = replace(trace, verified=True)
    return trace


def _replayed_digests(out: dict[str, Any], source: str) -> list[str]:
    try:
        params = Params(**out["params"])
        initial = state_from_dict(out["initial"], "$.states[0]")
        n = len(initial.robots)
        actions = [
            action_from_dict(a, n, f"$.states[{k + 1}].action")
            for k, a in enumerate(out["actions"])
        ]
        return digests_of(Model(params, get_profile(out["target"])), initial, actions)
    except DecodeError as exc:
        raise TraceError(source, exc.path, str(exc).split(": ", 1)[-1]) from None
    except (MrtmError, TypeError) as exc:
        raise TraceError(source, "$.#meta.mrtm.params", _short(str(exc))) from None


def _first_difference(a: Any, b: Any, path: str) -> str:
    if isinstance(a, dict) and isinstance(b, dict):
        for k in sorted(set(a) | set(b)):
            if a.get(k) != b.get(k):
                return _first_difference(a.get(k), b.get(k), f"{path}.{k}")
    if isinstance(a, list) and isinstance(b, list) and len(a) == len(b):
        for k, (x, y) in enumerate(zip(a, b, strict=True)):
            if x != y:
                return _first_difference(x, y, f"{path}[{k}]")
    return path
