"""Two rules side by side: property verdicts, and Table 2 metrics on the same seeds.

:func:`compare_rules` checks both rules with :func:`mrtm.properties.check` (the
verdicts of ``mrtm check``, one rule after the other) and runs the
paper's experiments for both in the reference simulator with the same seeds (trial
``k`` of every experiment uses seed ``seed + k`` for both rules), so every metric
can be compared trial by trial.  Every rule, built-in or a user's, runs in the
compiled engine (its kernels compiled from the rule's definition and cached).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

from mrtm.model import PROFILES, ConfigError, MergeRule, Profile
from mrtm.properties import Report, check, expected_verdicts, report_to_dict
from mrtm.properties.check import DEFAULT_BUDGET, resolve_target
from mrtm.reference_impl.config import PAPER_ITERATIONS, PAPER_TRIALS, SimConfig
from mrtm.reference_impl.experiments import EXPERIMENTS, METRIC_LABELS, fork_map
from mrtm.reference_impl.fast import simulate_fast
from mrtm.reference_impl.sim import METRICS

# The default size is the paper's (Table 2, PAPER_TRIALS x PAPER_ITERATIONS): every
# rule runs in the compiled engine.
RuleLike = str | Profile | MergeRule


@dataclass
class Side:
    """One rule of the comparison."""

    label: str
    profile: Profile
    report: Report | None = None
    trials: dict[tuple[int, int], dict[str, float]] = field(default_factory=dict)

    @property
    def builtin(self) -> bool:
        return PROFILES.get(self.label) is self.profile

    def sim_config(self, experiment: int, seed: int, iterations: int) -> SimConfig:
        if self.builtin:
            return EXPERIMENTS[experiment].config(self.label, seed, iterations)
        return replace(
            EXPERIMENTS[experiment].config("sound", seed, iterations),
            profile=self.label,
            rule=self.profile,
        )


@dataclass(frozen=True)
class MetricRow:
    experiment: int
    metric: str
    n: int
    mean_a: float
    std_a: float
    mean_b: float
    std_b: float
    diff: float  # mean of the per-seed differences a - b
    z: float  # paired: diff / (sample std of the differences / sqrt(n))
    identical: int  # seeds on which both rules gave exactly the same value


@dataclass
class Comparison:
    a: Side
    b: Side
    experiments: list[int]
    trials: int
    iterations: int
    seed: int
    budget: float
    settings: str
    check_seconds: float = 0.0
    metric_seconds: float = 0.0

    # ------------------------------------------------------------------ data
    def verdict_rows(self) -> list[dict[str, str]]:
        """Per property: the verdict of each rule and what the manifest expects of it."""
        if self.a.report is None or self.b.report is None:
            return []
        ra, rb = self.a.report, self.b.report
        names = [v.property for v in ra.verdicts]
        exp_a = expected_verdicts(ra.manifest_key, names)
        exp_b = expected_verdicts(rb.manifest_key, names)
        table_b = rb.as_table()
        return [
            {
                "property": v.property,
                "a": v.verdict,
                "b": table_b[v.property],
                "expected_a": exp_a[v.property],
                "expected_b": exp_b[v.property],
                "method_a": v.method,
                "method_b": rb.verdict(v.property).method,
            }
            for v in ra.verdicts
        ]

    def metric_rows(self) -> list[MetricRow]:
        """Per experiment and metric: both rules' statistics (none if no trial ran)."""
        if not self.a.trials or not self.b.trials:  # run_metrics=False (--no-metrics)
            return []
        rows = []
        for e in self.experiments:
            for m in METRICS:
                xs = [self.a.trials[(e, k)][m] for k in range(self.trials)]
                ys = [self.b.trials[(e, k)][m] for k in range(self.trials)]
                rows.append(_row(e, m, xs, ys))
        return rows

    def to_dict(self) -> dict[str, Any]:
        return {
            "a": self.a.label,
            "b": self.b.label,
            "experiments": self.experiments,
            "trials": self.trials,
            "iterations": self.iterations,
            "seeds": [self.seed + k for k in range(self.trials)],
            "budget": self.budget,
            "settings": self.settings,
            "check_seconds": round(self.check_seconds, 3),
            "metric_seconds": round(self.metric_seconds, 3),
            "verdicts": self.verdict_rows(),
            "reports": {
                side.label: report_to_dict(side.report)
                for side in (self.a, self.b)
                if side.report is not None
            },
            "metrics": [r.__dict__ for r in self.metric_rows()],
            "trials_data": {
                side.label: [
                    {"experiment": e, "trial": k, "seed": self.seed + k, "metrics": v}
                    for (e, k), v in sorted(side.trials.items())
                ]
                for side in (self.a, self.b)
            },
        }

    # ------------------------------------------------------------------ text
    def format(self) -> str:
        a, b = self.a.label, self.b.label
        out = [f"mrtm compare {a} {b}"]
        rows = self.verdict_rows()
        if rows:
            w = max(len(r["property"]) for r in rows)
            wa = max(len(a), 9)
            out.append("")
            out.append(
                f"Property verdicts (mrtm check, budget {self.budget:g}s per rule, settings "
                f"{self.settings}; {self.check_seconds:.1f}s)"
            )
            out.append(f"  {'property':<{w}}  {a:<{wa}}  {b:<9}")
            differ = undecided = 0
            for r in rows:
                va = r["a"] + ("!" if r["a"] != r["expected_a"] else "")
                vb = r["b"] + ("!" if r["b"] != r["expected_b"] else "")
                # an unknown verdict is not a difference: the budget did not decide it
                open_ = "unknown" in (r["a"], r["b"])
                mark = "  <- undecided" if open_ else ("  <- differs" if r["a"] != r["b"] else "")
                differ += not open_ and r["a"] != r["b"]
                undecided += open_
                out.append(f"  {r['property']:<{w}}  {va:<{wa}}  {vb:<9}{mark}")
            out.append(
                f"  the verdicts differ on {differ} of {len(rows)} properties"
                + (f", {undecided} undecided (a larger --budget decides them)" if undecided else "")
                + "  (! = not the verdict the manifest expects)"
            )
        if self.a.trials:
            seeds = f"{self.seed}" + (f"..{self.seed + self.trials - 1}" if self.trials > 1 else "")
            out.append("")
            out.append(
                f"Table 2 metrics: {self.trials} trials (seeds {seeds}, the same for both), "
                f"{self.iterations} iterations each ({self.metric_seconds:.1f}s)"
            )
            out.append(
                "  diff = mean of the per-seed differences a - b; z = diff in standard errors "
                "of the paired differences"
            )
            for e in self.experiments:
                out.append(f"  experiment {e} ({EXPERIMENTS[e].describe()})")
                out.append(f"    {'metric':<24}{a:>20}{b:>20}{'diff':>11}{'z':>8}  same on")
                for r in (r for r in self.metric_rows() if r.experiment == e):
                    z = "-" if math.isnan(r.z) else f"{r.z:.2f}"
                    out.append(
                        f"    {METRIC_LABELS[r.metric]:<24}"
                        f"{_pm(r.mean_a, r.std_a):>20}{_pm(r.mean_b, r.std_b):>20}"
                        f"{r.diff:>+11.2f}{z:>8}  {r.identical}/{r.n}"
                    )
        return "\n".join(out)


def _pm(mean: float, std: float) -> str:
    return f"{mean:.2f} ± {std:.2f}"


def _row(e: int, m: str, xs: list[float], ys: list[float]) -> MetricRow:
    n = len(xs)
    ma, mb = sum(xs) / n, sum(ys) / n
    sa = math.sqrt(sum((x - ma) ** 2 for x in xs) / n)
    sb = math.sqrt(sum((y - mb) ** 2 for y in ys) / n)
    d = [x - y for x, y in zip(xs, ys, strict=True)]
    md = sum(d) / n
    if n > 1:
        sd = math.sqrt(sum((v - md) ** 2 for v in d) / (n - 1))
        z = md / (sd / math.sqrt(n)) if sd > 0 else (math.nan if md == 0 else math.inf)
    else:
        z = math.nan
    same = sum(x == y for x, y in zip(xs, ys, strict=True))
    return MetricRow(e, m, n, ma, sa, mb, sb, md, z, same)


# ------------------------------------------------------------------ running

#: The sides of the comparison running now (the fork-started simulation workers read them).
_SIDES: list[Side] = []
_CHECK_ARGS: dict[str, Any] = {}


def _check_side(index: int) -> tuple[int, Report]:
    side = _SIDES[index]
    # a name or module:attr as given, so that the manifest key is the one of mrtm check
    target: RuleLike = side.label if side.builtin or ":" in side.label else side.profile
    return index, check(target, **_CHECK_ARGS)


def _trial(task: tuple[int, int, int, int, int]) -> tuple[int, int, int, dict[str, float]]:
    index, e, k, seed, iterations = task
    config = _SIDES[index].sim_config(e, seed, iterations)
    return index, e, k, simulate_fast(config).metrics


def _map(fn: Callable[[Any], Any], tasks: Sequence[Any], jobs: int) -> Iterable[Any]:
    if jobs <= 1 or len(tasks) <= 1:
        return map(fn, tasks)
    return list(fork_map(fn, tasks, min(jobs, len(tasks))))


def _label(rule: RuleLike) -> str:
    return rule if isinstance(rule, str) else rule.name


def compare_rules(
    rule_a: RuleLike,
    rule_b: RuleLike,
    trials: int = PAPER_TRIALS,
    iterations: int = PAPER_ITERATIONS,
    experiments: Sequence[int] | None = None,
    seed: int = 101,
    budget: float = DEFAULT_BUDGET,
    settings: str = "ci",
    properties: Sequence[str] | None = None,
    jobs: int = 2,
    run_check: bool = True,
    run_metrics: bool = True,
) -> Comparison:
    """Check both rules and run both in the paper's experiments on the same seeds.

    ``rule_a``/``rule_b``: a built-in profile name, ``"module:attr"``, a Profile or a
    MergeRule (checked and simulated with the ``sound`` expiry rule).
    """
    if trials < 1 or iterations < 1:
        raise ConfigError(f"trials and iterations must be at least 1, got {trials}, {iterations}")
    if jobs < 1:
        raise ConfigError(f"jobs must be at least 1, got {jobs}")
    if budget <= 0:
        raise ConfigError(f"budget must be positive, got {budget}")
    exps = sorted(EXPERIMENTS) if experiments is None else sorted(set(experiments))
    for e in exps:
        if e not in EXPERIMENTS:
            raise ConfigError(f"unknown experiment {e!r}; available={sorted(EXPERIMENTS)}")
    sides = [Side(_label(r), resolve_target(r)) for r in (rule_a, rule_b)]
    comp = Comparison(sides[0], sides[1], exps, trials, iterations, seed, budget, settings)
    _SIDES[:] = sides
    _CHECK_ARGS.clear()
    _CHECK_ARGS.update(budget=budget, settings=settings, properties=properties)
    try:
        # the metrics first: forked workers start faster from a process without z3's state
        if run_metrics:
            t0 = time.perf_counter()
            # compile (or load) both rules' kernels for each world once, before forking
            worlds = {EXPERIMENTS[e].n_treasures: e for e in exps}
            for e in sorted(worlds.values()):
                for side in sides:
                    simulate_fast(side.sim_config(e, seed, 1))
            tasks = [
                (i, e, k, seed + k, iterations) for i in (0, 1) for e in exps for k in range(trials)
            ]
            for i, e, k, metrics in _map(_trial, tasks, jobs):
                sides[i].trials[(e, k)] = metrics
            comp.metric_seconds = time.perf_counter() - t0
        if run_check:
            t0 = time.perf_counter()
            # one after the other, as mrtm check runs: a check may use a second core itself
            reports = dict(map(_check_side, [0, 1]))
            sides[0].report, sides[1].report = reports[0], reports[1]
            comp.check_seconds = time.perf_counter() - t0
    finally:
        _SIDES.clear()
    return comp
