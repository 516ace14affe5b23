"""The compiled engine gives results identical to the model-driven simulator.

The engine's rules are compiled from their definitions in model/ (mrtm.model.codegen,
mrtm.reference_impl.kernels), its physics is the simulator's (reference_impl/physics.py):
these tests are what licenses `mrtm reproduce`, `simulate` and `compare` to use it, for
every built-in profile, every alternative and users' rules.
"""

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mrtm.model import EXPIRY_RULES, MergeRule, Profile, Schedule
from mrtm.model.codegen import UncompilableRule
from mrtm.model.rules import PROFILES
from mrtm.properties.examples import farther_keeps, sound_copy
from mrtm.reference_impl import kernels
from mrtm.reference_impl.config import SimConfig
from mrtm.reference_impl.fast import simulate_fast
from mrtm.reference_impl.sim import simulate_model

ALL_PROFILES = sorted(PROFILES)
USER_RULES = {
    "farther_keeps": farther_keeps,
    "sound_copy": Profile("sound_copy", EXPIRY_RULES["sound"], sound_copy, sound_copy.doc),
}


def assert_identical(config, schedule=None):
    a = simulate_fast(config, schedule)
    b = simulate_model(config, schedule)
    assert (a.own_tasks == b.own_tasks).all()
    assert a.metrics == b.metrics
    assert a.energies == b.energies
    assert a.final_state == b.final_state
    return a


# The model-driven simulator is plain Python (~6 ms an iteration, several times that
# under coverage): the default run checks each profile and each kind of expiration
# once, on runs long enough to complete treasures; the other pairs, and the full
# 900-iteration runs, are slow.
_PAPER_DEFAULT = {("authors", 300), ("sound", None), ("printed", 20)}


@pytest.mark.untraced
@pytest.mark.parametrize(
    "profile, expiration, iterations",
    [
        pytest.param(p, e, n, marks=() if n < 900 else pytest.mark.slow)
        for p in ["printed", "authors", "sound"]
        for e in [300, None, 20]
        for n in ([300, 900] if (p, e) in _PAPER_DEFAULT else [900])
    ],
)
def test_engine_equals_model_on_paper_world(profile, expiration, iterations):
    r = assert_identical(
        SimConfig(profile=profile, expiration=expiration, iterations=iterations, seed=11)
    )
    assert r.metrics["treasure"] > 0  # the run did something


@pytest.mark.untraced
@pytest.mark.parametrize("iterations", [300, pytest.param(600, marks=pytest.mark.slow)])
@pytest.mark.parametrize("profile", ["lww", "cbaa", "lease", "authors_noexp"])
def test_engine_equals_model_for_the_alternatives(profile, iterations):
    r = assert_identical(SimConfig(profile=profile, expiration=20, iterations=iterations, seed=12))
    assert r.metrics["treasure"] > 0


@pytest.mark.untraced
@pytest.mark.parametrize("iterations", [250, pytest.param(600, marks=pytest.mark.slow)])
@pytest.mark.parametrize("name", sorted(USER_RULES))
def test_engine_equals_model_for_user_rules(name, iterations):
    config = SimConfig(
        profile=name, rule=USER_RULES[name], expiration=20, iterations=iterations, seed=13
    )
    assert_identical(config)


def test_a_user_rule_under_another_name_runs_the_same_as_the_builtin():
    kw = dict(iterations=2000, seed=21)
    mine = simulate_fast(SimConfig(profile="mine", rule=USER_RULES["sound_copy"], **kw))
    builtin = simulate_fast(SimConfig(profile="sound", **kw))
    assert mine.metrics == builtin.metrics
    assert (mine.own_tasks == builtin.own_tasks).all()


@pytest.mark.untraced
@pytest.mark.parametrize("iterations", [300, pytest.param(900, marks=pytest.mark.slow)])
def test_engine_equals_model_full_connectivity_and_two_treasures(iterations):
    r = assert_identical(
        SimConfig(profile="authors", n_treasures=2, sensing_range=5.0, iterations=iterations,
                  seed=3)
    )  # fmt: skip
    assert r.metrics["treasure"] > 0


@pytest.mark.untraced
@pytest.mark.parametrize(
    "iterations, initial_energy",
    # little energy: the first robots die within 200 iterations (with 10, after ~950)
    [(200, 2.0), pytest.param(1000, 10.0, marks=pytest.mark.slow)],
)
def test_engine_equals_model_through_death_and_charger_queues(iterations, initial_energy):
    # many robots, low range: chargers queue up and some robots run out of energy
    config = SimConfig(
        profile="authors",
        n_robots=6,
        n_treasures=2,
        sensing_range=0.3,
        expiration=50,
        iterations=iterations,
        seed=5,
        initial_energy=initial_energy,
    )
    r = assert_identical(config)
    assert r.metrics["wait"] > 0
    dead = [k for k, rs in enumerate(r.final_state.robots) if not rs.alive]
    assert dead
    # the death path is the model's: a dead robot's own receipt keeps its places
    assert all(r.final_state.own(k).task.name == "DEAD" for k in dead)


def _generated(profile, n, t, rng, exp, seed):
    assert_identical(
        SimConfig(
            profile=profile,
            n_robots=n,
            n_treasures=t,
            sensing_range=rng,
            expiration=exp,
            iterations=250,
            seed=seed,
        )
    )


_CONFIGS = dict(
    profile=st.sampled_from(ALL_PROFILES),
    n=st.integers(1, 6),
    t=st.integers(1, 5),
    rng=st.sampled_from([0.0, 0.2, 0.5, 1.5]),
    exp=st.sampled_from([None, 0, 5, 60]),
    seed=st.integers(0, 10_000),
)


# Each new (profile, robots, treasures) compiles its kernels (6-15 s cold), so the
# default suite draws the authors' 5 robots and 5 treasures, whose kernels the
# profile tests compile anyway, derandomized; the slow suite draws thirty of
# everything, at random.
@pytest.mark.untraced
@settings(
    max_examples=4, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow]
)
@given(**{**_CONFIGS, "n": st.just(5), "t": st.just(5)})
def test_engine_equals_model_generated(profile, n, t, rng, exp, seed):
    _generated(profile, n, t, rng, exp, seed)


@pytest.mark.slow
@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(**_CONFIGS)
def test_engine_equals_model_generated_many(profile, n, t, rng, exp, seed):
    _generated(profile, n, t, rng, exp, seed)


@pytest.mark.untraced
def test_engine_equals_model_with_imposed_link_schedule():
    schedule = [[(0, 1), (2, 3)]] * 100 + [[]] * 200 + [[(0, 1), (1, 2), (2, 3), (3, 4)]]
    # 350 iterations: every row of the schedule, then its last row held past its end
    assert_identical(SimConfig(profile="authors", iterations=350, seed=8), schedule)
    assert_identical(SimConfig(profile="sound", iterations=350, seed=8), schedule)


# ------------------------------------------------------------------ compilation


def _merge_with_python_if(ops, a, b, i, j, now):
    out = []
    for ra, rb in zip(a, b, strict=True):
        if ra.timestamp < rb.timestamp:  # a Python `if` on receipt data: not traceable
            out.append(rb)
        else:
            out.append(ra)
    s = Schedule(tuple(out))
    return s, s


BRANCHY = Profile(
    "branchy",
    EXPIRY_RULES["sound"],
    MergeRule("branchy", _merge_with_python_if, "newer wins, written with a Python if"),
    "test rule",
)


def test_an_uncompilable_rule_is_named_and_still_runs_in_the_model_simulator():
    config = SimConfig(profile="branchy", rule=BRANCHY, iterations=50, seed=3)
    with pytest.raises(UncompilableRule, match=r"Python .*ops\.ite"):
        simulate_fast(config)
    assert simulate_model(config).metrics["dist"] > 0


def test_a_receipt_about_another_robot_is_reported():
    def cross(ops, a, b, i, j, now):
        s = a.replace(0, ops.ite(a[0].timestamp < b[1].timestamp, a[0], b[1]))
        return s, b

    rule = Profile("cross", EXPIRY_RULES["sound"], MergeRule("cross", cross, ""), "")
    with pytest.raises(UncompilableRule, match="receipts about robots 0 and 1"):
        kernels.generate(rule, SimConfig(rule=rule, profile="cross").params)


@pytest.mark.untraced
def test_generated_source_is_deterministic_and_shared_by_pairs_when_the_rule_ignores_them():
    params = SimConfig(profile="authors").params
    a = kernels.generate(PROFILES["authors"], params)
    assert a == kernels.generate(PROFILES["authors"], params)
    # the authors' merge does not know who merges: one program for all 20 pairs
    assert a.count("Program(") == 5 + 1
    sound = kernels.generate(PROFILES["sound"], params)
    assert sound.count("Program(") == 5 + 20
    # the task state machine and heartbeat do not depend on the rule: one module for all
    assert kernels.generate_world(params).count("Program(") == 5 + 5
    assert kernels.compile_profile(PROFILES["lww"], params).turn is (
        kernels.compile_profile(PROFILES["cbaa"], params).turn
    )


def _warm_cache(config: SimConfig, dest: Path) -> list[Path]:
    """The two generated modules of ``config``'s run and their machine code, copied from
    this process's kernel cache into ``dest``: a process using ``dest`` loads them
    instead of compiling them (16 s).  Returns the copied modules."""
    kern = kernels.compile_profile(config.protocol, config.params)
    modules = sorted({kern.path, Path(kern.turn.py_func.__globals__["__file__"])})
    (dest / "__pycache__").mkdir(parents=True)
    for f in modules:
        shutil.copy2(f, dest / f.name)
        for c in sorted((f.parent / "__pycache__").glob(f"{f.stem}.*")):
            shutil.copy2(c, dest / "__pycache__" / c.name)
    return [dest / f.name for f in modules]


@pytest.mark.untraced
def test_the_cached_module_is_never_read_back(tmp_path):
    # Whatever is in the cache file, the engine runs the source generated from model/:
    # a tampered file is rewritten, and the results are right.
    env = {**os.environ, "MRTM_CACHE_DIR": str(tmp_path)}
    files = _warm_cache(SimConfig(profile="lww", iterations=400, seed=4), tmp_path / "kernels")
    code = (
        "import json;from mrtm.reference_impl.fast import simulate_fast;"
        "from mrtm.reference_impl.config import SimConfig;"
        "r=simulate_fast(SimConfig(profile='lww', iterations=400, seed=4));"
        "print(json.dumps(r.metrics))"
    )
    first = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
    assert first.returncode == 0, first.stderr
    # the run's modules are these two: the rule's steps and the rule-independent ones
    assert sorted((tmp_path / "kernels").glob("mrtm_kernels_*.py")) == files
    originals = [f.read_text() for f in files]
    for f in files:
        f.write_text("raise SystemExit('tampered file executed')\n")
    again = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
    assert again.returncode == 0, again.stderr
    assert json.loads(again.stdout) == json.loads(first.stdout)
    assert [f.read_text() for f in files] == originals


@pytest.mark.untraced
def test_runs_are_deterministic_across_processes_and_hash_seeds():
    code = (
        "import json;from mrtm.reference_impl.fast import simulate_fast;"
        "from mrtm.reference_impl.config import SimConfig;"
        "r=simulate_fast(SimConfig(iterations=1000, seed=42));"
        "print(json.dumps([r.metrics, r.energies, r.own_task_strings()[-1]]))"
    )
    outs = set()
    for hs in ("0", "12345"):
        env = {**os.environ, "PYTHONHASHSEED": hs}
        outs.add(
            subprocess.run(
                [sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True
            ).stdout
        )
    assert len(outs) == 1
    here = simulate_fast(SimConfig(iterations=1000, seed=42))
    assert json.loads(outs.pop()) == [here.metrics, here.energies, here.own_task_strings()[-1]]


def test_kernel_cache_names_come_from_the_sources_as_imported(monkeypatch):
    """A source edited while a process runs must not rename the cache of the code that
    process loaded: the digests are read at import, not at the first compile."""
    from pathlib import Path

    from mrtm.reference_impl import kernels

    before = kernels._fingerprint()
    monkeypatch.setattr(Path, "read_bytes", lambda self: b"# edited after import\n")
    assert kernels._fingerprint() == before


@st.composite
def _crowds(draw):  # type: ignore[no-untyped-def]
    """Robots in a square of ``spread`` ranges (1 to 1,000), some of them coincident."""
    sense = draw(st.sampled_from([0.0, 1e-9, 0.05, 0.5, 3.0]))
    spread = draw(st.sampled_from([1.0, 3.0, 10.0, 1000.0])) * max(sense, 1e-3)
    at = st.floats(-spread / 2, spread / 2, allow_nan=False)
    points = draw(st.lists(st.tuples(at, at), min_size=0, max_size=60))
    return points + points[: draw(st.integers(0, 3))], sense


@settings(max_examples=300, deadline=None, derandomize=True)
@given(_crowds())
def test_the_cell_search_finds_exactly_the_linked_pairs(crowd):
    """The engine's neighbour search (cells of the sensing range) gives the same link
    set as testing every pair with the model's Check Connectivity, and the neighbour
    lists in ascending id order: crowds from one to a thousand ranges wide, coincident
    robots, a range of 0."""
    import numpy as np

    from mrtm.model.connectivity import linked
    from mrtm.reference_impl.engine import adjacency, pairs_in_range

    pts, sense = crowd
    n = len(pts)
    poses = np.zeros((3, n))
    for i, (x, y) in enumerate(pts):
        poses[0, i], poses[1, i] = x, y
    want = sorted(
        (a, b) for a in range(n) for b in range(a + 1, n) if linked(*pts[a], *pts[b], sense)
    )
    pairs = np.empty((2, 2), np.int64)  # too small on purpose: counted, not written
    m = pairs_in_range(poses, sense, np.empty(n, np.int64), np.empty(n, np.int64), pairs)
    assert m == len(want)
    pairs = np.empty((max(m, 1), 2), np.int64)
    m = pairs_in_range(poses, sense, np.empty(n, np.int64), np.empty(n, np.int64), pairs)
    assert sorted(map(tuple, pairs[:m].tolist())) == want
    start, nbr = np.zeros(n + 1, np.int64), np.empty(max(2 * m, 1), np.int64)
    adjacency(n, pairs, m, start, nbr)
    for i in range(n):
        mine = sorted([b for a, b in want if a == i] + [a for a, b in want if b == i])
        assert nbr[start[i] : start[i + 1]].tolist() == mine


def test_too_many_robots_for_the_compiled_engine_is_one_line(capsys):
    """Kernels past MAX_KERNEL_INSTRUCTIONS would compile for hours: refused before
    any work, in one line that says why and what to do.  sound is traced per pair
    (N^3) and stops near 21 robots; authors never looks at who merges (N^2)."""
    from mrtm.cli import main
    from mrtm.model import ConfigError, Params

    def size(profile: str, n: int) -> int:
        return kernels.kernel_size(PROFILES[profile], Params(n_robots=n))

    assert size("sound", 22) > kernels.MAX_KERNEL_INSTRUCTIONS > size("sound", 20)
    assert size("authors", 60) < kernels.MAX_KERNEL_INSTRUCTIONS
    with pytest.raises(ConfigError, match="too many for the compiled engine"):
        simulate_fast(SimConfig(profile="sound", n_robots=22, iterations=1))
    assert main(["simulate", "--profile", "sound", "--robots", "22", "--iterations", "1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--engine model" in err[0], err
    # a swarm is refused at once, without a trace
    with pytest.raises(ConfigError, match="over"):
        kernels.check_size(PROFILES["authors"], Params(n_robots=1000))


def test_a_rule_blind_to_who_merges_is_traced_once_for_all_pairs():
    """authors, printed and lww never look at i and j: one trace serves every pair,
    and it is the very program each pair's own trace gives.  sound looks (own receipts
    kept), and so does a rule that only writes j into a receipt, looking at nothing."""
    from mrtm.model import MergeRule, Receipt, Schedule

    for name in ("authors", "printed", "lww", "sound"):
        cases = kernels._merge_cases(PROFILES[name], 4)
        assert cases == [(p, kernels._merge_body(PROFILES[name], 4, *p)) for p, _ in cases]
        assert (len({prog for _, prog in cases}) == 1) == (name != "sound"), name

    def stamps_partner(ops, a, b, i, j, now):  # type: ignore[no-untyped-def]
        r = a[0]
        mark = Receipt(r.task, j, r.robot_id, r.prev_location, r.timestamp, r.priority, r.distance)
        return Schedule((mark,) + tuple(a)[1:]), b

    sneaky = Profile("sneaky", EXPIRY_RULES["sound"], MergeRule("sneaky", stamps_partner, ""), "")
    assert len({prog for _, prog in kernels._merge_cases(sneaky, 3)}) > 1
