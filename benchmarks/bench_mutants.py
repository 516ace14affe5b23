"""Kill rate of the property catalog on the single-clause mutants of ``sound``.

Run: ``python benchmarks/bench_mutants.py [--budget 300] [--only NAME ...] [--json FILE]``
checks every mutant of :mod:`mrtm.properties.mutants` with ``mrtm check`` (the
Python API, default budget and ``ci`` settings) and prints, per mutant, whether it
was killed (some property ``violated``; ``sound`` expects all to hold), by which
properties, and the seconds of the check; then the kill rate and the median time.
The budget is check's own wall-clock cap: a smaller one (this script's default was
45 s) leaves the properties of a slow machine's check ``unknown`` and turns kills
into survivors with the load of the machine.

``python benchmarks/bench_mutants.py --find`` instead asks z3 (through the Ops
layer) for a concrete input on which each mutant's rule differs from ``sound``'s
and prints it as the literal that ``tests/test_mutants.py`` pins.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from collections.abc import Sequence
from typing import Any

import z3

from mrtm.model import PY, Receipt, TaskType, get_profile
from mrtm.properties import check
from mrtm.properties.check import DEFAULT_BUDGET
from mrtm.properties.mutants import PART, get_mutant, killed_by, mutant_names
from mrtm.properties.z3ops import (
    Z3,
    decode_receipt,
    decode_schedule,
    decode_value,
    receipt_eq,
    schedule_eq,
    sym_receipt,
    sym_schedule,
    wf_receipt,
    wf_schedule,
)

SOUND = get_profile("sound")


# ------------------------------------------------------------------ --find


def _nice(receipts: list[Receipt], now: Any) -> list[Any]:
    """Readable values, each kept only if it fits: small clock and distances, tasks
    IDLE or GO_TO_PICK, no timestamps beyond the clock."""
    parts = [z3.And(now >= 0, now <= 6)]
    for r in receipts:
        parts.append(z3.Or(*[r.distance == z3.RealVal(d) for d in (0, 0.5, 1, 1.5, 2)]))
        parts.append(r.timestamp <= now)
    parts += [z3.Or(r.task == 0, r.task == 1) for r in receipts]
    return parts


def _solve(goal: Any, nice: list[Any]) -> z3.ModelRef | None:
    s = z3.Solver()
    s.set("timeout", 20000)
    s.add(goal)
    if s.check() != z3.sat:
        return None
    model = s.model()
    for extra in nice:  # as readable as z3 allows: each constraint kept if it fits
        s.push()
        s.add(extra)
        if s.check() == z3.sat:
            model = s.model()
        else:
            s.pop()
    return model


def _text(rs: Sequence[Receipt]) -> str:
    """``tests/test_mutants.py``'s notation: ``Receipt.short()`` joined by `` | ``
    (it names every field of the IDLE and GO_TO_PICK receipts the search prefers)."""
    for r in rs:
        assert r.task in (TaskType.IDLE, TaskType.GO_TO_PICK), r
    return " | ".join(r.short() for r in rs)


def find_expiry(name: str) -> tuple[Any, ...] | None:
    mut = get_mutant(name)
    r, now, thr = sym_receipt("r", 0), z3.Int("now"), z3.Int("threshold")
    differ = z3.Not(
        receipt_eq(mut.expiry.expire(Z3, r, now, thr), SOUND.expiry.expire(Z3, r, now, thr))
    )
    for wf, dom in (
        (True, wf_receipt(r, 2, 1, now)),
        # outside the well-formed domain: priority 0 on a receipt that is not IDLE
        (False, z3.And(z3.Or(r.priority == 0, r.priority == 1), r.timestamp >= -1)),
    ):
        model = _solve(
            z3.And(dom, now >= 0, thr >= 1, differ),
            [thr <= 3, *_nice([r], now)],
        )
        if model is not None:
            rc = decode_receipt(model, r)
            t, th = decode_value(model, now), decode_value(model, thr)
            assert mut.expiry.expire(PY, rc, t, th) != SOUND.expiry.expire(PY, rc, t, th)
            if not wf:
                print(f"    # {name}: only outside the well-formed domain (wf_receipt)")
            return (_text([rc]), t, th)
    return None


def find_merge(name: str) -> tuple[Any, ...] | None:
    mut = get_mutant(name)
    for n in (2, 3):
        pairs = [(None, None)] + [(i, j) for i in range(n) for j in range(n) if i != j]
        for i, j in pairs:
            a, b, now = sym_schedule("a", n), sym_schedule("b", n), z3.Int("now")
            ma, mb = mut.merge.merge(Z3, a, b, i, j, now)
            sa, sb = SOUND.merge.merge(Z3, a, b, i, j, now)
            differ = z3.Not(z3.And(schedule_eq(ma, sa), schedule_eq(mb, sb)))
            dom = z3.And(wf_schedule(a, 2, 1, now), wf_schedule(b, 2, 1, now), now >= 0)
            model = _solve(z3.And(dom, differ), _nice([*a, *b], now))
            if model is None:
                continue
            ca, cb = decode_schedule(model, a), decode_schedule(model, b)
            t = decode_value(model, now)
            assert mut.merge.merge(PY, ca, cb, i, j, t) != SOUND.merge.merge(PY, ca, cb, i, j, t)
            return (_text(ca), _text(cb), i, j, t)
    return None


def find_all() -> None:
    print("DIFFERING: dict[str, tuple[Any, ...]] = {")
    for name in mutant_names():
        found = find_expiry(name) if PART[name] == "expiry" else find_merge(name)
        print(f'    "{name}": {found!r},'.replace("'", '"'))
    print("}  # fmt: skip")


# ------------------------------------------------------------------ kill table


def measure(name: str, budget: float) -> dict[str, Any]:
    t0 = time.perf_counter()
    report = check(get_mutant(name), budget=budget)
    seconds = time.perf_counter() - t0
    table = report.as_table()
    by = killed_by(table)
    first = min((report.verdict(p).seconds for p in by), default=None)
    other = {p: v for p, v in table.items() if v not in ("holds", "violated")}
    return {
        "mutant": name,
        "part": PART[name],
        "killed": bool(by),
        "by": by,
        "methods": {p: report.verdict(p).method for p in by},
        "seconds": round(seconds, 1),
        "fastest_killing_verdict_seconds": None if first is None else round(first, 1),
        "not_holds_nor_violated": other,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--budget", type=float, default=DEFAULT_BUDGET)
    ap.add_argument("--only", nargs="*", default=None)
    ap.add_argument("--json", default=None, help="also write the rows as JSON to FILE")
    ap.add_argument("--find", action="store_true", help="print the pinned differing inputs")
    args = ap.parse_args()
    if args.find:
        find_all()
        return
    names = args.only or mutant_names()
    rows = []
    print(f"{'mutant':<28} {'part':<8} {'killed':<7} {'s':>6}  by")
    for name in names:
        row = measure(name, args.budget)
        rows.append(row)
        extra = f"  (also {row['not_holds_nor_violated']})" if row["not_holds_nor_violated"] else ""
        print(
            f"{name:<28} {row['part']:<8} {'yes' if row['killed'] else 'NO':<7} "
            f"{row['seconds']:>6.1f}  {', '.join(row['by']) or '-'}{extra}",
            flush=True,
        )
    killed = [r for r in rows if r["killed"]]
    print(
        f"\nkill rate: {len(killed)}/{len(rows)} = {100 * len(killed) / len(rows):.0f}%; "
        f"median check time {statistics.median(r['seconds'] for r in rows):.1f} s "
        f"(killed: {statistics.median(r['seconds'] for r in killed) if killed else 0:.1f} s)"
    )
    survivors = [r["mutant"] for r in rows if not r["killed"]]
    print(f"survivors: {', '.join(survivors) or 'none'}")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(rows, fh, indent=1)


if __name__ == "__main__":
    main()
