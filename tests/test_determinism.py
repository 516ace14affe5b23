"""A verdict never depends on the machine's speed or load.

``mrtm check`` decides on count budgets (search depths and states, Hypothesis
examples, z3 BMC depths, z3 resource limits); the clock is only a cap.  So the same
check gives the same verdicts, methods and explored-state counts alone and next to
CPU-bound processes that slow it down.
"""

from __future__ import annotations

import multiprocessing as mp
from contextlib import contextmanager

import pytest

from mrtm.properties import check


def _burn() -> None:
    while True:
        pass


@contextmanager
def busy(n: int = 2):
    procs = [mp.get_context("spawn").Process(target=_burn, daemon=True) for _ in range(n)]
    for p in procs:
        p.start()
    try:
        yield
    finally:
        for p in procs:
            p.terminate()
            p.join()


def _outcome(report):
    return (
        [(v.property, v.verdict, v.method) for v in report.verdicts],
        [{k: v for k, v in e.items() if k != "seconds"} for e in report.explored],
    )


@pytest.mark.untraced
def test_verdicts_and_state_counts_do_not_move_with_load(small_budgets):
    props = ["no_double_pick", "no_permanent_deadlock", "owner_authority", "pick_conflict"]
    alone = _outcome(check("printed", properties=props))
    with busy():
        loaded = _outcome(check("printed", properties=props))
    assert loaded == alone
    assert alone[1][0]["exhausted"]  # the pair space, exhausted both times


@pytest.mark.slow
@pytest.mark.parametrize("profile", ["sound", "printed", "authors", "lww", "cbaa", "lease"])
def test_a_whole_check_is_the_same_under_load(profile):
    alone = _outcome(check(profile))
    with busy():
        loaded = _outcome(check(profile))
    assert loaded == alone
