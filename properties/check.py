"""``check``: every catalog property of one rule or profile, as plain data.

>>> from mrtm.properties import check
>>> report = check("sound", properties=["merge_commutative"], budget=10)
>>> v = report.verdict("merge_commutative")
>>> v.verdict, v.method.startswith("z3")
('holds', True)

A verdict says how it was reached (``method``): ``holds`` (proved by z3, or no
counterexample up to depth k / in N examples), ``violated`` (with the shortest
counterexample found, as data: :class:`Counterexample`), ``vacuous`` (a safety or
response property whose witnesses never fired) or ``unknown`` (the budget ran out).
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from importlib import resources
from typing import Any, Literal

from mrtm.model import (
    Action,
    ConfigError,
    Env,
    Exchange,
    MergeRule,
    Model,
    Params,
    Profile,
    Schedule,
    State,
    UnknownNameError,
    profile_names,
    receipt_to_dict,
    resolve_rule,
    state_digest,
)
from mrtm.model.outputs import DEFAULT_BUDGET
from mrtm.model.rules import PROFILES

from . import z3bmc, z3checks
from .catalog import ALGEBRA, CATALOG, CLAUSES, WITNESSES, get_property
from .clauses import clause_results
from .explore import (
    Found,
    Graph,
    Lasso,
    abstract_key,
    bfs,
    class_member,
    find_lasso,
    stably_disagreeing,
    waiting,
)
from .hyp import search as hyp_search
from .iteration import IterationModel, Scenario, distance_table
from .iteration import flatten as _flatten
from .monitors import Monitor, Observations, consistency_bound, deadlock_bound, run_monitor

VerdictName = Literal["holds", "violated", "unknown", "vacuous"]


# ------------------------------------------------------------------------ data


@dataclass
class Counterexample:
    """A violation as data: replay ``actions`` from ``initial`` with ``Model(params, profile)``;
    the state after ``actions[step]`` violates (``step == -1``: the initial state)."""

    property: str
    target: str
    params: Params
    initial: State
    actions: list[Action]
    step: int
    digests: list[str]  # state_digest after every action
    method: str
    note: str = ""
    algebra: dict[str, Any] | None = None  # operands of a merge-algebra counterexample
    threshold: int | None = None  # the deadlock monitor's threshold when expiry is off
    loop: int | None = None  # a lasso: actions[loop:] repeat forever


@dataclass
class Verdict:
    property: str
    verdict: VerdictName
    method: str
    seconds: float
    details: str = ""
    counterexample: Counterexample | None = None
    data: dict[str, Any] = field(default_factory=dict)


@dataclass
class Report:
    target: str
    manifest_key: str
    budget: float
    settings: str
    verdicts: list[Verdict]
    seconds: float = 0.0
    #: Every explicit search of the check: scenario, states, transitions, depth,
    #: exhausted, seconds (pinned in the manifest for whole-catalog checks).
    explored: list[dict[str, Any]] = field(default_factory=list)
    whole_catalog: bool = False

    def verdict(self, name: str) -> Verdict:
        for v in self.verdicts:
            if v.property == name:
                return v
        raise UnknownNameError("verdict", name, [v.property for v in self.verdicts])

    def as_table(self) -> dict[str, str]:
        return {v.property: v.verdict for v in self.verdicts}


# --------------------------------------------------------------------- targets


def resolve_target(target: str | Profile | MergeRule) -> Profile:
    """A built-in profile name, ``module:attr`` (a Profile or MergeRule), or the object.

    A :class:`MergeRule` alone is checked with the ``sound`` expiry rule
    (:func:`mrtm.model.resolve_rule`).
    """
    return resolve_rule(target)


# -------------------------------------------------------------------- manifest


def load_manifest() -> dict[str, dict[str, str]]:
    """The expected verdicts of the built-in profiles (``properties/manifest.json``)."""
    text = resources.files("mrtm.properties").joinpath("manifest.json").read_text()
    data: dict[str, dict[str, str]] = json.loads(text)["expected"]
    return data


def manifest_key(target: str | Profile | MergeRule, expiration: Any = "default") -> str:
    name = target if isinstance(target, str) else target.name
    key = name if name in profile_names() and isinstance(target, str) else f"rule:{name}"
    if expiration is None:
        key += ":expiration=off"
    elif expiration != "default":
        key += f":expiration={expiration}"
    return key


def expected_verdicts(key: str, properties: Sequence[str]) -> dict[str, str]:
    """Manifest expectations; a user rule (or unknown key) expects every property to hold."""
    table = load_manifest().get(key)
    if table is None:
        return dict.fromkeys(properties, "holds")
    return {p: table.get(p, "holds") for p in properties}


def pinned_states(key: str) -> dict[str, int]:
    """The distinct-state counts the manifest pins for ``key`` (scenario -> states)."""
    text = resources.files("mrtm.properties").joinpath("manifest.json").read_text()
    table: dict[str, dict[str, int]] = json.loads(text).get("states", {})
    return dict(table.get(key, {}))


def state_drift(report: Report) -> list[tuple[str, int, int]]:
    """``(scenario, pinned, explored)`` for every search whose distinct-state count
    differs from the manifest's (whole-catalog checks of pinned keys only: a check of
    some properties stops its searches once they are decided)."""
    if not report.whole_catalog:
        return []
    pinned = pinned_states(report.manifest_key)
    return [
        (e["scenario"], pinned[e["scenario"]], e["states"])
        for e in report.explored
        if e["scenario"] in pinned and pinned[e["scenario"]] != e["states"]
    ]


def mismatches(report: Report) -> list[tuple[str, str, str]]:
    """``(property, expected, got)`` for every verdict differing from the manifest."""
    exp = expected_verdicts(report.manifest_key, [v.property for v in report.verdicts])
    return [
        (v.property, exp[v.property], v.verdict)
        for v in report.verdicts
        if exp[v.property] != v.verdict
    ]


# ------------------------------------------------------------------- scenarios


#: Expiration thresholds of the searches: small, so that expiry is reachable.
PAIR_THRESHOLD, ENERGY_THRESHOLD, TRIO_THRESHOLD, HYP_THRESHOLD = 1, 2, 3, 3

#: Count budgets of the explicit searches: the same states in the same order on
#: every machine.  ``max_depth=None``: explored until exhausted.
MAX_STATES = 200_000


@dataclass(frozen=True)
class Search:
    """One explicit search of ``check``: a scenario and its count budget."""

    scenario: Scenario
    max_depth: int | None
    threshold: int  # of the deadlock bound
    exhaustive: bool  # under the exact abstraction (explore.abstract_key), to exhaustion

    @property
    def horizon(self) -> int:
        """The largest threshold the rules and monitors compare ages with."""
        return max(self.threshold, self.scenario.params.expiration or 0)

    def abstraction(self) -> Any:
        """The exact time abstraction of this scenario (:func:`explore.abstract_key`)."""
        n = self.scenario.params.n_robots
        return abstract_key(
            self.horizon, deadlock_bound(self.threshold) + 1, consistency_bound(n - 1)
        )

    def key(self) -> Any:
        return self.abstraction() if self.exhaustive else _plain_key


def scenarios(expiration: Any = "default") -> list[Search]:
    """The explicit searches.  With ``expiration=None`` expiry is off but the deadlock
    bound keeps the scenario's default threshold.

    ``pair`` is explored to exhaustion: its energy is constant (no drain), so its
    space is finite under the exact time abstraction; ``pair-energy`` (robots that
    recharge) and ``trio`` are explored to a fixed depth.
    """

    def exp(default: int) -> int | None:
        return default if expiration == "default" else expiration

    def thr(default: int) -> int:
        return default if expiration in ("default", None) else int(expiration)

    pair = Params(
        n_robots=2, n_treasures=1, n_chargers=1, expiration=exp(PAIR_THRESHOLD),
        alpha=0.0, gamma=0.0,
    )  # fmt: skip
    energy = Params(
        n_robots=2,
        n_treasures=1,
        n_chargers=1,
        expiration=exp(ENERGY_THRESHOLD),
        initial_energy=40.035,
        low_energy=40.0,
        high_energy=40.1,
    )
    trio = Params(n_robots=3, n_treasures=1, n_chargers=1, expiration=exp(TRIO_THRESHOLD))
    ties2 = distance_table(2, [[1.0], [1.0]])
    return [
        Search(
            Scenario("pair", pair, ties2, doc="2 robots, 1 treasure, equal distances, no drain"),
            None,
            thr(PAIR_THRESHOLD),
            True,
        ),
        Search(
            Scenario("pair-energy", energy, ties2, max_silent=0, doc="2 robots that recharge"),
            7,
            thr(ENERGY_THRESHOLD),
            False,
        ),
        Search(
            Scenario("trio", trio, distance_table(3, [[1.0], [0.5], [1.0]]), doc="3 robots"),
            3,
            thr(TRIO_THRESHOLD),
            False,
        ),
    ]


def _plain_key(state: State, ghost: Any) -> Any:
    # absolute timestamps: finite only by the depth bound
    return (State(state.robots, state.clock, ()), ghost)


def hypothesis_params(expiration: Any = "default") -> tuple[Params, int]:
    """Parameters of the Hypothesis search and the threshold of its deadlock bound."""
    threshold = HYP_THRESHOLD if expiration in ("default", None) else int(expiration)
    params = Params(
        n_robots=3,
        n_treasures=2,
        n_chargers=1,
        expiration=HYP_THRESHOLD if expiration == "default" else expiration,
        initial_energy=40.05,
        low_energy=40.0,
        high_energy=40.2,
    )
    return params, threshold


# ----------------------------------------------------------------------- check


def check(
    target: str | Profile | MergeRule,
    properties: Sequence[str] | None = None,
    budget: float = DEFAULT_BUDGET,
    settings: str = "ci",
    expiration: Any = "default",
) -> Report:
    """Check ``properties`` (default: the whole catalog) of a rule or profile.

    Parameters
    ----------
    target :
        A built-in profile name, ``"module:attr"`` naming a Profile or MergeRule, or one.
    budget :
        A wall-clock cap in seconds.  The verdicts rest on count budgets only (search
        depths and distinct states, Hypothesis examples, z3 BMC depths, z3 resource
        limits), so they are the same on every machine; a search the cap stops
        leaves the properties it could still have decided ``unknown``.
    settings :
        Hypothesis settings profile: ``dev``, ``ci`` (derandomized) or ``thorough``.
    expiration :
        ``"default"`` (the scenarios' small thresholds), ``None`` (expiry off) or a threshold.
    """
    t_start = time.perf_counter()
    profile = resolve_target(target)
    builtin = any(profile is p for p in PROFILES.values())
    names = list(CATALOG) if properties is None else list(properties)
    for name in names:
        get_property(name)
    from .hyp import get_settings

    get_settings(settings)
    label = target if isinstance(target, str) else profile.name
    deadline = t_start + budget
    verdicts: dict[str, Verdict] = {}

    # ---- z3 on the rules: the clause lemmas, then the algebra and double-pick queries
    clause_res = clause_results(profile, [p for p in names if p in CLAUSES], expiration=expiration)
    algebra_results: dict[str, list[z3checks.Z3Result]] = {}
    for law in [p for p in names if p in ALGEBRA]:
        algebra_results[law] = [z3checks.algebra(profile.merge, law, n) for n in (1, 2, 3)]
    dp_results: list[z3checks.Z3Result] = []
    if "no_double_pick" in names:
        dp_results = [
            z3checks.double_pick(profile.merge, n, i, j)
            for n in (2, 3)
            for i in range(n)
            for j in range(n)
            if i != j
        ]
    thr_default = ENERGY_THRESHOLD
    exp_lemma = z3checks.expiry_bound(profile.expiry, thr_default)
    fire_lemma = z3checks.expiry_can_fire(profile.expiry, thr_default)

    # ---- z3 BMC of the small-step system, on the second core while the searches run
    bmc_props = [p for p in names if p in z3bmc.BMC_PROPERTIES]
    bmc_job = None
    if bmc_props:
        bmc_job = z3bmc.BmcJob(profile, bmc_props, expiration, deadline - time.perf_counter())

    # ---- explicit searches
    run_props = [p for p in names if p not in ALGEBRA and p not in WITNESSES and p not in CLAUSES]
    reach = [law for law, rs in algebra_results.items() if any(r.operands for r in rs)]
    searched = run_props + reach
    # witnesses asked for on their own are looked for by the BFS alone
    wanted = [] if searched else [p for p in names if p in WITNESSES]
    found: dict[str, Hit] = {}
    obs = Observations()
    notes: list[str] = []
    explored: list[dict[str, Any]] = []
    capped: list[str] = []  # the searches the wall-clock cap stopped
    t_search = time.perf_counter()
    for search in scenarios(expiration):
        sc, threshold = search.scenario, search.threshold
        if not searched and all(obs.witnesses.get(w) for w in wanted):
            break
        im = IterationModel.of(profile, sc)
        mon = Monitor(im.model, run_props, reach, threshold=threshold)

        def done(f: dict[str, Found], mon: Monitor = mon) -> bool:
            if searched:
                return all(p in f or p in found for p in searched)
            return all(obs.witnesses.get(w) or mon.obs.witnesses.get(w) for w in wanted)

        graph = Graph() if search.exhaustive else None
        res = bfs(
            im,
            mon,
            search.max_depth,
            deadline,
            MAX_STATES,
            key=search.key(),
            # an exhaustive search runs to the end: its state count is pinned, and a
            # lasso needs the whole graph
            stop_when=None if search.exhaustive else done,
            graph=graph,
            # a rule that is not built in: every transition is also taken from another
            # member of its state's class, so the abstraction is checked exact for this
            # very rule (the built-ins' exactness is tests/test_exhaustive.py's)
            member=(lambda s, g, cap=search.horizon + 1: class_member(s, g, cap))
            if search.exhaustive and not builtin
            else None,
        )
        exact = res.inexact is None
        if graph is not None and res.exhausted:
            # a lasso is the proof of "forever": it wins over a bounded-window run
            for name, lasso in _lassos(im, graph, run_props, threshold).items():
                how = f"lasso in the exhausted {sc.name} space ({lasso.depth} iterations)"
                found[name] = (lasso, sc.params, how, threshold)
        obs.merge(res.obs)
        entry: dict[str, Any] = {
            "scenario": sc.name,
            "states": res.states,
            "transitions": res.transitions,
            "depth": res.depth,
            "exhausted": res.exhausted and exact,
            "seconds": round(res.seconds, 3),
        }
        if search.exhaustive:
            entry["exact"] = exact
            entry["exact_by"] = "the test suite (a built-in rule)" if builtin else "this run"
        explored.append(entry)
        if res.capped:
            capped.append(f"BFS {sc.name}")
        how = "exhausted" if res.exhausted and exact else f"to depth {res.depth}"
        if not exact:
            assert res.inexact is not None
            bad_state, bad_env = res.inexact
            how += (
                f" (the time abstraction is not exact for this rule: two states it merges, "
                f"at clock {bad_state.clock}, step apart under {bad_env}; the search counts "
                "as bounded)"
            )
        notes.append(f"BFS {sc.name} (n={sc.params.n_robots}): {how}, {res.states} states")
        for name, f in res.found.items():
            _keep_shortest(found, name, f, sc.params, f"BFS {sc.name}, depth {f.depth}", threshold)
    todo = [p for p in searched if p not in found]
    hp, hthr = hypothesis_params(expiration)
    hres = hyp_search(
        profile,
        hp,
        todo,
        settings,
        deadline=deadline,
        monitor_args={
            "properties": run_props,
            "reach": reach,
            "threshold": hthr,
        },
    )
    obs.merge(hres.obs)
    notes.append(
        f"Hypothesis ({settings}, n={hp.n_robots}): {hres.examples} schedules"
        f"{' (budget ran out)' if hres.exhausted_budget else ''}"
    )
    for name, f in hres.found.items():
        _keep_shortest(found, name, f, hp, f"Hypothesis {settings}, shrunk", hthr)
    if hres.exhausted_budget:
        capped.append("Hypothesis")
    bmc_results = bmc_job.result() if bmc_job is not None else []
    if any(r.capped for r in bmc_results):
        capped.append("z3 BMC")
    for name, f, bp, how in z3bmc.hits(bmc_results):
        thr = z3bmc.BMC_THRESHOLD if bp.expiration is None else bp.expiration
        _keep_shortest(found, name, f, bp, how, thr)
    search_text = "; ".join(notes)
    short_search = (
        "no counterexample: BFS "
        + "/".join("exhausted" if e["exhausted"] else f"depth {e['depth']}" for e in explored)
        + f" ({sum(e['states'] for e in explored)} states), Hypothesis {hres.examples} schedules"
    )

    search_seconds = time.perf_counter() - t_search

    # ---- verdicts
    for name in names:
        t0 = time.perf_counter()
        prop = get_property(name)
        if name in clause_res:
            v = _clause_verdict(name, clause_res[name], label)
        elif prop.algebra:
            v = _algebra_verdict(name, algebra_results[name], found.get(name), profile, label)
        elif prop.kind == "sometimes":
            v = _witness_verdict(name, obs, fire_lemma, search_text, expiration is None)
        else:
            v = _run_verdict(
                name,
                found.get(name),
                obs,
                fire_lemma,
                search_text,
                capped,
                profile,
                label,
                short_search,
            )
            v.seconds += search_seconds  # the searches are shared by the run properties
            z3bmc.annotate(v, bmc_results)
            if name == "no_double_pick":
                _add_z3_double_pick(v, dp_results)
                v.seconds += sum(r.seconds for r in dp_results)
            if name == "no_permanent_deadlock":
                v.data["bound"] = (
                    "threshold + 2 iterations: "
                    + ", ".join(
                        f"{x.scenario.name}: {deadlock_bound(x.threshold)}" for x in scenarios()
                    )
                    + f", hypothesis: {deadlock_bound(hthr)}"
                )
                v.details += "; bound checked: " + v.data["bound"]
                v.data["expiry_bound_lemma"] = exp_lemma.status
                v.details += (
                    f"; z3 expiry-bound lemma (threshold {thr_default}): {exp_lemma.status}"
                )
                if exp_lemma.operands:
                    v.details += f" (receipt {exp_lemma.operands[0].short()} never expires)"
            if name == "eventual_consistency":
                v.data["bound"] = "diam(G) + 1 stable iterations"
                v.details += (
                    f"; bound checked: diam(G) + 1 (n=2: {consistency_bound(1)}, "
                    f"n=3: {consistency_bound(1)} or {consistency_bound(2)} iterations)"
                    f"; longest stable window seen {obs.max_window}"
                )
        if name not in clause_res and not (
            prop.algebra and not v.data.get("reachable", prop.name in reach)
        ):
            v.data["explored"] = explored  # the explicit searches this verdict rests on
        v.seconds += time.perf_counter() - t0
        verdicts[name] = v
    report = Report(
        label,
        manifest_key(target, expiration),
        budget,
        settings,
        [verdicts[n] for n in names],
        explored=explored,
        whole_catalog=properties is None or set(names) >= set(CATALOG),
    )
    report.seconds = time.perf_counter() - t_start
    return report


Hit = tuple[Found, Params, str, int]


def _lassos(im: IterationModel, graph: Graph, props: list[str], threshold: int) -> dict[str, Found]:
    """The liveness properties of ``props`` broken forever, as lassos of the exhausted
    graph (:func:`explore.find_lasso`), each unrolled until the bounded monitor sees it
    too, so that the trace replays as a violation.

    ``no_permanent_deadlock``: a cycle on which one robot waits, IDLE under the deadlock
    condition, through every iteration.  ``eventual_consistency``: a cycle on which the
    links stay the same connected graph and some schedule disagrees with an owner,
    through every iteration.
    """
    n = im.model.params.n_robots
    goals: list[tuple[str, Callable[[Any], bool]]] = []
    if "no_permanent_deadlock" in props:
        goals += [("no_permanent_deadlock", lambda k, i=i: waiting(k, i)) for i in range(n)]
    if "eventual_consistency" in props:
        goals.append(("eventual_consistency", lambda k: stably_disagreeing(k, n)))
    out: dict[str, Found] = {}
    for name, holds in goals:
        if name in out:
            continue
        lasso = find_lasso(graph, holds)
        if lasso is None:
            continue
        found = _unrolled(im, lasso, name, threshold)
        if found is not None:
            out[name] = found
    return out


def _unrolled(im: IterationModel, lasso: Lasso, name: str, threshold: int) -> Found | None:
    """``lasso`` with its cycle repeated until the bounded monitor of ``name`` fires
    (``None``: it never does within ``deadlock_bound + n + 2`` repetitions)."""
    n = im.model.params.n_robots
    for repeat in range(1, deadlock_bound(threshold) + n + 3):
        envs = [*lasso.prefix, *lasso.cycle * repeat]
        actions = _flatten(im, lasso.initial, envs)
        mon = Monitor(im.model, [name], [], threshold=threshold)
        first = run_monitor(mon, lasso.initial, actions).get(name)
        if first is not None:
            loop = len(_flatten(im, lasso.initial, envs[: len(envs) - len(lasso.cycle)]))
            return Found(name, lasso.initial, tuple(actions), first, len(envs), loop)
    return None


def space_lassos(
    profile: Profile,
    scenario: Scenario,
    properties: Sequence[str] = ("no_permanent_deadlock", "eventual_consistency"),
    threshold: int | None = None,
    max_states: int = 10**7,
) -> dict[str, Counterexample]:
    """The liveness properties of ``properties`` that ``scenario`` breaks forever: its
    space explored breadth first to exhaustion under the exact time abstraction,
    then a lasso of :func:`_lassos` per property, as a counterexample that replays.

    The monitors' counters are capped at 2 in the key (the lasso's conditions read
    only whether the waiting count is positive and the window at least 2), which
    keeps the search small and exact.

    Raises
    ------
    ConfigError
        If the space has more than ``max_states`` states.
    """
    thr = scenario.params.expiration if threshold is None else threshold
    thr = thr or 0
    im = IterationModel.of(profile, scenario)
    mon = Monitor(im.model, properties=list(properties), threshold=thr)
    graph = Graph()
    deadline = time.perf_counter() + 10**9  # counts bound the search, not the clock
    res = bfs(im, mon, None, deadline, max_states, key=abstract_key(thr, 2, 2), graph=graph)
    if not res.exhausted:
        raise ConfigError(f"the space has more than {max_states:,} states: no lasso search")
    found = _lassos(im, graph, list(properties), thr)
    label = profile.name
    return {
        name: _counterexample(name, (f, scenario.params, "lasso", thr), profile, label)
        for name, f in found.items()
    }


def lasso_from_envs(
    profile: Profile,
    scenario: Scenario,
    prefix: Sequence[Env],
    cycle: Sequence[Env],
    prop: str,
    method: str,
    note: str = "",
    label: str = "",
) -> Counterexample | None:
    """Another checker's lasso (the environment choices of its prefix and its cycle, as
    SPIN's acceptance-cycle trail gives them) run through mrtm's model: the
    counterexample with the cycle repeated until the bounded monitor of ``prop``
    fires; ``None`` if the cycle is not one under mrtm's time abstraction (the state
    after it differs from the state before it) or the monitor never fires."""
    im = IterationModel.of(profile, scenario)
    thr = scenario.params.expiration or 0
    mon = Monitor(im.model, properties=[prop], threshold=thr)
    key = abstract_key(thr, 2, 2)
    state = im.init_states()[0]
    ghost = mon.init(state)
    keys = []
    for k, env in enumerate([*prefix, *cycle]):
        if k == len(prefix):
            keys.append(key(state, ghost))
        for action, nxt in im.steps(state, env):
            ghost, _ = mon.step(ghost, state, action, nxt)
            state = nxt
    keys.append(key(state, ghost))
    if not cycle or keys[0] != keys[1]:
        return None
    found = _unrolled(im, Lasso(im.init_states()[0], tuple(prefix), tuple(cycle)), prop, thr)
    if found is None:
        return None
    ce = _counterexample(prop, (found, scenario.params, method, thr), profile, label)
    ce.note = note
    return ce


def _keep_shortest(
    found: dict[str, Hit], name: str, f: Found, params: Params, how: str, threshold: int
) -> None:
    old = found.get(name)
    if old is not None and old[0].loop is not None and f.loop is None:
        return  # a lasso (a proof of "forever") is kept over a bounded-window run
    if old is None or f.step < old[0].step:
        found[name] = (f, params, how, threshold)


def _counterexample(name: str, entry: Hit, profile: Profile, label: str) -> Counterexample:
    f, params, how, threshold = entry
    model = Model(params, profile)
    digests = []
    s = f.initial
    for a in f.actions:
        s = model.step(s, a)
        digests.append(state_digest(s))
    return Counterexample(
        name,
        label,
        params,
        f.initial,
        list(f.actions if f.loop is not None else f.actions[: f.step + 1]),
        f.step,
        digests if f.loop is not None else digests[: f.step + 1],
        how,
        threshold=threshold,
        loop=f.loop,
    )


def counterexample_from_envs(
    profile: Profile,
    scenario: Scenario,
    envs: Sequence[Env],
    properties: Sequence[str],
    method: str,
    note: str = "",
    label: str = "",
    threshold: int | None = None,
) -> tuple[Counterexample | None, list[State]]:
    """Another checker's run (one environment choice per iteration, as SPIN's trail
    or a Quint trace gives it) stepped through mrtm's model with its monitors:
    ``(counterexample cut at the first step that breaks one of properties, or None;
    the state after each iteration)``."""
    im = IterationModel.of(profile, scenario)
    thr = scenario.params.expiration if threshold is None else threshold
    mon = Monitor(im.model, properties=list(properties), threshold=thr or 0)
    state = initial = im.init_states()[0]
    ghost = mon.init(state)
    actions: list[Action] = []
    digests: list[str] = []
    after: list[State] = []
    for env in envs:
        for action, nxt in im.steps(state, env):
            ghost, bad = mon.step(ghost, state, action, nxt)
            actions.append(action)
            digests.append(state_digest(nxt))
            state = nxt
            broken = [p for p in properties if p in bad]
            if broken:
                ce = Counterexample(
                    broken[0], label or profile.name, scenario.params, initial, actions,
                    len(actions) - 1, digests, method, note=note,
                )  # fmt: skip
                return ce, after
        after.append(state)
    return None, after


def _algebra_verdict(
    name: str,
    results: list[z3checks.Z3Result],
    reached: Hit | None,
    profile: Profile,
    label: str,
) -> Verdict:
    secs = sum(r.seconds for r in results)
    timings = {r.query: round(r.seconds, 4) for r in results}
    cex = next((r for r in results if r.status == "counterexample"), None)
    if cex is None:
        if all(r.status == "proved" for r in results):
            return Verdict(
                name,
                "holds",
                "z3: proved for n = 1, 2, 3",
                secs,
                "proved on symbolic schedules (wf_receipt domain)",
                data={"z3_seconds": timings},
            )
        # a resource limit, a query beyond z3 (status unknown), or a model that did not replay
        why = "; ".join(
            f"{r.query}: {r.note or 'no answer (resource limit reached or beyond z3)'}"
            for r in results
            if r.status != "proved"
        )
        return Verdict(name, "unknown", "z3: no answer", secs, why, data={"z3_seconds": timings})
    operands = [_sched_dicts(s) for s in cex.operands]
    algebra = {
        "law": name,
        "n": cex.n,
        "now": cex.now,
        "operands": operands,
        "lhs": _sched_dicts(cex.data["lhs"]),
        "rhs": _sched_dicts(cex.data["rhs"]),
    }
    pretty = " ; ".join(" ".join(r.short() for r in s) for s in cex.operands)
    details = f"z3 counterexample (n={cex.n}, now={cex.now}): {pretty}"
    if reached is not None:
        ce = _counterexample(name, reached, profile, label)
        ce.algebra = algebra
        ce.note = (
            "reachable: at the last step (an Exchange) the schedules of the robots present "
            "break the law"
        )
        details += f"; reachable from the initial state ({reached[2]}, {len(ce.actions)} steps)"
        return Verdict(
            name,
            "violated",
            f"z3 (n={cex.n}) + reachability search",
            secs,
            details,
            ce,
            data={"z3_seconds": timings, "reachable": True},
        )
    init = _synthetic_state(cex.operands, cex.now or 0)
    params = Params(
        n_robots=cex.n, n_treasures=z3checks.N_TREASURES, n_chargers=z3checks.N_CHARGERS
    )
    ce = Counterexample(
        name,
        label,
        params,
        init,
        [],
        -1,
        [],
        f"z3 (n={cex.n})",
        note="not reached from the initial state within the search budget",
        algebra=algebra,
    )
    details += "; not reached from the initial state within the search budget"
    return Verdict(
        name,
        "violated",
        f"z3 (n={cex.n})",
        secs,
        details,
        ce,
        data={"z3_seconds": timings, "reachable": False},
    )


def _clause_verdict(name: str, r: Any, label: str) -> Verdict:
    """The verdict of a clause lemma (:mod:`mrtm.properties.clauses`), its replay as
    the counterexample (a run of the model that shows the clause broken)."""
    ce = None
    if r.verdict == "violated" and r.replay is not None and r.replay.actions:
        rp = r.replay
        ce = Counterexample(
            name,
            label,
            rp.params,
            rp.initial,
            list(rp.actions),
            len(rp.actions) - 1,
            [state_digest(s) for s in rp.states[1:]],
            f"z3 clause lemma ({r.scenario})" if r.scenario else "z3 clause lemma",
            note=r.detail,
        )
    method = {
        "holds": "z3: proved",
        "vacuous": "z3: proved, premise never met",
        "violated": "z3 clause lemma, replayed in the model",
        "unknown": "z3: no answer within the resource limit",
    }[r.verdict]
    return Verdict(name, r.verdict, method, r.seconds, r.detail, ce)  # type: ignore[arg-type]


def _synthetic_state(scheds: list[Schedule], now: int) -> State:
    from mrtm.model import RobotState

    robots = tuple(RobotState(s, 50.0) for s in scheds[: len(scheds[0])])
    while len(robots) < len(scheds[0]):
        robots += (RobotState(scheds[0], 50.0),)
    return State(robots, now, ())


def _sched_dicts(s: Schedule) -> list[dict[str, Any]]:
    return [receipt_to_dict(r) for r in s]


def _witness_verdict(
    name: str,
    obs: Observations,
    fire_lemma: z3checks.Z3Result,
    search_text: str,
    expiry_off: bool = False,
) -> Verdict:
    count = obs.witnesses.get(name, 0)
    if count:
        return Verdict(
            name,
            "holds",
            "witnessed in the explicit search",
            0.0,
            f"fired {count} times; {search_text}",
        )
    if name == "expiry_happens" and expiry_off:
        return Verdict(
            name,
            "violated",
            "expiry switched off",
            0.0,
            "Params(expiration=None): no receipt ever expires",
        )
    if name == "expiry_happens" and fire_lemma.data.get("never"):
        return Verdict(
            name,
            "violated",
            "z3: Check Expiration can never fire",
            fire_lemma.seconds,
            fire_lemma.note,
        )
    return Verdict(name, "unknown", "not witnessed within the budget", 0.0, search_text)


def _run_verdict(
    name: str,
    entry: Hit | None,
    obs: Observations,
    fire_lemma: z3checks.Z3Result,
    search_text: str,
    capped: Sequence[str],
    profile: Profile,
    label: str,
    short_search: str = "",
) -> Verdict:
    prop = get_property(name)
    if entry is not None:
        ce = _counterexample(name, entry, profile, label)
        return Verdict(
            name,
            "violated",
            entry[2],
            0.0,
            f"counterexample of {len(ce.actions)} steps, violated at step {ce.step}",
            ce,
        )
    if capped:  # a search the clock stopped might still have found a counterexample
        return Verdict(
            name,
            "unknown",
            "the time cap was reached",
            0.0,
            f"stopped by the wall-clock cap before their count budgets: {', '.join(capped)} "
            f"(a larger --budget decides it); {search_text}",
        )
    missing = [w for w in prop.witnesses if not obs.witnesses.get(w)]
    if prop.kind == "eventually" and not obs.antecedents.get(name):
        missing.append(f"{name} antecedent")
    if missing:
        extra = ""
        if "expiry_happens" in missing and fire_lemma.data.get("never"):
            extra = " (z3: expiry can never fire)"
        return Verdict(
            name,
            "vacuous",
            "witnesses never fired",
            0.0,
            f"never fired: {', '.join(missing)}{extra}; {search_text}",
        )
    return Verdict(
        name,
        "holds",
        short_search,
        0.0,
        search_text
        + "; witnesses fired: "
        + ", ".join(f"{w} x{obs.witnesses.get(w, 0)}" for w in prop.witnesses),
    )


def _add_z3_double_pick(v: Verdict, results: list[z3checks.Z3Result]) -> None:
    timings = {r.query: round(r.seconds, 4) for r in results}
    v.data["z3_seconds"] = timings
    if all(r.status == "proved" for r in results):
        v.method = "z3: proved for every exchange, n = 2, 3; " + v.method
        v.details += "; z3: no pair of schedules leads to a double pick"
        return
    cex = next((r for r in results if r.status == "counterexample"), None)
    if cex is not None:
        v.details += (
            "; z3 pair: "
            + " ; ".join(" ".join(r.short() for r in s) for s in cex.operands)
            + f" (Exchange({cex.data['i']}, {cex.data['j']}), now={cex.now})"
        )
        if v.verdict != "violated":
            v.details += " — not reached from the initial state"


def report_to_dict(report: Report) -> dict[str, Any]:
    """JSON-ready view of a report (counterexamples summarised; traces are written apart)."""
    out = asdict(report)
    for v in out["verdicts"]:
        v.pop("counterexample", None)
    return out


def replay_violation(ce: Counterexample, profile: Profile) -> int | None:
    """Re-run a counterexample with the monitors: the first step violating its property."""
    if ce.algebra is not None and not ce.actions:
        return None
    model = Model(ce.params, profile)
    reach = [ce.property] if ce.property in ALGEBRA else []
    run = [] if reach else [ce.property]
    mon = Monitor(model, run, reach, threshold=ce.threshold)
    first = run_monitor(mon, ce.initial, ce.actions)
    return first.get(ce.property)


__all__ = [
    "Counterexample",
    "Exchange",
    "Report",
    "Verdict",
    "check",
    "expected_verdicts",
    "load_manifest",
    "manifest_key",
    "mismatches",
    "replay_violation",
    "report_to_dict",
    "pinned_states",
    "resolve_target",
    "state_drift",
]
