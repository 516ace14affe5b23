"""What every command shares at its edges: argument types, output checks, strict JSON.

A command checks each output it will write *before* it starts the work (a folder
that cannot be created, a file under a regular file, a read-only file system, an
existing folder where a file is wanted), so a long run never ends in a traceback
with nothing kept.  JSON is written strictly: no ``NaN`` or ``Infinity`` (they
become ``null``), and ``-`` means standard output.  Errors are
:class:`~mrtm.model.errors.ConfigError` with one line naming the input.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

from .errors import ConfigError

#: The exit codes of a command that produces a result (in every such ``--help``).
EXIT_CODES = (
    "Exit 0: done, 2: usage error (bad flag or file, unwritable output, a rule that fails to "
    "import), 130: interrupted (what finished is kept), 70: internal error (a bug)."
)

#: The standard-output stand-in for a file argument.
STDOUT = "-"

#: Upper bounds the engine and memory can hold, for numbers read from the command line.
MAX_ITERATIONS = 100_000_000
MAX_TRIALS = 1_000_000
MAX_COUNT = 2**62  # thresholds and seeds live in 64-bit integers in the engine


def _probe_dir(d: Path, what: str) -> None:
    try:
        fd, name = tempfile.mkstemp(prefix=".mrtm-probe-", dir=d)
        os.close(fd)
        os.unlink(name)
    except OSError as exc:
        raise ConfigError(f"{what} {d}: cannot write there ({exc.strerror})") from None


def _make_dir(d: Path, what: str) -> None:
    for parent in (d, *d.parents):
        if parent.exists() and not parent.is_dir():
            raise ConfigError(f"{what} {d}: {parent} is a file, not a folder")
    try:
        d.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError(f"{what} {d}: cannot create the folder ({exc.strerror})") from None


def output_dir(path: str | Path, what: str = "output folder") -> Path:
    """A folder the command will write into: created now, and proven writable.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> output_dir(d / "a" / "b").is_dir()
    True
    >>> (d / "f").write_text("x") and None
    >>> output_dir(d / "f" / "sub")
    Traceback (most recent call last):
    ...
    mrtm.model.errors.ConfigError: output folder .../f/sub: .../f is a file, not a folder
    """
    d = Path(path)
    _make_dir(d, what)
    _probe_dir(d, what)
    return d


def output_file(path: str | Path | None, what: str = "output file") -> Path | None:
    """A file the command will write: its folder exists (or is created) and is writable,
    and it is not a folder.  ``None`` and ``-`` (standard output) pass through as None.
    """
    if path is None or str(path) == STDOUT:
        return None
    p = Path(path)
    if str(path) == "" or p.name == "":
        raise ConfigError(f"{what}: an empty file name")
    if p.is_dir():
        raise ConfigError(f"{what} {p}: is a folder; give a file name")
    _make_dir(p.parent if str(p.parent) else Path("."), what)
    if p.exists() and not os.access(p, os.W_OK):
        raise ConfigError(f"{what} {p}: not writable")
    _probe_dir(p.parent if str(p.parent) else Path("."), what)
    return p


def strict(value: Any) -> Any:
    """``value`` with every non-finite float replaced by None (JSON has no NaN)."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: strict(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [strict(v) for v in value]
    return value


def dumps(doc: Any, indent: int | None = 1) -> str:
    """Strict JSON text (``null`` for NaN and infinities), newline-terminated."""
    return json.dumps(strict(doc), indent=indent, allow_nan=False, default=str) + "\n"


def write_json(path: str | Path, doc: Any) -> str:
    """Write ``doc`` as strict JSON to ``path`` (``-``: standard output); returns where."""
    text = dumps(doc)
    if str(path) == STDOUT:
        sys.stdout.write(text)
        sys.stdout.flush()
        return "standard output"
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_text(text)
    return str(p)


#: The wall-clock cap of a check, in seconds: generous, since it may only leave
#: verdicts undecided (the verdicts rest on count budgets).  Here, not in
#: mrtm.properties.check, because the parsers show it and must not import a checker.
DEFAULT_BUDGET = 300.0


# ------------------------------------------------------------ argument types


def _integer(text: str, lo: int, hi: int) -> int:
    try:
        value = int(text, 10)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
    if not lo <= value <= hi:
        raise argparse.ArgumentTypeError(f"must be in {lo}..{hi:,}, got {text}")
    return value


def int_in(lo: int, hi: int) -> Callable[[str], int]:
    """An argparse type: an integer in ``lo..hi``."""

    def parse(text: str) -> int:
        return _integer(text, lo, hi)

    parse.__name__ = f"integer {lo}..{hi}"
    return parse


def positive_int(text: str) -> int:
    """An argparse type: an integer of at least 1 (and at most 2**62)."""
    return _integer(text, 1, MAX_COUNT)


def iterations(text: str) -> int:
    """An argparse type: an iteration count the engine can hold (1..10**8)."""
    return _integer(text, 1, MAX_ITERATIONS)


def trials(text: str) -> int:
    """An argparse type: a trial count (1..10**6)."""
    return _integer(text, 1, MAX_TRIALS)


def positive_float(text: str) -> float:
    """An argparse type: a finite number above 0 (``nan`` and ``inf`` are refused)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(value) or value <= 0:
        raise argparse.ArgumentTypeError(f"must be a finite number above 0, got {text}")
    return value


def nonneg_float(text: str) -> float:
    """An argparse type: a finite number of at least 0."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(value) or value < 0:
        raise argparse.ArgumentTypeError(f"must be a finite number of at least 0, got {text}")
    return value
