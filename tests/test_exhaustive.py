"""The exhaustive explorer: its time abstraction is exact, and it exhausts the pair.

``explore.abstract_key`` merges states whose timestamps differ only in ways the rules
and monitors cannot observe (a shift of the clock; the distances between ages beyond
the threshold).  Exact means: any two concrete states with one key have successors
with equal keys and the same violations, under every environment choice.  Here every
reachable state (to a depth) is stepped next to a different member of its class.
"""

from __future__ import annotations

import dataclasses
import time

import pytest

from mrtm.model import get_profile
from mrtm.model.rules import PROFILES
from mrtm.properties.check import pinned_states, scenarios
from mrtm.properties.explore import bfs, class_member
from mrtm.properties.iteration import IterationModel
from mrtm.properties.monitors import Monitor

SEARCHES = {x.scenario.name: x for x in scenarios()}
untraced = pytest.mark.untraced


def _iterate(im, mon, s, g, env):
    bad = set()
    for action, post in im.steps(s, env):
        g, b = mon.step(g, s, action, post)
        bad |= set(b)
        s = post
    return s, g, bad


def _reachable(im, mon, depth):
    """Every (state, ghost) within ``depth`` iterations, under absolute timestamps."""
    s0 = im.init_states()[0]
    level = {(s0, mon.init(s0))}
    seen = set(level)
    for _ in range(depth):
        nxt = set()
        for s, g in level:
            for env in im.actions(s):
                s2, g2, _ = _iterate(im, mon, s, g, env)
                if (s2, g2) not in seen:
                    seen.add((s2, g2))
                    nxt.add((s2, g2))
        level = nxt
    return seen


@pytest.mark.untraced
@pytest.mark.parametrize("profile", sorted(PROFILES))
@pytest.mark.parametrize(
    "name, depth",
    [
        ("pair", 3),
        ("trio", 1),
        pytest.param("pair", 4, marks=pytest.mark.slow),
        pytest.param("pair", 8, marks=pytest.mark.slow),
        pytest.param("trio", 2, marks=pytest.mark.slow),
    ],
)
def test_the_time_abstraction_is_exact_on_every_reachable_state(profile, name, depth):
    search = SEARCHES[name]
    im = IterationModel.of(get_profile(profile), search.scenario)
    mon = Monitor(im.model, threshold=search.threshold)
    key, cap = search.abstraction(), search.horizon + 1
    states = _reachable(im, mon, depth)
    compared = 0
    for s, g in sorted(states, key=repr):
        v, gv = class_member(s, g, cap, shift=5, stretch=3)
        assert key(v, gv) == key(s, g)  # a member of the same class
        for env in im.actions(s):
            a = _iterate(im, mon, s, g, env)
            b = _iterate(im, mon, v, gv, env)
            assert key(a[0], a[1]) == key(b[0], b[1]), (profile, s, env)
            assert a[2] == b[2]
            compared += 1
    assert compared > 100


@pytest.mark.untraced
@pytest.mark.parametrize(
    "profile",
    # lww's pair space is the largest (11 s alone, 30 s under coverage): the slow run's
    # (sound's run is traced: the others are the same code, with coverage paused)
    [
        pytest.param(p, marks=pytest.mark.slow if p == "lww" else () if p == "sound" else untraced)
        for p in sorted(PROFILES)
    ],
)
def test_the_pair_scenario_is_exhausted_with_the_pinned_state_count(profile):
    search = SEARCHES["pair"]
    im = IterationModel.of(get_profile(profile), search.scenario)
    mon = Monitor(im.model, threshold=search.threshold)
    res = bfs(im, mon, None, time.perf_counter() + 600, key=search.key())
    assert res.exhausted and not res.capped
    assert res.states == pinned_states(profile)["pair"], res.states


@pytest.mark.untraced
def test_the_step_memos_change_nothing_but_time(monkeypatch):
    """The searches compute each model step and each ghost-free monitor step once
    (StepMemo, Monitor._local): with both memos off the search is the same, step
    for step: states, transitions, and the counterexamples found."""
    from mrtm.properties import iteration, monitors

    def search():
        s = SEARCHES["pair"]
        im = IterationModel.of(get_profile("printed"), s.scenario)
        mon = Monitor(im.model, threshold=s.threshold)
        res = bfs(im, mon, None, time.perf_counter() + 600, key=s.key())
        return res.states, res.transitions, res.found, dict(mon.obs.witnesses), len(im.memo._memo)

    on = search()
    monkeypatch.setattr(iteration.StepMemo, "LIMIT", 0)
    monkeypatch.setattr(monitors, "_MEMO_LIMIT", 0)
    off = search()
    assert on[:4] == off[:4] and on[2]  # printed breaks properties in the pair
    assert on[4] > 0 and off[4] == 0


@pytest.mark.untraced
@pytest.mark.parametrize("profile, expiration", [("printed", "default"), ("authors", None)])
def test_a_permanent_deadlock_is_a_lasso_that_replays_and_exports(
    tmp_path, capsys, profile, expiration
):
    from mrtm.model import Model
    from mrtm.properties import check, replay_violation
    from mrtm.traces.format import load_trace, write_trace
    from mrtm.traces.itf import itf_problems, to_itf

    v = check(profile, properties=["no_permanent_deadlock"], expiration=expiration).verdicts[0]
    assert v.verdict == "violated" and v.method.startswith("lasso in the exhausted pair space")
    ce = v.counterexample
    assert ce.loop is not None and 0 < ce.loop < len(ce.actions)
    assert replay_violation(ce, get_profile(profile)) == ce.step
    # the state after the cycle is the state before it, up to the time abstraction
    search = SEARCHES["pair"]
    im = IterationModel.of(get_profile(profile), ce_scenario(ce, search))
    mon = Monitor(im.model, threshold=ce.threshold)
    model = Model(ce.params, get_profile(profile))
    states, ghosts = [ce.initial], [mon.init(ce.initial)]
    for a in ce.actions:
        post = model.step(states[-1], a)
        g, _ = mon.step(ghosts[-1], states[-1], a, post)
        states.append(post)
        ghosts.append(g)
    key = search.abstraction()
    assert key(states[ce.loop], ghosts[ce.loop]) == key(states[-1], ghosts[-1])
    assert states[ce.loop].clock < states[-1].clock  # time went on: a real cycle
    trace = load_trace(write_trace(tmp_path / "lasso.json", ce))
    assert trace.loop == ce.loop
    doc = to_itf(trace, states)
    assert doc["loop"] == ce.loop and itf_problems(doc) == []
    from mrtm.cli import main

    assert main(["replay", str(tmp_path / "lasso.json"), "--quiet"]) == 0
    out = capsys.readouterr().out
    assert f"lasso: actions {ce.loop}..{len(ce.actions) - 1} repeat forever" in out


def ce_scenario(ce, search):
    assert ce.params == search.scenario.params or ce.params.expiration is None
    return dataclasses.replace(search.scenario, params=ce.params)


def _pair_search(profile):
    search = SEARCHES["pair"]
    im = IterationModel.of(profile, search.scenario)
    mon = Monitor(im.model, threshold=search.threshold)
    cap = search.horizon + 1
    return bfs(
        im, mon, None, time.perf_counter() + 600, key=search.key(),
        member=lambda s, g: class_member(s, g, cap),
    )  # fmt: skip


@pytest.mark.untraced
def test_the_search_checks_its_abstraction_on_the_rule_it_runs():
    from mrtm.model import EXPIRY_RULES, Profile
    from mrtm.properties.examples import fixed_four, sound_copy

    sound = _pair_search(get_profile("sound"))
    assert sound.inexact is None and sound.exhausted
    copy = Profile("copy", EXPIRY_RULES["sound"], sound_copy, "")
    assert _pair_search(copy).inexact is None
    res = _pair_search(fixed_four)  # expiry after 4 iterations: ages the key merges
    assert res.inexact is not None
    state, env = res.inexact
    assert env in IterationModel.of(fixed_four, SEARCHES["pair"].scenario).actions(state)


@pytest.mark.slow
def test_check_says_when_the_abstraction_is_not_exact():
    from mrtm.properties.check import check

    report = check("mrtm.properties.examples:fixed_four", ["charger_exclusive"])
    pair = next(e for e in report.explored if e["scenario"] == "pair")
    assert pair["exact"] is False and pair["exhausted"] is False
    assert "not exact for this rule" in report.verdicts[0].details
    assert pair["exact_by"] == "this run"
    sound = next(e for e in check("sound", ["charger_exclusive"]).explored)
    assert sound["exact"] is True and "test suite" in sound["exact_by"]


@pytest.mark.slow
@pytest.mark.parametrize("profile", sorted(PROFILES))
def test_every_builtin_is_exact_on_its_whole_pair_space(profile):
    # what `mrtm check` takes from the test suite for the built-ins
    res = _pair_search(get_profile(profile))
    assert res.exhausted and res.inexact is None
