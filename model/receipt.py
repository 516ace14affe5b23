"""Task receipts and task schedules: the data the robots exchange.

A *receipt* is what one robot believes about one robot (possibly itself): the
paper's seven fields.  A *schedule* is one robot's whole belief: exactly one
receipt per robot, the receipt at index ``k`` being about robot ``k``.

Places are small integers so that the same rule code can run on Python values
and on z3 integer terms (see :mod:`mrtm.model.ops`): treasure ``k`` is ``k``,
charger ``k`` is ``100 + k``, the collection point is ``200``, and "no place"
(the authors' ``NULL``) is ``-1``.
"""

from __future__ import annotations

import operator
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from enum import IntEnum
from typing import Any

from .errors import InvalidScheduleError
from .ops import PY, Ops


class TaskType(IntEnum):
    """The seven task types, numbered as in the authors' code."""

    IDLE = 0
    GO_TO_PICK = 1
    GO_TO_COLLECTION = 2
    GO_TO_RECHARGE = 3
    RECHARGING = 4
    WAIT_FOR_RECHARGING = 5
    DEAD = 6


#: Task types during which a robot drives toward its task location.
TRAVEL_TASKS: tuple[TaskType, ...] = (
    TaskType.GO_TO_PICK,
    TaskType.GO_TO_COLLECTION,
    TaskType.GO_TO_RECHARGE,
)
#: Task types that occupy (or queue for) a charger, for the charger choice.
CHARGER_TASKS: tuple[TaskType, ...] = (
    TaskType.GO_TO_RECHARGE,
    TaskType.RECHARGING,
    TaskType.WAIT_FOR_RECHARGING,
)

NO_PLACE = -1
CHARGER_BASE = 100
COLLECTION = 200
NO_TIME = -1


def treasure(k: int) -> int:
    """Place code of treasure ``k``.

    >>> treasure(3)
    3
    """
    return k


def charger(k: int) -> int:
    """Place code of charger ``k``.

    >>> charger(1)
    101
    """
    return CHARGER_BASE + k


def place_name(place: int) -> str:
    """Short human name of a place code.

    >>> [place_name(p) for p in (-1, 0, 101, 200)]
    ['-', 'T0', 'C1', 'D']
    """
    if place == NO_PLACE:
        return "-"
    if place == COLLECTION:
        return "D"
    if place >= CHARGER_BASE:
        return f"C{place - CHARGER_BASE}"
    return f"T{place}"


@dataclass(frozen=True, slots=True)
class Receipt:
    """One robot's record of one robot's task (the paper's task receipt).

    Parameters
    ----------
    task : TaskType
        Task type.
    location : int
        Place code of the current task (``NO_PLACE`` when there is none).
    robot_id : int
        The robot this receipt is about (its *owner*).
    prev_location : int
        Place code of the previous task; while picking and carrying, the treasure.
    timestamp : int
        Clock value when the owner last wrote it (``-1``: never).
    priority : int
        1: written by the owner; 0: written by an observer when the receipt expired.
    distance : float
        The owner's last reported distance to its movement target.

    Notes
    -----
    The dataclass does not check field types: the z3 encodings build receipts whose
    fields are z3 terms and run the very same rule code on them.

    Examples
    --------
    >>> r = idle_receipt(2)
    >>> (r.task.name, r.robot_id, r.timestamp, r.priority)
    ('IDLE', 2, -1, 1)
    >>> r == idle_receipt(2) and hash(r) == hash(idle_receipt(2))
    True
    """

    task: TaskType
    location: int
    robot_id: int
    prev_location: int
    timestamp: int
    priority: int
    distance: float

    def short(self) -> str:
        """Compact text, e.g. ``PICK T0 @5 p1 d0.31``."""
        names = {
            TaskType.IDLE: "IDLE",
            TaskType.GO_TO_PICK: "PICK",
            TaskType.GO_TO_COLLECTION: "COLL",
            TaskType.GO_TO_RECHARGE: "GOCH",
            TaskType.RECHARGING: "CHRG",
            TaskType.WAIT_FOR_RECHARGING: "WAIT",
            TaskType.DEAD: "DEAD",
        }
        where = place_name(self.location)
        return f"{names[TaskType(self.task)]} {where} @{self.timestamp} p{self.priority} d{self.distance:.3g}"


def idle_receipt(
    robot_id: int, timestamp: Any = NO_TIME, priority: Any = 1, distance: Any = 0.0
) -> Receipt:
    """An IDLE receipt with no places: the initial receipt and the loser's receipt."""
    return Receipt(TaskType.IDLE, NO_PLACE, robot_id, NO_PLACE, timestamp, priority, distance)


def cached_hash(obj: Any, values: tuple[Any, ...]) -> int:
    """The hash of ``values`` (an immutable object's fields), computed once and kept in
    ``obj._hash`` (0: not yet).  The searches hash states, robot states and schedules
    many times, as part of every state they look up."""
    h: int = obj._hash
    if h == 0:
        h = hash(values) or 1
        object.__setattr__(obj, "_hash", h)
    return h


@dataclass(frozen=True, slots=True)
class Schedule:
    """A task schedule: exactly one receipt per robot, indexed by robot id.

    Raises
    ------
    InvalidScheduleError
        If it is empty or the receipt at index ``k`` is about a robot other than ``k``.

    Examples
    --------
    >>> s = initial_schedule(3)
    >>> len(s), s[1].robot_id
    (3, 1)
    >>> Schedule((idle_receipt(1),))
    Traceback (most recent call last):
    ...
    mrtm.model.errors.InvalidScheduleError: receipt at index 0 is about robot 1; a schedule holds robot k's receipt at index k
    """

    receipts: tuple[Receipt, ...]
    _hash: int = field(default=0, init=False, repr=False, compare=False)  # cached_hash's

    def __hash__(self) -> int:
        return cached_hash(self, (self.receipts,))

    def __post_init__(self) -> None:
        if not self.receipts:
            raise InvalidScheduleError("a schedule needs at least one receipt")
        for k, r in enumerate(self.receipts):
            if r.robot_id != k:
                raise InvalidScheduleError(
                    f"receipt at index {k} is about robot {r.robot_id}; "
                    "a schedule holds robot k's receipt at index k"
                )

    def __len__(self) -> int:
        return len(self.receipts)

    def __getitem__(self, k: int) -> Receipt:
        return self.receipts[k]

    def __iter__(self) -> Iterator[Receipt]:
        return iter(self.receipts)

    def replace(self, k: int, receipt: Receipt) -> Schedule:
        """A copy with robot ``k``'s receipt replaced.

        Raises
        ------
        InvalidScheduleError
            If ``k`` is not a robot of this schedule (``0 .. len - 1``; a negative
            index is refused too: it would silently mean the last robots).

        Examples
        --------
        >>> initial_schedule(2).replace(2, idle_receipt(2))
        Traceback (most recent call last):
        ...
        mrtm.model.errors.InvalidScheduleError: robot 2 is not in this schedule of 2 robots (0..1)
        """
        n = len(self.receipts)
        try:
            ok = not isinstance(k, bool) and 0 <= operator.index(k) < n
        except TypeError:  # not an integer (numpy's integers are)
            ok = False
        if not ok:
            raise InvalidScheduleError(
                f"robot {k!r} is not in this schedule of {n} robots (0..{n - 1})"
            )
        rs = list(self.receipts)
        rs[k] = receipt
        return Schedule(tuple(rs))

    @staticmethod
    def of(receipts: Sequence[Receipt]) -> Schedule:
        """Build from any sequence (validated)."""
        return Schedule(tuple(receipts))


def initial_schedule(n: int) -> Schedule:
    """The authors' initial schedule: every receipt IDLE, no places, timestamp -1, priority 1."""
    return Schedule(tuple(idle_receipt(k) for k in range(n)))


def target_place(ops: Ops, receipt: Receipt) -> Any:
    """Where the owner of ``receipt`` drives this iteration: its task location while it
    travels, ``NO_PLACE`` (stand still) otherwise (written against ``ops``)."""
    travelling = ops.or_(*(receipt.task == t for t in TRAVEL_TASKS))
    return ops.ite(travelling, receipt.location, NO_PLACE)


def movement_target(receipt: Receipt) -> int:
    """:func:`target_place` on Python values."""
    return int(target_place(PY, receipt))
