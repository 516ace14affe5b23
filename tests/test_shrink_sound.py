"""``mrtm shrink`` stays sound: every shrunk trace is a run the protocol can make.

For each shrunk trace, in every mode:

1. it is a protocol run: re-deriving its small steps from its own environment
   (:func:`mrtm.traces.environment.environment`: links, arrivals, silences and
   distances per iteration) with :func:`mrtm.model.iteration_steps` gives exactly
   its steps (a last iteration cut at the violation: a prefix of the re-derivation);
2. its violation reproduces under its own rule, at its last step;
3. it is no longer than the input;
4. replayed as ``sound`` (its environment re-expanded), the violation does not
   occur, for every setting in which ``properties/manifest.json`` says sound holds
   the property (with expiry switched off, sound still deadlocks).

The inputs: the printed deadlock, its 611-step simulated run, corpus traces of
other rules and properties, padded traces (random iterations, arrivals and
silences mixed in), and the counterexample of a user rule that never propagates
news (``eventual_consistency``).  A trace that is not a protocol run (a z3 BMC
trace) is refused when the protocol run of its environment does not violate.
The sweep over the whole corpus is ``slow``.
"""

from __future__ import annotations

import random
import re
import sys
from collections.abc import Iterator
from itertools import combinations
from pathlib import Path
from typing import Any

import pytest

from mrtm.cli import main
from mrtm.model import (
    ConfigError,
    Drain,
    Expire,
    Heartbeat,
    Model,
    Profile,
    Silence,
    get_profile,
)
from mrtm.properties import check, load_manifest
from mrtm.traces import shrink as shrink_module
from mrtm.traces.corpus import corpus_dir, load_corpus_manifest
from mrtm.traces.environment import Choice, environment, expand
from mrtm.traces.format import (
    Trace,
    TraceError,
    load_trace,
    verify_digests,
    with_actions,
    write_trace,
)
from mrtm.traces.replay import first_violation, monitor_for, replay, trace_profile
from mrtm.traces.shrink import MODES, ShrinkResult, protocol_problem, shrink

EXPECTED = load_manifest()
DEAF = "mrtm_test_deaf_rule:deaf"
DEAF_SOURCE = '''
from mrtm.model import MergeRule


def _deaf(ops, a, b, i, j, now):
    """Hears nothing: schedules never learn anything from a peer."""
    return a, b


deaf = MergeRule("deaf", _deaf, "BROKEN: hears nothing")
'''


# ------------------------------------------------------------------ helpers


def rederives(trace: Trace, profile: Profile) -> bool:
    """(1): the steps are exactly what the trace's own environment re-derives."""
    states = verify_digests(trace, profile)
    env = environment(trace, states)
    again, _ = expand(env, profile, trace.params, trace.initial)
    n = len(trace.actions)
    return tuple(again[:n]) == trace.actions and (len(again) == n) == env.complete


def sound_settings(trace: Trace) -> list[dict[str, Any] | None]:
    """The params under which the manifest says ``sound`` holds the trace's property."""
    off = trace.params.expiration is None
    out: list[dict[str, Any] | None] = []
    if EXPECTED["sound:expiration=off" if off else "sound"][trace.property] == "holds":
        out.append(None)
    if off and EXPECTED["sound"][trace.property] == "holds":
        out.append({"expiration": trace.threshold if trace.threshold is not None else 1})
    return out


def assert_sound(source: Trace, res: ShrinkResult, mode: str, rule: str | None = None) -> None:
    """(1)-(4) for the shrink ``res`` of ``source``."""
    profile = trace_profile(source, rule)
    small = res.trace
    assert res.mode == mode and res.minimal and small.property == source.property
    assert rederives(small, profile), small.actions  # (1)
    rep = replay(small, rule=rule)  # (2)
    assert rep.reproduced and rep.violated_at == len(small.actions) - 1
    assert len(small.actions) <= res.original <= len(source.actions)  # (3)
    settings = sound_settings(small)  # (4)
    assert settings, "sound holds every property with expiry on"
    for params in settings:
        assert replay(small, profile="sound", rule=rule, params=params).verdict == "holds", params


def padded(
    trace: Trace, profile: Profile, seed: int, extra: int = 10, silence: float = 0.0
) -> Trace:
    """``trace`` with ``extra`` random iterations (links, arrivals, silences) mixed in
    before its last one, cut at the first violation of its property.  The links
    avoid robots already silent, so the padded run is a protocol run itself."""
    env = environment(trace, verify_digests(trace, profile))
    rng = random.Random(seed)
    n = trace.params.n_robots
    pairs = list(combinations(range(n), 2))
    mon = monitor_for(trace, Model(trace.params, profile))
    for _ in range(200):
        envs = list(env.choices[:-1])
        for _ in range(extra):
            envs.insert(rng.randrange(len(envs) + 1), Choice(
                tuple(p for p in pairs if rng.random() < 0.5),
                frozenset(r for r in range(n) if rng.random() < 0.3),
                frozenset(r for r in range(n) if rng.random() < silence),
            ))  # fmt: skip
        envs.append(env.choices[-1])
        quiet: set[int] = set()
        for k, c in enumerate(envs):
            quiet |= c.silence
            envs[k] = Choice(tuple(lk for lk in c.links if not quiet & set(lk)),
                             c.arrivals, c.silence, c.drains, c.beats)  # fmt: skip
        acts, states = expand(env, profile, trace.params, trace.initial, envs)
        at = first_violation(mon, states, acts, trace.property)
        if at is not None and at >= len(trace.actions):
            return with_actions(trace, profile, acts[: at + 1], at)
    raise AssertionError(f"no padding of {trace.source} keeps {trace.property} violated")


def corpus(name: str) -> Trace:
    return load_trace(corpus_dir() / name)


@pytest.fixture(scope="module")
def deaf_trace(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Trace]:
    """The counterexample ``mrtm check`` finds for a rule that never merges anything."""
    folder = tmp_path_factory.mktemp("rule")
    (folder / "mrtm_test_deaf_rule.py").write_text(DEAF_SOURCE)
    with pytest.MonkeyPatch.context() as mp:
        mp.syspath_prepend(str(folder))
        v = check(DEAF, properties=["eventual_consistency"]).verdict(
            "eventual_consistency"
        )
        assert v.verdict == "violated" and v.counterexample is not None
        yield load_trace(write_trace(folder / "deaf.json", v.counterexample))
    sys.modules.pop("mrtm_test_deaf_rule", None)


# -------------------------------------------------------------------- tests

CORPUS = [
    "printed-no_permanent_deadlock.json",  # the printed deadlock
    "printed-no_permanent_deadlock-sim-run.json",  # its simulated run, 611 steps
    "authors-expiry-off-no_permanent_deadlock.json",  # expiry off: sound re-armed
    "authors-merge_associative.json",  # three robots, a merge law reached
    "lww-owner_authority.json",
    "printed-no_double_pick.json",
]


@pytest.mark.untraced
@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize("name", CORPUS)
def test_corpus_traces_shrink_to_protocol_runs(name: str, mode: str) -> None:
    source = corpus(name)
    assert protocol_problem(source, get_profile(source.target)) is None
    res = shrink(source, mode=mode)
    assert_sound(source, res, mode)
    if name.endswith("sim-run.json"):
        assert len(res.trace.actions) <= 40 < 600 < len(source.actions)


@pytest.mark.untraced
@pytest.mark.parametrize(
    "name, seed, silence, quiet, all_shorter",
    [
        ("authors-owner_authority.json", 6, 0.0, False, False),  # 140 steps
        ("printed-no_permanent_deadlock.json", 5, 0.05, True, False),  # robots fall silent
        ("lww-owner_authority.json", 8, 0.1, False, True),
        ("authors-merge_associative.json", 4, 0.05, False, True),  # three robots
    ],
)  # fmt: skip
def test_padded_traces_shrink_to_protocol_runs(
    name: str, seed: int, silence: float, quiet: bool, all_shorter: bool
) -> None:
    """Padding adds whole iterations, links, arrivals and silences: all of it may go,
    no mandated step may.  ``all`` starts with ``fair``'s round and goes on until a
    round removes nothing, never getting longer: at most as long as ``fair`` (for
    the last two, shorter)."""
    source = corpus(name)
    profile = get_profile(source.target)
    big = padded(source, profile, seed, silence=silence)
    assert protocol_problem(big, profile) is None and rederives(big, profile)
    assert any(isinstance(a, Silence) for a in big.actions) == quiet
    fair, every = shrink(big), shrink(big, mode="all")
    assert_sound(big, fair, "fair")
    assert_sound(big, every, "all")
    assert len(fair.trace.actions) < len(big.actions)
    assert (len(every.trace.actions) < len(fair.trace.actions)) == all_shorter
    assert every.tests > fair.tests


def test_all_is_one_minimal_over_iterations_and_choices_together() -> None:
    source = corpus("authors-owner_authority.json")
    profile = get_profile("authors")
    small = shrink(padded(source, profile, 10), mode="all").trace
    env = environment(small, verify_digests(small, profile))
    mon = monitor_for(small, Model(small.params, profile))
    atoms = shrink_module.atoms_of(env.choices)
    for k, atom in enumerate(atoms):
        less = shrink_module.choices_of(atoms[:k] + atoms[k + 1 :])
        acts, states = expand(env, profile, small.params, small.initial, less)
        at = first_violation(mon, states, acts, small.property)
        assert at is None or at + 1 > len(small.actions), atom


@pytest.mark.parametrize("mode", MODES)
def test_a_user_rule_eventual_consistency_counterexample(
    deaf_trace: Trace, mode: str, tmp_path: Path
) -> None:
    """The rule hears nothing, so linked robots never agree.  The shrunk trace keeps
    every robot's turn: replayed as sound (same links), the robots do agree."""
    profile = trace_profile(deaf_trace, DEAF)
    big = padded(deaf_trace, profile, 3, extra=8)
    for source in (deaf_trace, big):
        res = shrink(source, rule=DEAF, mode=mode)
        assert_sound(source, res, mode, rule=DEAF)
        assert res.trace.target == DEAF
    assert len(res.trace.actions) < len(big.actions)


def test_deleting_mandated_steps_gives_no_protocol_run(deaf_trace: Trace) -> None:
    """What ``--mode all`` used to return: the deaf counterexample without its Expire,
    Drain and Heartbeat steps.  It still "violates" under the deaf rule, but it is no
    run of the protocol, and the check above says so."""
    profile = trace_profile(deaf_trace, DEAF)
    upto = deaf_trace.actions[: deaf_trace.step + 1]  # (a lasso goes on past its violation)
    keep = [a for a in upto if not isinstance(a, Expire | Drain | Heartbeat)]
    short = with_actions(deaf_trace, profile, keep, len(keep) - 1)
    assert replay(short, rule=DEAF).reproduced
    assert not rederives(short, profile)
    problem = protocol_problem(short, profile)
    assert problem is not None and re.match(r"step \d+ is \w+\(.*\) where the protocol", problem)
    with pytest.raises(TraceError, match="not a sequence of whole iterations"):
        replay(short, profile="sound", rule=DEAF)  # no environment to re-target


@pytest.mark.parametrize("mode", MODES)
def test_a_trace_with_a_mandated_step_deleted_is_shrunk_from_its_protocol_run(
    mode: str,
) -> None:
    source = corpus("printed-no_double_pick.json")
    profile = get_profile("printed")
    k = source.actions.index(Drain(1, 0.0))
    hand = with_actions(source, profile, source.actions[:k] + source.actions[k + 1 :],
                        len(source.actions) - 2)  # fmt: skip
    assert replay(hand).reproduced and not rederives(hand, profile)
    res = shrink(hand, mode=mode)
    (note,) = res.notes
    assert note.startswith(f"not a run of the protocol (step {k} is ")
    assert f"({len(source.actions)} steps up to the violation)" in note
    assert res.trace.actions == source.actions  # the Drain is back; nothing else can go
    assert rederives(res.trace, profile) and replay(res.trace).reproduced


@pytest.mark.parametrize("mode", MODES)
def test_a_bmc_trace_is_refused(
    mode: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """z3's BMC trace interleaves small steps freely: robot 1 expires and merges before
    robot 0 has taken its turn.  In the protocol's order, its links do not give the
    stale resurrection, so there is no protocol run to return."""
    name = "authors-no_stale_resurrection.json"
    source = corpus(name)
    assert replay(source).reproduced and not rederives(source, get_profile("authors"))
    with pytest.raises(ConfigError, match="no protocol run to shrink to"):
        shrink(source, mode=mode)
    out = tmp_path / "small.json"
    assert main(["shrink", str(corpus_dir() / name), "--mode", mode, "-o", str(out)]) == 2
    _, err = capsys.readouterr()
    assert err.count("\n") == 1 and "not a run of the protocol (step 1 is Tick()" in err
    assert not out.exists()


def test_the_result_is_rechecked(monkeypatch: pytest.MonkeyPatch) -> None:
    """A result that fails the re-check (only a rule that is not a function of its
    inputs could give one) is an error, never a written trace."""
    monkeypatch.setattr(shrink_module, "protocol_problem", lambda trace, profile: "step 0 is X")
    with pytest.raises(ConfigError, match=r"fails its re-check \(step 0 is X\)"):
        shrink(corpus("printed-no_double_pick.json"))


def test_help_says_what_the_modes_keep(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["shrink", "--help"]) == 0
    text = " ".join(capsys.readouterr().out.split())
    assert "run the protocol can make" in text and "never deletes a small step" in text
    assert "--mode {fair,all}" in text and "Both return protocol runs" in text


# ------------------------------------------------------------- the sweep


def _corpus_files() -> list[str]:
    files = {e["file"] for e in load_corpus_manifest()["entries"]}
    return sorted(f for f in files if corpus(f).actions)


@pytest.mark.slow
@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize("name", _corpus_files())
def test_every_corpus_trace_shrinks_soundly(name: str, mode: str) -> None:
    source = corpus(name)
    profile = get_profile(source.target)
    traces = [source]
    if rederives(source, profile):
        traces += [padded(source, profile, seed, silence=0.05) for seed in range(3)]
    for trace in traces:
        if not rederives(trace, profile):
            with pytest.raises(ConfigError, match="no protocol run to shrink to"):
                shrink(trace, mode=mode)
            continue
        assert_sound(trace, shrink(trace, mode=mode), mode)
