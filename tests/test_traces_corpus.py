"""The committed corpus: every entry replays to its expected verdict.

A change that makes a known bug disappear (an ``expected: violated`` entry stops
reproducing) or brings a fixed one back (an ``expected: holds`` entry, the same
environment under a profile that fixes the bug, starts violating) fails here.
"""

from __future__ import annotations

import pytest

from mrtm.properties import load_manifest
from mrtm.properties.catalog import CLAUSES
from mrtm.traces.corpus import SOURCES, check_corpus, corpus_dir, load_corpus_manifest
from mrtm.traces.format import load_trace

RESULTS = check_corpus()


@pytest.mark.parametrize("result", RESULTS, ids=[r.line().split(":")[0][4:] for r in RESULTS])
def test_corpus_entry(result) -> None:
    assert result.ok, result.line()


def test_every_violation_of_the_built_in_profiles_is_in_the_corpus() -> None:
    manifest = load_corpus_manifest()
    covered = {(e["manifest_key"], e["property"]) for e in manifest["entries"]
               if e["expected"] == "violated" and "replay_as" not in e}  # fmt: skip
    untraceable = {(u["manifest_key"], u["property"]) for u in manifest["untraceable"]}
    expected = load_manifest()
    # the clause lemmas' counterexamples are one- or two-step replays from a state z3
    # built (tests/test_clauses.py replays every one); the corpus holds the runs
    wanted = {(key, prop) for key in expected for prop, v in expected[key].items()
              if v == "violated" and prop not in CLAUSES}  # fmt: skip
    assert wanted <= covered | untraceable, sorted(wanted - covered - untraceable)
    assert set(SOURCES) == {key for key, _ in wanted}
    # what no trace can show is only a 'sometimes' witness, with its reason
    assert {p for _, p in untraceable} == {"expiry_happens"}
    assert all(u["why"] for u in manifest["untraceable"])


@pytest.mark.untraced
def test_cross_entries_pin_the_fixes() -> None:
    """Every cross entry replays under a profile the manifest says holds the property."""
    expected = load_manifest()
    cross = [e for e in load_corpus_manifest()["entries"] if "replay_as" in e]
    assert len(cross) >= 15
    for e in cross:
        trace = load_trace(corpus_dir() / e["file"])
        off = trace.params.expiration is None and not e.get("params", {}).get("expiration")
        key = e["replay_as"] + (":expiration=off" if off else "")
        assert expected[key][e["property"]] == "holds" and e["expected"] == "holds", e


def test_corpus_files_are_all_listed() -> None:
    files = {p.name for p in corpus_dir().glob("*.json")} - {"manifest.json"}
    listed = {e["file"] for e in load_corpus_manifest()["entries"]}
    assert files == listed


SIM = [e for e in load_corpus_manifest()["entries"] if "sim" in e]


@pytest.mark.slow
@pytest.mark.parametrize("entry", SIM, ids=[e["file"] for e in SIM])
def test_corpus_entry_in_the_simulator_world(entry) -> None:
    from mrtm.traces.corpus import sim_verdict

    assert sim_verdict(load_trace(corpus_dir() / entry["file"])) == entry["sim"]
