"""The Hypothesis state machine (properties/hyp.py, ``state_machine``) finds and shrinks
the known small-step violations under the ``ci`` settings, and keeps ``sound``'s."""

from __future__ import annotations

import pytest
from hypothesis import settings
from hypothesis.stateful import run_state_machine_as_test

from mrtm.model import Act, Exchange, LinkUp, Model, Params, get_profile
from mrtm.properties.hyp import Violation, get_settings, state_machine
from mrtm.properties.monitors import Monitor, run_monitor

SAFETY = ["no_double_pick", "no_stale_resurrection", "charger_exclusive", "owner_authority"]


def _params(n: int) -> Params:
    return Params(n_robots=n, n_treasures=1, expiration=2)


def _violation(profile: str, n: int, props: list[str], s: settings | None = None) -> Violation:
    machine = state_machine(get_profile(profile), _params(n), props)
    with pytest.raises(Violation) as exc:
        run_state_machine_as_test(machine, settings=s or get_settings("ci"))
    v = exc.value
    # the shrunk run is a run of the model: the monitor sees the violation at its end
    model = Model(_params(n), get_profile(profile))
    first = run_monitor(Monitor(model, props), model.init_state(), v.trace)
    assert min(first.values()) == len(v.trace) - 1, (first, v.trace)
    return v


def test_printed_double_pick_found_and_shrunk_to_four_steps() -> None:
    v = _violation("printed", 2, ["no_double_pick"])
    assert v.properties == ["no_double_pick"]
    assert v.trace == [Act(0), Act(1), LinkUp(0, 1), Exchange(0, 1)]


@pytest.mark.slow
def test_printed_double_pick_with_three_robots() -> None:
    v = _violation("printed", 3, ["no_double_pick"])
    assert len(v.trace) <= 5 and isinstance(v.trace[-1], Exchange)


@pytest.mark.untraced
def test_authors_owner_authority_found_and_shrunk() -> None:
    v = _violation("authors", 2, ["owner_authority"])
    assert v.properties == ["owner_authority"]
    assert 5 <= len(v.trace) <= 6  # z3 BMC: the shortest run has 5 steps
    assert isinstance(v.trace[-1], Exchange)


@pytest.mark.untraced
@pytest.mark.parametrize(
    "examples",
    # the default run's 60 derandomized runs; the ci settings' 250 are slow
    [60, pytest.param(None, id="ci", marks=pytest.mark.slow)],
)
def test_sound_keeps_the_safety_properties_under_ci(examples: int | None) -> None:
    s = get_settings("ci") if examples is None else settings(get_settings("ci"),
                                                             max_examples=examples)
    run_state_machine_as_test(state_machine(get_profile("sound"), _params(2), SAFETY),
                              settings=s)  # fmt: skip


@pytest.mark.slow
@pytest.mark.parametrize("trial", range(8))
def test_printed_double_pick_found_on_random_seeds(trial: int) -> None:
    """Not an accident of the ci seed: random runs of 250 examples find it and shrink it
    to 4 steps, or to 5 (a heartbeat that makes the other direction of the meeting the
    one that double picks: the shrinker cannot drop it and turn the meeting at once)."""
    s = settings(get_settings("ci"), derandomize=False)
    v = _violation("printed", 2, ["no_double_pick"], s)
    assert len(v.trace) <= 5


@pytest.mark.slow
def test_sound_keeps_the_safety_properties_three_robots() -> None:
    run_state_machine_as_test(state_machine(get_profile("sound"), _params(3), SAFETY),
                              settings=get_settings("ci"))  # fmt: skip
