"""``check()``: the verdicts the issue pins, on the real profiles."""

from __future__ import annotations

import pytest

from mrtm.model import Exchange, Model, TaskType, get_profile
from mrtm.properties import check, expected_verdicts, load_manifest, mismatches, replay_violation
from mrtm.properties.catalog import ALGEBRA, CATALOG
from mrtm.properties.check import resolve_target
from mrtm.properties.examples import farther_keeps


def _replays(v, profile) -> None:
    ce = v.counterexample
    assert ce is not None
    assert replay_violation(ce, profile) == ce.step
    model = Model(ce.params, profile)
    s = ce.initial
    for a in ce.actions:
        s = model.step(s, a)
    assert len(ce.digests) == len(ce.actions)


@pytest.mark.untraced
def test_printed_deadlocks_with_a_short_counterexample() -> None:
    # the budget is a ceiling: the search stops when it finds the violation (~5 s idle)
    report = check("printed", properties=["no_permanent_deadlock", "expiry_happens"])
    v = report.verdict("no_permanent_deadlock")
    assert v.verdict == "violated"
    ce = v.counterexample
    assert ce is not None and len(ce.actions) <= 40
    _replays(v, get_profile("printed"))
    model = Model(ce.params, get_profile("printed"))
    s = ce.initial
    for a in ce.actions:
        s = model.step(s, a)
    idle = [k for k in range(len(s.robots)) if s.own(k).task == TaskType.IDLE]
    # the waiting robot still believes a stale pick claim of a peer that moved on
    assert any(
        r.task == TaskType.GO_TO_PICK and r.robot_id != k and s.own(r.robot_id).task != r.task
        for k in idle
        for r in s.robots[k].schedule
    )
    w = report.verdict("expiry_happens")
    assert w.verdict == "violated" and "z3" in w.method  # its expiry never fires


@pytest.mark.untraced
def test_authors_algebra_violated_by_z3_and_reachable(small_budgets: None) -> None:
    report = check("authors", properties=["merge_commutative", "merge_associative"])
    comm = report.verdict("merge_commutative")
    assert comm.verdict == "violated" and comm.method.startswith("z3")
    ce = comm.counterexample
    assert ce is not None and ce.algebra is not None
    assert len(ce.algebra["operands"]) == 2  # a concrete pair of schedules
    assert comm.data["reachable"] is True
    last = ce.actions[ce.step]
    assert isinstance(last, Exchange)
    _replays(comm, get_profile("authors"))
    assert report.verdict("merge_associative").verdict == "violated"
    assert len(report.verdict("merge_associative").counterexample.algebra["operands"]) == 3


@pytest.mark.untraced
def test_authors_without_expiry_deadlocks() -> None:
    report = check("authors", properties=["no_permanent_deadlock"], expiration=None)
    v = report.verdict("no_permanent_deadlock")
    assert v.verdict == "violated"
    assert v.counterexample.params.expiration is None
    _replays(v, get_profile("authors"))


@pytest.mark.untraced
def test_authors_owner_authority_is_broken_by_equal_timestamps(small_budgets: None) -> None:
    report = check("authors", properties=["owner_authority"])
    v = report.verdict("owner_authority")
    assert v.verdict == "violated"
    ce = v.counterexample
    assert isinstance(ce.actions[ce.step], Exchange)
    _replays(v, get_profile("authors"))


@pytest.mark.untraced
def test_broken_example_rule_is_caught() -> None:
    report = check(farther_keeps, properties=["no_double_pick"])
    v = report.verdict("no_double_pick")
    assert v.verdict == "violated"
    assert "z3 pair" in v.details
    ce = v.counterexample
    model = Model(ce.params, farther_keeps)
    s = ce.initial
    for a in ce.actions:
        s = model.step(s, a)
    ex = ce.actions[-1]
    assert s.own(ex.robot).task == s.own(ex.peer).task == TaskType.GO_TO_PICK
    assert mismatches(report) == [("no_double_pick", "holds", "violated")]


def _holds_everywhere_none_vacuous(report) -> None:
    assert not any("time cap" in v.details for v in report.verdicts)
    table = report.as_table()
    assert set(table) == set(CATALOG)
    assert all(v == "holds" for v in table.values()), table
    for law in ALGEBRA:
        assert report.verdict(law).method.startswith("z3: proved")
    assert report.verdict("no_double_pick").method.startswith("z3: proved")
    assert not mismatches(report)


@pytest.mark.untraced
def test_sound_holds_everywhere_none_vacuous_at_small_budgets(small_budgets: None) -> None:
    # every checker runs (z3 clauses and algebra, BMC, the three searches, Hypothesis)
    # on count budgets that a unit test affords; the full budgets are the slow test's
    _holds_everywhere_none_vacuous(check("sound"))


@pytest.mark.slow
def test_sound_holds_everywhere_none_vacuous() -> None:
    # (its time is a benchmark's figure, benchmarks/bench_check.py: never a test's)
    _holds_everywhere_none_vacuous(check("sound"))


def test_manifest_covers_the_builtin_profiles() -> None:
    m = load_manifest()
    for key in ("printed", "authors", "sound", "authors:expiration=off"):
        assert set(m[key]) == set(CATALOG)
    assert m["printed"]["no_permanent_deadlock"] == "violated"
    assert m["sound"] == dict.fromkeys(CATALOG, "holds")
    assert expected_verdicts("rule:mine", ["no_death"]) == {"no_death": "holds"}


def test_user_rule_resolution() -> None:
    p = resolve_target("mrtm.properties.examples:farther_keeps")
    assert p.name == "farther_keeps"
    p2 = resolve_target("mrtm.properties.examples:sound_copy")  # a bare MergeRule
    assert p2.expiry.name == "sound"
    from mrtm.model import ConfigError, UnknownNameError

    with pytest.raises(UnknownNameError) as exc:
        resolve_target("mrtm.properties.examples:nope")
    assert "farther_keeps" in exc.value.available
    with pytest.raises(ConfigError):
        resolve_target("no_such_module_xyz:rule")
    with pytest.raises(ConfigError):
        resolve_target("mrtm.properties.examples:annotations")
    with pytest.raises(UnknownNameError):
        resolve_target("sond")


@pytest.mark.slow
@pytest.mark.parametrize("key", ["printed", "authors", "sound", "authors:expiration=off"])
def test_full_check_matches_the_manifest(key: str) -> None:
    name, _, rest = key.partition(":")
    report = check(name, expiration=None if rest else "default")
    assert not mismatches(report), mismatches(report)
