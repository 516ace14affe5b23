"""mrtm's compiled explorer against SPIN on the same standard spaces (issue 14).

For each profile and space: the Promela export (mrtm.tools.promela) searched
exhaustively by SPIN (pan built with gcc -O2; pan's own elapsed time and memory),
and mrtm's explorer (median of --repeat runs after one that compiles).  Both must
count the same states; the line says so.

    python benchmarks/bench_spin.py [--repeat 3] [--profiles sound,printed,authors]
        [--spaces n2-thr1,n2-thr2,n3-thr1,n3-thr2]
"""

from __future__ import annotations

import argparse
import resource
import statistics
import tempfile

from mrtm.model import get_profile
from mrtm.reference_impl.config import STANDARD_DISTANCES
from mrtm.reference_impl.statespace import explore_space, standard_params, standard_table
from mrtm.tools.promela import promela_model, run_spin


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--profiles", default="sound,printed,authors")
    ap.add_argument("--spaces", default="n2-thr1,n2-thr2,n3-thr1,n3-thr2")
    args = ap.parse_args()
    print(f"{'profile':<9} {'space':<8} {'states':>9} {'SPIN s':>7} {'SPIN st/s':>10} "
          f"{'SPIN MB':>8} {'mrtm s':>7} {'mrtm st/s':>10} {'ratio':>6} same")  # fmt: skip
    for name in args.profiles.split(","):
        profile = get_profile(name)
        for key in args.spaces.split(","):
            n, thr = int(key[1]), int(key.split("thr")[1])
            params = standard_params(n, thr)
            table = standard_table(STANDARD_DISTANCES, n)
            with tempfile.TemporaryDirectory() as tmp:
                spin = run_spin(promela_model(profile, params, STANDARD_DISTANCES), tmp)
            explore_space(profile, params, table, max_depth=0)  # compile
            runs = [explore_space(profile, params, table) for _ in range(args.repeat)]
            secs = statistics.median(r.seconds for r in runs)
            mine = runs[0]
            same = spin.states == mine.states and spin.transitions == mine.transitions + 1
            sr = spin.states / max(spin.seconds, 1e-3)
            mr = mine.states / max(secs, 1e-6)
            print(
                f"{name:<9} {key:<8} {mine.states:>9,} {spin.seconds:>7.2f} {sr:>10,.0f} "
                f"{spin.memory_mb:>8,.0f} {secs:>7.3f} {mr:>10,.0f} {mr / sr:>5.1f}x "
                f"{'yes' if same else 'NO'}",
                flush=True,
            )
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"mrtm peak RSS {rss:,.0f} MB (SPIN's memory is pan's total, -w24 table included)")


if __name__ == "__main__":
    main()
