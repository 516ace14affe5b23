"""What the browser explorer shows (``mrtm explore``), as data: a run step by step.

A *view* is a JSON-ready dict: per state of a run, the action that led to it, the
belief table (:func:`mrtm.traces.text.state_cells`: what robot R believes about
robot S, wrong beliefs marked), the cells that step changed, the properties the
monitors flag at that step, and for an ``Exchange`` the two robots' copies before
and after it.  :func:`trace_view` is a replayed trace; :func:`scenario_view` a path
of actions chosen from a checker scenario's initial state (as in Stateright's
explorer: the actions enabled in the state reached are offered next).  Everything
here reads the model; nothing decides a rule again.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from mrtm.model import (
    Action,
    ConfigError,
    Exchange,
    Model,
    Receipt,
    State,
    TaskType,
    Tick,
)
from mrtm.model.receipt import movement_target
from mrtm.properties.catalog import ALGEBRA, CATALOG, RUN_PROPERTIES
from mrtm.properties.monitors import Monitor
from mrtm.reference_impl.sim import place_table

from .format import describe_action
from .replay import Replay
from .text import cell, disagreements, state_cells

#: The longest path of chosen actions a scenario view follows (a URL stays short).
MAX_PATH = 400

#: The run properties that need no fairness: what a free choice of actions can break.
SAFETY = tuple(sorted(p for p in RUN_PROPERTIES if CATALOG[p].kind == "always"))

#: Said on every scenario view: its monitors see actions chosen freely.
FREE_CHOICE = (
    "you choose the actions freely: the monitors of eventual_consistency and "
    "no_permanent_deadlock assume every robot acts in every iteration (the checkers' "
    "fairness), so here they can flag a run no fair schedule makes (ticking without acting)"
)


def _receipt(r: Receipt) -> dict[str, Any]:
    return {
        "cell": cell(r),
        "task": TaskType(r.task).name,
        "priority": r.priority,
        "timestamp": r.timestamp,
        "distance": r.distance,
        "location": r.location,
        "prev_location": r.prev_location,
    }


def _exchange(pre: State, post: State, ex: Exchange) -> dict[str, Any]:
    """The two schedules of an exchange, slot by slot: each robot's copy before and
    after, and which fields the copies differ in (what the rule compared)."""
    i, j = ex.robot, ex.peer
    slots = []
    for m in range(len(pre.robots)):
        a, b = pre.robots[i].schedule[m], pre.robots[j].schedule[m]
        fields = [
            f
            for f in ("priority", "timestamp", "distance", "task")
            if getattr(a, f) != getattr(b, f)
        ]
        contested = (
            a.task == TaskType.GO_TO_PICK
            and b.task == TaskType.GO_TO_PICK
            and a.prev_location == b.prev_location
            and a.robot_id != b.robot_id
        )
        slots.append(
            {
                "about": m,
                "before": [_receipt(a), _receipt(b)],
                "after": [
                    _receipt(post.robots[i].schedule[m]),
                    _receipt(post.robots[j].schedule[m]),
                ],
                "differ_in": fields,
                "changed": [post.robots[i].schedule[m] != a, post.robots[j].schedule[m] != b],
                "contested": contested,
            }
        )
    # a pick conflict shows across slots: the two own receipts on one treasure
    oi, oj = pre.own(i), pre.own(j)
    conflict = (
        oi.task == TaskType.GO_TO_PICK
        and oj.task == TaskType.GO_TO_PICK
        and oi.prev_location == oj.prev_location
    )
    return {"robots": [i, j], "slots": slots, "pick_conflict": conflict}


def _robots(s: State) -> list[dict[str, Any]]:
    return [
        {
            "id": k,
            "own": cell(s.own(k)),
            "task": TaskType(s.own(k).task).name,
            "energy": rs.energy,
            "alive": rs.alive,
            "silent": rs.silent,
            "carrying": rs.carrying,
        }
        for k, rs in enumerate(s.robots)
    ]


def _beliefs(s: State, prev_cells: list[list[str]] | None) -> dict[str, Any]:
    """What every view shows of a state: the belief table, its wrong cells, the cells
    changed since ``prev_cells`` (the state before), the links and the robots."""
    cells, marks = state_cells(s)
    return {
        "clock": s.clock,
        "links": [list(lk) for lk in s.links],
        "cells": cells,
        "wrong": marks,
        "changed": [
            [prev_cells is not None and prev_cells[r][m] != c for m, c in enumerate(row)]
            for r, row in enumerate(cells)
        ],
        "disagreements": disagreements(s),
        "robots": _robots(s),
    }


def run_view(
    model: Model,
    states: Sequence[State],
    actions: Sequence[Action],
    threshold: int | None,
    first: int | None = None,
    prop: str | None = None,
) -> list[dict[str, Any]]:
    """One entry per state of the run ``states``/``actions`` (``states[k + 1]`` after
    ``actions[k]``), with every run property's monitor beside it (and the merge law
    ``prop``, if it is one: broken by the schedules an exchange meets); ``first``: the
    step at which the run's own property is first violated (marked)."""
    reach = [prop] if prop in ALGEBRA else []
    mon = Monitor(model, properties=sorted(RUN_PROPERTIES), reach=reach, threshold=threshold)
    ghost = mon.init(states[0])
    out = []
    it = 0
    prev_cells: list[list[str]] | None = None
    for k, s in enumerate(states):
        bad: list[str] = []
        action = actions[k - 1] if k else None
        if action is None:
            bad = mon.violations_at_start(s)
        else:
            ghost, bad = mon.step(ghost, states[k - 1], action, s)
        entry: dict[str, Any] = {
            "step": k - 1,
            "iteration": it,
            "action": describe_action(action) if action is not None else "(initial state)",
            **_beliefs(s, prev_cells),
            "violated": sorted(set(bad)),
            "first_violation": first is not None and k - 1 == first,
            "waiting": list(ghost.idle_wait),
            "stable_window": ghost.window,
        }
        if isinstance(action, Exchange):
            entry["exchange"] = _exchange(states[k - 1], s, action)
        out.append(entry)
        prev_cells = entry["cells"]
        if isinstance(action, Tick):
            it += 1
    return out


def descriptions() -> dict[str, str]:
    """What each property the views flag says (the catalog's words): why a violation
    is one."""
    return {p.name: p.doc for p in CATALOG.values() if p.name in RUN_PROPERTIES or p.algebra}


def trace_view(rep: Replay, model: Model) -> dict[str, Any]:
    """The explorer's view of a replayed trace (``model``: the params and profile it
    was replayed with)."""
    t = rep.trace
    threshold = t.threshold if t is not None else model.params.expiration
    steps = run_view(model, rep.states, rep.actions, threshold, rep.violated_at, rep.property)
    return {
        "mode": "trace",
        "source": t.source if t is not None else "",
        "profile": rep.profile,
        "property": rep.property,
        "verdict": rep.verdict,
        "violated_at": rep.violated_at,
        "loop": t.loop if t is not None else None,
        "n": model.params.n_robots,
        "treasures": model.params.n_treasures,
        "chargers": model.params.n_chargers,
        "notes": list(rep.notes),
        "descriptions": descriptions(),
        "steps": steps,
    }


def sim_view(rep: Any) -> dict[str, Any]:
    """The explorer's view of a physical replay (``traces.physical.replay_sim``): one
    entry per iteration of the simulated run, with the robots' poses and the places
    of the arena (only the treasures and chargers the trace's parameters have)."""
    run = rep.run
    params = run.config.params
    layout = run.config.layout
    places = [
        {"kind": "treasure", "id": k, "x": x, "y": y}
        for k, (x, y) in enumerate(layout.treasures[: params.n_treasures])
    ] + [
        {"kind": "charger", "id": k, "x": x, "y": y}
        for k, (x, y) in enumerate(layout.chargers[: params.n_chargers])
    ]
    places.append(
        {"kind": "collection", "id": 0, "x": layout.collection[0], "y": layout.collection[1]}
    )
    coords = place_table(layout)  # the simulator's own: place code -> (x, y)
    steps = []
    prev_cells: list[list[str]] | None = None
    viol = None if rep.violated_iteration is None else rep.violated_iteration + 1
    for it, s in enumerate(rep.tick_states):
        pose = run.poses[it]
        heading = []
        for k in range(params.n_robots):
            place = movement_target(s.own(k))  # NO_PLACE (-1): standing still
            heading.append(None if place < 0 else [float(x) for x in coords[place]])
        entry = {
            "step": it - 1,
            "iteration": it,
            "action": "(initial state)" if it == 0 else f"after {it} iteration(s)",
            **_beliefs(s, prev_cells),
            # violated in iteration j: shown on the state after it, as the text replay does
            "violated": [rep.property] if viol == it else [],
            "first_violation": viol == it,
            "poses": [[float(pose[0, k]), float(pose[1, k])] for k in range(params.n_robots)],
            "heading": heading,
            "waiting": [],
            "stable_window": 0,
        }
        steps.append(entry)
        prev_cells = entry["cells"]
    t = rep.trace
    return {
        "mode": "trace",
        "world": "sim",
        "source": t.source if t is not None else "",
        "profile": rep.profile,
        "property": rep.property,
        "verdict": rep.verdict,
        "violated_at": rep.violated_iteration,  # its state: violated_at + 1, as in a trace
        "loop": None,
        "n": params.n_robots,
        "treasures": params.n_treasures,
        "chargers": params.n_chargers,
        "arena": {
            "x": list(run.config.resolved_world.arena_x),
            "y": list(run.config.resolved_world.arena_y),
            "places": places,
            "arrival": layout.arrival,
        },  # fmt: skip
        "notes": list(rep.notes),
        "descriptions": descriptions(),
        "steps": steps,
    }


def first_divergence(a: dict[str, Any], b: dict[str, Any]) -> int | None:
    """The first state index at which two views' belief tables differ (``None``: never,
    as far as the shorter goes)."""
    for k, (x, y) in enumerate(zip(a["steps"], b["steps"], strict=False)):
        if x["cells"] != y["cells"]:
            return k
    return None


def parse_path(text: str) -> list[int]:
    """``"0.3.1"`` -> ``[0, 3, 1]``: the indices of chosen actions (one clear line if
    the text is not that)."""
    if not text:
        return []
    parts = text.split(".")
    if len(parts) > MAX_PATH or not all(p.isdigit() and len(p) <= 4 for p in parts):
        raise ConfigError(
            f"path {text[:40]!r}: expected action indices separated by dots (at most "
            f"{MAX_PATH}), e.g. 0.3.1"
        )
    return [int(p) for p in parts]


def scenario_view(
    model: Model, initial: State, path: Sequence[int], threshold: int | None, name: str
) -> dict[str, Any]:
    """The run that chooses action ``path[k]`` among those :meth:`Model.enabled` offers
    in the k-th state, and what is enabled at its end."""
    states, actions = [initial], []
    for k, choice in enumerate(path):
        offered = model.enabled(states[-1])
        if not 0 <= choice < len(offered):
            raise ConfigError(
                f"path step {k}: action {choice} is not enabled there (0..{len(offered) - 1})"
            )
        actions.append(offered[choice])
        states.append(model.step(states[-1], offered[choice]))
    enabled = [describe_action(a) for a in model.enabled(states[-1])]
    return {
        "mode": "scenario",
        "scenario": name,
        "profile": model.profile.name,
        "n": model.params.n_robots,
        "treasures": model.params.n_treasures,
        "chargers": model.params.n_chargers,
        "path": list(path),
        "enabled": enabled,
        "notes": [FREE_CHOICE],
        "descriptions": descriptions(),
        "steps": run_view(model, states, actions, threshold),
    }


def find_from(
    model: Model,
    initial: State,
    path: Sequence[int],
    threshold: int | None,
    max_states: int = 20_000,
    properties: Sequence[str] | None = None,
) -> dict[str, Any]:
    """The shortest continuation of ``path`` (breadth first over :meth:`Model.enabled`,
    with the run properties' monitors) to a step that violates one of
    ``properties`` (default: the safety ones, :data:`SAFETY`: the free choice of
    actions here has no fairness, so a liveness monitor would flag a run in which the
    robots simply never act; ``mrtm check`` decides those under its fairness).  The budget is a count of distinct
    (state, monitor) pairs, never time, so the answer is the same on any machine:
    ``{"found": True, "path": [...], "property": name}``, or ``{"found": False,
    "states": k, "exhausted": bool}`` (exhausted: no violation is reachable at all)."""
    props = sorted(SAFETY if properties is None else properties)
    unknown = [p for p in props if p not in RUN_PROPERTIES]
    if unknown:
        raise ConfigError(
            f"unknown run property {unknown[0]!r}; available={sorted(RUN_PROPERTIES)}"
        )
    mon = Monitor(model, properties=props, threshold=threshold)
    state, ghost = initial, mon.init(initial)
    for k, choice in enumerate(path):
        offered = model.enabled(state)
        if not 0 <= choice < len(offered):
            raise ConfigError(f"path step {k}: action {choice} is not enabled there")
        nxt = model.step(state, offered[choice])
        ghost, _ = mon.step(ghost, state, offered[choice], nxt)
        state = nxt
    seen = {(state, ghost)}
    frontier: list[tuple[State, Any, tuple[int, ...]]] = [(state, ghost, ())]
    while frontier:
        nxt_frontier = []
        for s, g, suffix in frontier:
            if len(path) + len(suffix) + 1 > MAX_PATH:  # the page could not show it
                return {"found": False, "states": len(seen), "exhausted": False}
            for idx, action in enumerate(model.enabled(s)):
                post = model.step(s, action)
                g2, bad = mon.step(g, s, action, post)
                hit = [p for p in props if p in bad]
                if hit:
                    return {"found": True, "path": [*path, *suffix, idx], "property": hit[0]}
                if (post, g2) in seen:
                    continue
                if len(seen) >= max_states:
                    return {"found": False, "states": len(seen), "exhausted": False}
                seen.add((post, g2))
                nxt_frontier.append((post, g2, (*suffix, idx)))
        frontier = nxt_frontier
    return {"found": False, "states": len(seen), "exhausted": True}


__all__ = [
    "FREE_CHOICE",
    "SAFETY",
    "find_from",
    "MAX_PATH",
    "first_divergence",
    "parse_path",
    "run_view",
    "scenario_view",
    "sim_view",
    "trace_view",
]
