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

from mrtm.model import NO_TIME, State, get_profile
from mrtm.model.rules import PROFILES
from mrtm.properties.check import pinned_states, scenarios
from mrtm.properties.explore import bfs
from mrtm.properties.iteration import IterationModel
from mrtm.properties.monitors import Ghost, Monitor

SEARCHES = {x.scenario.name: x for x in scenarios()}


def _variant(state: State, ghost: Ghost, cap: int, shift: int, stretch: int):
    """Another member of the class: ages beyond ``cap`` spread apart and, once the age of
    ``NO_TIME`` (an absolute time) is beyond ``cap`` too, the clock shifted."""
    clock = state.clock
    ages = {clock - r.timestamp for rs in state.robots for r in rs.schedule}
    ages |= {clock - ts for _, _, ts in ghost.retired}
    rank = {a: k for k, a in enumerate(sorted(a for a in ages if a > cap))}
    # (with no age beyond cap there is nothing to stretch; otherwise the shift keeps
    # every stretched time above NO_TIME)
    shift = shift + stretch * (len(rank) + 1) if clock - NO_TIME > cap else 0

    def ts(t: int) -> int:
        if t == NO_TIME:  # an absolute time: it does not move
            return t
        a = clock - t
        return t + shift - (stretch * (rank[a] + 1) if a > cap else 0)

    robots = tuple(
        dataclasses.replace(
            rs,
            schedule=type(rs.schedule)(
                tuple(dataclasses.replace(r, timestamp=ts(r.timestamp)) for r in rs.schedule)
            ),
        )
        for rs in state.robots
    )
    retired = tuple((h, o, ts(t)) for h, o, t in ghost.retired)
    return State(robots, clock + shift, state.links), dataclasses.replace(ghost, retired=retired)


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


@pytest.mark.parametrize("profile", sorted(PROFILES))
@pytest.mark.parametrize(
    "name, depth",
    [
        ("pair", 4),
        ("trio", 1),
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
        v, gv = _variant(s, g, cap, shift=5, stretch=3)
        assert key(v, gv) == key(s, g)  # a member of the same class
        for env in im.actions(s):
            a = _iterate(im, mon, s, g, env)
            b = _iterate(im, mon, v, gv, env)
            assert key(a[0], a[1]) == key(b[0], b[1]), (profile, s, env)
            assert a[2] == b[2]
            compared += 1
    assert compared > 100


@pytest.mark.parametrize("profile", sorted(PROFILES))
def test_the_pair_scenario_is_exhausted_with_the_pinned_state_count(profile):
    search = SEARCHES["pair"]
    im = IterationModel.of(get_profile(profile), search.scenario)
    mon = Monitor(im.model, threshold=search.threshold)
    res = bfs(im, mon, None, time.perf_counter() + 600, key=search.key())
    assert res.exhausted and not res.capped
    assert res.states == pinned_states(profile)["pair"], res.states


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
