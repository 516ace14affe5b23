"""Every reachable state of a small scenario, at machine speed: the compiled kernels
driven breadth first over every environment choice.

The explicit checker (:mod:`mrtm.properties.explore`) steps the Python model; this
module runs the same iteration (:func:`mrtm.model.iteration_steps`: silence, links,
Check Expiration, then per robot arrival, exchanges, drain, Act, heartbeat, then the
tick) on the kernels :mod:`~mrtm.reference_impl.kernels` derives from
:mod:`mrtm.model.machine`, so no rule is written here.  The environment's choices
are those of :class:`mrtm.properties.iteration.IterationModel` (links, arrivals of
travelling robots, who falls silent), in the same order; the search is breadth
first, so its levels, state counts and transition counts equal the Python
explorer's (``tests/test_statespace.py``).

A state is stored as a row of ``int16`` under the time abstraction of
:func:`mrtm.properties.explore.abstract_key` (ages, ranked beyond the horizon; the
initial timestamp's age capped): ``6 n^2 + 5 n`` numbers, a receipt's task,
location, previous location, age code, priority and distance code, then per robot
energy code, carrying, alive, arrived and silent.  Floats (distances, energies) are
stored as codes into a table of the distinct values met.  To step a row it is made
concrete again: the clock is exact while the initial timestamp's age is below the
cap, else any clock beyond it (``FAR``) serves, since the abstraction is exact.

The visited set is an open-addressing hash table of row indices; the rows are the
breadth-first queue themselves.  Budgets are counts (``max_states``, ``max_depth``).
"""

# ruff: noqa: F821  (expire, merge, turn, heartbeat: bound per rule, see explore())

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass
from itertools import combinations
from typing import Any

import numpy as np
from numba import njit

from mrtm.model import (
    COLLECTION,
    NO_PLACE,
    NO_TIME,
    TRAVEL_TASKS,
    Env,
    Params,
    Profile,
    link_choices,
    subsets,
)
from mrtm.model.receipt import initial_schedule

#: The most robots a search handles (a state has 2^(n(n-1)/2) link sets).
MAX_ROBOTS = 4

#: The clock a row is stepped at once the initial timestamp's age is saturated.
FAR = 1 << 30

_T0, _T1, _T2 = (int(t) for t in TRAVEL_TASKS)
_NO_TIME = NO_TIME


@njit(cache=True)
def _hash(words):  # type: ignore[no-untyped-def]
    h = np.uint64(0x9E3779B97F4A7C15)
    for v in words:
        h = (h ^ np.uint64(v)) * np.uint64(0xBF58476D1CE4E5B9)
        h ^= h >> np.uint64(31)
    # splitmix64's finalizer: the slot is taken from the low bits
    h ^= h >> np.uint64(30)
    h *= np.uint64(0xBF58476D1CE4E5B9)
    h ^= h >> np.uint64(27)
    h *= np.uint64(0x94D049BB133111EB)
    return h ^ (h >> np.uint64(31))


@njit(cache=True)
def _lookup(table, words, row):  # type: ignore[no-untyped-def]
    """Slot of ``row`` (as int64 words) in ``table``: holding its index + 1, or 0."""
    mask = table.shape[0] - 1
    slot = np.int64(_hash(row) & np.uint64(mask))
    w = row.shape[0]
    while True:
        idx = table[slot]
        if idx == 0:
            return slot
        s = words[idx - 1]
        same = True
        for c in range(w):
            if s[c] != row[c]:
                same = False
                break
        if same:
            return slot
        slot = (slot + 1) & mask


@njit(cache=True)
def _rehash(table, words, count):  # type: ignore[no-untyped-def]
    new = np.zeros(table.shape[0] * 2, np.int64)
    for i in range(count):
        new[_lookup(new, words, words[i])] = i + 1
    return new


@njit(cache=True)
def _code(fvals, nf, x):  # type: ignore[no-untyped-def]
    """The code of float ``x`` (``-0.0`` is ``0.0``, as in the Python key); a new value
    is appended.  Returns ``(code, count of values)``; code ``-1``: the table is full."""
    x = x + 0.0
    c = 0
    while c < nf:
        if fvals[c] == x:
            return c, nf
        c += 1
    if nf == fvals.shape[0]:
        return -1, nf
    fvals[nf] = x
    return nf, nf + 1


@njit(cache=True)
def _decode(row, n, cap, fvals, I, D, E, C, A, R, S):  # type: ignore[no-untyped-def]
    """Fill the arrays from ``row``; returns the clock it is stepped at."""
    clock = FAR
    for pos in range(3, 6 * n * n, 6):
        a = row[pos]
        if a < 0 and -1 - a <= cap:  # the initial timestamp, its age still exact
            clock = -1 - a + _NO_TIME
    pos = 0
    for h in range(n):
        for k in range(n):
            I[h, k, 0] = row[pos]
            I[h, k, 1] = row[pos + 1]
            I[h, k, 2] = row[pos + 2]
            a = np.int64(row[pos + 3])  # (int16 arithmetic would overflow in Python)
            I[h, k, 3] = _NO_TIME if a < 0 else clock - a
            I[h, k, 4] = row[pos + 4]
            D[h, k] = fvals[row[pos + 5]]
            pos += 6
    for i in range(n):
        E[i] = fvals[row[pos]]
        C[i] = row[pos + 1] != 0
        A[i] = row[pos + 2] != 0
        R[i] = row[pos + 3] != 0
        S[i] = row[pos + 4] != 0
        pos += 5
    return clock


@njit(cache=True)
def _encode(n, cap, clock, I, D, E, C, A, R, S, fvals, nf, olds, out):  # type: ignore[no-untyped-def]
    """Write the abstract row of the arrays into ``out``; returns the float count
    (``-1``: the float table overflowed)."""
    m = 0  # distinct ages beyond the cap, ascending: their ranks are their codes
    pos = 0
    for h in range(n):
        for k in range(n):
            out[pos] = I[h, k, 0]
            out[pos + 1] = I[h, k, 1]
            out[pos + 2] = I[h, k, 2]
            out[pos + 4] = I[h, k, 4]
            c, nf = _code(fvals, nf, D[h, k])
            if c < 0:
                return -1
            out[pos + 5] = c
            ts = I[h, k, 3]
            if ts == _NO_TIME:
                out[pos + 3] = -1 - min(clock - _NO_TIME, cap + 1)
            else:
                a = clock - ts
                out[pos + 3] = a
                if a > cap:
                    j = 0
                    while j < m and olds[j] < a:
                        j += 1
                    if j == m or olds[j] != a:
                        for q in range(m, j, -1):
                            olds[q] = olds[q - 1]
                        olds[j] = a
                        m += 1
            pos += 6
    if m > 0:
        pos = 0
        for h in range(n):
            for k in range(n):
                a = out[pos + 3]
                if I[h, k, 3] != _NO_TIME and clock - I[h, k, 3] > cap:
                    a = clock - I[h, k, 3]
                    j = 0
                    while olds[j] != a:
                        j += 1
                    out[pos + 3] = cap + 1 + j
                pos += 6
    for i in range(n):
        c, nf = _code(fvals, nf, E[i])
        if c < 0:
            return -1
        out[pos] = c
        out[pos + 1] = C[i]
        out[pos + 2] = A[i]
        out[pos + 3] = R[i]
        out[pos + 4] = S[i]
        pos += 5
    return nf


@njit(cache=True)
def _next_level(LI, LD, LE, LC, LA, LR, i):  # type: ignore[no-untyped-def]
    # Loops, not slice assignments: numba's slice assignment costs seconds to compile
    # in every rule's successor function.
    n = LI.shape[1]
    for h in range(n):
        for k in range(n):
            for f in range(5):
                LI[i + 1, h, k, f] = LI[i, h, k, f]
            LD[i + 1, h, k] = LD[i, h, k]
        LE[i + 1, h] = LE[i, h]
        LC[i + 1, h] = LC[i, h]
        LA[i + 1, h] = LA[i, h]
        LR[i + 1, h] = LR[i, h]


@njit(cache=True)
def _clear(links, ok):  # type: ignore[no-untyped-def]
    links[:, :] = False
    ok[:, :] = False


@njit(cache=True)
def _grow(a, count):  # type: ignore[no-untyped-def]
    b = np.empty((count * 2,) + a.shape[1:], a.dtype)
    fa = a.reshape(-1)
    fb = b.reshape(-1)
    for c in range(count * (fa.shape[0] // a.shape[0])):
        fb[c] = fa[c]
    return b


def successors(  # type: ignore[no-untyped-def]
    rows, lo, hi, n, cap, threshold, pair_a, pair_b, link_index, subset_index, dist,
    fvals, nf, leaves, leaf_ok, leaf_arr,
):  # fmt: skip
    """Step rows ``lo .. hi-1`` under every environment choice but silence, into
    ``leaves[r - lo, link set, arrival subset]``.  Not compiled here:
    kernels.compile_explorer binds it to a rule's kernels, as the engine's loop is.

    One iteration is a sequence of robot turns, and robot ``i``'s turn depends only on
    the choices about robots ``<= i`` (its arrival, its links): the choices are walked
    depth first, robot by robot, so a prefix of turns is computed once for all its
    continuations.  Falling silent changes nothing the kernels read (the silence of
    a successor is stamped on its row by :func:`_insert`), and a silent robot's links
    stay down.

    ``link_index[mask]``: the Python order's index of a link set (bit ``p``: pair
    ``(pair_a[p], pair_b[p])``); ``subset_index[m, pm]``: the index of a subset of
    ``m`` travelling robots (``pm``: a mask over their positions); ``dist[i, place]``:
    robot ``i``'s distance for the heartbeat.  ``threshold < 0``: expiry off.
    Returns the float count (``-1``: the float table overflowed).
    """
    n_pairs = pair_a.shape[0]
    LI = np.empty((n + 1, n, n, 5), np.int64)  # level i: the arrays before robot i's turn
    LD = np.empty((n + 1, n, n))
    LE = np.empty((n + 1, n))
    LC = np.zeros((n + 1, n), np.bool_)
    LA = np.zeros((n + 1, n), np.bool_)
    LR = np.zeros((n + 1, n), np.bool_)
    S0 = np.zeros(n, np.bool_)
    links = np.zeros((n, n), np.bool_)
    choice = np.zeros(n + 1, np.int64)
    n_choices = np.zeros(n + 1, np.int64)
    n_free = np.zeros(n, np.int64)
    partner = np.zeros((n, n), np.int64)
    is_trav = np.zeros(n, np.bool_)
    pos_of = np.zeros(n, np.int64)
    olds = np.empty(n * n + 1, np.int64)
    for r in range(lo, hi):
        out = r - lo
        now = _decode(rows[r], n, cap, fvals, LI[0], LD[0], LE[0], LC[0], LA[0], LR[0], S0)
        if threshold >= 0:  # Check Expiration reads nothing the environment chooses
            for h in range(n):
                expire(LI[0], LD[0], h, now, threshold)
        m = 0
        for k in range(n):
            t = LI[0, k, k, 0]
            is_trav[k] = LA[0, k] and (t == _T0 or t == _T1 or t == _T2)
            if is_trav[k]:
                pos_of[k] = m
                m += 1
        _clear(links, leaf_ok[out])
        for i in range(n):  # a silent robot's links stay down: no choice about them
            free = 0
            for j in range(i + 1, n):
                if not (S0[i] or S0[j]):
                    partner[i, free] = j
                    free += 1
            n_free[i] = free
            n_choices[i] = (2 if is_trav[i] else 1) << free
        i = 0
        choice[0] = 0
        while i >= 0:
            if choice[i] == n_choices[i]:
                i -= 1
                if i >= 0:
                    choice[i] += 1
                continue
            c = choice[i]
            arrive = False
            if is_trav[i]:
                arrive = (c & 1) == 1
                c >>= 1
            for q in range(n_free[i]):
                j = partner[i, q]
                up = ((c >> q) & 1) == 1
                links[i, j] = up
                links[j, i] = up
            _next_level(LI, LD, LE, LC, LA, LR, i)
            I = LI[i + 1]
            D = LD[i + 1]
            E = LE[i + 1]
            C = LC[i + 1]
            A = LA[i + 1]
            R = LR[i + 1]
            t = I[i, i, 0]
            if arrive and A[i] and (t == _T0 or t == _T1 or t == _T2):
                R[i] = True
            me = np.int64(i)  # not a literal: one compiled kernel for every robot
            for j in range(n):
                if links[i, j]:
                    merge(I, D, A, me, np.int64(j), now)
            _b, _a, target = turn(I, D, E, C, A, R, me, now, 0.0)
            heartbeat(I, D, me, now, 0.0 if target == NO_PLACE else dist[i, target])
            if i + 1 < n:
                i += 1
                choice[i] = 0
                continue
            lm = 0  # a leaf: every choice made
            for p in range(n_pairs):
                if links[pair_a[p], pair_b[p]]:
                    lm |= 1 << p
            pm = 0
            arr = 0
            for k in range(n):
                if is_trav[k] and (choice[k] & 1) == 1:
                    pm |= 1 << pos_of[k]
                    arr |= 1 << k
            li = link_index[lm]
            si = subset_index[m, pm]
            nf = _encode(
                n, cap, now + 1, I, D, E, C, A, R, S0, fvals, nf, olds, leaves[out, li, si]
            )
            if nf < 0:
                return -1
            leaf_ok[out, li, si] = True
            leaf_arr[out, li, si] = arr
            choice[i] += 1
    return nf


@njit(cache=True)
def _insert(  # type: ignore[no-untyped-def]
    n, lo, hi, max_silent, pair_a, pair_b, link_masks, leaves, leaf_ok, leaf_arr,
    states, count, parent, via, table, src, env, dst, n_edges, record_edges, transitions,
    max_states,
):  # fmt: skip
    """Take the successors of rows ``lo .. hi-1`` in the Python explorer's order
    (silence, link set, arrivals), stamping each silence on the row, and add the new
    ones; stop before a row once more than ``max_states`` states are known.  Returns
    the arrays (grown as needed), the counts and the next row to expand."""
    n_pairs = pair_a.shape[0]
    n_links = link_masks.shape[0]
    n_sub = leaves.shape[2]
    wp = states.shape[1]
    s_off = 6 * n * n + 4  # a robot's silent flag: s_off + 5 i
    row = np.zeros(wp, np.int16)
    rw = row.view(np.int64)
    words = states.view(np.int64)
    sil_opts = np.empty(n + 1, np.int64)
    for head in range(lo, hi):
        if count > max_states:
            return states, count, parent, via, table, src, env, dst, n_edges, transitions, head
        out = head - lo
        n_sil = 0
        for k in range(n):
            if states[head, s_off + 5 * k] != 0:
                n_sil += 1
        sil_opts[0] = -1
        n_opts = 1
        if n_sil < max_silent:
            for k in range(n):
                if states[head, s_off + 5 * k] == 0:
                    sil_opts[n_opts] = k
                    n_opts += 1
        for o in range(n_opts):
            quiet = 0
            for k in range(n):
                if states[head, s_off + 5 * k] != 0 or sil_opts[o] == k:
                    quiet |= 1 << k
            for li in range(n_links):
                if not leaf_ok[out, li, 0]:  # a link set touching a silent robot
                    continue
                lm = link_masks[li]
                ok = True
                for p in range(n_pairs):
                    if (lm >> p) & 1 and ((quiet >> pair_a[p]) & 1 or (quiet >> pair_b[p]) & 1):
                        ok = False
                        break
                if not ok:
                    continue
                for si in range(n_sub):
                    if not leaf_ok[out, li, si]:
                        break
                    transitions += 1
                    for c in range(wp):
                        row[c] = leaves[out, li, si, c]
                    if sil_opts[o] >= 0:
                        row[s_off + 5 * sil_opts[o]] = 1
                    code = (sil_opts[o] + 1) + (n + 1) * (li + n_links * leaf_arr[out, li, si])
                    slot = _lookup(table, words, rw)
                    idx = table[slot] - 1
                    if idx < 0:
                        if count == states.shape[0]:
                            states = _grow(states, count)
                            words = states.view(np.int64)
                            parent = _grow(parent, count)
                            via = _grow(via, count)
                        for c in range(wp):
                            states[count, c] = row[c]
                        parent[count] = head
                        via[count] = code
                        idx = count
                        count += 1
                        table[slot] = count
                        if 2 * count > table.shape[0]:
                            table = _rehash(table, words, count)
                    if record_edges:
                        if n_edges == src.shape[0]:
                            src = _grow(src, n_edges)
                            env = _grow(env, n_edges)
                            dst = _grow(dst, n_edges)
                        src[n_edges] = head
                        env[n_edges] = code
                        dst[n_edges] = idx
                        n_edges += 1
    return states, count, parent, via, table, src, env, dst, n_edges, transitions, hi


@njit(cache=True)
def _seed(states):  # type: ignore[no-untyped-def]
    table = np.zeros(4096, np.int64)
    words = states.view(np.int64)
    table[_lookup(table, words, words[0])] = 1
    return table


# ------------------------------------------------------------------ the wrapper

#: The standard scenario's distances (robot i to the treasure): the checker's trio,
#: robot 1 the closest, then a fourth robot between.
STANDARD_DISTANCES = (1.0, 0.5, 1.0, 0.75)

#: The spaces whose counts ``data/spaces.json`` pins: (robots, threshold).
PINNED = ((2, 1), (2, 2), (3, 1), (3, 2))


def standard_params(n: int, threshold: int | None, treasures: int = 1, chargers: int = 1) -> Params:
    """The parameters of a standard space: no drain (so that it is finite)."""
    return Params(
        n_robots=n, n_treasures=treasures, n_chargers=chargers, expiration=threshold,
        alpha=0.0, gamma=0.0,
    )  # fmt: skip


def standard_table(
    distances: Sequence[float], n: int, treasures: int = 1
) -> tuple[tuple[tuple[int, float], ...], ...]:
    """Robot ``i`` at ``distances[i]`` from every treasure (chargers and collection 1.0)."""
    return tuple(tuple((t, float(distances[i])) for t in range(treasures)) for i in range(n))


def pinned_spaces() -> dict[str, dict[str, int]]:
    """The pinned distinct-state counts: profile -> ``"n<robots>-thr<threshold>"`` ->
    states (the standard scenario, exhausted)."""
    from importlib import resources

    text = resources.files("mrtm.reference_impl").joinpath("data/spaces.json").read_text()
    table: dict[str, dict[str, int]] = json.loads(text)["states"]
    return table


def space_key(n: int, threshold: int | None) -> str:
    return f"n{n}-thr{'off' if threshold is None else threshold}"


def _subset_index(n: int) -> np.ndarray:
    """``index[m, mask]``: the place of a subset (a position mask) of ``m`` travelling
    robots in the explorers' order (:func:`mrtm.model.subsets`)."""
    index = np.full((n + 1, 1 << n), -1, np.int64)
    for m in range(n + 1):
        masks = [sum(1 << q for q in c) for c in subsets(range(m))]
        index[m, masks] = np.arange(len(masks))
    return index


@dataclass(frozen=True)
class Space:
    """The result of :func:`explore_space`: the reachable rows and how they were found."""

    n: int
    cap: int
    rows: np.ndarray  # (states, 6 n^2 + 5 n) int16, in breadth-first order
    parent: np.ndarray  # index of the row a row was first reached from (-1: initial)
    via: np.ndarray  # the environment code of that transition
    levels: tuple[int, ...]  # distinct states found up to each depth
    depth: int  # every path of this many iterations was explored
    transitions: int
    exhausted: bool
    capped: bool  # the state budget stopped the search
    interrupted: bool  # Ctrl-C stopped it
    floats: tuple[float, ...]  # the values the float codes stand for
    edges: tuple[np.ndarray, np.ndarray, np.ndarray] | None  # (src, env, dst)
    seconds: float

    @property
    def states(self) -> int:
        return int(self.rows.shape[0])

    def env(self, code: int) -> Env:
        """The environment choice an edge or ``via`` code stands for."""
        choices = link_choices(self.n)
        sil, rest = code % (self.n + 1), code // (self.n + 1)
        li, arr = rest % len(choices), rest // len(choices)
        return Env(
            choices[li],
            frozenset(i for i in range(self.n) if (arr >> i) & 1),
            frozenset() if sil == 0 else frozenset({sil - 1}),
        )

    def key(self, index: int) -> tuple[Any, ...]:
        """Row ``index`` as the robots part of the Python explorer's abstract key
        (:func:`mrtm.properties.explore.abstract_key`)."""
        row = [int(x) for x in self.rows[index]]
        n, f = self.n, self.floats
        robots = []
        for h in range(n):
            recs = []
            for k in range(n):
                p = 6 * (h * n + k)
                recs.append((*row[p : p + 5], f[row[p + 5]]))
            p = 6 * n * n + 5 * h
            robots.append(
                (tuple(recs), f[row[p]], bool(row[p + 1]), bool(row[p + 2]),
                 bool(row[p + 3]), bool(row[p + 4]))
            )  # fmt: skip
        return tuple(robots)

    def path(self, index: int) -> list[Env]:
        """The environment choices of the shortest path to row ``index``."""
        out = []
        while self.parent[index] >= 0:
            out.append(self.env(int(self.via[index])))
            index = int(self.parent[index])
        return out[::-1]


def _initial_row(params: Params, cap: int, fvals: np.ndarray) -> tuple[np.ndarray, int]:
    n = params.n_robots
    sched = initial_schedule(n)
    I = np.empty((n, n, 5), np.int64)
    D = np.zeros((n, n))
    for h in range(n):
        for k, r in enumerate(sched):
            I[h, k] = (int(r.task), r.location, r.prev_location, r.timestamp, r.priority)
            D[h, k] = r.distance
    E = np.full(n, float(params.initial_energy))
    flags = [np.zeros(n, np.bool_) for _ in range(4)]
    flags[1][:] = True  # alive
    row = np.empty(6 * n * n + 5 * n, np.int16)
    nf = _encode(
        n,
        cap,
        0,
        I,
        D,
        E,
        flags[0],
        flags[1],
        flags[2],
        flags[3],
        fvals,
        0,
        np.empty(n * n + 1, np.int64),
        row,
    )
    return row, nf


def explore_space(
    profile: Profile,
    params: Params,
    distances: tuple[tuple[tuple[int, float], ...], ...] = (),
    max_silent: int = 1,
    horizon: int | None = None,
    max_states: int = 10_000_000,
    max_depth: int | None = None,
    edges: bool = False,
    max_floats: int = 4096,
    progress: Any = None,
) -> Space:
    """Every state reachable in ``max_depth`` iterations (``None``: until exhausted),
    breadth first, with the compiled kernels of ``profile``.

    ``distances[i]`` maps a place to robot ``i``'s distance (default 1.0, as in
    :class:`mrtm.properties.iteration.Scenario`); ``horizon`` is the largest age the
    rules and monitors compare with (default: the expiration threshold).  The search
    stops before expanding a state once more than ``max_states`` are known (as the
    Python explorer does); ``progress(states, depth)``, if given, is called between
    chunks of work.  On Ctrl-C the search stops and returns what it found (``capped``).

    Raises
    ------
    UncompilableRule
        If a rule uses a construct the trace cannot follow.
    ValueError
        If the energies or distances take more than ``max_floats`` values (an
        unbounded drain: the space is not finite under this abstraction).
    """
    import time

    from .kernels import compile_explorer

    n = params.n_robots
    if not 1 <= n <= MAX_ROBOTS:
        raise ValueError(f"the state-space explorer handles 1 to {MAX_ROBOTS} robots, got {n}")
    horizon = (params.expiration or 0) if horizon is None else horizon
    cap = horizon + 1
    threshold = -1 if params.expiration is None else params.expiration
    succ = compile_explorer(profile, params)
    pairs = list(combinations(range(n), 2))
    pa = np.array([a for a, _ in pairs], np.int64)
    pb = np.array([b for _, b in pairs], np.int64)
    masks = np.array([sum(1 << pairs.index(p) for p in c) for c in link_choices(n)], np.int64)
    index = np.empty(len(masks), np.int64)
    index[masks] = np.arange(len(masks))
    sub_index = _subset_index(n)
    dist = np.ones((n, COLLECTION + 1))
    for i, drow in enumerate(distances[:n]):
        for place, d in drow:
            dist[i, place] = d
    fvals = np.empty(max_floats)
    init, nf = _initial_row(params, cap, fvals)
    w = 6 * n * n + 5 * n
    wp = (w + 3) // 4 * 4
    n_links, n_sub = len(masks), 1 << n
    chunk = max(1, min(512, (1 << 22) // (n_links * n_sub * wp)))
    leaves = np.zeros((chunk, n_links, n_sub, wp), np.int16)
    leaf_ok = np.zeros((chunk, n_links, n_sub), np.bool_)
    leaf_arr = np.zeros((chunk, n_links, n_sub), np.int64)
    states = np.zeros((1024, wp), np.int16)
    states[0, :w] = init
    table = _seed(states)
    parent = np.full(1024, -1, np.int32)
    via = np.full(1024, -1, np.int64)
    e0 = 1024 if edges else 1
    src, env, dst = np.empty(e0, np.int32), np.empty(e0, np.int64), np.empty(e0, np.int32)
    count, n_edges, transitions, head, depth = 1, 0, 0, 0, 0
    levels = [1]
    exhausted = capped = interrupted = False
    # compile (or load) both functions on an empty range first: seconds are search time
    succ(states, 0, 0, n, cap, threshold, pa, pb, index, sub_index, dist, fvals, nf, leaves,
         leaf_ok, leaf_arr)  # fmt: skip
    _insert(n, 0, 0, max_silent, pa, pb, masks, leaves, leaf_ok, leaf_arr, states, count,
            parent, via, table, src, env, dst, n_edges, edges, transitions, max_states)  # fmt: skip
    t0 = time.perf_counter()
    try:
        while max_depth is None or depth < max_depth:
            end = count
            while head < end and not capped:
                hi = min(end, head + chunk)
                nf = succ(
                    states, head, hi, n, cap, threshold, pa, pb, index, sub_index, dist,
                    fvals, nf, leaves, leaf_ok, leaf_arr,
                )  # fmt: skip
                if nf < 0:
                    raise ValueError(
                        f"more than {max_floats} distinct energies or distances: the drain "
                        "makes this space unbounded under the time abstraction "
                        "(set alpha = gamma = 0)"
                    )
                (states, count, parent, via, table, src, env, dst, n_edges, transitions,
                 done) = _insert(
                    n, head, hi, max_silent, pa, pb, masks, leaves, leaf_ok, leaf_arr,
                    states, count, parent, via, table, src, env, dst, n_edges, edges,
                    transitions, max_states,
                )  # fmt: skip
                capped = done < hi
                head = done
                if progress is not None:
                    progress(count, depth)
            if capped:
                break
            depth += 1
            levels.append(count)
            if head == count:
                exhausted = True
                break
    except KeyboardInterrupt:
        interrupted = True
    return Space(
        n,
        cap,
        states[:count, :w].copy(),
        parent[:count].copy(),
        via[:count].copy(),
        tuple(levels),
        depth,
        transitions,
        exhausted,
        capped,
        interrupted,
        tuple(float(x) for x in fvals[:nf]),
        (src[:n_edges].copy(), env[:n_edges].copy(), dst[:n_edges].copy()) if edges else None,
        time.perf_counter() - t0,
    )
