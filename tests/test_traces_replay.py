"""Replay in the model, the round trip of ``mrtm check`` traces, ITF, text, divergence."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from mrtm.cli import main
from mrtm.model import Exchange, get_profile
from mrtm.traces.corpus import SOURCES, corpus_dir
from mrtm.traces.environment import check_expansion, environment
from mrtm.traces.format import (
    ReplayDivergence,
    TraceError,
    load_trace,
    verify_digests,
    with_actions,
)
from mrtm.traces.itf import itf_problems, to_itf
from mrtm.traces.replay import replay
from mrtm.traces.text import belief_rows, render_replay


def run(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def round_trip(path: Path, tmp: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """Loads, validates, replays to the same digests, reproduces; ITF export is ITF."""
    trace = load_trace(path)
    assert trace.verified
    rep = replay(trace)
    assert rep.digests_checked and rep.reproduced, rep.summary()
    if trace.actions:
        assert rep.violated_at == trace.step
    out = tmp / (path.stem + ".itf.json")
    code, text, err = run(capsys, "trace", "export", "--itf", path, "-o", out)
    assert code == 0, err
    itf = json.loads(out.read_text())
    assert itf_problems(itf) == []
    assert len(itf["states"]) == len(trace.actions) + 1
    assert [s["#meta"]["index"] for s in itf["states"]] == list(range(len(itf["states"])))
    assert [s["#meta"]["digest"] for s in itf["states"][1:]] == list(trace.digests)
    if trace.actions:
        assert itf["states"][trace.step + 1]["#meta"].get("violation") is True


@pytest.mark.untraced
def test_every_trace_check_writes_round_trips(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    report = tmp_path / "r.json"
    code, out, _ = run(
        capsys, "check", "--profile", "printed", "--properties", "no_double_pick",
        "merge_commutative", "--budget", "10", "--json", report, "--traces", tmp_path / "t",
    )  # fmt: skip
    assert code == 0, out
    written = [v["trace"] for v in json.loads(report.read_text())["verdicts"] if "trace" in v]
    assert len(written) == 2
    for path in written:
        round_trip(Path(path), tmp_path, capsys)


@pytest.mark.untraced
@pytest.mark.parametrize("name", sorted(p.name for p in corpus_dir().glob("*.json")
                                        if p.name != "manifest.json"))  # fmt: skip
def test_corpus_traces_round_trip(
    name: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    round_trip(corpus_dir() / name, tmp_path, capsys)


@pytest.mark.untraced
def test_traces_re_expand_to_themselves() -> None:
    """The environment of every corpus trace (check traces and the simulated run alike),
    re-expanded through the iteration's turn order, gives the same small steps."""
    count = 0
    for path in corpus_dir().glob("*.json"):
        if path.name == "manifest.json":
            continue
        trace = load_trace(path)
        if not trace.actions or trace.method.startswith("z3 BMC"):
            continue  # BMC traces are free interleavings of small steps, not whole iterations
        states = verify_digests(trace, get_profile(trace.target))
        env = environment(trace, states)
        check_expansion(trace, get_profile(trace.target), env, states)
        assert env.fixed_distances == ("sim-run" not in path.name)
        count += 1
    assert count >= 15


def test_a_trace_that_is_not_whole_iterations_is_not_re_targeted(tmp_path: Path) -> None:
    trace = load_trace(corpus_dir() / "printed-no_double_pick.json")
    cut = with_actions(trace, get_profile("printed"), trace.actions[1:], len(trace.actions) - 2)
    with pytest.raises(TraceError, match="not a sequence of whole iterations"):
        replay(cut, profile="sound")


# ------------------------------------------------------------------ the table


def test_text_table_shows_the_stale_belief(capsys: pytest.CaptureFixture[str]) -> None:
    path = corpus_dir() / "printed-no_permanent_deadlock.json"
    code, out, _ = run(capsys, "trace", "show", path)
    assert code == 0
    lines = out.splitlines()
    assert "reproduced: violated after step 29 (iteration 4)" in lines[0]
    assert lines[1].startswith("cell = what robot R believes")
    violating = [line for line in lines if line.startswith(">>")]
    assert len(violating) == 1 and " 29 " in violating[0] and "Tick()" in violating[0]
    # robot 0 carries treasure 0; robot 1 still believes it is picking it (marked *)
    assert "C0@4" in violating[0] and "P0@0*" in violating[0]
    rows = belief_rows(replay(load_trace(path)))
    assert len(rows) == 31 and rows[-1]["violation"]
    assert rows[-1]["disagree"][1][0] and not rows[-1]["disagree"][0][1]
    assert rows[-1]["cells"][1][0] == "P0@0"


def test_algebra_counterexample_without_actions_is_re_evaluated(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    path = corpus_dir() / "authors-merge_idempotent.json"
    trace = load_trace(path)
    assert trace.actions == () and trace.step == -1
    rep = replay(trace)
    assert rep.reproduced and rep.verdict == "violated" and rep.algebra["broken"]
    assert rep.algebra["lhs"] == trace.algebra["lhs"]
    text = render_replay(rep)
    assert "combine(a, a) vs a" in text and "the law is broken" in text
    assert not replay(trace, profile="sound").algebra["broken"]
    # an edited recorded side is an inconsistency, named
    doc = json.loads(path.read_text())
    doc["violation"]["algebra"]["lhs"] = doc["violation"]["algebra"]["rhs"]
    bad = tmp_path / "alg.json"
    bad.write_text(json.dumps(doc))
    code, _, err = run(capsys, "replay", bad)
    assert code == 2 and "$.violation.algebra.lhs" in err


def test_reachable_algebra_counterexample_reproduces_at_its_exchange() -> None:
    trace = load_trace(corpus_dir() / "authors-merge_commutative.json")
    rep = replay(trace)
    assert rep.reproduced and isinstance(trace.actions[rep.violated_at], Exchange)


# ----------------------------------------------------------- replay outcomes


def test_replay_json_reproduced_and_as_another_profile(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = corpus_dir() / "printed-no_permanent_deadlock.json"
    out = tmp_path / "r.json"
    code, text, _ = run(capsys, "replay", path, "--json", out, "--quiet")
    assert code == 0 and "reproduced" in text
    doc = json.loads(out.read_text())
    assert doc["reproduced"] is True and doc["verdict"] == "violated"
    assert doc["violated_at"] == doc["recorded_step"] == 29 and doc["digests_checked"]
    code, text, _ = run(capsys, "replay", path, "--profile", "sound", "--json", out, "--quiet")
    assert code == 1
    doc = json.loads(out.read_text())
    assert doc["reproduced"] is False and doc["verdict"] == "holds"
    assert doc["profile"] == "sound" and not doc["digests_checked"]
    assert any("re-expanded under sound" in n for n in doc["notes"])


def test_expiry_switched_back_on_fixes_the_deadlock(capsys: pytest.CaptureFixture[str]) -> None:
    path = corpus_dir() / "authors-expiry-off-no_permanent_deadlock.json"
    assert replay(load_trace(path)).reproduced
    code, out, _ = run(capsys, "replay", path, "--expiration", "1", "--quiet")
    assert code == 1 and "NOT reproduced: not violated" in out


def test_divergence_is_typed_one_line_exit_1(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    doc = json.loads((corpus_dir() / "printed-no_double_pick.json").read_text())
    doc["actions"][2]["robot"] = 1  # Heartbeat(0) -> Heartbeat(1): valid, but another run
    bad = tmp_path / "edited.json"
    bad.write_text(json.dumps(doc))
    with pytest.raises(ReplayDivergence) as info:
        load_trace(bad)
    err = info.value
    assert err.step == 2 and err.recorded == doc["digests"][2] and err.replayed != err.recorded
    assert err.field == "$.digests[2]"
    code, out, text = run(capsys, "replay", bad)
    assert code == 1 and out == ""
    (line,) = text.strip().splitlines()
    assert "replay diverges at step 2 (Heartbeat(1, d=1))" in line
    assert err.recorded in line and err.replayed in line


@pytest.mark.untraced
def test_user_rule_trace_needs_the_rule_named(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    rep = tmp_path / "r.json"
    rule = "mrtm.properties.examples:farther_keeps"
    run(capsys, "check", "--rule", rule, "--properties", "no_double_pick", "--budget", "10",
        "--json", rep, "--traces", tmp_path)  # fmt: skip
    path = json.loads(rep.read_text())["verdicts"][0]["trace"]
    trace = load_trace(path)
    assert trace.target == rule and not trace.verified  # nothing imported at load
    code, _, err = run(capsys, "replay", path)
    assert code == 2 and f"pass --rule {rule}" in err and len(err.strip().splitlines()) == 1
    code, out, _ = run(capsys, "replay", path, "--rule", rule, "--quiet")
    assert code == 0 and "reproduced" in out
    code, _, err = run(capsys, "replay", path, "--rule", "mrtm.properties.examples:nope")
    assert code == 2


@pytest.mark.parametrize(
    "argv, needle",
    [
        (["replay", "X", "--render", "out.jpg"], "--render takes a .png or .gif"),
        (["replay", "X", "--world", "sim", "--profile", "sound"], "model world only"),
        (["replay", "X", "--trace-out", "o.json"], "--trace-out saves a simulated run"),
        (["replay", "X", "--profile", "sond"], "available="),
        (["replay", "nope.json"], "no such file"),
        (["shrink", "X", "--budget", "0"], "--budget: must be a finite number above 0"),
        (["replay", "M"], "no actions; nothing to shrink"),
    ],
)
def test_user_errors_one_line(
    argv: list[str], needle: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = str(corpus_dir() / "printed-no_double_pick.json")
    argv = [path if a == "X" else a for a in argv]
    if argv[-1] == "M":
        argv = ["shrink", str(corpus_dir() / "printed-merge_idempotent.json")]
    argv = [str(tmp_path / a) if a.endswith((".jpg", "o.json")) else a for a in argv]
    code, _, err = run(capsys, *argv)
    assert code == 2, err
    assert needle in err and len(err.strip().splitlines()) == 1 and "Traceback" not in err


def test_validate_reports_each_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bad = tmp_path / "bad.json"
    bad.write_text("{}")
    good = corpus_dir() / "printed-no_double_pick.json"
    code, out, _ = run(capsys, "trace", "validate", good, bad)
    assert code == 1
    ok, no = out.strip().splitlines()
    assert ok.startswith("ok ") and "digests checked" in ok
    assert no.startswith("BAD ") and str(bad) in no


def test_itf_validator_catches_departures() -> None:
    trace = load_trace(corpus_dir() / "printed-no_double_pick.json")
    doc = to_itf(trace, verify_digests(trace, get_profile("printed")))
    assert itf_problems(doc) == []
    doc["states"][0]["robots"][0]["energy"] = 50.0
    doc["states"][1].pop("clock")
    doc["states"][2]["links"] = {"#set": [{"#tup": [1, 2]}], "#x": 1}
    problems = itf_problems(doc)
    assert any("is a real" in p for p in problems)
    assert any("are not vars" in p for p in problems)
    assert any("must be the only key" in p for p in problems)


@pytest.mark.slow
@pytest.mark.parametrize("key", sorted(SOURCES))
def test_every_trace_of_a_full_check_round_trips(
    key: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    profile, expiration = SOURCES[key]
    argv = ["check", "--profile", profile, "--json", tmp_path / "r.json", "--traces", tmp_path]
    if expiration is None:
        argv += ["--expiration", "off"]
    code, out, _ = run(capsys, *argv)
    assert code in (0, 1), out  # the verdicts are test_properties_check's business
    doc = json.loads((tmp_path / "r.json").read_text())
    written = [v["trace"] for v in doc["verdicts"] if "trace" in v]
    assert written
    for path in written:
        round_trip(Path(path), tmp_path, capsys)
