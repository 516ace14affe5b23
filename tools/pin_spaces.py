"""Recompute ``reference_impl/data/spaces.json``: the distinct-state counts of the
standard spaces (:data:`mrtm.reference_impl.statespace.PINNED`) of every built-in
profile, exhausted by the compiled explorer within ``--cap`` states (a space that is
not exhausted within it is left out, and said so).

    python -m mrtm.tools.pin_spaces [--cap 3000000] [--check]

``--check`` compares with the file instead of writing it (exit 1 on a difference).
"""

from __future__ import annotations

import argparse
import json
import sys
from importlib import resources
from pathlib import Path

from mrtm.model.rules import PROFILES
from mrtm.reference_impl.config import STANDARD_DISTANCES
from mrtm.reference_impl.statespace import (
    PINNED,
    explore_space,
    space_key,
    standard_params,
    standard_table,
)

ABOUT = (
    "Distinct protocol states of the standard spaces (1 treasure, 1 charger, no drain, "
    "robot i at distance STANDARD_DISTANCES[i] from the treasure, at most one robot "
    "silent), exhausted by `mrtm space`; written by python -m mrtm.tools.pin_spaces. "
    "tests/test_statespace.py and `mrtm space` fail when a count drifts."
)


def compute(
    cap: int,
    profiles: list[str] | None = None,
    spaces: tuple[tuple[int, int], ...] = PINNED,
) -> tuple[dict[str, dict[str, int]], list[str]]:
    """``(profile -> space key -> states, the spaces left out)``."""
    states: dict[str, dict[str, int]] = {}
    left_out = []
    for profile in profiles or sorted(PROFILES):
        for n, thr in spaces:
            sp = explore_space(
                PROFILES[profile], standard_params(n, thr),
                standard_table(STANDARD_DISTANCES, n), max_states=cap,
            )  # fmt: skip
            if sp.exhausted:
                states.setdefault(profile, {})[space_key(n, thr)] = sp.states
            else:
                left_out.append(f"{profile} {space_key(n, thr)}: > {cap:,} states")
            print(f"{profile:<14} {space_key(n, thr):<8} {sp.states:>9,} "
                  f"{'exhausted' if sp.exhausted else 'NOT exhausted'} {sp.seconds:6.1f} s",
                  file=sys.stderr, flush=True)  # fmt: skip
    return states, left_out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m mrtm.tools.pin_spaces")
    ap.add_argument("--cap", type=int, default=3_000_000)
    ap.add_argument("--check", action="store_true")
    ap.add_argument("--out", type=Path, help="write here instead of the packaged file")
    ap.add_argument("--profiles", help="comma-separated (default: every built-in); --check only")
    ap.add_argument("--robots", type=int, help="only the spaces of this many robots; --check only")
    args = ap.parse_args(argv)
    if (args.profiles or args.robots) and not args.check:
        ap.error("--profiles and --robots only narrow --check (the file holds every profile)")
    spaces = tuple(s for s in PINNED if args.robots in (None, s[0]))
    profiles = args.profiles.split(",") if args.profiles else None
    states, left_out = compute(args.cap, profiles, spaces)
    packaged = resources.files("mrtm.reference_impl").joinpath("data/spaces.json")
    target = args.out or Path(str(packaged))
    if args.check:
        pinned = json.loads(target.read_text())["states"]
        wanted = {p: {k: v for k, v in pinned.get(p, {}).items()
                      if any(k == space_key(n, t) for n, t in spaces)}
                  for p in (profiles or sorted(PROFILES))}  # fmt: skip
        wanted = {p: v for p, v in wanted.items() if v}
        if wanted != states:
            print(f"drift: pinned {wanted}, explored {states}", file=sys.stderr)
            return 1
        return 0
    doc = {"about": ABOUT, "cap": args.cap, "left_out": left_out, "states": states}
    target.write_text(json.dumps(doc, indent=1, sort_keys=True) + "\n")
    print(f"wrote {target}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
