"""The compiled state-space explorer against the Python explorer, on the same scenarios.

The issue's scenarios: n = 2 and n = 3 robots, 1 treasure, 1 charger, no drain,
expiration threshold 1 and 2.  For every built-in profile: the compiled explorer
(:func:`mrtm.reference_impl.statespace.explore_space`) to exhaustion (median of
--repeat runs after one run that compiles), and the Python explorer
(:func:`mrtm.properties.explore.reachable` over the model) on the same scenario, to
exhaustion for the pair and to --python-depth for the trio (it would take minutes to
exhaust).  Both count the same states and transitions (``tests/test_statespace.py``);
the ratio is taken on the same work: the compiled explorer to the Python depth.
Then n = 4, tried within --quad-cap states, and a summary: the compiled explorer's
distinct states per second (median of the runs) per profile and space.  --no-python
leaves the Python explorer (and the n = 4 try) out: only the compiled figures.

    python benchmarks/bench_statespace.py [--repeat 3] [--python-depth 3] [--cap 3000000]
        [--quad-cap 2000000] [--profiles sound,printed] [--no-python]
"""

from __future__ import annotations

import argparse
import resource
import statistics
import time

from mrtm.model import Params
from mrtm.model.rules import PROFILES
from mrtm.properties.explore import abstract_key, reachable
from mrtm.properties.iteration import IterationModel, Scenario, distance_table
from mrtm.properties.monitors import Ghost
from mrtm.reference_impl.statespace import explore_space

ROWS = [[1.0], [0.5], [1.0], [0.75]]


def params(n: int, threshold: int) -> Params:
    return Params(
        n_robots=n, n_treasures=1, n_chargers=1, expiration=threshold, alpha=0.0, gamma=0.0
    )


def compiled(profile: str, n: int, threshold: int, repeat: int, **kw):  # type: ignore[no-untyped-def]
    run = lambda: explore_space(  # noqa: E731
        PROFILES[profile], params(n, threshold), distance_table(n, ROWS[:n]), **kw
    )
    run()  # compiles (or loads from the kernel cache)
    spaces = [run() for _ in range(repeat)]
    return spaces[0], statistics.median(s.seconds for s in spaces)


def python(profile: str, n: int, threshold: int, depth: int | None):  # type: ignore[no-untyped-def]
    sc = Scenario("bench", params(n, threshold), distance_table(n, ROWS[:n]))
    im = IterationModel.of(PROFILES[profile], sc)
    abstract = abstract_key(threshold, 0, 0)
    ghost = Ghost(idle_wait=(0,) * n, busy=(False,) * n)
    t0 = time.perf_counter()
    order, levels, transitions = reachable(im, lambda s: abstract(s, ghost)[0], depth)
    return len(order), transitions, len(levels) - 1, time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--python-depth", type=int, default=3)
    ap.add_argument("--quad-cap", type=int, default=2_000_000)
    ap.add_argument("--cap", type=int, default=3_000_000, help="state budget per space")
    ap.add_argument("--profiles", default=",".join(sorted(PROFILES)))
    ap.add_argument("--no-python", action="store_true", help="the compiled explorer only")
    args = ap.parse_args()
    spaces = [(n, thr) for n in (2, 3) for thr in (1, 2)]
    summary: dict[str, dict[tuple[int, int], str]] = {}
    print(
        f"{'profile':<14} {'n':>1} {'thr':>3} {'states':>9} {'trans':>10} {'depth':>5} "
        f"{'exh':>3} {'s':>7} {'states/s':>9} {'trans/s':>9} | {'python (same work)':<26} "
        f"{'speed-up':>8}"
    )
    for profile in args.profiles.split(","):
        for n in (2, 3):
            for thr in (1, 2):
                sp, secs = compiled(profile, n, thr, args.repeat, max_states=args.cap)
                rate = f"{sp.states / secs:,.0f}" + ("" if sp.exhausted else "*")
                summary.setdefault(profile, {})[(n, thr)] = rate
                left = (
                    f"{profile:<14} {n:>1} {thr:>3} {sp.states:>9} {sp.transitions:>10} "
                    f"{sp.depth:>5} {'yes' if sp.exhausted else 'no':>3} {secs:>7.2f} "
                    f"{sp.states / secs:>9.0f} {sp.transitions / secs:>9.0f} |"
                )
                if args.no_python:
                    print(left, flush=True)
                    continue
                depth = None if n == 2 else args.python_depth
                states, trans, pdepth, psecs = python(profile, n, thr, depth)
                if depth is None:
                    same = secs
                else:
                    _, same = compiled(profile, n, thr, args.repeat, max_depth=depth)
                print(
                    f"{left} {states:>7} st d{pdepth:<2} {psecs:>6.1f} s "
                    f"{states / psecs:>6.0f}/s {psecs / same:>7.0f}x",
                    flush=True,
                )
    print(f"\ndistinct states per second, median of {args.repeat} runs (*: stopped at --cap)")
    print(f"{'profile':<14} " + " ".join(f"{f'n{n} thr{t}':>11}" for n, t in spaces))
    for profile, rates in summary.items():
        print(f"{profile:<14} " + " ".join(f"{rates[s]:>11}" for s in spaces))
    if args.no_python:
        return
    t0 = time.perf_counter()
    quad = explore_space(
        PROFILES["sound"], params(4, 1), distance_table(4, ROWS), max_states=args.quad_cap
    )
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(
        f"n=4 sound thr 1: {quad.states} states, levels {quad.levels}, {quad.transitions} "
        f"transitions, exhausted {quad.exhausted}, {quad.seconds:.1f} s "
        f"({time.perf_counter() - t0:.1f} s with compiling), "
        f"{quad.states / quad.seconds:.0f} states/s; peak memory {rss:.0f} MB"
    )


if __name__ == "__main__":
    main()
