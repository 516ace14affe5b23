"""``mrtm check`` end to end, and the trace files it writes."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mrtm.cli import main
from mrtm.model import Model, get_profile, state_digest
from mrtm.properties import replay_violation
from mrtm.properties.check import Counterexample
from mrtm.traces.corpus import corpus_dir
from mrtm.traces.format import TraceError, _schema_error, decode_trace, load_trace


def run(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_printed_deadlock_table_json_junit_and_trace(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    rep, junit = tmp_path / "r.json", tmp_path / "r.xml"
    code, out, _ = run(
        capsys, "check", "--profile", "printed", "--properties", "no_permanent_deadlock",
        "--budget", "20", "--json", str(rep), "--junit", str(junit), "--traces", str(tmp_path),
    )  # fmt: skip
    assert code == 0, out  # violated, as the manifest expects
    assert "no_permanent_deadlock" in out and "violated" in out
    doc = json.loads(rep.read_text())
    (v,) = doc["verdicts"]
    assert {"property", "verdict", "method", "seconds", "trace"} <= set(v)
    assert v["verdict"] == "violated" and v["expected"] == "violated"
    assert "<testsuite" in junit.read_text() and 'failures="0"' in junit.read_text()
    trace = load_trace(v["trace"])
    assert trace.property == "no_permanent_deadlock" and trace.target == "printed"
    # replay: same digests, same violation
    model = Model(trace.params, get_profile("printed"))
    s = trace.initial
    for a, d in zip(trace.actions, trace.digests, strict=True):
        s = model.step(s, a)
        assert state_digest(s) == d
    ce = Counterexample(trace.property, trace.target, trace.params, trace.initial,
                        list(trace.actions), trace.step, list(trace.digests), trace.method,
                        threshold=trace.threshold)  # fmt: skip
    assert replay_violation(ce, get_profile("printed")) == trace.step


def test_mismatch_exits_1_with_the_broken_rule(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    rep = tmp_path / "r.json"
    code, out, _ = run(
        capsys, "check", "--rule", "mrtm.properties.examples:farther_keeps",
        "--properties", "no_double_pick", "--budget", "20", "--json", str(rep),
        "--traces", str(tmp_path),
    )  # fmt: skip
    assert code == 1
    assert "(expected holds)" in out
    v = json.loads(rep.read_text())["verdicts"][0]
    assert v["verdict"] == "violated" and Path(v["trace"]).exists()


def test_a_budget_spent_before_the_searches_leaves_unknown_and_says_why(
    capsys: pytest.CaptureFixture[str],
) -> None:
    """The wall-clock cap stops the searches before their count budgets: the verdict is
    unknown, never holds, and the report says which were cut."""
    code, out, _ = run(capsys, "check", "--profile", "sound", "--properties", "no_double_pick",
                       "--budget", "0.000001", "--json", "-")  # fmt: skip
    assert code == 1  # expected holds
    (v,) = json.loads(out[out.index("{") :])["verdicts"]
    assert v["verdict"] == "unknown"
    assert "stopped by the wall-clock cap before their count budgets: BFS pair" in v["details"]
    assert "Hypothesis (ci, n=3): 0 schedules (budget ran out)" in v["details"]


def test_sound_algebra_exit_0(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run(capsys, "check", "--properties", "merge_commutative", "--budget", "10")
    assert code == 0 and "holds" in out


@pytest.mark.parametrize(
    "argv, needle",
    [
        (["check", "--profile", "sond"], "available=['authors', 'authors_noexp', 'cbaa', 'lease', 'lww', 'printed', 'sound']"),
        (["check", "--properties", "no_dubble_pick"], "available=["),
        (["check", "--rule", "no_such_module_xyz:r"], "cannot import"),
        (["check", "--rule", "mrtm.properties.examples:nope"], "farther_keeps"),
        (["check", "--budget", "-1"], "--budget"),
        (["check", "--expiration", "soon"], "--expiration"),
        (["check", "--settings", "fast", "--properties", "no_death"], "available=["),
    ],
)
def test_user_errors_are_one_line_exit_2(
    argv: list[str], needle: str, capsys: pytest.CaptureFixture[str]
) -> None:
    code, _out, err = run(capsys, *argv)
    assert code == 2
    assert needle in err
    assert len(err.strip().splitlines()) == 1
    assert "Traceback" not in err


# ------------------------------------------------------------ trace loader


@pytest.fixture(scope="module")
def good_doc() -> dict:
    # the committed trace of `mrtm check --profile printed` (the corpus manifest's
    # entries pin that a fresh check writes the same counterexample)
    doc: dict = json.loads((corpus_dir() / "printed-no_double_pick.json").read_text())
    return doc


@pytest.mark.parametrize(
    "edit, field",
    [
        (lambda d: d.pop("actions"), "$"),
        (lambda d: d.update(format_version=7), "$.format_version"),
        (lambda d: d["actions"][0].update(type="Teleport"), "$.actions[0].type"),
        (lambda d: d["initial"]["robots"][0]["schedule"][0].update(task="NAP"), "$.initial"),
        (lambda d: d["digests"].pop(), "$.digests"),
        (lambda d: d["violation"].update(step=10_000), "$.violation.step"),
        (lambda d: d["params"].update(n_robots=5), "$.initial.robots"),
        (lambda d: d["initial"]["robots"][0]["schedule"].reverse(), "$.initial.robots[0]"),
    ],
)
def test_loader_names_the_first_bad_field(good_doc: dict, edit, field: str, tmp_path: Path) -> None:
    doc = json.loads(json.dumps(good_doc))
    edit(doc)
    p = tmp_path / "bad.json"
    p.write_text(json.dumps(doc))
    with pytest.raises(TraceError) as exc:
        load_trace(p)
    assert str(p) in str(exc.value)
    assert exc.value.field.startswith(field), str(exc.value)


def test_loader_rejects_non_json(tmp_path: Path) -> None:
    p = tmp_path / "x.json"
    p.write_text('{"format": "mrtm-trace", ')
    with pytest.raises(TraceError, match="not JSON"):
        load_trace(p)


@settings(max_examples=60, deadline=None, derandomize=True)
@given(junk=st.recursive(
    st.none() | st.booleans() | st.integers() | st.text(max_size=5),
    lambda c: st.lists(c, max_size=3) | st.dictionaries(st.text(max_size=8), c, max_size=4),
    max_leaves=12,
))  # fmt: skip
def test_loader_rejects_random_documents_cleanly(junk: object) -> None:
    with pytest.raises(TraceError):
        decode_trace(junk, "junk.json")


def test_good_document_round_trips(good_doc: dict) -> None:
    t = decode_trace(good_doc, "good.json")
    assert t.property == "no_double_pick" and len(t.actions) == len(t.digests)


def test_a_bad_action_among_repeated_ones_is_named_by_its_index(tmp_path: Path) -> None:
    """The schema is checked on each distinct action once (format._distinct_actions):
    a long run stays valid exactly when it was, and a bad action is still named by
    its own index, not by that of an equal action before it."""
    doc = json.loads((corpus_dir() / "printed-no_permanent_deadlock-sim-run.json").read_text())
    seen: dict[str, int] = {}
    repeated = [
        i for i, a in enumerate(doc["actions"])
        if seen.setdefault(json.dumps(a, sort_keys=True), i) != i and "robot" in a
    ]  # fmt: skip
    assert len(repeated) > 100  # the run repeats most of its actions
    assert _schema_error(doc, "good.json") is None
    last = repeated[-1]
    doc["actions"][last]["robot"] = -1
    # the schema itself must say so (the decoder would also refuse the robot id)
    err = _schema_error(doc, "bad.json")
    assert err is not None and err.field == f"$.actions[{last}].robot", err
    assert "minimum" in str(err)
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(doc))
    with pytest.raises(TraceError) as exc:
        load_trace(bad, verify=False)
    assert exc.value.field.startswith(f"$.actions[{last}]"), str(exc.value)
