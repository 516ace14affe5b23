"""The clause lemmas (properties/clauses.py): proofs for sound, broken rules caught with
replays that show the break, the catalog, the manifest and the clause table of the docs."""

from __future__ import annotations

import json
import re
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
import z3

from mrtm.model import (
    PY,
    ConfigError,
    Expire,
    ExpiryRule,
    MergeRule,
    Model,
    Ops,
    Profile,
    Receipt,
    Schedule,
    State,
    TaskType,
    UnknownNameError,
    beaten_claim,
    charger,
    expired_receipt,
    get_profile,
    idle_receipt,
    join_receipt,
    machine,
)
from mrtm.properties import clauses
from mrtm.properties.catalog import CATALOG, CLAUSES, RUN_PROPERTIES, get_property
from mrtm.properties.check import load_manifest
from mrtm.properties.clauses import (
    CLAUSE_LEMMAS,
    ClauseResult,
    Scenario,
    action_text,
    clause_results,
    decide,
)
from mrtm.properties.examples import farther_keeps

DOCS = Path(__file__).resolve().parent.parent / "docs"
SOUND = get_profile("sound")
PICK, COLL, IDLE, DEAD = (
    TaskType.GO_TO_PICK,
    TaskType.GO_TO_COLLECTION,
    TaskType.IDLE,
    TaskType.DEAD,
)


# ------------------------------------------------------- small broken rules


def _lex_gt(ops: Ops, pairs: list[tuple[Any, Any]]) -> Any:
    result: Any = False
    for x, y in reversed(pairs):
        result = ops.or_(x > y, ops.and_(x == y, result))
    return result


def _live_first(ops: Ops, x: Receipt, y: Receipt) -> Any:
    # BUG: at equal timestamps the live receipt ranks above the expiry of that news
    keys = [(x.timestamp, y.timestamp), (x.priority, y.priority), (x.task, y.task)]
    keys += [(x.location, y.location), (x.prev_location, y.prev_location)]
    return _lex_gt(ops, [*keys, (x.distance, y.distance)])


def _live_first_join(ops: Ops, x: Receipt, y: Receipt) -> Receipt:
    return ops.ite(_live_first(ops, y, x), y, x)


def _expired_first(ops: Ops, x: Receipt, y: Receipt) -> Receipt:
    # BUG: an expired receipt outranks any live news, however fresh
    return ops.ite(x.priority == 0, x, ops.ite(y.priority == 0, y, join_receipt(ops, x, y)))


def _ignore_dead(ops: Ops, x: Receipt, y: Receipt) -> Receipt:
    # BUG: a DEAD receipt is never taken from the other side
    return ops.ite(y.task == DEAD, x, ops.ite(x.task == DEAD, y, join_receipt(ops, x, y)))


def _beaten_ties_both(ops: Ops, s: Schedule, e: int) -> Any:
    # BUG: on equal distances both claimants are beaten (no id tie-break)
    re = s[e]
    beats = [
        ops.and_(rf.task == PICK, rf.prev_location == re.prev_location, rf.distance <= re.distance)
        for f, rf in enumerate(s)
        if f != e
    ]
    return ops.and_(re.task == PICK, ops.or_(*beats))


def _beaten_by_carrier(ops: Ops, s: Schedule, e: int) -> Any:
    # BUG: a robot carrying the treasure counts as a rival claimant
    re = s[e]
    beats = [
        ops.and_(
            ops.or_(rf.task == PICK, rf.task == COLL),
            rf.prev_location == re.prev_location,
            ops.or_(rf.distance < re.distance, rf.distance == re.distance if f < e else False),
        )
        for f, rf in enumerate(s)
        if f != e
    ]
    return ops.and_(re.task == PICK, ops.or_(*beats))


def _sound_like(
    join: Callable[[Ops, Receipt, Receipt], Receipt] = join_receipt,
    *,
    own: bool = True,
    beaten: Callable[[Ops, Schedule, int], Any] = beaten_claim,
    rewrite_all: bool = False,
    peer_written: bool = True,
) -> Callable[..., tuple[Schedule, Schedule]]:
    """The sound merge's shape, with one part swapped for a broken one."""

    def merge(
        ops: Ops, a: Schedule, b: Schedule, i: int | None, j: int | None, now: Any
    ) -> tuple[Schedule, Schedule]:
        out = []
        for k, (ra, rb) in enumerate(zip(a, b, strict=True)):
            if own and k == i:
                out.append(ra)
            elif own and k == j:
                out.append(rb)
            else:
                out.append(join(ops, ra, rb))
        s = Schedule(tuple(out))
        who = range(len(s)) if rewrite_all else [p for p in (i, j) if p is not None]
        for p in who:
            lost = beaten(ops, s, p)
            s = s.replace(p, ops.ite(lost, idle_receipt(p, timestamp=now), s[p]))
        if not peer_written and j is not None:  # BUG: only the initiator writes back
            return s, b.replace(j, s[j])
        return s, s

    return merge


def _merge_leave(
    ops: Ops, a: Schedule, b: Schedule, i: int | None, j: int | None, now: Any
) -> tuple[Schedule, Schedule]:
    # BUG: on equal timestamps each side keeps its own copy ("leave")
    na, nb = [], []
    for k, (ra, rb) in enumerate(zip(a, b, strict=True)):
        if k in (i, j):
            mine = ra if k == i else rb
            na.append(mine)
            nb.append(mine)
        else:
            na.append(ops.ite(rb.timestamp > ra.timestamp, rb, ra))
            nb.append(ops.ite(ra.timestamp > rb.timestamp, ra, rb))
    return Schedule(tuple(na)), Schedule(tuple(nb))


def _merge(name: str, fn: Callable[..., tuple[Schedule, Schedule]]) -> Profile:
    return Profile(name, SOUND.expiry, MergeRule(name, fn, name), name)


def _expiry(name: str, fn: Callable[..., Receipt]) -> Profile:
    return Profile(name, ExpiryRule(name, fn, name), SOUND.merge, name)


def _expire_late(ops: Ops, r: Receipt, now: Any, threshold: Any) -> Receipt:
    # BUG: off by one, fires a tick late
    fire = ops.and_(now - r.timestamp > threshold + 1, r.priority > 0)
    return ops.ite(fire, expired_receipt(r.robot_id, r.timestamp), r)


def _expire_again(ops: Ops, r: Receipt, now: Any, threshold: Any) -> Receipt:
    # BUG: no priority test, and the expired receipt is stamped now: expired copies expire again
    return ops.ite(now - r.timestamp > threshold, expired_receipt(r.robot_id, now), r)


def _expire_priority_1(ops: Ops, r: Receipt, now: Any, threshold: Any) -> Receipt:
    # BUG: the expired receipt keeps priority 1
    fire = ops.and_(now - r.timestamp > threshold, r.priority > 0)
    return ops.ite(fire, idle_receipt(r.robot_id, timestamp=r.timestamp, priority=1), r)


def _expire_young(ops: Ops, r: Receipt, now: Any, threshold: Any) -> Receipt:
    # BUG: >= instead of >, a receipt exactly threshold old expires
    fire = ops.and_(now - r.timestamp >= threshold, r.priority > 0)
    return ops.ite(fire, expired_receipt(r.robot_id, r.timestamp), r)


def _drain_never_dies(
    ops: Ops, p: Any, own: Receipt, energy: Any, carrying: Any, distance: Any, now: Any
) -> Any:
    # BUG: dead below 0 only, but energy is floored at 0, so nobody ever dies
    loss = p.alpha + p.beta * distance + p.gamma * ops.ite(carrying, 1.0, 0.0)
    e = energy - loss
    e = ops.ite(e < 0, 0.0, e)
    died = e < 0
    dead = Receipt(DEAD, -1, own.robot_id, -1, now, own.priority, own.distance)
    return ops.ite(died, dead, own), e, died


def _most_used_on_ties(ops: Ops, schedule: Schedule, n_chargers: int) -> Any:
    # BUG: ties go to the higher index
    def count(c: int) -> Any:
        return machine.charger_load(ops, schedule, c)

    best: Any = charger(0)
    best_count = count(0)
    for c in range(1, n_chargers):
        n = count(c)
        fewer = n <= best_count
        best = ops.ite(fewer, charger(c), best)
        best_count = ops.ite(fewer, n, best_count)
    return best


# ---------------------------------------- what each break looks like on the replay


def _holder(actions: list[Any]) -> tuple[int, int]:
    (h,) = [a.robot for a in actions if isinstance(a, Expire)]
    return h, 1 - h


def _copies(s: State, k: int = 2) -> tuple[Receipt, Receipt]:
    return s.robots[0].schedule[k], s.robots[1].schedule[k]


def _shows_priority(res: ClauseResult) -> bool:
    first, last = res.replay.states[0], res.replay.states[-1]
    h, o = _holder(res.replay.actions)
    news = first.robots[o].schedule[2]
    fresher = news.priority == 1 and news.timestamp > first.robots[h].schedule[2].timestamp
    return fresher and _copies(last) != (news, news)


def _shows_timestamp(res: ClauseResult) -> bool:
    x, y = _copies(res.replay.states[0])
    newer = x if x.timestamp > y.timestamp else y
    return x.timestamp != y.timestamp and _copies(res.replay.states[-1]) != (newer, newer)


def _shows_tie(res: ClauseResult) -> bool:
    x, y = _copies(res.replay.states[0])
    a, b = _copies(res.replay.states[-1])
    c, d = _copies(res.replay.compare_states[-1])
    return x.timestamp == y.timestamp and x != y and not (a == b == c == d and a in (x, y))


def _claims(s: State) -> tuple[Receipt, Receipt]:
    return s.own(0), s.own(1)


def _shows_farther_keeps(res: ClauseResult) -> bool:
    (c0, c1), (f0, f1) = _claims(res.replay.states[0]), _claims(res.replay.states[-1])
    farther = 0 if c0.distance > c1.distance else 1
    kept = (f0, f1)[farther]
    return (
        c0.task == c1.task == PICK and kept.task == PICK and kept.prev_location == c0.prev_location
    )


def _keeper(first: State, last: State) -> int | None:
    """The robot that alone still picks the contested treasure, or None."""
    t = first.own(0).prev_location
    keeps = [p for p in (0, 1) if last.own(p).task == PICK and last.own(p).prev_location == t]
    return keeps[0] if len(keeps) == 1 else None


def _shows_tie_keeper(res: ClauseResult) -> bool:
    (c0, c1), first = _claims(res.replay.states[0]), res.replay.states[0]
    k = _keeper(first, res.replay.states[-1])
    k2 = _keeper(first, res.replay.compare_states[-1])
    return c0.distance == c1.distance and (k is None or k2 is None or k != k2)


def _shows_yield_to_carrier(res: ClauseResult) -> bool:
    (c0, c1), (f0, _) = _claims(res.replay.states[0]), _claims(res.replay.states[-1])
    return c0.task == PICK and c1.task == COLL and f0.task == IDLE


def _shows_third_party_rewrite(res: ClauseResult) -> bool:
    (ex,) = res.replay.actions
    (k,) = {0, 1, 2} - {ex.robot, ex.peer}
    first, last = res.replay.states[0], res.replay.states[-1]
    had = {first.robots[ex.robot].schedule[k], first.robots[ex.peer].schedule[k]}
    return any(last.robots[h].schedule[k] not in had for h in (ex.robot, ex.peer))


def _shows_no_fire(res: ClauseResult) -> bool:
    (before, after), p = (res.replay.states[0], res.replay.states[-1]), res.replay.params
    r = before.robots[0].schedule[1]
    stale = before.clock - r.timestamp > p.expiration
    return stale and r.priority == 1 and after.robots[0].schedule[1].priority == 1


def _shows_reexpiry(res: ClauseResult) -> bool:
    before, after = res.replay.states[0], res.replay.states[-1]
    return before.robots[0].schedule[1].priority == 0 and after != before


def _shows_priority_1(res: ClauseResult) -> bool:
    before, after = res.replay.states[0], res.replay.states[-1]
    r = after.robots[0].schedule[1]
    return r != before.robots[0].schedule[1] and r.priority == 1


def _shows_young_expired(res: ClauseResult) -> bool:
    (before, after), p = (res.replay.states[0], res.replay.states[-1]), res.replay.params
    r = before.robots[0].schedule[1]
    return before.clock - r.timestamp <= p.expiration and after.robots[0].schedule[1] != r


def _shows_resurrection(res: ClauseResult) -> bool:
    first, expired, last = res.replay.states
    h, _ = _holder(res.replay.actions)
    retired = first.robots[h].schedule[2]
    e, now = expired.robots[h].schedule[2], last.robots[h].schedule[2]
    return e.priority == 0 and now != e and now.timestamp <= retired.timestamp


def _shows_heartbeat_lost(res: ClauseResult) -> bool:
    beat, last = res.replay.states[1], res.replay.states[-1]
    o = res.replay.actions[0].robot
    mine = beat.own(o)
    return last.robots[0].schedule[o] != mine or last.robots[1].schedule[o] != mine


def _shows_undead(res: ClauseResult) -> bool:
    drained = res.replay.states[1]
    own = drained.own(0)
    dead = own.task == DEAD and own.timestamp == drained.clock and not drained.robots[0].alive
    return drained.robots[0].energy == 0 and not dead


def _shows_dead_unknown(res: ClauseResult) -> bool:
    first, last = res.replay.states[0], res.replay.states[-1]
    dead = first.own(1)
    return dead.task == DEAD and (last.robots[0].schedule[1] != dead or last.own(1) != dead)


def _shows_charger_tie(res: ClauseResult) -> bool:
    first, last = res.replay.states[0], res.replay.states[-1]
    sched = first.robots[0].schedule
    counts = [
        sum(
            r.task in (TaskType.GO_TO_RECHARGE, TaskType.RECHARGING, TaskType.WAIT_FOR_RECHARGING)
            and r.location == charger(c)
            for r in sched
        )
        for c in (0, 1)
    ]
    want = charger(1) if counts[1] < counts[0] else charger(0)
    return last.own(0).task == TaskType.GO_TO_RECHARGE and last.own(0).location != want


def _patch(target: str, fn: Any) -> Callable[[pytest.MonkeyPatch], None]:
    def apply(mp: pytest.MonkeyPatch) -> None:
        mp.setattr(machine, target, fn)

    return apply


#: clause -> (a broken profile, a machine patch or None, what the replay must show)
BROKEN: dict[str, tuple[Profile, Any, Callable[[ClauseResult], bool]]] = {
    "priority_order": (_merge("expired_first", _sound_like(_expired_first)), None, _shows_priority),
    "timestamp_order": (
        _merge("initiator_only", _sound_like(peer_written=False)),
        None,
        _shows_timestamp,
    ),
    "timestamp_tie": (_merge("leave", _merge_leave), None, _shows_tie),
    "closest_keeps": (farther_keeps, None, _shows_farther_keeps),
    "distance_tie": (
        _merge("ties_both", _sound_like(beaten=_beaten_ties_both)),
        None,
        _shows_tie_keeper,
    ),
    "pick_vs_collection": (
        _merge("carrier_rival", _sound_like(beaten=_beaten_by_carrier)),
        None,
        _shows_yield_to_carrier,
    ),
    "loser_yields_itself": (
        _merge("rewrite_all", _sound_like(rewrite_all=True)),
        None,
        _shows_third_party_rewrite,
    ),
    "expiry_fires": (_expiry("late", _expire_late), None, _shows_no_fire),
    "expiry_only_live": (_expiry("again", _expire_again), None, _shows_reexpiry),
    "expiry_output": (_expiry("priority_1", _expire_priority_1), None, _shows_priority_1),
    "expiry_spares_young": (_expiry("young", _expire_young), None, _shows_young_expired),
    "expired_copy_kept": (
        _merge("live_first", _sound_like(_live_first_join)),
        None,
        _shows_resurrection,
    ),
    "heartbeat_news_spreads": (
        _merge("no_own", _sound_like(own=False)),
        None,
        _shows_heartbeat_lost,
    ),
    "dead_is_final": (SOUND, _patch("drain", _drain_never_dies), _shows_undead),
    "dead_receipt_spreads": (
        _merge("ignore_dead", _sound_like(_ignore_dead, own=False)),
        None,
        _shows_dead_unknown,
    ),
    "charger_least_used": (
        SOUND,
        _patch("least_used_charger", _most_used_on_ties),
        _shows_charger_tie,
    ),
}


# ---------------------------------------------------------------------- tests


@pytest.mark.untraced
def test_every_clause_is_proved_for_sound() -> None:
    results = clause_results("sound")
    assert set(results) == set(CLAUSES)
    for name, r in results.items():
        assert r.status == "proved", (name, r.detail)
        assert not r.vacuous and r.verdict == "holds", name
        assert r.replay is None and r.operands == {}


@pytest.mark.parametrize("name", list(BROKEN))
def test_a_broken_rule_gives_a_counterexample_that_replays(
    name: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    profile, patch, shows = BROKEN[name]
    if patch is not None:
        patch(monkeypatch)
    r = decide(name, profile)
    assert r.status == "counterexample", r.detail
    assert r.verdict == "violated" and r.replay is not None
    # the decoded operands are the replay's initial schedules
    assert r.operands["schedules"] == {
        i: rs.schedule for i, rs in enumerate(r.replay.initial.robots)
    }
    assert r.operands["now"] == r.replay.initial.clock
    # the replay is a run of the model, and it shows the break
    model = Model(r.replay.params, profile)
    s = r.replay.initial
    states = [s]
    for a in r.replay.actions:
        s = model.step(s, a)
        states.append(s)
    assert states == r.replay.states
    assert shows(r), (r.detail, r.replay)
    assert all(action_text(a) in r.detail for a in r.replay.actions)


def test_the_same_rule_passes_where_only_another_clause_is_broken() -> None:
    # farther_keeps breaks the closest-robot rule, not the receipt order or the expiry
    results = clause_results(
        farther_keeps, ["timestamp_order", "expired_copy_kept", "expiry_fires"]
    )
    assert {r.verdict for r in results.values()} == {"holds"}


def test_vacuous_proofs_where_the_expiry_never_fires() -> None:
    results = clause_results(
        "printed", ["expired_copy_kept", "expiry_output", "expiry_spares_young"]
    )
    assert results["expired_copy_kept"].verdict == "vacuous"
    assert results["expiry_output"].verdict == "vacuous"
    assert results["expiry_spares_young"].verdict == "holds"  # its premise does hold
    off = clause_results("sound", ["expiry_fires", "expiry_output"], expiration=None)
    assert off["expiry_fires"].verdict == "violated" and off["expiry_output"].verdict == "vacuous"
    assert off["expiry_fires"].replay is not None
    assert off["expiry_fires"].replay.params.expiration is None


@pytest.mark.untraced
def test_known_violations_of_the_paper_profiles() -> None:
    authors = clause_results("authors", ["expired_copy_kept", "loser_yields_itself"])
    r = authors["expired_copy_kept"]
    # the authors' expired receipt (timestamp -1) gives way to news no newer than it retired
    h, _ = _holder(r.replay.actions)
    assert r.replay.states[1].robots[h].schedule[2].timestamp == -1
    assert _shows_resurrection(r)
    assert _shows_third_party_rewrite(authors["loser_yields_itself"])
    printed = decide("closest_keeps", "printed")
    assert _shows_farther_keeps(printed)  # Algorithm 3 as printed: B keeps its own claim


def test_a_fixed_threshold() -> None:
    r = decide("expiry_spares_young", _expiry("young", _expire_young), expiration=2)
    assert r.status == "counterexample" and r.replay is not None
    assert r.operands["threshold"] == 2 and r.replay.params.expiration == 2
    assert decide("expiry_spares_young", "sound", expiration=2).verdict == "holds"


def test_rlimit_runs_out_to_unknown() -> None:
    r = decide("loser_yields_itself", "authors", rlimit=1)
    assert r.status == "unknown" and r.verdict == "unknown"
    assert "rlimit" in r.detail and r.replay is None


def test_a_model_that_does_not_replay_is_not_a_counterexample() -> None:
    # premise true on z3 terms, false on Python values: z3's answer cannot be replayed
    base = CLAUSE_LEMMAS["expiry_output"]

    def scenarios(ctx: clauses.Context) -> list[Scenario]:
        sc = base.scenarios(ctx)[0]
        sc.premise = lambda ops, v, st: ops is not PY
        sc.violation = lambda ops, v, st: True
        return [sc]

    r = decide(clauses.Clause("expiry_output", scenarios), "sound")
    assert r.status == "unknown" and "did not replay" in r.detail
    assert r.replay is not None  # kept for inspection


def test_names_are_checked() -> None:
    with pytest.raises(UnknownNameError) as exc:
        clause_results("sound", ["closest_keep"])
    assert "closest_keeps" in exc.value.available
    with pytest.raises(UnknownNameError):
        decide("expiry_output", "sond")
    for bad in (-1, "off", 1.5):
        with pytest.raises(ConfigError):
            decide("expiry_output", "sound", expiration=bad)


# ---------------------------------------------------------- catalog and docs


def test_catalog_tells_clauses_apart() -> None:
    assert tuple(CLAUSE_LEMMAS) == CLAUSES
    assert not set(CLAUSES) & set(RUN_PROPERTIES)
    for name in CLAUSES:
        p = get_property(name)
        assert p.clause and p.kind == "always" and not p.algebra and not p.witnesses
        assert CLAUSE_LEMMAS[name].entry is p
    assert not any(p.clause for n, p in CATALOG.items() if n not in CLAUSES)


def _table(text: str, heading: str) -> list[list[str]]:
    section = text.split(heading, 1)[1].split("\n## ", 1)[0].split("\n### ", 1)[0]
    rows = [ln for ln in section.splitlines() if ln.startswith("|")]
    assert len(rows) > 2, heading
    return [[c.strip() for c in ln.strip("|").split("|")] for ln in rows[2:]]


def test_the_clause_table_names_every_property() -> None:
    rows = _table((DOCS / "properties.md").read_text(), "### The clause table")
    named = set()
    root = Path(__file__).resolve().parent.parent
    for clause, props, checker in rows:
        assert clause and checker, (clause, props, checker)
        found = re.findall(r"`([a-z_]+)`", props)
        named.update(found)
        if not found:  # no catalog property: the tests named must exist
            assert props.startswith("—"), clause
            cited = re.findall(r"`(tests/[a-z_]+\.py)::([a-z_]+)`", checker)
            assert cited, clause
            for path, test in cited:
                assert f"def {test}(" in (root / path).read_text(), (path, test)
    assert set(CATALOG) <= named, set(CATALOG) - named
    assert named <= set(CATALOG), named - set(CATALOG)


def test_the_docs_verdict_table_is_the_manifest() -> None:
    text = (DOCS / "properties.md").read_text()
    rows = _table(text, "### Clause verdicts")
    section = text.split("### Clause verdicts", 1)[1]
    first = next(ln for ln in section.splitlines() if ln.startswith("|"))
    header = [c.strip().strip("`") for c in first.strip("|").split("|")]
    manifest = load_manifest()
    assert set(header[1:]) == set(manifest)
    assert [r[0].strip("`") for r in rows] == list(CLAUSES)
    for row in rows:
        name = row[0].strip("`")
        for key, cell in zip(header[1:], row[1:], strict=True):
            assert cell.strip("*") == manifest[key][name], (name, key)


def test_manifest_has_every_clause() -> None:
    m = json.loads((Path(clauses.__file__).parent / "manifest.json").read_text())["expected"]
    for key, table in m.items():
        assert set(CLAUSES) <= set(table), key
    assert all(m["sound"][c] == "holds" for c in CLAUSES)


# the default run's; authors' (21 s under coverage) and lease's lemmas are the slow
# run's (authors' known violations stay in test_known_violations_of_the_paper_profiles)
FAST_KEYS = ["printed", "lww", "cbaa:expiration=off"]
ALL_KEYS = sorted(
    json.loads((Path(clauses.__file__).parent / "manifest.json").read_text())["expected"]
)


@pytest.mark.untraced
@pytest.mark.parametrize("key", FAST_KEYS)
def test_clause_results_match_the_manifest(key: str) -> None:
    name, _, rest = key.partition(":")
    got = clause_results(name, expiration=None if rest else "default")
    want = load_manifest()[key]
    assert {n: r.verdict for n, r in got.items()} == {n: want[n] for n in CLAUSES}


@pytest.mark.slow
@pytest.mark.parametrize("key", [k for k in ALL_KEYS if k not in FAST_KEYS])
def test_clause_results_match_the_manifest_everywhere(key: str) -> None:
    name, _, rest = key.partition(":")
    got = clause_results(name, expiration=None if rest else "default")
    want = load_manifest()[key]
    assert {n: r.verdict for n, r in got.items()} == {n: want[n] for n in CLAUSES}


def test_z3_terms_stay_out_of_results() -> None:
    r = decide("heartbeat_news_spreads", _merge("no_own", _sound_like(own=False)))
    values = [r.operands["now"], r.operands["threshold"], r.operands["distance"]]
    assert not any(isinstance(v, z3.ExprRef) for v in values)
    assert isinstance(r.replay.actions[0].distance, float)
