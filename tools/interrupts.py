"""Ctrl-C at a chosen moment: a SIGINT raised at the K-th Python call of ``mrtm``.

A Ctrl-C sent after ``t`` seconds lands where the machine's speed puts it: a test
that sends one samples few moments, and different ones on every machine.  Counted
in Python function calls, the moment is the same everywhere (as the checkers'
budgets are counts).  The SIGINT is a real signal, delivered at the next bytecode
boundary as a Ctrl-C is; the counting trace function is removed when it fires.
Below ~600 calls it lands in Python's own ``runpy``, before any mrtm code.  Used by
``tests/test_cli_robust.py`` and ``benchmarks/bench_ctrl_c.py``.  A development
tool: it runs ``sys.executable``, nothing read from a file.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import tempfile
from collections.abc import Sequence
from pathlib import Path

from mrtm._stop import STOPPED

#: Raises SIGINT at call number $FI_K (and marks $FI_MARK), then runs ``python -m mrtm``.
WRAPPER = """\
import os, runpy, signal, sys
K = int(os.environ["FI_K"])
calls = [0]
def trace(frame, event, arg):
    if event == "call":
        calls[0] += 1
        if calls[0] == K:
            sys.settrace(None)
            open(os.environ["FI_MARK"], "w").close()
            signal.raise_signal(signal.SIGINT)
    return None
sys.argv = ["mrtm", *sys.argv[1:]]
sys.settrace(trace)
runpy.run_module("mrtm", run_name="__main__", alter_sys=True)
"""


def as_at_a_terminal() -> None:
    """A ``preexec_fn``: the child gets the terminal's default SIGINT."""
    # started in the background, the children would inherit an ignored SIGINT
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def interrupt_at(k: int, command: Sequence[str], timeout: float = 60) -> tuple[str, str, str]:
    """Run ``mrtm *command`` with a SIGINT at Python call ``k``.

    Returns ``(exit code, how, stderr)``; ``how`` is ``ok`` (exit 130, mrtm's line
    last, no traceback, no "Exception ignored"), ``LOST`` (the command went on),
    ``CRASH``, ``NO LINE``, ``NOISY``, or ``ended first`` (the run made fewer than
    ``k`` calls: nothing was tested).
    """
    with tempfile.TemporaryDirectory(prefix="mrtm-interrupt-") as tmp:
        wrapper, mark = Path(tmp) / "inject.py", Path(tmp) / "raised"
        wrapper.write_text(WRAPPER)
        # a fixed hash seed: set orders, and so call counts, repeat from run to run
        env = dict(os.environ, FI_K=str(k), FI_MARK=str(mark), PYTHONHASHSEED="0")
        try:
            r = subprocess.run(
                [sys.executable, str(wrapper), *command],
                env=env,
                capture_output=True,
                text=True,
                timeout=timeout,
                preexec_fn=as_at_a_terminal,
            )
        except subprocess.TimeoutExpired:
            return f"still running after {timeout:g} s", "LOST", ""
        raised = mark.exists()
    err = r.stderr
    lines = err.strip().splitlines()
    if not raised:
        return str(r.returncode), "ended first", err
    if r.returncode != 130:
        return str(r.returncode), "LOST" if r.returncode in (0, 1) else "CRASH", err
    if not lines or not lines[-1].endswith(STOPPED):
        return "130", "NO LINE", err
    if "Traceback" in err or "Exception ignored" in err:
        return "130", "NOISY", err
    return "130", "ok", err
