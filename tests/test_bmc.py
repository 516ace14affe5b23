"""z3 bounded model checking of the small-step system (properties/z3bmc.py)."""

from __future__ import annotations

import random
import time

import pytest
import z3

from mrtm.model import (
    Drain,
    Exchange,
    Model,
    Params,
    SetLinks,
    State,
    TaskType,
    get_profile,
    state_digest,
)
from mrtm.properties import check, replay_violation
from mrtm.properties.check import Counterexample
from mrtm.properties.examples import farther_keeps
from mrtm.properties.monitors import Monitor, run_monitor
from mrtm.properties.z3bmc import (
    BMC_PROPERTIES,
    BmcJob,
    bmc,
    bmc_params,
    leaves,
    lift,
    menu,
    run_for_check,
    successor,
)

PROFILES = ("printed", "authors", "sound")


def _value(x):
    if isinstance(x, z3.ExprRef):
        v = z3.simplify(x)
        if z3.is_true(v) or z3.is_false(v):
            return z3.is_true(v)
        if z3.is_int_value(v):
            return v.as_long()
        return float(v.as_fraction())
    return x


def _walk(model: Model, rng: random.Random, steps: int) -> list[State]:
    """States of a random small-step run (every enabled action, drains of two distances)."""
    s = model.init_state()
    out = [s]
    for _ in range(steps):
        choices = model.enabled(s) + [SetLinks(((0, 1),)), Drain(0, 1.0)]
        s = model.step(s, rng.choice(choices))
        out.append(s)
    return out


@pytest.mark.parametrize("profile", PROFILES)
def test_symbolic_step_is_model_step(profile: str) -> None:
    """On concrete states, the BMC's successor of every menu action is Model.step's."""
    model = Model(bmc_params(3), get_profile(profile))
    rng = random.Random(7)
    checked = 0
    for s in _walk(model, rng, 60)[::3]:
        sym = lift(s)
        for a in menu(3):
            links = tuple(rng.random() < 0.5 for _ in sym.links)
            concrete = a
            if isinstance(a, SetLinks):
                pairs = [(0, 1), (0, 2), (1, 2)]
                concrete = SetLinks(tuple(p for p, up in zip(pairs, links, strict=True) if up))
            enabled, succ = successor(model, sym, a, links)
            if isinstance(a, Exchange) and not s.linked(a.robot, a.peer):
                assert _value(enabled) is False
                continue
            assert _value(enabled) is True
            expected = leaves(lift(model.step(s, concrete)))
            got = [_value(x) for x in leaves(succ)]
            assert got == pytest.approx(expected), (profile, a)
            checked += 1
    assert checked > 300


def _replay(model: Model, initial: State, actions, prop: str) -> int | None:
    return run_monitor(Monitor(model, [prop]), initial, actions).get(prop)


@pytest.mark.untraced
def test_printed_double_pick_is_four_steps_and_replays() -> None:
    for n in (2, 3):
        res = bmc(get_profile("printed"), n, 5, ["no_double_pick"], [])
        tr = res.found["no_double_pick"]
        assert res.holds_to["no_double_pick"] == 3  # no shorter run
        assert len(tr.actions) == 4 and tr.step == 3 and tr.replayed
        assert isinstance(tr.actions[-1], Exchange)
        model = Model(res.params, get_profile("printed"))
        assert _replay(model, tr.initial, tr.actions, "no_double_pick") == 3
        s = tr.initial
        for a in tr.actions:
            s = model.step(s, a)
        ex = tr.actions[-1]
        ri, rj = s.own(ex.robot), s.own(ex.peer)
        assert ri.task == rj.task == TaskType.GO_TO_PICK and ri.prev_location == rj.prev_location


@pytest.mark.untraced
def test_sound_holds_to_the_depth_and_is_not_vacuous() -> None:
    for n, depth in ((2, 7), (3, 4)):
        res = bmc(get_profile("sound"), n, depth)
        assert not res.found and not res.unknown
        assert res.depth == depth
        assert all(res.holds_to[p] == depth for p in BMC_PROPERTIES)
        # every witness of the four properties is reachable within the depth
        assert set(res.witnesses) >= {"pick_conflict", "expiry_happens", "recharge_happens"}
        assert res.witnesses["pick_conflict"] == 2
    assert bmc(get_profile("sound"), 2, 5).witnesses["treasure_completed"] == 5


@pytest.mark.untraced
def test_authors_violations_found_by_bmc_replay() -> None:
    """owner_authority with 2 robots; no_stale_resurrection needs a third robot."""
    authors = get_profile("authors")
    res = bmc(authors, 2, 5, ["owner_authority"], [])
    tr = res.found["owner_authority"]
    assert tr.replayed and len(tr.actions) == 5 and isinstance(tr.actions[-1], Exchange)
    res2 = bmc(authors, 2, 4, ["no_stale_resurrection"], [])
    assert "no_stale_resurrection" not in res2.found
    res3 = bmc(authors, 3, 4, ["no_stale_resurrection"], [])
    tr3 = res3.found["no_stale_resurrection"]
    assert tr3.replayed and len(tr3.actions) == 4
    model = Model(res3.params, authors)
    assert _replay(model, tr3.initial, tr3.actions, "no_stale_resurrection") == 3
    # the same run is harmless under sound: the retired news stays retired
    sound = Model(res3.params, get_profile("sound"))
    assert _replay(sound, tr3.initial, tr3.actions, "no_stale_resurrection") is None


@pytest.mark.untraced
def test_expiry_off_never_retires() -> None:
    res = bmc(get_profile("authors"), 3, 4, ["no_stale_resurrection"], ["expiry_happens"],
              params=bmc_params(3, None))  # fmt: skip
    assert res.holds_to["no_stale_resurrection"] == 4 and not res.witnesses


def test_user_rule_is_caught_by_bmc() -> None:
    res = bmc(farther_keeps, 2, 4, ["no_double_pick"], [])
    tr = res.found["no_double_pick"]
    assert tr.replayed and len(tr.actions) == 4


def test_a_rule_z3_cannot_run_is_reported_not_raised() -> None:
    from mrtm.model import MERGE_RULES, MergeRule, Profile

    def python_if(ops, a, b, i, j, now):
        if a[0].timestamp > b[0].timestamp:  # a Python if on receipt data: not for z3
            return a, a
        return MERGE_RULES["sound"].merge(ops, a, b, i, j, now)

    rule = MergeRule("python_if", python_if, "uses a Python if")
    p = Profile("python_if", get_profile("sound").expiry, rule, rule.doc)
    out = run_for_check(p, ["no_double_pick"], "default", 10)
    assert [r.n for r in out] == [2, 3]
    assert all("Z3Exception" in r.error or "cast" in r.error for r in out), [r.error for r in out]


def test_bmc_job_in_process_fallback(monkeypatch: pytest.MonkeyPatch) -> None:
    import multiprocessing

    monkeypatch.setattr(multiprocessing, "get_all_start_methods", lambda: ["spawn"])
    job = BmcJob(get_profile("printed"), ["no_double_pick"], "default", 20)
    assert job.proc is None
    out = job.result()
    assert any("no_double_pick" in r.found for r in out)


def test_check_uses_the_bmc_trace_and_it_round_trips(tmp_path) -> None:
    from mrtm.traces.format import load_trace, write_trace

    printed = get_profile("printed")
    report = check("printed", properties=["no_double_pick"])
    v = report.verdict("no_double_pick")
    assert v.verdict == "violated"
    assert v.method == "z3 BMC (n=2), 4 small steps"  # shorter than any iteration-order run
    ce = v.counterexample
    assert isinstance(ce, Counterexample) and len(ce.actions) == 4
    assert replay_violation(ce, printed) == ce.step == 3
    path = write_trace(tmp_path / "dp.json", ce)
    trace = load_trace(path)
    model = Model(trace.params, printed)
    s = trace.initial
    for a, digest in zip(trace.actions, trace.digests, strict=True):
        s = model.step(s, a)
        assert state_digest(s) == digest
    assert run_monitor(Monitor(model, ["no_double_pick"]), trace.initial, trace.actions) == {
        "no_double_pick": 3
    }


@pytest.mark.untraced
def test_check_reports_the_bmc_depths_of_a_holds_verdict(small_budgets: None) -> None:
    from mrtm.properties import z3bmc

    CHECK_DEPTHS = z3bmc.CHECK_DEPTHS  # the fixture's: {2: 3, 3: 2}
    report = check("sound", properties=["charger_exclusive"], settings="dev")
    v = report.verdict("charger_exclusive")
    assert v.verdict == "holds"
    # the depths are the count budget, whatever the machine's speed
    assert v.method.startswith(
        f"z3 BMC: no counterexample up to depth {CHECK_DEPTHS[2]} (n=2), {CHECK_DEPTHS[3]} (n=3)"
    )
    assert "recharge_happens" in v.details


def test_a_time_cap_only_leaves_a_verdict_undecided() -> None:
    # far too little time for the count budgets: never a "holds" the searches did not earn
    v = check("sound", properties=["charger_exclusive"], budget=0.05).verdict("charger_exclusive")
    assert v.verdict == "unknown"
    assert v.method == "the time cap was reached" and "--budget" in v.details


@pytest.mark.slow
@pytest.mark.parametrize("profile", PROFILES)
def test_every_bmc_counterexample_replays(profile: str) -> None:
    """Deeper: every counterexample of every profile, n = 2 and 3, replays with Model.step."""
    p = get_profile(profile)
    for n, depth in ((2, 8), (3, 5)):
        res = bmc(p, n, depth, deadline=time.perf_counter() + 120)
        model = Model(res.params, p)
        for name, tr in res.found.items():
            assert tr.replayed, (profile, n, name)
            assert _replay(model, tr.initial, tr.actions, name) == tr.step
        if profile == "sound":
            assert not res.found
        if profile == "printed" and n == 2:
            assert len(res.found["owner_authority"].actions) == 7


def test_params_are_tie_free() -> None:
    """Exact z3 rationals and Python floats agree on every energy comparison: the start is
    0.035 above the low mark, an odd multiple of 0.005, and every gain or loss a multiple
    of 0.01, so no reachable energy equals 40 or 40.1 exactly."""
    p = bmc_params(2)
    assert isinstance(p, Params)
    steps = [p.alpha, p.alpha + p.beta * 1.0, p.gamma, p.delta]
    assert all(round(x * 100) == pytest.approx(x * 100) for x in steps)
    assert round((p.initial_energy - p.low_energy) * 1000) == 35
    assert round((p.high_energy - p.initial_energy) * 1000) == 65
