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
from mrtm.model.counters import surplus_pickers as _surplus_pickers_py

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
#: What a run reports: the authors' counters, then the double picks
#: (:func:`mrtm.model.counters.surplus_pickers`, summed over the iterations).
RUN_METRICS = METRICS + ("double",)

#: The double-pick count, compiled from the model's definition.
surplus_pickers = njit(cache=True)(_surplus_pickers_py)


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


@njit(cache=True, inline="always")
def _record(pairs, m, a, b):  # type: ignore[no-untyped-def]
    """Pair ``m`` is ``(a, b)`` if ``pairs`` has room for it (else it is only counted)."""
    if m < pairs.shape[0]:
        pairs[m, 0] = a
        pairs[m, 1] = b
    return m + 1


@njit(cache=True)
def pairs_of_matrix(links, pairs):  # type: ignore[no-untyped-def]
    """The pairs ``a < b`` set in ``links``, in order, into ``pairs``; returns how many
    there are (more than ``pairs`` holds: only the first are written)."""
    n = links.shape[0]
    m = 0
    for a in range(n):
        for b in range(a + 1, n):
            if links[a, b]:
                m = _record(pairs, m, a, b)
    return m


@njit(cache=True)
def pairs_in_range(poses, sense, key, order, pairs):  # type: ignore[no-untyped-def]
    """The pairs ``a < b`` that Check Connectivity links (:func:`linked`, the model's
    test), found without visiting all N^2 pairs: robots are sorted into square cells
    of side ``sense``, and a robot is tested only against those of its own and the
    eight cells around it, which hold every robot nearer than ``sense``.  Returns how
    many pairs there are; more than ``pairs`` holds are counted, not written.  The
    order of the pairs is unspecified (:func:`adjacency` sorts the neighbours)."""
    n = poses.shape[1]
    if n < 2 or not sense > 0:
        return 0
    x0 = poses[0, 0]
    y0 = poses[1, 0]
    x1 = x0
    y1 = y0
    for i in range(n):
        x0 = min(x0, poses[0, i])
        y0 = min(y0, poses[1, i])
        x1 = max(x1, poses[0, i])
        y1 = max(y1, poses[1, i])
    # a hair wider than the range, so that rounding in the cell arithmetic cannot put
    # two robots nearer than the range two cells apart
    side = sense * 1.000001 + 1e-12 * (abs(x0) + abs(x1) + abs(y0) + abs(y1) + 1.0)
    # at most about 4 n cells: a range far below the spread must not make a grid of
    # billions of cells (bigger cells still hold every pair in range)
    while ((x1 - x0) / side + 1) * ((y1 - y0) / side + 1) > 4 * n + 16:
        side *= 2
    cols = np.int64((x1 - x0) / side) + 3  # a spare column and row on every side
    rows = np.int64((y1 - y0) / side) + 3
    first = np.zeros(cols * rows + 1, np.int64)  # counting sort of the robots by cell
    for i in range(n):
        key[i] = (
            (np.int64((poses[0, i] - x0) / side) + 1) * rows
            + np.int64((poses[1, i] - y0) / side)
            + 1
        )
        first[key[i] + 1] += 1
    for c in range(cols * rows):
        first[c + 1] += first[c]
    for i in range(n):  # robots of a cell in ascending id order
        order[first[key[i]]] = i
        first[key[i]] += 1
    for c in range(cols * rows, 0, -1):  # back to each cell's first place
        first[c] = first[c - 1]
    first[0] = 0
    m = 0
    for i in range(n):
        for dx in range(-1, 2):
            for dy in range(-1, 2):
                c = key[i] + dx * rows + dy
                for q in range(first[c], first[c + 1]):
                    j = order[q]
                    if j > i and linked(poses[0, i], poses[1, i], poses[0, j], poses[1, j], sense):
                        m = _record(pairs, m, i, j)
    return m


@njit(cache=True)
def adjacency(n, pairs, n_pairs, start, nbr):  # type: ignore[no-untyped-def]
    """Each robot's neighbours, ascending (the order the authors merge in):
    ``nbr[start[i] : start[i + 1]]``."""
    for i in range(n + 1):
        start[i] = 0
    for q in range(n_pairs):
        start[pairs[q, 0] + 1] += 1
        start[pairs[q, 1] + 1] += 1
    for i in range(n):
        start[i + 1] += start[i]
    fill = start[:n].copy()
    for q in range(n_pairs):
        a = pairs[q, 0]
        b = pairs[q, 1]
        nbr[fill[a]] = b
        fill[a] += 1
        nbr[fill[b]] = a
        fill[b] += 1
    for i in range(n):  # insertion sort: a robot has few neighbours
        for q in range(start[i] + 1, start[i + 1]):
            v = nbr[q]
            p = q - 1
            while p >= start[i] and nbr[p] > v:
                nbr[p + 1] = nbr[p]
                p -= 1
            nbr[p + 1] = v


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
    # the link pairs (a < b) of the iteration, and each robot's neighbours from them
    pairs = np.empty((4 * n + 16, 2), np.int64)
    n_pairs = pairs_of_matrix(links, pairs)
    if n_pairs > pairs.shape[0]:
        pairs = np.empty((n_pairs, 2), np.int64)
        n_pairs = pairs_of_matrix(links, pairs)
    start = np.zeros(n + 1, np.int64)
    nbr = np.empty(2 * pairs.shape[0], np.int64)
    key = np.empty(n, np.int64)
    order = np.empty(n, np.int64)
    own_task = np.empty(n, np.int64)
    own_prev = np.empty(n, np.int64)
    step = np.zeros(n)
    tx = np.empty(n)
    ty = np.empty(n)
    for it in range(it0, it1):
        now = it
        for i in range(n):
            own_log[it, i] = I[i, i, 0]
            own_task[i] = I[i, i, 0]
            own_prev[i] = I[i, i, 2]
        metrics[5] += surplus_pickers(own_task, own_prev)
        if record_every > 0 and it % record_every == 0:
            pose_log[it // record_every] = poses
        metrics[0] += physics.travelled(prev[0], prev[1], poses, step)
        if imposed.shape[0] > 0:
            row = min(it, imposed.shape[0] - 1)
            for a in range(n):
                for b in range(n):
                    links[a, b] = imposed[row, a, b]
            n_pairs = pairs_of_matrix(links, pairs)
            if n_pairs > pairs.shape[0]:
                pairs = np.empty((2 * n_pairs, 2), np.int64)
                n_pairs = pairs_of_matrix(links, pairs)
        else:
            for q in range(n_pairs):  # only the last iteration's links were set
                links[pairs[q, 0], pairs[q, 1]] = False
                links[pairs[q, 1], pairs[q, 0]] = False
            n_pairs = pairs_in_range(poses, sense, key, order, pairs)
            if n_pairs > pairs.shape[0]:  # more links than room: grow, find them again
                pairs = np.empty((2 * n_pairs, 2), np.int64)
                n_pairs = pairs_in_range(poses, sense, key, order, pairs)
            for q in range(n_pairs):
                links[pairs[q, 0], pairs[q, 1]] = True
                links[pairs[q, 1], pairs[q, 0]] = True
        if nbr.shape[0] < 2 * n_pairs:
            nbr = np.empty(2 * pairs.shape[0], np.int64)
        adjacency(n, pairs, n_pairs, start, nbr)
        if threshold >= 0:
            for h in range(n):
                expire(I, D, h, now, threshold)
        for i in range(n):
            tx[i] = poses[0, i]
            ty[i] = poses[1, i]
        for i in range(n):
            if arrives(poses[0, i], poses[1, i], I[i, i, 1], places, radius):
                R[i] = True
            for q in range(start[i], start[i + 1]):  # in ascending id order
                merge(I, D, A, i, nbr[q], now)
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
