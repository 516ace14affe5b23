"""The compiled engine: the model-driven simulator's loop in numba, around derived rules.

Nothing here decides anything about the protocol.  The rules come compiled from
their one definition in :mod:`mrtm.model` (:mod:`~mrtm.reference_impl.kernels`
passes them in as ``expire``, ``merge``, ``turn`` and ``heartbeat``), the physics
from :mod:`~mrtm.reference_impl.physics`, the link test from
:func:`mrtm.model.connectivity.linked`.  What remains is the authors' iteration
order (:func:`mrtm.model.iteration_steps`) and the authors' counters, which
``tests/test_engine.py`` proves equal to the model-driven simulator's, step for step.

The loop runs a chunk of iterations and returns, so that the caller can show
progress and stop on Ctrl-C between chunks with everything done so far kept.
"""

# ruff: noqa: F821  (expire, merge, turn, heartbeat: bound per rule, see run())

from __future__ import annotations

import numpy as np
from numba import njit

from mrtm.model import NO_PLACE, TaskType
from mrtm.model.connectivity import linked as _linked_py

from . import physics

#: The link test of Check Connectivity, compiled from the model's definition.
linked = njit(cache=True)(_linked_py)

_GOCH = int(TaskType.GO_TO_RECHARGE)
_WAIT = int(TaskType.WAIT_FOR_RECHARGING)
_CHRG = int(TaskType.RECHARGING)
_COLL = int(TaskType.GO_TO_COLLECTION)
_IDLE = int(TaskType.IDLE)

#: The authors' counters, in the order of ``metrics``.
METRICS = ("dist", "goto", "wait", "recharging", "treasure")


@njit(cache=True)
def count(metrics, before, after):  # type: ignore[no-untyped-def]
    """The authors' counters, read off the task change one ``Act`` made."""
    if before == after:
        if after == _GOCH:
            metrics[1] += 1
        elif after == _WAIT:
            metrics[2] += 1
        elif after == _CHRG:
            metrics[3] += 1
    elif before == _COLL and after == _IDLE:
        metrics[4] += 1


@njit(cache=True)
def arrives(x, y, place, places, radius):  # type: ignore[no-untyped-def]
    """Is a robot at ``(x, y)`` strictly within ``radius`` of ``place``?"""
    if place == NO_PLACE:
        return False
    return physics.distance(x, y, places[place, 0], places[place, 1]) < radius


@njit(cache=True)
def target_distance(x, y, place, places):  # type: ignore[no-untyped-def]
    """Distance to ``place`` for the heartbeat; 0 without one."""
    if place == NO_PLACE:
        return 0.0
    return physics.distance(x, y, places[place, 0], places[place, 1])


def run(
    poses,
    I,
    D,
    E,
    C,
    A,
    R,
    prev,
    links,
    metrics,
    own_log,
    pose_log,
    it0,
    it1,
    threshold,
    sense,
    places,
    radius,
    imposed,
    record_every,
):  # type: ignore[no-untyped-def]
    """Iterations ``it0 .. it1-1`` in place (the clock is the iteration number).

    Not compiled here: :func:`mrtm.reference_impl.kernels.compile_profile` compiles
    this loop once per rule, with ``expire``, ``merge``, ``turn`` and ``heartbeat``
    bound to that rule's kernels (so numba inlines them and caches the result per rule).

    ``threshold < 0``: expiry off.  ``imposed`` is an (L, n, n) link schedule (L = 0:
    links from the sensing range; past L the last row holds).  ``own_log[it]``
    receives each robot's own task at the start of iteration ``it``; ``pose_log``
    the poses every ``record_every`` iterations.
    """
    n = poses.shape[1]
    step = np.zeros(n)
    tx = np.empty(n)
    ty = np.empty(n)
    for it in range(it0, it1):
        now = it
        for i in range(n):
            own_log[it, i] = I[i, i, 0]
        if record_every > 0 and it % record_every == 0:
            pose_log[it // record_every] = poses
        metrics[0] += physics.travelled(prev[0], prev[1], poses, step)
        if imposed.shape[0] > 0:
            row = min(it, imposed.shape[0] - 1)
            for a in range(n):
                for b in range(n):
                    links[a, b] = imposed[row, a, b]
        else:
            for a in range(n):
                links[a, a] = False
                for b in range(a + 1, n):
                    ok = linked(poses[0, a], poses[1, a], poses[0, b], poses[1, b], sense)
                    links[a, b] = ok
                    links[b, a] = ok
        if threshold >= 0:
            for h in range(n):
                expire(I, D, h, now, threshold)
        for i in range(n):
            tx[i] = poses[0, i]
            ty[i] = poses[1, i]
        for i in range(n):
            if arrives(poses[0, i], poses[1, i], I[i, i, 1], places, radius):
                R[i] = True
            for j in range(n):
                if links[i, j]:
                    merge(I, D, A, i, j, now)
            before, after, target = turn(I, D, E, C, A, R, i, now, step[i])
            count(metrics, before, after)
            if target != NO_PLACE:
                tx[i] = places[target, 0]
                ty[i] = places[target, 1]
            heartbeat(I, D, i, now, target_distance(poses[0, i], poses[1, i], target, places))
        for i in range(n):
            prev[0, i] = poses[0, i]
            prev[1, i] = poses[1, i]
        physics.drive(poses, tx, ty)
