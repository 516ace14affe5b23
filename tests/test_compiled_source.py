"""The compiled physics and engine loop compute what their Python source says.

numba compiles reference_impl/physics.py and the engine's loop; coverage.py cannot
see inside machine code, and a numba semantic difference (integer wrap, evaluation
order, a different maths library) would go unnoticed by tests that only run the
compiled code.  Here every physics function runs both ways on the same inputs and
must give the same bits, and whole runs of the engine's loop, interpreted by Python
over the same compiled kernels, must give the same run as the compiled loop.
"""

import dataclasses
import math
import types

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mrtm.reference_impl import engine, fast, kernels, physics
from mrtm.reference_impl.config import SimConfig

coords = st.floats(-3.0, 3.0, allow_nan=False)
angles = st.floats(-10.0, 10.0, allow_nan=False)


def same(a, b):
    """Bit equality of floats, tuples of floats or arrays (NaN == NaN, 0.0 != -0.0)."""
    if isinstance(a, np.ndarray):
        return a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()
    if isinstance(a, tuple):
        return len(a) == len(b) and all(same(x, y) for x, y in zip(a, b, strict=True))
    return math.copysign(1.0, a) == math.copysign(1.0, b) and float(a).hex() == float(b).hex()


@settings(max_examples=200, deadline=None, derandomize=True)
@given(coords, coords, angles, coords, coords)
def test_scalar_physics_compiled_equals_source(x, y, theta, tx, ty):
    for f, args in [
        (physics.wrap, (theta,)),
        (physics.distance, (x, y, tx, ty)),
        (physics.clf, (x, y, theta, tx, ty, physics.LINEAR_GAIN, physics.ANGULAR_GAIN)),
        (physics.clip, (x, 0.2)),
        (physics.unicycle, (x, y, theta, tx, ty, physics.TIME_STEP)),
    ]:
        assert same(f(*args), f.py_func(*args)), f.__name__


def test_clip_keeps_the_sign_and_the_limit():
    for clip in (physics.clip, physics.clip.py_func):
        assert clip(0.5, 0.2) == 0.2
        assert clip(-0.5, 0.2) == -0.2
        assert clip(0.1, 0.2) == 0.1


def _batch(rng, rows, n, k):
    return np.ascontiguousarray(rng.uniform(-2.0, 2.0, (rows, k, n)))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_array_physics_compiled_equals_source(seed):
    rng = np.random.default_rng(seed)
    poses, targets = _batch(rng, 4, 7, 3), _batch(rng, 4, 7, 2)
    g = (physics.LINEAR_GAIN, physics.ANGULAR_GAIN)
    dxu = physics.clf_rows(poses, targets, *g)
    assert same(dxu, physics.clf_rows.py_func(poses, targets, *g))
    lim = (physics.MAX_LINEAR_VELOCITY, physics.MAX_ANGULAR_VELOCITY)
    clipped = physics.clip_rows(dxu, *lim)
    assert same(clipped, physics.clip_rows.py_func(dxu, *lim))
    assert np.abs(clipped[:, 0]).max() <= physics.MAX_LINEAR_VELOCITY
    nxt = physics.unicycle_rows(poses, clipped, physics.TIME_STEP)
    assert same(nxt, physics.unicycle_rows.py_func(poses, clipped, physics.TIME_STEP))
    flat = poses[:, 2].ravel().copy() * 3
    wrapped = physics.wrap_flat(flat)
    assert same(wrapped, physics.wrap_flat.py_func(flat))
    assert (np.abs(wrapped) <= math.pi).all()
    d = physics.distance_rows(poses[:, :2].copy(), targets)
    assert same(d, physics.distance_rows.py_func(poses[:, :2].copy(), targets))

    # drive and travelled work in place: run both on copies
    p1, p2 = poses[0].copy(), poses[0].copy()
    tx, ty = targets[0, 0].copy(), targets[0, 1].copy()
    physics.drive(p1, tx, ty)
    physics.drive.py_func(p2, tx, ty)
    assert same(p1, p2)
    o1, o2 = np.empty(7), np.empty(7)
    t1 = physics.travelled(poses[0, 0], poses[0, 1], p1, o1)
    t2 = physics.travelled.py_func(poses[0, 0], poses[0, 1], p2, o2)
    assert same(t1, t2) and same(o1, o2)
    assert t1 > 0


def test_engine_helpers_compiled_equal_source():
    places = np.array([[0.0, 0.0], [1.0, 0.5]])
    for f in (engine.arrives, engine.arrives.py_func):
        assert f(0.05, 0.0, 0, places, 0.1)
        assert not f(0.2, 0.0, 0, places, 0.1)
        assert not f(0.0, 0.0, engine.NO_PLACE, places, 0.1)
    for f in (engine.target_distance, engine.target_distance.py_func):
        assert f(0.0, 0.5, 1, places) == 1.0
        assert f(0.0, 0.5, engine.NO_PLACE, places) == 0.0
    codes = [engine._GOCH, engine._WAIT, engine._CHRG, engine._COLL, engine._IDLE]
    for before in codes:
        for after in codes:
            m1, m2 = np.zeros(5), np.zeros(5)
            engine.count(m1, before, after)
            engine.count.py_func(m2, before, after)
            assert same(m1, m2)
    m = np.zeros(5)
    engine.count.py_func(m, engine._COLL, engine._IDLE)
    assert m.tolist() == [0, 0, 0, 0, 1]


def _interpreted(compiled):
    """The engine's loop as Python (engine.py's own code object), over the compiled kernels."""
    namespace = dict(engine.__dict__)
    namespace.update(
        expire=compiled.expire,
        merge=compiled.merge,
        turn=compiled.turn,
        heartbeat=compiled.heartbeat,
    )
    return types.FunctionType(engine.run.__code__, namespace, "run")


def _run_both(monkeypatch, config, schedule=None, record_every=0):
    compiled_run = fast.simulate_fast(config, schedule, record_every=record_every)
    real = kernels.compile_profile

    def python_loop(profile, params):
        k = real(profile, params)
        return dataclasses.replace(k, run=_interpreted(k))

    monkeypatch.setattr(kernels, "compile_profile", python_loop)
    python_run = fast.simulate_fast(config, schedule, record_every=record_every)
    monkeypatch.setattr(kernels, "compile_profile", real)
    return compiled_run, python_run


@pytest.mark.parametrize(
    "config, schedule, record_every",
    [
        # chargers, deaths and expiry at a short threshold; poses recorded (6 robots
        # and 2 treasures: the kernels of test_engine's charger queues, not compiled
        # again for this test alone)
        (
            SimConfig(
                profile="authors",
                n_robots=6,
                n_treasures=2,
                expiration=15,
                iterations=500,
                seed=5,
                initial_energy=8.0,
            ),
            None,
            50,
        ),
        # expiry off, an imposed link schedule (its last row holds past its end); the
        # authors' 5 robots, whose kernels the profile tests compile
        (
            SimConfig(profile="sound", expiration=None, iterations=300, seed=6),
            [[(0, 1)], [(0, 1), (2, 3)], []],
            0,
        ),
    ],
    ids=["authors-expiry", "sound-imposed"],
)
def test_engine_loop_compiled_equals_its_python_source(monkeypatch, config, schedule, record_every):
    a, b = _run_both(monkeypatch, config, schedule, record_every)
    assert a.metrics == b.metrics
    assert same(np.array(a.energies), np.array(b.energies))
    assert (a.own_tasks == b.own_tasks).all()
    assert a.final_state == b.final_state
    if record_every:
        assert same(a.poses, b.poses)
    busy = ("wait", "recharging") if config.profile == "authors" else ("treasure",)
    assert all(a.metrics[k] > 0 for k in ("dist",) + busy)  # the run did something


def test_a_first_compile_is_announced_once_at_a_terminal(tmp_path, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    """`mrtm simulate --robots 30` sat silent for minutes on its first run: at a
    terminal a kernel module about to be compiled is said, once; in a pipe nothing is."""
    import io

    from mrtm.reference_impl import kernels

    class Terminal(io.StringIO):
        def isatty(self) -> bool:
            return True

    monkeypatch.setattr(kernels, "_writable_dir", lambda: tmp_path)
    monkeypatch.setattr(kernels, "_NOTICED", [False])
    pipe = io.StringIO()
    monkeypatch.setattr("sys.stderr", pipe)
    kernels._load("x = 1  # a module numba has not compiled\n")
    assert pipe.getvalue() == ""
    term = Terminal()
    monkeypatch.setattr("sys.stderr", term)
    kernels._load("x = 2  # another\n")
    kernels._load("x = 3  # and another: said once\n")
    assert term.getvalue().count("compiling the kernels") == 1
    assert str(tmp_path) in term.getvalue()
