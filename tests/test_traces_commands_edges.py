"""The trace subcommands' less travelled paths: JUnit failures, the hints after a drift,
``--expiration off``, GIF output, shrink notes, ``mrtm trace`` alone."""

from __future__ import annotations

import json
import xml.etree.ElementTree as ET
from dataclasses import replace
from pathlib import Path

import pytest
from PIL import Image

from mrtm.cli import main
from mrtm.properties.check import DEFAULT_BUDGET, Report, Verdict
from mrtm.traces.corpus import corpus_dir
from mrtm.traces.format import load_trace


def run(capsys: pytest.CaptureFixture[str], *argv: object) -> tuple[int, str, str]:
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def _report(budget: float) -> Report:
    """A printed report: a violation with its trace (as the manifest expects) and an
    undecided witness (the manifest expects it to hold)."""
    trace = load_trace(corpus_dir() / "printed-no_double_pick.json")
    return Report("printed", "printed", budget, "ci", [
        Verdict("no_double_pick", "violated", "BFS pair, depth 2", 0.5, "two <picks> & one task",
                counterexample=trace),
        Verdict("recharge_happens", "unknown", "not witnessed within the budget", 0.25,
                "Hypothesis (ci, n=3): 0 schedules"),
    ], seconds=0.75)  # fmt: skip


@pytest.mark.parametrize("budget", [DEFAULT_BUDGET, 10.0])
def test_a_drift_fails_its_junit_case_and_says_why(
    budget: float, tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:  # fmt: skip
    asked = []

    def fake_check(target: str, **kw: object) -> Report:
        asked.append((target, kw))
        return _report(budget)

    import mrtm.properties

    monkeypatch.setattr(mrtm.properties, "check", fake_check)  # run_check imports it
    junit, rep, traces = tmp_path / "r.xml", tmp_path / "r.json", tmp_path / "t"
    code, out, _ = run(capsys, "check", "--profile", "printed", "--budget", budget,
                       "--junit", junit, "--json", rep, "--traces", traces)  # fmt: skip
    assert code == 1
    assert asked == [("printed", {"properties": None, "budget": budget, "settings": "ci",
                                  "expiration": "default"})]  # fmt: skip
    lines = out.splitlines()
    assert lines[0] == f"mrtm check printed (manifest printed, budget {budget:g}s, settings ci)"
    written = traces / "printed-no_double_pick.json"
    assert lines[1].split() == ["no_double_pick", "violated", "0.50s", "BFS", "pair,", "depth", "2"]
    assert lines[2].split() == ["trace:", str(written)]
    assert lines[3].split()[:3] == ["recharge_happens", "unknown", "0.25s"]
    assert lines[3].endswith("not witnessed within the budget  (expected holds)")
    assert lines[4] == "1/2 verdicts as expected in 0.8s"
    # whatever the cap, only the undecided verdict can explain a drift of this kind
    assert lines[5].strip() == (
        f"some verdicts are 'unknown': the time cap ({budget:g}s) stopped a search before "
        "its count budget; the verdicts do not depend on the machine, only on finishing "
        "(a larger --budget decides them)")  # fmt: skip
    assert len(lines) == 6
    original = load_trace(corpus_dir() / "printed-no_double_pick.json")
    assert load_trace(written) == replace(original, source=str(written))

    suite = ET.parse(junit).getroot()
    assert suite.tag == "testsuite" and suite.get("name") == "mrtm check printed"
    assert (suite.get("tests"), suite.get("failures"), suite.get("time")) == ("2", "1", "0.750")
    ok, bad = suite.findall("testcase")
    assert ok.get("name") == "no_double_pick" and ok.get("classname") == "mrtm.check.printed"
    assert ok.find("failure") is None
    assert ok.find("system-out").text == "BFS pair, depth 2\ntwo <picks> & one task"
    assert ok.find("system-err").text == f"trace: {written}"
    assert bad.get("name") == "recharge_happens" and bad.get("time") == "0.250"
    assert bad.find("failure").get("message") == "expected holds, got unknown"
    assert bad.find("failure").text == "Hypothesis (ci, n=3): 0 schedules"
    assert bad.find("system-err") is None

    doc = json.loads(rep.read_text())
    by = {v["property"]: v for v in doc["verdicts"]}
    assert by["no_double_pick"]["expected"] == "violated"
    assert by["no_double_pick"]["trace"] == str(written)
    assert by["recharge_happens"]["expected"] == "holds" and "trace" not in by["recharge_happens"]


def test_expiration_off_is_the_recorded_run_and_a_threshold_fixes_it(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """The sound deadlock was found with expiry off: ``--expiration off`` is the trace's
    own parameters (digests checked, reproduced); a threshold switches expiry on."""
    path = corpus_dir() / "sound-expiry-off-no_permanent_deadlock.json"
    assert load_trace(path).params.expiration is None
    off, on = tmp_path / "off.json", tmp_path / "on.json"
    code, out, _ = run(capsys, "replay", path, "--expiration", "off", "--json", off, "--quiet")
    assert code == 0 and "note:" not in out
    doc = json.loads(off.read_text())
    assert doc["reproduced"] and doc["digests_checked"] and doc["notes"] == []
    assert doc["violated_at"] == doc["recorded_step"]
    code, out, _ = run(capsys, "replay", path, "--expiration", "1", "--json", on, "--quiet")
    assert code == 1
    doc = json.loads(on.read_text())
    assert doc["verdict"] == "holds" and not doc["digests_checked"]
    assert "replayed as sound with {'expiration': 1}" in doc["notes"][0]


def test_expiration_off_re_expands_a_trace_made_with_expiry_on(
    capsys: pytest.CaptureFixture[str],
) -> None:
    path = corpus_dir() / "authors-owner_authority.json"
    assert load_trace(path).params.expiration is not None
    code, out, _ = run(capsys, "replay", path, "--expiration", "off", "--quiet")
    assert code == 0  # the authority bug does not need expiry
    assert "note: replayed as authors with {'expiration': None}" in out


def test_replay_renders_a_gif(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    gif = tmp_path / "sub" / "owner.GIF"  # the suffix in any case; the folder is created
    code, out, _ = run(capsys, "replay", corpus_dir() / "lww-owner_authority.json",
                       "--render", gif, "--frames", "2", "--quiet")  # fmt: skip
    assert code == 0
    assert out.strip().splitlines()[-1] == f"wrote {gif}"
    assert gif.read_bytes()[:6] in (b"GIF87a", b"GIF89a")
    with Image.open(gif) as im:
        assert im.format == "GIF" and im.n_frames >= 2


def test_shrink_refuses_a_trace_that_is_not_a_protocol_run(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A BMC trace is not made of whole iterations, and the protocol run of its links
    does not violate: there is no protocol run to shrink it to (shrinking used to
    fall back to deleting single small steps, which returned no protocol run)."""
    source = corpus_dir() / "authors-no_stale_resurrection.json"
    out = tmp_path / "small.json"
    code, text, err = run(capsys, "shrink", source, "-o", out)
    assert (code, text) == (2, "")
    assert err.count("\n") == 1 and "not a run of the protocol (step 1 is Tick()" in err
    assert err.rstrip().endswith("no protocol run to shrink to")
    assert not out.exists()


def test_trace_without_an_action_prints_its_help_and_exits_2(
    capsys: pytest.CaptureFixture[str],
) -> None:
    code, out, _ = run(capsys, "trace")
    assert code == 2
    assert out.startswith("usage: mrtm trace")
    for action in ("show", "export", "validate", "corpus"):
        assert f"    {action} " in out
