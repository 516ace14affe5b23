"""The coverage gate: branch coverage per package of the whole default suite.

pytest-cov measures every run (``[tool.coverage]`` in pyproject.toml, the CLI's
subprocesses included).  When the whole default suite ran and passed, this hook
checks each package against its target and fails the run if one falls short; a
run of a subset (file arguments, ``-k``, another ``-m``) only reports.  The figure
is coverage.py's with ``branch = true``: covered lines and branches over all of them.

Tests marked ``untraced`` run with the tracer paused and their subprocesses
unmeasured (pytest-cov's pause; its own ``no_cover`` marker fails under
``--no-cov``, pytest-cov 7.1): the long searches and model runs that exist for
their verdicts, whose lines lighter tests cover.  Python's line tracer makes them 3-4x slower (a check's BFS under coverage:
80 s instead of 33 s); the set of marked tests is fixed, so the figures are the same
on every run.
"""

from __future__ import annotations

import json
import os
import tempfile
from collections import defaultdict
from collections.abc import Callable, Iterator
from pathlib import Path

import coverage
import pytest

#: Combined line+branch coverage each package must reach (issue 12).
TARGETS = {
    "model": 95.0,
    "properties": 95.0,
    "reference_impl": 90.0,
    "traces": 90.0,
    "tools": 90.0,
    "mrtm": 90.0,
}

_KEY = pytest.StashKey[list[str]]()


def _whole_default_suite(config: pytest.Config) -> bool:
    opt = config.option
    return (
        [Path(a).resolve() for a in config.args] == [config.rootpath / "tests"]
        and not opt.keyword
        and opt.markexpr in ("not slow", "")
        and not getattr(opt, "lf", False)
        and not getattr(opt, "deselect", None)
    )


def per_package(report: dict) -> dict[str, tuple[int, int]]:
    """``{package: (covered, total)}`` lines and branches, from coverage's JSON report."""
    out: dict[str, list[int]] = defaultdict(lambda: [0, 0])
    for name, data in report["files"].items():
        s = data["summary"]
        acc = out[Path(name).parts[0]]
        acc[0] += s["covered_lines"] + s.get("covered_branches", 0)
        acc[1] += s["num_statements"] + s.get("num_branches", 0)
    return {k: (v[0], v[1]) for k, v in sorted(out.items())}


def pytest_sessionfinish(session: pytest.Session, exitstatus: int) -> None:
    plugin = session.config.pluginmanager.getplugin("_cov")
    controller = getattr(plugin, "cov_controller", None)
    cov = getattr(controller, "cov", None)
    if cov is None or getattr(session.config, "workerinput", None) is not None:
        return  # coverage off (--no-cov), or an xdist worker: the controller gates
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "coverage.json"
        try:
            cov.json_report(outfile=str(path))
        except Exception as exc:  # no data (nothing measured): say so, gate nothing
            session.config.stash[_KEY] = [f"coverage gate: no report ({exc})"]
            return
        report = json.loads(path.read_text())
    whole = _whole_default_suite(session.config)
    gate = whole and exitstatus == 0
    lines, short = [], []
    for pkg, (covered, total) in per_package(report).items():
        pct = 100.0 * covered / total if total else 100.0
        target = TARGETS.get(pkg)
        mark = ""
        if target is not None and pct < target:
            mark = f"  below the target of {target:.0f}%"
            short.append(pkg)
        lines.append(f"  {pkg + '/':<16} {pct:5.1f}%  ({covered}/{total}){mark}")
    why = (
        "" if gate else " (a subset ran: not gated)" if not whole else " (tests failed: not gated)"
    )
    head = "branch coverage per package" + why
    session.config.stash[_KEY] = [head, *lines]
    if gate and short:
        session.exitstatus = pytest.ExitCode.TESTS_FAILED
        session.config.stash[_KEY].append(f"coverage gate failed: {', '.join(short)}")


def _pause_coverage(config: pytest.Config) -> Callable[[], None] | None:
    """Pause the tracer and leave the test's subprocesses unmeasured; returns what
    resumes it (None: coverage is off)."""
    plugin = config.pluginmanager.getplugin("_cov")
    controller = getattr(plugin, "cov_controller", None)
    if controller is None:
        return None
    # the subprocesses unmeasured too: coverage's subprocess patch reads these
    saved = {k: os.environ.pop(k) for k in _COVERAGE_ENV if k in os.environ}
    controller.pause()
    # An xdist worker is itself a subprocess: coverage's subprocess patch started
    # Coverage objects in it before pytest-cov's, and stopping pytest-cov's resumes
    # them (coverage stacks its collectors).  Paused too, or "untraced" traces.
    outer: list[coverage.Coverage] = []
    while (cur := coverage.Coverage.current()) is not None:
        cur.stop()
        outer.append(cur)

    def resume() -> None:
        for cur in reversed(outer):
            cur.start()
        controller.resume()
        os.environ.update(saved)

    return resume


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_call(item: pytest.Item):  # type: ignore[no-untyped-def]
    resume = None
    if item.get_closest_marker("untraced") is not None:
        resume = _pause_coverage(item.config)
    try:
        yield
    finally:
        if resume is not None:
            resume()


@pytest.fixture
def traced_cases(request: pytest.FixtureRequest) -> Iterator[Callable[[int], Callable[[], None]]]:
    """``tick = traced_cases(n)``, then ``tick()`` at the start of every generated
    case: the first ``n`` cases are traced, the rest run as ``untraced`` tests do.
    A fuzzer keeps its full count of cases; coverage sees the first ``n`` (the same
    ones in every run: the searches are derandomized)."""
    resume: list[Callable[[], None] | None] = []

    def make(n: int) -> Callable[[], None]:
        seen = [0]

        def tick() -> None:
            seen[0] += 1
            if seen[0] == n + 1 and not resume:
                resume.append(_pause_coverage(request.config))

        return tick

    yield make
    if resume and resume[0] is not None:
        resume[0]()


#: What coverage's subprocess patch hands a child process.
_COVERAGE_ENV = ("COVERAGE_PROCESS_CONFIG", "COVERAGE_CORE")


@pytest.hookimpl(trylast=True)
def pytest_terminal_summary(terminalreporter, exitstatus, config) -> None:  # type: ignore[no-untyped-def]
    for line in config.stash.get(_KEY, []):
        terminalreporter.write_line(line)


@pytest.fixture
def small_searches(monkeypatch: pytest.MonkeyPatch) -> None:
    """Explicit searches small enough for a unit test whose verdict does not need more:
    the depth-bounded searches to ``SMALL_DEPTH`` iterations (the pair is still
    exhausted), Hypothesis's ``ci`` settings at 40 examples (still derandomized).
    Counts, so the test stays the same on every machine."""
    import dataclasses
    import importlib

    from mrtm.properties import hyp

    check_mod = importlib.import_module("mrtm.properties.check")
    monkeypatch.setitem(hyp.SETTINGS, "ci", hyp.settings(hyp.SETTINGS["ci"], max_examples=40))
    real = check_mod.scenarios

    def shallow(expiration="default"):  # type: ignore[no-untyped-def]
        return [
            s
            if s.max_depth is None
            else dataclasses.replace(s, max_depth=min(s.max_depth, SMALL_DEPTH))
            for s in real(expiration)
        ]

    monkeypatch.setattr(check_mod, "scenarios", shallow)


@pytest.fixture
def small_budgets(small_searches: None, monkeypatch: pytest.MonkeyPatch) -> None:
    """``small_searches``, and z3's BMC to 3 / 2 small steps."""
    from mrtm.properties import z3bmc

    monkeypatch.setattr(z3bmc, "CHECK_DEPTHS", {2: 3, 3: 2})


#: The depth of the bounded searches under ``small_searches``.
SMALL_DEPTH = 2


def warn_if_sigint_is_off() -> None:
    """Say when this test process has SIGINT ignored or blocked: a child inherits it,
    and mrtm rightly leaves an inherited ignore alone (``nohup``, a background job).
    The usual cause is the run's own parent: a shell's background job (``&``) starts
    with SIGINT ignored, and so does every pytest worker under it.  The Ctrl-C tests
    start mrtm through ``tests/data/as_from_a_terminal.py`` for that reason."""
    import signal
    import warnings

    if signal.getsignal(signal.SIGINT) is signal.SIG_IGN or signal.SIGINT in (
        signal.pthread_sigmask(signal.SIG_BLOCK, [])
    ):
        warnings.warn(
            "this test process has SIGINT ignored or blocked (inherited: a background job "
            "or nohup started the run); the test starts mrtm with it reset",
            stacklevel=2,
        )
