"""The alternative rules (model/alternatives.py): registry, behaviour, z3, manifest, simulator."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest
import z3
from hypothesis import given, settings
from hypothesis import strategies as st

from mrtm.model import (
    NO_PLACE,
    PROFILES,
    PY,
    Exchange,
    Model,
    Params,
    Receipt,
    Schedule,
    TaskType,
    UnknownNameError,
    get_profile,
    profile_names,
)
from mrtm.model.alternatives import ALTERNATIVES, SOURCES
from mrtm.properties import check, load_manifest, mismatches, z3checks
from mrtm.properties.catalog import ALGEBRA, CATALOG, CLAUSES
from mrtm.properties.iteration import Env, IterationModel, Scenario, distance_table
from mrtm.properties.z3ops import Z3, decode_receipt, receipt_eq, schedule_eq, sym_schedule
from mrtm.reference_impl.config import SimConfig
from mrtm.reference_impl.fast import simulate_fast
from mrtm.reference_impl.sim import simulate_model

PICK, IDLE = TaskType.GO_TO_PICK, TaskType.IDLE
NAMES = ("authors_noexp", "cbaa", "lease", "lww")
ROOT = Path(__file__).resolve().parents[1]


def rec(k, task=IDLE, ts=0, prio=1, dist=0.0, loc=None):
    if task == PICK and loc is None:
        loc = 0
    loc = NO_PLACE if loc is None else loc
    return Receipt(task, loc, k, loc, ts, prio, dist)


def sched(*rs):
    return Schedule(tuple(rs))


# ------------------------------------------------------------------ registry


def test_alternatives_are_registered_profiles() -> None:
    names = profile_names()
    assert names == sorted(names)
    assert set(NAMES) <= set(names) and {"printed", "authors", "sound"} <= set(names)
    for name in NAMES:
        p = get_profile(name)
        assert p is ALTERNATIVES[name] is PROFILES[name] and p.name == name
        assert name in SOURCES
    with pytest.raises(UnknownNameError) as err:
        get_profile("lwww")
    assert err.value.available == names


def test_alternatives_module_imports_only_the_model() -> None:
    tree = ast.parse((ROOT / "model" / "alternatives.py").read_text())
    for node in ast.walk(tree):
        assert not isinstance(node, ast.Import), "plain imports: none needed"
        if isinstance(node, ast.ImportFrom):
            if node.level == 0:  # the standard library, for types only
                assert node.module in ("__future__", "collections.abc", "typing"), node.module
            else:
                assert node.level == 1 and node.module in ("ops", "receipt", "rules", "rule_parts")


# ------------------------------------------------------------------------ lww


def test_lww_newest_wins_whatever_the_priority() -> None:
    lww = get_profile("lww").merge
    a = sched(rec(0, PICK, ts=3), rec(1, ts=5, prio=0))  # an expired receipt, newer
    b = sched(rec(0, IDLE, ts=4, prio=0), rec(1, PICK, ts=4))
    out = lww.combine(PY, a, b, 6)
    assert out[0] == b[0] and out[1] == a[1]  # timestamp decides, priority never does


def test_lww_ties_broken_by_contents_both_ways() -> None:
    lww = get_profile("lww").merge
    x, y = rec(0, PICK, ts=2, dist=0.5), rec(0, PICK, ts=2, dist=1.0)
    assert lww.combine(PY, sched(x), sched(y), 3) == lww.combine(PY, sched(y), sched(x), 3)
    assert lww.combine(PY, sched(x), sched(y), 3)[0] == y  # larger content wins


def test_lww_has_no_closest_robot_rule_and_its_tombstone_beats_the_owner() -> None:
    lww = get_profile("lww")
    both = sched(rec(0, PICK, ts=1, dist=0.5), rec(1, PICK, ts=1, dist=1.0))
    a, b = lww.merge.merge(PY, both, both, 0, 1, 2)
    assert a[0].task == b[1].task == PICK  # both keep treasure 0
    # expiry is a delete stamped with the observer's clock ...
    tomb = lww.expiry.expire(PY, rec(1, PICK, ts=0), 2, 1)
    assert (tomb.task, tomb.timestamp, tomb.priority) == (IDLE, 2, 0)
    # ... which overwrites the owner's own, fresher-but-older-stamped receipt
    mine = sched(rec(0, ts=1), tomb)
    theirs = sched(rec(0, ts=1), rec(1, PICK, ts=1))
    _, b2 = lww.merge.merge(PY, mine, theirs, 0, 1, 2)
    assert b2[1] == tomb


def test_lww_laws_hold_beyond_the_z3_domain() -> None:
    """lww reaches claims with priority 0 (outside wf_receipt); its order is total on
    every field value, so the laws hold with no domain constraint at all."""
    lww = get_profile("lww").merge
    now = z3.Int("now")
    a, b, c = (sym_schedule(x, 2) for x in "abc")
    laws = [
        schedule_eq(lww.combine(Z3, a, b, now), lww.combine(Z3, b, a, now)),
        schedule_eq(
            lww.combine(Z3, lww.combine(Z3, a, b, now), c, now),
            lww.combine(Z3, a, lww.combine(Z3, b, c, now), now),
        ),
        schedule_eq(lww.combine(Z3, a, a, now), a),
    ]
    for law in laws:
        s = z3.Solver()
        s.add(z3.Not(law))
        assert s.check() == z3.unsat


# ----------------------------------------------------------------------- cbaa


def test_cbaa_leaves_on_equal_timestamps_so_combine_is_left_biased() -> None:
    cbaa = get_profile("cbaa").merge
    x, y = rec(0, IDLE, ts=2, prio=0), rec(0, PICK, ts=2)
    assert cbaa.combine(PY, sched(x), sched(y), 3)[0] == x
    assert cbaa.combine(PY, sched(y), sched(x), 3)[0] == y  # not commutative
    assert cbaa.combine(PY, sched(x), sched(rec(0, PICK, ts=3)), 4)[0].timestamp == 3


def test_cbaa_outbid_participant_releases_ties_to_the_lower_id() -> None:
    cbaa = get_profile("cbaa").merge
    a = sched(rec(0, PICK, ts=1, dist=1.0), rec(1, ts=0), rec(2, ts=0))
    b = sched(rec(0, ts=0), rec(1, PICK, ts=1, dist=0.5), rec(2, ts=0))
    a2, b2 = cbaa.merge(PY, a, b, 0, 1, 5)
    assert a2 == b2 and a2[0] == Receipt(IDLE, NO_PLACE, 0, NO_PLACE, 5, 1, 0.0)
    assert a2[1] == b[1]  # the higher bid (closer) keeps treasure 0
    tie = sched(rec(0, ts=0), rec(1, PICK, ts=1, dist=1.0), rec(2, ts=0))
    a3, b3 = cbaa.merge(PY, a, tie, 0, 1, 5)
    assert a3[0] == a[0] and a3[1].task == IDLE  # equal bids: the lower id wins


def test_cbaa_algebra_by_z3() -> None:
    from mrtm.properties import z3checks

    cbaa = get_profile("cbaa").merge
    comm = z3checks.algebra(cbaa, "merge_commutative", 1)
    assert comm.status == "counterexample"
    x, y = comm.operands[0][0], comm.operands[1][0]
    assert x.timestamp == y.timestamp and x != y  # the leave-on-tie rule
    for law in ("merge_associative", "merge_idempotent"):
        assert z3checks.algebra(cbaa, law, 2).status == "proved"


# ---------------------------------------------------------------------- lease


def test_lease_voids_only_unrenewed_claims() -> None:
    lease = get_profile("lease").expiry
    stale_claim = rec(1, PICK, ts=0)
    void = lease.expire(PY, stale_claim, 5, 3)
    assert (void.task, void.priority, void.timestamp) == (IDLE, 0, 0)
    assert lease.expire(PY, stale_claim, 3, 3) == stale_claim  # renewed within the lease
    charging = Receipt(TaskType.RECHARGING, 100, 1, 100, 0, 1, 0.0)
    assert lease.expire(PY, charging, 50, 3) == charging  # not a claim: never void


def test_lease_lapsed_owner_yields_even_when_closer() -> None:
    lease = get_profile("lease").merge
    # robot 1 saw robot 0's claim lapse (priority 0) and took treasure 0 itself;
    # robot 0 comes back still picking treasure 0, and is closer
    a = sched(rec(0, PICK, ts=9, dist=0.2), rec(1, ts=0))
    b = sched(rec(0, IDLE, ts=2, prio=0), rec(1, PICK, ts=9, dist=0.9))
    a2, b2 = lease.merge(PY, a, b, 0, 1, 9)
    assert a2 == b2
    assert a2[0] == Receipt(IDLE, NO_PLACE, 0, NO_PLACE, 9, 1, 0.0) and a2[1] == b[1]
    # neither lapsed: the closer claimant keeps it, as in sound
    b_live = sched(rec(0, PICK, ts=2), rec(1, PICK, ts=9, dist=0.9))
    a3, _ = lease.merge(PY, a, b_live, 0, 1, 9)
    assert a3[0] == a[0] and a3[1].task == IDLE


# ---------------------------------------------------------- authors, no expiry


def test_authors_noexp_is_authors_with_expiration_off() -> None:
    sc_params = Params(n_robots=2, n_treasures=1, n_chargers=1, expiration=1)
    off = Params(n_robots=2, n_treasures=1, n_chargers=1, expiration=None)
    table = distance_table(2, [[1.0], [1.0]])
    a = IterationModel.of(get_profile("authors_noexp"), Scenario("s", sc_params, table))
    b = IterationModel.of(get_profile("authors"), Scenario("s", off, table))
    sa, sb = a.init_states()[0], b.init_states()[0]
    envs = [Env(((0, 1),)), Env(()), Env((), frozenset({0, 1})), Env(()), Env(())] * 3
    for env in envs:
        sa, sb = a.next_state(sa, env), b.next_state(sb, env)
        assert sa == sb


# ------------------------------------------------------- z3 runs the same code


@settings(max_examples=30, deadline=None, derandomize=True)
@given(
    ts=st.lists(st.integers(-1, 4), min_size=4, max_size=4),
    prio=st.lists(st.integers(0, 1), min_size=2, max_size=2),
    dist=st.lists(st.sampled_from((0.5, 1.0)), min_size=2, max_size=2),
    name=st.sampled_from(("lww", "cbaa", "lease")),
)
def test_z3_merge_agrees_with_python(ts, prio, dist, name) -> None:
    def r(k, t, p, d):
        return rec(k, PICK if p else IDLE, ts=t, prio=p, dist=d if p else 0.0)

    a = sched(r(0, ts[0], prio[0], dist[0]), r(1, ts[1], 1, dist[1]))
    b = sched(r(0, ts[2], 1, dist[1]), r(1, ts[3], prio[1], dist[0]))
    merge = get_profile(name).merge
    want = merge.merge(PY, a, b, 0, 1, 5)
    sa, sb = sym_schedule("a", 2), sym_schedule("b", 2)
    s = z3.Solver()
    for sym, con in ((sa, a), (sb, b)):
        for r1, r2 in zip(sym, con, strict=True):
            s.add(receipt_eq(r1, r2))
    assert s.check() == z3.sat
    got = tuple(
        Schedule(tuple(decode_receipt(s.model(), x) for x in side))
        for side in merge.merge(Z3, sa, sb, 0, 1, 5)
    )
    assert got == want


# ------------------------------------------------------------- the manifest


def test_manifest_has_every_alternative() -> None:
    m = load_manifest()
    for key in (*NAMES, "cbaa:expiration=off"):
        assert set(m[key]) == set(CATALOG), key
    assert m["authors_noexp"] == m["authors:expiration=off"]
    # the run and algebra properties (the clause lemmas: tests/test_clauses.py)
    def broken(key: str) -> set[str]:
        return {p for p, v in m[key].items() if v != "holds" and p not in CLAUSES}

    assert broken("lww") == {"no_double_pick", "owner_authority"}
    assert broken("cbaa") == {"merge_commutative"}
    assert broken("lease") == set()


@pytest.mark.untraced
def test_pinned_verdicts_lww(small_budgets: None) -> None:
    # a violation stops the searches as soon as it is found: the budget is only a ceiling
    props = ["merge_commutative", "no_double_pick", "owner_authority"]
    report = check("lww", properties=props)
    assert report.manifest_key == "lww" and not mismatches(report)
    assert report.verdict("merge_commutative").method.startswith("z3: proved")
    dp = report.verdict("no_double_pick")
    assert dp.verdict == "violated" and "z3 pair" in dp.details
    # owner_authority: in the last step, an Exchange, a participant's own receipt is
    # replaced by the other's copy of it (a tombstone stamped later than the owner's
    # last heartbeat, or a copy with the same timestamp and larger contents)
    oa = report.verdict("owner_authority").counterexample
    model = Model(oa.params, get_profile("lww"))
    s = oa.initial
    for act in oa.actions[:-1]:
        s = model.step(s, act)
    last = oa.actions[-1]
    assert isinstance(last, Exchange)
    post = model.step(s, last)
    overwritten = [
        (k, other)
        for k, other in ((last.robot, last.peer), (last.peer, last.robot))
        if post.own(k) != s.own(k) and post.own(k) == s.robots[other].schedule[k]
    ]
    assert overwritten, (s, post)


@pytest.mark.untraced
def test_pinned_verdicts_cbaa_and_lease_algebra() -> None:
    cbaa = check("cbaa", properties=list(ALGEBRA))
    assert not mismatches(cbaa)
    assert cbaa.verdict("merge_commutative").data["reachable"] is True
    lease = check("lease", properties=list(ALGEBRA))  # z3 only: no search
    assert not mismatches(lease)
    assert all(v.method.startswith("z3: proved") for v in lease.verdicts)
    lease_merge = get_profile("lease").merge
    assert all(
        z3checks.double_pick(lease_merge, n, i, j).status == "proved"
        for n in (2, 3) for i in range(n) for j in range(n) if i != j
    )  # fmt: skip


@pytest.mark.untraced
def test_pinned_verdicts_authors_noexp() -> None:
    report = check(
        "authors_noexp", properties=["no_permanent_deadlock", "expiry_happens"],
    )
    assert not mismatches(report)
    assert "never fire" in report.verdict("expiry_happens").method


@pytest.mark.slow
@pytest.mark.parametrize("key", [*NAMES, "cbaa:expiration=off"])
def test_full_check_of_each_alternative_matches_the_manifest(key: str) -> None:
    name, _, rest = key.partition(":")
    report = check(name, expiration=None if rest else "default")
    assert report.manifest_key == key
    assert not mismatches(report), mismatches(report)


# ------------------------------------------------------------------ simulator


@pytest.mark.untraced
@pytest.mark.parametrize("name", NAMES)
def test_each_alternative_runs_in_the_engine_as_in_the_model_simulator(name: str) -> None:
    config = SimConfig(profile=name, iterations=150, seed=7)
    a, b = simulate_fast(config, record_every=50), simulate_model(config, record=True)
    assert a.metrics == b.metrics and a.energies == b.energies
    assert (a.own_tasks == b.own_tasks).all() and a.final_state == b.final_state
    assert a.poses is not None and a.poses.shape == (4, 3, 5)
    assert b.poses is not None and (a.poses == b.poses[::50]).all()


def test_authors_noexp_in_the_simulator_is_authors_with_expiration_off() -> None:
    kw = {"iterations": 400, "seed": 3, "sensing_range": 0.3}
    noexp = simulate_fast(SimConfig(profile="authors_noexp", **kw))
    off = simulate_fast(SimConfig(profile="authors", expiration=None, **kw))
    assert noexp.metrics == off.metrics
    assert (noexp.own_tasks == off.own_tasks).all()
