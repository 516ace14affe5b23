"""Long runs through the compiled engine, with the same inputs and outputs as
:func:`mrtm.reference_impl.sim.simulate_model` (``tests/test_engine.py`` proves them equal).

Any profile runs here: its rules are compiled from their definition in
:mod:`mrtm.model` (:mod:`~mrtm.reference_impl.kernels`); a rule the compiler cannot
follow raises :class:`~mrtm.model.codegen.UncompilableRule` naming the construct,
and only an explicit ``engine="model"`` runs it in the model-driven simulator.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from mrtm.model import (
    ConfigError,
    Model,
    Receipt,
    RobotState,
    Schedule,
    State,
    TaskType,
    normalize_links,
)

from . import engine, kernels
from .config import SimConfig
from .sim import LinkSchedule, RunResult, place_table, start_poses

#: Iterations per call into the engine: progress and Ctrl-C are handled in between.
CHUNK = 2_000
#: The largest own-task and pose logs a run may allocate.
MAX_LOG_BYTES = 4_000_000_000


def _arrays(state: State) -> tuple[np.ndarray, np.ndarray]:
    n = len(state.robots)
    ints = np.empty((n, n, 5), np.int64)
    dists = np.empty((n, n))
    # the initial state shares one schedule among all robots: convert it once (N^2
    # receipts one by one took 0.7 s for 1,000 robots)
    first: dict[int, int] = {}
    for h, rs in enumerate(state.robots):
        seen = first.setdefault(id(rs.schedule), h)
        if seen != h:
            ints[h], dists[h] = ints[seen], dists[seen]
            continue
        ints[h] = [
            (int(r.task), r.location, r.prev_location, r.timestamp, r.priority) for r in rs.schedule
        ]
        dists[h] = [r.distance for r in rs.schedule]
    return ints, dists


def _state(
    ints: np.ndarray,
    dists: np.ndarray,
    energy: np.ndarray,
    carrying: np.ndarray,
    alive: np.ndarray,
    arrived: np.ndarray,
    clock: int,
    links: np.ndarray,
) -> State:
    n = ints.shape[0]
    robots = []
    for h in range(n):
        receipts = tuple(
            Receipt(
                _task(int(ints[h, k, 0])),
                int(ints[h, k, 1]),
                k,
                int(ints[h, k, 2]),
                int(ints[h, k, 3]),
                int(ints[h, k, 4]),
                float(dists[h, k]),
            )
            for k in range(n)
        )
        robots.append(
            RobotState(
                Schedule(receipts),
                float(energy[h]),
                bool(carrying[h]),
                bool(alive[h]),
                bool(arrived[h]),
            )
        )
    pairs = [(a, b) for a in range(n) for b in range(a + 1, n) if links[a, b]]
    return State(tuple(robots), clock, normalize_links(n, pairs))


def _task(code: int) -> TaskType | int:
    # a user's rule may write a task code outside the seven: keep it, as the model does
    return TaskType(code) if code in TaskType._value2member_map_ else code


def _imposed(n: int, schedule: LinkSchedule | None) -> np.ndarray:
    if not schedule:
        return np.zeros((0, n, n), np.bool_)
    out = np.zeros((len(schedule), n, n), np.bool_)
    for t, links in enumerate(schedule):
        for a, b in normalize_links(n, links):
            out[t, a, b] = out[t, b, a] = True
    return out


def simulate_fast(
    config: SimConfig,
    link_schedule: LinkSchedule | None = None,
    record_every: int = 0,
    progress: Callable[[int], None] | None = None,
) -> RunResult:
    """One run in the compiled engine.  ``record_every=k`` keeps the poses every k iterations.

    ``progress(done)`` is called after every chunk of iterations.

    Raises
    ------
    UncompilableRule
        If the profile's rules cannot be compiled (run them with ``simulate_model``).
    """
    p = config.params
    n_log = config.iterations // record_every + 1 if record_every > 0 else 0
    need = (config.iterations + 1) * config.n_robots + n_log * 3 * config.n_robots * 8
    if need > MAX_LOG_BYTES:
        raise ConfigError(
            f"{config.iterations:,} iterations of {config.n_robots} robots need "
            f"{need / 1e9:.1f} GB of logs; at most {MAX_LOG_BYTES / 1e9:.0f} GB: run fewer "
            "iterations (or record fewer poses)"
        )
    compiled = kernels.compile_profile(config.protocol, p)
    model = Model(p, config.protocol)
    state = model.init_state()
    n = config.n_robots
    ints, dists = _arrays(state)
    energy = np.array([r.energy for r in state.robots])
    carrying = np.zeros(n, np.bool_)
    alive = np.ones(n, np.bool_)
    arrived = np.zeros(n, np.bool_)
    poses = np.ascontiguousarray(start_poses(config))
    prev = poses[:2].copy()
    links = np.zeros((n, n), np.bool_)
    metrics = np.zeros(len(engine.RUN_METRICS))
    iterations = config.iterations
    own = np.empty((iterations + 1, n), np.int8)
    pose_log = np.zeros((n_log, 3, n))
    imposed = _imposed(n, link_schedule)
    places = place_table(config.layout)
    threshold = -1 if p.expiration is None else p.expiration
    for start in range(0, iterations, CHUNK):
        stop = min(start + CHUNK, iterations)
        compiled.run(
            poses,
            ints,
            dists,
            energy,
            carrying,
            alive,
            arrived,
            prev,
            links,
            metrics,
            own,
            pose_log,
            start,
            stop,
            threshold,
            float(config.sensing_range),
            places,
            config.layout.arrival,
            imposed,
            record_every,
        )
        if progress is not None:
            progress(stop)
    for i in range(n):
        own[iterations, i] = ints[i, i, 0]
    if record_every > 0 and iterations % record_every == 0:
        pose_log[iterations // record_every] = poses
    final = state
    if iterations > 0:
        final = _state(ints, dists, energy, carrying, alive, arrived, iterations, links)
    return RunResult(
        config,
        {name: float(v) for name, v in zip(engine.RUN_METRICS, metrics, strict=True)},
        [float(e) for e in energy],
        own,
        final,
        pose_log if record_every > 0 else None,
    )
