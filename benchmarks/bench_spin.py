"""mrtm's compiled explorer against SPIN on the same standard spaces (issue 14).

For each profile and space: the Promela export (mrtm.tools.promela) searched
exhaustively by SPIN (pan built with gcc -O2; pan's own elapsed time and memory),
and mrtm's explorer (median of --repeat runs after one that compiles).  Both must
count the same states; the line says so.  Then SPIN's liveness searches (pan -a,
one per LTL formula) on the same model: their seconds and verdicts.

    python benchmarks/bench_spin.py [--repeat 3] [--profiles sound,printed,authors]
        [--spaces n2-thr1,n2-thr2,n3-thr1,n3-thr2] [--no-liveness]

``benchmarks/bench_explore.py`` prints the same table after its own.
"""

from __future__ import annotations

import argparse
import resource
import statistics
import tempfile
from collections.abc import Sequence

from mrtm.model import get_profile
from mrtm.reference_impl.config import STANDARD_DISTANCES
from mrtm.reference_impl.statespace import explore_space, standard_params, standard_table
from mrtm.tools.promela import promela_model, run_spin, run_spin_liveness


def spin_table(
    profiles: Sequence[str], spaces: Sequence[str], repeat: int = 3, liveness: bool = True
) -> None:
    """Print one line per (profile, space): SPIN and mrtm side by side."""
    print(f"{'profile':<9} {'space':<8} {'states':>9} {'SPIN s':>7} {'SPIN st/s':>10} "
          f"{'SPIN MB':>8} {'mrtm s':>7} {'mrtm st/s':>10} {'ratio':>6} same"
          + ("  liveness: SPIN s, violated" if liveness else ""))  # fmt: skip
    for name in profiles:
        profile = get_profile(name)
        for key in spaces:
            n, thr = int(key[1]), int(key.split("thr")[1])
            params = standard_params(n, thr)
            table = standard_table(STANDARD_DISTANCES, n)
            model = promela_model(profile, params, STANDARD_DISTANCES)
            with tempfile.TemporaryDirectory() as tmp:
                spin = run_spin(model, tmp)
            live = ""
            if liveness:
                with tempfile.TemporaryDirectory() as tmp:
                    lv = run_spin_liveness(model, tmp)
                live = f"  {lv.seconds:>6.2f} {','.join(lv.violated) or '-'}"
            explore_space(profile, params, table, max_depth=0)  # compile
            runs = [explore_space(profile, params, table) for _ in range(repeat)]
            secs = statistics.median(r.seconds for r in runs)
            mine = runs[0]
            same = spin.states == mine.states and spin.transitions == mine.transitions + 1
            sr = spin.states / max(spin.seconds, 1e-3)
            mr = mine.states / max(secs, 1e-6)
            print(
                f"{name:<9} {key:<8} {mine.states:>9,} {spin.seconds:>7.2f} {sr:>10,.0f} "
                f"{spin.memory_mb:>8,.0f} {secs:>7.3f} {mr:>10,.0f} {mr / sr:>5.1f}x "
                f"{'yes' if same else 'NO'}{live}",
                flush=True,
            )
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"mrtm peak RSS {rss:,.0f} MB (SPIN's memory is pan's total, -w24 table included)")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--profiles", default="sound,printed,authors")
    ap.add_argument("--spaces", default="n2-thr1,n2-thr2,n3-thr1,n3-thr2")
    ap.add_argument("--no-liveness", action="store_true")
    args = ap.parse_args()
    spin_table(args.profiles.split(","), args.spaces.split(","), args.repeat,
               not args.no_liveness)  # fmt: skip


if __name__ == "__main__":
    main()
