"""The exception tree of mrtm.

Small and semantic, as in networkx: catch :class:`MrtmError` for anything the
toolkit raises on purpose, or one of its children for a specific cause.  Every
message is one line that names the likely cause and, where there is one, the fix.
"""

from __future__ import annotations

from collections.abc import Iterable


class MrtmError(Exception):
    """Base class of every error mrtm raises on purpose."""


class ConfigError(MrtmError, ValueError):
    """A parameter or configuration is out of its domain (negative range, N=0, ...)."""


class UnknownNameError(MrtmError, KeyError):
    """A rule, profile or property name is not registered.

    The message lists ``available=[...]`` so the user can correct the spelling.
    """

    def __init__(self, kind: str, name: str, available: Iterable[str]) -> None:
        self.kind = kind
        self.name = name
        self.available = sorted(available)
        super().__init__(f"unknown {kind} {name!r}; available={self.available}")

    def __str__(self) -> str:  # KeyError would quote the whole message otherwise
        return str(self.args[0])


class InvalidScheduleError(MrtmError, ValueError):
    """A schedule breaks its invariant (one receipt per robot, indexed by robot id)."""


class RuleError(MrtmError, TypeError):
    """A user's rule returned something of the wrong shape (a merge must return two
    schedules, an expiry a receipt): the rule's fault, not mrtm's."""


class ActionNotEnabled(MrtmError):
    """``step`` was given an action whose precondition does not hold in the state.

    A checker never does this; a hand-written or edited trace may.  The message says
    which precondition failed.
    """
