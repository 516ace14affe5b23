"""The command line never crashes and never loses work (issue 12).

Every user error ends in one line on stderr and exit 2; Ctrl-C stops within a
second or two with exit 130 and keeps what finished; two runs cannot write one
folder at once; JSON is strict.  A Hypothesis fuzzer throws generated argument
vectors at every subcommand, in-process and a sample in subprocesses.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
import types
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mrtm.cli import build_parser, main
from mrtm.model.outputs import dumps, strict
from mrtm.reference_impl.experiments import _claim

# a suite started in the background (nohup, `&`) hands its children an ignored
# SIGINT: the children these tests interrupt get the terminal's default back
from mrtm.tools.interrupts import as_at_a_terminal, interrupt_at

ROOT = Path(__file__).resolve().parents[1]
CORPUS = ROOT / "traces" / "corpus"
# The fuzzer may name the trace as an output too: it gets a copy, never the corpus file.
_CORPUS_TRACE = sorted(CORPUS.glob("printed-*deadlock*.json"))[0]
TRACE = str(Path(tempfile.mkdtemp(prefix="mrtm-fuzz-trace-")) / _CORPUS_TRACE.name)
shutil.copyfile(_CORPUS_TRACE, TRACE)
OK_CODES = {0, 1, 2, 130}
#: A bound against a hang, not a speed target: stops are measured at 0.3-0.8 s here
#: (the closing note of issue 12); a loaded machine may be slower.
STOP_BOUND = 15.0


def _mrtm(*args: str, **kw: object) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [sys.executable, "-m", "mrtm", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=as_at_a_terminal,
        **kw,  # type: ignore[arg-type]
    )


def _python(code: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        timeout=120,
        preexec_fn=as_at_a_terminal,
    )


def _loaded(pid: int, library: str) -> bool:
    try:
        # between fork and exec the child still maps the test process's libraries, and
        # a Ctrl-C sent then is lost with the old image
        started = b"mrtm" in Path(f"/proc/{pid}/cmdline").read_bytes()
        return started and library in Path(f"/proc/{pid}/maps").read_text()
    except OSError:
        return True  # no /proc here, or the process ended: do not wait for it


def _forked(pid: int) -> bool:
    try:
        return bool(Path(f"/proc/{pid}/task/{pid}/children").read_text().split())
    except OSError:
        return True  # no such file here: do not wait for it


def _interrupt(
    args: list[str],
    after: float,
    until: Path | Callable[[int], bool] | None = None,
    loaded: str | None = None,
) -> tuple[int, str, float]:
    """Ctrl-C ``after`` seconds, and then once ``until`` is there (a file that exists
    and is not empty, or ``until(pid)`` is true: a cold compile cache can make the
    first trial wait for its kernels); ``after`` counts from the moment the process
    has loaded the shared library ``loaded``, if given."""
    p = _mrtm(*args)
    deadline = time.monotonic() + 120
    while loaded is not None and time.monotonic() < deadline and not _loaded(p.pid, loaded):
        time.sleep(0.01)
    time.sleep(after)
    while until is not None and time.monotonic() < deadline and p.poll() is None:
        if until(p.pid) if callable(until) else until.exists() and until.stat().st_size > 0:
            break
        time.sleep(0.2)
    t = time.perf_counter()
    p.send_signal(signal.SIGINT)
    _, err = p.communicate(timeout=60)
    return p.returncode, err, time.perf_counter() - t


# ------------------------------------------------------------------ Ctrl-C


def test_ctrl_c_stops_simulate_within_seconds() -> None:
    code, err, took = _interrupt(["simulate", "--iterations", "50000000"], 3.0)
    assert code == 130 and took < STOP_BOUND
    assert err.strip().splitlines()[-1] == "mrtm simulate: interrupted (what finished is kept)"
    assert "Traceback" not in err and "Segmentation" not in err


@pytest.mark.untraced
def test_ctrl_c_keeps_finished_trials_and_a_rerun_resumes(tmp_path: Path) -> None:
    out = tmp_path / "out"
    args = ["reproduce", "--jobs", "2", "--trials", "400", "--out", str(out), "--no-plot"]
    code, err, took = _interrupt(args, 1.0, until=out / "trials.jsonl")
    assert code == 130 and took < STOP_BOUND, err
    assert "Traceback" not in err
    kept = (out / "trials.jsonl").read_text().splitlines()
    assert kept and all(json.loads(line)["profile"] == "authors" for line in kept)
    # a torn last line (as after kill -9) is dropped on resume, and the resume is said
    with (out / "trials.jsonl").open("a") as f:
        f.write('{"experiment": 1, "tri')
    size = (out / "trials.jsonl").stat().st_size
    # stopped once it has written a trial of its own, so after it said what it resumed
    grown = lambda _pid: (out / "trials.jsonl").stat().st_size > size  # noqa: E731
    code, err, _ = _interrupt(args, 1.0, until=grown)
    assert code == 130
    assert f"resumed {len(kept)} of 2400 trials" in err and "1 torn line(s) dropped" in err
    lines = (out / "trials.jsonl").read_text().splitlines()
    assert all(json.loads(line) for line in lines) and len(lines) >= len(kept)


@pytest.mark.untraced
def test_ctrl_c_stops_compare_without_waiting_for_its_queue() -> None:
    # compare's pool was closed, not terminated, on the way out: a Ctrl-C sent to mrtm
    # alone (kill -INT, an IDE's stop button) waited for every queued trial
    args = ["compare", "sound", "authors", "--no-check", "--trials", "400", "--jobs", "2"]
    # once the workers are forked (both rules' kernels loaded: a cold cache compiles)
    code, err, took = _interrupt(args, 1.0, until=_forked)
    assert code == 130 and took < STOP_BOUND, err
    assert err.strip().splitlines()[-1] == "mrtm compare: interrupted (what finished is kept)"
    assert "Traceback" not in err


@pytest.mark.parametrize("after", [0.0, 0.6, 2.4])
def test_ctrl_c_while_mrtm_starts_is_a_clean_stop(after: float) -> None:
    # the loading of the commands takes seconds on a slow machine; a Ctrl-C landing
    # inside a dataclass's generated code died of SIGINT (-2), one inside z3's
    # ctypes argument conversion was an "internal error", one inside a z3 query
    # was swallowed by z3 and the check went on.  Timed from the loading of pyexpat (networkx,
    # the first thing mrtm.model imports, loads it; coverage's start-up hook in site
    # does not): a Ctrl-C before that, while Python itself starts, is Python's.
    code, err, took = _interrupt(["check", "--profile", "sound"], after, loaded="pyexpat")
    assert code == 130 and took < STOP_BOUND, err
    assert err.strip().splitlines()[-1] == "mrtm check: interrupted (what finished is kept)"
    assert "Traceback" not in err


@pytest.mark.parametrize("calls", [700, 20_000, 150_000, 470_000, 556_834, 1_000_000])
def test_ctrl_c_at_a_given_python_call_of_check_is_a_clean_stop(calls: int) -> None:
    # moments counted in Python calls (a fixed hash seed: the same in every run), not
    # seconds: the start-up, the imports of networkx, numba and z3, the first z3
    # lemmas.  Where they were chosen, 470,000 and 556,834 landed in z3's ctypes
    # argument conversion (without mrtm._stop.is_interrupt's wrapped form, exit 70);
    # since the parsers stopped importing the checkers they land elsewhere, and
    # test_a_ctrl_c_that_a_library_wrapped_is_still_a_stop pins the wrapped form
    code, how, err = interrupt_at(calls, ["check", "--profile", "sound"])
    assert how == "ok", (code, how, err[-3000:])


def test_the_injector_never_counts_a_run_it_did_not_interrupt() -> None:
    assert interrupt_at(10**9, ["--version"])[:2] == ("0", "ended first")
    assert interrupt_at(20_000, ["--version"])[:2] == ("130", "ok")  # loading the commands


def test_a_ctrl_c_a_finalizer_swallows_while_mrtm_loads_is_still_a_stop() -> None:
    # the guard is installed before mrtm loads: the CI once pressed Ctrl-C 1.6 s into
    # start-up and the check ran on past the test's 60 s (a finalizer, llvmlite and z3
    # run many while numba and z3 load, had swallowed it: CPython only says "ignored")
    code = (
        "import builtins, sys, time\n"
        "from mrtm._stop import launch\n"
        "real = builtins.__import__\n"
        "class Cut:\n"
        "    def __del__(self):\n"
        "        raise KeyboardInterrupt\n"
        "def load(name, *a, **k):\n"
        "    if name == 'mrtm.cli':\n"
        "        builtins.__import__ = real\n"
        "        Cut()\n"
        "        time.sleep(2)\n"  # the seconds the commands take to load
        "    return real(name, *a, **k)\n"
        "builtins.__import__ = load\n"
        "sys.argv = ['mrtm', '--version']\n"
        "raise SystemExit(launch())\n"
    )
    r = _python(code)
    assert r.returncode == 130, r.stderr
    assert r.stderr.strip().splitlines() == ["mrtm: interrupted (what finished is kept)"]


def test_a_ctrl_c_an_import_swallows_is_raised_once_the_import_is_over(tmp_path: Path) -> None:
    # the CI pressed Ctrl-C as networkx loaded: CPython's _elementtree, importing
    # pyexpat beneath its own initialisation, cleared the KeyboardInterrupt, and
    # `mrtm check` ran to the end (exit 0).  A module that swallows everything while
    # it is imported stands for that C code: the Ctrl-C must still stop the command.
    (tmp_path / "swallower.py").write_text(
        "import os, signal, time\n"
        "try:\n"
        "    os.kill(os.getpid(), signal.SIGINT)\n"
        "    time.sleep(0.3)\n"
        "except BaseException:\n"
        "    pass\n"
    )
    code = (
        "import sys, time\n"
        "from mrtm._stop import guard_interrupts\n"
        "guard_interrupts()\n"
        f"sys.path.insert(0, {str(tmp_path)!r})\n"
        "try:\n"
        "    import swallower\n"
        "    time.sleep(2)\n"
        "    print('ran on')\n"
        "except KeyboardInterrupt:\n"
        "    print('stopped')\n"
    )
    r = _python(code)
    assert r.stdout.strip() == "stopped", (r.stdout, r.stderr)


def test_what_a_ctrl_c_leaves_half_built_is_collected_quietly() -> None:
    # fault injection found a z3 object whose __init__ the Ctrl-C cut: its finalizer
    # failed ("no attribute 'ctx'") while the interrupt unwound, before any handler ran
    code = (
        "import os, signal, time\n"
        "from mrtm._stop import guard_interrupts\n"
        "guard_interrupts()\n"
        "class Half:\n"
        "    def __init__(self):\n"
        "        os.kill(os.getpid(), signal.SIGINT)\n"
        "        time.sleep(5)\n"
        "        self.ctx = 1\n"
        "    def __del__(self):\n"
        "        self.ctx\n"
        "def build():\n"
        "    Half()\n"
        "try:\n"
        "    build()\n"
        "except KeyboardInterrupt:\n"
        "    print('stopped', flush=True)\n"
    )
    r = _python(code)
    assert r.returncode == 0 and r.stdout == "stopped\n"
    assert r.stderr == ""


def test_a_ctrl_c_that_a_library_wrapped_is_still_a_stop(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    import ctypes

    import mrtm.reference_impl.commands as commands

    def cut(args: object) -> int:
        raise ctypes.ArgumentError("argument 1: KeyboardInterrupt: ")

    monkeypatch.setattr(commands, "cmd_simulate", cut)
    assert main(["simulate", "--iterations", "5"]) == 130
    assert capsys.readouterr().err.strip() == "mrtm simulate: interrupted (what finished is kept)"


def test_a_ctrl_c_inside_a_z3_query_stops_the_check() -> None:
    import z3

    from mrtm.properties.z3ops import solve

    x = [z3.Int(f"x{i}") for i in range(60)]
    s = z3.Solver()
    s.add(z3.Distinct(x), *[z3.And(v >= 0, v < 59) for v in x])  # pigeonhole: hard
    ctrl_c = threading.Timer(0.5, lambda: os.kill(os.getpid(), signal.SIGINT))
    ctrl_c.start()
    t = time.perf_counter()
    try:
        answer = solve(s)  # z3 answers "unknown" to the SIGINT; solve raises it again
    except KeyboardInterrupt:
        assert time.perf_counter() - t < 30  # a bound against a hang, not a speed
        return
    ctrl_c.cancel()  # a CPU that answers within 0.5 s must not get a stray Ctrl-C
    pytest.fail(f"z3 answered {answer} before the Ctrl-C: the query is too easy here")


def test_ctrl_c_stops_check_and_leaves_no_process_behind() -> None:
    code, err, took = _interrupt(["check", "--profile", "sound"], 4.0)
    assert code == 130 and took < STOP_BOUND
    assert "Traceback" not in err


# ------------------------------------------------------------ one folder, one run


def test_a_second_run_into_the_same_folder_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    with _claim(tmp_path):
        code = main(["reproduce", "--trials", "1", "--iterations", "5", "--out", str(tmp_path)])
    err = capsys.readouterr().err
    assert code == 2 and "another mrtm run is writing there now" in err
    assert not (tmp_path / "trials.jsonl").exists()


# --------------------------------------------------------------------- JSON


def test_json_is_strict_and_dash_is_standard_output(capsys: pytest.CaptureFixture[str]) -> None:
    assert strict({"z": float("nan"), "v": [1.0, float("inf")]}) == {"z": None, "v": [1.0, None]}
    json.loads(dumps({"z": float("nan")}), parse_constant=lambda c: pytest.fail(c))
    code = main(["simulate", "--iterations", "20", "--json", "-"])
    cap = capsys.readouterr()
    assert code == 0
    doc = json.loads(cap.out, parse_constant=lambda c: pytest.fail(c))
    assert doc["config"]["iterations"] == 20 and "dist" in cap.err  # the table went to stderr


def test_outputs_are_checked_before_the_work(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    # The work itself must never start: each entry point fails the test if it is reached.
    # (the commands import them when they run: patched where they are defined)
    import mrtm.properties
    import mrtm.reference_impl.experiments as rx
    import mrtm.tools.compare as tc
    import mrtm.traces.format as tf

    def reached(*args: object, **kw: object) -> None:
        pytest.fail("the work started before its outputs were checked")

    monkeypatch.setattr(mrtm.properties, "check", reached)
    monkeypatch.setattr(rx, "run_experiments", reached)
    monkeypatch.setattr(tc, "compare_rules", reached)
    monkeypatch.setattr(tf, "load_trace", reached)
    blocker = tmp_path / "file"
    blocker.write_text("x")
    cases = [
        ["check", "--traces", str(blocker / "t")],
        ["check", "--json", str(tmp_path)],
        ["reproduce", "--out", str(blocker)],
        ["compare", "sound", "authors", "--json", str(blocker / "c.json")],
        ["replay", TRACE, "--json", str(blocker / "r.json")],
        ["trace", "export", "--itf", TRACE, "-o", str(blocker / "x.itf.json")],
    ]
    for argv in cases:
        assert main(argv) == 2, argv
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "Traceback" not in err, (argv, err)


def test_an_empty_rule_never_checks_the_default_profile(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["check", "--rule", ""]) == 2
    assert "empty rule name" in capsys.readouterr().err


@pytest.mark.untraced
def test_a_rule_in_the_current_folder_is_found(tmp_path: Path) -> None:
    (tmp_path / "myrules.py").write_text(
        "from mrtm.model import MERGE_RULES, MergeRule\n"
        "mine = MergeRule('mine', MERGE_RULES['sound'].merge, 'sound')\n"
    )
    (tmp_path / "badrules.py").write_text("x = 1 / 0\n")
    (tmp_path / "syntaxrules.py").write_text("def (:\n")
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    exe = str(Path(sys.executable).parent / "mrtm")
    cmd = [exe] if Path(exe).exists() else [sys.executable, "-m", "mrtm"]

    def run(*args: str) -> subprocess.CompletedProcess[str]:
        return subprocess.run([*cmd, *args], cwd=tmp_path, env=env, capture_output=True, text=True)

    ok = run("simulate", "--rule", "myrules:mine", "--iterations", "30")
    assert ok.returncode == 0, ok.stderr
    missing = run("simulate", "--rule", "myrules:nope")
    assert missing.returncode == 2 and "available=['mine']" in missing.stderr
    raising = run("simulate", "--rule", "badrules:x")
    assert raising.returncode == 2 and "ZeroDivisionError" in raising.stderr
    assert "line 1" in raising.stderr and "Traceback" not in raising.stderr
    syntax = run("check", "--rule", "syntaxrules:x")
    assert syntax.returncode == 2 and "SyntaxError" in syntax.stderr


# ------------------------------------------------------------------ the fuzzer

_NUMBERS = st.sampled_from(
    ["0", "1", "3", "-1", "2.5", "1e3", "nan", "inf", "-inf", "", "abc", "٣", str(10**12),
     str(10**30), "0x10", " 7", "1_000"]
)  # fmt: skip
_NAMES = st.sampled_from(
    ["sound", "authors", "nope", "", ":", "a:b", "./x.py:y", "mrtm.properties.examples:nothere",
     "mrtm.properties.examples:farther_keeps", "os:path", "é:ü", "mrtm:__version__"]
)  # fmt: skip


#: Counts that are small or invalid: a valid generated run stays short.
_SMALL = st.sampled_from(["1", "2", "0", "-3", "nan", "x", str(10**12)])


def _paths(tmp: Path) -> st.SearchStrategy[str]:
    blocker = tmp / "file"
    return st.sampled_from(
        ["-", str(tmp), str(blocker / "x.json"), "/proc/version/x", "/proc/out.json",
         str(tmp / "ünïcødé" / "o.json"), str(tmp / "o.png"),
         str(tmp / "o.jpg"), "", str(blocker), TRACE, str(tmp / "missing" / "t.json")]
    )  # fmt: skip


def _argv(tmp: Path) -> st.SearchStrategy[list[str]]:
    p = _paths(tmp)
    n = _NUMBERS
    # Heavy commands always get one bad value, so a valid run never starts a long job;
    # their valid runs are tested above and in the command tests.
    bad_budget = st.sampled_from(["nan", "-1", "0", "inf", "x"])
    return st.one_of(
        st.tuples(
            st.just("simulate"),
            st.lists(
                st.one_of(
                    st.tuples(st.just("--iterations"), _SMALL),
                    st.tuples(
                        st.sampled_from(
                            ["--robots", "--treasures", "--seed", "--expiration", "--frames"]
                        ),
                        n,
                    ),
                    st.tuples(st.sampled_from(["--range", "--energy"]), n),
                    st.tuples(st.sampled_from(["--profile", "--rule"]), _NAMES),
                    st.tuples(st.sampled_from(["--json", "--links", "--render"]), p),
                    st.tuples(st.just("--engine"), st.sampled_from(["fast", "model", "gpu"])),
                ),
                max_size=4,
            ).map(lambda xs: [("--iterations", "3"), *xs]),
        ),
        st.tuples(
            st.just("reproduce"),
            st.lists(
                st.one_of(
                    st.tuples(st.sampled_from(["--trials", "--jobs", "--seed"]), n),
                    st.tuples(
                        st.just("--experiments"), st.sampled_from(["1", "7", "all", "", "1,x"])
                    ),
                    st.tuples(st.sampled_from(["--out", "--json"]), p),
                    st.tuples(st.sampled_from(["--profile", "--rule"]), _NAMES),
                ),
                max_size=3,
            ).map(lambda xs: [*xs, ("--iterations", "0")]),
        ),
        st.tuples(
            st.just("check"),
            st.lists(
                st.one_of(
                    st.tuples(st.sampled_from(["--profile", "--rule"]), _NAMES),
                    st.tuples(st.sampled_from(["--json", "--junit", "--traces"]), p),
                    st.tuples(st.just("--expiration"), n),
                    st.tuples(st.just("--settings"), st.sampled_from(["ci", "dev", "zzz"])),
                ),
                max_size=3,
            ).flatmap(lambda xs: bad_budget.map(lambda b: [*xs, ("--budget", b)])),
        ),
        st.tuples(
            st.just("compare"),
            st.tuples(_NAMES, _NAMES).flatmap(
                lambda ab: st.lists(
                    st.one_of(
                        st.tuples(
                            st.sampled_from(["--trials", "--iterations", "--jobs", "--seed"]), n
                        ),
                        st.tuples(st.sampled_from(["--json", "--traces"]), p),
                    ),
                    max_size=2,
                ).flatmap(
                    lambda xs: bad_budget.map(
                        lambda b: [("", ab[0]), ("", ab[1]), *xs, ("--budget", b)]
                    )
                )
            ),
        ),
        st.tuples(
            st.just("replay"),
            st.tuples(
                p,
                st.lists(
                    st.one_of(
                        st.tuples(
                            st.sampled_from(["--world"]), st.sampled_from(["model", "sim", "moon"])
                        ),
                        st.tuples(st.sampled_from(["--json", "--render", "--trace-out"]), p),
                        st.tuples(
                            st.sampled_from(["--iterations", "--frames", "--max-rows"]), _SMALL
                        ),
                        st.tuples(st.just("--seed"), n),
                        st.tuples(st.sampled_from(["--rule", "--profile"]), _NAMES),
                    ),
                    max_size=3,
                ),
            ).map(
                lambda t: [
                    ("", t[0]),
                    ("--iterations", "20"),
                    ("--frames", "2"),
                    ("--quiet", ""),
                    *t[1],
                ]
            ),
        ),
        st.tuples(
            st.just("shrink"),
            st.tuples(
                p,
                st.lists(
                    st.one_of(
                        st.tuples(st.just("-o"), p),
                        st.tuples(st.just("--mode"), st.sampled_from(["fair", "all", "none"])),
                        st.tuples(st.just("--rule"), _NAMES),
                        st.tuples(st.just("--budget"), bad_budget),
                    ),
                    max_size=2,
                ),
            ).map(lambda t: [("", t[0]), ("--budget", "0.05"), *t[1]]),
        ),
        st.tuples(
            st.just("trace"),
            st.one_of(
                st.tuples(st.just("show"), p).map(lambda t: [("", t[0]), ("", t[1])]),
                st.tuples(st.just("validate"), p).map(lambda t: [("", t[0]), ("", t[1])]),
                st.tuples(st.just("export"), p, p).map(
                    lambda t: [("", t[0]), ("--itf", t[1]), ("-o", t[2])]
                ),
                st.tuples(st.just("import"), p, p).map(
                    lambda t: [("", t[0]), ("", t[1]), ("-o", t[2])]
                ),
                st.just([("", "corpus"), ("--budget", "nan")]),
                st.just([("", "nope")]),
            ),
        ),
    ).map(lambda cmd: [cmd[0], *(tok for pair in cmd[1] for tok in _tokens(pair))])


def _tokens(pair: tuple[str, str]) -> list[str]:
    """``("", v)``: a positional ``v``; ``("--quiet", "")``: a bare flag; else flag, value."""
    flag, value = pair
    if not flag:
        return [value] if value else []
    if flag == "--quiet":
        return [flag]
    return [flag, value]


#: Generated invocations per run, the default one included (issue 12: >= 1,000 per CI run).
FUZZ_CASES = 1000
#: Of which coverage sees the first (the tracer makes each case 2-3x slower).
TRACED = 150
COUNT = {"in_process": 0}


@pytest.fixture(scope="module")
def fuzz_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    d = tmp_path_factory.mktemp("fuzz")
    (d / "file").write_text("a regular file\n")
    return d


def _tree_digest() -> str:
    h = hashlib.sha256()
    for f in sorted((ROOT / "traces").rglob("*.json")):
        h.update(f.name.encode() + f.read_bytes())
    return h.hexdigest()


@pytest.mark.parametrize("cases", [FUZZ_CASES])
def test_the_fuzzer_runs_every_subcommand_in_process(
    fuzz_dir: Path,
    capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
    cases: int,
    traced_cases: Any,
) -> None:
    monkeypatch.chdir(fuzz_dir)  # default outputs (traces-out/, ...) land here
    before = _tree_digest()
    seen: set[str] = set()
    COUNT["in_process"] = 0
    tick = traced_cases(TRACED)  # coverage sees the first ones; all are run
    parser = build_parser()  # built once: 10 ms a case, half of the fuzzer's time

    @settings(
        max_examples=cases,
        deadline=None,
        derandomize=True,
        database=None,
        suppress_health_check=list(HealthCheck),
    )
    @given(_argv(fuzz_dir))
    def one(argv: list[str]) -> None:
        tick()
        t = time.perf_counter()
        code = main(argv, parser)
        cap = capsys.readouterr()
        COUNT["in_process"] += 1
        seen.add(argv[0])
        assert code in OK_CODES, (argv, code, cap.err)
        assert "Traceback" not in cap.err and "internal error" not in cap.err, (argv, cap.err)
        if code == 2:
            assert cap.err.strip().count("\n") == 0, (argv, cap.err)  # one line
        assert time.perf_counter() - t < 120, argv  # a hang, not a speed target

    one()
    assert _tree_digest() == before  # nothing of the checkout was written
    assert COUNT["in_process"] >= cases
    assert seen == {"simulate", "reproduce", "check", "compare", "replay", "shrink", "trace"}
    print(f"CLI fuzz: {COUNT['in_process']} generated invocations in process, 0 tracebacks")


@pytest.mark.parametrize(
    "argv",
    [
        ["simulate", "--iterations", "nan"],
        ["simulate", "--links", "/proc/self/mem"],
        ["reproduce", "--out", "/proc/version/x"],
        ["check", "--rule", "", "--budget", "inf"],
        ["compare", "sound", "é:ü"],
        ["replay", "/proc/nonexistent/t.json"],
        ["trace", "export", "--itf", TRACE, "-o", "/proc/x.json"],
        ["shrink", TRACE, "--budget", "nan"],
    ],
)
def test_a_sample_in_subprocesses(argv: list[str]) -> None:
    p = subprocess.run(
        [sys.executable, "-m", "mrtm", *argv], capture_output=True, text=True, timeout=60
    )
    assert p.returncode == 2, (argv, p.stderr)
    assert p.stderr.count("\n") == 1 and "Traceback" not in p.stderr, p.stderr


@pytest.mark.untraced
@pytest.mark.parametrize(
    "argv, code, needle",
    [
        (["simulate", "--iterations", "3", "--json", ""], 2, "an empty file name"),
        (["simulate", "--iterations", "3", "--rule", "mrtm:__version__"], 2,
         "a rule must be a mrtm.model.Profile or MergeRule"),
        # the corpus file itself (read only: the output is stdout), not the fuzzer's
        # copy, which a fuzzed invocation may have overwritten as an output
        (["trace", "export", "--itf", str(_CORPUS_TRACE), "-o", "-"], 0, '"format": "ITF"'),
        (["replay", str(CORPUS / "printed-no_double_pick.json"), "--world", "sim",
          "--iterations", "20", "--trace-out", "SMALL"], 2,
         "not violated in the simulator; no run to save"),
        # a budget that runs out in the first pass: not 1-minimal, said so, exit 0
        (["shrink", str(CORPUS / "printed-no_permanent_deadlock-sim-run.json"), "--budget",
          "0.05", "-o", "SMALL"], 0, "budget reached, not minimal"),
    ],
)  # fmt: skip
def test_invocations_the_fuzzer_may_not_draw(
    argv: list[str], code: int, needle: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Invocations a fuzzer run may not draw (it draws 1,000 of many more), pinned."""
    argv = [str(tmp_path / "small.json") if a == "SMALL" else a for a in argv]
    got = main(argv)
    cap = capsys.readouterr()
    assert got == code, (argv, cap.err)
    assert needle in (cap.err if code else cap.out) and "Traceback" not in cap.err
    if code == 2:
        assert cap.err.count("\n") == 1


def test_odd_link_files_end_in_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    cases = {
        "latin1.json": "[[[0, 1]]] é".encode("latin-1"),
        "deep.json": b"[" * 100_000 + b"]" * 100_000,
        "empty.json": b"",
    }
    for name, data in cases.items():
        (tmp_path / name).write_bytes(data)
        code = main(["simulate", "--iterations", "3", "--links", str(tmp_path / name)])
        err = capsys.readouterr().err
        assert code == 2, name
        assert err.count("\n") == 1 and "Traceback" not in err, (name, err)


def _raised_again(make: Callable[[], object]) -> None:
    """The Ctrl-C that ``make()``'s finalizer swallows reaches the main thread soon.

    As at a terminal: a suite started in the background (nohup, ``&``) runs with
    SIGINT ignored, and then CPython's ``interrupt_main`` does nothing (the CI of a
    fresh clone run so failed here)."""
    deadline = time.monotonic() + 30
    before = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        with pytest.raises(KeyboardInterrupt):
            make()
            while time.monotonic() < deadline:
                time.sleep(0.01)
    finally:
        signal.signal(signal.SIGINT, before)


def test_after_ctrl_c_finalizer_noise_is_dropped_and_the_rest_kept() -> None:
    from mrtm import _stop
    from mrtm._stop import quiet_finalizers

    seen = []
    saved, sys.__unraisablehook__ = sys.__unraisablehook__, seen.append
    old_hook = sys.unraisablehook
    try:
        quiet_finalizers()

        class Half:
            def __del__(self) -> None:
                raise AttributeError("no ctx: built half-way when Ctrl-C landed")

        Half()  # its finalizer's error is dropped
        assert seen == []

        def other() -> None: ...

        sys.unraisablehook(
            types.SimpleNamespace(object=other, exc_type=ValueError, exc_value=ValueError())
        )
        assert len(seen) == 1  # anything that is not a finalizer still reaches stderr

        # a Ctrl-C swallowed in a finalizer is raised again in the main thread, after
        # the hook has returned (raised in the hook, it would be lost once more)
        class Cut:
            def __del__(self) -> None:
                raise KeyboardInterrupt

        _raised_again(Cut)
        assert len(seen) == 1

        # z3's finalizers call ctypes, which wraps a Ctrl-C landing in its argument
        # conversion (seen by fault injection: the check then ran on)
        import ctypes

        class Wrapped:
            def __del__(self) -> None:
                raise ctypes.ArgumentError("argument 1: KeyboardInterrupt: ")

        _raised_again(Wrapped)
        assert len(seen) == 1
    finally:
        sys.__unraisablehook__ = saved
        sys.unraisablehook = old_hook
        _stop._INTERRUPTED[0] = False
