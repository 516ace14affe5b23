"""Check a merge rule from a test suite: the verdicts and trace files of ``mrtm check``.

:func:`check_rule` runs :func:`mrtm.properties.check` on a rule, writes the trace of
every violation exactly where ``mrtm check --traces DIR`` writes it (same file name,
same document), and compares each verdict with its expectation (the manifest for a
built-in profile, "holds" for a user rule, or what you pass in ``expected``).  Each
:class:`Outcome` has a readable :meth:`~Outcome.message` naming the property, the
verdict, how it was reached, the violating step and the trace file.

:func:`pytest_suite` turns that into a test class, one test per property::

    # tests/test_my_rule.py
    from mrtm.tools import pytest_suite

    TestMyRule = pytest_suite("my_package.rules:my_rule")

The same checks are available without writing a test file through the pytest plugin
(:mod:`mrtm.tools.pytest_plugin`): ``pytest --mrtm-rule my_package.rules:my_rule``.
``docs/ci.md`` has a complete CI workflow.
"""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mrtm.model import ConfigError, MergeRule, Model, Profile, Tick, UnknownNameError
from mrtm.properties import Report, Verdict, check, expected_verdicts, property_names
from mrtm.properties.check import DEFAULT_BUDGET, resolve_target
from mrtm.traces.format import write_trace

#: Where ``mrtm check`` writes traces unless told otherwise.
TRACE_DIR = "traces-out"
VERDICTS = ("holds", "violated", "vacuous", "unknown")

RuleLike = str | Profile | MergeRule


def trace_path(trace_dir: str | Path, target: str, prop: str) -> Path:
    """The file ``mrtm check --traces trace_dir`` writes for ``prop`` of ``target``."""
    name = re.sub(r"[^A-Za-z0-9_.-]+", "_", f"{target}-{prop}")
    return Path(trace_dir) / f"{name}.json"


@dataclass(frozen=True)
class Outcome:
    """One property's verdict against its expectation."""

    target: str
    property: str
    verdict: str
    expected: str
    method: str
    details: str
    seconds: float
    trace: str | None = None
    step: str = ""  # the violating step and who believes what after it

    @property
    def ok(self) -> bool:
        return self.verdict == self.expected

    def message(self) -> str:
        """A few lines a person can act on (what, how it was found, where the trace is)."""
        lines = [f"mrtm: {self.target}: {self.property}: {self.verdict}, expected {self.expected}"]
        if self.verdict == "holds" and self.expected == "violated":
            lines.append("  the expected violation is gone: if the rule was fixed, expect holds")
        lines.append(f"  method:  {self.method}")
        if self.details:
            lines.append(f"  details: {_clip(self.details, 600)}")
        if self.step:
            lines.append(self.step)
        if self.trace:
            lines.append(f"  trace:   {self.trace}")
        return "\n".join(lines)


@dataclass
class RuleCheck:
    """The result of :func:`check_rule`: the report and one :class:`Outcome` per property."""

    target: str
    manifest_key: str
    report: Report
    outcomes: list[Outcome] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return all(o.ok for o in self.outcomes)

    @property
    def failures(self) -> list[Outcome]:
        return [o for o in self.outcomes if not o.ok]

    def outcome(self, prop: str) -> Outcome:
        for o in self.outcomes:
            if o.property == prop:
                return o
        raise UnknownNameError("checked property", prop, [o.property for o in self.outcomes])

    def summary(self) -> str:
        bad = self.failures
        head = (
            f"mrtm check {self.target}: {len(self.outcomes) - len(bad)}/{len(self.outcomes)} "
            f"verdicts as expected in {self.report.seconds:.1f}s"
        )
        return "\n".join([head, *(o.message() for o in bad)])


def parse_expectations(items: Sequence[str], rule: str | None = None) -> dict[str, str]:
    """``["no_death=holds", ...]`` as a mapping; a bad name or verdict is a ConfigError.

    An item ``RULE::PROPERTY=VERDICT`` (the test id's form) applies to that rule only:
    with ``rule`` given, the items of other rules are left out.
    """
    out: dict[str, str] = {}
    names = property_names()
    for item in items:
        spec, sep, verdict = item.partition("=")
        if not sep:
            raise ConfigError(f"expected [RULE::]PROPERTY=VERDICT, got {item!r}")
        owner, _, prop = spec.rpartition("::")
        if owner and rule is not None and owner != rule:
            continue
        if prop not in names:
            raise UnknownNameError("property", prop, names)
        if verdict not in VERDICTS:
            raise ConfigError(f"{item!r}: verdict must be one of {', '.join(VERDICTS)}")
        out[prop] = verdict
    return out


_CACHE: dict[tuple[Any, ...], RuleCheck] = {}


def check_rule(
    rule: RuleLike,
    properties: Sequence[str] | None = None,
    budget: float = DEFAULT_BUDGET,
    settings: str = "ci",
    expiration: Any = "default",
    traces: str | Path | None = TRACE_DIR,
    expected: Mapping[str, str] | None = None,
) -> RuleCheck:
    """Check ``rule`` like ``mrtm check`` does and compare with the expectations.

    Parameters
    ----------
    rule :
        A built-in profile name, ``"module:attr"`` naming a Profile or MergeRule, or one.
    traces :
        Folder for the trace files of violations (``None``: write none).
    expected :
        Expected verdicts by property, over the manifest's (or "holds" for a user rule).

    The result is cached per argument set, so the tests of one suite share one check.
    """
    key = (
        # the object itself, not id(): the cache keeps it alive, so no other rule can
        # reuse its id and receive its result
        rule,
        None if properties is None else tuple(properties),
        budget,
        settings,
        expiration,
        None if traces is None else str(traces),
        None if expected is None else tuple(sorted(expected.items())),
    )
    if key in _CACHE:
        return _CACHE[key]
    profile = resolve_target(rule)
    report = check(
        rule, properties=properties, budget=budget, settings=settings, expiration=expiration
    )
    want = expected_verdicts(report.manifest_key, [v.property for v in report.verdicts])
    want.update({k: v for k, v in (expected or {}).items() if k in want})
    result = RuleCheck(report.target, report.manifest_key, report)
    for v in report.verdicts:
        trace = None
        if traces is not None and v.verdict == "violated" and v.counterexample is not None:
            path = trace_path(traces, report.target, v.property)
            trace = str(write_trace(path, v.counterexample))
        result.outcomes.append(
            Outcome(
                report.target,
                v.property,
                v.verdict,
                want[v.property],
                v.method,
                v.details,
                v.seconds,
                trace,
                _violating_step(v, profile),
            )
        )
    _CACHE[key] = result
    return result


def _violating_step(v: Verdict, profile: Profile) -> str:
    """The violating step and each robot's belief about every robot after it."""
    ce = v.counterexample
    if ce is None or not ce.actions or ce.step < 0:
        return ""
    model = Model(ce.params, profile)
    state = ce.initial
    for action in ce.actions[: ce.step + 1]:
        state = model.step(state, action)
    iteration = sum(isinstance(a, Tick) for a in ce.actions[: ce.step])
    lines = [f"  at step {ce.step} (iteration {iteration}): {ce.actions[ce.step]}"]
    for k, rs in enumerate(state.robots):
        beliefs = " | ".join(f"r{m} {r.short()}" for m, r in enumerate(rs.schedule))
        lines.append(f"    robot {k} believes: {beliefs}")
    return "\n".join(lines)


def _clip(text: str, n: int) -> str:
    return text if len(text) <= n else text[: n - 3] + "..."


def pytest_suite(
    rule: RuleLike,
    properties: Sequence[str] | None = None,
    budget: float = DEFAULT_BUDGET,
    settings: str = "ci",
    expiration: Any = "default",
    traces: str | Path | None = TRACE_DIR,
    expected: Mapping[str, str] | None = None,
) -> type:
    """A pytest test class with one test per property of ``rule``.

    Assign it to a module-level name starting with ``Test``; the check runs once, on
    the first test.  A test fails with :meth:`Outcome.message` (no traceback) and
    records ``verdict``, ``expected`` and ``trace`` as JUnit properties
    (``user_properties``).
    """
    import pytest

    names = list(properties) if properties is not None else property_names()
    for name in names:
        if name not in property_names():
            raise UnknownNameError("property", name, property_names())
    kwargs: dict[str, Any] = {
        "properties": properties,
        "budget": budget,
        "settings": settings,
        "expiration": expiration,
        "traces": traces,
        "expected": expected,
    }

    class MrtmRuleSuite:
        @pytest.mark.parametrize("mrtm_property", names)
        def test_property(self, mrtm_property: str, request: Any) -> None:
            outcome = check_rule(rule, **kwargs).outcome(mrtm_property)
            record = request.node.user_properties
            record += [("verdict", outcome.verdict), ("expected", outcome.expected)]
            if outcome.trace:
                record.append(("trace", outcome.trace))
            if not outcome.ok:
                pytest.fail(outcome.message(), pytrace=False)

    label = rule if isinstance(rule, str) else rule.name
    MrtmRuleSuite.__doc__ = f"mrtm property checks of {label}"
    return MrtmRuleSuite
