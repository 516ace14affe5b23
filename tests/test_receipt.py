import pytest

from mrtm.model import (
    COLLECTION,
    NO_PLACE,
    InvalidScheduleError,
    Receipt,
    Schedule,
    TaskType,
    charger,
    idle_receipt,
    initial_schedule,
    movement_target,
    place_name,
    treasure,
)


def test_seven_task_types_numbered_as_authors():
    assert [t.name for t in TaskType] == [
        "IDLE",
        "GO_TO_PICK",
        "GO_TO_COLLECTION",
        "GO_TO_RECHARGE",
        "RECHARGING",
        "WAIT_FOR_RECHARGING",
        "DEAD",
    ]
    assert [int(t) for t in TaskType] == list(range(7))


def test_receipt_is_immutable_and_hashable():
    r = Receipt(TaskType.GO_TO_PICK, treasure(1), 0, treasure(1), 5, 1, 0.25)
    with pytest.raises(AttributeError):
        r.timestamp = 6  # type: ignore[misc]
    assert {r: 1}[Receipt(TaskType.GO_TO_PICK, 1, 0, 1, 5, 1, 0.25)] == 1
    assert r != Receipt(TaskType.GO_TO_PICK, 1, 0, 1, 6, 1, 0.25)


def test_initial_schedule_is_authors():
    s = initial_schedule(4)
    assert len(s) == 4
    for k, r in enumerate(s):
        assert r == Receipt(TaskType.IDLE, NO_PLACE, k, NO_PLACE, -1, 1, 0.0)


def test_schedule_rejects_misindexed_receipt():
    with pytest.raises(InvalidScheduleError, match="index 1 is about robot 0"):
        Schedule((idle_receipt(0), idle_receipt(0)))
    with pytest.raises(InvalidScheduleError):
        Schedule(())


def test_schedule_replace_keeps_invariant():
    s = initial_schedule(2)
    with pytest.raises(InvalidScheduleError):
        s.replace(0, idle_receipt(1))
    s2 = s.replace(1, idle_receipt(1, timestamp=3))
    assert s2[1].timestamp == 3 and s[1].timestamp == -1


def test_place_codes():
    assert place_name(treasure(4)) == "T4"
    assert place_name(charger(0)) == "C0"
    assert place_name(COLLECTION) == "D"


def test_movement_target_only_while_travelling():
    assert movement_target(Receipt(TaskType.GO_TO_PICK, 2, 0, 2, 0, 1, 0.0)) == 2
    assert (
        movement_target(Receipt(TaskType.GO_TO_COLLECTION, COLLECTION, 0, 2, 0, 1, 0.0))
        == COLLECTION
    )
    assert movement_target(
        Receipt(TaskType.GO_TO_RECHARGE, charger(1), 0, charger(1), 0, 1, 0.0)
    ) == charger(1)
    for t in (TaskType.IDLE, TaskType.RECHARGING, TaskType.WAIT_FOR_RECHARGING, TaskType.DEAD):
        assert movement_target(Receipt(t, charger(1), 0, charger(1), 0, 1, 0.0)) == NO_PLACE


def test_a_learners_slips_get_a_clear_message() -> None:
    """Issue 13: Schedule.replace with a robot that is not there, and merging schedules
    of different sizes, said "list assignment index out of range" and "zip() argument 2
    is longer than argument 1"."""
    import numpy as np
    import pytest

    from mrtm.model import MERGE_RULES, PY, InvalidScheduleError, initial_schedule

    s = initial_schedule(2)
    for bad in (2, -1, True, "0"):
        with pytest.raises(InvalidScheduleError, match=r"not in this schedule of 2 robots \(0\.\.1\)"):
            s.replace(bad, s[0])  # type: ignore[arg-type]
    assert s.replace(np.int64(1), s[1]) == s  # numpy's integers are robots too
    with pytest.raises(InvalidScheduleError, match="a schedule of 2 robots with one of 3"):
        MERGE_RULES["sound"].combine(PY, s, initial_schedule(3), 0)
