"""The property catalog: named values, looked up by name.

Every property says what kind it is (``always``: a safety invariant over steps;
``eventually``: a bounded response; ``sometimes``: a vacuity witness that must be
seen at least once), what it quantifies over and under which assumptions it is
checked.  The evaluation on runs lives in :mod:`mrtm.properties.monitors`, the z3
queries in :mod:`mrtm.properties.z3checks`.

>>> get_property("no_double_pick").kind
'always'
>>> get_property("no_dubble_pick")
Traceback (most recent call last):
...
mrtm.model.errors.UnknownNameError: unknown property 'no_dubble_pick'; available=[...]
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from mrtm.model import UnknownNameError

Kind = Literal["always", "eventually", "sometimes"]


@dataclass(frozen=True)
class Property:
    """A catalog entry.

    Attributes
    ----------
    name, kind, quantifies, assumptions, doc :
        What the property is; ``quantifies`` and ``assumptions`` are prose for reports.
    witnesses :
        Names of ``sometimes`` properties that must fire for a pass of this
        property not to be vacuous.
    algebra :
        True for the merge-algebra properties (decided by z3 on the rule itself).
    clause :
        True for the clause lemmas (:mod:`mrtm.properties.clauses`): one clause of the
        protocol, decided by a z3 lemma on the rule functions, not by the run checkers.
    """

    name: str
    kind: Kind
    quantifies: str
    assumptions: str
    doc: str
    witnesses: tuple[str, ...] = ()
    algebra: bool = False
    clause: bool = False


_SYM = (
    "symbolic schedules of n = 1, 2, 3 robots whose receipts satisfy the domain constraint "
    "(wf_receipt: task/place encoding, priority 0 or 1, timestamps in -1..now, distance >= 0), "
    "and a symbolic clock now"
)
_RUNS = (
    "runs of the iteration model (the authors' iteration order: SetLinks; Expire all; per "
    "robot Arrive?, Exchange per neighbour ascending, Drain, Act, Heartbeat; Tick) under "
    "every environment choice of links, arrivals and silences up to the explored depth, "
    "and Hypothesis disconnection schedules"
)
_BMC = (
    "; and z3 bounded model checking of every small-step run (any interleaving of the "
    "model's actions, links chosen freely) of up to k steps from the initial state, "
    "n = 2 and 3 robots, one treasure, one charger, threshold 1"
)

_CLAUSE_DOMAIN = (
    "every receipt satisfies wf_receipt; a robot's own receipt is live, DEAD exactly when the "
    "robot is dead; an expired copy is an output of the profile's own expiry rule (none with "
    "expiration off); no copy of robot k is fresher than k's own receipt"
)


def _clause(name: str, statement: str, scenario: str, source: str) -> Property:
    return Property(
        name,
        "always",
        f"{statement}; z3 lemma over {scenario}, every clock now >= 0 and every expiration "
        "threshold >= 0 (properties/clauses.py)",
        _CLAUSE_DOMAIN,
        source,
        clause=True,
    )


_PAIR = "two robots' symbolic schedules"
_TRIO = "three robots' symbolic schedules (participants 0, 1 and a third robot)"

_CLAUSE_PROPERTIES = (
    _clause(
        "priority_order",
        "after robot h expires its copy of a third robot and exchanges with robot o, both hold "
        "o's live copy when it is newer than the news h retired",
        _TRIO + ", h = 0, 1",
        "Algorithm 3 lines 2-5: the receipt of lower priority is replaced by the one of higher "
        "priority (an observer's expiry does not outrank the owner's newer news)",
    ),
    _clause(
        "timestamp_order",
        "after an exchange both robots hold, for a third robot, the later of two copies of "
        "equal priority and different timestamps",
        _TRIO,
        "Algorithm 3 lines 6-9: at equal priority the latest timestamp replaces the other",
    ),
    _clause(
        "timestamp_tie",
        "after an exchange both robots hold the same one of two different copies of a third "
        "robot with equal priority and equal timestamp",
        _TRIO,
        "Algorithm 3, the case its branches skip: equal priority and equal timestamp",
    ),
    _clause(
        "closest_keeps",
        "of two robots that picked one treasure apart (each one's copy of the other older than "
        "the other's receipt), after their exchange the closer still has its claim and the "
        "farther does not, whichever robot is closer and whichever starts",
        _PAIR,
        "Algorithm 3 lines 12-13: the robot closest to the treasure keeps the task, the rest "
        "re-assign an idle task",
    ),
    _clause(
        "distance_tie",
        "of two robots that picked one treasure apart at equal distances, after their exchange "
        "exactly one still has its claim, whichever starts",
        _PAIR,
        "Algorithm 3's while loop on equal distances (the paper leaves the tie open)",
    ),
    _clause(
        "pick_vs_collection",
        "a robot picking a treasure and a robot carrying that treasure both keep their own "
        "receipts when they exchange",
        _PAIR,
        "Table 1: Pick/Pick is judged by distance, Pick/Collection by timestamp and priority",
    ),
    _clause(
        "loser_yields_itself",
        "an exchange writes no receipt about a third robot: every third party's entry of both "
        "results is one of the two copies it had (the loser of a conflict writes its own IDLE)",
        _TRIO + ", every pair of participants",
        "Section III-C: priority 1 means written by its real owner; the losers re-assign "
        "themselves an idle task",
    ),
    _clause(
        "expiry_fires",
        "Check Expiration turns every live copy with now - timestamp > threshold into an "
        "expired receipt (priority 0); with expiration off, any copy older than now",
        "one symbolic copy in a schedule of two",
        "Algorithm 2 lines 3-4 with the worked example's sign: now - timestamp > EXPIRATION "
        "and priority > 0",
    ),
    _clause(
        "expiry_only_live",
        "Check Expiration leaves an expired copy (priority 0) unchanged",
        "one symbolic copy in a schedule of two",
        "Algorithm 2 line 4: only receipts with priority > 0 expire",
    ),
    _clause(
        "expiry_output",
        "whatever Check Expiration writes is IDLE, with no places, priority 0 and distance 0",
        "one symbolic copy in a schedule of two",
        "Algorithm 2 line 6: the expired receipt is an IDLE receipt with priority 0",
    ),
    _clause(
        "expiry_spares_young",
        "Check Expiration leaves a copy with now - timestamp <= threshold unchanged",
        "one symbolic copy in a schedule of two",
        "Algorithm 2 line 3: only receipts older than the threshold expire",
    ),
    _clause(
        "expired_copy_kept",
        "a copy robot h has just expired (retiring news of timestamp t) is still that expired "
        "receipt after an exchange with a robot whose copy is stamped <= t",
        _TRIO + ", h = 0, 1",
        "Section III-C: expired information is replaced only by strictly newer news",
    ),
    _clause(
        "heartbeat_news_spreads",
        "a heartbeat stamps the owner's receipt with now and its distance, and in the exchange "
        "that follows both robots take that receipt (or the owner's yield of a beaten claim), "
        "whether the owner starts the exchange or not",
        _PAIR,
        "The task receipt's 'Timestamp: current global timestamp' (docs/semantics.md section 7)",
    ),
    _clause(
        "dead_is_final",
        "a robot drained to energy 0 (or already dead) is DEAD, stamped now, and not alive; "
        "Act leaves its receipt and energy as they are; the next Drain keeps it DEAD",
        "one robot's symbolic state (energy, carrying, alive, schedule)",
        "DEAD handling (docs/semantics.md section 6): energy <= 0 is DEAD for good",
    ),
    _clause(
        "dead_receipt_spreads",
        "an exchange started by a dead robot changes nothing; after one a live robot starts "
        "with a dead robot, both hold the dead robot's DEAD receipt",
        _PAIR,
        "DEAD handling (docs/semantics.md section 6): a DEAD robot starts no merges, the others "
        "still merge with it",
    ),
    _clause(
        "charger_least_used",
        "an IDLE robot below the low energy mark goes to the charger with the fewest "
        "GO_TO_RECHARGE / RECHARGING / WAIT_FOR_RECHARGING receipts in its schedule, the lower "
        "index on ties",
        "three robots' symbolic schedules, two chargers",
        "Charger rules (docs/semantics.md section 9): the least-used charger of the robot's "
        "own schedule",
    ),
)

CATALOG: dict[str, Property] = {
    p.name: p
    for p in (
        Property(
            "merge_commutative",
            "always",
            "combine(a, b) == combine(b, a) for all " + _SYM,
            "combine is MergeRule.combine (merge with no participants), closest-robot step included",
            "The schedule merge does not depend on who starts it.",
            algebra=True,
        ),
        Property(
            "merge_associative",
            "always",
            "combine(combine(a, b), c) == combine(a, combine(b, c)) for all " + _SYM,
            "as merge_commutative",
            "Gossip order does not matter.",
            algebra=True,
        ),
        Property(
            "merge_idempotent",
            "always",
            "combine(a, a) == a for all " + _SYM,
            "as merge_commutative",
            "Hearing the same news twice changes nothing.",
            algebra=True,
        ),
        Property(
            "no_double_pick",
            "always",
            "every Exchange(i, j) step: afterwards robot i's own receipt and robot j's own "
            "receipt are not both GO_TO_PICK on the same treasure; z3 over all pairs of "
            "schedules (n = 2, 3), and " + _RUNS + _BMC,
            "none beyond the receipt domain",
            "Two robots that have just talked never both head for the same treasure.",
            witnesses=("pick_conflict",),
        ),
        Property(
            "eventual_consistency",
            "eventually",
            "once the link graph stays one connected graph G and no robot's own task changes "
            "for diam(G) + 1 complete iterations, every schedule shows every robot's true task; "
            + _RUNS,
            "expiration threshold > diam(G) + 1 (news on a connected graph is never older than "
            "that); the bound diam(G) + 1 is reported",
            "Gossip on a connected graph converges within a diameter-based bound.",
        ),
        Property(
            "no_permanent_deadlock",
            "eventually",
            "an alive robot that is IDLE with energy >= low_energy at the end of an iteration "
            "while some treasure is not GO_TO_PICK in the own receipt of any alive, "
            "non-silent robot, stays IDLE through at most threshold + 2 consecutive "
            "iterations; " + _RUNS,
            "the condition is sampled at iteration ends; without expiry the same bound is "
            "used (threshold of the checked parameters); z3 lemma: a live peer receipt "
            "written at t is IDLE after expiry at any now >= t + threshold + 1",
            "A robot does not wait forever on a peer that went away (the paper's motivation).",
        ),
        Property(
            "no_stale_resurrection",
            "always",
            "after robot k's copy of robot m expires (retiring news of timestamp t), k's copy "
            "is never again a live (priority > 0) receipt with timestamp <= t, unless k takes "
            "m's own current receipt from m itself in an Exchange of k and m; " + _RUNS + _BMC,
            "one shared clock",
            "Expired information is never replaced by information at most as old.",
            witnesses=("expiry_happens",),
        ),
        Property(
            "owner_authority",
            "always",
            "robot k's own receipt changes only by k's own Act, Heartbeat or Drain, or in an "
            "Exchange that k takes part in by yielding a GO_TO_PICK claim that another receipt "
            "of the participants contested, to a fresh IDLE receipt (timestamp now, priority "
            "1); " + _RUNS + _BMC,
            "none",
            "Nobody else rewrites what a robot is doing, except the closest-robot rule.",
            witnesses=("pick_conflict", "treasure_completed"),
        ),
        Property(
            "charger_exclusive",
            "always",
            "at every step at most one robot's own receipt is RECHARGING at each charger; "
            + _RUNS
            + _BMC,
            "energy parameters tight enough that robots recharge within the explored depth",
            "A charger serves one robot at a time.",
            witnesses=("recharge_happens",),
        ),
        Property(
            "no_death",
            "always",
            "no robot reaches DEAD; " + _RUNS,
            "arrivals are chosen by the environment; drains use distance 0 (no geometry), "
            "so energy falls by alpha (+ gamma when carrying) per iteration",
            "Energy management keeps every robot alive.",
            witnesses=("recharge_happens",),
        ),
        Property(
            "pick_conflict",
            "sometimes",
            "some step where two robots' own receipts are GO_TO_PICK on the same treasure",
            "none",
            "Witness: the closest-robot rule has something to resolve.",
        ),
        Property(
            "expiry_happens",
            "sometimes",
            "some Expire step that changes a receipt",
            "none",
            "Witness: message expiration fires.",
        ),
        Property(
            "treasure_completed",
            "sometimes",
            "some Act step that turns GO_TO_COLLECTION into IDLE",
            "none",
            "Witness: work gets done.",
        ),
        Property(
            "recharge_happens",
            "sometimes",
            "some step after which a robot's own receipt is RECHARGING",
            "none",
            "Witness: energy management is exercised.",
        ),
        *_CLAUSE_PROPERTIES,
    )
}

ALGEBRA = tuple(p.name for p in CATALOG.values() if p.algebra)
WITNESSES = tuple(p.name for p in CATALOG.values() if p.kind == "sometimes")
#: The clause lemmas, decided by :func:`mrtm.properties.clauses.clause_results`.
CLAUSES = tuple(p.name for p in CATALOG.values() if p.clause)
#: Properties evaluated by the run monitors.
RUN_PROPERTIES = tuple(
    p.name for p in CATALOG.values() if not p.algebra and not p.clause and p.kind != "sometimes"
)


def get_property(name: str) -> Property:
    """The catalog entry ``name``; :class:`UnknownNameError` lists the names."""
    try:
        return CATALOG[name]
    except KeyError:
        raise UnknownNameError("property", name, CATALOG) from None


def property_names() -> list[str]:
    """Catalog names in catalog order."""
    return list(CATALOG)
