"""The dict decoders of mrtm.model.serial name the first bad field (the trace loader's base)."""

from __future__ import annotations

import pytest

from mrtm.model import (
    DecodeError,
    Model,
    Params,
    action_from_dict,
    get_profile,
    receipt_from_dict,
    receipt_to_dict,
    state_from_dict,
    state_to_dict,
)


def _state() -> dict:
    return state_to_dict(Model(Params(n_robots=2, n_treasures=1), get_profile("sound")).init_state())


def _receipt() -> dict:
    return receipt_to_dict(_state_obj().robots[0].schedule[0])


def _state_obj():  # type: ignore[no-untyped-def]
    return Model(Params(n_robots=2, n_treasures=1), get_profile("sound")).init_state()


@pytest.mark.parametrize(
    "change, where",
    [
        (lambda r: r.pop("location"), "receipt.location: missing"),
        (lambda r: r.update(task="FLY"), "unknown task type 'FLY'"),
        (lambda r: r.update(timestamp=True), "receipt.timestamp: expected int, got bool"),
        (lambda r: r.update(distance="far"), "expected int or float, got str"),
    ],
)
def test_bad_receipts(change, where) -> None:
    r = _receipt()
    change(r)
    with pytest.raises(DecodeError, match=where):
        receipt_from_dict(r)
    with pytest.raises(DecodeError, match="expected an object, got list"):
        receipt_from_dict([])


@pytest.mark.parametrize(
    "change, where",
    [
        (lambda s: s.update(robots=[]), "needs at least one robot"),
        (lambda s: s["robots"][0]["schedule"].pop(), "has 1 receipts for 2 robots"),
        (lambda s: s["robots"][0]["schedule"].reverse(), "is about robot 1"),
        (lambda s: s.update(links=[[0, 0]]), "bad link"),
        (lambda s: s.update(links=[[0, "1"]]), "expected a pair of robot ids"),
    ],
)
def test_bad_states(change, where) -> None:
    s = _state()
    change(s)
    with pytest.raises(DecodeError, match=where):
        state_from_dict(s)


@pytest.mark.parametrize(
    "d, where",
    [
        ({"type": "Teleport"}, "unknown action 'Teleport'"),
        ({"type": "Act", "robot": 5}, "robot id 5 out of range 0..1"),
        ({"type": "Act", "robot": 0, "extra": 1}, "unexpected field for Act"),
        ({"type": "Drain", "robot": 0, "distance": "x"}, "expected int or float"),
        ({"type": "SetLinks", "links": [[0, 1, 2]]}, "expected a pair"),
    ],
)
def test_bad_actions(d, where) -> None:
    with pytest.raises(DecodeError, match=where):
        action_from_dict(d, 2)
    assert state_from_dict(_state()) == _state_obj()
