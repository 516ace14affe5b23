"""How long the command line takes before any work: ``--help``, a usage error, and
the import of each layer a command loads when it runs.

The parsers import no checker, simulator or trace format (they load when a command
runs), so a usage error costs Python's start-up and mrtm's light modules only.
Prints the median wall time of --repeat fresh processes for each; the imports are
listed so that a heavy import creeping back into the parsers shows at once.

    python benchmarks/bench_startup.py [--repeat 7]
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import time

CASES = [
    ("mrtm --help", [sys.executable, "-m", "mrtm", "--help"]),
    ("mrtm simulate --robots 0 (usage error)", [sys.executable, "-m", "mrtm", "simulate",
                                                "--robots", "0"]),  # fmt: skip
    ("python -c pass (the floor)", [sys.executable, "-c", "pass"]),
    ("import mrtm.cli; build_parser()", [sys.executable, "-c",
                                         "import mrtm.cli; mrtm.cli.build_parser()"]),  # fmt: skip
    ("import mrtm.properties.check", [sys.executable, "-c", "import mrtm.properties.check"]),
    ("import mrtm.reference_impl.fast", [sys.executable, "-c", "import mrtm.reference_impl.fast"]),
    ("import mrtm.traces.format", [sys.executable, "-c", "import mrtm.traces.format"]),
]


def wall(cmd: list[str]) -> float:
    t = time.perf_counter()
    subprocess.run(cmd, capture_output=True, check=False)
    return time.perf_counter() - t


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=7)
    args = ap.parse_args()
    print(f"{'what':<44} {'median s':>9} {'min s':>7}")
    for label, cmd in CASES:
        wall(cmd)  # warm the file cache
        times = [wall(cmd) for _ in range(args.repeat)]
        print(f"{label:<44} {statistics.median(times):>9.2f} {min(times):>7.2f}")


if __name__ == "__main__":
    main()
