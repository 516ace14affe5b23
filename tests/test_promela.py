"""The Promela export and SPIN as an oracle (issue 14): SPIN's exhaustive search of
the exported model must find exactly the states mrtm's explorer finds.

The SPIN runs skip, with the reason, where spin or gcc is missing (``.ci/run``
installs them with apt where it can)."""

from __future__ import annotations

import dataclasses

import pytest

from mrtm.cli import main
from mrtm.model import ConfigError, get_profile
from mrtm.model.alternatives import ALTERNATIVES  # noqa: F401  (the profiles register)
from mrtm.model.rules import PROFILES
from mrtm.reference_impl.config import STANDARD_DISTANCES
from mrtm.reference_impl.statespace import pinned_spaces, space_key, standard_params
from mrtm.tools import promela
from mrtm.tools.promela import promela_model, run_spin, spin_tools

needs_spin = pytest.mark.skipif(spin_tools() is not None, reason=f"SPIN: {spin_tools()}")


def _profile(name: str):  # type: ignore[no-untyped-def]
    from mrtm.model import resolve_rule

    return resolve_rule(name) if ":" in name else get_profile(name)


def _model(profile: str, n: int, threshold: int | None):  # type: ignore[no-untyped-def]
    return promela_model(get_profile(profile), standard_params(n, threshold), STANDARD_DISTANCES)


def test_the_model_is_the_rule_traced_and_deterministic() -> None:
    a, b = _model("sound", 2, 1), _model("sound", 2, 1)
    assert a.source == b.source
    # another rule, another model: the merge is printed from the rule's definition
    assert _model("printed", 2, 1).source != a.source
    assert "inline merge_0_1()" in a.source and "inline expire_1()" in a.source
    # no state variable is left out of the initial row, none is hidden by mistake
    assert "short ag_1_0 = -2;" in a.source  # coded age 1 of the initial timestamp -1
    assert "int en_0 = 50000;" in a.source  # 50.0 in units of 1/1000


def test_refuses_what_it_cannot_keep_exact() -> None:
    with pytest.raises(ConfigError, match="without drain"):
        promela_model(get_profile("sound"), dataclasses.replace(
            standard_params(2, 1), alpha=0.01), STANDARD_DISTANCES)  # fmt: skip
    with pytest.raises(ConfigError, match="not a multiple of 1/1000"):
        promela_model(get_profile("sound"), standard_params(2, 1), (1.0, 0.0001))


@needs_spin
@pytest.mark.parametrize("threshold", [pytest.param(1, marks=pytest.mark.slow), 2])
@pytest.mark.parametrize("profile", sorted(PROFILES))
def test_spin_finds_the_pinned_pair_spaces(profile: str, threshold: int, tmp_path) -> None:  # type: ignore[no-untyped-def]
    spin = run_spin(_model(profile, 2, threshold), str(tmp_path), optimize=False)
    assert spin.states == pinned_spaces()[profile][space_key(2, threshold)]


@pytest.mark.slow
@needs_spin
@pytest.mark.parametrize("threshold", [1, 2])
@pytest.mark.parametrize("profile", ["sound", "printed", "authors"])
def test_spin_finds_the_pinned_trio_spaces(profile: str, threshold: int, tmp_path) -> None:  # type: ignore[no-untyped-def]
    from mrtm.reference_impl.statespace import explore_space, standard_table

    params = standard_params(3, threshold)
    spin = run_spin(_model(profile, 3, threshold), str(tmp_path))
    space = explore_space(get_profile(profile), params, standard_table(STANDARD_DISTANCES, 3))
    assert spin.states == space.states == pinned_spaces()[profile][space_key(3, threshold)]
    assert spin.transitions == space.transitions + 1


@needs_spin
def test_cli_runs_spin_and_mrtm_side_by_side(tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    out = tmp_path / "m.pml"
    args = ["export", "--promela", "--robots", "2", "--threshold", "2", "-o", str(out)]
    assert main([*args, "--spin"]) == 0
    text = capsys.readouterr().out
    assert "SPIN: 279 states, 1,623 transitions" in text
    assert "mrtm: 279 states, 1,622 transitions" in text and "agree" in text
    assert "no_double_pick holds" in text
    assert "liveness verdicts" in text and "no_permanent_deadlock holds" in text
    assert out.read_text().startswith("/* mrtm: sound, 2 robots")


def test_cli_says_when_the_counts_differ(tmp_path, capsys, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    real = promela.SpinResult(279, 1623, 10, 0, (), 0.1, 1.0, "")
    monkeypatch.setattr(promela, "spin_tools", lambda: None)
    monkeypatch.setattr(promela, "run_spin", lambda *a, **k: dataclasses.replace(real, states=278))
    live = promela.SpinLiveness((), {}, 0.1, "")
    monkeypatch.setattr(promela, "run_spin_liveness", lambda *a, **k: live)
    args = ["export", "--promela", "--robots", "2", "--threshold", "2", "-o", str(tmp_path / "m")]
    assert main([*args, "--spin"]) == 1
    assert "DIFFER" in capsys.readouterr().out
    monkeypatch.setattr(promela, "run_spin", lambda *a, **k: real)
    assert main([*args, "--spin"]) == 0


def test_cli_errors_are_one_line(tmp_path, capsys, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    assert main(["export", "--promela", "--robots", "2", "--profile", "nope"]) == 2
    assert "available=" in capsys.readouterr().err
    assert main(["export", "--promela", "-o", str(tmp_path)]) == 2
    assert "is a folder" in capsys.readouterr().err
    assert main(["export", "--promela", "--robots", "3", "--distances", "1,0.5"]) == 2
    assert "--distances gives 2 values for 3 robots" in capsys.readouterr().err
    monkeypatch.setattr(promela, "spin_tools", lambda: "spin not found (Debian: apt-get ...)")
    assert main(["export", "--promela", "--robots", "2", "--spin", "-o", str(tmp_path / "m")]) == 2
    assert "--spin: spin not found" in capsys.readouterr().err
    assert not (tmp_path / "m").exists()  # checked before anything is written


def _mrtm_safety(profile: str, n: int, threshold: int, distances) -> tuple[str, ...]:  # type: ignore[no-untyped-def]
    """The safety verdicts of mrtm's explicit explorer (the monitors) on the space."""
    import time

    from mrtm.properties.explore import abstract_key, bfs
    from mrtm.properties.iteration import IterationModel, Scenario, distance_table
    from mrtm.properties.monitors import Monitor

    params = standard_params(n, threshold)
    sc = Scenario("std", params, distance_table(n, [[d] for d in distances[:n]]))
    im = IterationModel.of(_profile(profile), sc)
    mon = Monitor(im.model, properties=list(promela.SAFETY), threshold=threshold)
    res = bfs(im, mon, None, time.perf_counter() + 3600, 10**7, key=abstract_key(threshold, 0, 0))
    assert res.exhausted
    return tuple(sorted(res.found))


@needs_spin
@pytest.mark.untraced
@pytest.mark.parametrize(
    ("profile", "distances", "violates"),
    [
        # printed double-picks when the robots are equally far (the checker's pair; the
        # manifest pins it), not when one is closer; lww always: none of it is vacuous
        ("printed", (1.0, 1.0), True),
        ("printed", STANDARD_DISTANCES, False),
        ("authors", (1.0, 1.0), False),
        ("sound", (1.0, 1.0), False),
        ("sound", STANDARD_DISTANCES, False),
        ("lww", STANDARD_DISTANCES, True),
        # two shipped single-clause mutants: the loser's receipt of a contested pick
        # keeps its priority, or its timestamp (owner_authority's exception, clause by
        # clause: an assertion that skipped either check would call them sound)
        ("mrtm.properties.mutants:loser_priority0", (1.0, 1.0), True),
        ("mrtm.properties.mutants:loser_no_time", (1.0, 1.0), True),
    ],
)
def test_spin_and_mrtm_give_the_same_safety_verdicts(
    profile, distances, violates, tmp_path
) -> None:  # type: ignore[no-untyped-def]
    model = promela_model(_profile(profile), standard_params(2, 1), distances)
    spin = run_spin(model, str(tmp_path), optimize=False)
    assert tuple(sorted(spin.violated)) == _mrtm_safety(profile, 2, 1, distances)
    assert bool(spin.violated) == violates == (spin.errors > 0)


@pytest.mark.slow
@needs_spin
@pytest.mark.parametrize("profile", ["authors", "sound"])
def test_spin_and_mrtm_give_the_same_safety_verdicts_on_the_trio(profile, tmp_path) -> None:  # type: ignore[no-untyped-def]
    model = promela_model(get_profile(profile), standard_params(3, 1), STANDARD_DISTANCES)
    spin = run_spin(model, str(tmp_path))
    assert tuple(sorted(spin.violated)) == _mrtm_safety(profile, 3, 1, STANDARD_DISTANCES)


@pytest.mark.slow
@needs_spin
def test_printeds_trio_violations_found_by_spin_replay_in_mrtm(tmp_path) -> None:  # type: ignore[no-untyped-def]
    """printed's trio space (751,631 states) is beyond mrtm's Python explorer, so its
    safety verdicts are compared the other way: SPIN finds the double pick and the
    broken owner authority, and each of its counterexamples is one in mrtm's model."""
    from mrtm.properties import replay_violation

    rule, params = get_profile("printed"), standard_params(3, 1)
    spin = run_spin(promela_model(rule, params, STANDARD_DISTANCES), str(tmp_path))
    assert spin.violated == ("no_double_pick", "owner_authority")
    for prop in spin.violated:
        ce = promela.spin_counterexample(rule, params, STANDARD_DISTANCES, prop, str(tmp_path))
        assert ce is not None and ce.property == prop
        assert replay_violation(ce, rule) == ce.step


def test_unknown_property_names_the_available_ones() -> None:
    from mrtm.model import UnknownNameError

    with pytest.raises(UnknownNameError, match="available="):
        promela_model(get_profile("sound"), standard_params(2, 1), (1.0, 1.0), properties=["x"])


@needs_spin
def test_spins_counterexamples_replay_in_mrtm(tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    args = ["export", "--promela", "--robots", "2", "--distances", "1,1", "--profile", "printed"]
    args += ["-o", str(tmp_path / "m.pml"), "--spin", "--traces", str(tmp_path / "t")]
    assert main(args) == 0
    written = sorted(p.name for p in (tmp_path / "t").iterdir())
    assert written == [
        "spin-printed-no_double_pick.json",
        "spin-printed-no_permanent_deadlock.json",  # SPIN's acceptance cycle, as a lasso
        "spin-printed-owner_authority.json",
    ]
    capsys.readouterr()
    for name in written:  # the violation reproduces in mrtm's model, at the step recorded
        assert main(["replay", str(tmp_path / "t" / name)]) == 0
    out = capsys.readouterr().out
    assert "reproduced" in out and "repeat forever" in out
    assert main(["export", "--promela", "--traces", str(tmp_path / "u")]) == 2
    assert "--traces needs --spin" in capsys.readouterr().err


def test_refuses_what_fixed_point_would_round() -> None:
    from mrtm.model import Params

    recharging = Params(n_robots=2, n_treasures=1, n_chargers=1, expiration=1, alpha=0.0,
                        gamma=0.0, initial_energy=0.1, low_energy=0.2, high_energy=0.3)  # fmt: skip
    with pytest.raises(ConfigError, match="initial_energy >= low_energy"):
        promela_model(get_profile("sound"), recharging, (1.0, 0.5))
    with pytest.raises(ConfigError, match="beyond 1,000,000"):
        promela_model(get_profile("sound"), standard_params(2, 1), (3_000_000.0, 1.0))


def _mrtm_liveness(profile, n: int, threshold: int | None, distances) -> tuple[str, ...]:  # type: ignore[no-untyped-def]
    """The liveness verdicts of mrtm's explorer: lassos of the exhausted space."""
    from mrtm.properties.check import space_lassos
    from mrtm.properties.iteration import Scenario, distance_table

    params = standard_params(n, threshold)
    sc = Scenario("std", params, distance_table(n, [[d] for d in distances[:n]]))
    return tuple(sorted(space_lassos(profile, sc, promela.LIVENESS, threshold or 2)))


@needs_spin
@pytest.mark.untraced
@pytest.mark.parametrize(
    ("profile", "threshold", "violated"),
    [
        # printed deadlocks whatever the threshold (its expiry never frees the treasure);
        # authors and sound do not, until expiration is off; a rule that never merges
        # breaks eventual consistency forever, and nothing else
        ("printed", 1, ("no_permanent_deadlock",)),
        ("printed", 2, ("no_permanent_deadlock",)),
        ("authors", 2, ()),
        ("sound", 2, ()),
        ("sound", None, ("no_permanent_deadlock",)),
        ("mrtm.properties.mutants:expired_keeps_claim", 1, ("no_permanent_deadlock",)),
        ("mrtm.properties.examples:deaf", 1, ("eventual_consistency",)),
    ],
)
def test_spin_and_mrtm_give_the_same_liveness_verdicts(
    profile, threshold, violated, tmp_path
) -> None:  # type: ignore[no-untyped-def]
    rule = _profile(profile)
    model = promela_model(rule, standard_params(2, threshold), (1.0, 1.0))
    live = promela.run_spin_liveness(model, str(tmp_path), optimize=False)
    assert tuple(sorted(live.violated)) == _mrtm_liveness(rule, 2, threshold, (1.0, 1.0))
    assert tuple(sorted(live.violated)) == violated


@needs_spin
def test_spins_lasso_is_a_lasso_of_mrtms_model(tmp_path) -> None:  # type: ignore[no-untyped-def]
    """SPIN's acceptance cycle of the deaf rule, run through mrtm's model: the state
    after the cycle equals the state before it, and the bounded monitor fires."""
    from mrtm.properties import replay_violation

    rule = _profile("mrtm.properties.examples:deaf")
    params = standard_params(2, 1)
    ce = promela.spin_counterexample(
        rule, params, (1.0, 1.0), "eventual_consistency", str(tmp_path), optimize=False
    )
    assert ce is not None and ce.loop is not None and 0 < ce.loop < len(ce.actions)
    assert ce.property == "eventual_consistency" and "found by SPIN" in ce.note
    assert replay_violation(ce, rule) == ce.step
    # sound has no such cycle: SPIN finds none
    sound = promela.spin_counterexample(
        get_profile("sound"), params, (1.0, 1.0), "eventual_consistency", str(tmp_path),
        optimize=False,
    )  # fmt: skip
    assert sound is None


def test_a_trail_without_a_cycle_is_a_disagreement(tmp_path, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    """A trail SPIN calls an acceptance cycle but whose cycle mrtm's model does not
    close (or that marks no cycle) is reported as a disagreement, in one line."""
    outputs = iter(["", "", "pan:1: acceptance cycle (at depth 6)", "MRTM_ENV 0 1 0 0\n"])
    monkeypatch.setattr(promela, "spin_tools", lambda: None)
    monkeypatch.setattr(promela, "_run", lambda cmd, wd: next(outputs))
    with pytest.raises(promela.SpinError, match="marks no cycle"):
        promela.spin_counterexample(
            get_profile("sound"), standard_params(2, 1), (1.0, 1.0), "no_permanent_deadlock",
            str(tmp_path),
        )  # fmt: skip
    cycle = "MRTM_ENV 0 1 0 0\n<<<<<START OF CYCLE>>>>>\nMRTM_ENV 0 0 0 0\n"
    outputs = iter(["", "", "pan:1: acceptance cycle (at depth 6)", cycle])
    with pytest.raises(promela.SpinError, match="the two models disagree"):
        promela.spin_counterexample(
            get_profile("sound"), standard_params(2, 1), (1.0, 1.0), "no_permanent_deadlock",
            str(tmp_path),
        )  # fmt: skip


@pytest.mark.slow
@needs_spin
def test_spin_and_mrtm_give_the_same_liveness_verdicts_on_the_trio(tmp_path) -> None:  # type: ignore[no-untyped-def]
    """authors on three robots at threshold 1 (mrtm's side: 41 s of its Python
    explorer; sound's and printed's trio spaces are beyond it in memory).  A relayed
    receipt is two iterations old at the far end of a line, older than the threshold:
    it expires there every iteration, and the schedules never agree."""
    rule = get_profile("authors")
    model = promela_model(rule, standard_params(3, 1), STANDARD_DISTANCES)
    live = promela.run_spin_liveness(model, str(tmp_path))
    assert tuple(sorted(live.violated)) == _mrtm_liveness(rule, 3, 1, STANDARD_DISTANCES)
    assert live.violated == ("eventual_consistency",)


@pytest.mark.slow
@needs_spin
@pytest.mark.parametrize(
    ("profile", "threshold", "prop"),
    [
        ("sound", 1, "eventual_consistency"),  # the threshold below the line's diameter
        ("printed", 1, "no_permanent_deadlock"),
        ("printed", 2, "no_permanent_deadlock"),
    ],
)
def test_spins_trio_lassos_are_lassos_of_mrtms_model(profile, threshold, prop, tmp_path) -> None:  # type: ignore[no-untyped-def]
    """Where mrtm's Python explorer cannot follow (hundreds of thousands of rows with
    their ghosts), SPIN's violation is checked the other way: its lasso, run through
    mrtm's model, closes under the time abstraction and fires the bounded monitor."""
    from mrtm.properties import replay_violation

    rule = get_profile(profile)
    ce = promela.spin_counterexample(
        rule, standard_params(3, threshold), STANDARD_DISTANCES, prop, str(tmp_path)
    )
    assert ce is not None and ce.loop is not None and ce.property == prop
    assert replay_violation(ce, rule) == ce.step
