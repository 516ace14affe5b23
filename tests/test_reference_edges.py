"""The simulator's edges: configuration limits, link files, progress, the process
pool, the kernel cache's fallbacks and the engine's refusals, each by its message."""

from __future__ import annotations

import dataclasses
import io
import json
import os
import sys
import textwrap

import pytest

from mrtm.cli import main
from mrtm.model import EXPIRY_RULES, ConfigError, ExpiryRule, MergeRule, Profile, RuleError
from mrtm.model.codegen import UncompilableRule
from mrtm.model.rules import PROFILES
from mrtm.reference_impl import experiments, kernels, progress
from mrtm.reference_impl.commands import load_link_schedule
from mrtm.reference_impl.config import MAX_ROBOTS, SimConfig
from mrtm.reference_impl.fast import simulate_fast
from mrtm.reference_impl.sim import simulate_model


@pytest.mark.parametrize(
    "field, value, message",
    [
        ("rule", "sound", "rule must be a mrtm.model.Profile, got str"),
        ("n_robots", MAX_ROBOTS + 1, f"n_robots must be 1..{MAX_ROBOTS}"),
        ("n_robots", 2.0, "n_robots must be"),
        ("n_treasures", 6, "n_treasures must be 1..5"),
        ("sensing_range", float("nan"), "sensing range must be a non-negative number"),
        ("sensing_range", True, "sensing range"),
        ("expiration", -1, "expiration must be an integer"),
        ("iterations", -1, "iterations must be an integer"),
        ("initial_energy", 0, "initial energy must be a positive number"),
        ("initial_energy", float("inf"), "initial energy"),
        ("seed", 2**32, "seed must be an integer in 0..2\\*\\*32-1"),
    ],
)
def test_every_config_field_is_validated_by_name(field, value, message):
    with pytest.raises(ConfigError, match=message):
        SimConfig(**{field: value})


def test_a_rule_needs_a_label():
    with pytest.raises(ConfigError, match="needs a non-empty profile label"):
        SimConfig(profile="", rule=PROFILES["sound"])


@pytest.mark.parametrize(
    "content, message",
    [
        ([], "expected a non-empty list of link lists"),
        ({"0": []}, "expected a non-empty list"),
        ([[[0, 1]], 5], "entry 1 is not a list"),
        ([[[0, 0]]], "entry 0: bad link \\[0, 0\\] for 3 robots"),
        ([[[0, 3]]], "bad link \\[0, 3\\]"),
        ([[[0, True]]], "bad link"),
        ([[[0, 1, 2]]], "bad link"),
    ],
)
def test_a_bad_link_schedule_is_named(tmp_path, content, message):
    path = tmp_path / "links.json"
    path.write_text(json.dumps(content))
    with pytest.raises(ConfigError, match=message):
        load_link_schedule(path, 3)


def test_a_good_link_schedule_loads_as_pairs(tmp_path):
    path = tmp_path / "links.json"
    path.write_text("[[[0, 1], [2, 1]], []]")
    assert load_link_schedule(path, 3) == [[(0, 1), (2, 1)], []]


class _Clock:
    def __init__(self):
        self.t = 100.0

    def __call__(self):
        return self.t


def test_the_progress_bar_throttles_and_ends_with_a_newline(monkeypatch):
    clock = _Clock()
    monkeypatch.setattr(progress.time, "monotonic", clock)
    out = io.StringIO()
    bar = progress.Progress("run", stream=out, force=True)
    clock.t += 1.0
    bar(1, 4)
    first = out.getvalue()
    assert "run [#######-----------------------] 1/4" in first and "eta   3.0s" in first
    bar(2, 4)  # within 0.1 s of the last draw: not drawn
    assert out.getvalue() == first
    clock.t += 1.0
    bar(4, 4)  # the end is always drawn, without an eta, and ends the line
    assert out.getvalue().endswith("\n") and "4/4" in out.getvalue()
    assert "eta" not in out.getvalue().rsplit("\r", 1)[1]
    zero = io.StringIO()
    progress.Progress("none", stream=zero, force=True)(0, 0)
    assert "[" + "#" * 30 + "] 0/0" in zero.getvalue()


def test_the_progress_bar_is_silent_off_a_terminal():
    out = io.StringIO()
    bar = progress.Progress("run", stream=out)
    assert not bar.enabled
    bar(1, 2)
    bar(2, 2)
    assert out.getvalue() == ""


def test_a_pool_of_workers_gives_the_serial_results():
    kw = dict(experiments=[1, 2], trials=2, iterations=300, profile="authors", seed=7)
    serial = experiments.run_experiments(jobs=1, **kw)
    pooled = experiments.run_experiments(jobs=2, **kw)
    assert [r.key() for r in pooled] == [r.key() for r in serial]
    assert [r.metrics for r in pooled] == [r.metrics for r in serial]


@pytest.mark.parametrize("trials, jobs, message", [(0, 1, "trials must be at least 1"),
                                                   (1, 0, "jobs must be at least 1")])
def test_run_experiments_refuses_empty_work(trials, jobs, message):
    with pytest.raises(ConfigError, match=message):
        experiments.run_experiments([1], trials=trials, jobs=jobs, iterations=10)


def test_the_kernel_cache_falls_back_to_a_temporary_folder(tmp_path, monkeypatch):
    blocker = tmp_path / "file"
    blocker.write_text("")
    monkeypatch.setenv("MRTM_CACHE_DIR", str(blocker))  # a file: no folder can be made under it
    got = kernels._writable_dir()
    assert got != kernels.cache_dir() and got.name.startswith("mrtm-kernels-")
    assert os.access(got, os.W_OK)


def test_the_kernel_cache_says_what_to_do_when_nothing_is_writable(tmp_path, monkeypatch):
    blocker = tmp_path / "file"
    blocker.write_text("")
    monkeypatch.setenv("MRTM_CACHE_DIR", str(blocker))
    monkeypatch.setattr(kernels.tempfile, "gettempdir", lambda: str(blocker))
    with pytest.raises(OSError, match="set MRTM_CACHE_DIR"):
        kernels._writable_dir()


def _wrapping(name):
    sound = PROFILES["sound"].merge.merge

    def merge(ops, a, b, i, j, now):
        return sound(ops, a, b, i, j, now)

    return Profile(name, EXPIRY_RULES["sound"], MergeRule(name, merge, ""), "")


def test_two_rules_that_trace_alike_share_one_compiled_module():
    params = SimConfig(profile="sound").params
    builtin = kernels.compile_profile(PROFILES["sound"], params)
    mine = kernels.compile_profile(_wrapping("mine"), params)
    assert mine is builtin  # same source: same module, same compiled loop


@pytest.mark.parametrize(
    "merge, message",
    [
        (lambda ops, a, b, i, j, now: a, "got a schedule of 5$"),
        (lambda ops, a, b, i, j, now: (a, (1, 2)), "got \\(a schedule of 5, \\(int, int\\)\\)"),
        (lambda ops, a, b, i, j, now: (a, b, a), "got \\(a schedule of 5, a schedule of 5, a sch"),
    ],
    ids=["one", "not-a-schedule", "three"],
)
def test_a_merge_of_the_wrong_shape_is_the_rules_fault_in_both_engines(merge, message):
    rule = Profile("odd", EXPIRY_RULES["sound"], MergeRule("odd", merge, ""), "")
    config = SimConfig(rule=rule, profile="odd", iterations=50, sensing_range=5.0)
    message = "merge rule 'odd' must return two schedules of 5 receipts .*" + message
    with pytest.raises(RuleError, match=message):
        kernels.generate(rule, config.params)
    with pytest.raises(RuleError, match=message):
        simulate_model(config)


def _expiry(name, expire):
    return Profile(name, ExpiryRule(name, expire, ""), PROFILES["sound"].merge, "")


def test_an_expiry_that_returns_no_receipt_is_the_rules_fault():
    rule = _expiry("none", lambda ops, r, now, threshold: None)
    with pytest.raises(RuleError, match="expiry rule 'none' must return a Receipt, got NoneType"):
        kernels.generate(rule, SimConfig(rule=rule, profile="none").params)


def _typed_expiry(ops, r, now, threshold):
    # a bool in the priority, ints in the distance: stored as Python reads them
    if r.robot_id == 0:
        return dataclasses.replace(r, priority=now - r.timestamp > threshold, distance=0)
    return dataclasses.replace(r, distance=r.timestamp)


@pytest.mark.untraced
def test_bools_and_ints_are_stored_as_python_reads_them():
    rule = _expiry("typed", _typed_expiry)
    config = SimConfig(rule=rule, profile="typed", expiration=10, iterations=400, seed=4)
    a, b = simulate_fast(config), simulate_model(config)
    assert a.metrics == b.metrics and a.final_state == b.final_state


def test_a_float_in_an_integer_field_is_refused_by_name():
    rule = _expiry("floaty", lambda ops, r, now, threshold: dataclasses.replace(r, task=r.distance))
    with pytest.raises(UncompilableRule, match="expiry rule 'floaty': field task gets a float"):
        kernels.generate(rule, SimConfig(rule=rule, profile="floaty").params)


RULES_PY = textwrap.dedent(
    """
    from mrtm.model import EXPIRY_RULES, MergeRule, Profile, Schedule

    def _merge(ops, a, b, i, j, now):
        out = []
        for ra, rb in zip(a, b):
            out.append(rb if ra.timestamp < rb.timestamp else ra)  # a Python `if` on data
        s = Schedule(tuple(out))
        return s, s

    branchy = Profile("branchy", EXPIRY_RULES["sound"], MergeRule("branchy", _merge, ""), "")
    """
)


@pytest.mark.parametrize("command", ["simulate", "reproduce"])
def test_an_uncompilable_rule_is_one_line_and_exit_2(tmp_path, monkeypatch, capsys, command):
    (tmp_path / "myrules_edges.py").write_text(RULES_PY)
    monkeypatch.chdir(tmp_path)
    argv = [command, "--rule", "myrules_edges:branchy", "--iterations", "20"]
    if command == "reproduce":
        argv += ["--trials", "1", "--experiments", "1", "--out", str(tmp_path / "out")]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "the compiled engine cannot run myrules_edges:branchy" in err[0]
    assert ("--engine model" in err[0]) == (command == "simulate")


def test_simulate_in_the_model_engine_renders_an_imposed_schedule(tmp_path, capsys):
    links = tmp_path / "links.json"
    links.write_text("[[[0, 1]], [[0, 1], [1, 2]]]")
    png = tmp_path / "run.png"
    argv = ["simulate", "--engine", "model", "--expiration", "off", "--iterations", "30",
            "--links", str(links), "--render", str(png), "--json", "-"]
    assert main(argv) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["config"]["expiration"] is None
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def _square_or_fail(x: int) -> object:
    if x == 3:
        raise ValueError("three")
    if x == 4:
        return lambda: None  # does not pickle
    if x == 5:
        os._exit(9)  # a worker that dies without a word
    if x == 6:
        sys.exit(0)  # a task that exits "successfully"
    if x == 7:
        os._exit(0)
    return x * x


def test_fork_map_results_errors_and_dead_workers() -> None:
    from mrtm.reference_impl.experiments import fork_map

    assert sorted(fork_map(_square_or_fail, [0, 1, 2], 2)) == [0, 1, 4]
    assert list(fork_map(_square_or_fail, [], 2)) == []
    with pytest.raises(ValueError, match="three"):
        list(fork_map(_square_or_fail, [1, 3], 2))  # the worker's exception, raised here
    with pytest.raises(RuntimeError, match="PicklingError|AttributeError"):
        list(fork_map(_square_or_fail, [4], 1))
    with pytest.raises(RuntimeError, match=r"ended without sending its result \(exit code 9\)"):
        list(fork_map(_square_or_fail, [5, 1], 1))
    with pytest.raises(RuntimeError, match="a task raised SystemExit"):
        list(fork_map(_square_or_fail, [1, 6, 2], 2))  # never the parent's exit
    with pytest.raises(RuntimeError, match="ended without sending its result"):
        list(fork_map(_square_or_fail, [7, 1], 1))  # exit code 0, result missing
    # the other worker's results still arrive while one is dead
    with pytest.raises(RuntimeError, match="exit code 9"):
        list(fork_map(_square_or_fail, [5] + [1] * 20, 2))
    gen = fork_map(_square_or_fail, [1] * 50, 2)
    assert next(gen) == 1
    gen.close()  # the consumer leaves early: the workers are killed, nothing hangs
