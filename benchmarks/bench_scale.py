"""How the compiled engine's cost grows with the number of robots (issue 11).

Three tables, each with the fitted growth exponent (least squares on log-log):

1. the neighbour search alone (``engine.pairs_in_range``: cells of the sensing
   range) against testing all N^2 pairs, robots spread uniformly at the authors'
   density (5 robots on the 3.2 x 2 m arena), N = 5 ... 10,000;
2. the rule kernels' trace size (instructions of every traced program, the code numba
   compiles) per robot count: the kernels are traced per ordered pair of robots, so
   this grows as N^3 and is what stops swarm-scale runs today;
3. whole trials (compile on first use, then the median of --repeat warm runs) for
   the robot counts given.

    python benchmarks/bench_scale.py [--robots 5,10,20] [--iterations 10000]
        [--repeat 3] [--trace 5,10,20,30] [--profile sound]
"""

from __future__ import annotations

import argparse
import math
import statistics
import time

import numpy as np


def exponent(ns: list[int], ts: list[float]) -> float:
    """The slope of log t against log n (least squares)."""
    x, y = np.log(np.array(ns, float)), np.log(np.array(ts, float))
    return float(np.polyfit(x, y, 1)[0])


def neighbour_table(counts: list[int], repeat: int) -> None:
    from mrtm.model.connectivity import linked as linked_py
    from mrtm.reference_impl.engine import linked, pairs_in_range

    del linked_py  # the engine's link test is the model's, compiled
    from numba import njit

    @njit(cache=False)
    def all_pairs(poses, sense):  # type: ignore[no-untyped-def]
        n = poses.shape[1]
        m = 0
        for a in range(n):
            for b in range(a + 1, n):
                if linked(poses[0, a], poses[1, a], poses[0, b], poses[1, b], sense):
                    m += 1
        return m

    print("neighbour search, authors' density (1.28 m^2 per robot), sensing range 0.5 m")
    print(f"{'robots':>7} {'cells us':>10} {'all pairs us':>13} {'links':>7}")
    ns, cell_t, pair_t = [], [], []
    for n in counts:
        side = math.sqrt(n * 6.4 / 5)
        rng = np.random.default_rng(n)
        poses = np.zeros((3, n))
        poses[0] = rng.uniform(0, side * 1.6, n)
        poses[1] = rng.uniform(0, side, n)
        key, order = np.empty(n, np.int64), np.empty(n, np.int64)
        pairs = np.empty((8 * n + 16, 2), np.int64)
        pairs_in_range(poses, 0.5, key, order, pairs)
        all_pairs(poses, 0.5)
        reps = max(repeat, int(2e5 // n))
        t_cell = []
        for _ in range(5):
            t0 = time.perf_counter()
            for _ in range(reps):
                m = pairs_in_range(poses, 0.5, key, order, pairs)
            t_cell.append((time.perf_counter() - t0) / reps)
        t_pair = []
        for _ in range(3 if n <= 2000 else 1):
            t0 = time.perf_counter()
            for _ in range(max(1, reps // 50)):
                m2 = all_pairs(poses, 0.5)
            t_pair.append((time.perf_counter() - t0) / max(1, reps // 50))
        assert m == m2, (m, m2)
        ns.append(n)
        cell_t.append(statistics.median(t_cell))
        pair_t.append(statistics.median(t_pair))
        print(f"{n:>7} {cell_t[-1] * 1e6:>10.1f} {pair_t[-1] * 1e6:>13.1f} {m:>7}")
    print(f"exponent: cells {exponent(ns, cell_t):.2f}, all pairs {exponent(ns, pair_t):.2f}")


def trace_table(counts: list[int], profile: str) -> None:
    from mrtm.model import Params, get_profile
    from mrtm.reference_impl import kernels

    print(f"\nrule kernels ({profile}): instructions of the distinct programs to compile")
    print(f"{'robots':>7} {'merge':>10} {'expire':>8} {'turn':>8} {'trace s':>8}")
    ns, sizes = [], []
    for n in counts:
        p = Params(n_robots=n, n_treasures=5, n_chargers=2)
        t0 = time.perf_counter()
        progs = kernels.traced_programs(get_profile(profile), p)
        dt = time.perf_counter() - t0
        # the distinct programs: the code numba compiles (a rule that never looks at who
        # merges has one merge program for every pair)
        size = {k: sum(len(p.instructions) for p in {p for _, p in v}) for k, v in progs.items()}
        ns.append(n)
        sizes.append(sum(size.values()))
        print(f"{n:>7} {size['merge']:>10,} {size['expire']:>8,} {size['turn']:>8,} {dt:>8.2f}")
    print(f"exponent of the trace size: {exponent(ns, sizes):.2f}")


def trial_table(counts: list[int], profile: str, iterations: int, repeat: int) -> None:
    from mrtm.reference_impl.config import SimConfig
    from mrtm.reference_impl.fast import simulate_fast

    print(f"\nwhole trials ({profile}, authors' world, {iterations:,} iterations)")
    print(f"{'robots':>7} {'first s':>8} {'warm s':>8} {'per robot-iteration us':>23}")
    ns, ts = [], []
    for n in counts:
        config = SimConfig(profile=profile, n_robots=n, iterations=iterations, seed=101)
        t0 = time.perf_counter()
        simulate_fast(config)
        first = time.perf_counter() - t0
        runs = []
        for _ in range(repeat):
            t0 = time.perf_counter()
            simulate_fast(config)
            runs.append(time.perf_counter() - t0)
        warm = statistics.median(runs)
        ns.append(n)
        ts.append(warm)
        print(f"{n:>7} {first:>8.1f} {warm:>8.3f} {warm / (n * iterations) * 1e6:>23.3f}")
    if len(ns) > 1:
        print(f"exponent of the warm trial time: {exponent(ns, ts):.2f}")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--robots", default="5,10,20")
    ap.add_argument("--iterations", type=int, default=10_000)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--trace", default="5,10,20,30")
    ap.add_argument("--neighbours", default="5,50,500,1000,5000,10000")
    ap.add_argument("--profile", default="sound")
    args = ap.parse_args()
    ints = lambda s: [int(x) for x in s.split(",") if x]  # noqa: E731
    neighbour_table(ints(args.neighbours), args.repeat)
    trace_table(ints(args.trace), args.profile)
    trial_table(ints(args.robots), args.profile, args.iterations, args.repeat)


if __name__ == "__main__":
    main()
