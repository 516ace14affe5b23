"""``mrtm reproduce`` and ``mrtm simulate``: argument handling only."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

from mrtm.model import ConfigError, connectivity_graph, graph_links, profile_names, resolve_rule
from mrtm.model.codegen import UncompilableRule
from mrtm.model.outputs import (
    EXIT_CODES,
    MAX_COUNT,
    STDOUT,
    int_in,
    iterations,
    nonneg_float,
    output_dir,
    output_file,
    positive_float,
    trials,
    write_json,
)

from .config import (
    MAX_ROBOTS,
    MAX_SWARM_ROBOTS,
    PAPER_ITERATIONS,
    PAPER_TRIALS,
    STANDARD_DISTANCES,
    SimConfig,
    check_sizes,
    read_world,
)
from .progress import Progress

if TYPE_CHECKING:  # the simulator and the reports import numba and matplotlib: the
    from .sim import LinkSchedule  # parsers must not wait for them (see cmd_*)


def _expiration(text: str) -> int | None:
    if text in ("off", "none"):
        return None
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer or 'off', got {text!r}") from None
    if not 0 <= value <= MAX_COUNT:
        raise argparse.ArgumentTypeError(f"must be in 0..{MAX_COUNT:,} or 'off', got {value}")
    return value


def register(sub: Any) -> None:
    p = sub.add_parser(
        "reproduce",
        help="run the paper's six experiments and compare with Table 2",
        description="Run the paper's six experiments (trial k with seed SEED+k) and print Table "
        "2 beside the published values; trials are appended to OUT/trials.jsonl as they finish, "
        "so an interrupted run resumes.  " + EXIT_CODES,
    )
    p.add_argument("--experiments", default="all", help="comma-separated numbers 1..6 or 'all'")
    p.add_argument(
        "--trials",
        type=trials,
        default=PAPER_TRIALS,
        help=f"trials per experiment ({PAPER_TRIALS})",
    )
    p.add_argument(
        "--iterations", type=iterations, default=PAPER_ITERATIONS, help="iterations per trial"
    )
    p.add_argument("--profile", default="authors", help=f"one of {profile_names()}")
    p.add_argument(
        "--rule",
        help="a user's rule module:attr (a Profile or MergeRule) instead of --profile",
    )
    p.add_argument(
        "--seed", type=int_in(0, 2**32 - 1_000_001), default=101,
        help="trial k uses seed SEED+k (101)",
    )  # fmt: skip
    p.add_argument("--jobs", type=int_in(1, 256), default=1, help="worker processes (CPU cores)")
    p.add_argument(
        "--out",
        type=Path,
        default=Path("mrtm-out/reproduce"),
        help="folder for trials.jsonl (resumable), table2.csv/json, table2.png",
    )
    p.add_argument("--json", help="also write the JSON report here ('-': standard output)")
    p.add_argument("--no-plot", action="store_true", help="skip the PNG figure")
    p.set_defaults(func=cmd_reproduce)

    s = sub.add_parser(
        "simulate",
        help="one run of any configuration; prints its metrics",
        description="One run of any configuration and rule in the compiled engine (or the "
        "model stepped action by action); prints the authors' counters.  " + EXIT_CODES,
    )
    s.add_argument("--profile", default="authors", help=f"one of {profile_names()}")
    s.add_argument(
        "--rule",
        help="a user's rule module:attr (a Profile or MergeRule) instead of --profile",
    )
    s.add_argument(
        "--world", default="authors",
        help="'authors' (the paper's arena, up to 83 robots), 'swarm' (an arena grown at the "
        "authors' density, up to 10,000 robots) or a TOML world file (docs/worlds.md)",
    )  # fmt: skip
    # the limits are the world's: checked once the world is read (cmd_simulate)
    s.add_argument(
        "--robots", type=int_in(-MAX_COUNT, MAX_COUNT), default=5,
        help=f"number of robots N (authors: 1..{MAX_ROBOTS}; swarm: 1..{MAX_SWARM_ROBOTS:,})",
    )  # fmt: skip
    s.add_argument(
        "--treasures", type=int_in(-MAX_COUNT, MAX_COUNT),
        help="number of treasures T (default: all of the world's; authors: 1..5)",
    )  # fmt: skip
    s.add_argument(
        "--range", type=nonneg_float, dest="sensing_range",
        help="sensing range (m; default: the world's, 0.5 in the presets)",
    )  # fmt: skip
    s.add_argument("--expiration", type=_expiration, default=300, help="threshold or 'off'")
    s.add_argument("--iterations", type=iterations, default=PAPER_ITERATIONS)
    s.add_argument("--seed", type=int_in(0, 2**32 - 1), default=101)
    s.add_argument(
        "--energy", type=positive_float, default=50.0, help="initial energy of every robot"
    )
    s.add_argument(
        "--links", type=Path, help="JSON link schedule (a list of link lists per iteration)"
    )
    s.add_argument(
        "--engine",
        choices=("fast", "model"),
        default="fast",
        help="compiled engine (default: any rule, compiled from its definition) or the "
        "model stepped action by action (for rules the compiler cannot follow)",
    )
    s.add_argument("--render", type=Path, help="draw the run to FILE.png or animate it to FILE.gif")
    s.add_argument("--frames", type=int_in(1, 1000), default=50, help="frames of a GIF (50)")
    s.add_argument("--json", help="write the metrics as JSON ('-': standard output)")
    s.set_defaults(func=cmd_simulate)
    _register_space(sub)


def _register_space(sub: Any) -> None:
    p = sub.add_parser(
        "space",
        help="count every reachable state of a small scenario (compiled, exhaustive)",
        description="Every state of a small scenario (robots, 1+ treasures and chargers, no "
        "drain, distances from a table) reachable under every environment choice (links, "
        "arrivals, one robot falling silent for good), breadth first, with the rule's "
        "compiled kernels and the checker's exact time abstraction.  Prints the distinct "
        "states per depth, the transitions and whether the space was exhausted.  Budgets "
        "are counts; Ctrl-C stops and reports what was found.  " + EXIT_CODES,
    )
    space_arguments(p)
    p.add_argument(
        "--max-states", type=int_in(1, 200_000_000), default=20_000_000,
        help="stop expanding once this many states are known (20,000,000)",
    )  # fmt: skip
    p.add_argument("--max-depth", type=int_in(0, 10_000), help="iterations (default: exhaust)")
    p.add_argument("--json", help="also write the result as JSON here ('-': standard output)")
    p.set_defaults(func=cmd_space)


SPACE_ROBOTS = 4


def space_arguments(p: argparse.ArgumentParser) -> None:
    """The options that name a standard space (``mrtm space``, ``mrtm export``)."""
    p.add_argument("--profile", default="sound", help=f"one of {profile_names()}")
    p.add_argument("--rule", help="a user's rule module:attr (a Profile or MergeRule)")
    p.add_argument(
        "--robots", type=int_in(1, SPACE_ROBOTS), default=3, help="robots (3; at most 4)"
    )
    p.add_argument("--treasures", type=int_in(1, 3), default=1, help="treasures (1)")
    p.add_argument("--chargers", type=int_in(1, 2), default=1, help="chargers (1)")
    p.add_argument(
        "--threshold", type=_space_threshold, default=1,
        help="expiration threshold, 0..50 or 'off' (1)",
    )  # fmt: skip
    p.add_argument(
        "--distances", type=_distances, default=STANDARD_DISTANCES,
        help="robot i's distance to every treasure, comma-separated (1,0.5,1,0.75)",
    )  # fmt: skip
    p.add_argument(
        "--max-silent", type=int_in(0, SPACE_ROBOTS), default=1,
        help="robots that may fall silent for good (1)",
    )  # fmt: skip


def space_of(args: argparse.Namespace) -> tuple[str, Any, Any, Any]:
    """``(label, profile, params, distance table)`` of the space the options name."""
    from mrtm.model import get_profile

    from .statespace import standard_params, standard_table

    label, rule = _rule(args)
    profile = rule if rule is not None else get_profile(args.profile)
    n = args.robots
    if len(args.distances) < n:
        raise ConfigError(f"--distances gives {len(args.distances)} values for {n} robots")
    if args.max_silent > n:
        raise ConfigError(f"--max-silent {args.max_silent} exceeds --robots {n}")
    params = standard_params(n, args.threshold, args.treasures, args.chargers)
    return label, profile, params, standard_table(args.distances, n, args.treasures)


def _space_threshold(text: str) -> int | None:
    if text in ("off", "none"):
        return None
    return int_in(0, 50)(text)


def _distances(text: str) -> tuple[float, ...]:
    out = []
    for part in text.split(","):
        value = positive_float(part.strip())
        out.append(value)
    return tuple(out)


def cmd_space(args: argparse.Namespace) -> int:
    from .statespace import explore_space, pinned_spaces, space_key

    label, profile, params, table = space_of(args)
    rule = None if args.rule is None else profile
    n = args.robots
    json_out = output_file(args.json, "--json")
    say = sys.stderr if args.json == STDOUT else sys.stdout
    bar = Progress(f"exploring {label}")
    budget = args.max_states

    def progress(states: int, depth: int) -> None:
        bar(min(states, budget), budget)

    try:
        space = explore_space(
            profile, params, table, max_silent=args.max_silent,
            horizon=args.threshold or 0, max_states=budget, max_depth=args.max_depth,
            progress=progress,
        )  # fmt: skip
    except UncompilableRule as exc:
        raise _uncompilable(exc, label) from None
    except ValueError as exc:
        raise ConfigError(str(exc)) from None
    if bar.enabled:
        bar(budget, budget)
    verdict = (
        "exhausted" if space.exhausted else "interrupted (what was found is counted)"
        if space.interrupted else "stopped by --max-states" if space.capped
        else f"not exhausted at depth {space.depth}"
    )  # fmt: skip
    rate = space.states / space.seconds if space.seconds > 0 else float("inf")
    print(
        f"{label}: {space.states:,} states, {space.transitions:,} transitions, depth "
        f"{space.depth}, {verdict} ({space.seconds:.2f} s, {rate:,.0f} states/s)",
        file=say,
    )
    print("states by depth: " + " ".join(str(x) for x in space.levels), file=say)
    # the standard scenarios of the built-in profiles have pinned counts
    pinned = None
    standard = (
        rule is None and args.treasures == 1 and args.chargers == 1 and args.max_silent == 1
        and tuple(args.distances[:n]) == STANDARD_DISTANCES[:n] and space.exhausted
    )  # fmt: skip
    if standard:
        pinned = pinned_spaces().get(args.profile, {}).get(space_key(n, args.threshold))
    drift = pinned is not None and pinned != space.states
    if pinned is not None:
        print(
            f"pinned in reference_impl/data/spaces.json: {pinned:,}"
            + (" -- DRIFT: the count changed" if drift else " (matches)"),
            file=say,
        )
    if args.json == STDOUT or json_out is not None:
        write_json(
            args.json,
            {
                "rule": label,
                "params": {"n_robots": n, "n_treasures": args.treasures,
                           "n_chargers": args.chargers, "expiration": args.threshold},
                "distances": list(args.distances[:n]),
                "max_silent": args.max_silent,
                "states": space.states,
                "transitions": space.transitions,
                "depth": space.depth,
                "levels": list(space.levels),
                "exhausted": space.exhausted,
                "capped": space.capped,
                "interrupted": space.interrupted,
                "seconds": round(space.seconds, 4),
                "pinned": pinned,
            },
        )  # fmt: skip
    if space.interrupted:
        return EXIT_INTERRUPTED_SPACE
    return 1 if drift else 0


#: ``mrtm space`` interrupted by Ctrl-C: what was found is printed, the exit says so.
EXIT_INTERRUPTED_SPACE = 130


def _rule(args: argparse.Namespace) -> tuple[str, Any]:
    """``(label, rule object or None)`` from ``--profile`` / ``--rule``."""
    if args.rule is None:
        return args.profile, None
    profile = resolve_rule(args.rule)
    return args.rule, profile


def _uncompilable(exc: UncompilableRule, label: str, hint: str = "") -> ConfigError:
    return ConfigError(f"the compiled engine cannot run {label}: {exc}{hint}")


def cmd_reproduce(args: argparse.Namespace) -> int:
    from .experiments import parse_experiments, run_experiments, summarize
    from .report import format_table, plot, report_dict, write_csv

    experiments = parse_experiments(args.experiments)
    label, rule = _rule(args)
    out = output_dir(args.out, "--out")
    json_out = output_file(args.json, "--json")
    to_stdout = args.json == STDOUT
    say = sys.stderr if to_stdout else sys.stdout
    try:
        results = run_experiments(
            experiments,
            args.trials,
            args.iterations,
            label,
            args.seed,
            args.jobs,
            out,
            Progress("reproduce"),
            rule=rule,
            say=lambda line: print(line, file=sys.stderr),
        )
    except UncompilableRule as exc:
        raise _uncompilable(exc, label) from None
    cells = summarize(results)
    meta = {
        "profile": label,
        "trials": args.trials,
        "iterations": args.iterations,
        "seed": args.seed,
    }
    data = report_dict(cells, results, meta)
    print(format_table(cells, results), file=say)
    write_csv(cells, out / "table2.csv")
    write_json(out / "table2.json", data)
    if to_stdout or json_out is not None:
        write_json(args.json, data)
    written = [out / "table2.csv", out / "table2.json"]
    if not args.no_plot:
        plot(
            cells,
            results,
            out / "table2.png",
            f"mrtm ({label}, {args.trials} trials) vs the paper's Table 2",
        )
        written.append(out / "table2.png")
    print("wrote " + ", ".join(str(p) for p in written), file=say)
    return 0


def load_link_schedule(path: Path, n: int) -> LinkSchedule:
    """A JSON list (one entry per iteration) of lists of [i, j] pairs; validated."""
    try:
        raw = json.loads(path.read_bytes().decode("utf-8"))
    except UnicodeDecodeError:
        raise ConfigError(f"{path}: not UTF-8 text") from None
    except json.JSONDecodeError as exc:
        raise ConfigError(f"{path}: not JSON ({exc.msg} at line {exc.lineno})") from None
    except RecursionError:
        raise ConfigError(f"{path}: nested too deeply to be a link schedule") from None
    if not isinstance(raw, list) or not raw:
        raise ConfigError(f"{path}: expected a non-empty list of link lists")
    out = []
    for t, links in enumerate(raw):
        if not isinstance(links, list):
            raise ConfigError(f"{path}: entry {t} is not a list")
        pairs = []
        for lk in links:
            ok = (
                isinstance(lk, list)
                and len(lk) == 2
                and all(isinstance(x, int) and not isinstance(x, bool) and 0 <= x < n for x in lk)
                and lk[0] != lk[1]
            )
            if not ok:
                raise ConfigError(f"{path}: entry {t}: bad link {lk!r} for {n} robots")
            pairs.append((lk[0], lk[1]))
        out.append(pairs)
    return out


def cmd_simulate(args: argparse.Namespace) -> int:
    # a preset's limits are checked before the simulator (numba) loads
    world = read_world(args.world)
    check_sizes(world, args.robots, args.treasures, "--robots", "--treasures")
    from .fast import simulate_fast
    from .sim import RUN_METRICS as METRICS
    from .sim import simulate_model

    label, rule = _rule(args)
    config = SimConfig(
        profile=label,
        rule=rule,
        world=world,
        n_robots=args.robots,
        n_treasures=args.treasures,
        sensing_range=args.sensing_range,
        expiration=args.expiration,
        iterations=args.iterations,
        seed=args.seed,
        initial_energy=args.energy,
    )
    schedule = load_link_schedule(args.links, config.n_robots) if args.links else None
    if args.render and args.render.suffix.lower() not in (".png", ".gif"):
        raise ConfigError(f"--render takes a .png or .gif file, got {args.render}")
    output_file(args.render, "--render")
    json_out = output_file(args.json, "--json")
    say = sys.stderr if args.json == STDOUT else sys.stdout
    gif = args.render is not None and args.render.suffix.lower() == ".gif"
    every = max(1, config.iterations // (args.frames if gif else 2000))
    if args.engine == "model":
        result = simulate_model(
            config, schedule, record=bool(args.render), progress=_iter_progress(config.iterations)
        )
        if result.poses is not None:
            result.poses = result.poses[::every]
    else:
        try:
            result = simulate_fast(
                config,
                schedule,
                record_every=every if args.render else 0,
                progress=_iter_progress(config.iterations),
            )
        except UncompilableRule as exc:
            raise _uncompilable(exc, label, " (or run it with --engine model)") from None
    for m in METRICS:
        print(
            f"{m:<11} {result.metrics[m]:.4f}"
            if m == "dist"
            else f"{m:<11} {result.metrics[m]:.0f}",
            file=say,
        )
    print("energies   " + " ".join(f"{e:.3f}" for e in result.energies), file=say)
    if args.json == STDOUT or json_out is not None:
        payload = {
            "config": config.to_dict(),
            "metrics": result.metrics,
            "energies": result.energies,
        }
        write_json(args.json, payload)
    if args.render:
        from .render import render_gif, render_png

        def links_at(it: int, poses: Any) -> list[tuple[int, int]]:
            if schedule:
                return list(schedule[min(it, len(schedule) - 1)])
            pts = [(float(poses[0, i]), float(poses[1, i])) for i in range(poses.shape[1])]
            return list(graph_links(connectivity_graph(pts, config.sensing_range)))

        (render_gif if args.render.suffix.lower() == ".gif" else render_png)(
            result, args.render, links_at, every
        )
        print(f"wrote {args.render}", file=say)
    return 0


def _iter_progress(total: int) -> Any:
    bar = Progress("simulate")
    return lambda done: bar(done, total)
