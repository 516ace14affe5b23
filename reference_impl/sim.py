"""The reference simulator: the authors' foraging world, every decision made by the model.

One iteration follows the authors' order (``mrtm.model.system``): read poses;
travelled distances; links from the positions (Check Connectivity, or an imposed
link schedule); the expiry pass for all robots; each robot's turn in id order
(arrival judged before merging, merges with neighbours in ascending id, energy
loss, death check, act, heartbeat); then the controller moves everyone.  The
world here is only geometry and bookkeeping; the protocol is
:class:`mrtm.model.Model`'s ``step``.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from mrtm.model import (
    COLLECTION,
    NO_PLACE,
    Act,
    Action,
    Model,
    SetLinks,
    State,
    connectivity_graph,
    graph_links,
    iteration_steps,
    movement_target,
)
from mrtm.model.counters import surplus_pickers
from mrtm.model.receipt import CHARGER_BASE

from . import engine, physics, world
from .config import SimConfig

#: An imposed link schedule: the link set of each iteration; past its end the last holds.
LinkSchedule = Sequence[Sequence[tuple[int, int]]]

#: ``observe(pre, action, post)``: shown every small step of a run.
Observer = Callable[[State, "Action", State], None]

METRICS = engine.METRICS
RUN_METRICS = engine.RUN_METRICS


@dataclass
class RunResult:
    """What one run produced: data first.

    ``own_tasks[k]`` is each robot's own task number at the start of iteration
    ``k`` (``k = iterations``: after the last one); ``poses[k]`` the poses iteration
    ``k`` read, when recorded; ``links[k]`` its links, when recorded.
    """

    config: SimConfig
    metrics: dict[str, float]
    energies: list[float]
    own_tasks: np.ndarray
    final_state: State
    poses: np.ndarray | None = None
    links: list[tuple[tuple[int, int], ...]] | None = field(default=None, repr=False)

    def own_task_strings(self) -> list[str]:
        return ["".join(str(int(t)) for t in row) for row in self.own_tasks]


def place_table(layout: world.Layout) -> np.ndarray:
    """Coordinates indexed by the model's place codes (rows of unused codes are NaN)."""
    table = np.full((COLLECTION + 1, 2), np.nan)
    for k, xy in enumerate(layout.treasures):
        table[k] = xy
    for k, xy in enumerate(layout.chargers):
        table[CHARGER_BASE + k] = xy
    table[COLLECTION] = layout.collection
    assert NO_PLACE == -1  # never an index: the engine tests for it first
    return table


def start_poses(config: SimConfig) -> np.ndarray:
    """The world's initial poses after the authors' one zero-velocity ``robotarium.step()``
    (in the ``authors`` world, the Robotarium generator's: bit for bit the authors' run)."""
    poses = config.resolved_world.initial_poses(config.n_robots, config.seed)
    return world.zero_velocity_step(poses)


def links_at(
    config: SimConfig, positions: np.ndarray, schedule: LinkSchedule | None, it: int
) -> tuple[tuple[int, int], ...]:
    if schedule is not None and len(schedule) > 0:
        return tuple(sorted(tuple(lk) for lk in schedule[min(it, len(schedule) - 1)]))  # type: ignore[misc]
    pts = [(float(positions[0, i]), float(positions[1, i])) for i in range(positions.shape[1])]
    return graph_links(connectivity_graph(pts, config.sensing_range))


class _World:
    """The physical world's answers for one iteration (an ``mrtm.model.Environment``).

    Geometry comes from the same compiled functions the engine calls.
    """

    def __init__(
        self, places: np.ndarray, radius: float, poses: np.ndarray, travelled: np.ndarray
    ) -> None:
        self.places = places
        self.radius = radius
        self.poses = poses
        self.dist = travelled

    def arrives(self, state: State, i: int) -> bool:
        x, y = float(self.poses[0, i]), float(self.poses[1, i])
        return bool(engine.arrives(x, y, state.own(i).location, self.places, self.radius))

    def travelled(self, i: int) -> float:
        return float(self.dist[i])

    def target_distance(self, i: int, place: int) -> float:
        x, y = float(self.poses[0, i]), float(self.poses[1, i])
        return float(engine.target_distance(x, y, place, self.places))


def simulate_model(
    config: SimConfig,
    link_schedule: LinkSchedule | None = None,
    record: bool = False,
    progress: Callable[[int], None] | None = None,
    silences: Mapping[int, Sequence[int]] | None = None,
    observe: Observer | None = None,
    stop: Callable[[int], bool] | None = None,
) -> RunResult:
    """Run the world with the model making every protocol decision (the reference).

    ``record`` keeps every iteration's poses and links.  For trace replays:
    ``silences[it]`` lists the robots that fall silent at the start of iteration
    ``it``; every small step is shown to ``observe(pre, action, post)``; ``stop(it)``
    is asked after iteration ``it`` and True ends the run there (``own_tasks`` then
    has one row per iteration run, plus the final one).
    """
    model = Model(config.params, config.protocol)
    layout = config.layout
    places = place_table(layout)
    n = config.n_robots
    silences = silences or {}
    poses = np.ascontiguousarray(start_poses(config))
    prev = poses[:2].copy()
    state = model.init_state()
    own: list[list[int]] = []
    metrics = np.zeros(len(RUN_METRICS))
    step = np.zeros(n)
    pose_log: list[np.ndarray] | None = [] if record else None
    link_log: list[tuple[tuple[int, int], ...]] | None = [] if record else None
    for it in range(config.iterations):
        own.append([int(state.own(i).task) for i in range(n)])
        metrics[5] += surplus_pickers(own[-1], [state.own(i).prev_location for i in range(n)])
        if pose_log is not None:
            pose_log.append(poses.copy())
        metrics[0] += physics.travelled(prev[0], prev[1], poses, step)
        env = _World(places, layout.arrival, poses, step)
        tx, ty = poses[0].copy(), poses[1].copy()
        links = links_at(config, poses, link_schedule, it)
        for action, after in iteration_steps(model, state, env, links, silences.get(it, ())):
            if observe is not None:
                observe(state, action, after)
            if isinstance(action, Act):
                i = action.robot
                engine.count(metrics, int(state.own(i).task), int(after.own(i).task))
                target = movement_target(after.own(i))
                if target != NO_PLACE:
                    tx[i], ty[i] = places[target]
            elif isinstance(action, SetLinks) and link_log is not None:
                link_log.append(after.links)
            state = after
        prev = poses[:2].copy()
        physics.drive(poses, tx, ty)
        if progress is not None:
            progress(it + 1)
        if stop is not None and stop(it):
            break
    own.append([int(state.own(i).task) for i in range(n)])
    if pose_log is not None:
        pose_log.append(poses.copy())
    return RunResult(
        config,
        {name: float(v) for name, v in zip(RUN_METRICS, metrics, strict=True)},
        [r.energy for r in state.robots],
        np.array(own, dtype=np.int8),
        state,
        np.array(pose_log) if pose_log is not None else None,
        link_log,
    )
