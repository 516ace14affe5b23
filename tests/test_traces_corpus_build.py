"""Building and checking a corpus outside the committed one.

:func:`~mrtm.traces.corpus.rebuild_corpus` turns ``mrtm check`` reports into
trace files and a manifest; here ``check`` is replaced by one that reports the
committed counterexamples (what a full-budget check found), so that the rebuild
is quick and deterministic and must give back the committed files and entries.
:func:`~mrtm.traces.corpus.check_corpus` is run on hand-made manifests to see
each way an entry can fail.
"""

from __future__ import annotations

import json
import re
import shutil
from pathlib import Path
from typing import Any

import pytest

from mrtm.cli import main
from mrtm.model import ConfigError
from mrtm.properties import load_manifest
from mrtm.properties.catalog import CATALOG
from mrtm.properties.check import Report, Verdict
from mrtm.traces import corpus
from mrtm.traces.corpus import (
    SIM_SOURCE,
    CorpusResult,
    check_corpus,
    corpus_dir,
    load_corpus_manifest,
)
from mrtm.traces.format import TraceError, load_trace
from mrtm.traces.replay import replay

COMMITTED = load_corpus_manifest()

#: (manifest key, property) pairs the stand-in check reports as violated, chosen so
#: that every path of the rebuild runs and every simulated replay is short: the
#: printed deadlock (the source of the simulator entries), a pure algebra
#: counterexample (no actions: no simulator verdict), a deadlock under expiry-off
#: (re-expanded with expiry back on; sound twice with the same threshold is one
#: entry) and one whose profile does not hold the property with expiry off either.
CHOSEN = {
    "printed": {"no_permanent_deadlock", "merge_idempotent"},
    "sound:expiration=off": {"no_permanent_deadlock"},
    "lww": {"no_double_pick", "owner_authority"},
    "cbaa:expiration=off": {"no_permanent_deadlock"},
}


def _own_entry(key: str, prop: str) -> dict[str, Any]:
    (e,) = [e for e in COMMITTED["entries"]
            if e["manifest_key"] == key and e["property"] == prop and "replay_as" not in e
            and e["why"].startswith("mrtm check")]  # fmt: skip
    return e


class CommittedCheck:
    """A stand-in for :func:`mrtm.properties.check` reporting the committed corpus."""

    def __init__(self) -> None:
        self.calls: list[tuple[str, float, Any]] = []
        self.expected = load_manifest()
        self.untraceable = {(u["manifest_key"], u["property"]): u["why"]
                            for u in COMMITTED["untraceable"]}  # fmt: skip

    def __call__(self, profile: str, budget: float, expiration: Any) -> Report:
        self.calls.append((profile, budget, expiration))
        (key,) = [k for k, src in corpus.SOURCES.items() if src == (profile, expiration)]
        verdicts = []
        for prop in CATALOG:
            if (key, prop) in self.untraceable:
                method, _, details = self.untraceable[key, prop].partition(": ")
                verdicts.append(Verdict(prop, "violated", method, 0.1, details))
            elif prop in CHOSEN[key]:
                e = _own_entry(key, prop)
                verdicts.append(Verdict(
                    prop, "violated", e["why"].split(": ", 1)[1], 0.1,
                    counterexample=load_trace(corpus_dir() / e["file"]),
                ))  # fmt: skip
            else:  # what a small budget leaves undecided
                verdicts.append(Verdict(prop, "unknown", "budget ran out", 0.1))
        return Report(profile, key, budget, "ci", verdicts)


def _timeless(entries: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The entries with the shrink's wall-clock time (in its summary) blanked."""
    return [{k: re.sub(r"in [0-9.]+s", "in -s", v) if k == "why" else v for k, v in e.items()}
            for e in entries]  # fmt: skip


def _without_version(path: Path) -> dict[str, Any]:
    doc: dict[str, Any] = json.loads(path.read_text())
    doc.pop("mrtm_version")
    return doc


def test_rebuild_gives_back_the_committed_traces_and_entries(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    fake = CommittedCheck()
    monkeypatch.setattr(corpus, "check", fake)
    monkeypatch.setattr(corpus, "SOURCES", {k: corpus.SOURCES[k] for k in CHOSEN})
    out = tmp_path / "new" / "corpus"
    code = main(["trace", "corpus", "--rebuild", str(out), "--budget", "2"])
    stdout = capsys.readouterr().out
    assert code == 0
    # one check per source, in order, with the budget and expiration asked for
    assert fake.calls == [("printed", 2.0, "default"), ("sound", 2.0, None),
                          ("lww", 2.0, "default"), ("cbaa", 2.0, None)]  # fmt: skip
    doc = json.loads((out / "manifest.json").read_text())
    assert stdout.strip() == f"wrote {len(doc['entries'])} entries to {out}"
    assert doc["format"] == 1 and "mrtm trace corpus --rebuild" in doc["doc"]

    # the traces: the check's counterexamples, then the simulator run and its shrink
    sim_run = SIM_SOURCE.replace(".json", "-sim-run.json")
    sim_shrunk = SIM_SOURCE.replace(".json", "-sim-run-shrunk.json")
    own = {corpus._name(k, p) + ".json" for k, props in CHOSEN.items() for p in props}
    assert own == {_own_entry(k, p)["file"] for k, props in CHOSEN.items() for p in props}
    written = {p.name for p in out.glob("*.json")} - {"manifest.json"}
    assert written == own | {sim_run, sim_shrunk}
    for name in sorted(written):
        assert _without_version(out / name) == _without_version(corpus_dir() / name), name

    # the entries: the committed ones of these traces (own, cross, simulator verdicts)
    want = [e for e in COMMITTED["entries"] if e["file"] in written]
    assert _timeless(doc["entries"]) == _timeless(want)
    assert doc["untraceable"] == [u for u in COMMITTED["untraceable"] if u["manifest_key"] in CHOSEN]
    # the algebra counterexample has no run: no simulator verdict
    idem = [e for e in doc["entries"] if e["file"] == "printed-merge_idempotent.json"]
    assert idem and all("sim" not in e for e in idem)
    # sound with expiry off: re-expanded once with expiry on, never as itself
    sound = [e for e in doc["entries"] if e["file"] == "sound-expiry-off-no_permanent_deadlock.json"]
    assert [(e.get("replay_as"), e.get("params")) for e in sound] == [
        (None, None), ("sound", {"expiration": 1})]  # fmt: skip
    # cbaa with expiry off: sound with expiry off deadlocks too, so it pins nothing
    cbaa = [e for e in doc["entries"] if e["file"] == "cbaa-expiry-off-no_permanent_deadlock.json"]
    assert [(e.get("replay_as"), e.get("params")) for e in cbaa] == [
        (None, None), ("cbaa", {"expiration": 1}), ("sound", {"expiration": 1})]  # fmt: skip

    # the rebuilt corpus passes its own check
    results = check_corpus(out)
    assert [r.line() for r in results if not r.ok] == []
    assert main(["trace", "corpus", "--dir", str(out)]) == 0
    last = capsys.readouterr().out.strip().splitlines()[-1]
    assert last == f"{len(results)}/{len(results)} corpus entries as expected"


def test_rebuild_without_the_printed_deadlock_says_so(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """Progress is called before each check and once at the end.  A check that did not
    find the printed deadlock (a small budget) leaves no run to simulate: the rebuild
    stops with one line saying why, and writes no manifest."""
    fake = CommittedCheck()
    monkeypatch.setattr(corpus, "check", fake)
    monkeypatch.setitem(CHOSEN, "printed", {"merge_idempotent"})
    monkeypatch.setattr(corpus, "SOURCES", {k: corpus.SOURCES[k] for k in ("printed", "lww")})
    calls: list[tuple[int, int]] = []
    with pytest.raises(ConfigError, match="found no no_permanent_deadlock counterexample"):
        corpus.rebuild_corpus(tmp_path, budget=1.0, progress=lambda d, n: calls.append((d, n)))
    assert calls == [(0, 2), (1, 2), (2, 2)]
    assert {p.name for p in tmp_path.iterdir()} == {
        "printed-merge_idempotent.json", "lww-no_double_pick.json", "lww-owner_authority.json"}
    out = tmp_path / "cli"
    assert main(["trace", "corpus", "--rebuild", str(out), "--budget", "1"]) == 2
    (err,) = capsys.readouterr().err.strip().splitlines()
    assert str(out / SIM_SOURCE) in err and "a larger --budget finds it" in err
    assert not (out / "manifest.json").exists()


def test_a_bmc_counterexample_gets_no_cross_entry() -> None:
    """A BMC trace is not made of whole iterations: it cannot be re-expanded under the
    profile that fixes its bug, so no cross entry pins that fix."""
    path = corpus_dir() / "authors-no_stale_resurrection.json"
    assert load_manifest()["sound"]["no_stale_resurrection"] == "holds"
    with pytest.raises(TraceError, match="not a sequence of whole iterations"):
        replay(load_trace(path), profile="sound")
    assert corpus._cross(path, "authors", "no_stale_resurrection", load_manifest()) == []


def test_entry_names() -> None:
    assert corpus._name("printed", "no_double_pick") == "printed-no_double_pick"
    assert corpus._name("authors:expiration=off", "owner_authority") == (
        "authors-expiry-off-owner_authority")  # fmt: skip
    assert corpus._name("rule:my mod:x", "p/q") == "rule-my-mod-x-p-q"


# ------------------------------------------------------------ checking a corpus


def _entry(file: str, expected: str, **more: Any) -> dict[str, Any]:
    return {"file": file, "manifest_key": "k", "property": "p", "expected": expected, **more}


def _corpus(folder: Path, *entries: dict[str, Any]) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "manifest.json").write_text(json.dumps({"entries": list(entries)}))
    return folder


def test_check_corpus_says_how_each_entry_fails(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    shutil.copy(corpus_dir() / "lww-no_double_pick.json", tmp_path)
    # the same run, recording its violation one step too early
    doc = json.loads((corpus_dir() / "lww-no_double_pick.json").read_text())
    assert doc["violation"]["step"] > 0
    doc["violation"]["step"] -= 1
    (tmp_path / "early.json").write_text(json.dumps(doc))
    folder = _corpus(
        tmp_path,
        _entry("lww-no_double_pick.json", "violated"),
        _entry("lww-no_double_pick.json", "holds", replay_as="sound"),
        _entry("lww-no_double_pick.json", "violated", replay_as="sound", params={"expiration": 2}),
        _entry("early.json", "violated"),
        _entry("gone.json", "violated"),
    )
    results = check_corpus(folder)
    assert [(r.ok, r.got) for r in results] == [
        (True, "violated"), (True, "holds"), (False, "holds"),
        (False, "violated elsewhere"), (False, "error"),
    ]  # fmt: skip
    assert results[0].replay is not None and results[0].replay.reproduced
    assert results[4].replay is None and "gone.json: $: no such file" in results[4].error
    lines = [r.line() for r in results]
    assert lines[0] == "ok  lww-no_double_pick.json: expected violated, got violated"
    assert lines[1] == "ok  lww-no_double_pick.json as sound: expected holds, got holds"
    assert lines[2] == ("BAD lww-no_double_pick.json as sound {'expiration': 2}: "
                        "expected violated, got holds")  # fmt: skip
    assert lines[3] == "BAD early.json: expected violated, got violated elsewhere"
    assert lines[4].startswith("BAD gone.json: expected violated, got ") and "no such file" in lines[4]

    assert main(["trace", "corpus", "--dir", str(folder)]) == 1
    out = capsys.readouterr().out.strip().splitlines()
    assert out == [*lines, "2/5 corpus entries as expected"]


def test_an_error_is_never_ok_even_when_expected() -> None:
    r = CorpusResult(_entry("x.json", "error"), None, "error", "x.json: $: empty file")
    assert not r.ok
    assert r.line() == "BAD x.json: expected error, got x.json: $: empty file"


@pytest.mark.parametrize(
    ("content", "why"),
    [(None, "No such file"), ("{not json", "Expecting property name")],
)
def test_an_unreadable_manifest_is_a_config_error(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], content: str | None, why: str
) -> None:
    if content is not None:
        (tmp_path / "manifest.json").write_text(content)
    with pytest.raises(ConfigError, match="cannot read the corpus manifest") as exc:
        load_corpus_manifest(tmp_path)
    assert str(exc.value).startswith(str(tmp_path / "manifest.json") + ": ")
    assert why in str(exc.value)
    assert main(["trace", "corpus", "--dir", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "cannot read the corpus manifest" in err and len(err.strip().splitlines()) == 1
