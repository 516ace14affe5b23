"""Subcommands of :mod:`mrtm.tools`: ``mrtm compare``, ``mrtm export``.  Argument handling
only."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from mrtm.model import ConfigError, resolve_rule
from mrtm.model.outputs import (
    DEFAULT_BUDGET,
    STDOUT,
    int_in,
    iterations,
    output_dir,
    output_file,
    positive_float,
    trials,
    write_json,
)
from mrtm.properties import property_names
from mrtm.reference_impl.config import PAPER_ITERATIONS, PAPER_TRIALS

# compare, ci and the trace format load the checkers and the simulator: imported by
# the command that runs, not by the parsers every invocation builds


def register(subparsers: Any) -> None:
    _register_export(subparsers)
    _register_explore(subparsers)
    p = subparsers.add_parser(
        "compare",
        help="two rules side by side: property verdicts and Table 2 metrics on the same seeds",
        description="Check two rules (profile names or MODULE:ATTR) with the property catalog "
        "and run both in the paper's six experiments on the same seeds, then print the "
        "verdicts and the Table 2 metrics side by side.  The default run is the paper's "
        f"size ({PAPER_TRIALS} trials of {PAPER_ITERATIONS} iterations per experiment).  "
        "Exit 0: compared (whether or not the rules differ), 2: usage error, 130: "
        "interrupted.",
    )
    p.add_argument("rule_a", metavar="RULE_A", help="profile name or MODULE:ATTR")
    p.add_argument("rule_b", metavar="RULE_B", help="profile name or MODULE:ATTR")
    p.add_argument("--trials", type=trials, default=PAPER_TRIALS, help="trials per experiment")
    p.add_argument(
        "--iterations", type=iterations, default=PAPER_ITERATIONS, help="iterations per trial"
    )
    p.add_argument("--experiments", default="all", help="comma-separated numbers 1..6 or 'all'")
    p.add_argument(
        "--seed", type=int_in(0, 2**32 - 1_000_001), default=101,
        help="trial k uses seed SEED+k (101)",
    )  # fmt: skip
    p.add_argument(
        "--budget",
        type=positive_float,
        default=DEFAULT_BUDGET,
        metavar="SECONDS",
        help="check budget per rule",
    )
    p.add_argument("--settings", default="ci", help="Hypothesis profile: dev, ci, thorough")
    p.add_argument(
        "--properties",
        nargs="+",
        metavar="NAME",
        help=f"subset of the catalog (default: all): {', '.join(property_names())}",
    )
    p.add_argument("--jobs", type=int_in(1, 256), default=2, help="worker processes (2)")
    p.add_argument("--no-check", action="store_true", help="metrics only")
    p.add_argument("--no-metrics", action="store_true", help="verdicts only")
    p.add_argument(
        "--json", metavar="FILE", help="write the comparison as JSON ('-': standard output)"
    )
    p.add_argument("--traces", type=Path, metavar="DIR", help="write the traces of violations")
    p.set_defaults(func=run_compare)


def run_compare(args: argparse.Namespace) -> int:
    from mrtm.reference_impl.experiments import parse_experiments
    from mrtm.traces.format import write_trace

    from .ci import trace_path
    from .compare import compare_rules

    if args.no_check and args.no_metrics:
        raise ConfigError("--no-check and --no-metrics leave nothing to compare")
    for rule in (args.rule_a, args.rule_b):
        resolve_rule(rule)
    json_out = output_file(args.json, "--json")
    if args.traces:
        output_dir(args.traces, "--traces")
    say = sys.stderr if args.json == STDOUT else sys.stdout
    comp = compare_rules(
        args.rule_a,
        args.rule_b,
        trials=args.trials,
        iterations=args.iterations,
        experiments=parse_experiments(args.experiments),
        seed=args.seed,
        budget=args.budget,
        settings=args.settings,
        properties=args.properties,
        jobs=args.jobs,
        run_check=not args.no_check,
        run_metrics=not args.no_metrics,
    )
    print(comp.format(), file=say)
    written = []
    if args.traces:
        for report in (comp.a.report, comp.b.report):
            for v in report.verdicts if report is not None else []:
                if v.verdict == "violated" and v.counterexample is not None:
                    path = trace_path(args.traces, report.target, v.property)
                    written.append(write_trace(path, v.counterexample))
    if args.json == STDOUT or json_out is not None:
        written.append(write_json(args.json, comp.to_dict()))
    if written:
        print("wrote " + ", ".join(str(w) for w in written), file=say)
    return 0


def _register_export(subparsers: Any) -> None:
    from mrtm.reference_impl.commands import space_arguments

    p = subparsers.add_parser(
        "export",
        help="a standard space as a Promela model for SPIN (--spin: run it, compare) or a "
        "Quint spec",
        description="Write a standard space (the one `mrtm space` counts, with the same "
        "options) as a Promela model or a Quint spec, generated from the rule's definition.  "
        "With --spin, "
        "also run SPIN's exhaustive search on it (needs spin and gcc) and mrtm's explorer, "
        "and compare: SPIN's stored states must equal mrtm's distinct states, and its "
        "transitions mrtm's plus one; it prints SPIN's safety verdicts (assertions) and "
        "liveness verdicts (acceptance cycles of the LTL formulas, under -DLIVENESS).  Exit 0: written (and the counts agree), 1: the "
        "counts differ, 2: usage error (or spin/gcc missing), 130: interrupted.",
    )
    lang = p.add_mutually_exclusive_group(required=True)
    lang.add_argument("--promela", action="store_true", help="a Promela model (for SPIN)")
    lang.add_argument("--quint", action="store_true", help="a Quint spec (for quint run)")
    space_arguments(p)
    p.add_argument(
        "-o", "--output", default=STDOUT, help="the .pml/.qnt file ('-': standard output)"
    )
    p.add_argument("--spin", action="store_true", help="run SPIN on it and compare with mrtm")
    p.add_argument(
        "--traces",
        help="with --spin: write SPIN's counterexample to each violated property here, as an "
        "mrtm trace (mrtm replay reproduces it; a liveness one is a lasso)",
    )
    p.add_argument(
        "--max-depth", type=int_in(1000, 1_000_000_000), default=4_000_000,
        help="SPIN's search depth (pan -m; 4,000,000)",
    )  # fmt: skip
    p.set_defaults(func=run_export)


def _write(out: Path | None, text: str) -> None:
    if out is None:
        sys.stdout.write(text)
    else:
        out.write_text(text)


def _export_quint(args: argparse.Namespace, out: Path | None) -> int:
    from mrtm.model.codegen import UncompilableRule
    from mrtm.reference_impl.commands import space_of

    from .quint import quint_spec

    label, profile, params, _ = space_of(args)
    if args.rule is not None:
        raise ConfigError(
            "--quint takes a built-in --profile (a user rule's Quint trace could not be "
            "imported back)"
        )
    try:
        spec = quint_spec(profile, params, args.distances[: args.robots], args.max_silent)
    except UncompilableRule as exc:
        raise ConfigError(f"cannot export {label}: {exc}") from None
    _write(out, spec.source)
    if out is not None:
        print(
            f"wrote {out} (module {spec.module}); run it with: quint run {out} --main "
            f"{spec.module} --backend typescript --out-itf trace.itf.json, then mrtm replay "
            "trace.itf.json"
        )
    return 0


def run_export(args: argparse.Namespace) -> int:
    import tempfile

    from mrtm.model.codegen import UncompilableRule
    from mrtm.reference_impl.commands import space_of
    from mrtm.reference_impl.statespace import explore_space

    from .promela import LIVENESS, SAFETY, promela_model, run_spin, run_spin_liveness, spin_tools

    out = output_file(args.output, "-o")
    if args.quint:
        if args.spin or args.traces is not None:
            raise ConfigError("--spin and --traces go with --promela")
        return _export_quint(args, out)
    if args.traces is not None and not args.spin:
        raise ConfigError("--traces needs --spin")
    traces = output_dir(args.traces, "--traces") if args.traces is not None else None
    if args.spin and (why := spin_tools()) is not None:
        raise ConfigError(f"--spin: {why}")
    label, profile, params, table = space_of(args)
    try:
        model = promela_model(profile, params, args.distances[: args.robots], args.max_silent)
    except UncompilableRule as exc:
        raise ConfigError(f"cannot export {label}: {exc}") from None
    _write(out, model.source)
    if not args.spin:
        return 0
    say = sys.stderr if out is None else sys.stdout
    with tempfile.TemporaryDirectory(prefix="mrtm-spin-") as tmp:
        # gcc -O2 takes 4 s to build pan; it pays for itself only on 3 robots or more
        spin = run_spin(model, tmp, args.max_depth, optimize=args.robots >= 3)
    with tempfile.TemporaryDirectory(prefix="mrtm-spin-") as tmp:
        live = run_spin_liveness(model, tmp, LIVENESS, args.max_depth, args.robots >= 3)
    space = explore_space(profile, params, table, max_silent=args.max_silent, max_states=10**8)
    if space.interrupted:
        raise KeyboardInterrupt  # a stop, not a disagreement: exit 130
    if not space.exhausted:
        raise ConfigError(f"mrtm's explorer stopped at {space.states:,} states: no comparison")
    same = space.exhausted and spin.states == space.states
    same = same and spin.transitions == space.transitions + 1

    def per_second(states: int, seconds: float) -> str:
        return f"{states / seconds:,.0f} states/s" if seconds > 0 else "under 0.01 s"

    thr = "off" if args.threshold is None else args.threshold
    print(f"{label}, {params.n_robots} robots, threshold {thr}:", file=say)
    print(
        f"  SPIN: {spin.states:,} states, {spin.transitions:,} transitions, "
        f"{spin.seconds:.2f} s ({per_second(spin.states, spin.seconds)}), "
        f"{spin.memory_mb:,.0f} MB",
        file=say,
    )
    print(
        f"  mrtm: {space.states:,} states, {space.transitions:,} transitions (+1: SPIN counts "
        f"its initial state as reached), {space.seconds:.2f} s "
        f"({per_second(space.states, space.seconds)})",
        file=say,
    )
    def verdicts(names: tuple[str, ...], violated: tuple[str, ...]) -> str:
        held = [p for p in names if p not in violated]
        return ", ".join([*(f"{p} violated" for p in violated), *(f"{p} holds" for p in held)])

    print(f"  SPIN's safety verdicts: {verdicts(tuple(SAFETY), spin.violated)} "
          f"({spin.errors:,} failed assertions)", file=say)  # fmt: skip
    print(f"  SPIN's liveness verdicts (pan -a, acceptance cycles): "
          f"{verdicts(LIVENESS, live.violated)} ({live.seconds:.2f} s)", file=say)  # fmt: skip
    print("  agree" if same else "  DIFFER: the two searches found different spaces", file=say)
    if traces is not None:
        from mrtm.traces.format import write_trace

        from .promela import spin_counterexample

        for prop in (*spin.violated, *live.violated):
            with tempfile.TemporaryDirectory(prefix="mrtm-spin-") as tmp:
                ce = spin_counterexample(
                    profile, params, args.distances[: args.robots], prop, tmp,
                    args.max_silent, label, args.max_depth, optimize=args.robots >= 3,
                )  # fmt: skip
            if ce is not None:
                name = f"spin-{label.replace(':', '_').replace('/', '_')}-{prop}.json"
                print(f"  {prop}: {write_trace(traces / name, ce)}", file=say)
    return 0 if same else 1


SCENARIO_NAMES = ("pair", "pair-energy", "trio")


def _register_explore(subparsers: Any) -> None:
    p = subparsers.add_parser(
        "explore",
        help="the browser explorer: step through a trace, or choose actions from a scenario",
        description="Serve a local web page (127.0.0.1) that steps through TRACE (its "
        "belief table, the exchanges, the monitors; 'replay as' another rule), or, with "
        "--profile/--rule and --scenario, starts at a checker scenario's initial state and "
        "lets you choose the next action among the enabled ones.  Every view has a URL.  "
        "The page loads nothing from the internet.  Ctrl-C stops the server (exit 130); "
        "2: usage error.",
    )
    p.add_argument("trace", nargs="?", metavar="TRACE", help="a trace (mrtm's JSON or ITF)")
    p.add_argument("--profile", help="the rule: a profile name (a scenario's, or to replay as)")
    p.add_argument("--rule", help="a user's rule module:attr (a Profile or MergeRule)")
    p.add_argument(
        "--scenario", choices=SCENARIO_NAMES,
        help="explore this checker scenario from its initial state (pair: 2 robots)",
    )  # fmt: skip
    p.add_argument(
        "--port", type=int_in(0, 65535), default=8765, help="the port (8765; 0: any free one)"
    )
    p.add_argument(
        "--world", choices=("model", "sim"), default="model",
        help="model: the trace's own steps; sim: its scenario re-run in the simulator, in "
        "the arena, iteration by iteration",
    )  # fmt: skip
    p.add_argument(
        "--iterations", type=iterations, default=300, help="with --world sim: the run's length"
    )
    p.add_argument("--no-browser", action="store_true", help="do not open a browser")
    p.set_defaults(func=run_explore)


def explorer_of(args: argparse.Namespace) -> Any:
    """The :class:`~mrtm.tools.explorer.Explorer` the options name, every input
    checked (a bad file, name or combination: one line, before any server starts)."""
    from mrtm.model import get_profile

    from .explorer import Explorer

    if args.trace is not None:
        if args.scenario is not None:
            raise ConfigError("give a TRACE or a --scenario, not both")
        from mrtm.traces.format import load_trace
        from mrtm.traces.replay import trace_profile

        trace = load_trace(args.trace)
        own = trace_profile(trace, args.rule)
        profile = get_profile(args.profile) if args.profile else own
        if args.world == "sim":
            from mrtm.traces.physical import sim_config

            if args.profile or args.rule:
                raise ConfigError("--world sim runs the trace's own built-in profile")
            if not trace.builtin or not trace.actions:
                raise ConfigError(
                    f"{trace.source}: --world sim needs a trace of a built-in profile with "
                    "actions (a run to re-run)"
                )
            sim_config(trace, args.iterations, None)  # its checks: before the server starts
        return Explorer(
            profile, trace=trace, rule=args.rule, world=args.world, iterations=args.iterations
        )
    if args.world == "sim":
        raise ConfigError("--world sim re-runs a TRACE in the simulator: give one")
    if args.scenario is None:
        raise ConfigError("give a TRACE to step through, or --scenario pair|pair-energy|trio")
    if args.rule is not None and args.profile is not None:
        raise ConfigError("--profile and --rule name the same thing: give one")
    from mrtm.properties.check import scenarios

    profile = resolve_rule(args.rule) if args.rule else get_profile(args.profile or "sound")
    search = next(s for s in scenarios() if s.scenario.name == args.scenario)
    return Explorer(profile, scenario=search.scenario, threshold=search.threshold)


def run_explore(args: argparse.Namespace) -> int:
    import webbrowser

    from .explorer import serve

    explorer = explorer_of(args)
    try:
        server = serve(explorer, args.port)
    except OSError as exc:
        raise ConfigError(f"--port {args.port}: {exc.strerror or exc}") from None
    url = f"http://127.0.0.1:{server.server_address[1]}/"
    print(f"mrtm explore: serving {url} (Ctrl-C stops it)", flush=True)
    if not args.no_browser:
        webbrowser.open(url)
    try:
        server.serve_forever(poll_interval=0.2)
    finally:
        server.server_close()
    return 0
