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
from llvmlite import ir
from numba import njit, types
from numba.core import cgutils
from numba.extending import intrinsic, overload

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


def _splitmix(seed: int, count: int) -> np.ndarray:
    out, x = [], seed
    for _ in range(count):
        x = (x + 0x9E3779B97F4A7C15) & (2**64 - 1)
        z = ((x ^ (x >> 30)) * 0xBF58476D1CE4E5B9) & (2**64 - 1)
        z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & (2**64 - 1)
        out.append(z ^ (z >> 31))
    return np.array(out, np.uint64)


#: Per word of a row: a key xored in, then an odd multiplier (the widest row,
#: 4 robots, has 29 words).
_HASH_KEYS = _splitmix(1, 32)
_HASH_MULS = _splitmix(2, 32) | np.uint64(1)


@njit(cache=True)
def _hash(words, r):  # type: ignore[no-untyped-def]
    """The 64-bit hash of row ``r`` of ``words`` (int64 words of rows).

    A sum of independent products, one per word, not a chain of dependent ones: the
    multiplications overlap (3.4x faster on a row of 18 words).  Rows that differ
    in one word never collide (an odd multiplier is a bijection); the sum is
    then mixed, since the slot is taken from the low bits and the tag from the high."""
    h = np.uint64(0)
    for c in range(words.shape[1]):
        h += (np.uint64(words[r, c]) ^ _HASH_KEYS[c]) * _HASH_MULS[c]
    # splitmix64's finalizer
    h ^= h >> np.uint64(30)
    h *= np.uint64(0xBF58476D1CE4E5B9)
    h ^= h >> np.uint64(27)
    h *= np.uint64(0x94D049BB133111EB)
    return h ^ (h >> np.uint64(31))


#: A table entry: the row's index + 1 in the low 32 bits, the high 32 bits of its
#: hash above them, so that a probe reads a stored row only when the tags agree.
_LOW = np.uint64(0xFFFFFFFF)


def _prefetch(a, i):  # type: ignore[no-untyped-def]
    """Ask for ``a[i]`` to be brought into the cache: a hint, no effect on any
    result (nothing at all in Python)."""


@intrinsic
def _prefetch_at(typingctx, a, i):  # type: ignore[no-untyped-def]
    def codegen(context, builder, sig, args):  # type: ignore[no-untyped-def]
        aryty = sig.args[0]
        ary = context.make_array(aryty)(context, builder, value=args[0])
        at = context.cast(builder, args[1], sig.args[1], types.intp)
        ptr = cgutils.get_item_pointer(context, builder, aryty, ary, [at], wraparound=False)
        i32 = ir.IntType(32)
        fnty = ir.FunctionType(ir.VoidType(), [ptr.type, i32, i32, i32])
        fn = cgutils.get_or_insert_function(builder.module, fnty, "llvm.prefetch.p0")
        # a read, kept in every cache level, of data
        builder.call(fn, [ptr, ir.Constant(i32, 0), ir.Constant(i32, 3), ir.Constant(i32, 1)])
        return context.get_dummy_value()

    return types.void(a, i), codegen


@overload(_prefetch)
def _prefetch_compiled(a, i):  # type: ignore[no-untyped-def]
    return lambda a, i: _prefetch_at(a, i)


@njit(cache=True)
def _lookup(table, words, h, row, r):  # type: ignore[no-untyped-def]
    """Slot of row ``r`` of ``row`` (hash ``h``) in ``table``: empty, or holding it."""
    mask = np.uint64(table.shape[0] - 1)
    tag = h >> np.uint64(32)
    slot = h & mask
    w = row.shape[1]
    while True:
        e = table[slot]
        if e == 0:
            return slot
        if (e >> np.uint64(32)) == tag:
            s = np.int64(e & _LOW) - 1
            same = True
            for c in range(w):
                if words[s, c] != row[r, c]:
                    same = False
                    break
            if same:
                return slot
        slot = (slot + np.uint64(1)) & mask


@njit(cache=True)
def _rehash(new, words, count):  # type: ignore[no-untyped-def]
    """Enter rows ``0 .. count-1`` in the empty table ``new``."""
    for i in range(count):
        h = _hash(words, i)
        new[_lookup(new, words, h, words, i)] = (h & ~_LOW) | np.uint64(i + 1)
    return new


@njit(cache=True, inline="always")
def _code(fvals, nf, x, memo, at):  # type: ignore[no-untyped-def]
    """The code of float ``x`` (``-0.0`` is ``0.0``, as in the Python key); a new value
    is appended.  Returns ``(code, count of values)``; code ``-1``: the table is full.

    ``memo[at]`` is tried first: the code last found at this place of a row, mostly
    the same value.  The values are distinct, so it is the code the search would
    find."""
    x = x + 0.0
    c = memo[at]
    if c < nf and fvals[c] == x:
        return c, nf
    c = 0
    while c < nf:
        if fvals[c] == x:
            memo[at] = c
            return c, nf
        c += 1
    if nf == fvals.shape[0]:
        return -1, nf
    fvals[nf] = x
    memo[at] = nf
    return nf, nf + 1


@njit(cache=True, inline="always")
def _decode(rows, r, n, cap, fvals, fI, fD, E, C, A, R, S):  # type: ignore[no-untyped-def]
    """Fill the arrays (``fI``, ``fD``: the receipts' fields, flat) from row ``r``;
    returns the clock it is stepped at."""
    clock = FAR
    for pos in range(3, 6 * n * n, 6):
        a = rows[r, pos]
        if a < 0 and -1 - a <= cap:  # the initial timestamp, its age still exact
            clock = -1 - a + _NO_TIME
    for q in range(n * n):
        pos = 6 * q
        f = 5 * q
        fI[f] = rows[r, pos]
        fI[f + 1] = rows[r, pos + 1]
        fI[f + 2] = rows[r, pos + 2]
        a = np.int64(rows[r, pos + 3])  # (int16 arithmetic would overflow in Python)
        fI[f + 3] = _NO_TIME if a < 0 else clock - a
        fI[f + 4] = rows[r, pos + 4]
        fD[q] = fvals[rows[r, pos + 5]]
    pos = 6 * n * n
    for i in range(n):
        E[i] = fvals[rows[r, pos]]
        C[i] = rows[r, pos + 1] != 0
        A[i] = rows[r, pos + 2] != 0
        R[i] = rows[r, pos + 3] != 0
        S[i] = rows[r, pos + 4] != 0
        pos += 5
    return clock


@njit(cache=True, inline="always")
def _encode(n, cap, clock, fI, fD, E, C, A, R, S, fvals, nf, olds, memo, out, o):  # type: ignore[no-untyped-def]
    """Write the abstract row of the arrays into ``out[o]``; returns the float count
    (``-1``: the float table overflowed).  ``memo``: :func:`_code`'s hints, one per
    float of a row.

    Arrays, never views of them: a view made per leaf costs more (its reference
    count) than the encoding."""
    nn = n * n
    m = 0  # distinct ages beyond the cap, ascending: their ranks are their codes
    for q in range(nn):
        ts = fI[5 * q + 3]
        if ts != _NO_TIME:
            a = clock - ts
            if a > cap:
                j = 0
                while j < m and olds[j] < a:
                    j += 1
                if j == m or olds[j] != a:
                    for p in range(m, j, -1):
                        olds[p] = olds[p - 1]
                    olds[j] = a
                    m += 1
    initial = -1 - min(clock - _NO_TIME, cap + 1)
    # the floats are coded in the order receipts then energies: a new value's code
    # is its place in that order of first sight
    full = False  # one exit only: an early return keeps numba from pruning the
    # reference counts of the arguments, an atomic pair each per call
    for q in range(nn):
        f = 5 * q
        pos = 6 * q
        out[o, pos] = fI[f]
        out[o, pos + 1] = fI[f + 1]
        out[o, pos + 2] = fI[f + 2]
        out[o, pos + 4] = fI[f + 4]
        ts = fI[f + 3]
        if ts == _NO_TIME:
            out[o, pos + 3] = initial
        else:
            a = clock - ts
            if a > cap:
                j = 0
                while olds[j] != a:
                    j += 1
                a = cap + 1 + j
            out[o, pos + 3] = a
        c, nf = _code(fvals, nf, fD[q], memo, q)
        full = full or c < 0
        out[o, pos + 5] = c
    pos = 6 * nn
    for i in range(n):
        c, nf = _code(fvals, nf, E[i], memo, nn + i)
        full = full or c < 0
        out[o, pos] = c
        out[o, pos + 1] = C[i]
        out[o, pos + 2] = A[i]
        out[o, pos + 3] = R[i]
        out[o, pos + 4] = S[i]
        pos += 5
    return -1 if full else nf


@njit(cache=True, inline="always")
def _save(fI, fD, E, C, A, R, SI, SD, SE, SC, SA, SR, i):  # type: ignore[no-untyped-def]
    # Loops, not slice assignments: numba's slice assignment costs seconds to compile
    # in every rule's successor function.
    for c in range(fI.shape[0]):
        SI[i, c] = fI[c]
    for c in range(fD.shape[0]):
        SD[i, c] = fD[c]
    for c in range(E.shape[0]):
        SE[i, c] = E[c]
        SC[i, c] = C[c]
        SA[i, c] = A[c]
        SR[i, c] = R[c]


@njit(cache=True, inline="always")
def _restore(fI, fD, E, C, A, R, SI, SD, SE, SC, SA, SR, i):  # type: ignore[no-untyped-def]
    for c in range(fI.shape[0]):
        fI[c] = SI[i, c]
    for c in range(fD.shape[0]):
        fD[c] = SD[i, c]
    for c in range(E.shape[0]):
        E[c] = SE[i, c]
        C[c] = SC[i, c]
        A[c] = SA[i, c]
        R[c] = SR[i, c]


@njit(cache=True, inline="always")
def _clear(links, ok, out):  # type: ignore[no-untyped-def]
    links[:, :] = False
    for a in range(ok.shape[1]):
        for b in range(ok.shape[2]):
            ok[out, a, b] = False


def successors(  # type: ignore[no-untyped-def]
    rows, lo, hi, n, cap, threshold, pair_a, pair_b, link_index, subset_index, dist,
    fvals, nf, leaves, leaf_ok, leaf_arr, twin,
):  # fmt: skip
    """Step rows ``lo .. hi-1`` under every environment choice but silence, into
    ``leaves[r - lo, link set, arrival subset]``; a row whose ``twin[r - lo]`` is set
    is skipped (:func:`_twins`: its leaves are its twin's).  Not compiled here:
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
    n_links = leaves.shape[1]
    n_sub = leaves.shape[2]
    # One set of arrays that the kernels step in place, and a copy of it per robot
    # (as it was before that robot's turn) to go back to: no array is sliced in the
    # loop, since every view costs two atomic reference counts.
    I = np.empty((n, n, 5), np.int64)
    D = np.empty((n, n))
    E = np.empty(n)
    C = np.zeros(n, np.bool_)
    A = np.zeros(n, np.bool_)
    R = np.zeros(n, np.bool_)
    fI = I.reshape(n * n * 5)
    fD = D.reshape(n * n)
    SI = np.empty((n, n * n * 5), np.int64)
    SD = np.empty((n, n * n))
    SE = np.empty((n, n))
    SC = np.zeros((n, n), np.bool_)
    SA = np.zeros((n, n), np.bool_)
    SR = np.zeros((n, n), np.bool_)
    can_arrive = np.zeros(n, np.bool_)
    out_rows = leaves.reshape(leaves.shape[0] * n_links * n_sub, leaves.shape[3])
    S0 = np.zeros(n, np.bool_)
    links = np.zeros((n, n), np.bool_)
    choice = np.zeros(n + 1, np.int64)
    n_choices = np.zeros(n + 1, np.int64)
    n_free = np.zeros(n, np.int64)
    partner = np.zeros((n, n), np.int64)
    is_trav = np.zeros(n, np.bool_)
    pos_of = np.zeros(n, np.int64)
    olds = np.empty(n * n + 1, np.int64)
    memo = np.zeros(n * n + n, np.int64)
    for r in range(lo, hi):
        out = r - lo
        if twin[out] >= 0:
            continue
        now = _decode(rows, r, n, cap, fvals, fI, fD, E, C, A, R, S0)
        if threshold >= 0:  # Check Expiration reads nothing the environment chooses
            for h in range(n):
                expire(I, D, h, now, threshold)
        m = 0
        for k in range(n):
            t = I[k, k, 0]
            is_trav[k] = A[k] and (t == _T0 or t == _T1 or t == _T2)
            if is_trav[k]:
                pos_of[k] = m
                m += 1
        _clear(links, leaf_ok, out)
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
        fresh = True
        while i >= 0:
            if choice[i] == n_choices[i]:
                i -= 1
                if i >= 0:
                    choice[i] += 1
                continue
            me = np.int64(i)  # not a literal: one compiled kernel for every robot
            if fresh:
                # Robot i's turn up to its first choice, the same for all of them, so
                # done once: whether it can arrive (its task before any of its merges,
                # which may rewrite it), then its merges with the lower robots, whose
                # links were chosen before.
                fresh = False
                t = I[i, i, 0]
                can_arrive[i] = A[i] and (t == _T0 or t == _T1 or t == _T2)
                for j in range(i):
                    if links[i, j]:
                        merge(I, D, A, me, np.int64(j), now)
                if n_choices[i] > 1:  # else no sibling comes back to this point
                    _save(fI, fD, E, C, A, R, SI, SD, SE, SC, SA, SR, i)
            c = choice[i]
            if c > 0:  # the arrays hold a sibling's turns: back to where they began
                _restore(fI, fD, E, C, A, R, SI, SD, SE, SC, SA, SR, i)
            if is_trav[i]:
                if (c & 1) == 1 and can_arrive[i]:
                    R[i] = True
                c >>= 1
            for q in range(n_free[i]):  # the links this choice brings up, in id order
                j = partner[i, q]
                up = ((c >> q) & 1) == 1
                links[i, j] = up
                links[j, i] = up
                if up:
                    merge(I, D, A, me, np.int64(j), now)
            _b, _a, target = turn(I, D, E, C, A, R, me, now, 0.0)
            heartbeat(I, D, me, now, 0.0 if target == NO_PLACE else dist[i, target])
            if i + 1 < n:
                i += 1
                choice[i] = 0
                fresh = True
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
            o = (out * n_links + li) * n_sub + si
            nf = _encode(
                n, cap, now + 1, fI, fD, E, C, A, R, S0, fvals, nf, olds, memo, out_rows, o
            )
            if nf < 0:
                return -1
            leaf_ok[out, li, si] = True
            leaf_arr[out, li, si] = arr
            choice[i] += 1
    return nf


@njit(cache=True)
def _twins(n, lo, hi, states, table, twin):  # type: ignore[no-untyped-def]
    """``twin[r - lo]``: the offset in ``lo .. hi-1`` of row ``r`` with every silent
    flag cleared, or -1 (``r`` has none, or that row is not in the range).

    Silence is for good and changes only which links can come up (a silent robot's
    stay down; nothing a kernel reads): so the leaves of a row with silent robots are
    its twin's leaves on the link sets that leave them out, with the flags stamped
    (:func:`_insert`).  In breadth-first order a row and its twin are mostly found
    together, from one parent, so most silent rows are stepped for nothing but that."""
    wp = states.shape[1]
    s_off = 6 * n * n + 4
    row = np.empty((1, wp), np.int16)
    rw = row.view(np.int64)
    words = states.view(np.int64)
    for r in range(lo, hi):
        twin[r - lo] = -1
        quiet = False
        for k in range(n):
            if states[r, s_off + 5 * k] != 0:
                quiet = True
        if not quiet:
            continue
        for c in range(wp):
            row[0, c] = states[r, c]
        for k in range(n):
            row[0, s_off + 5 * k] = 0
        e = table[_lookup(table, words, _hash(rw, 0), rw, 0)]
        t = np.int64(e & _LOW) - 1
        if lo <= t < hi:
            twin[r - lo] = t - lo


@njit(cache=True, inline="always")
def _build(succ, t, leaves, f, quiet, s_off, n):  # type: ignore[no-untyped-def]
    """``succ[t]``: leaf ``f`` with the silence flags of ``quiet`` stamped on (a
    twin's leaves lack the row's own silence)."""
    for c in range(succ.shape[1]):
        succ[t, c] = leaves[f, c]
    for k in range(n):
        if (quiet >> k) & 1:
            succ[t, s_off + 5 * k] = 1


@njit(cache=True)
def _insert(  # type: ignore[no-untyped-def]
    n, base, lo, hi, max_silent, pair_a, pair_b, link_masks, leaves, leaf_ok, leaf_arr,
    twin, leaf_state, states, silenced, count, parent, via, table, src, env, dst, n_edges,
    record_edges, transitions, max_states, room,
):  # fmt: skip
    """Take the successors of rows ``lo .. hi-1`` (their leaves from row ``base`` on)
    in the Python explorer's order (silence, link set, arrivals), stamping each
    silence on the row, and add the new ones; stop before a row once more than
    ``max_states`` states are known, or once the arrays may not hold ``room`` more
    states (or edges).  Returns the counts, the next row to expand and why it
    stopped (:data:`_DONE`, :data:`_CAPPED`, :data:`_FULL`: grow the arrays and go
    on from that row).

    Most successors are a leaf with one robot falling silent: that is the leaf's own
    state (found in the table just before, ``leaf_state``) with a flag set, so
    ``silenced[state, k]``, the index of that state with robot ``k`` silent once it
    is known (-1 before), saves its hash and lookup.  The memo is only ever set to
    the true index, so it changes no result.

    No array is grown (so none reassigned) in here: numba counts the references of
    an array variable assigned in a loop at every pass."""
    n_pairs = pair_a.shape[0]
    n_links = link_masks.shape[0]
    n_sub = leaves.shape[2]
    wp = states.shape[1]
    ww = wp // 4
    s_off = 6 * n * n + 4  # a robot's silent flag: s_off + 5 i
    succ = np.zeros((room, wp), np.int16)  # successors built here, silence stamped
    sw = succ.view(np.int64)
    flat_leaves = leaves.reshape(leaves.shape[0] * n_links * n_sub, wp)
    lw = flat_leaves.view(np.int64)
    flat_state = leaf_state.reshape(-1)
    hashes = np.empty(room, np.uint64)
    codes = np.empty(room, np.int64)
    kinds = np.empty(room, np.int64)  # _LEAF, _MEMO or _BUILT
    refs = np.empty(room, np.int64)  # the leaf (flat index) a successor comes from
    quiets = np.empty(room, np.int64)  # its silence; for _MEMO a single robot's bit
    words = states.view(np.int64)
    flat = words.reshape(-1)
    mask = np.uint64(table.shape[0] - 1)
    sil_opts = np.empty(n + 1, np.int64)
    for head in range(lo, hi):
        if count > max_states:
            return count, n_edges, transitions, head, _CAPPED
        if (count + room > states.shape[0] or 2 * (count + room) > table.shape[0]
                or (record_edges and n_edges + room > src.shape[0])):  # fmt: skip
            return count, n_edges, transitions, head, _FULL
        out = head - base
        borrowed = twin[out] >= 0
        if borrowed:
            out = twin[out]
        # the twin's leaves have their states in leaf_state once the twin is inserted
        known = (not borrowed) or base + out < head
        n_sil = 0
        row_quiet = 0
        for k in range(n):
            if states[head, s_off + 5 * k] != 0:
                n_sil += 1
                row_quiet |= 1 << k
        sil_opts[0] = -1
        n_opts = 1
        if n_sil < max_silent:
            for k in range(n):
                if states[head, s_off + 5 * k] == 0:
                    sil_opts[n_opts] = k
                    n_opts += 1
        nt = 0
        for o in range(n_opts):
            quiet = row_quiet
            if sil_opts[o] >= 0:
                quiet |= 1 << sil_opts[o]
            single = quiet != 0 and (quiet & (quiet - 1)) == 0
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
                    f = (out * n_links + li) * n_sub + si
                    codes[nt] = (sil_opts[o] + 1) + (n + 1) * (li + n_links * leaf_arr[out, li, si])
                    refs[nt] = f
                    quiets[nt] = quiet
                    if quiet == 0:  # the leaf itself: looked up where it lies
                        kinds[nt] = _LEAF
                        h = _hash(lw, f)
                        hashes[nt] = h
                        _prefetch(table, h & mask)
                    elif single and known and (row_quiet == 0 or borrowed):
                        kinds[nt] = _MEMO  # an unsilenced leaf, one robot silent
                    else:
                        kinds[nt] = _BUILT
                        _build(succ, nt, flat_leaves, f, quiet, s_off, n)
                        h = _hash(sw, nt)
                        hashes[nt] = h
                        _prefetch(table, h & mask)
                    nt += 1
        # The slots, then the rows they point to, are fetched for all of the row's
        # successors before the first is looked up: their memory latencies overlap.
        for t in range(nt):
            if kinds[t] == _MEMO:
                continue
            e = table[hashes[t] & mask]
            if e != 0 and (e >> np.uint64(32)) == (hashes[t] >> np.uint64(32)):
                at = (np.int64(e & _LOW) - 1) * ww
                _prefetch(flat, at)
                _prefetch(flat, at + ww - 1)
        transitions += nt
        for t in range(nt):
            kind = kinds[t]
            f = refs[t]
            memo_of = -1
            k = 0
            if kind == _MEMO:
                memo_of = flat_state[f]
                q = quiets[t]
                while (q >> k) & 1 == 0:
                    k += 1
                idx = np.int64(silenced[memo_of, k])
                if idx >= 0:
                    if record_edges:
                        src[n_edges] = head
                        env[n_edges] = codes[t]
                        dst[n_edges] = idx
                        n_edges += 1
                    continue
                _build(succ, t, flat_leaves, f, q, s_off, n)  # first sight: looked up
                hashes[t] = _hash(sw, t)
            h = hashes[t]
            if kind == _LEAF:  # (two calls: an array variable assigned is counted)
                slot = _lookup(table, words, h, lw, f)
            else:
                slot = _lookup(table, words, h, sw, t)
            idx = np.int64(table[slot] & _LOW) - 1
            if idx < 0:
                if kind == _LEAF:
                    for c in range(ww):
                        words[count, c] = lw[f, c]
                else:
                    for c in range(ww):
                        words[count, c] = sw[t, c]
                for c in range(n):
                    silenced[count, c] = -1
                parent[count] = head
                via[count] = codes[t]
                idx = count
                count += 1
                table[slot] = (h & ~_LOW) | np.uint64(count)
            if kind == _LEAF:
                flat_state[f] = idx
            elif memo_of >= 0:
                silenced[memo_of, k] = idx
            if record_edges:
                src[n_edges] = head
                env[n_edges] = codes[t]
                dst[n_edges] = idx
                n_edges += 1
    return count, n_edges, transitions, hi, _DONE


#: How :func:`_insert` finds a successor: the leaf as it lies, the memo of the leaf's
#: state with one robot silent, or a row built (copied and stamped) and looked up.
_LEAF, _MEMO, _BUILT = 0, 1, 2


#: Why :func:`_insert` stopped.
_DONE, _CAPPED, _FULL = 0, 1, 2


@njit(cache=True)
def _seed(states):  # type: ignore[no-untyped-def]
    table = np.zeros(4096, np.uint64)
    words = states.view(np.int64)
    h = _hash(words, 0)
    table[_lookup(table, words, h, words, 0)] = (h & ~_LOW) | np.uint64(1)
    return table


def _enlarge(a: np.ndarray, count: int, need: int) -> np.ndarray:
    """``a`` with its first ``count`` rows, in an array of at least ``need`` rows (its
    size doubled as often as needed).  Allocated by numpy, which asks the kernel for
    huge pages for a large array (numba's allocator does not): the table and the rows
    are read at random, and with small pages every read would miss the TLB too."""
    size = a.shape[0]
    while size < need:
        size *= 2
    if size == a.shape[0]:
        return a
    b = np.empty((size,) + a.shape[1:], a.dtype)
    b[:count] = a[:count]
    return b


# ------------------------------------------------------------------ the wrapper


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
    row = np.empty((1, 6 * n * n + 5 * n), np.int16)
    nf = _encode(
        n, cap, 0, I.reshape(-1), D.reshape(-1), E, flags[0], flags[1], flags[2], flags[3],
        fvals, 0, np.empty(n * n + 1, np.int64), np.zeros(n * n + n, np.int64), row, 0,
    )  # fmt: skip
    return row[0], nf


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
    twin = np.full(chunk, -1, np.int64)
    leaf_state = np.zeros((chunk, n_links, n_sub), np.int64)
    states = np.zeros((1024, wp), np.int16)
    states[0, :w] = init
    table = _seed(states)
    parent = np.full(1024, -1, np.int32)
    silenced = np.full((1024, n), -1, np.int32)
    via = np.full(1024, -1, np.int64)
    e0 = 1024 if edges else 1
    src, env, dst = np.empty(e0, np.int32), np.empty(e0, np.int64), np.empty(e0, np.int32)
    count, n_edges, transitions, head, depth = 1, 0, 0, 0, 0
    levels = [1]
    exhausted = capped = interrupted = False
    room = (n + 1) * n_links * n_sub  # the most successors of a row
    # compile (or load) both functions on an empty range first: seconds are search time
    succ(states, 0, 0, n, cap, threshold, pa, pb, index, sub_index, dist, fvals, nf, leaves,
         leaf_ok, leaf_arr, twin)  # fmt: skip
    _twins(n, 0, 0, states, table, twin)
    _insert(n, 0, 0, 0, max_silent, pa, pb, masks, leaves, leaf_ok, leaf_arr, twin, leaf_state,
            states, silenced, count, parent, via, table, src, env, dst, n_edges, edges,
            transitions, max_states, room)  # fmt: skip
    _rehash(np.zeros(1, np.uint64), states.view(np.int64), 0)
    t0 = time.perf_counter()
    try:
        while max_depth is None or depth < max_depth:
            end = count
            while head < end and not capped:
                hi = min(end, head + chunk)
                _twins(n, head, hi, states, table, twin)
                nf = succ(
                    states, head, hi, n, cap, threshold, pa, pb, index, sub_index, dist,
                    fvals, nf, leaves, leaf_ok, leaf_arr, twin,
                )  # fmt: skip
                if nf < 0:
                    raise ValueError(
                        f"more than {max_floats} distinct energies or distances: the drain "
                        "makes this space unbounded under the time abstraction "
                        "(set alpha = gamma = 0)"
                    )
                done = head
                while True:
                    count, n_edges, transitions, done, why = _insert(
                        n, head, done, hi, max_silent, pa, pb, masks, leaves, leaf_ok,
                        leaf_arr, twin, leaf_state, states, silenced, count, parent, via, table,
                        src, env, dst, n_edges, edges, transitions, max_states, room,
                    )  # fmt: skip
                    if why != _FULL:
                        break
                    states = _enlarge(states, count, count + room)
                    parent = _enlarge(parent, count, count + room)
                    silenced = _enlarge(silenced, count, count + room)
                    via = _enlarge(via, count, count + room)
                    if 2 * (count + room) > table.shape[0]:
                        size = table.shape[0]
                        while 2 * (count + room) > size:
                            size *= 2
                        table = _rehash(np.zeros(size, np.uint64), states.view(np.int64), count)
                    if edges:
                        src = _enlarge(src, n_edges, n_edges + room)
                        env = _enlarge(env, n_edges, n_edges + room)
                        dst = _enlarge(dst, n_edges, n_edges + room)
                capped = why == _CAPPED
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
