"""The task state machine and the energy model, written against :mod:`~mrtm.model.ops`.

:class:`~mrtm.model.system.Model` runs these with :data:`~mrtm.model.ops.PY`; the
bounded model checker in :mod:`mrtm.properties` runs the very same functions on z3
terms.  Every decision is an ``ops.ite``: no Python ``if`` on robot data.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

from .errors import RuleError
from .ops import Ops
from .receipt import COLLECTION, NO_PLACE, Receipt, Schedule, TaskType, charger, treasure

if TYPE_CHECKING:
    from .rules import ExpiryRule, MergeRule
    from .system import Params


def free_treasure(ops: Ops, schedule: Schedule, n_treasures: int) -> Any:
    """Lowest treasure no receipt of ``schedule`` is picking (GO_TO_COLLECTION does not
    count), or ``NO_PLACE``."""
    chosen: Any = NO_PLACE
    for k in reversed(range(n_treasures)):
        taken = ops.or_(
            *(
                ops.and_(r.task == TaskType.GO_TO_PICK, r.prev_location == treasure(k))
                for r in schedule
            )
        )
        chosen = ops.ite(taken, chosen, treasure(k))
    return chosen


def charger_load(ops: Ops, schedule: Schedule, c: int) -> Any:
    """How many receipts of ``schedule`` go to, wait at or recharge at charger ``c``."""
    total: Any = 0
    for r in schedule:
        bound = ops.or_(
            r.task == TaskType.GO_TO_RECHARGE,
            r.task == TaskType.RECHARGING,
            r.task == TaskType.WAIT_FOR_RECHARGING,
        )
        total = total + ops.ite(ops.and_(bound, r.location == charger(c)), 1, 0)
    return total


def least_used_charger(ops: Ops, schedule: Schedule, n_chargers: int) -> Any:
    """The charger with the fewest GO_TO_RECHARGE/RECHARGING/WAIT receipts in
    ``schedule``; the lowest index on ties."""

    def count(c: int) -> Any:
        return charger_load(ops, schedule, c)

    best: Any = charger(0)
    best_count = count(0)
    for c in range(1, n_chargers):
        n = count(c)
        fewer = n < best_count
        best = ops.ite(fewer, charger(c), best)
        best_count = ops.ite(fewer, n, best_count)
    return best


def charger_free(ops: Ops, owns: Sequence[Receipt], place: Any) -> Any:
    """True state of the world: no robot's *own* receipt is RECHARGING at ``place``."""
    return ops.not_(
        ops.or_(*(ops.and_(r.task == TaskType.RECHARGING, r.location == place) for r in owns))
    )


def act(
    ops: Ops,
    p: Params,
    i: int,
    schedule: Schedule,
    energy: Any,
    carrying: Any,
    alive: Any,
    arrived: Any,
    owns: Sequence[Receipt],
    now: Any,
) -> tuple[Receipt, Any, Any]:
    """Robot ``i`` acts on its own receipt: ``(new own receipt, energy, carrying)``.

    ``owns`` are every robot's own receipts (for charger occupancy).  The new receipt
    keeps priority and distance (the owner rewrites its receipt in place) and is
    stamped ``now``; when nothing changes the receipt is returned as it was.
    """
    r = schedule[i]
    t = r.task

    def own(task: Any, location: Any, prev: Any) -> Receipt:
        return Receipt(task, location, i, prev, now, r.priority, r.distance)

    idle = own(TaskType.IDLE, NO_PLACE, NO_PLACE)
    c = least_used_charger(ops, schedule, p.n_chargers)
    k = free_treasure(ops, schedule, p.n_treasures)
    from_idle = ops.ite(
        energy < p.low_energy,
        own(TaskType.GO_TO_RECHARGE, c, c),
        ops.ite(k == NO_PLACE, r, own(TaskType.GO_TO_PICK, k, k)),
    )
    free_here = charger_free(ops, owns, r.location)
    charging = own(TaskType.RECHARGING, r.location, r.location)
    gained = energy + p.delta
    new = ops.ite(
        t == TaskType.IDLE,
        from_idle,
        ops.ite(
            t == TaskType.GO_TO_PICK,
            ops.ite(arrived, own(TaskType.GO_TO_COLLECTION, COLLECTION, r.prev_location), r),
            ops.ite(
                t == TaskType.GO_TO_COLLECTION,
                ops.ite(arrived, idle, r),
                ops.ite(
                    t == TaskType.GO_TO_RECHARGE,
                    ops.ite(
                        arrived,
                        ops.ite(
                            free_here,
                            charging,
                            own(TaskType.WAIT_FOR_RECHARGING, r.location, r.location),
                        ),
                        r,
                    ),
                    ops.ite(
                        t == TaskType.WAIT_FOR_RECHARGING,
                        ops.ite(free_here, charging, r),
                        ops.ite(
                            t == TaskType.RECHARGING, ops.ite(gained > p.high_energy, idle, r), r
                        ),
                    ),
                ),
            ),
        ),
    )
    active = ops.and_(alive, t != TaskType.DEAD)
    new_energy = ops.ite(ops.and_(active, t == TaskType.RECHARGING), gained, energy)
    picked = ops.and_(active, t == TaskType.GO_TO_PICK, arrived)
    dropped = ops.and_(active, t == TaskType.GO_TO_COLLECTION, arrived)
    new_carrying = ops.ite(picked, True, ops.ite(dropped, False, carrying))
    return ops.ite(active, new, r), new_energy, new_carrying


def drain(
    ops: Ops, p: Params, own: Receipt, energy: Any, carrying: Any, distance: Any, now: Any
) -> tuple[Receipt, Any, Any]:
    """One iteration's energy loss: ``(own receipt, energy, died)``.

    E - (alpha + beta*distance + gamma*carrying), floored at 0; at 0 the robot is DEAD
    (its receipt is rewritten every turn, as the authors' death check does).
    """
    loss = p.alpha + p.beta * distance + p.gamma * ops.ite(carrying, 1.0, 0.0)
    e = energy - loss
    e = ops.ite(e < 0, 0.0, e)
    died = e <= 0
    dead = Receipt(TaskType.DEAD, NO_PLACE, own.robot_id, NO_PLACE, now, own.priority, own.distance)
    return ops.ite(died, dead, own), e, died


def survives(ops: Ops, alive: Any, died: Any) -> Any:
    """Alive after an energy loss: alive before, and not dead of it (death is for good)."""
    return ops.and_(alive, ops.not_(died))


def heartbeat(ops: Ops, own: Receipt, now: Any, distance: Any) -> Receipt:
    """The owner re-stamps its receipt: timestamp ``now``, its distance to its target."""
    del ops  # nothing to decide: the heartbeat always writes
    return Receipt(
        own.task, own.location, own.robot_id, own.prev_location, now, own.priority, distance
    )


def _shape(value: Any) -> str:
    if isinstance(value, Schedule):
        return f"a schedule of {len(value)}"
    if isinstance(value, tuple):
        return "(" + ", ".join(_shape(v) for v in value) + ")"
    return type(value).__name__


def expire_schedule(
    ops: Ops, rule: ExpiryRule, schedule: Schedule, i: int, now: Any, threshold: Any
) -> Schedule:
    """Check Expiration on robot ``i``'s schedule: every peer's receipt through ``rule``.

    A robot never expires its own receipt.
    """
    out = []
    for k, r in enumerate(schedule):
        new = r if k == i else rule.expire(ops, r, now, threshold)
        if not isinstance(new, Receipt):
            raise RuleError(
                f"expiry rule {rule.name!r} must return a Receipt, got {type(new).__name__}"
            )
        out.append(new)
    return Schedule(tuple(out))


def exchange(
    ops: Ops,
    rule: MergeRule,
    a: Schedule,
    b: Schedule,
    alive_i: Any,
    i: int,
    j: int,
    now: Any,
) -> tuple[Schedule, Schedule]:
    """Robot ``i`` (holding ``a``) merges with neighbour ``j`` (holding ``b``).

    A dead robot starts no merges: the schedules stay as they were (others still
    merge with it on their own turns).
    """
    result = rule.merge(ops, a, b, i, j, now)
    if not (
        isinstance(result, tuple)
        and len(result) == 2
        and all(isinstance(s, Schedule) and len(s) == len(a) for s in result)
    ):
        raise RuleError(
            f"merge rule {rule.name!r} must return two schedules of {len(a)} receipts "
            f"(robot i's, robot j's), got {_shape(result)}"
        )
    return ops.ite(alive_i, result, (a, b))
