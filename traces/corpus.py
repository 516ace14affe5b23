"""The committed corpus of counterexamples and its manifest of expected verdicts.

``traces/corpus/`` holds traces written by ``mrtm check`` for every property
violation the built-in profiles exhibit (properties/manifest.json), and
``manifest.json`` says what replaying each one must give:

- ``expected: violated`` for the profile that produced it: if a change to the
  model makes the known bug disappear, the replay stops reproducing it;
- *cross* entries (``replay_as`` another profile, or other ``params``) that
  replay the same environment under a profile that fixes the bug, with
  ``expected: holds``: if the fixed bug returns, they fail;
- ``untraceable`` lists the violations no finite trace can show (a "sometimes"
  witness that a z3 proof says can never fire), with the reason;
- ``sim`` on an entry records what replaying it in the simulator world gives
  (``mrtm replay --world sim``: verdict and iteration), checked by a slow test.

:func:`check_corpus` replays every entry; ``tests/test_traces_corpus.py`` runs
it, and ``mrtm trace corpus`` prints it.  :func:`rebuild_corpus` regenerates the
corpus with ``mrtm check`` (``mrtm trace corpus --rebuild DIR``).
"""

from __future__ import annotations

import json
import re
from collections.abc import Callable
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

from mrtm.model import ConfigError
from mrtm.properties import check, load_manifest

from .format import TraceError, load_trace, write_document, write_trace
from .replay import Replay, replay

MANIFEST = "manifest.json"

#: The manifest keys whose violations the corpus covers, and how to check them.
SOURCES: dict[str, tuple[str, Any]] = {
    "printed": ("printed", "default"),
    "authors": ("authors", "default"),
    "authors:expiration=off": ("authors", None),
    "sound:expiration=off": ("sound", None),
    "lww": ("lww", "default"),
    "cbaa": ("cbaa", "default"),
    "cbaa:expiration=off": ("cbaa", None),
    "authors_noexp": ("authors_noexp", "default"),
}


def corpus_dir() -> Path:
    return Path(str(resources.files("mrtm.traces").joinpath("corpus")))


def load_corpus_manifest(folder: Path | None = None) -> dict[str, Any]:
    path = (folder or corpus_dir()) / MANIFEST
    try:
        data: dict[str, Any] = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise ConfigError(f"{path}: cannot read the corpus manifest ({exc})") from None
    return data


@dataclass
class CorpusResult:
    entry: dict[str, Any]
    replay: Replay | None
    got: str
    error: str = ""

    @property
    def ok(self) -> bool:
        return not self.error and self.got == self.entry["expected"]

    def line(self) -> str:
        e = self.entry
        how = e.get("replay_as", "")
        if e.get("params"):
            how += f" {e['params']}"
        how = f" as {how.strip()}" if how else ""
        mark = "ok " if self.ok else "BAD"
        got = self.error or self.got
        return f"{mark} {e['file']}{how}: expected {e['expected']}, got {got}"


def check_corpus(folder: Path | None = None) -> list[CorpusResult]:
    """Replay every corpus entry; one result per entry."""
    folder = folder or corpus_dir()
    out = []
    for e in load_corpus_manifest(folder)["entries"]:
        try:
            trace = load_trace(folder / e["file"])
            rep = replay(trace, profile=e.get("replay_as"), params=e.get("params"))
        except TraceError as exc:
            out.append(CorpusResult(e, None, "error", str(exc)))
            continue
        got = rep.verdict
        if e["expected"] == "violated" and not rep.reproduced:
            got = "holds" if rep.verdict == "holds" else "violated elsewhere"
        out.append(CorpusResult(e, rep, got))
    return out


def _name(key: str, prop: str) -> str:
    return re.sub(
        r"[^A-Za-z0-9_.-]+", "-", f"{key}-{prop}".replace(":expiration=off", "-expiry-off")
    )


def rebuild_corpus(
    folder: Path,
    budget: float = 45.0,
    progress: Callable[[int, int], None] | None = None,
) -> dict[str, Any]:
    """Run ``mrtm check`` on every source key and write the corpus and its manifest."""
    folder.mkdir(parents=True, exist_ok=True)
    expected = load_manifest()
    entries: list[dict[str, Any]] = []
    untraceable: list[dict[str, Any]] = []
    for done, (key, (profile, expiration)) in enumerate(SOURCES.items()):
        if progress is not None:
            progress(done, len(SOURCES))
        report = check(profile, budget=budget, expiration=expiration)
        for v in report.verdicts:
            if v.verdict != "violated":
                continue
            if v.counterexample is None:
                untraceable.append(
                    {"manifest_key": key, "property": v.property, "why": f"{v.method}: {v.details}"}
                )
                continue
            file = _name(key, v.property) + ".json"
            write_trace(folder / file, v.counterexample)
            entries.append(
                {"file": file, "manifest_key": key, "property": v.property, "expected": "violated",
                 "why": f"mrtm check --profile {profile}"
                        + (" --expiration off" if expiration is None else "") + f": {v.method}"}
            )  # fmt: skip
            entries += _cross(folder / file, key, v.property, expected)
    if progress is not None:
        progress(len(SOURCES), len(SOURCES))
    entries += sim_entries(folder, expected)
    add_sim_verdicts(folder, entries)
    doc = {
        "format": 1,
        "doc": "Committed counterexamples and what replaying each must give (see "
        "docs/traces.md). Rebuild with: mrtm trace corpus --rebuild traces/corpus",
        "entries": entries,
        "untraceable": untraceable,
    }
    write_document(folder / MANIFEST, doc)
    return doc


def sim_verdict(trace: Any) -> dict[str, Any]:
    """What replaying ``trace`` in the simulator gives: verdict and iteration."""
    from .physical import replay_sim

    rep = replay_sim(trace)
    return {"verdict": rep.verdict, "iteration": rep.physical["violated_at_iteration"]}  # type: ignore[index]


def add_sim_verdicts(folder: Path, entries: list[dict[str, Any]]) -> None:
    """Record, on each own-profile entry with a run, what the simulator world gives."""
    for e in entries:
        if "replay_as" in e:
            continue
        trace = load_trace(folder / e["file"])
        if trace.actions:
            e["sim"] = sim_verdict(trace)


#: The trace whose simulator run is cut into the corpus (a long trace to shrink).
SIM_SOURCE = "printed-no_permanent_deadlock.json"


def sim_entries(folder: Path, expected: dict[str, dict[str, str]]) -> list[dict[str, Any]]:
    """A simulator run of ``SIM_SOURCE`` cut at its violation, and that run shrunk."""
    from .physical import replay_sim, run_as_trace
    from .shrink import shrink

    source = folder / SIM_SOURCE
    if not source.exists():  # a check with a small budget may not find that deadlock
        raise ConfigError(
            f"{source}: the printed check found no no_permanent_deadlock counterexample, "
            "and the simulator entries are cut from its run (a larger --budget finds it)"
        )
    rep = replay_sim(load_trace(source))
    run = write_trace(folder / SIM_SOURCE.replace(".json", "-sim-run.json"), run_as_trace(rep))
    small = shrink(load_trace(run))
    shrunk = write_trace(folder / SIM_SOURCE.replace(".json", "-sim-run-shrunk.json"), small.trace)
    out = []
    for path, why in (
        (run, f"the simulator run of {SIM_SOURCE} (mrtm replay --world sim --trace-out), "
              f"cut after its violation: {len(rep.actions[: rep.violated_at or 0]) + 1} steps"),
        (shrunk, f"that run shrunk: {small.summary()}"),
    ):  # fmt: skip
        trace = load_trace(path)
        out.append({"file": path.name, "manifest_key": "printed", "property": trace.property,
                    "expected": "violated", "why": why})  # fmt: skip
        out += _cross(path, "printed", trace.property, expected)
    return out


def _cross(
    path: Path, key: str, prop: str, expected: dict[str, dict[str, str]]
) -> list[dict[str, Any]]:
    """Entries replaying a trace's environment under the profiles that fix its bug."""
    trace = load_trace(path)
    off = trace.params.expiration is None
    out = []
    targets: list[tuple[str, dict[str, Any] | None]] = [("sound", None)]
    if off:  # expiry switched back on, with the scenario's threshold
        threshold = trace.threshold if trace.threshold is not None else 1
        targets += [(trace.target, {"expiration": threshold}), ("sound", {"expiration": threshold})]
    seen = set()
    for profile, params in targets:
        if (profile == trace.target and params is None) or (profile, str(params)) in seen:
            continue
        seen.add((profile, str(params)))
        exp_key = profile + (":expiration=off" if off and params is None else "")
        want = expected.get(exp_key, {}).get(prop)
        if want != "holds":
            continue  # only a profile proved or searched to hold it pins the fix
        try:
            rep = replay(trace, profile=profile, params=params)
        except TraceError:  # not a sequence of whole iterations (a BMC trace): no re-expansion
            continue
        entry: dict[str, Any] = {"file": path.name, "manifest_key": key, "property": prop,
                                 "replay_as": profile, "expected": rep.verdict}  # fmt: skip
        if params:
            entry["params"] = params
        entry["why"] = f"{exp_key} holds {prop} (properties/manifest.json)" + (
            "" if rep.verdict == "holds" else "; BUT THIS REPLAY VIOLATES IT"
        )
        out.append(entry)
    return out
