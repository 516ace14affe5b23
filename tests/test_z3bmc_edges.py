"""The z3 BMC's edges: its menu and names, budgets spent, the runs of ``mrtm check``
(the forked job and its messages) and how results are chosen and reported."""

from __future__ import annotations

import multiprocessing
import os
import signal
import time

import pytest

from mrtm.model import LinkUp, MergeRule, Model, Profile, SetLinks, Tick, get_profile
from mrtm.properties import z3bmc
from mrtm.properties.check import Verdict
from mrtm.properties.explore import Found
from mrtm.properties.z3bmc import (
    BMC_PROPERTIES,
    CHECK_DEPTHS,
    SET_LINKS,
    BmcJob,
    BmcResult,
    BmcRun,
    BmcTrace,
    Choice,
    StepView,
    _child,
    _orphan_safe,
    _settled_for,
    annotate,
    bmc,
    bmc_params,
    enough,
    hits,
    lift,
    menu,
    run_for_check,
    successor,
    summary,
    witness,
)

SOUND = get_profile("sound")
DP = "no_double_pick"


# ------------------------------------------------------------------- menu, names


def test_a_lone_robot_has_no_links_to_choose() -> None:
    alone = menu(1)
    assert not any(isinstance(a, SetLinks) for a in alone)
    assert [type(a).__name__ for a in alone] == [
        "Tick", "Expire", "Act", "Drain", "Drain", "Heartbeat", "Heartbeat", "Arrive", "Silence"
    ]  # fmt: skip
    assert menu(2)[-1] is SET_LINKS


def test_only_menu_actions_have_a_symbolic_successor() -> None:
    model = Model(bmc_params(2), SOUND)
    s = lift(model.init_state())
    enabled, post = successor(model, s, Tick(), ())
    assert enabled is True and post.clock == 1
    with pytest.raises(ValueError, match=r"not a menu action: LinkUp\(robot=0, peer=1\)"):
        successor(model, s, LinkUp(0, 1), ())


def test_unknown_witnesses_and_properties_are_refused() -> None:
    model = Model(bmc_params(2), SOUND)
    s = lift(model.init_state())
    m = menu(2)
    with pytest.raises(ValueError, match="not a BMC witness: no_death"):
        witness("no_death", StepView(s, s, Choice("a", len(m)), m))
    with pytest.raises(ValueError, match=r"BMC does not check 'no_death'; it checks \[") as e:
        BmcRun(SOUND, 2, 3, ["no_death"])
    assert all(p in str(e.value) for p in BMC_PROPERTIES)


# ---------------------------------------------------------------------- budgets


def test_a_spent_deadline_leaves_the_properties_unknown_and_ends_the_run() -> None:
    run = BmcRun(SOUND, 2, 3, [DP], ["pick_conflict"])
    assert run.advance(time.perf_counter() - 1.0) is False
    res = run.result
    assert res.unknown == {DP: "the time cap passed at depth 1"}
    assert res.depth == 0 and res.finished and res.holds_to == {} and res.witnesses == {}
    assert run.advance() is False  # over
    assert summary([res], DP) == "n=2: no counterexample up to depth 0, the time cap passed at depth 1"


def test_witnesses_are_looked_for_only_up_to_their_depth() -> None:
    run = BmcRun(SOUND, 2, 3, [], ["treasure_completed"], witness_depth=1)
    assert run.advance() is True  # no treasure is completed in one step
    assert run.result.depth == 1 and run.result.witnesses == {} and run.open_wits == []
    assert run.advance() is False and run.result.finished  # nothing left to look for


def test_bmc_stops_deepening_once_the_deadline_has_passed(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    class Clock:  # every depth takes ten "seconds"
        t = 0.0

        def perf_counter(self) -> float:
            return self.t

    clock = Clock()
    monkeypatch.setattr(z3bmc, "time", clock)
    advance = BmcRun.advance

    def timed(self: BmcRun, deadline: float | None = None) -> bool:
        out = advance(self, deadline)
        clock.t += 10.0
        return out

    monkeypatch.setattr(BmcRun, "advance", timed)
    res = bmc(SOUND, 2, 6, [DP], [], deadline=15.0)
    # depths 1 and 2 were answered; depth 3 was not started (so nothing is unknown)
    assert res.depth == 2 and res.holds_to == {DP: 2}
    assert res.unknown == {} and not res.finished


def test_run_for_check_reports_every_depth_and_stops_when_told() -> None:
    depths: list[list[int]] = []

    def report(snap: list[BmcResult]) -> None:
        assert [r.n for r in snap] == [2, 3]
        depths.append([r.depth for r in snap])

    out = run_for_check(SOUND, [DP, "no_death"], "default", 600, report=report,
                        stop=lambda snap: len(depths) >= 3)  # fmt: skip
    assert [sum(d) for d in depths] == [1, 2, 3]  # one depth of one run at a time
    assert [r.properties for r in out] == [(DP,), (DP,)]  # no_death is not a BMC property
    assert sum(r.depth for r in out) == 3 and not any(r.found for r in out)


# --------------------------------------------------------------- the forked job


needs_fork = pytest.mark.skipif(
    "fork" not in multiprocessing.get_all_start_methods(), reason="the job runs in-process"
)


def _die(ops, a, b, i, j, now):
    os._exit(3)  # only ever called in the job's process


@needs_fork
def test_a_bmc_process_that_dies_leaves_no_results() -> None:
    dying = Profile("dying", SOUND.expiry, MergeRule("dying", _die, ""), "")
    job = BmcJob(dying, [DP], "default", 60)
    assert job.proc is not None
    assert job.result() == []
    assert job.proc.exitcode == 3


@needs_fork
def test_a_failing_bmc_process_reports_its_error() -> None:
    job = BmcJob(SOUND, [DP], -1, 60)  # no Params have expiration -1
    (r,) = job.result()
    assert r.n == 0 and r.error.startswith("ConfigError: expiration must be a non-negative")
    v = Verdict(DP, "holds", "BFS", 0.0)
    annotate(v, [r])
    assert v.details == f"; z3 BMC over every small-step run: not run ({r.error})"
    assert v.method == "BFS" and v.data["bmc_seconds"] == {}  # no depth to report


@needs_fork
def test_a_bmc_process_ignores_ctrl_c_and_ends_with_its_parent() -> None:
    # Ctrl-C is the parent's to handle (it stops the job at exit); a Ctrl-C during the
    # fork could leave a job the exit did not know of, and one killed with -9 left the
    # job running until its next snapshot, holding the parent's stdout open
    job = BmcJob(SOUND, list(BMC_PROPERTIES), "default", 300)
    os.kill(job.proc.pid, signal.SIGINT)
    time.sleep(0.5)
    assert job.proc.is_alive()
    job.proc.terminate()
    job.proc.join()
    # a parent that is gone: the watchdog ends the job long before its first snapshot
    ctx = multiprocessing.get_context("fork")
    recv, send = ctx.Pipe(duplex=False)
    t = time.monotonic()
    p = ctx.Process(target=_orphan_safe, args=(-1, send, SOUND, list(BMC_PROPERTIES), "default", 300))
    p.start()
    send.close()
    p.join(timeout=60)
    assert p.exitcode == 0 and time.monotonic() - t < 5
    with pytest.raises(EOFError):
        recv.recv()


def test_the_bmc_child_sends_its_snapshot_then_closes() -> None:
    recv, send = multiprocessing.Pipe(duplex=False)
    _child(send, SOUND, [DP], "default", 0)
    snap, final = recv.recv()
    assert final is True and [(r.n, r.depth, r.properties) for r in snap] == [
        (2, 0, (DP,)),
        (3, 0, (DP,)),
    ]
    with pytest.raises(EOFError):
        recv.recv()
    recv, send = multiprocessing.Pipe(duplex=False)
    _child(send, SOUND, [DP], -1, 0)
    msg = recv.recv()
    assert isinstance(msg, str) and msg.startswith("ConfigError: expiration")


# -------------------------------------------------------- choosing and reporting


def _trace(n: int, length: int, replayed: bool = True) -> BmcTrace:
    init = Model(bmc_params(n), SOUND).init_state()
    return BmcTrace(DP, init, (Tick(),) * length, length - 1, replayed)


def _res(n: int, found: int = 0, holds: int | None = None, replayed: bool = True,
         **kw: object) -> BmcResult:  # fmt: skip
    r = BmcResult("x", n, bmc_params(n), (DP,), **kw)  # type: ignore[arg-type]
    if found:
        r.found[DP] = _trace(n, found, replayed)
    if holds is not None:
        r.holds_to[DP] = holds
    return r


def test_a_counterexample_is_settled_once_no_run_can_beat_it() -> None:
    r2, r3 = _res(2, found=4), _res(3, holds=2)
    assert _settled_for(r2, DP, [r2, r3])  # the run that holds it
    assert not _settled_for(r3, DP, [r2, r3])  # n=3 could still find one of 3 steps
    r3.holds_to[DP] = 3
    assert _settled_for(r3, DP, [r2, r3])  # a 4-step one of n=3 loses the tie
    assert enough([r2, r3])
    # with the counterexample in n=3, n=2 must also rule out 4 steps (it wins a tie)
    b3, s2 = _res(3, found=4), _res(2, holds=3)
    assert not _settled_for(s2, DP, [s2, b3]) and not enough([s2, b3])
    s2.holds_to[DP] = 4
    assert _settled_for(s2, DP, [s2, b3]) and enough([s2, b3])
    assert not _settled_for(s2, DP, [s2, _res(3, found=4, replayed=False)])


def test_without_a_counterexample_check_waits_for_every_run_to_end() -> None:
    # no clock in it: a run is over when it reached its depth, failed or was capped
    r2, r3 = _res(2, depth=CHECK_DEPTHS[2], finished=True), _res(3, depth=CHECK_DEPTHS[3] - 1)
    assert not enough([r2, r3])
    r3.finished = True
    assert enough([r2, r3])
    assert enough([r2, _res(3, error="Z3Exception: cast")])
    assert enough([r2, _res(3, capped=True)])


def test_an_unreplayed_trace_is_reported_but_never_used() -> None:
    bad, good = _res(2, found=3, replayed=False), _res(3, found=5)
    assert hits([bad]) == []
    ((name, f, params, how),) = hits([bad, good])
    assert (name, params, how) == (DP, good.params, "z3 BMC (n=3), 5 small steps")
    assert f == Found(DP, good.found[DP].initial, good.found[DP].actions, 4, 5)
    assert summary([bad], DP) == "n=2: counterexample of 3 steps (did not replay: not used)"


def test_annotate_says_only_what_the_bmc_checked() -> None:
    other = BmcResult(
        "x", 2, bmc_params(2), ("charger_exclusive",), holds_to={"charger_exclusive": 3}
    )
    assert summary([other], DP) == ""
    v = Verdict(DP, "holds", "BFS", 0.0, "d")
    annotate(v, [other])
    assert (v.method, v.details, v.data) == ("BFS", "d", {})  # the BMC did not check it
    annotate(v, [_res(2, holds=3, depth=3), _res(3, holds=2, depth=2)])
    assert v.method == "z3 BMC: no counterexample up to depth 3 (n=2), 2 (n=3); BFS"
    assert v.details.endswith("n=2: no counterexample up to depth 3; n=3: no counterexample "
                              "up to depth 2")  # fmt: skip
    assert "witnesses reachable" not in v.details
    w = Verdict(DP, "vacuous", "witnesses never fired", 0.0)
    annotate(w, [_res(2, holds=3, witnesses={"pick_conflict": 2})])
    assert w.details.endswith("; witnesses reachable: pick_conflict at depth 2")
    assert w.method == "witnesses never fired"
