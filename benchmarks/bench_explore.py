"""The exhaustive explorer against the depth-bounded BFS, on the same scenarios.

For every built-in profile: the ``pair`` scenario of ``mrtm check`` explored to
exhaustion under the exact time abstraction (explore.abstract_key), and the same
scenario explored by the plain BFS (absolute timestamps, never finite) to the depth
at which the exhaustive search ended.  Prints distinct states, transitions, depth,
seconds (median of --repeat runs) and states/s; then ``trio`` to a depth, and the
attempt at exhausting ``trio`` within --trio-cap states.  Last, where spin and gcc
are installed, mrtm's compiled explorer and SPIN side by side on the standard pair and
trio spaces (states, states/s, memory, liveness verdicts: ``bench_spin.spin_table``).

    python benchmarks/bench_explore.py [--repeat 3] [--trio-cap 50000]
        [--spin-profiles sound,authors] [--spin-spaces n2-thr2,n3-thr1,n3-thr2]
"""

from __future__ import annotations

import argparse
import statistics
import time

from mrtm.model import get_profile
from mrtm.model.rules import PROFILES
from mrtm.properties.check import _plain_key, scenarios
from mrtm.properties.explore import bfs
from mrtm.properties.iteration import IterationModel
from mrtm.properties.monitors import Monitor


def run(profile: str, search, key, depth, max_states=2_000_000):  # type: ignore[no-untyped-def]
    im = IterationModel.of(get_profile(profile), search.scenario)
    mon = Monitor(im.model, threshold=search.threshold)
    t0 = time.perf_counter()
    res = bfs(im, mon, depth, time.perf_counter() + 3600, max_states, key=key)
    return res, time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--trio-cap", type=int, default=50_000)
    ap.add_argument("--spin-profiles", default="sound,authors")
    ap.add_argument("--spin-spaces", default="n2-thr2,n3-thr1,n3-thr2")
    args = ap.parse_args()
    by = {s.scenario.name: s for s in scenarios()}
    pair, trio = by["pair"], by["trio"]
    print(f"{'profile':<14} {'search':<22} {'states':>8} {'trans':>8} {'depth':>5} "
          f"{'exh':>4} {'s (median)':>10} {'states/s':>9}")  # fmt: skip
    for profile in sorted(PROFILES):
        rows = []
        for label, key, depth in (("pair exhaustive", pair.abstraction(), None),):
            times = []
            for _ in range(args.repeat):
                res, dt = run(profile, pair, key, depth)
                times.append(dt)
            rows.append((label, res, statistics.median(times)))
        exhausted_depth = rows[0][1].depth
        times = []
        for _ in range(args.repeat):
            res, dt = run(profile, pair, _plain_key, exhausted_depth)
            times.append(dt)
        rows.append((f"pair plain, depth {exhausted_depth}", res, statistics.median(times)))
        for label, res, dt in rows:
            print(
                f"{profile:<14} {label:<22} {res.states:>8} {res.transitions:>8} {res.depth:>5} "
                f"{'yes' if res.exhausted else 'no':>4} {dt:>10.2f} {res.states / dt:>9.0f}"
            )
    for profile in ("sound", "authors"):
        res, dt = run(profile, trio, trio.abstraction(), None, args.trio_cap)
        print(
            f"{profile:<14} {'trio exhaustive (cap)':<22} {res.states:>8} {res.transitions:>8} "
            f"{res.depth:>5} {'yes' if res.exhausted else 'no':>4} {dt:>10.2f} "
            f"{res.states / dt:>9.0f}"
        )
    from mrtm.tools.promela import spin_tools

    if spin_tools() is not None:
        print(f"SPIN side by side: skipped ({spin_tools()})")
        return
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).parent))
    from bench_spin import spin_table

    print("\nmrtm's compiled explorer and SPIN on the standard spaces:")
    spin_table(args.spin_profiles.split(","), args.spin_spaces.split(","), args.repeat)


if __name__ == "__main__":
    main()
