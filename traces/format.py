"""The versioned JSON trace document: write, validate, load.

A trace is a counterexample a person and a machine can read: a header (format
version, mrtm version, profile or rule, parameters, seed, the property violated and
after which step), the initial state (:func:`mrtm.model.state_to_dict`), the actions
as values (:func:`mrtm.model.action_to_dict`) and the :func:`~mrtm.model.state_digest`
after every action, so that a replay can say exactly where it diverged.

Loading never executes anything from the file.  It parses the JSON (rejecting
``NaN``, infinities and absurd nesting), validates it against ``schema.json``
(jsonschema), decodes it with ``state_from_dict`` / ``action_from_dict``, checks
that the parts agree (robot ids, place codes, step, digests count, algebra
operands), and, for a built-in profile, re-executes the actions in the model to
check every digest.  Any problem is one :class:`TraceError` naming the file and
the first bad field; a digest that does not match is a :class:`ReplayDivergence`
(a ``TraceError`` carrying the step and both digests).  A trace made with a user
rule (``module:attr``) is *not* verified at load: that would mean importing a
module the file names.  :func:`mrtm.traces.replay.replay` verifies it when the
caller supplies the rule.
"""

from __future__ import annotations

import builtins
import hashlib
import json
import math
import re
from collections.abc import Sequence
from dataclasses import dataclass, field, fields, replace
from functools import cache
from importlib import resources
from pathlib import Path
from typing import Any

import jsonschema

from mrtm import __version__
from mrtm.model import (
    COLLECTION,
    NO_PLACE,
    Action,
    DecodeError,
    Model,
    MrtmError,
    Params,
    Profile,
    Schedule,
    State,
    action_from_dict,
    action_to_dict,
    get_profile,
    profile_names,
    receipt_from_dict,
    state_digest,
    state_from_dict,
    state_to_dict,
)
from mrtm.model.receipt import CHARGER_BASE
from mrtm.properties import Counterexample
from mrtm.properties.catalog import ALGEBRA, CATALOG, WITNESSES

FORMAT = "mrtm-trace"
FORMAT_VERSION = 1
#: Larger files are refused before parsing (a counterexample is a few kB).
MAX_BYTES = 64 * 2**20
#: Operands per merge-algebra law.
ARITY = {"merge_commutative": 2, "merge_associative": 3, "merge_idempotent": 1}


class TraceError(MrtmError, ValueError):
    """A trace file is malformed, truncated, of another version or inconsistent.

    ``source`` is the file, ``field`` the JSON path of the first bad field
    (``$.actions[3].robot``); the message is one line.
    """

    def __init__(self, source: str, field: str, message: str) -> None:
        self.source = source
        self.field = field
        self.reason = message
        super().__init__(f"{source}: {field}: {message}")


class ReplayDivergence(TraceError):
    """Re-executing the actions does not give the recorded digests.

    ``step`` is the first action after which the states differ; ``recorded`` and
    ``replayed`` are the two digests.  Exit code 1 on the command line.
    """

    exit_code = 1

    def __init__(
        self, source: str, step: int, action: str, recorded: str, replayed: str, how: str = ""
    ) -> None:
        self.step = step
        self.action = action
        self.recorded = recorded
        self.replayed = replayed
        where = "$.initial_digest" if step < 0 else f"$.digests[{step}]"
        what = "the initial state" if step < 0 else f"step {step} ({action})"
        super().__init__(
            source,
            where,
            f"replay diverges at {what}{how}: recorded digest {recorded}, replay gives {replayed}",
        )


@dataclass(frozen=True)
class Trace:
    """A loaded, validated trace (plain values; nothing was executed from the file).

    ``verified`` is True when the digests were checked against a replay in the
    model (always, for a built-in profile).
    """

    target: str
    params: Params
    seed: int | str | None
    property: str
    step: int
    method: str
    initial: State
    actions: tuple[Action, ...]
    digests: tuple[str, ...]
    note: str = ""
    threshold: int | None = None
    algebra: dict[str, Any] | None = None
    mrtm_version: str = ""
    loop: int | None = None  # a lasso: actions[loop:] repeat forever
    source: str = "<data>"
    verified: bool = field(default=False, compare=False)

    @builtins.property
    def is_algebra(self) -> bool:
        return self.property in ALGEBRA

    @builtins.property
    def builtin(self) -> bool:
        return self.target in profile_names()

    def iterations(self) -> int:
        """Complete iterations (``Tick`` steps) in the trace."""
        return sum(type(a).__name__ == "Tick" for a in self.actions)


# ------------------------------------------------------------------- writing


def params_to_dict(p: Params) -> dict[str, Any]:
    return {f.name: getattr(p, f.name) for f in fields(p)}


def digests_of(model: Model, initial: State, actions: Sequence[Action]) -> list[str]:
    """``state_digest`` after every action, executing them in ``model``."""
    out = []
    s = initial
    for a in actions:
        s = model.step(s, a)
        out.append(state_digest(s))
    return out


def trace_document(ce: Counterexample | Trace, seed: int | str | None = None) -> dict[str, Any]:
    """The JSON document of a counterexample (or of a :class:`Trace`)."""
    violation: dict[str, Any] = {"property": ce.property, "step": ce.step, "method": ce.method}
    if ce.note:
        violation["note"] = ce.note
    if ce.threshold is not None:
        violation["threshold"] = ce.threshold
    if ce.loop is not None:
        violation["loop"] = ce.loop
    if ce.algebra is not None:
        violation["algebra"] = ce.algebra
    if isinstance(ce, Trace) and seed is None:
        seed = ce.seed
    return {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "mrtm_version": __version__,
        "target": ce.target,
        "params": params_to_dict(ce.params),
        "seed": seed,
        "violation": violation,
        "initial": state_to_dict(ce.initial),
        "initial_digest": state_digest(ce.initial),
        "actions": [action_to_dict(a) for a in ce.actions],
        "digests": list(ce.digests),
    }


def write_document(path: str | Path, doc: dict[str, Any]) -> Path:
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(doc, indent=1) + "\n")
    return out


def write_trace(
    path: str | Path, ce: Counterexample | Trace, seed: int | str | None = None
) -> Path:
    """Write ``ce`` as a trace file (parent folders are created)."""
    return write_document(path, trace_document(ce, seed))


def with_actions(
    trace: Trace, profile: Profile, actions: Sequence[Action], step: int, **changes: Any
) -> Trace:
    """A copy of ``trace`` with other actions (digests recomputed in the model).

    Other actions are no longer the lasso the trace may have been: its ``loop`` is
    dropped unless given again.
    """
    changes.setdefault("loop", None)
    model = Model(changes.get("params", trace.params), profile)
    digests = tuple(digests_of(model, changes.get("initial", trace.initial), actions))
    return replace(trace, actions=tuple(actions), digests=digests, step=step, **changes)


# ------------------------------------------------------------------- loading


@cache
def schema() -> dict[str, Any]:
    text = resources.files("mrtm.traces").joinpath("schema.json").read_text()
    data: dict[str, Any] = json.loads(text)
    return data


@cache
def _validator() -> jsonschema.Draft202012Validator:
    jsonschema.Draft202012Validator.check_schema(schema())
    return jsonschema.Draft202012Validator(schema())


_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")


def json_path(path: Sequence[Any]) -> str:
    """``$.actions[3].robot``; a key that is not a plain name is quoted: ``$["a b"]``."""
    out = "$"
    for p in path:
        if isinstance(p, int):
            out += f"[{p}]"
        elif _NAME.match(str(p)):
            out += f".{p}"
        else:
            out += f"[{json.dumps(str(p))}]"
    return out


def _reject_constant(name: str) -> Any:
    raise ValueError(f"{name} is not a number JSON allows")


def _finite_float(text: str) -> float:
    value = float(text)
    if not math.isfinite(value):
        raise ValueError(f"number {text} is out of the range of a float")
    return value


def parse_json(text: str, source: str) -> Any:
    """Strict JSON: no NaN / Infinity, no overflowing floats; one TraceError otherwise."""
    try:
        return json.loads(text, parse_constant=_reject_constant, parse_float=_finite_float)
    except json.JSONDecodeError as exc:
        raise TraceError(
            source, "$", f"not JSON ({exc.msg} at line {exc.lineno} column {exc.colno})"
        ) from None
    except ValueError as exc:
        raise TraceError(source, "$", f"not JSON ({exc})") from None
    except RecursionError:
        raise TraceError(source, "$", "not a trace (nested too deeply)") from None


def load_trace(path: str | Path, verify: bool = True) -> Trace:
    """Read, validate and decode a trace file (an mrtm trace, or an ITF trace
    :func:`mrtm.traces.itf.to_itf` wrote); :class:`TraceError` on any problem.

    With ``verify`` (default) a trace of a built-in profile is re-executed in the
    model and every digest compared (:class:`ReplayDivergence` on the first
    mismatch).
    """
    source = str(path)
    p = Path(path)
    if p.is_dir():
        raise TraceError(source, "$", "is a folder, not a trace file")
    try:
        size = p.stat().st_size
    except FileNotFoundError:
        raise TraceError(source, "$", "no such file") from None
    if size > MAX_BYTES:
        raise TraceError(source, "$", f"{size} bytes; a trace file is at most {MAX_BYTES}")
    try:
        text = p.read_bytes().decode("utf-8")
    except UnicodeDecodeError as exc:
        raise TraceError(source, "$", f"not UTF-8 text (byte {exc.start})") from None
    if not text.strip():
        raise TraceError(source, "$", "empty file")
    doc = parse_json(text, source)
    from .itf import is_itf, load_itf  # itf builds on this module

    if is_itf(doc):
        return load_itf(doc, source, verify)
    key = hashlib.sha256(text.encode()).digest()
    trace = decode_trace(doc, source, verify, schema_checked=key in _SCHEMA_VALID)
    if len(_SCHEMA_VALID) >= 4096:
        _SCHEMA_VALID.clear()
    _SCHEMA_VALID.add(key)
    return trace


#: Digests of the file texts that passed the schema in this process.  Validating a
#: long trace takes jsonschema ~0.5 s (611 actions, each tried against every action
#: type), and the same file is often loaded again (replayed, shrunk, compared); the
#: same text always gets the same answer, and the checks after the schema still run.
_SCHEMA_VALID: set[bytes] = set()


def _doc_order(doc: Any, path: Sequence[Any]) -> tuple[int, ...]:
    """Position of ``path`` in reading order (key order of the objects, list indices)."""
    out = []
    node = doc
    for p in path:
        if isinstance(node, dict) and p in node:
            out.append(list(node).index(p))
            node = node[p]
        elif isinstance(node, list) and isinstance(p, int) and 0 <= p < len(node):
            out.append(p)
            node = node[p]
        else:
            break
    return tuple(out)


def _distinct_actions(doc: Any) -> Any:
    """``doc`` with each distinct action once: the schema checks every action on its
    own against every action type, so this document passes exactly when ``doc``
    does, in a fraction of the time (a long run repeats a few dozen actions)."""
    actions = doc.get("actions") if isinstance(doc, dict) else None
    if not isinstance(actions, list) or len(actions) < 2:
        return doc
    distinct: dict[str, Any] = {}
    try:
        for a in actions:
            distinct.setdefault(json.dumps(a, sort_keys=True), a)
    except (TypeError, ValueError):  # not plain JSON (a caller's own objects): no shortcut
        return doc
    return {**doc, "actions": list(distinct.values())}


def _schema_error(doc: Any, source: str) -> TraceError | None:
    validator = _validator()
    if validator.is_valid(_distinct_actions(doc)):
        return None
    errors = list(validator.iter_errors(doc))  # the slow walk only to name the error
    if not errors:
        return None
    err = min(errors, key=lambda e: (_doc_order(doc, list(e.absolute_path)), len(e.path)))
    path = list(err.absolute_path)
    message = err.message
    if err.validator == "required":
        missing = [k for k in err.validator_value if k not in err.instance]
        if missing:
            path.append(missing[0])
            message = "missing"
    elif err.validator == "additionalProperties" and isinstance(err.instance, dict):
        allowed = set(err.schema.get("properties", {}))
        extra = sorted(k for k in err.instance if k not in allowed)
        if extra:
            path.append(extra[0])
            message = "unexpected field"
    return TraceError(source, json_path(path), _short(message))


def decode_trace(
    doc: Any, source: str = "<data>", verify: bool = True, schema_checked: bool = False
) -> Trace:
    """Validate and decode an already parsed document (see :func:`load_trace`).
    ``schema_checked``: the document is known to pass the schema (skips that check)."""
    if (
        isinstance(doc, dict)
        and "format_version" in doc
        and doc["format_version"] != FORMAT_VERSION
    ):
        raise TraceError(
            source,
            "$.format_version",
            f"format version {_short(repr(doc['format_version']), 40)} is not supported "
            f"(this mrtm reads {FORMAT_VERSION})",
        )
    bad = None if schema_checked else _schema_error(doc, source)
    if bad is not None:
        raise bad
    try:
        params = Params(**doc["params"])
    except (MrtmError, TypeError) as exc:
        raise TraceError(source, "$.params", str(exc)) from None
    target = doc["target"]
    if ":" not in target and target not in profile_names():
        raise TraceError(
            source,
            "$.target",
            f"unknown profile {target!r}; available={profile_names()} (or a user rule module:attr)",
        )
    v = doc["violation"]
    _check_property(v, source)
    try:
        initial = state_from_dict(doc["initial"], "$.initial")
        n = len(initial.robots)
        if n != params.n_robots:
            raise DecodeError(
                "$.initial.robots", f"{n} robots but params.n_robots is {params.n_robots}"
            )
        _check_places(initial, params, "$.initial")
        actions = tuple(
            action_from_dict(a, n, f"$.actions[{k}]") for k, a in enumerate(doc["actions"])
        )
        algebra = _check_algebra(v.get("algebra"), v["property"])
    except DecodeError as exc:
        raise TraceError(source, exc.path, str(exc).split(": ", 1)[-1]) from None
    digests = tuple(doc["digests"])
    if len(digests) != len(actions):
        raise TraceError(source, "$.digests", f"{len(digests)} digests for {len(actions)} actions")
    step = v["step"]
    if step >= len(actions):
        raise TraceError(
            source, "$.violation.step", f"step {step} but the trace has {len(actions)} actions"
        )
    trace = Trace(
        target=target,
        params=params,
        seed=doc["seed"],
        property=v["property"],
        step=step,
        method=v["method"],
        initial=initial,
        actions=actions,
        digests=digests,
        note=v.get("note", ""),
        threshold=v.get("threshold"),
        algebra=algebra,
        mrtm_version=doc["mrtm_version"],
        source=source,
        loop=v.get("loop"),
    )
    if trace.loop is not None and trace.loop >= len(actions):
        raise TraceError(
            source,
            "$.violation.loop",
            f"loop {trace.loop} but the trace has {len(actions)} actions",
        )
    initial_digest = doc.get("initial_digest")
    if initial_digest is not None and initial_digest != state_digest(initial):
        raise ReplayDivergence(source, -1, "", initial_digest, state_digest(initial))
    if verify and trace.builtin:
        verify_digests(trace, get_profile(target))
        trace = replace(trace, verified=True)
    return trace


def _check_property(v: dict[str, Any], source: str) -> None:
    name = v["property"]
    if name not in CATALOG:
        raise TraceError(
            source,
            "$.violation.property",
            f"unknown property {_short(repr(name), 40)}; "
            f"available={[p for p in CATALOG if p not in WITNESSES]}",
        )
    if name in WITNESSES:
        raise TraceError(
            source,
            "$.violation.property",
            f"{name} is a vacuity witness (a 'sometimes' property): no finite trace violates it",
        )
    if name in ALGEBRA and v.get("algebra") is None:
        raise TraceError(source, "$.violation.algebra", f"missing: {name} needs its operands")


def _place_ok(place: int, params: Params) -> bool:
    return (
        place in (NO_PLACE, COLLECTION)
        or 0 <= place < params.n_treasures
        or CHARGER_BASE <= place < CHARGER_BASE + params.n_chargers
    )


def _check_places(state: State, params: Params, path: str) -> None:
    for k, rs in enumerate(state.robots):
        for m, r in enumerate(rs.schedule):
            for name in ("location", "prev_location"):
                place = getattr(r, name)
                if not _place_ok(place, params):
                    raise DecodeError(
                        f"{path}.robots[{k}].schedule[{m}].{name}",
                        f"place {place} does not exist with {params.n_treasures} treasures and "
                        f"{params.n_chargers} chargers",
                    )


def _schedule(raw: Any, n: int, path: str) -> Schedule:
    if not isinstance(raw, list) or len(raw) != n:
        raise DecodeError(path, f"expected a schedule of {n} receipts")
    receipts = tuple(receipt_from_dict(r, f"{path}[{m}]") for m, r in enumerate(raw))
    try:
        return Schedule(receipts)
    except MrtmError as exc:
        raise DecodeError(path, str(exc)) from None


def _check_algebra(raw: dict[str, Any] | None, prop: str) -> dict[str, Any] | None:
    """The algebra operands must be schedules of ``n`` receipts, as many as the law takes."""
    if raw is None:
        return None
    if raw["law"] != prop:
        raise DecodeError("$.violation.algebra.law", f"{raw['law']!r} but the property is {prop!r}")
    n = raw["n"]
    operands = raw["operands"]
    if len(operands) != ARITY[prop]:
        raise DecodeError(
            "$.violation.algebra.operands",
            f"{prop} takes {ARITY[prop]} operands, got {len(operands)}",
        )
    for k, op in enumerate(operands):
        _schedule(op, n, f"$.violation.algebra.operands[{k}]")
    for side in ("lhs", "rhs"):
        _schedule(raw[side], n, f"$.violation.algebra.{side}")
    return raw


def verify_digests(trace: Trace, profile: Profile) -> list[State]:
    """Re-execute ``trace`` in the model; the states, or :class:`ReplayDivergence`."""
    model = Model(trace.params, profile)
    states = [trace.initial]
    s = trace.initial
    for k, (a, d) in enumerate(zip(trace.actions, trace.digests, strict=True)):
        try:
            s = model.step(s, a)
        except MrtmError as exc:
            raise TraceError(trace.source, f"$.actions[{k}]", f"not enabled: {exc}") from None
        got = state_digest(s)
        if got != d:
            raise ReplayDivergence(trace.source, k, describe_action(a), d, got)
        states.append(s)
    return states


def describe_action(a: Action) -> str:
    """``Exchange(1, 0)``, ``SetLinks(0-1 1-2)``, ``Heartbeat(0, d=1)``."""
    d = action_to_dict(a)
    name = d.pop("type")
    if name == "SetLinks":
        links = " ".join(f"{x}-{y}" for x, y in d["links"])
        return f"SetLinks({links or 'none'})"
    parts = [str(d[k]) for k in ("robot", "peer") if k in d]
    if "distance" in d:
        parts.append(f"d={d['distance']:.3g}")
    return f"{name}({', '.join(parts)})"


def _short(message: str, limit: int = 160) -> str:
    """One line of at most ``limit`` characters."""
    message = message.replace("\r", "\\r").replace("\n", "\\n")
    return message if len(message) <= limit else message[: limit - 3] + "..."
