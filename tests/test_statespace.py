"""The compiled state-space explorer equals the Python explorer, state for state.

:func:`mrtm.reference_impl.statespace.explore_space` steps the kernels derived from
the model; :class:`mrtm.properties.iteration.IterationModel` steps the model itself.
Under the same time abstraction (:func:`mrtm.properties.explore.abstract_key`), the
two breadth-first searches must find the same states, level by level, through the
same number of transitions, and every path the compiled search records must replay
in the model to the state it claims.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from mrtm.model import Params
from mrtm.model.rules import PROFILES
from mrtm.properties.explore import abstract_key, reachable
from mrtm.properties.iteration import IterationModel, Scenario, distance_table
from mrtm.properties.monitors import Ghost
from mrtm.reference_impl.config import STANDARD_DISTANCES
from mrtm.reference_impl.statespace import (
    MAX_ROBOTS,
    PINNED,
    explore_space,
    pinned_spaces,
    space_key,
    standard_params,
    standard_table,
)


def _params(n: int, threshold: int | None, **kw: float) -> Params:
    kw.setdefault("alpha", 0.0)
    kw.setdefault("gamma", 0.0)
    return Params(n_robots=n, n_treasures=1, n_chargers=1, expiration=threshold, **kw)


def _rows(n: int) -> tuple[tuple[tuple[int, float], ...], ...]:
    return distance_table(n, [[1.0], [0.5], [1.0], [0.75]][:n])


def python_space(profile: str, n: int, threshold: int, max_depth: int | None, max_silent: int = 1):
    """The Python explorer, monitor-free: (keys in discovery order, levels, transitions)."""
    scenario = Scenario("t", _params(n, threshold), _rows(n), max_silent=max_silent)
    im = IterationModel.of(PROFILES[profile], scenario)
    abstract = abstract_key(threshold, 0, 0)
    ghost = Ghost(idle_wait=(0,) * n, busy=(False,) * n)
    order, levels, transitions = reachable(im, lambda s: abstract(s, ghost)[0], max_depth)
    return order, levels, transitions, im


def compiled(profile: str, n: int, threshold: int, **kw):
    return explore_space(PROFILES[profile], _params(n, threshold), _rows(n), **kw)


@pytest.mark.parametrize(
    ("profile", "n", "threshold", "depth"),
    [("sound", 2, 1, None), ("printed", 2, 1, None), ("sound", 3, 1, 2), ("sound", 2, 2, None)],
)
def test_same_states_levels_and_transitions(profile, n, threshold, depth):
    order, levels, transitions, _ = python_space(profile, n, threshold, depth)
    sp = compiled(profile, n, threshold, max_depth=depth)
    assert sp.levels == levels
    assert sp.transitions == transitions
    assert sp.states == len(order)
    # the same states in the same order (the environment choices are taken alike)
    assert [sp.key(i) for i in range(sp.states)] == order
    assert sp.exhausted == (depth is None)


def test_silent_rows_borrow_their_twins_leaves():
    """A row with silent robots is not stepped when its twin (no one silent) is in the
    same chunk: its successors are the twin's leaves on the links that leave the silent
    robots out.  Both robots of a pair silent at once, to depth 4 (rows with two silent
    are stepped from depth 2), equal the model's; one of three is silent in the trio's
    test above."""
    order, levels, transitions, _ = python_space("sound", 2, 1, 4, 2)
    sp = compiled("sound", 2, 1, max_depth=4, max_silent=2)
    assert (sp.levels, sp.transitions) == (levels, transitions)
    assert [sp.key(i) for i in range(sp.states)] == order
    silent = [sum(sp.key(i)[h][5] for h in range(2)) for i in range(sp.states)]
    assert max(silent) == 2


@pytest.mark.slow
@pytest.mark.parametrize("profile", sorted(PROFILES))
@pytest.mark.parametrize(("n", "threshold", "depth"), [(2, 1, None), (2, 2, None), (3, 2, 2)])
def test_same_states_every_profile(profile, n, threshold, depth):
    order, levels, transitions, _ = python_space(profile, n, threshold, depth)
    sp = compiled(profile, n, threshold, max_depth=depth)
    assert (sp.levels, sp.transitions) == (levels, transitions)
    assert [sp.key(i) for i in range(sp.states)] == order


def test_paths_replay_in_the_model():
    sp = compiled("sound", 3, 1, max_depth=3)
    _, _, _, im = python_space("sound", 3, 1, 0)
    key = abstract_key(1, 0, 0)
    ghost = Ghost(idle_wait=(0,) * 3, busy=(False,) * 3)
    for index in range(0, sp.states, max(1, sp.states // 40)):
        s = im.init_states()[0]
        for e in sp.path(index):
            s = im.next_state(s, e)
        assert key(s, ghost)[0] == sp.key(index)


def test_trio_exhausts_and_is_deterministic():
    a = compiled("sound", 3, 1)
    b = compiled("sound", 3, 1)
    assert a.exhausted and not a.capped
    assert a.levels[-1] == a.levels[-2] == a.states
    assert (a.rows == b.rows).all() and a.transitions == b.transitions


def test_edges_cover_every_transition():
    sp = compiled("sound", 2, 1, edges=True)
    assert sp.edges is not None
    src, env, dst = sp.edges
    assert len(src) == sp.transitions
    assert set(range(1, sp.states)) <= set(dst.tolist())
    assert (src < sp.states).all() and (dst < sp.states).all()
    # every first discovery is one of the recorded edges
    recorded = set(zip(src.tolist(), env.tolist(), dst.tolist(), strict=True))
    for i in range(1, sp.states):
        assert (int(sp.parent[i]), int(sp.via[i]), i) in recorded


def test_state_budget_caps_the_search():
    sp = compiled("sound", 3, 1, max_states=500)
    assert sp.capped and not sp.exhausted
    assert 500 < sp.states < 500 + 200  # stops before expanding once over budget


def test_ctrl_c_keeps_what_was_found():
    calls = []

    def progress(states: int, depth: int) -> None:
        calls.append(states)
        if len(calls) == 3:
            raise KeyboardInterrupt

    sp = compiled("sound", 3, 1, progress=progress)
    assert sp.interrupted and not sp.exhausted and not sp.capped
    assert sp.states >= calls[-1]


def test_refuses_what_it_cannot_explore():
    with pytest.raises(ValueError, match="1 to 4 robots"):
        explore_space(PROFILES["sound"], _params(MAX_ROBOTS + 1, 1))
    # the float table's overflow, on the pair's own kernels (a drain's would compile
    # another world; its overflow is the interpreted test's below): the pair meets 4
    with pytest.raises(ValueError, match="more than 3 distinct energies or distances"):
        explore_space(PROFILES["sound"], _params(2, 1), _rows(2), max_floats=3)


def test_cli_counts_and_reports_json(capsys):
    import json

    from mrtm.cli import main

    assert main(["space", "--robots", "2", "--json", "-"]) == 0
    out = capsys.readouterr()
    doc = json.loads(out.out)
    expected = explore_space(PROFILES["sound"], _params(2, 1), distance_table(2, [[1.0], [0.5]]))
    assert doc["states"] == expected.states and doc["exhausted"] is True
    assert doc["levels"] == list(expected.levels)
    assert "exhausted" in out.err and f"{expected.states:,} states" in out.err


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--robots", "5"], "must be in 1..4"),
        (["--distances", "1,x"], "--distances"),
        (["--distances", "1,0.5"], "gives 2 values for 3 robots"),
        (["--threshold", "-1"], "--threshold"),
        (["--max-silent", "4"], "exceeds --robots"),
        (["--profile", "nope"], "available="),
        (["--rule", "no_such_module_xyz:rule"], "no_such_module_xyz"),
    ],
)
def test_cli_refuses_bad_input_in_one_line(capsys, argv, message):
    from mrtm.cli import main

    assert main(["space", *argv]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1 and "Traceback" not in err


# ------------------------------------------------------------- pinned counts

PINNED_BY_DEFAULT = [("sound", n, t) for n, t in PINNED] + [
    ("printed", 2, 1), ("printed", 2, 2), ("authors", 2, 1), ("authors", 2, 2),
]  # fmt: skip


@pytest.mark.parametrize(("profile", "n", "threshold"), PINNED_BY_DEFAULT)
def test_the_standard_spaces_keep_their_pinned_counts(profile, n, threshold):
    sp = explore_space(
        PROFILES[profile], standard_params(n, threshold), standard_table(STANDARD_DISTANCES, n)
    )
    assert sp.exhausted
    assert sp.states == pinned_spaces()[profile][space_key(n, threshold)]


@pytest.mark.slow
def test_every_pinned_count_still_holds():
    from mrtm.tools import pin_spaces

    assert pin_spaces.main(["--check"]) == 0


def test_the_pin_tool_checks_and_writes(tmp_path, monkeypatch, capsys):
    import json

    from mrtm.tools import pin_spaces

    assert pin_spaces.main(["--check", "--profiles", "sound", "--robots", "2"]) == 0
    real = pin_spaces.compute
    monkeypatch.setattr(
        pin_spaces, "compute",
        lambda cap, profiles=None, spaces=PINNED: ({"sound": {"n2-thr1": 1}}, ["x: > 1 states"]),
    )  # fmt: skip
    assert pin_spaces.main(["--check", "--profiles", "sound", "--robots", "2"]) == 1
    assert "drift" in capsys.readouterr().err
    out = tmp_path / "spaces.json"
    assert pin_spaces.main(["--out", str(out)]) == 0
    doc = json.loads(out.read_text())
    assert doc["states"] == {"sound": {"n2-thr1": 1}} and doc["left_out"] == ["x: > 1 states"]
    with pytest.raises(SystemExit):
        pin_spaces.main(["--profiles", "sound"])  # narrowing only makes sense for --check
    assert real is not pin_spaces.compute


def test_cli_reports_a_drifted_count(monkeypatch, capsys):
    from mrtm.cli import main
    from mrtm.reference_impl import statespace

    assert main(["space", "--robots", "2"]) == 0
    assert "(matches)" in capsys.readouterr().out
    monkeypatch.setattr(statespace, "pinned_spaces", lambda: {"sound": {"n2-thr1": 7}})
    assert main(["space", "--robots", "2"]) == 1
    assert "DRIFT" in capsys.readouterr().out


# ------------------------------------------------------ the source, interpreted


def _interpreted_explorer(monkeypatch):
    """Every compiled function of the explorer replaced by its Python source (the
    successor function over the compiled kernels), so that coverage sees the code and
    a numba semantic difference would show (the two must find the same space)."""
    import types

    import numpy as np
    from numba.core.registry import CPUDispatcher

    from mrtm.reference_impl import kernels, statespace

    compiled_functions = [
        name for name, value in vars(statespace).items() if isinstance(value, CPUDispatcher)
    ]
    assert "_insert" in compiled_functions and "_encode" in compiled_functions
    for name in compiled_functions:
        monkeypatch.setattr(statespace, name, getattr(statespace, name).py_func)

    def python_successors(profile, params):
        k = kernels.compile_profile(profile, params)
        namespace = dict(statespace.__dict__)
        namespace.update(expire=k.expire, merge=k.merge, turn=k.turn, heartbeat=k.heartbeat)
        return types.FunctionType(statespace.successors.__code__, namespace, "successors")

    monkeypatch.setattr(kernels, "compile_explorer", python_successors)
    return np.errstate(over="ignore")  # the hash wraps around 2**64 on purpose


@pytest.mark.parametrize(("profile", "threshold"), [("sound", 1), ("authors", 2)])
def test_the_explorer_source_interpreted_finds_the_same_space(monkeypatch, profile, threshold):
    compiled_space = compiled(profile, 2, threshold, edges=True)
    with _interpreted_explorer(monkeypatch):
        python_space_ = compiled(profile, 2, threshold, edges=True)
    assert (python_space_.rows == compiled_space.rows).all()
    assert python_space_.levels == compiled_space.levels
    assert python_space_.transitions == compiled_space.transitions
    for a, b in zip(python_space_.edges, compiled_space.edges, strict=True):
        assert (a == b).all()


def test_the_interpreted_explorer_hits_its_limits(monkeypatch):
    reference = compiled("sound", 2, None, horizon=1)
    with _interpreted_explorer(monkeypatch):
        capped = compiled("sound", 2, 1, max_states=20)
        assert capped.capped and 20 < capped.states < 40
        # a drain makes new energies every iteration: the float table overflows
        with pytest.raises(ValueError, match="unbounded"):
            explore_space(
                PROFILES["sound"], _params(2, 1, alpha=0.01, gamma=0.02), _rows(2),
                max_floats=4,
            )  # fmt: skip
        off = explore_space(PROFILES["sound"], _params(2, None), _rows(2), horizon=1)
    assert off.exhausted and off.states == reference.states


def test_a_loop_is_bound_in_a_namespace_of_its_own(tmp_path: Path) -> None:
    import types

    from mrtm.reference_impl import kernels, statespace

    rules = types.ModuleType("fake_rules")
    (tmp_path / "fake.py").write_text("# numba's cache needs the file\n")
    rules.merge = object()  # a kernel: the rule module's is the one the loop reads
    fn = kernels._bind_loop(rules, tmp_path / "fake.py", statespace.successors, "successors")
    assert fn.py_func.__globals__["merge"] is rules.merge
    assert fn.py_func.__globals__["_decode"] is statespace._decode
    assert "_decode" not in vars(rules)  # the rule module is not written into
    rules._decode = object()  # a helper of the loop's, defined otherwise there
    with pytest.raises(RuntimeError, match="reads '_decode', which fake_rules defines otherwise"):
        kernels._bind_loop(rules, tmp_path / "fake.py", statespace.successors, "successors")
