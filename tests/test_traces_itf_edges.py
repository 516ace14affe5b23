"""ITF (ADR-015) values and the validator's messages, one malformed form at a time."""

from __future__ import annotations

from typing import Any

import pytest

from mrtm.model import get_profile
from mrtm.traces.corpus import corpus_dir
from mrtm.traces.format import load_trace, verify_digests
from mrtm.traces.itf import MAX_SAFE, VARS, itf_problems, to_itf, value


def doc(x: Any) -> dict[str, Any]:
    """A one-state, one-variable ITF trace whose variable is ``x``."""
    return {"#meta": {}, "vars": ["x"], "states": [{"#meta": {"index": 0}, "x": x}]}


def test_values() -> None:
    assert value(True) is True  # a bool is not an integer in ITF
    assert value("s") == "s"
    assert value(-7) == {"#bigint": "-7"}
    assert value(2**70) == {"#bigint": str(2**70)}
    assert value(40.035) == "40.035"  # ITF has no reals: the shortest round-trip decimal
    assert value(None) == {"tag": "None", "value": {"#tup": []}}
    assert value((1, [0.5, None])) == [
        {"#bigint": "1"}, ["0.5", {"tag": "None", "value": {"#tup": []}}]]  # fmt: skip
    assert value({"a": {"b": 2}}) == {"a": {"b": {"#bigint": "2"}}}


@pytest.mark.parametrize("x", [{1, 2}, b"ab", object()])
def test_a_value_with_no_itf_form_is_refused(x: Any) -> None:
    with pytest.raises(TypeError, match=f"no ITF form for {type(x).__name__}"):
        value(x)


def test_values_are_valid_itf() -> None:
    x = value({"n": 3, "e": 1.25, "none": None, "list": [(1, "a"), True]})
    assert itf_problems(doc(x)) == []


@pytest.mark.parametrize(
    ("x", "problem"),
    [
        (MAX_SAFE, None),
        (-MAX_SAFE - 1, "$.states[0].x: integer outside the JSON-safe range (use #bigint)"),
        (MAX_SAFE + 1, "$.states[0].x: integer outside the JSON-safe range (use #bigint)"),
        (0.5, "$.states[0].x: 0.5 is a real; ITF has none"),
        (None, "$.states[0].x: NoneType is not an ITF expression"),
        ([1, [2.5]], "$.states[0].x[1][0]: 2.5 is a real; ITF has none"),
        ({"a": {"b": None}}, "$.states[0].x.a.b: NoneType is not an ITF expression"),
        ({"#bigint": "-12"}, None),
        ({"#bigint": "12a"}, "$.states[0].x: #bigint takes a string of digits"),
        ({"#bigint": 12}, "$.states[0].x: #bigint takes a string of digits"),
        ({"#bigint": "1", "tag": "x"}, "$.states[0].x: #bigint must be the only key"),
        ({"#tup": []}, None),
        ({"#tup": "ab"}, "$.states[0].x: #tup takes a list"),
        ({"#set": {"a": 1}}, "$.states[0].x: #set takes a list"),
        ({"#set": [1, 1.5]}, "$.states[0].x.#set[1]: 1.5 is a real; ITF has none"),
        ({"#tup": [{"#tup": [None]}]}, "$.states[0].x.#tup[0].#tup[0]: NoneType is not an ITF expression"),
        ({"#map": [["k", {"#bigint": "1"}]]}, None),
        ({"#map": [["k", 1, 2]]}, "$.states[0].x: #map takes a list of [key, value] pairs"),
        ({"#map": {"k": 1}}, "$.states[0].x: #map takes a list of [key, value] pairs"),
        ({"#map": [[1.5, "v"]]}, "$.states[0].x.#map[0][0]: 1.5 is a real; ITF has none"),
        ({"#map": [["k", 1.5]]}, "$.states[0].x.#map[0][1]: 1.5 is a real; ITF has none"),
        ({"#unserializable": "<fn>"}, None),
        ({"#unserializable": 3}, "$.states[0].x: #unserializable takes a string"),
        ({"#real": "1.5"}, "$.states[0].x: unknown form #real"),
    ],
)
def test_expression_problems(x: Any, problem: str | None) -> None:
    assert itf_problems(doc(x)) == ([] if problem is None else [problem])


@pytest.mark.parametrize(
    ("d", "problems"),
    [
        ([], ["$: a trace is an object"]),
        ("trace", ["$: a trace is an object"]),
        ({"vars": [], "states": [], "loop": 0, "params": []}, ["$.loop: not a state index"]),
        ({"vars": [], "states": [{}], "loop": 0}, []),
        ({"vars": [], "states": [{}], "loop": 1}, ["$.loop: not a state index"]),
        ({"vars": [], "states": [{}], "loop": "0"}, ["$.loop: not a state index"]),
        ({"vars": [], "states": [{}], "loop": True}, ["$.loop: not a state index"]),
        ({"vars": [], "states": [], "extra": 1, "more": 2}, ["$: unexpected keys ['extra', 'more']"]),
        ({"#meta": [], "vars": [], "states": []}, ["$.#meta: not an object"]),
        ({"vars": "x", "states": []}, ["$.vars: not a list of strings"]),
        ({"vars": ["x", 1], "states": []}, ["$.vars: not a list of strings"]),
        ({"states": []}, ["$.vars: not a list of strings"]),
        # the problems with the document stay reported when the variables are bad
        ({"#meta": 1, "x": 2, "states": []},
         ["$: unexpected keys ['x']", "$.#meta: not an object", "$.vars: not a list of strings"]),
        ({"vars": ["x"]}, ["$.states: not a list"]),
        ({"vars": ["x"], "states": {"0": {}}}, ["$.states: not a list"]),
        ({"vars": ["x"], "states": [["x"], {"x": "a"}, 3]},
         ["$.states[0]: not an object", "$.states[2]: not an object"]),
        ({"vars": ["x", "y"], "states": [{"#meta": {}, "x": "a", "z": 0.5}]},
         ["$.states[0]: variables ['x', 'z'] are not vars ['x', 'y']",
          "$.states[0].z: 0.5 is a real; ITF has none"]),
    ],
)  # fmt: skip
def test_document_problems(d: Any, problems: list[str]) -> None:
    assert itf_problems(d) == problems


def test_exported_trace_is_itf_and_flags_its_violation() -> None:
    trace = load_trace(corpus_dir() / "lww-owner_authority.json")
    states = verify_digests(trace, get_profile("lww"))
    itf = to_itf(trace, states)
    assert itf_problems(itf) == []
    assert itf["vars"] == VARS
    flagged = [s["#meta"]["index"] for s in itf["states"] if s["#meta"].get("violation")]
    assert flagged == [trace.step + 1]
    assert itf["states"][0]["action"] == {"tag": "init", "value": {"#tup": []}}
    assert [s["mbt::actionTaken"] for s in itf["states"][1:]] == [
        type(a).__name__ for a in trace.actions]  # fmt: skip
    assert f"(ITF state {trace.step + 1}) violates" in itf["#meta"]["description"]
    assert "algebra" not in itf["#meta"]["mrtm"]


def test_exported_algebra_trace_carries_its_law_and_says_state_0() -> None:
    trace = load_trace(corpus_dir() / "printed-merge_idempotent.json")
    assert trace.algebra is not None and not trace.actions and trace.step == -1
    itf = to_itf(trace, verify_digests(trace, get_profile("printed")))
    assert itf_problems(itf) == []
    assert len(itf["states"]) == 1 and "violation" not in itf["states"][0]["#meta"]
    assert itf["#meta"]["description"].endswith("; state 0 violates")
    # the whole header rides in #meta (plain JSON): the law, its clock and its operands
    assert itf["#meta"]["mrtm"]["violation"]["algebra"] == trace.algebra
    assert trace.algebra["law"] == "merge_idempotent"
