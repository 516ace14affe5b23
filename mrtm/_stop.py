"""The one line a Ctrl-C ends in, for ``python -m mrtm`` and :mod:`mrtm.cli` alike.

Standard library only: ``python -m mrtm`` uses it when the Ctrl-C lands while mrtm
itself is still being imported.
"""

from __future__ import annotations

import contextlib
import sys
from collections.abc import Sequence

EXIT_INTERRUPTED = 130


def forget_interrupt() -> None:
    """Tell CPython that the Ctrl-C was handled, so that the exit code is ours (130).

    A Ctrl-C that lands while ``exec`` runs a string (``dataclasses`` builds every
    ``__init__`` so, at import) leaves CPython's "unhandled KeyboardInterrupt" flag
    set even when the exception is caught, and the process then dies of SIGINT at
    exit (-2).  The flag is cleared at the start of the next ``exec`` of a string.
    """
    exec("pass")  # noqa: S102  (a constant: nothing read from a file)


def command_name(argv: Sequence[str] | None = None) -> str:
    """``mrtm check`` for ``argv = ["check", "--profile", "sound"]`` (``sys.argv`` if None)."""
    words = [w for w in (sys.argv[1:] if argv is None else argv) if not w.startswith("-")]
    return " ".join(["mrtm", *words[:1]])


def stopped(name: str) -> int:
    """Say that command ``name`` was interrupted; the exit code (130)."""
    forget_interrupt()
    with contextlib.suppress(OSError, ValueError):  # stderr closed: nothing left to tell
        print(f"{name}: interrupted (what finished is kept)", file=sys.stderr)
    return EXIT_INTERRUPTED
