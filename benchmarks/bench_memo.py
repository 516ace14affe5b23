"""The explicit searches of ``mrtm check`` with and without their step memos.

A search expands a state once per monitor ghost, and the environment choices of a
state share their first small steps: :class:`mrtm.properties.iteration.StepMemo`
computes each model step once, ``Monitor._local`` each ghost-free monitor step once.
This runs ``check``'s explicit searches (pair, pair-energy, trio: the run
properties) with the memos on and off, alternately, ``--repeat`` times each, and
prints the median seconds of the searches, the ratio, and the distinct states (which
must be equal: a memo changes the time, not the search).

    python benchmarks/bench_memo.py [--repeat 3] [--profiles sound,printed,authors]
"""

from __future__ import annotations

import argparse
import importlib
import statistics

from mrtm.properties import iteration, monitors
from mrtm.properties.catalog import RUN_PROPERTIES

check_mod = importlib.import_module("mrtm.properties.check")


def searches(profile: str, memo: bool) -> tuple[float, list[int]]:
    """Seconds of the explicit searches and their state counts."""
    limits = (iteration.StepMemo.LIMIT, monitors._MEMO_LIMIT)
    if not memo:  # a memo that starts afresh at every step remembers nothing
        iteration.StepMemo.LIMIT = monitors._MEMO_LIMIT = 0
    try:
        report = check_mod.check(profile, properties=list(RUN_PROPERTIES), budget=3600)
    finally:
        iteration.StepMemo.LIMIT, monitors._MEMO_LIMIT = limits
    return sum(e["seconds"] for e in report.explored), [e["states"] for e in report.explored]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--profiles", default="sound,printed,authors")
    args = ap.parse_args()
    print(f"{'profile':<10} {'memo off s':>10} {'memo on s':>10} {'ratio':>6}  states")
    for profile in args.profiles.split(","):
        off, on = [], []
        counts = set()
        for _ in range(args.repeat):
            for memo, times in ((False, off), (True, on)):
                secs, states = searches(profile, memo)
                times.append(secs)
                counts.add(tuple(states))
        assert len(counts) == 1, f"the memo changed the search: {counts}"
        m_off, m_on = statistics.median(off), statistics.median(on)
        print(f"{profile:<10} {m_off:>10.2f} {m_on:>10.2f} {m_off / m_on:>5.2f}x  {counts.pop()}")


if __name__ == "__main__":
    main()
