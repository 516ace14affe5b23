"""``mrtm sweep``: argument handling only (the logic is :mod:`.sweep`)."""

from __future__ import annotations

import argparse
import os
import re
import sys
from pathlib import Path
from typing import Any

from mrtm.model import ConfigError
from mrtm.model.outputs import EXIT_CODES, int_in, iterations, output_file, positive_float, trials

from .config import PAPER_TRIALS
from .progress import Progress

#: What ``--scheduler`` takes: a Dask scheduler's address.
_ADDRESS = re.compile(
    r"^(tcp|tls|ws|wss)://[^\s/:]+:\d{1,5}$|^(tcp|tls|ws|wss)://\[[0-9a-fA-F:]+\]:\d{1,5}$"
)


def register(sub: Any) -> None:
    p = sub.add_parser(
        "sweep",
        help="a grid (or random design) of simulator runs, on Dask distributed",
        description="Run every cell of a parameter grid (or a seeded random sample of its "
        "cells) TRIALS times (trial k with seed SEED+k) on Dask distributed: a LocalCluster of "
        "--workers processes by default, an existing cluster with --scheduler, or serially "
        "here with --serial.  Every way gives the same rows.  The rows go to one Parquet "
        "table, figures of each metric beside it; an interrupted sweep rerun with the same "
        "--out resumes.  " + EXIT_CODES,
    )
    p.add_argument(
        "--param",
        action="append",
        default=[],
        metavar="NAME=V1,V2,...",
        help="a swept field of the run (repeatable): any SimConfig field, or robots, "
        "treasures, range, energy; expiration takes 'off'",
    )
    p.add_argument(
        "--trials", type=trials, default=PAPER_TRIALS, help=f"trials per cell ({PAPER_TRIALS})"
    )
    p.add_argument(
        "--iterations", type=iterations, help="iterations per trial (10,000; or --param)"
    )
    p.add_argument(
        "--seed", type=int_in(0, 2**32 - 1_000_001), default=101,
        help="trial k uses seed SEED+k (101)",
    )  # fmt: skip
    p.add_argument(
        "--random",
        type=int_in(1, 10**9),
        metavar="CELLS",
        help="a random design: this many cells of the grid, drawn with --design-seed",
    )
    p.add_argument("--design-seed", type=int_in(0, 2**63), default=0, help="(0)")
    where = p.add_mutually_exclusive_group()
    where.add_argument(
        "--workers",
        type=int_in(0, 1024),
        help=f"LocalCluster worker processes (default: the CPU count, {os.cpu_count()}); 0 = serial",
    )
    where.add_argument("--serial", action="store_true", help="run here, one trial after another")
    where.add_argument(
        "--scheduler", metavar="tcp://HOST:PORT", help="the scheduler of an existing Dask cluster"
    )
    p.add_argument(
        "--connect-tries", type=int_in(1, 100), default=3,
        help="attempts to reach --scheduler (3)",
    )  # fmt: skip
    p.add_argument(
        "--connect-timeout", type=positive_float, default=5.0,
        help="seconds per attempt (5)",
    )  # fmt: skip
    p.add_argument("--batch", type=int_in(1, 10**6), help="trials per Dask task (automatic)")
    p.add_argument(
        "--out",
        type=Path,
        default=Path("mrtm-out/sweep/sweep.parquet"),
        help="the Parquet table (figures NAME.METRIC.png beside it)",
    )
    p.add_argument("--no-plot", action="store_true", help="skip the PNG figures")
    p.set_defaults(func=cmd_sweep)


def cmd_sweep(args: argparse.Namespace) -> int:
    from .sweep import Axis, Design, parse_param, plot_sweep, run_sweep, summary_lines, validate

    if not args.param:
        raise ConfigError("give at least one --param NAME=V1,V2,...")
    axes = [parse_param(text) for text in args.param]
    if args.iterations is not None:
        if any(a.name == "iterations" for a in axes):
            raise ConfigError("give the iterations by --iterations or --param, not both")
        axes.append(Axis("iterations", (args.iterations,)))
    design = Design(tuple(axes), args.trials, args.seed, args.random, args.design_seed)
    validate(design)
    if args.out.suffix.lower() != ".parquet":
        raise ConfigError(f"--out {args.out}: give a .parquet file")
    output_file(args.out, "--out")
    if args.scheduler is not None and not _ADDRESS.match(args.scheduler):
        raise ConfigError(f"--scheduler {args.scheduler!r}: expected tcp://HOST:PORT")
    workers = 0 if args.serial else args.workers if args.workers is not None else os.cpu_count()
    where = (
        f"the Dask cluster at {args.scheduler}"
        if args.scheduler
        else "this process (serial)"
        if workers == 0
        else f"a LocalCluster of {workers} worker process(es)"
    )
    cells = len(design.cells())
    print(
        f"sweep: {cells} cell(s) x {design.trials} trial(s) = {cells * design.trials} trials "
        f"on {where}",
        file=sys.stderr,
    )
    rows = run_sweep(
        design,
        args.out,
        workers=workers or 0,
        scheduler=args.scheduler,
        batch=args.batch,
        progress=Progress("sweep"),
        say=lambda line: print(line, file=sys.stderr),
        connect_args={"tries": args.connect_tries, "timeout": args.connect_timeout},
    )
    for line in summary_lines(rows, design):
        print(line)
    written = [args.out] + ([] if args.no_plot else plot_sweep(rows, design, args.out))
    print(f"wrote {len(rows)} rows to " + ", ".join(str(p) for p in written))
    return 0
