"""Ctrl-C for the command line: the guard installed first, and the one line it ends in.

Standard library only, and imported before anything else of mrtm: the commands
load numba, z3 and networkx for seconds on a slow machine, and a Ctrl-C that lands
in a finalizer while they load (llvmlite and z3 run many) is "ignored" by CPython
and lost, so the command would go on as if nothing was pressed.  :func:`launch` is
the ``mrtm`` script; ``python -m mrtm`` calls it too.
"""

from __future__ import annotations

import _thread
import contextlib
import signal
import sys

# typing and threading cost 15 ms of start-up, in which a Ctrl-C would be a traceback
TYPE_CHECKING = False
if TYPE_CHECKING:
    from collections.abc import Sequence
    from types import FrameType

EXIT_INTERRUPTED = 130
#: What an interrupted command's last line ends with, after its name.
STOPPED = ": interrupted (what finished is kept)"

_INTERRUPTED: list[bool] = [False]
#: A Ctrl-C held back while an import runs (:func:`_on_ctrl_c`), not raised yet; and
#: whether a thread is about to raise it again.
_PENDING: list[bool] = [False]
_RETRYING: list[bool] = [False]


def launch() -> int:
    """The ``mrtm`` command: guard first, then load the commands and run one."""
    guard_interrupts()
    try:
        from mrtm.cli import main

        code = main()
    except KeyboardInterrupt:  # Ctrl-C while Python loads mrtm (or one held back in
        # that import, raised just after it): a clean stop
        _PENDING[0] = False
        return stopped(command_name())
    if _PENDING[0]:  # pressed in an import, and the command ended before it was raised
        _PENDING[0] = False  # (the retry, seeing it gone, raises nothing at exit)
        return stopped(command_name())
    return code


def guard_interrupts() -> None:
    """Make Ctrl-C reliable, and its aftermath quiet.

    A Ctrl-C that lands while a finalizer (``__del__``) is executing is reported as
    "ignored" there and lost: it is raised again in the main thread.  After an
    interrupt (the moment Ctrl-C is pressed, or :func:`quiet_finalizers`), a
    finalizer of an object built half-way when it landed fails with a traceback the
    user did not cause (z3's, while the interrupt unwinds); those are dropped.
    Everything else reaches stderr as usual.
    """
    if signal.getsignal(signal.SIGINT) is signal.default_int_handler:
        with contextlib.suppress(ValueError):  # not the main thread: not ours to set
            signal.signal(signal.SIGINT, _on_ctrl_c)

    def hook(unraisable: sys.UnraisableHookArgs) -> None:
        if is_interrupt(unraisable.exc_value, unraisable.exc_type):
            # from another thread, a moment later: raised while this hook still runs,
            # the interrupt would be "ignored" once more
            import threading

            later = threading.Timer(0.05, _thread.interrupt_main)
            later.daemon = True
            later.start()
            return
        if _INTERRUPTED[0] and getattr(unraisable.object, "__name__", "") == "__del__":
            return
        sys.__unraisablehook__(unraisable)

    sys.unraisablehook = hook


def _on_ctrl_c(signum: int, frame: FrameType | None) -> None:
    _INTERRUPTED[0] = True  # before the unwinding collects what it interrupted
    if _importing(frame):
        # An extension module's initialisation can clear an error raised beneath it
        # (CPython's _elementtree, importing pyexpat while networkx loads, does), and
        # the Ctrl-C was lost: the command ran on to the end.  Raised again once the
        # import is over, from the interpreter's own signal machinery.
        _PENDING[0] = True
        if not _RETRYING[0]:
            _RETRYING[0] = True
            _thread.start_new_thread(_interrupt_soon, ())
        return
    _PENDING[0] = False
    raise KeyboardInterrupt


def _importing(frame: FrameType | None) -> bool:
    """Does ``frame`` run inside an import (a frame of importlib below it)?"""
    while frame is not None:
        if frame.f_code.co_filename.startswith("<frozen importlib"):
            return True
        frame = frame.f_back
    return False


def _interrupt_soon() -> None:
    import time

    time.sleep(0.02)
    _RETRYING[0] = False  # the handler, called again, holds it back again if need be
    if _PENDING[0]:  # not raised meanwhile (by a second Ctrl-C, or launch's stop)
        _thread.interrupt_main()


def is_interrupt(exc: BaseException | None, kind: type[BaseException] | None = None) -> bool:
    """A Ctrl-C, also one a library turned into another error: ctypes (z3's bindings)
    reports one that lands while it converts an argument as ``ArgumentError:
    argument 1: KeyboardInterrupt`` (in z3's finalizers too, where nothing else would
    notice it)."""
    what: type = type(exc) if kind is None else kind
    if issubclass(what, KeyboardInterrupt):
        return True
    # by name: importing ctypes here would lengthen the start-up this module guards
    wrapped = (what.__module__, what.__qualname__) == ("ctypes", "ArgumentError")
    return wrapped and "KeyboardInterrupt" in str(exc)


def quiet_finalizers() -> None:
    """Record that the command was interrupted: finalizer errors at teardown are
    dropped from here on (:func:`guard_interrupts`)."""
    _INTERRUPTED[0] = True
    guard_interrupts()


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
        print(name + STOPPED, file=sys.stderr)
    return EXIT_INTERRUPTED
