"""Subcommands of :mod:`mrtm.traces`: ``check``, ``replay``, ``shrink``, ``trace ...``.

Wiring only: the checking is :func:`mrtm.properties.check`; trace files are
:mod:`mrtm.traces.format`, replays :mod:`~mrtm.traces.replay` and
:mod:`~mrtm.traces.physical`, pictures :mod:`~mrtm.traces.pictures`, shrinking
:mod:`~mrtm.traces.shrink`, ITF :mod:`~mrtm.traces.itf`, the corpus
:mod:`~mrtm.traces.corpus`.  Errors are :class:`mrtm.model.MrtmError`; the CLI
prints them in one line (exit 2; a replay divergence exits 1).
"""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path
from typing import Any
from xml.sax.saxutils import escape, quoteattr

from mrtm.model import ConfigError, profile_names, resolve_rule
from mrtm.model.outputs import (
    DEFAULT_BUDGET,
    EXIT_CODES,
    STDOUT,
    output_dir,
    output_file,
    positive_float,
    positive_int,
    write_json,
)
from mrtm.properties import property_names

# The checkers, the trace format and the simulator are imported by the commands that
# use them, not here: the parsers are built for every invocation (--help included).

EXIT_OK, EXIT_MISMATCH = 0, 1


def register(subparsers: Any) -> None:
    _register_check(subparsers)
    _register_replay(subparsers)
    _register_shrink(subparsers)
    _register_trace(subparsers)


# ----------------------------------------------------------------------- check


def _register_check(subparsers: Any) -> None:
    p = subparsers.add_parser(
        "check",
        help="check the property catalog of a profile or rule",
        description="Check the property catalog of a built-in profile or a user rule and "
        "compare the verdicts with the expected-verdict manifest (exit 0: all match, 1: a "
        "verdict differs, 2: usage error, 130: interrupted).",
    )
    who = p.add_mutually_exclusive_group()
    who.add_argument(
        "--profile", help=f"built-in profile: {', '.join(profile_names())} (default: sound)"
    )
    who.add_argument(
        "--rule",
        metavar="MODULE:ATTR",
        help="importable mrtm.model.Profile or MergeRule; expected: every property holds",
    )
    p.add_argument(
        "--properties",
        nargs="+",
        metavar="NAME",
        help=f"subset of the catalog (default: all): {', '.join(property_names())}",
    )
    p.add_argument(
        "--budget",
        type=positive_float,
        default=DEFAULT_BUDGET,
        metavar="SECONDS",
        help="wall-clock cap (default %(default)gs): the verdicts rest on count budgets, the "
        "same on every machine; a search the cap stops leaves its properties 'unknown'",
    )
    p.add_argument(
        "--expiration",
        metavar="N|off",
        help="expiration threshold of the searches ('off' switches expiry off)",
    )
    p.add_argument("--settings", default="ci", help="Hypothesis profile: dev, ci, thorough")
    p.add_argument("--json", metavar="FILE", help="write the report as JSON ('-': stdout)")
    p.add_argument("--junit", metavar="FILE", help="write a JUnit XML report")
    p.add_argument("--traces", metavar="DIR", help="folder for trace files (default: traces-out)")
    p.set_defaults(func=run_check)


def _expiration(text: str | None) -> Any:
    if text is None:
        return "default"
    if text == "off":
        return None
    if not text.isdigit():
        raise ConfigError(f"--expiration takes a non-negative integer or 'off', got {text!r}")
    return int(text)


def run_check(args: argparse.Namespace) -> int:
    from mrtm.properties import check, expected_verdicts, mismatches, report_to_dict, state_drift

    from .format import write_trace

    # an empty --rule (an unset $MRTM_RULE in CI) is an error, never the default profile
    target = args.rule if args.rule is not None else (args.profile or "sound")
    resolve_rule(target)
    json_out = output_file(args.json, "--json") if args.json != STDOUT else None
    junit_out = output_file(args.junit, "--junit")
    trace_dir = output_dir(args.traces or "traces-out", "--traces")  # gitignored
    to_stdout = args.json == STDOUT
    out = sys.stderr if to_stdout else sys.stdout
    report = check(
        target,
        properties=args.properties,
        budget=args.budget,
        settings=args.settings,
        expiration=_expiration(args.expiration),
    )
    expected = expected_verdicts(report.manifest_key, [v.property for v in report.verdicts])
    traces: dict[str, str] = {}
    for v in report.verdicts:
        if v.verdict == "violated" and v.counterexample is not None:
            # the expiration override is part of the name, or two runs would overwrite
            exp = report.manifest_key.partition(":expiration=")[2]
            stem = f"{report.target}-expiration-{exp}" if exp else report.target
            name = re.sub(r"[^A-Za-z0-9_.-]+", "_", f"{stem}-{v.property}")
            traces[v.property] = str(write_trace(trace_dir / f"{name}.json", v.counterexample))
    print(
        f"mrtm check {report.target} (manifest {report.manifest_key}, budget "
        f"{report.budget:g}s, settings {report.settings})",
        file=out,
    )
    width = max(len(v.property) for v in report.verdicts)
    for v in report.verdicts:
        mark = "" if expected[v.property] == v.verdict else f"  (expected {expected[v.property]})"
        print(
            f"  {v.property:<{width}}  {v.verdict:<8}  {v.seconds:6.2f}s  {v.method}{mark}",
            file=out,
        )
        if v.property in traces:
            print(f"  {'':<{width}}  trace: {traces[v.property]}", file=out)
    bad = mismatches(report)
    drift = state_drift(report)
    for e in report.explored:
        how = "exhausted" if e["exhausted"] else f"to depth {e['depth']}"
        print(
            f"  explored {e['scenario']}: {e['states']} states, {e['transitions']} transitions, "
            f"{how}, {e['seconds']:.1f}s",
            file=out,
        )
    for scenario, pinned, got in drift:
        print(
            f"  state count drifted: {scenario} explored {got} states, the manifest pins "
            f"{pinned} (the rules or the searches changed: update properties/manifest.json "
            "if that is intended)",
            file=out,
        )
    print(
        f"{len(report.verdicts) - len(bad)}/{len(report.verdicts)} verdicts as expected "
        f"in {report.seconds:.1f}s",
        file=out,
    )
    if bad and any(v.verdict == "unknown" for v in report.verdicts):
        print(
            f"  some verdicts are 'unknown': the time cap ({report.budget:g}s) stopped a search "
            "before its count budget; the verdicts do not depend on the machine, only on "
            "finishing (a larger --budget decides them)",
            file=out,
        )
    if args.json:
        doc = report_to_dict(report)
        for v in doc["verdicts"]:
            v["expected"] = expected[v["property"]]
            if v["property"] in traces:
                v["trace"] = traces[v["property"]]
        write_json(json_out or STDOUT, doc)
    if junit_out is not None:
        junit_out.write_text(_junit(report, expected, traces))
    return EXIT_MISMATCH if bad or drift else EXIT_OK


def _junit(report: Any, expected: dict[str, str], traces: dict[str, str]) -> str:
    cases = []
    failures = 0
    for v in report.verdicts:
        body = f"<system-out>{escape(v.method)}\n{escape(v.details)}</system-out>"
        if expected[v.property] != v.verdict:
            failures += 1
            msg = f"expected {expected[v.property]}, got {v.verdict}"
            body = f"<failure message={quoteattr(msg)}>{escape(v.details)}</failure>" + body
        if v.property in traces:
            body += f"<system-err>trace: {escape(traces[v.property])}</system-err>"
        cases.append(
            f"  <testcase classname={quoteattr('mrtm.check.' + report.target)} "
            f'name={quoteattr(v.property)} time="{v.seconds:.3f}">{body}</testcase>'
        )
    return (
        '<?xml version="1.0" encoding="utf-8"?>\n'
        f"<testsuite name={quoteattr('mrtm check ' + report.target)} "
        f'tests="{len(report.verdicts)}" failures="{failures}" time="{report.seconds:.3f}">\n'
        + "\n".join(cases)
        + "\n</testsuite>\n"
    )


# ---------------------------------------------------------------------- replay


def _register_replay(subparsers: Any) -> None:
    p = subparsers.add_parser(
        "replay",
        help="replay a trace in the model or the simulator; does its violation reproduce?",
        description="Re-execute a trace in the model (default: every digest checked) or in "
        "the reference simulator with the trace's links imposed, print who believes what "
        "about whom at every step, and say whether the recorded violation reproduces (exit 0: "
        "reproduced, 1: not reproduced or the replay diverged, 2: usage error or bad file, "
        "130: interrupted).",
    )
    p.add_argument("trace", type=Path, metavar="TRACE")
    p.add_argument("--world", choices=("model", "sim"), default="model")
    p.add_argument(
        "--profile",
        help=f"replay as another profile ({', '.join(profile_names())}): the trace's "
        "environment is re-expanded under it (model world)",
    )
    p.add_argument("--expiration", metavar="N|off", help="replay with another threshold (model)")
    p.add_argument("--rule", metavar="MODULE:ATTR", help="the user rule a trace was made with")
    p.add_argument(
        "--render", type=Path, metavar="FILE", help="draw to FILE.png or animate to FILE.gif"
    )
    p.add_argument("--frames", type=positive_int, default=60, help="frames of a GIF (60)")
    p.add_argument("--json", type=Path, metavar="FILE", help="write the outcome as JSON")
    p.add_argument(
        "--iterations", type=positive_int, default=3000,
        help="sim: at most this many iterations (the run stops 150 after the violation)",
    )  # fmt: skip
    p.add_argument("--seed", type=int, help="sim: start poses (default: the trace's seed, or 101)")
    p.add_argument(
        "--trace-out", type=Path, metavar="FILE",
        help="sim: write the simulated run, up to its violation, as a trace (for mrtm shrink)",
    )  # fmt: skip
    p.add_argument("--max-rows", type=positive_int, default=400, help="rows of the table (400)")
    p.add_argument("--quiet", action="store_true", help="no table, only the outcome")
    p.set_defaults(func=run_replay)


def _render_suffix(path: Path | None) -> None:
    if path is not None and path.suffix.lower() not in (".png", ".gif"):
        raise ConfigError(f"--render takes a .png or .gif file, got {path}")


def run_replay(args: argparse.Namespace) -> int:
    from mrtm.reference_impl.progress import Progress

    from .format import load_trace, write_trace
    from .replay import replay
    from .text import render_replay

    _render_suffix(args.render)
    if args.trace_out and args.world != "sim":
        raise ConfigError("--trace-out saves a simulated run: use it with --world sim")
    for path, what in (
        (args.json, "--json"),
        (args.render, "--render"),
        (args.trace_out, "--trace-out"),
    ):
        if path is not None and str(path) != STDOUT:
            output_file(path, what)
    trace = load_trace(args.trace)
    if args.world == "sim":
        if args.profile or args.expiration:
            raise ConfigError("--profile and --expiration replay in the model world only")
        from .physical import replay_sim

        bar = Progress("simulate")
        rep: Any = replay_sim(
            trace, args.iterations, args.seed,
            progress=lambda done: bar(done, args.iterations),
        )  # fmt: skip
        bar(args.iterations, args.iterations)
    else:
        params = None
        if args.expiration is not None:
            exp = _expiration(args.expiration)
            params = {"expiration": exp}
        rep = replay(trace, profile=args.profile, rule=args.rule, params=params)
    if not args.quiet:
        print(render_replay(rep, args.max_rows))
    else:
        print(rep.summary())
    for note in rep.notes:
        print(f"note: {note}")
    if trace.loop is not None:
        print(
            f"lasso: actions {trace.loop}..{len(trace.actions) - 1} repeat forever (the state "
            f"after the last equals the state before action {trace.loop}, up to the time "
            "abstraction)"
        )
    if rep.physical is not None:
        print("reproduced physically: " + "; ".join(rep.physical["reproduced"]))
        print("decided by the simulator: " + "; ".join(rep.physical["not_reproduced"]))
    written = []
    if args.json:
        doc = rep.to_dict()
        doc["summary"] = rep.summary()
        written.append(write_json(args.json, doc))
    if args.render:
        from .pictures import render_gif, render_png

        if args.render.suffix.lower() == ".gif":
            render_gif(rep, args.render, frames=args.frames)
        else:
            render_png(rep, args.render)
        written.append(args.render)
    if args.trace_out:
        from .physical import run_as_trace

        written.append(write_trace(args.trace_out, run_as_trace(rep)))
    if written:
        print("wrote " + ", ".join(str(w) for w in written))
    return EXIT_OK if rep.reproduced else EXIT_MISMATCH


# ---------------------------------------------------------------------- shrink


def _register_shrink(subparsers: Any) -> None:
    p = subparsers.add_parser(
        "shrink",
        help="minimise a trace (delta debugging), keeping its violation",
        description="Delta debugging (ddmin) on a trace, keeping the same property violated.  "
        "The result is always a run the protocol can make: the shrinker never deletes a small "
        "step; it removes whole iterations and single environment choices (a link, an arrival, "
        "a silence) and re-derives every robot's turn in the protocol's order, and the result "
        "is re-checked (its violation reproduces; its steps are exactly what its environment "
        "re-derives).  A trace that is not a protocol run (a z3 BMC trace) is shrunk from the "
        "protocol run of its environment, or refused when that does not violate.  " + EXIT_CODES,
    )
    p.add_argument("trace", type=Path, metavar="TRACE")
    p.add_argument("-o", "--output", type=Path, metavar="OUT",
                   help="where to write the shrunk trace (default: TRACE with .shrunk.json)")  # fmt: skip
    p.add_argument(
        "--mode", choices=("fair", "all"), default="fair",
        help="fair (default): whole iterations, then single choices, one round; all: rounds "
        "until none removes anything, iterations and choices together (at most as long as "
        "fair, more tests).  Both return protocol runs",
    )  # fmt: skip
    p.add_argument("--rule", metavar="MODULE:ATTR", help="the user rule a trace was made with")
    p.add_argument(
        "--budget", type=positive_float, metavar="SECONDS", help="stop early (not minimal)"
    )
    p.set_defaults(func=run_shrink)


def run_shrink(args: argparse.Namespace) -> int:
    from mrtm.reference_impl.progress import Progress

    from .format import load_trace, write_trace
    from .shrink import shrink

    out = args.output or args.trace.with_name(args.trace.stem + ".shrunk.json")
    output_file(out, "--output")
    trace = load_trace(args.trace)
    res = shrink(trace, rule=args.rule, mode=args.mode, budget=args.budget,
                 progress=Progress("shrink"))  # fmt: skip
    write_trace(out, res.trace)
    print(res.summary())
    for note in res.notes:
        print(f"note: {note}")
    print(f"wrote {out}")
    return EXIT_OK


# ----------------------------------------------------------------------- trace


def _register_trace(subparsers: Any) -> None:
    p = subparsers.add_parser("trace", help="show, validate or export traces; the corpus")
    sub = p.add_subparsers(dest="trace_command", metavar="ACTION", parser_class=type(p))
    show = sub.add_parser(
        "show",
        help="the step-by-step table of a trace (who believes what)",
        description="The step-by-step belief table of a trace.  " + EXIT_CODES,
    )
    show.add_argument("trace", type=Path, metavar="TRACE")
    show.add_argument("--rule", metavar="MODULE:ATTR")
    show.add_argument("--max-rows", type=positive_int, default=400)
    show.set_defaults(func=run_show)
    export = sub.add_parser(
        "export",
        help="export a trace to ITF (Apalache / Quint)",
        description="Export a trace to ITF JSON ('-o -': standard output).  " + EXIT_CODES,
    )
    export.add_argument("--itf", type=Path, metavar="TRACE", required=True)
    export.add_argument("-o", "--output", type=Path, metavar="FILE",
                        help="default: TRACE with .itf.json")  # fmt: skip
    export.add_argument("--rule", metavar="MODULE:ATTR")
    export.set_defaults(func=run_export)
    imp = sub.add_parser(
        "import",
        help="turn an ITF trace back into an mrtm trace (checked state by state)",
        description="Read an ITF trace that `mrtm trace export --itf` wrote, check it (its "
        "header, every action, and every ITF state against the model's replay), and write "
        "it as an mrtm trace ('-o -': standard output).  " + EXIT_CODES,
    )
    imp.add_argument("itf", type=Path, metavar="ITF")
    imp.add_argument("-o", "--output", type=Path, metavar="FILE",
                     help="default: ITF's name with .imported.json")  # fmt: skip
    imp.set_defaults(func=run_import)
    val = sub.add_parser(
        "validate",
        help="load trace files; one line each (exit 1 if any is bad)",
        description="Load trace files, one line each.  Exit 0: all valid, 1: one is not, "
        "2: usage error, 130: interrupted.",
    )
    val.add_argument("traces", type=Path, nargs="+", metavar="TRACE")
    val.set_defaults(func=run_validate)
    cor = sub.add_parser(
        "corpus",
        help="replay the committed corpus against its manifest",
        description="Replay the committed corpus against its manifest of expected verdicts.  "
        "Exit 0: every entry as expected, 1: one is not, 2: usage error, 130: interrupted.",
    )
    cor.add_argument("--dir", type=Path, help="corpus folder (default: the installed one)")
    cor.add_argument("--rebuild", type=Path, metavar="DIR",
                     help="regenerate the corpus into DIR with mrtm check (minutes)")  # fmt: skip
    cor.add_argument("--budget", type=positive_float, default=DEFAULT_BUDGET, metavar="SECONDS")
    cor.set_defaults(func=run_corpus)
    p.set_defaults(func=lambda args: _usage(p))


def _usage(p: argparse.ArgumentParser) -> int:
    p.print_help()
    return 2


def run_show(args: argparse.Namespace) -> int:
    from .format import load_trace
    from .replay import replay
    from .text import render_replay

    rep = replay(load_trace(args.trace), rule=args.rule)
    print(render_replay(rep, args.max_rows))
    return EXIT_OK


def run_export(args: argparse.Namespace) -> int:
    from .format import load_trace
    from .itf import to_itf
    from .replay import replay

    out = args.output or args.itf.with_name(args.itf.stem + ".itf.json")
    if str(out) != STDOUT:
        output_file(out, "--output")
    trace = load_trace(args.itf)
    rep = replay(trace, rule=args.rule)
    where = write_json(out, to_itf(trace, rep.states))
    print(
        f"wrote {where} ({len(rep.states)} states)",
        file=sys.stderr if str(out) == STDOUT else sys.stdout,
    )
    return EXIT_OK


def _imported_name(path: Path) -> Path:
    name = path.name
    for suffix in (".itf.json", ".json"):
        if name.endswith(suffix):
            name = name[: -len(suffix)]
            break
    return path.with_name(name + ".imported.json")


def run_import(args: argparse.Namespace) -> int:
    from .format import load_trace, trace_document

    out = args.output or _imported_name(args.itf)
    if str(out) != STDOUT:
        output_file(out, "--output")
        if out.resolve() == args.itf.resolve():
            raise ConfigError(f"--output {out}: is the ITF file itself; give another name")
    trace = load_trace(args.itf)  # an mrtm trace is accepted too (and written as is)
    where = write_json(out, trace_document(trace))
    kind = (
        "every state checked against the model" if trace.verified else "not re-executed (user rule)"
    )
    print(
        f"wrote {where} ({len(trace.actions)} actions, {trace.property} under {trace.target}; "
        f"{kind})",
        file=sys.stderr if str(out) == STDOUT else sys.stdout,
    )
    return EXIT_OK


def run_validate(args: argparse.Namespace) -> int:
    from .format import TraceError, load_trace

    bad = 0
    for path in args.traces:
        try:
            t = load_trace(path)
        except TraceError as exc:
            bad += 1
            print(f"BAD {exc}")
            continue
        check = "digests checked" if t.verified else "digests not checked (user rule)"
        print(f"ok  {path}: {t.property} under {t.target}, {len(t.actions)} actions, {check}")
    return EXIT_MISMATCH if bad else EXIT_OK


def run_corpus(args: argparse.Namespace) -> int:
    from mrtm.reference_impl.progress import Progress

    from .corpus import check_corpus, rebuild_corpus

    if args.rebuild:
        output_dir(args.rebuild, "--rebuild")
        doc = rebuild_corpus(args.rebuild, args.budget, Progress("check"))
        print(f"wrote {len(doc['entries'])} entries to {args.rebuild}")
        return EXIT_OK
    results = check_corpus(args.dir)
    for r in results:
        print(r.line())
    bad = [r for r in results if not r.ok]
    print(f"{len(results) - len(bad)}/{len(results)} corpus entries as expected")
    return EXIT_MISMATCH if bad else EXIT_OK
