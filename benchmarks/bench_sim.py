"""Speed of the reference simulator (issue 3's targets), figures printed, medians.

Targets: one 10,000-iteration trial of experiment 1 in at most 0.25 s; the whole
6 x 20 reproduction in at most 30 s wall time on 2 cores.  For scale, the authors'
simulator takes about 50 s per trial and a straightforward Python port about 1 s.

    python benchmarks/bench_sim.py [--repeat 7]
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time

from mrtm.reference_impl.config import SimConfig
from mrtm.reference_impl.experiments import EXPERIMENTS, run_experiments
from mrtm.reference_impl.fast import simulate_fast
from mrtm.reference_impl.sim import simulate_model


def timed(fn, repeat):
    out = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t)
    return statistics.median(out), out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=7)
    args = ap.parse_args()
    exp1 = EXPERIMENTS[1].config("authors", 101, 10_000)
    simulate_fast(SimConfig(iterations=1))  # load the compiled engine

    fast, _ = timed(lambda: simulate_fast(exp1), args.repeat)
    print(f"fast engine, one 10,000-iteration trial of experiment 1: median {fast:.4f} s "
          f"over {args.repeat} (target <= 0.25 s)")
    for e in (2, 5):
        m, _ = timed(lambda e=e: simulate_fast(EXPERIMENTS[e].config("authors", 101, 10_000)), 3)
        print(f"fast engine, experiment {e}: median {m:.4f} s")
    short = EXPERIMENTS[1].config("authors", 101, 1_000)
    model, _ = timed(lambda: simulate_model(short), 3)
    print(f"model-driven simulator, 1,000 iterations: median {model:.3f} s "
          f"(~{model * 10:.1f} s per trial); engine speed-up x{model * 10 / fast:.0f} in this run")

    walls = []
    for _ in range(3):
        t = time.perf_counter()
        run_experiments(sorted(EXPERIMENTS), trials=20, jobs=2)
        walls.append(time.perf_counter() - t)
    print(f"whole reproduction 6 x 20 trials, --jobs 2, warm: median {statistics.median(walls):.2f} s "
          f"(runs {', '.join(f'{w:.2f}' for w in walls)}; target <= 30 s)")

    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache, "MRTM_CACHE_DIR": cache}
        t = time.perf_counter()
        subprocess.run([sys.executable, "-m", "mrtm", "reproduce", "--jobs", "2", "--no-plot",
                        "--out", os.path.join(cache, "out")], env=env, check=True, capture_output=True)
        print(f"whole reproduction from a cold compile cache, one process start to end: "
              f"{time.perf_counter() - t:.2f} s (target <= 30 s)")


if __name__ == "__main__":
    main()
