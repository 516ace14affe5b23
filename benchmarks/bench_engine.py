"""Every rule in the compiled engine (issue 10's targets), figures printed, medians.

Target: a 10,000-iteration trial of experiment 1 for every built-in, alternative and
example user rule within 2x of the hand-written engine's time for ``authors``.  The
kernels of a rule are compiled once (cold: a fresh cache) and then loaded from the
cache (warm); both costs are printed.  With ``--baseline REF`` the hand-written engine
of that git revision (before issue 10: ``dc3d55a``) runs in the same session, so the
ratios are measured in one run on one machine.

    python benchmarks/bench_engine.py [--repeat 7] [--baseline dc3d55a]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

RULES = [
    "printed", "authors", "sound", "lww", "cbaa", "lease", "authors_noexp",
    "mrtm.properties.examples:sound_copy", "mrtm.properties.examples:farther_keeps",
]  # fmt: skip

# One process per rule and phase: the cold phase sees an empty kernel cache.
TRIAL = r"""
import json, statistics, sys, time
from mrtm.model import resolve_rule
from mrtm.reference_impl.experiments import EXPERIMENTS
from mrtm.reference_impl.fast import simulate_fast
spec, repeat = sys.argv[1], int(sys.argv[2])
rule = resolve_rule(spec)
config = EXPERIMENTS[1].config(spec, 101, 10_000, None if ":" not in spec else rule)
t1 = time.perf_counter()
simulate_fast(config.__class__(**{**config.to_dict(), "iterations": 1}, rule=config.rule))
first = time.perf_counter() - t1
times = []
for _ in range(repeat):
    t = time.perf_counter()
    simulate_fast(config)
    times.append(time.perf_counter() - t)
print(json.dumps({"first": first, "median": statistics.median(times)}))
"""

# The engine of an older revision, imported from a checkout of it (its own package map).
BASELINE = r"""
import json, statistics, sys, time, types
root, repeat = sys.argv[1], int(sys.argv[2])
pkg = types.ModuleType("mrtm"); pkg.__path__ = [root + "/mrtm"]; sys.modules["mrtm"] = pkg
for sub in ("model", "reference_impl", "properties", "traces", "tools"):
    m = types.ModuleType("mrtm." + sub); m.__path__ = [f"{root}/{sub}"]
    sys.modules["mrtm." + sub] = m
    exec(compile(open(f"{root}/{sub}/__init__.py").read(), f"{root}/{sub}/__init__.py", "exec"), m.__dict__)
from mrtm.reference_impl.experiments import EXPERIMENTS
from mrtm.reference_impl.fast import simulate_fast
out = {}
for profile in ("printed", "authors", "sound"):
    config = EXPERIMENTS[1].config(profile, 101, 10_000)
    simulate_fast(config)
    times = []
    for _ in range(repeat):
        t = time.perf_counter(); simulate_fast(config); times.append(time.perf_counter() - t)
    out[profile] = statistics.median(times)
print(json.dumps(out))
"""


def run(code: str, args: list[str], env: dict[str, str]) -> dict[str, float]:
    proc = subprocess.run(
        [sys.executable, "-c", code, *args], env=env, capture_output=True, text=True, check=True
    )
    return json.loads(proc.stdout.strip().splitlines()[-1])  # type: ignore[no-any-return]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--baseline", help="git revision whose hand-written engine to time too")
    args = ap.parse_args()
    base: dict[str, float] = {}
    if args.baseline:
        with tempfile.TemporaryDirectory() as tree:
            repo = Path(__file__).resolve().parents[1]
            subprocess.run(["git", "-C", str(repo), "worktree", "add", "-q", "--detach", tree,
                            args.baseline], check=True)  # fmt: skip
            try:
                runs = [run(BASELINE, [tree, str(args.repeat)], dict(os.environ)) for _ in range(3)]
                base = {k: statistics.median(r[k] for r in runs) for k in runs[0]}
            finally:
                subprocess.run(["git", "-C", str(repo), "worktree", "remove", "--force", tree],
                               check=False)  # fmt: skip
        print(f"hand-written engine at {args.baseline}: "
              + ", ".join(f"{k} {v:.4f} s" for k, v in base.items()))
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "MRTM_CACHE_DIR": cache, "NUMBA_CACHE_DIR": os.path.join(cache, "nb")}
        print(f"{'rule':<40} {'cold compile':>12} {'warm load':>10} {'10k trial':>10} {'vs authors':>10}")
        rows = {}
        for spec in RULES:
            cold = run(TRIAL, [spec, "1"], env)
            # A process's speed varies on this VM (one in five runs ~1.6x slower, in
            # every rule alike): the median over three processes.
            warm = [run(TRIAL, [spec, str(args.repeat)], env) for _ in range(3)]
            rows[spec] = (
                cold["first"],
                statistics.median(w["first"] for w in warm),
                statistics.median(w["median"] for w in warm),
            )
        ref = base.get("authors", rows["authors"][2])
        for spec, (c, w, m) in rows.items():
            print(f"{spec:<40} {c:>11.2f}s {w:>9.2f}s {m:>9.4f}s {m / ref:>9.2f}x")
        worst = max(m / ref for _, _, m in rows.values())
        which = "the hand-written engine's" if base else "this engine's"
        print(f"slowest rule: {worst:.2f}x {which} authors trial (target <= 2x); "
              f"medians of {args.repeat} trials in each of 3 processes")


if __name__ == "__main__":
    t0 = time.perf_counter()
    main()
    print(f"benchmark took {time.perf_counter() - t0:.0f} s")
