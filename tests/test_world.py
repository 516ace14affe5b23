"""Tests of the Robotarium physics in mrtm.reference_impl.world and of the packaged authors' data."""

from __future__ import annotations

import dataclasses
import json
import math
from fractions import Fraction
from importlib.resources import files
from typing import Any

import numpy as np
import pytest

from mrtm.model import connectivity_graph, graph_links
from mrtm.reference_impl import world

DATA = files("mrtm.reference_impl") / "data"


def _numpy_is_libm() -> bool:
    """Do numpy's arctan2/sin/cos give the C library's bits on this CPU?

    On AVX-512 CPUs numpy runs its own vectorised arctan2 (an ulp off libm on ~8% of
    inputs); with ``NPY_DISABLE_CPU_FEATURES`` restricting it (as
    ``tests/test_cpu_independence.py`` runs this module) it is libm again.  The
    physics calls libm through numba on every CPU, so the authors' numpy code is
    matched exactly where numpy is libm, and to the ulp elsewhere.
    """
    rng = np.random.default_rng(0)
    y, x = rng.uniform(-3, 3, 20_000), rng.uniform(-3, 3, 20_000)
    return all(
        np.arctan2(a, b) == math.atan2(a, b) and np.sin(a) == math.sin(a) and np.cos(a) == math.cos(a)
        for a, b in zip(y, x, strict=True)
    )


NUMPY_IS_LIBM = _numpy_is_libm()


def assert_bits(ours: np.ndarray, reference: np.ndarray, exact: bool = NUMPY_IS_LIBM) -> None:
    """Equal bit for bit when the reference's maths library is libm; else the ulp its
    arctan2 differs by, carried through one step (absolute 1e-14 on values of order 1)."""
    if exact:
        assert np.array_equal(ours, reference)
    else:
        np.testing.assert_allclose(ours, reference, rtol=0, atol=1e-14)


def _load(name: str) -> dict[str, Any]:
    return json.loads((DATA / name).read_text())


@pytest.fixture(scope="module")
def golden() -> dict[str, Any]:
    return _load("authors_run_T5_s101_r0.5_e300.json")


@pytest.fixture(scope="module")
def trials() -> dict[str, Any]:
    return _load("authors_trials.json")


# --- initial poses -----------------------------------------------------------------------


def test_initial_poses_seed_101_equal_golden_init_exactly(golden: dict[str, Any]) -> None:
    poses = world.initial_poses(5, 101)
    assert poses.shape == (3, 5)
    assert poses.dtype == np.float64
    assert poses.tolist() == golden["init"]  # float equality, no tolerance
    assert np.round(poses, 6).tolist() == golden["poses_every_250"]["0"]


def test_initial_poses_lie_on_distinct_grid_cells() -> None:
    for seed in range(50):
        p = world.initial_poses(20, seed)
        cells = {(round((x + 1.25) / 0.2), round((y + 0.75) / 0.2)) for x, y in p[:2].T}
        assert len(cells) == 20
        assert np.all((p[2] >= -np.pi) & (p[2] < np.pi))
        assert np.all((p[0] >= -1.25) & (p[0] <= 1.25) & (p[1] >= -0.75) & (p[1] <= 0.75))


def test_initial_poses_reject_overfull_grid() -> None:
    world.initial_poses(83, 0)  # 84 cells, the simulator wants strictly more cells than robots
    with pytest.raises(ValueError):
        world.initial_poses(84, 0)
    with pytest.raises(ValueError):
        world.initial_poses(0, 0)


# --- controller, clipping, dynamics --------------------------------------------------------


def _rps_controller(states: np.ndarray, positions: np.ndarray) -> np.ndarray:
    """The simulator's position_uni_clf_controller, statement for statement."""
    _, n = np.shape(states)
    dxu = np.zeros((2, n))
    pos_error = positions - states[:2][:]
    rot_error = np.arctan2(pos_error[1][:], pos_error[0][:])
    dist = np.linalg.norm(pos_error, axis=0)
    dxu[0][:] = 0.8 * dist * np.cos(rot_error - states[2][:])
    dxu[1][:] = 3 * dist * np.sin(rot_error - states[2][:])
    return dxu


def _rps_set_velocities_and_step(poses: np.ndarray, velocities: np.ndarray) -> np.ndarray:
    """Robotarium.set_velocities followed by Robotarium.step (rps 019e21a), in place on copies."""
    poses = poses.copy()
    velocities = velocities.copy()
    max_w = 2 * (0.016 / 0.11) * (0.2 / 0.016)
    idxs = np.where(np.abs(velocities[0, :]) > 0.2)
    velocities[0, idxs] = 0.2 * np.sign(velocities[0, idxs])
    idxs = np.where(np.abs(velocities[1, :]) > max_w)
    velocities[1, idxs] = max_w * np.sign(velocities[1, idxs])
    poses[0, :] = poses[0, :] + 0.033 * np.cos(poses[2, :]) * velocities[0, :]
    poses[1, :] = poses[1, :] + 0.033 * np.sin(poses[2, :]) * velocities[0, :]
    poses[2, :] = poses[2, :] + 0.033 * velocities[1, :]
    poses[2, :] = np.arctan2(np.sin(poses[2, :]), np.cos(poses[2, :]))
    return poses


def _random_world(rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray]:
    poses = np.vstack(
        (rng.uniform(-1.6, 1.6, n), rng.uniform(-1.0, 1.0, n), rng.uniform(-np.pi, np.pi, n))
    )
    targets = np.vstack((rng.uniform(-1.6, 1.6, n), rng.uniform(-1.0, 1.0, n)))
    return poses, targets


def test_controller_and_step_match_simulator_code_bit_for_bit() -> None:
    rng = np.random.default_rng(7)
    for _ in range(200):
        poses, targets = _random_world(rng, 5)
        # some robots sit on their target: the authors' "no target" case
        targets[:, :2] = poses[:2, :2]
        dxu = world.clf_controller(poses, targets)
        assert_bits(dxu, _rps_controller(poses, targets))
        new = world.unicycle_step(poses, world.clip_velocities(dxu))
        assert_bits(new, _rps_set_velocities_and_step(poses, dxu))


def test_robot_on_its_target_gets_zero_command_and_stays() -> None:
    poses = world.initial_poses(5, 3)
    dxu = world.clf_controller(poses, poses[:2])
    assert np.all(dxu == 0.0)
    stepped = world.unicycle_step(poses, world.clip_velocities(dxu))
    assert np.array_equal(stepped[:2], poses[:2])


def test_step_evaluation_order_is_dt_cos_then_v() -> None:
    # (dt*cos)*v and (dt*v)*cos differ in the last bit for some inputs; rps uses the former
    rng = np.random.default_rng(11)
    theta = rng.uniform(-np.pi, np.pi, 10_000)
    v = rng.uniform(-0.2, 0.2, 10_000)
    poses = np.vstack((np.zeros_like(theta), np.zeros_like(theta), theta))
    out = world.unicycle_step(poses, np.vstack((v, np.zeros_like(v))))
    assert np.array_equal(out[0], 0.0 + 0.033 * np.cos(theta) * v)
    assert np.any(out[0] != 0.0 + 0.033 * v * np.cos(theta))


def test_zero_velocity_step_only_wraps_headings(golden: dict[str, Any]) -> None:
    init = np.array(golden["init"])
    settled = world.zero_velocity_step(init)
    assert np.array_equal(settled[:2], init[:2])
    assert_bits(settled[2], np.arctan2(np.sin(init[2]), np.cos(init[2])))
    # out-of-range headings come back into (-pi, pi]
    wrapped = world.zero_velocity_step(np.array([[0.0, 0.0], [0.0, 0.0], [4.0, -7.0]]))[2]
    assert np.allclose(wrapped, [4.0 - 2 * np.pi, -7.0 + 2 * np.pi])


def test_clip_velocities() -> None:
    w = world.MAX_ANGULAR_VELOCITY
    assert w == 2 * (0.016 / 0.11) * (0.2 / 0.016)
    assert w == 3.6363636363636362  # one ulp below 2*0.2/0.11: the order is the simulator's
    dxu = np.array(
        [
            [0.5, -0.5, 0.2, -0.2, 0.1999, 0.0, np.nextafter(0.2, 1.0)],
            [10.0, -10.0, w, -w, 1.0, 0.0, np.nextafter(w, 9.0)],
        ]
    )
    before = dxu.copy()
    out = world.clip_velocities(dxu)
    assert np.array_equal(dxu, before)  # input untouched
    assert out[0].tolist() == [0.2, -0.2, 0.2, -0.2, 0.1999, 0.0, 0.2]
    assert out[1].tolist() == [w, -w, w, -w, 1.0, 0.0, w]
    batched = world.clip_velocities(np.stack([dxu, -dxu]))
    assert np.array_equal(batched[0], out)
    assert np.array_equal(batched[1], world.clip_velocities(-dxu))


def test_arrival_is_strict() -> None:
    pos = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
    tgt = np.array([[0.1, np.nextafter(0.1, 0.0), 0.0], [0.0, 0.0, 0.0]])
    assert world.arrived(pos, tgt).tolist() == [False, True, True]
    assert world.Layout.authors(5).arrival == world.ARRIVAL_RADIUS == 0.1


def test_distance_to_matches_1d_norm() -> None:
    # The authors' np.linalg.norm of a 2-vector goes through BLAS ddot, which is
    # a*a + b*b on most CPUs and a fused multiply-add on some; ours is always the former.
    rng = np.random.default_rng(5)
    pos = rng.uniform(-1.6, 1.6, (2, 2000))
    tgt = rng.uniform(-1.6, 1.6, (2, 2000))
    d = world.distance_to(pos, tgt)
    e = pos - tgt
    assert np.array_equal(d, np.sqrt(e[0] * e[0] + e[1] * e[1]))
    norms = np.array([np.linalg.norm(e[:, i]) for i in range(2000)])
    blas_plain = all(norms[i] == math.sqrt(e[0, i] * e[0, i] + e[1, i] * e[1, i]) for i in range(2000))
    assert_bits(d, norms, exact=blas_plain)
    assert np.array_equal(world.step_lengths(tgt, pos), np.linalg.norm(pos - tgt, axis=0))


# --- batching ----------------------------------------------------------------------------


def test_batched_stepping_is_bit_identical_to_unbatched() -> None:
    rng = np.random.default_rng(2022)
    b, n, steps = 16, 5, 300
    poses = np.stack([world.initial_poses(n, seed) for seed in range(b)])
    targets = np.stack([_random_world(rng, n)[1] for _ in range(b)])
    targets[3, :, 1] = poses[3, :2, 1]  # a robot without target
    batch = poses.copy()
    singles = [poses[k].copy() for k in range(b)]
    for t in range(steps):
        if t == 150:  # retarget half-way so both near- and far-field regimes are covered
            targets = targets[::-1].copy()
        batch = world.unicycle_step(
            batch, world.clip_velocities(world.clf_controller(batch, targets))
        )
        for k in range(b):
            dxu = world.clip_velocities(world.clf_controller(singles[k], targets[k]))
            singles[k] = world.unicycle_step(singles[k], dxu)
    for k in range(b):
        assert np.array_equal(batch[k], singles[k])
    assert np.array_equal(
        world.distances(batch[:, :2]), np.stack([world.distances(s[:2]) for s in singles])
    )


def test_batched_functions_accept_non_contiguous_views() -> None:
    poses = np.stack([world.initial_poses(7, s) for s in range(4)])
    view = np.swapaxes(np.swapaxes(poses, 1, 2).copy(), 1, 2)  # same values, other strides
    assert not view.flags.c_contiguous
    targets = np.zeros((4, 2, 7))
    a = world.unicycle_step(poses, world.clip_velocities(world.clf_controller(poses, targets)))
    b = world.unicycle_step(view, world.clip_velocities(world.clf_controller(view, targets)))
    assert np.array_equal(a, b)


# --- links (Check Connectivity is protocol: it lives in mrtm.model) ---------------------


def _links(pts: np.ndarray, r: float) -> list[tuple[int, int]]:
    g = connectivity_graph([(float(x), float(y)) for x, y in pts.T], r)
    return list(graph_links(g))


def test_links_strictly_below_range() -> None:
    below = np.nextafter(0.5, 0.0)
    pts = np.array([[0.0, 0.5, -below], [0.0, 0.0, 0.0]])
    # 0-1 at exactly 0.5, 0-2 one ulp below 0.5, 1-2 about 1.0 apart
    assert world.distances(pts)[0, 1] == 0.5
    assert world.distances(pts)[0, 2] == below
    assert _links(pts, 0.5) == [(0, 2)]
    assert _links(pts, float(np.nextafter(0.5, 1.0))) == [(0, 1), (0, 2)]


def test_coincident_robots_are_not_linked() -> None:
    pts = np.array([[0.3, 0.3, 0.4, 0.3], [0.2, 0.2, 0.2, 0.2]])
    assert _links(pts, 0.5) == [(0, 2), (1, 2), (2, 3)]


def test_model_links_agree_with_world_distances() -> None:
    rng = np.random.default_rng(3)
    for _ in range(50):
        pts = rng.uniform(-1.0, 1.0, (2, 8))
        d = world.distances(pts)
        expected = [(i, j) for i in range(8) for j in range(i + 1, 8) if 0 < d[i, j] < 0.8]
        assert _links(pts, 0.8) == expected


# --- layout ------------------------------------------------------------------------------


def test_layout_authors() -> None:
    for t in range(1, 6):
        lay = world.Layout.authors(t)
        assert len(lay.treasures) == t
        assert lay.treasures == ((0.0, 0.0), (0.0, 0.8), (0.0, -0.8), (0.8, 0.0), (-0.8, 0.0))[:t]
        assert lay.chargers == ((-1.3, 0.8), (1.3, 0.8))
        assert lay.collection == (-0.5, -0.7)
        assert lay.arrival == 0.1
    assert world.Layout.authors(np.int64(2)) == world.Layout.authors(2)


@pytest.mark.parametrize("bad", [0, 6, -1, True, 2.0, "5", None])
def test_layout_authors_rejects_bad_treasure_counts(bad: Any) -> None:
    with pytest.raises(ValueError):
        world.Layout.authors(bad)


def test_layout_is_frozen_and_validated() -> None:
    lay = world.Layout.authors(5)
    with pytest.raises(dataclasses.FrozenInstanceError):
        lay.arrival = 0.2  # type: ignore[misc]
    with pytest.raises(ValueError):
        world.Layout(treasures=(), chargers=((0.0, 0.0),), collection=(0.0, 0.0))
    with pytest.raises(ValueError):
        world.Layout(treasures=((0.0, 0.0),), chargers=(), collection=(0.0, 0.0))
    with pytest.raises(ValueError):
        world.Layout(
            treasures=((0.0, 0.0),), chargers=((1.0, 0.0),), collection=(0.0, 0.0), arrival=0.0
        )


# --- packaged authors' data ----------------------------------------------------------------


def test_golden_run_file_is_complete(golden: dict[str, Any]) -> None:
    assert "117cb6e" in golden["provenance"] and "019e21a" in golden["provenance"]
    assert (golden["treasures"], golden["seed"], golden["sense"], golden["expiration"]) == (
        5,
        101,
        0.5,
        300.0,
    )
    assert len(golden["own_tasks"]) == golden["iterations"] + 1 == 10_001
    assert golden["own_tasks"][0] == "00000"
    assert all(len(s) == 5 and set(s) <= set("0123456") for s in golden["own_tasks"])
    assert sorted(map(int, golden["poses_every_250"])) == list(range(0, 10_001, 250))
    assert set(golden["metrics"]) == {"dist", "goto", "recharging", "wait", "treasure", "idle"}
    assert len(golden["energy"]) == 5


TRIAL_COUNTS = {"1": 20, "2": 20, "3": 40, "4": 0, "5": 20, "6": 19}


def test_authors_trials_shape(trials: dict[str, Any]) -> None:
    exps = trials["experiments"]
    assert set(exps) == set(TRIAL_COUNTS)
    assert "117cb6e" in trials["provenance"]
    for e, n in TRIAL_COUNTS.items():
        assert exps[e]["n_trials"] == n
        assert set(exps[e]["table2"]) == {"dist", "goto", "wait", "recharging", "treasure"}
        if n == 0:
            assert exps[e]["trials"] is None
            continue
        for metric, values in exps[e]["trials"].items():
            assert len(values) == n
            if metric != "dist":
                assert all(isinstance(v, int) for v in values)


def test_authors_trials_reproduce_table2(trials: dict[str, Any]) -> None:
    """Trial means and population stds are Table 2's numbers cut to two decimals."""
    for e, exp in trials["experiments"].items():
        if exp["trials"] is None:
            continue
        for metric, values in exp["trials"].items():
            printed = exp["table2"][metric]
            mean = sum(Fraction(v) for v in values) / len(values)  # exact, to judge the last digit
            std = float(np.std(values))  # population std (ddof=0)
            for stat, value in (("mean", mean), ("std", Fraction(std))):
                p = Fraction(str(printed[stat]))
                # the paper truncates to two decimals, except one mean it rounds (4969.875 -> .88)
                cut = Fraction(math.floor(value * 100), 100)
                assert p == cut or p == Fraction(round(value * 100), 100), (e, metric, stat)
                assert abs(float(value) - float(p)) < 0.01, (e, metric, stat)
            # the sample std (ddof=1) would not fit: Table 2 uses the population std
            assert abs(float(np.std(values, ddof=1)) - printed["std"]) >= 0.01, (e, metric)
