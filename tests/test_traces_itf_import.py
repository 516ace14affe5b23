"""ITF import (issue 14): export -> import gives back every corpus trace, each ITF
state is checked against the model, and a malformed ITF trace is one clear line."""

from __future__ import annotations

import copy
import functools
import json
from dataclasses import replace
from pathlib import Path
from typing import Any

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mrtm.cli import main
from mrtm.model import get_profile
from mrtm.traces.corpus import corpus_dir
from mrtm.traces.format import TraceError, load_trace, trace_document, verify_digests
from mrtm.traces.itf import is_itf, itf_document, load_itf, to_itf

CORPUS = sorted(p.name for p in corpus_dir().glob("*.json") if p.name != "manifest.json")


def _copy(x: Any) -> Any:
    """A deep copy of a JSON value, 5x faster than copy.deepcopy (which took half of
    the fuzzer's time): every value here is JSON, floats included (repr round trips)."""
    return json.loads(json.dumps(x))


def exported(name: str) -> dict[str, Any]:
    """The ITF document of a corpus trace, through JSON text as a file would carry it."""
    trace = load_trace(corpus_dir() / name)
    doc = to_itf(trace, verify_digests(trace, get_profile(trace.target)))
    return _copy(doc)


@pytest.mark.untraced
@pytest.mark.parametrize("name", CORPUS)
def test_export_then_import_gives_back_every_corpus_trace(name: str) -> None:
    original = load_trace(corpus_dir() / name)
    doc = exported(name)
    assert is_itf(doc)
    back = load_itf(doc, str(corpus_dir() / name))
    assert back.verified
    assert back == original  # every field a trace compares, the digests included
    assert trace_document(back) == trace_document(original)


def test_an_itf_trace_without_digests_has_them_computed_and_still_checked() -> None:
    doc = exported("lww-owner_authority.json")
    for st_ in doc["states"]:
        del st_["#meta"]["digest"]
    out, _ = itf_document(doc)
    assert "digests" not in out
    path = str(corpus_dir() / "lww-owner_authority.json")
    assert load_itf(doc, path) == load_trace(path)


def _raises(doc: Any, where: str, words: str) -> None:
    with pytest.raises(TraceError) as info:
        load_itf(doc, "t.itf.json")
    assert info.value.field == where, str(info.value)
    assert words in info.value.reason, str(info.value)
    assert "\n" not in str(info.value)


def test_a_state_that_is_not_the_models_is_named_by_its_field() -> None:
    doc = exported("lww-owner_authority.json")
    doc["states"][3]["robots"][1]["energy"] = "12.5"
    del doc["states"][3]["#meta"]["digest"]  # digests alone would not say which field
    for st_ in doc["states"]:
        st_["#meta"].pop("digest", None)
    _raises(doc, "$.states[3].robots[1].energy", "differs from the model's state 3")


def test_a_changed_digest_is_a_divergence() -> None:
    doc = exported("lww-owner_authority.json")
    doc["states"][2]["#meta"]["digest"] = "0" * 16
    with pytest.raises(TraceError, match=r"replay diverges at step 1"):
        load_itf(doc)


@pytest.mark.parametrize(
    ("change", "where", "words"),
    [
        (lambda d: d["#meta"].pop("mrtm"), "$.#meta.mrtm", "no mrtm header"),
        (lambda d: d["#meta"]["mrtm"].pop("violation"), "$.#meta.mrtm.violation", "older export"),
        (
            lambda d: [d["vars"].remove("action"), *(s.pop("action") for s in d["states"])],
            "$.vars",
            "no variable 'action'",
        ),  # fmt: skip
        (lambda d: d.update(states=[]), "$.states", "no states"),
        (
            lambda d: d["states"][0].update(
                action={"tag": "Tick", "value": {"#tup": []}}, **{"mbt::actionTaken": "Tick"}
            ),
            "$.states[0].action.tag",
            "reached by init",
        ),  # fmt: skip
        (
            lambda d: d["states"][1].update(**{"mbt::actionTaken": "Tick"}),
            '$.states[1]["mbt::actionTaken"]',
            "but the action is",
        ),  # fmt: skip
        (
            lambda d: d["states"][1].update(action={"tag": "SetLinks"}),
            "$.states[1].action",
            "a variant",
        ),  # fmt: skip
        (
            lambda d: d["states"][1]["action"].update(value=[1]),
            "$.states[1].action.value",
            "a record",
        ),  # fmt: skip
        (
            lambda d: d["states"][0]["robots"][0].update(energy="fifty"),
            "$.states[0].robots[0].energy",
            "not a decimal number",
        ),  # fmt: skip
        (
            lambda d: d["states"][0]["robots"][0].update(energy="1e999"),
            "$.states[0].robots[0].energy",
            "out of the range",
        ),  # fmt: skip
        (
            lambda d: d["states"][0].update(clock={"#map": []}),
            "$.states[0].clock",
            "no counterpart",
        ),  # fmt: skip
        (lambda d: d["states"][0].update(clock=0.5), "$.states[0].clock", "ITF has none"),
        (lambda d: d.update(loop=1), "$.loop", "but the header's is None"),
        (
            lambda d: d["states"][1]["#meta"].update(violation=True),
            "$.states[1].#meta.violation",
            "but the violation is after action",
        ),  # fmt: skip
    ],
)
def test_malformed_itf_is_one_line_naming_the_field(change: Any, where: str, words: str) -> None:
    doc = exported("lww-owner_authority.json")
    change(doc)
    _raises(doc, where, words)


def test_the_cli_imports_replays_and_round_trips(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    src = corpus_dir() / "printed-no_permanent_deadlock.json"
    itf = tmp_path / "t.itf.json"
    assert main(["trace", "export", "--itf", str(src), "-o", str(itf)]) == 0
    assert main(["trace", "import", str(itf)]) == 0
    out = capsys.readouterr().out
    assert "every state checked against the model" in out
    back = tmp_path / "t.imported.json"
    assert replace(load_trace(back), source=str(src)) == load_trace(src)
    assert main(["replay", str(itf), "--quiet"]) == 0  # replay reads ITF directly
    assert "reproduced: violated after step 29" in capsys.readouterr().out
    assert main(["trace", "validate", str(itf)]) == 0
    # the ITF file itself is never the output
    assert main(["trace", "import", str(itf), "-o", str(itf)]) == 2
    assert "is the ITF file itself" in capsys.readouterr().err


# ------------------------------------------------------------------ fuzzing

#: Generated malformed ITF documents per run (issue 14: >= 500 per CI run).
FUZZ_CASES = 500
BASES = ["lww-owner_authority.json", "printed-merge_idempotent.json",
         "printed-no_permanent_deadlock.json", "quint"]  # fmt: skip
QUINT_TRACE = Path(__file__).parent / "data" / "quint-printed-pair.itf.json"


@functools.cache  # built when the fuzzer first draws, not at collection
def _base_doc(name: str) -> dict[str, Any]:
    # "quint": the committed Quint trace of an exported spec (tests/data/README.md)
    return json.loads(QUINT_TRACE.read_text()) if name == "quint" else exported(name)


JUNK = st.one_of(
    st.none(), st.booleans(), st.integers(-3, 2**60), st.floats(allow_nan=False),
    st.text(max_size=4), st.just({"#bigint": "x"}), st.just({"#tup": 1}), st.just({"#map": []}),
    st.just({"tag": "None", "value": {"#tup": []}}), st.just([]), st.just({}),
)  # fmt: skip


def _paths(x: Any, path: tuple[Any, ...] = ()) -> list[tuple[Any, ...]]:
    out = [path]
    if isinstance(x, dict):
        for k in sorted(x):
            out += _paths(x[k], (*path, k))
    elif isinstance(x, list):
        for k, v in enumerate(x):
            out += _paths(v, (*path, k))
    return out


@st.composite
def malformed(draw: st.DrawFn) -> dict[str, Any]:
    doc = _copy(_base_doc(draw(st.sampled_from(BASES))))
    for _ in range(draw(st.integers(1, 3))):
        paths = _paths(doc)[1:]
        if not paths:
            break
        path = draw(st.sampled_from(paths))
        parent = doc
        for k in path[:-1]:
            parent = parent[k]
        how = draw(st.sampled_from(["replace", "delete", "duplicate"]))
        if how == "replace":
            parent[path[-1]] = _copy(draw(JUNK))  # st.just gives one object
        elif how == "delete":
            del parent[path[-1]]
        elif isinstance(parent, list):
            parent.insert(path[-1], _copy(parent[path[-1]]))
        else:
            parent[path[-1]] = [parent[path[-1]]]
    return doc


def test_generated_malformed_itf_is_rejected_in_one_line(traced_cases: Any) -> None:
    seen = {"rejected": 0, "accepted": 0}
    tick = traced_cases(50)  # coverage sees the first 50; all 500 run

    @settings(max_examples=FUZZ_CASES, derandomize=True, database=None, deadline=None,
              suppress_health_check=list(HealthCheck))  # fmt: skip
    @given(malformed())
    def one(doc: dict[str, Any]) -> None:
        tick()
        try:
            load_itf(doc, "fuzz.itf.json")
        except TraceError as exc:
            seen["rejected"] += 1
            assert "\n" not in str(exc) and str(exc).startswith("fuzz.itf.json: $"), str(exc)
        else:
            seen["accepted"] += 1  # a change the trace does not depend on (a description)

    one()
    assert seen["rejected"] + seen["accepted"] >= FUZZ_CASES
    assert seen["rejected"] >= 0.8 * FUZZ_CASES, seen


def test_sets_are_ordered_by_value_as_the_model_orders_them() -> None:
    # [0, 10] after [0, 2]: a text order of the links would differ from the model's
    from mrtm.model import Model, Params, SetLinks, Tick, state_digest, state_to_dict
    from mrtm.traces.format import decode_trace, digests_of

    p = Params(n_robots=11, n_treasures=1, n_chargers=1, expiration=1)
    m = Model(p, get_profile("lww"))
    s0 = m.init_state()
    acts = [SetLinks(links=((0, 2), (0, 10))), Tick()]
    doc = {"format": "mrtm-trace", "format_version": 1, "mrtm_version": "0.1.0",
           "target": "lww", "params": json.loads(json.dumps(vars(p))), "seed": None,
           "violation": {"property": "owner_authority", "step": 1, "method": "hand"},
           "initial": state_to_dict(s0), "initial_digest": state_digest(s0),
           "actions": [{"type": "SetLinks", "links": [[0, 2], [0, 10]]}, {"type": "Tick"}],
           "digests": digests_of(m, s0, acts)}  # fmt: skip
    trace = decode_trace(doc, "x")
    itf = _copy(to_itf(trace, verify_digests(trace, get_profile("lww"))))
    assert load_itf(itf, "x") == trace


@pytest.mark.parametrize(
    ("value", "words"),
    [({"#bigint": "1" + "0" * 400}, "out of range"), ({"#bigint": "9" * 5000}, "out of range")],
)
def test_huge_integers_are_one_line(value: Any, words: str) -> None:
    doc = exported("lww-owner_authority.json")
    doc["states"][0]["robots"][0]["energy"] = value
    _raises(doc, "$.states[0].robots[0].energy", words)


def test_deep_nesting_is_one_line() -> None:
    doc = exported("lww-owner_authority.json")
    deep: Any = []
    for _ in range(3000):
        deep = [deep]
    doc["states"][0]["clock"] = deep
    _raises(doc, "$", "nested too deeply")


def test_a_user_rules_itf_states_must_be_their_own_digests() -> None:
    doc = exported("lww-owner_authority.json")
    doc["#meta"]["mrtm"]["target"] = "mymod:rule"  # not re-executed at load
    assert not load_itf(copy.deepcopy(doc), "t.itf.json").verified
    doc["states"][5]["robots"][0]["energy"] = "12.5"
    _raises(doc, "$.states[5]", "an edited state?")
