"""The Quint export, and Quint's traces brought back (issue 14).

The ``quint run`` tests skip, with the reason, where Quint is missing (``.ci/run``
installs it with npm where it can); the import is tested on a committed Quint trace
(tests/data/README.md) everywhere."""

from __future__ import annotations

import dataclasses
import json
import shutil
import subprocess
from pathlib import Path

import pytest

from mrtm.cli import main
from mrtm.model import ConfigError, get_profile
from mrtm.reference_impl.statespace import standard_params
from mrtm.tools.quint import SAFETY, quint_spec
from mrtm.traces.format import TraceError
from mrtm.traces.itf import load_itf

DATA = Path(__file__).parent / "data" / "quint-printed-pair.itf.json"


def _quint_missing() -> str | None:
    if shutil.which("quint") is None:
        return "quint not found (npm install -g @informalsystems/quint)"
    r = subprocess.run(["quint", "--version"], capture_output=True, text=True, check=False)
    return None if r.returncode == 0 else f"quint does not start: {r.stderr.strip()[-120:]}"


needs_quint = pytest.mark.skipif(_quint_missing() is not None, reason=f"{_quint_missing()}")


def test_the_spec_is_the_rule_printed() -> None:
    a = quint_spec(get_profile("sound"), standard_params(2, 1), (1.0, 1.0)).source
    assert a == quint_spec(get_profile("sound"), standard_params(2, 1), (1.0, 1.0)).source
    assert a != quint_spec(get_profile("printed"), standard_params(2, 1), (1.0, 1.0)).source
    assert "pure def merge_0_1(w: W, now: int): W" in a
    assert all(f"val inv_{p} = " in a for p in SAFETY)
    with pytest.raises(ConfigError, match="without drain"):
        quint_spec(get_profile("sound"), dataclasses.replace(
            standard_params(2, 1), gamma=0.5), (1.0, 1.0))  # fmt: skip


def test_quints_trace_imports_and_replays(tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    trace = load_itf(json.loads(DATA.read_text()), str(DATA))
    assert (trace.target, trace.property, trace.method) == ("printed", "no_double_pick", "quint")
    assert main(["replay", str(DATA)]) == 0
    assert "reproduced" in capsys.readouterr().out
    out = tmp_path / "t.json"
    assert main(["trace", "import", str(DATA), "-o", str(out)]) == 0
    assert main(["replay", str(out)]) == 0


def _broken(edit):  # type: ignore[no-untyped-def]
    doc = json.loads(DATA.read_text())
    edit(doc)
    return doc


@pytest.mark.parametrize(
    ("edit", "where", "why"),
    [
        (lambda d: d["states"][1]["I"].__setitem__(0, {"#bigint": "3"}), "$.states[1].I[0]",
         "the two models disagree"),
        (lambda d: d["states"][0]["meta"].__setitem__("profile", "mine"), "profile",
         "not a built-in profile"),
        (lambda d: d["states"][2]["env"].__setitem__("links", [1]), "$.states[2].env.links[0]",
         "not a bool"),
        (lambda d: d["states"][2]["env"].__setitem__("silent", {"#bigint": "9"}), "silent",
         "not a robot"),
        (lambda d: d["states"][2]["bad"].__setitem__("#set", []), "$.states", "no violation"),
        (lambda d: d["states"][0].pop("meta"), "$.states[0]", "no 'meta'"),
        (lambda d: d["states"][0]["meta"].__setitem__("robots", {"#bigint": "x"}), "robots",
         "not an integer"),
        # other choices than Quint made: mrtm's model reaches another state
        (lambda d: d["states"][2]["env"].__setitem__("links", [False]), "$.states[2]",
         "the two models disagree"),
    ],
)  # fmt: skip
def test_a_bad_quint_trace_is_one_line(edit, where, why) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(TraceError) as err:
        load_itf(_broken(edit), "q.itf.json")
    assert where in err.value.field and why in str(err.value)
    assert "\n" not in str(err.value)


def _quint_run(spec: Path, module: str, out: Path, seed: int = 11) -> subprocess.CompletedProcess:  # type: ignore[type-arg]
    cmd = ["quint", "run", str(spec), "--main", module, "--backend", "typescript",
           "--seed", str(seed), "--max-samples", "200", "--max-steps", "10",
           "--invariants", *(f"inv_{p}" for p in SAFETY), "--out-itf", str(out)]  # fmt: skip
    return subprocess.run(cmd, capture_output=True, text=True, check=False, timeout=600)


@needs_quint
def test_quint_finds_printeds_double_pick_and_it_replays(tmp_path) -> None:  # type: ignore[no-untyped-def]
    spec = tmp_path / "p.qnt"
    args = ["export", "--quint", "--profile", "printed", "--robots", "2", "--distances", "1,1"]
    assert main([*args, "-o", str(spec)]) == 0
    r = _quint_run(spec, "mrtm_printed_n2", tmp_path / "out.itf.json")
    assert r.returncode != 0 and "violation" in r.stdout + r.stderr
    trace = load_itf(json.loads((tmp_path / "out.itf.json").read_text()), "out.itf.json")
    assert trace.property in ("no_double_pick", "owner_authority")
    assert main(["replay", str(tmp_path / "out.itf.json")]) == 0


@pytest.mark.slow
@needs_quint
@pytest.mark.parametrize("profile", ["sound", "authors"])
def test_quint_finds_no_violation_of_sound_and_authors(profile, tmp_path) -> None:  # type: ignore[no-untyped-def]
    spec = tmp_path / "s.qnt"
    args = ["export", "--quint", "--profile", profile, "--robots", "2", "--distances", "1,1"]
    assert main([*args, "-o", str(spec)]) == 0
    r = _quint_run(spec, f"mrtm_{profile}_n2", tmp_path / "out.itf.json")
    assert r.returncode == 0, r.stdout + r.stderr


def test_cli_export_quint_errors(tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    assert main(["export", "--quint", "--spin"]) == 2
    assert "go with --promela" in capsys.readouterr().err
    assert main(["export", "--quint", "--promela"]) == 2
    assert main(["export", "--quint", "-o", str(tmp_path)]) == 2
    assert "is a folder" in capsys.readouterr().err
