"""The edges of ``mrtm.properties``: budgets spent, rules z3 cannot decide or that do
not replay, violations that only one checker reaches, and hand-built runs."""

from __future__ import annotations

import time
from dataclasses import replace

import pytest
import z3

from mrtm.model import (
    PY,
    Exchange,
    ExpiryRule,
    Heartbeat,
    MergeRule,
    Model,
    Params,
    Profile,
    Receipt,
    Schedule,
    State,
    TaskType,
    Tick,
    UnknownNameError,
    charger,
    expired_receipt,
    get_profile,
)
from mrtm.model.receipt import NO_PLACE
from mrtm.properties import (
    check,
    expected_verdicts,
    manifest_key,
    mismatches,
    replay_violation,
    report_to_dict,
    z3checks,
)
from mrtm.properties import explore as explore_mod
from mrtm.properties.check import Report, Verdict, hypothesis_params
from mrtm.properties.explore import Found, bfs
from mrtm.properties.hyp import search
from mrtm.properties.monitors import Monitor, run_monitor
from mrtm.properties.z3ops import Z3, concrete_wf

SOUND = get_profile("sound")


def _profile(name: str, merge=None, expire=None) -> Profile:
    m = SOUND.merge if merge is None else MergeRule(name, merge, name)
    e = SOUND.expiry if expire is None else ExpiryRule(name, expire, name)
    return Profile(name, e, m, name)


def _dead(i: int, now: int) -> Receipt:
    return Receipt(TaskType.DEAD, NO_PLACE, i, NO_PLACE, now, 1, 0.0)


# ----------------------------------------------------------------- test rules


def _deaf(ops, a, b, i, j, now):
    """Hears nothing: schedules never learn anything from a peer."""
    return a, b


def _restamp(ops, a, b, i, j, now):
    """The sound join, but copied news is re-stamped with the time it was heard."""
    a2, b2 = SOUND.merge.merge(ops, a, b, i, j, now)

    def stamp(s: Schedule, holder: int | None) -> Schedule:
        return Schedule(
            tuple(r if k == holder else replace(r, timestamp=now) for k, r in enumerate(s))
        )

    return stamp(a2, i), stamp(b2, j)


def _two_faced(ops, a, b, i, j, now):
    """The sound join on Python values, a swap on z3 terms: z3 answers about a different rule."""
    if ops is PY:
        return SOUND.merge.merge(ops, a, b, i, j, now)
    return b, a


def _far_claim(ops, a, b, i, j, now):
    """A double pick only when i's claim has distance 7.25, which no run produces."""
    a2, b2 = SOUND.merge.merge(ops, a, b, i, j, now)
    if i is None:
        return a2, b2
    mine = a2[i]
    bug = ops.and_(mine.task == TaskType.GO_TO_PICK, mine.distance == 7.25)
    copy = Receipt(TaskType.GO_TO_PICK, mine.location, j, mine.prev_location, now, 1, 7.25)
    return a2, b2.replace(j, ops.ite(bug, copy, b2[j]))


def _crash_on_treasure_1(ops, a, b, i, j, now):
    """Robot i dies when it hears of a claim on treasure 1 (only scenarios with two
    treasures have one)."""
    a2, b2 = SOUND.merge.merge(ops, a, b, i, j, now)
    if i is None:
        return a2, b2
    heard = ops.or_(*[ops.and_(r.task == TaskType.GO_TO_PICK, r.prev_location == 1) for r in b])
    return a2.replace(i, ops.ite(heard, _dead(i, now), a2[i])), b2


def _kill(ops, a, b, i, j, now):
    """Every merge kills the robot that starts it."""
    a2, b2 = SOUND.merge.merge(ops, a, b, i, j, now)
    return (a2, b2) if i is None else (a2.replace(i, _dead(i, now)), b2)


def _distance_scaled(ops, r, now, threshold):
    """Far robots' news lives longer: expire after threshold * 2**distance (z3 cannot
    decide real powers)."""
    fire = ops.and_(now - r.timestamp > threshold * 2**r.distance, r.priority > 0)
    return ops.ite(fire, expired_receipt(r.robot_id, r.timestamp), r)


# ------------------------------------------------------------ report and keys


def test_report_lookup_of_an_unknown_verdict_lists_the_checked_ones() -> None:
    r = Report("sound", "sound", 1.0, "ci", [Verdict("no_death", "holds", "m", 0.0)])
    assert r.verdict("no_death").verdict == "holds"
    with pytest.raises(
        UnknownNameError, match=r"unknown verdict 'no_deth'; available=\['no_death'\]"
    ):
        r.verdict("no_deth")


def test_manifest_keys_name_the_expiration() -> None:
    assert manifest_key("sound") == "sound"
    assert manifest_key("sound", None) == "sound:expiration=off"
    assert manifest_key("sound", 2) == "sound:expiration=2"
    assert manifest_key(SOUND) == "rule:sound"  # an object is a user rule
    # no manifest entry for a threshold: everything is expected to hold
    assert expected_verdicts("sound:expiration=2", ["expiry_happens"]) == {
        "expiry_happens": "holds"
    }
    assert expected_verdicts("sound:expiration=off", ["expiry_happens"]) == {
        "expiry_happens": "violated"
    }


# ------------------------------------------------------------------ witnesses


@pytest.mark.untraced
def test_witnesses_checked_on_their_own_are_searched_for() -> None:
    report = check("sound", properties=["pick_conflict", "expiry_happens"])
    for v in report.verdicts:
        assert v.verdict == "holds", v
        assert v.method == "witnessed in the explicit search"
        assert v.details.startswith("fired ") and "BFS pair (n=2)" in v.details
    assert mismatches(report) == []
    assert [v["property"] for v in report_to_dict(report)["verdicts"]] == [
        "pick_conflict",
        "expiry_happens",
    ]
    assert all("counterexample" not in v for v in report_to_dict(report)["verdicts"])


def test_a_witness_without_budget_is_unknown() -> None:
    v = check("sound", properties=["pick_conflict"], budget=0).verdict("pick_conflict")
    assert (v.verdict, v.method) == ("unknown", "not witnessed within the budget")
    assert "BFS pair (n=2): to depth 0, 1 states" in v.details


def test_expiry_switched_off_never_happens() -> None:
    report = check("sound", properties=["expiry_happens"], budget=0.5, expiration=None)
    v = report.verdict("expiry_happens")
    assert (v.verdict, v.method) == ("violated", "expiry switched off")
    assert "expiration=None" in v.details
    assert report.manifest_key == "sound:expiration=off" and mismatches(report) == []


# --------------------------------------------------------------- run verdicts


def test_without_time_run_properties_are_unknown_never_vacuous_or_holds() -> None:
    # the cap stops every search before its count budget: nothing may be decided
    report = check(
        "sound", properties=["eventual_consistency", "no_permanent_deadlock", "no_death"], budget=0
    )
    for v in report.verdicts:
        assert (v.verdict, v.method) == ("unknown", "the time cap was reached")
        assert "BFS pair, BFS pair-energy, BFS trio, Hypothesis" in v.details
        assert "a larger --budget decides it" in v.details


@pytest.mark.untraced
def test_printed_stale_resurrection_is_vacuous_because_expiry_never_fires(small_budgets) -> None:
    report = check("printed", properties=["no_stale_resurrection"], settings="dev")
    v = report.verdict("no_stale_resurrection")
    assert v.verdict == "vacuous"
    assert v.details.startswith("never fired: expiry_happens (z3: expiry can never fire);")
    assert mismatches(report) == []  # the manifest expects exactly this


def test_a_rule_that_never_propagates_news_breaks_eventual_consistency() -> None:
    deaf = _profile("deaf", merge=_deaf)
    v = check(deaf, properties=["eventual_consistency"]).verdict("eventual_consistency")
    # a lasso: the links stay up and the schedules disagree forever
    assert v.verdict == "violated" and v.method.startswith("lasso in the exhausted pair space")
    ce = v.counterexample
    assert ce is not None and isinstance(ce.actions[ce.step], Tick)  # sampled at iteration ends
    assert ce.loop is not None and ce.step < len(ce.actions)
    assert replay_violation(ce, deaf) == ce.step


@pytest.mark.untraced
def test_a_counterexample_only_hypothesis_reaches_is_reported(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """The BFS scenarios have one treasure, so only the Hypothesis runs (two treasures)
    can break this rule; the BFS gets no time at all here, so the verdict is Hypothesis's."""

    class Spent:
        @staticmethod
        def perf_counter() -> float:
            return 1e18  # every deadline has passed

    monkeypatch.setattr(explore_mod, "time", Spent)
    crash = _profile("crash_on_treasure_1", merge=_crash_on_treasure_1)
    v = check(crash, properties=["no_death"]).verdict("no_death")
    assert (v.verdict, v.method) == ("violated", "Hypothesis ci, shrunk")
    ce = v.counterexample
    assert ce is not None and ce.params == hypothesis_params()[0]
    assert replay_violation(ce, crash) == ce.step
    assert isinstance(ce.actions[ce.step], Exchange)


# ------------------------------------------------------------ algebra verdicts


@pytest.mark.untraced
def test_a_reachable_idempotence_violation_is_found_by_the_search() -> None:
    restamp = _profile("restamp", merge=_restamp)
    v = check(restamp, properties=["merge_idempotent"]).verdict("merge_idempotent")
    assert v.verdict == "violated" and v.data["reachable"] is True
    assert v.method == "z3 (n=1) + reachability search"
    ce = v.counterexample
    assert ce is not None and ce.algebra is not None and ce.algebra["law"] == "merge_idempotent"
    assert isinstance(ce.actions[ce.step], Exchange)
    assert replay_violation(ce, restamp) == ce.step


def test_an_unreached_algebra_counterexample_has_nothing_to_replay() -> None:
    authors = get_profile("authors")
    v = check("authors", properties=["merge_idempotent"], budget=0).verdict("merge_idempotent")
    assert v.verdict == "violated" and v.data["reachable"] is False
    assert v.counterexample is not None and v.counterexample.actions == []
    assert replay_violation(v.counterexample, authors) is None


def test_z3_answers_that_do_not_replay_are_unknown_not_violations() -> None:
    rule = MergeRule("two_faced", _two_faced, "")
    for n in (1, 2, 3):
        res = z3checks.algebra(rule, "merge_commutative", n)
        assert res.status == "unknown" and res.note == "z3 model did not replay on Python values"
        assert res.data["lhs"] == res.data["rhs"]  # on Python values the law holds
    dp = z3checks.double_pick(rule, 2, 0, 1)
    assert dp.status == "unknown" and dp.note == "z3 model did not replay on Python values"
    a_after, b_after = dp.data["a_after"], dp.data["b_after"]
    assert not (a_after[0].task == b_after[1].task == TaskType.GO_TO_PICK and
                a_after[0].prev_location == b_after[1].prev_location)  # fmt: skip
    with pytest.raises(ValueError, match="not an algebra law: merge_distributive"):
        z3checks.algebra(rule, "merge_distributive", 1)


def test_the_broken_example_breaks_the_yield_not_the_algebra() -> None:
    """``farther_keeps`` combines like the sound join (its bug is in who yields)."""
    from mrtm.properties.examples import farther_keeps

    for law in ("merge_commutative", "merge_idempotent"):
        assert z3checks.algebra(farther_keeps.merge, law, 2).status == "proved"
    assert z3checks.double_pick(farther_keeps.merge, 2, 0, 1).status == "counterexample"


def test_check_reports_unreplayed_z3_answers_as_no_answer() -> None:
    two_faced = _profile("two_faced", merge=_two_faced)
    report = check(two_faced, properties=["merge_commutative", "no_double_pick"], budget=0)
    comm, dp = report.verdicts
    assert (comm.verdict, comm.method) == ("unknown", "z3: no answer")
    assert comm.details.count("z3 model did not replay on Python values") == 3
    assert len(comm.data["z3_seconds"]) == 3
    # no proof and no z3 pair: the double-pick verdict is the searches' alone
    assert dp.verdict != "violated" and len(dp.data["z3_seconds"]) == 8
    assert not dp.method.startswith("z3: proved") and "z3 pair" not in dp.details


@pytest.mark.untraced
def test_an_unreachable_z3_double_pick_is_reported_as_not_reached(small_budgets) -> None:
    far = _profile("far_claim", merge=_far_claim)
    res = z3checks.double_pick(far.merge, 2, 0, 1)
    assert res.status == "counterexample"
    assert res.operands[0][0].distance == 7.25  # outside the readable values, kept anyway
    v = check(far, properties=["no_double_pick"], settings="dev").verdict("no_double_pick")
    assert v.verdict == "holds"  # no run has a distance of 7.25
    assert "; z3 pair: PICK T0 @0 p1 d7.25" in v.details
    assert v.details.endswith("(Exchange(0, 1), now=0) — not reached from the initial state")


# ------------------------------------------------------------------ z3 lemmas


def test_expiry_lemmas_beyond_z3_are_unknown() -> None:
    rule = ExpiryRule("distance_scaled", _distance_scaled, "")
    fire = z3checks.expiry_can_fire(rule, 2)
    assert fire.status == "unknown" and "never" not in fire.data and not fire.operands
    assert z3checks.expiry_bound(rule, 2).status == "unknown"
    # on Python values the rule is an ordinary expiry rule
    r = Receipt(TaskType.GO_TO_PICK, 0, 1, 0, 0, 1, 1.0)
    assert rule.expire(PY, r, 4, 2) == r and rule.expire(PY, r, 5, 2).priority == 0


def test_a_bound_counterexample_without_a_readable_one_keeps_the_first_model() -> None:
    printed = get_profile("printed").expiry
    res = z3checks.expiry_bound(printed, 10)  # now >= t + 11 cannot have now <= 6
    assert res.status == "counterexample"
    (r,) = res.operands
    assert res.now is not None and res.now >= r.timestamp + 11
    assert res.data["after"] == r


# --------------------------------------------------------------------- Hypothesis


def test_hypothesis_search_with_its_budget_spent_runs_nothing() -> None:
    hp, _ = hypothesis_params()
    res = search(SOUND, hp, ["no_death"], "ci", deadline=time.perf_counter() - 1.0)
    assert res.exhausted_budget and res.examples == 0 and res.found == {}


class _CountingClock:
    """A clock that advances one unit per reading: a deadline is a number of readings."""

    def __init__(self) -> None:
        self.t = 0.0

    def perf_counter(self) -> float:
        self.t += 1.0
        return self.t


def test_hypothesis_keeps_the_last_hit_when_the_budget_runs_out(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    from mrtm.properties import hyp

    monkeypatch.setattr(hyp, "time", _CountingClock())
    killer = _profile("killer", merge=_kill)
    hp, thr = hypothesis_params()
    # readings: the start, then one per example; the third example (a shrink) is cut
    res = search(killer, hp, ["no_death"], "ci", deadline=4.0)
    assert res.exhausted_budget and res.examples == 3
    f = res.found["no_death"]
    assert isinstance(f.actions[f.step], Exchange)
    first = run_monitor(Monitor(Model(hp, killer), ["no_death"]), f.initial, f.actions)
    assert first["no_death"] == f.step


def test_a_rule_that_fails_once_gives_no_counterexample() -> None:
    """A rule that is not a function (it kills only on its first call): Hypothesis
    reports it flaky and the search gives up rather than report a run that does not
    fail again."""
    calls = []

    def once(ops, a, b, i, j, now):
        a2, b2 = SOUND.merge.merge(ops, a, b, i, j, now)
        if i is None:
            return a2, b2
        calls.append(now)
        return (a2.replace(i, _dead(i, now)), b2) if len(calls) == 1 else (a2, b2)

    hp, _ = hypothesis_params()
    res = search(_profile("once", merge=once), hp, ["no_death"], "ci",
                 deadline=time.perf_counter() + 60)  # fmt: skip
    assert res.found == {} and not res.exhausted_budget
    assert res.examples >= 2 and len(calls) > 1


# ----------------------------------------------------------------- monitors, BFS


def _state(params: Params, owns: list[Receipt], **robot: object) -> State:
    s = Model(params, SOUND).init_state()
    robots = tuple(
        replace(rs, schedule=rs.schedule.replace(k, own), **robot)
        for k, (rs, own) in enumerate(zip(s.robots, owns, strict=True))
    )
    return State(robots, 0, ())


def test_charger_exclusive_is_judged_on_each_state() -> None:
    params = Params(n_robots=2, n_treasures=1, n_chargers=2)
    m = Monitor(Model(params, SOUND), ["charger_exclusive"])

    def at(k: int, c: int) -> Receipt:
        return Receipt(TaskType.RECHARGING, charger(c), k, charger(c), 0, 1, 0.0)

    assert m.violations_at_start(_state(params, [at(0, 0), at(1, 0)])) == ["charger_exclusive"]
    assert m.violations_at_start(_state(params, [at(0, 0), at(1, 1)])) == []


def test_a_run_from_a_dead_robot_violates_at_the_start() -> None:
    params = Params(n_robots=2, n_treasures=1)
    model = Model(params, SOUND)
    s0 = model.init_state()
    dead = State((replace(s0.robots[0], alive=False), s0.robots[1]), 0, ())
    mon = Monitor(model, ["no_death"])
    assert mon.violations_at_start(dead) == ["no_death"]
    assert run_monitor(mon, dead, [Tick()]) == {"no_death": -1}

    class FromDead:
        def init_states(self) -> list[State]:
            return [dead]

        def actions(self, s: State) -> list[Tick]:
            return [Tick()]

        def next_state(self, s: State, a: Tick) -> State:
            return model.step(s, a)

    res = bfs(FromDead(), Monitor(model, ["no_death"]), 1, time.perf_counter() + 30)
    assert res.found["no_death"] == Found("no_death", dead, (), -1, 0)


def test_bfs_reports_a_covered_state_space_as_exhausted() -> None:
    model = Model(Params(n_robots=1, n_treasures=1), SOUND)

    class Beats:  # one robot that only re-stamps its receipt: two states in all
        def init_states(self) -> list[State]:
            return [model.init_state()]

        def actions(self, s: State) -> list[Heartbeat]:
            return [Heartbeat(0, 1.0)]

        def next_state(self, s: State, a: Heartbeat) -> State:
            return model.step(s, a)

    res = bfs(Beats(), Monitor(model), 10, time.perf_counter() + 30)
    assert res.exhausted and res.depth == 2 and res.states == 2 and res.found == {}


def test_owner_authority_rejects_a_change_by_anyone_but_the_owner() -> None:
    params = Params(n_robots=3, n_treasures=1)
    model = Model(params, SOUND)
    pre = model.init_state()
    post = model.step(pre, Heartbeat(2, 1.0))  # robot 2's own receipt changes
    mon = Monitor(model, ["owner_authority"])
    g = mon.init(pre)
    assert mon.step(g, pre, Heartbeat(2, 1.0), post)[1] == []
    assert mon.step(g, pre, Exchange(0, 1), post)[1] == ["owner_authority"]  # 2 not in it
    assert mon.step(g, pre, Tick(), post)[1] == ["owner_authority"]
    assert mon.step(g, pre, Heartbeat(1, 1.0), post)[1] == ["owner_authority"]


# ------------------------------------------------------------------------- z3ops


def test_ite_of_equal_python_values_builds_no_term() -> None:
    c = z3.Bool("c")
    x, y = float("2.5"), float("2.5")
    assert x is not y and Z3.ite(c, x, y) is x
    assert Z3.ite(c, TaskType.IDLE, 0) is TaskType.IDLE  # an IntEnum is its int
    mixed = Z3.ite(c, 1, 1.0)  # equal, but an Int and a Real: a term of sort Real
    assert z3.is_expr(mixed) and mixed.sort() == z3.RealSort()


def test_concrete_wf_takes_receipts_held_as_z3_numerals() -> None:
    def num(task: TaskType, place: int) -> Receipt:
        return Receipt(z3.IntVal(int(task)), z3.IntVal(place), 0, z3.IntVal(place),
                       z3.IntVal(2), z3.IntVal(1), z3.RealVal(0.5))  # fmt: skip

    assert concrete_wf(num(TaskType.GO_TO_PICK, 0), 1, 1) is True
    assert concrete_wf(num(TaskType.GO_TO_PICK, 7), 1, 1) is False
