"""Ctrl-C at any moment: a fault-injection sweep over ``mrtm <command>``.

Run: ``python benchmarks/bench_ctrl_c.py [--runs 40] [--lo 1000] [--hi 12000000]
[--seed 1] [--jobs 2] [-- check --profile sound]``.

A wall-clock Ctrl-C lands where the machine's speed puts it, so a test that sends
one after ``t`` seconds samples few moments, and different ones on every machine.
Here the SIGINT is raised at the K-th Python function call instead (K drawn
log-uniformly in ``[lo, hi]``; the first ~600 calls are Python's own ``runpy``):
a real signal, delivered at the next bytecode boundary, as a Ctrl-C is.  Each run
must exit 130 with mrtm's one line last on stderr, no traceback and no "Exception
ignored" noise, within 60 s.  Printed: per run K, the exit code and the verdict;
then the count of clean stops.  (Its first version, raising KeyboardInterrupt
itself, found the z3 finalizer that swallowed a Ctrl-C, 3 of 60 runs lost, and a
half-built z3 object's finalizer noise, 1 of 24; after the fixes 50 of 50 of those
and 40 of 40 of these real signals were clean.)
"""

from __future__ import annotations

import argparse
import math
import random
from concurrent.futures import ThreadPoolExecutor

from mrtm.tools.interrupts import interrupt_at


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=40)
    ap.add_argument("--lo", type=int, default=1000)
    ap.add_argument("--hi", type=int, default=12_000_000)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("command", nargs="*", default=["check", "--profile", "sound"])
    args = ap.parse_args()
    rng = random.Random(args.seed)
    lo, hi = math.log(args.lo), math.log(args.hi)
    ks = sorted(int(math.exp(rng.uniform(lo, hi))) for _ in range(args.runs))
    print(f"mrtm {' '.join(args.command)}: SIGINT at call K, {args.runs} runs")
    clean = ended = 0
    with ThreadPoolExecutor(args.jobs) as pool:
        runs = pool.map(lambda k: (k, *interrupt_at(k, args.command)), ks)
        for k, code, how, _ in runs:
            clean += how == "ok"
            ended += how == "ended first"
            print(f"  K={k:>10,}  exit {code:<3}  {how}", flush=True)
    tried = args.runs - ended
    print(f"clean stops: {clean} of {tried} ({ended} runs ended before their call K)")
    raise SystemExit(0 if clean == tried else 1)


if __name__ == "__main__":
    main()
