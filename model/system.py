"""The small-step transition system: states, actions, ``step`` and ``enabled``.

A state holds every robot's local state (schedule, energy, carrying flag, alive,
arrival flag, silence) plus the clock and the current links.  Actions are values.
``step`` and ``enabled`` are pure and deterministic; states are hashable.

One iteration of the authors' simulator is, in this vocabulary::

    SetLinks(links); Expire(0..n-1);
    for i in 0..n-1: [Arrive(i)]; Exchange(i, j) for each neighbour j ascending;
                     Drain(i, travelled); Act(i); Heartbeat(i, distance to target)
    Tick
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field

from . import machine
from .errors import ActionNotEnabled, ConfigError
from .ops import PY
from .receipt import (
    TRAVEL_TASKS,
    Receipt,
    Schedule,
    cached_hash,
    initial_schedule,
)
from .rules import Profile

# ------------------------------------------------------------------ parameters


@dataclass(frozen=True)
class Params:
    """Protocol parameters; the defaults are the authors'.

    ``expiration=None`` switches expiry off (no receipt ever expires).

    Examples
    --------
    >>> Params(n_robots=0)
    Traceback (most recent call last):
    ...
    mrtm.model.errors.ConfigError: n_robots must be at least 1, got 0
    """

    n_robots: int = 5
    n_treasures: int = 5
    n_chargers: int = 2
    expiration: int | None = 300
    low_energy: float = 40.0
    high_energy: float = 80.0
    initial_energy: float = 50.0
    alpha: float = 0.01
    beta: float = 0.1
    gamma: float = 0.02
    delta: float = 0.1

    def __post_init__(self) -> None:
        for name in ("n_robots", "n_treasures", "n_chargers"):
            value = getattr(self, name)
            if not isinstance(value, int) or isinstance(value, bool) or value < 1:
                raise ConfigError(f"{name} must be at least 1, got {value!r}")
        if self.n_treasures > 100 or self.n_chargers > 100:
            raise ConfigError("at most 100 treasures and 100 chargers can be encoded")
        if self.expiration is not None and (
            not isinstance(self.expiration, int) or self.expiration < 0
        ):
            raise ConfigError(
                f"expiration must be a non-negative integer or None, got {self.expiration!r}"
            )
        if not self.low_energy <= self.high_energy:
            raise ConfigError("low_energy must not exceed high_energy")
        for name in ("alpha", "beta", "gamma", "delta", "initial_energy"):
            if getattr(self, name) < 0:
                raise ConfigError(f"{name} must be non-negative")


# ---------------------------------------------------------------------- states


@dataclass(frozen=True, slots=True)
class RobotState:
    """One robot's local state."""

    schedule: Schedule
    energy: float
    carrying: bool = False
    alive: bool = True
    arrived: bool = False
    silent: bool = False
    _hash: int = field(default=0, init=False, repr=False, compare=False)  # cached_hash's

    def __hash__(self) -> int:
        fields = (self.schedule, self.energy, self.carrying, self.alive, self.arrived, self.silent)
        return cached_hash(self, fields)

    def own(self, i: int) -> Receipt:
        return self.schedule[i]


@dataclass(frozen=True, slots=True)
class State:
    """A global state: robots, clock, links (sorted pairs ``(i, j)`` with ``i < j``)."""

    robots: tuple[RobotState, ...]
    clock: int = 0
    links: tuple[tuple[int, int], ...] = ()
    _hash: int = field(default=0, init=False, repr=False, compare=False)  # cached_hash's

    def __hash__(self) -> int:
        return cached_hash(self, (self.robots, self.clock, self.links))

    def own(self, i: int) -> Receipt:
        """Robot ``i``'s receipt of itself: its true task."""
        return self.robots[i].schedule[i]

    def linked(self, i: int, j: int) -> bool:
        return (min(i, j), max(i, j)) in self.links


def normalize_links(n: int, links: Iterable[tuple[int, int]]) -> tuple[tuple[int, int], ...]:
    """Sorted, de-duplicated ``(i, j)`` pairs with ``i < j``; rejects bad robot ids."""
    out = set()
    for a, b in links:
        if not (0 <= a < n and 0 <= b < n) or a == b:
            raise ConfigError(f"bad link ({a}, {b}) for {n} robots")
        out.add((min(a, b), max(a, b)))
    return tuple(sorted(out))


# --------------------------------------------------------------------- actions


@dataclass(frozen=True, slots=True)
class Tick:
    """The clock advances by one."""


@dataclass(frozen=True, slots=True)
class Expire:
    """Robot ``robot`` runs Check Expiration on its schedule."""

    robot: int


@dataclass(frozen=True, slots=True)
class Exchange:
    """Robot ``robot`` merges with neighbour ``peer``; both results are written back."""

    robot: int
    peer: int


@dataclass(frozen=True, slots=True)
class Drain:
    """Robot ``robot`` loses energy for one iteration, having travelled ``distance``."""

    robot: int
    distance: float = 0.0


@dataclass(frozen=True, slots=True)
class Arrive:
    """The environment: robot ``robot`` is within clearance of its task location."""

    robot: int


@dataclass(frozen=True, slots=True)
class Act:
    """Robot ``robot`` runs its task state machine on its own receipt."""

    robot: int


@dataclass(frozen=True, slots=True)
class Heartbeat:
    """Robot ``robot`` stamps its own receipt: timestamp now, ``distance`` to its target."""

    robot: int
    distance: float = 0.0


@dataclass(frozen=True, slots=True)
class Silence:
    """Robot ``robot`` stops communicating, for good."""

    robot: int


@dataclass(frozen=True, slots=True)
class LinkUp:
    robot: int
    peer: int


@dataclass(frozen=True, slots=True)
class LinkDown:
    robot: int
    peer: int


@dataclass(frozen=True, slots=True)
class SetLinks:
    """The environment replaces the whole link set (links of silent robots are dropped)."""

    links: tuple[tuple[int, int], ...] = field(default_factory=tuple)


Action = (
    Tick
    | Expire
    | Exchange
    | Drain
    | Arrive
    | Act
    | Heartbeat
    | Silence
    | LinkUp
    | LinkDown
    | SetLinks
)

ACTION_TYPES: dict[str, type] = {
    cls.__name__: cls
    for cls in (
        Tick,
        Expire,
        Exchange,
        Drain,
        Arrive,
        Act,
        Heartbeat,
        Silence,
        LinkUp,
        LinkDown,
        SetLinks,
    )
}


# ----------------------------------------------------------------------- model


@dataclass(frozen=True)
class Model:
    """The protocol as a transition system: ``init_states``, ``enabled``, ``step``.

    Examples
    --------
    >>> from mrtm.model import Model, Params, get_profile, Act, TaskType
    >>> m = Model(Params(n_robots=2, n_treasures=1), get_profile("sound"))
    >>> s = m.step(m.init_state(), Act(0))
    >>> s.own(0).task.name, s.own(0).location
    ('GO_TO_PICK', 0)
    """

    params: Params
    profile: Profile

    # ---------------------------------------------------------------- states
    def init_state(self, links: Iterable[tuple[int, int]] = ()) -> State:
        p = self.params
        robot = RobotState(initial_schedule(p.n_robots), p.initial_energy)
        return State((robot,) * p.n_robots, 0, normalize_links(p.n_robots, links))

    def init_states(self) -> list[State]:
        return [self.init_state()]

    # ----------------------------------------------------------------- steps
    def step(self, state: State, action: Action) -> State:
        """The successor of ``state`` under ``action``.

        Raises
        ------
        ActionNotEnabled
            If the action's precondition fails (bad robot id, merge over a missing link).
        """
        n = self.params.n_robots
        for rid in _robot_ids(action):
            if not 0 <= rid < n:
                raise ActionNotEnabled(f"{action!r}: robot id {rid} out of range 0..{n - 1}")
        match action:
            case Tick():
                return State(state.robots, state.clock + 1, state.links)
            case Expire(robot=i):
                return self._expire(state, i)
            case Exchange(robot=i, peer=j):
                return self._exchange(state, i, j)
            case Drain(robot=i, distance=d):
                return self._drain(state, i, d)
            case Arrive(robot=i):
                return _with_robot(state, i, _replace_robot(state.robots[i], arrived=True))
            case Act(robot=i):
                return self._act(state, i)
            case Heartbeat(robot=i, distance=d):
                fresh = machine.heartbeat(PY, state.own(i), state.clock, d)
                return _with_own(state, i, fresh)
            case Silence(robot=i):
                robots = list(state.robots)
                robots[i] = _replace_robot(robots[i], silent=True)
                links = tuple(lk for lk in state.links if i not in lk)
                return State(tuple(robots), state.clock, links)
            case LinkUp(robot=i, peer=j):
                if state.robots[i].silent or state.robots[j].silent:
                    raise ActionNotEnabled(f"{action!r}: a silent robot has no links")
                links = normalize_links(n, (*state.links, (i, j)))
                return State(state.robots, state.clock, links)
            case LinkDown(robot=i, peer=j):
                key = (min(i, j), max(i, j))
                return State(
                    state.robots, state.clock, tuple(lk for lk in state.links if lk != key)
                )
            case SetLinks(links=links):
                silent = {k for k, r in enumerate(state.robots) if r.silent}
                kept = [lk for lk in normalize_links(n, links) if not silent & set(lk)]
                return State(state.robots, state.clock, tuple(kept))
        raise ActionNotEnabled(f"not an action: {action!r}")

    def _expire(self, state: State, i: int) -> State:
        threshold = self.params.expiration
        if threshold is None:
            return state
        sched = state.robots[i].schedule
        new = machine.expire_schedule(PY, self.profile.expiry, sched, i, state.clock, threshold)
        if new == sched:
            return state
        return _with_robot(state, i, _replace_robot(state.robots[i], schedule=new))

    def _exchange(self, state: State, i: int, j: int) -> State:
        if i == j or not state.linked(i, j):
            raise ActionNotEnabled(f"Exchange({i}, {j}): robots {i} and {j} are not linked")
        ri, rj = state.robots[i], state.robots[j]
        a, b = machine.exchange(
            PY, self.profile.merge, ri.schedule, rj.schedule, ri.alive, i, j, state.clock
        )
        if a is ri.schedule and b is rj.schedule:
            return state
        robots = list(state.robots)
        robots[i] = _replace_robot(ri, schedule=a)
        robots[j] = _replace_robot(rj, schedule=b)
        return State(tuple(robots), state.clock, state.links)

    def _drain(self, state: State, i: int, distance: float) -> State:
        rs = state.robots[i]
        own, energy, died = machine.drain(
            PY, self.params, rs.own(i), rs.energy, rs.carrying, distance, state.clock
        )
        schedule = rs.schedule if own is rs.own(i) else rs.schedule.replace(i, own)
        alive = bool(machine.survives(PY, rs.alive, died))
        return _with_robot(
            state, i, _replace_robot(rs, energy=energy, alive=alive, schedule=schedule)
        )

    def _act(self, state: State, i: int) -> State:
        rs = state.robots[i]
        owns = [state.own(k) for k in range(len(state.robots))]
        own, energy, carrying = machine.act(
            PY,
            self.params,
            i,
            rs.schedule,
            rs.energy,
            rs.carrying,
            rs.alive,
            rs.arrived,
            owns,
            state.clock,
        )
        schedule = rs.schedule if own is rs.own(i) else rs.schedule.replace(i, own)
        rs = RobotState(schedule, energy, carrying, rs.alive, False, rs.silent)
        return _with_robot(state, i, rs)

    @staticmethod
    def charger_free(state: State, place: int) -> bool:
        """True state of the world: no robot's own receipt is RECHARGING at ``place``."""
        owns = [state.own(k) for k in range(len(state.robots))]
        return bool(machine.charger_free(PY, owns, place))

    # --------------------------------------------------------------- enabled
    def enabled(self, state: State) -> list[Action]:
        """Every action that changes ``state``, in a fixed order.

        The order is: ``Tick``; per robot ``Expire``, ``Arrive``, ``Act``,
        ``Heartbeat``, ``Drain`` (distance 0), ``Silence``; ``Exchange`` per linked
        pair, both directions; ``LinkUp``/``LinkDown`` per pair.
        """
        n = self.params.n_robots
        out: list[Action] = [Tick()]
        for i in range(n):
            rs = state.robots[i]
            for a in (Expire(i), Act(i), Heartbeat(i)):
                if self.step(state, a) != state:
                    out.append(a)
            if rs.alive and not rs.arrived and state.own(i).task in TRAVEL_TASKS:
                out.append(Arrive(i))
            if rs.alive:
                out.append(Drain(i))
            if not rs.silent:
                out.append(Silence(i))
        for i, j in state.links:
            for ex in (Exchange(i, j), Exchange(j, i)):
                if self.step(state, ex) != state:
                    out.append(ex)
        for i in range(n):
            for j in range(i + 1, n):
                if state.linked(i, j):
                    out.append(LinkDown(i, j))
                elif not (state.robots[i].silent or state.robots[j].silent):
                    out.append(LinkUp(i, j))
        return out


def _robot_ids(action: Action) -> tuple[int, ...]:
    if isinstance(action, Exchange | LinkUp | LinkDown):
        return (action.robot, action.peer)
    if isinstance(action, Tick | SetLinks):
        return ()
    return (action.robot,)


def _replace_robot(rs: RobotState, **changes: object) -> RobotState:
    fields = {
        "schedule": rs.schedule,
        "energy": rs.energy,
        "carrying": rs.carrying,
        "alive": rs.alive,
        "arrived": rs.arrived,
        "silent": rs.silent,
    }
    fields.update(changes)
    return RobotState(**fields)  # type: ignore[arg-type]


def _with_robot(state: State, i: int, rs: RobotState) -> State:
    robots = list(state.robots)
    robots[i] = rs
    return State(tuple(robots), state.clock, state.links)


def _with_own(state: State, i: int, receipt: Receipt) -> State:
    rs = state.robots[i]
    return _with_robot(state, i, _replace_robot(rs, schedule=rs.schedule.replace(i, receipt)))
