"""``mrtm shrink``: ddmin brings padded traces back to short ones, same violation."""

from __future__ import annotations

import random
from itertools import combinations
from pathlib import Path

import pytest

from mrtm.cli import main
from mrtm.model import Model, Tick, get_profile
from mrtm.traces.corpus import corpus_dir
from mrtm.traces.environment import Choice, environment, expand
from mrtm.traces.format import Trace, load_trace, verify_digests, with_actions, write_trace
from mrtm.traces.replay import first_violation, monitor_for, replay
from mrtm.traces.shrink import atoms_of, choices_of, ddmin, shrink


def test_ddmin_finds_the_two_culprits() -> None:
    items = list(range(40))
    tests = []

    def test(c: list[int]) -> list[int] | None:
        tests.append(c)
        return c if {3, 31} <= set(c) else None

    out, minimal = ddmin(items, lambda xs: list(range(len(xs))), test)
    assert out == [3, 31] and minimal and len(tests) < 100


def test_ddmin_keeps_pinned_items() -> None:
    out, _ = ddmin(list(range(10)), lambda xs: [k for k, x in enumerate(xs) if x % 2],
                   lambda c: c if 5 in c else None)  # fmt: skip
    assert out == [0, 2, 4, 5, 6, 8]


def padded(name: str, seed: int, extra: int = 25) -> Trace:
    """A corpus trace with ``extra`` random iterations (links, arrivals) mixed in before
    its last iteration, still violating its property no earlier than that iteration."""
    trace = load_trace(corpus_dir() / name)
    profile = get_profile(trace.target)
    env = environment(trace, verify_digests(trace, profile))
    rng = random.Random(seed)
    n = trace.params.n_robots
    pairs = list(combinations(range(n), 2))
    while True:
        envs: list[Choice] = [*env.choices[:-1]]
        for _ in range(extra):
            links = tuple(p for p in pairs if rng.random() < 0.5)
            envs.insert(rng.randrange(len(envs) + 1),
                        Choice(links, frozenset(r for r in range(n) if rng.random() < 0.3)))  # fmt: skip
        envs.append(env.choices[-1])
        acts, states = expand(env, profile, trace.params, trace.initial, envs)
        at = first_violation(monitor_for(trace, Model(trace.params, profile)), states, acts,
                             trace.property)  # fmt: skip
        if at is not None and sum(isinstance(a, Tick) for a in acts[:at]) == len(envs) - 1:
            return with_actions(trace, profile, acts[: at + 1], at)


@pytest.mark.untraced
@pytest.mark.parametrize(
    "name, seed",
    [("printed-no_permanent_deadlock.json", 4), ("printed-no_double_pick.json", 4),
     ("authors-owner_authority.json", 7)],
)  # fmt: skip
def test_padded_traces_shrink_back(
    name: str, seed: int, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    original = load_trace(corpus_dir() / name)
    big = padded(name, seed)
    path = write_trace(tmp_path / "padded.json", big)
    assert replay(load_trace(path)).reproduced
    out = tmp_path / "small.json"
    assert main(["shrink", str(path), "-o", str(out)]) == 0
    text = capsys.readouterr().out
    assert f"{len(big.actions)} -> " in text and "1-minimal" in text
    small = load_trace(out)
    assert small.property == original.property and replay(small).reproduced
    assert len(small.actions) <= 2 * len(original.actions) < len(big.actions) // 3
    # 1-minimal: dropping any one environment choice or iteration loses the violation
    profile = get_profile(small.target)
    env = environment(small, verify_digests(small, profile))
    atoms = atoms_of(env.choices)
    mon = monitor_for(small, Model(small.params, profile))
    for k, atom in enumerate(atoms):
        less = atoms[:k] + atoms[k + 1 :]
        if atom[1] == "iteration":
            less = [a for a in less if a[0] != atom[0]]
        acts, states = expand(env, profile, small.params, small.initial, choices_of(less))
        assert first_violation(mon, states, acts, small.property) is None, atom


@pytest.mark.untraced
def test_mode_all_goes_on_until_no_iteration_or_choice_can_go() -> None:
    """``all`` repeats ``fair``'s passes, iterations and choices together, until a round
    removes nothing: here it gets below ``fair``, and the result is still a protocol
    run (``all`` used to delete single small steps, mandated ones included)."""
    big = padded("printed-no_double_pick.json", 4, extra=10)
    fair, every = shrink(big), shrink(big, mode="all")
    assert len(every.trace.actions) < len(fair.trace.actions) < len(big.actions)
    assert every.mode == "all" and every.minimal and replay(every.trace).reproduced
    profile = get_profile("printed")
    env = environment(every.trace, verify_digests(every.trace, profile))
    again, _ = expand(env, profile, big.params, big.initial)
    n = len(every.trace.actions)  # its steps are what its environment gives (the last
    assert tuple(again[:n]) == every.trace.actions  # iteration is cut at the violation)
    # 1-minimal over iterations and choices together
    atoms = atoms_of(env.choices)
    mon = monitor_for(every.trace, Model(big.params, profile))
    for k, atom in enumerate(atoms):
        acts, states = expand(env, profile, big.params, big.initial,
                              choices_of(atoms[:k] + atoms[k + 1 :]))  # fmt: skip
        at = first_violation(mon, states, acts, big.property)
        assert at is None or at >= len(every.trace.actions), atom


def test_mode_all_drops_actions_that_are_no_longer_enabled() -> None:
    """Every Exchange of a shrunk trace is over a link that is up at that step."""
    big = padded("printed-no_double_pick.json", 3)
    res = shrink(big, mode="all")
    links = set()
    for a in res.trace.actions:
        if type(a).__name__ == "SetLinks":
            links = set(a.links)
        if type(a).__name__ == "Exchange":
            assert (min(a.robot, a.peer), max(a.robot, a.peer)) in links


@pytest.mark.untraced
def test_the_long_simulator_run_in_the_corpus_shrinks() -> None:
    long = load_trace(corpus_dir() / "printed-no_permanent_deadlock-sim-run.json")
    res = shrink(long)
    assert res.minimal and len(res.trace.actions) <= 40 and res.original == len(long.actions)
    assert res.mode == "fair" and not res.notes
    assert sum(isinstance(a, Tick) for a in res.trace.actions) <= 6
    assert res.trace.actions[-1] == Tick()


def test_nothing_to_shrink(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    trace = load_trace(corpus_dir() / "printed-no_permanent_deadlock.json")
    cut = with_actions(trace, get_profile("printed"), trace.actions[:10], 9)
    path = write_trace(tmp_path / "cut.json", cut)
    assert main(["shrink", str(path)]) == 2
    assert "not violated on replay; nothing to shrink" in capsys.readouterr().err
    assert main(["shrink", str(corpus_dir() / "printed-merge_idempotent.json")]) == 2
    assert "no actions; nothing to shrink" in capsys.readouterr().err
