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
import os
import random
import signal
import subprocess
import sys
import tempfile
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

# The wrapper raises SIGINT at call number $FI_K (counted by a trace function that is
# removed at that moment) and then runs ``python -m mrtm`` as runpy would.
WRAPPER = """\
import os, runpy, signal, sys
K = int(os.environ["FI_K"])
calls = [0]
def trace(frame, event, arg):
    if event == "call":
        calls[0] += 1
        if calls[0] == K:
            sys.settrace(None)
            open(os.environ["FI_MARK"], "w").close()
            signal.raise_signal(signal.SIGINT)
    return None
sys.argv = ["mrtm", *sys.argv[1:]]
sys.settrace(trace)
runpy.run_module("mrtm", run_name="__main__", alter_sys=True)
"""

STOP_LINE = ": interrupted (what finished is kept)"


def _as_at_a_terminal() -> None:
    # started in the background, this script's children would inherit an ignored SIGINT
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def one(wrapper: Path, k: int, command: list[str]) -> tuple[int, str, str]:
    """Run ``command`` with a SIGINT at call ``k``: ``(k, exit code, "ok" or why not)``."""
    mark = wrapper.with_name(f"raised-{k}")
    env = dict(os.environ, FI_K=str(k), FI_MARK=str(mark))
    try:
        r = subprocess.run(
            [sys.executable, str(wrapper), *command],
            env=env,
            capture_output=True,
            text=True,
            timeout=60,
            preexec_fn=_as_at_a_terminal,
        )
    except subprocess.TimeoutExpired:
        return k, "still running after 60 s", "LOST"
    lines = r.stderr.strip().splitlines()
    if not mark.exists():
        return k, str(r.returncode), "ended first"  # fewer than k calls: nothing to test
    if r.returncode != 130:
        return k, str(r.returncode), "LOST" if r.returncode in (0, 1) else "CRASH"
    if not lines or not lines[-1].endswith(STOP_LINE):
        return k, "130", "NO LINE"
    if "Traceback" in r.stderr or "Exception ignored" in r.stderr:
        return k, "130", "NOISY"
    return k, "130", "ok"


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
    with tempfile.TemporaryDirectory() as tmp:
        wrapper = Path(tmp) / "inject.py"
        wrapper.write_text(WRAPPER)
        print(f"mrtm {' '.join(args.command)}: SIGINT at call K, {args.runs} runs")
        clean = ended = 0
        with ThreadPoolExecutor(args.jobs) as pool:
            for k, code, how in pool.map(lambda k: one(wrapper, k, args.command), ks):
                clean += how == "ok"
                ended += how == "ended first"
                print(f"  K={k:>10,}  exit {code:<3}  {how}", flush=True)
    tried = args.runs - ended
    print(f"clean stops: {clean} of {tried} ({ended} runs ended before their call K)")
    raise SystemExit(0 if clean == tried else 1)


if __name__ == "__main__":
    main()
