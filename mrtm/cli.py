"""The ``mrtm`` command line: argument parsing and error reporting only.

Each subpackage owns its subcommands in a ``commands`` module with a
``register(subparsers)`` function; this file only wires them together and turns
user errors into one clear line and a non-zero exit.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import os
import sys
from collections.abc import Sequence

from mrtm import __version__
from mrtm._stop import EXIT_INTERRUPTED as EXIT_INTERRUPTED  # (130: one of the exit codes below)
from mrtm._stop import command_name, guard_interrupts, is_interrupt, quiet_finalizers, stopped
from mrtm.model.errors import MrtmError

#: Modules that contribute subcommands, in the order ``--help`` lists them.
COMMAND_MODULES = (
    "mrtm.properties.commands",
    "mrtm.reference_impl.commands",
    "mrtm.reference_impl.sweep_cli",
    "mrtm.traces.commands",
    "mrtm.tools.commands",
)

EXIT_USAGE = 2


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, not argparse's usage dump
        self.exit(EXIT_USAGE, f"mrtm: error: {message} (see '{self.prog} --help')\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="mrtm",
        description="Executable model, checkers and simulator of message-expiration-based "
        "multi-robot task management (Gui, Latif, Parasuraman, SWARM 2022).",
    )
    parser.add_argument("--version", action="version", version=f"mrtm {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for name in COMMAND_MODULES:
        try:
            module = importlib.import_module(name)
        except ModuleNotFoundError as exc:
            if exc.name != name:
                raise
            continue  # a subpackage without commands yet
        module.register(sub)
    return parser


#: Exit codes, for every command: 0 ok, 1 a result differs from what was expected
#: (a drifted verdict, a violation that did not reproduce), 2 a usage error (bad flag,
#: bad file, unwritable output, a rule that fails to import), 130 interrupted (Ctrl-C;
#: what finished is kept), 70 an internal error (a bug in mrtm: please report it), 141
#: standard output closed by its reader (``| head``; nothing is printed).
EXIT_INTERNAL = 70
#: Standard output closed by its reader (as a shell reports a process killed by SIGPIPE).
EXIT_BROKEN_PIPE = 141


def main(argv: Sequence[str] | None = None, parser: argparse.ArgumentParser | None = None) -> int:
    """Run one ``mrtm`` command; returns its exit code.  ``parser``: one made by
    :func:`build_parser` to reuse (a program that runs many commands in one process
    saves the ~10 ms of building it each time); parsing never changes it."""
    guard_interrupts()
    try:  # a Ctrl-C while the commands load (seconds on a slow machine) is a stop too
        parser = parser or build_parser()
        args = parser.parse_args(argv)
    except SystemExit as exc:  # --help, --version and usage errors
        return int(exc.code or 0) if not isinstance(exc.code, str) else EXIT_USAGE
    except KeyboardInterrupt:
        return interrupted(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return EXIT_USAGE
    name = f"mrtm {args.command}"
    try:
        return int(args.func(args) or 0)
    except MrtmError as exc:
        _say(f"{name}: error: {exc}")
        return getattr(exc, "exit_code", EXIT_USAGE)
    except KeyboardInterrupt:
        return _stopped(name)
    except BrokenPipeError:  # `mrtm ... | head`: the reader has what it wanted
        _quiet_stdout()
        return EXIT_BROKEN_PIPE
    except OSError as exc:  # a file or folder the user named: unreadable, unwritable, full
        where = f": {exc.filename}" if exc.filename else ""
        _say(f"{name}: error: {exc.strerror or exc}{where}")
        return EXIT_USAGE
    except UnicodeDecodeError as exc:
        _say(f"{name}: error: an input file is not UTF-8 text ({exc.reason} at byte {exc.start})")
        return EXIT_USAGE
    except (RecursionError, MemoryError) as exc:
        _say(f"{name}: error: the input is too large or too deeply nested ({type(exc).__name__})")
        return EXIT_USAGE
    except Exception as exc:  # a bug, not the user's fault: one line, the traceback on request
        if is_interrupt(exc):
            return _stopped(name)
        if os.environ.get("MRTM_DEBUG"):
            raise
        where = _user_frame(exc)
        if where is not None:  # raised in the user's own rule module
            _say(
                f"{name}: error: your rule raised {type(exc).__name__}: {exc} (at {where}; "
                "MRTM_DEBUG=1 shows the traceback)"
            )
            return EXIT_USAGE
        _say(
            f"{name}: internal error: {type(exc).__name__}: {exc} "
            "(a bug in mrtm; MRTM_DEBUG=1 shows the traceback)"
        )
        return EXIT_INTERNAL


def _quiet_stdout() -> None:
    """Point standard output at /dev/null, so that the interpreter's final flush of
    what is left in its buffer does not raise again on the closed pipe."""
    with contextlib.suppress(OSError, ValueError):
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())


def interrupted(argv: Sequence[str] | None = None) -> int:
    """Say that the command named in ``argv`` was stopped before it began; 130."""
    return _stopped(command_name(argv))


def _stopped(name: str) -> int:
    quiet_finalizers()
    return stopped(name)


def _user_frame(exc: BaseException) -> str | None:
    """``file:line`` of the innermost frame of ``exc`` in a user's rule module (one
    ``--rule`` imported), if the exception came from there."""
    from mrtm.model.resolve import USER_FILES

    found = None
    tb = exc.__traceback__
    while tb is not None:
        path = tb.tb_frame.f_code.co_filename
        if os.path.abspath(path) in USER_FILES:
            found = f"{path}:{tb.tb_lineno}"
        tb = tb.tb_next
    return found


def _say(line: str) -> None:
    with contextlib.suppress(OSError, ValueError):  # stderr closed: nothing left to tell
        print(line, file=sys.stderr)


if __name__ == "__main__":
    raise SystemExit(main())
