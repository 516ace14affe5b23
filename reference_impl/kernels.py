"""Compile a profile's rules, traced from their one definition, into numba kernels.

:mod:`mrtm.model.codegen` runs the model's own step functions
(:func:`~mrtm.model.machine.expire_schedule`, :func:`~mrtm.model.machine.exchange`,
:func:`~mrtm.model.machine.drain`, :func:`~mrtm.model.machine.act`,
:func:`~mrtm.model.machine.heartbeat`) on symbolic receipts read from the engine's
arrays, and this module turns the traces into programs (one per robot, or per ordered
pair of robots, that the step is about) and the programs into four numba functions
that dispatch on the robot (pair) to machine code emitted by
:mod:`~mrtm.reference_impl.llvmgen`:

``expire(I, D, h, now, threshold)``
    Check Expiration on holder ``h``'s schedule.
``merge(I, D, A, i, j, now)``
    Robot ``i``'s exchange with neighbour ``j`` (both schedules written back).
``turn(I, D, E, C, A, R, i, now, travelled) -> (task before Act, after, target)``
    Robot ``i``'s energy loss and death check, then its Act.
``heartbeat(I, D, i, now, distance)``
    Robot ``i`` re-stamps its own receipt.

The arrays: ``I[h, k, f]`` holds the integer field ``f`` (task, location, previous
location, timestamp, priority) of holder ``h``'s receipt about robot ``k``, ``D[h, k]``
its distance; ``E`` energies, ``C`` carrying, ``A`` alive, ``R`` arrived flags.

Two modules are generated: one per (rule, robot count) with ``expire`` and
``merge``, and one per world (robot count and energy parameters) with the
rule-independent ``turn`` and ``heartbeat``, shared by every rule.  Each is written
to the kernel cache (``$MRTM_CACHE_DIR``, else ``~/.cache/mrtm/kernels``) under the
hash of its source, and numba caches its machine code beside it, together with the
engine's loop compiled against the rule; the source is always generated anew and
executed from memory, never read back from the cache.  Programs that do not depend
on the pair (the rule ignores who merges) are compiled once for all pairs.
"""

from __future__ import annotations

import dataclasses
import hashlib
import os
import sys
import tempfile
import threading
import types
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from mrtm.model import ConfigError, Params, Profile, Receipt, Schedule, machine
from mrtm.model.codegen import (
    TRACE,
    Graph,
    Program,
    Sym,
    UncompilableRule,
    field_kind,
    program,
    receipt_fields,
    symbolic_receipt,
)
from mrtm.model.receipt import target_place

from . import engine, llvmgen, physics, statespace

#: Bumped whenever the generated code's shape changes, so old cache entries are not reused.
GENERATOR_VERSION = 1

_INT_FIELDS = {"task": 0, "location": 1, "prev_location": 2, "timestamp": 3, "priority": 4}


def _reader(row: str, k: int) -> Callable[[str], str]:
    def read(field: str) -> str:
        if field == "distance":
            return f"D[{row}, {k}]"
        return f"I[{row}, {k}, {_INT_FIELDS[field]}]"

    return read


def _schedule(g: Graph, row: str, n: int) -> Schedule:
    return Schedule(tuple(symbolic_receipt(g, k, _reader(row, k)) for k in range(n)))


def _typed(g: Graph, value: Any, kind: str, what: str) -> Any:
    """``value`` as the array's type: ints stay ints, bools become 0/1, floats only in D."""
    have = field_kind(value)
    if have == kind:
        return value
    if kind == "i" and have == "b":
        return TRACE.ite(g.lift(value), 1, 0) if isinstance(value, Sym) else int(value)
    if kind == "f" and have in ("i", "b"):
        return g.lift(value) + 0.0 if isinstance(value, Sym) else float(value)
    raise UncompilableRule(f"{what} gets a {'float' if have == 'f' else have} value")


def _store_receipt(g: Graph, row: str, k: int, r: Receipt, what: str) -> list[tuple[str, Any]]:
    read = _reader(row, k)
    out = []
    for field, value in receipt_fields(r):
        kind = "f" if field == "distance" else "i"
        out.append((read(field), _typed(g, value, kind, f"{what}: field {field}")))
    return out


def _store_schedule(g: Graph, row: str, s: Schedule, what: str) -> list[tuple[str, Any]]:
    # machine.expire_schedule and machine.exchange have checked the shape (RuleError)
    out: list[tuple[str, Any]] = []
    for k, r in enumerate(s):
        out += _store_receipt(g, row, k, r, what)
    return out


def _step(
    name: str,
    params: str,
    selector: tuple[str, ...],
    cases: Sequence[tuple[tuple[int, ...], Program]],
    returns: tuple[str, ...] = (),
) -> str:
    """Source of ``name(params)``: a numba function running, per selector key, its
    traced program (each distinct program compiled once)."""
    progs: list[Program] = []
    index: dict[Program, int] = {}
    keyed = []
    for key, prog in cases:
        if prog not in index:
            index[prog] = len(progs)
            progs.append(prog)
        keyed.append((key, index[prog]))
    plist = tuple(p.strip() for p in params.split(","))
    return (
        f"_PROGRAMS_{name} = {tuple(progs)!r}\n"
        f"_CASES_{name} = {tuple(keyed)!r}\n\n\n"
        f"@intrinsic\ndef _{name}(typingctx, {params}):\n"
        f"    return switched({plist!r}, {selector!r}, _CASES_{name}, _PROGRAMS_{name}, "
        f"{returns!r}, ({params},))\n\n\n"
        f"@njit(cache=True)\ndef {name}({params}):\n    return _{name}({params})\n"
    )


# ----------------------------------------------------------------- the traces


def _expire_body(profile: Profile, n: int, h: int) -> Program:
    g = Graph()
    s = _schedule(g, str(h), n)
    now, threshold = g.input("now", "i"), g.input("threshold", "i")
    new = machine.expire_schedule(TRACE, profile.expiry, s, h, now, threshold)
    return program(g, _store_schedule(g, str(h), new, f"expiry rule {profile.expiry.name!r}"))


def _merge_body(profile: Profile, n: int, i: int, j: int) -> Program:
    g = Graph()
    a, b = _schedule(g, "hi", n), _schedule(g, "hj", n)
    alive, now = g.input("A[hi]", "b"), g.input("now", "i")
    what = f"merge rule {profile.merge.name!r}"
    new_a, new_b = machine.exchange(TRACE, profile.merge, a, b, alive, i, j, now)
    out = _store_schedule(g, "hi", new_a, what) + _store_schedule(g, "hj", new_b, what)
    return program(g, out)


def _turn_body(params: Params, n: int, i: int) -> Program:
    # The order of one robot's turn after its merges (mrtm.model.iteration_steps):
    # Drain, then Act on the drained state (owns: every robot's own receipt then).
    g = Graph()
    s = _schedule(g, "hi", n)
    energy, carrying = g.input("E[hi]", "f"), g.input("C[hi]", "b")
    alive, arrived = g.input("A[hi]", "b"), g.input("R[hi]", "b")
    now, distance = g.input("now", "i"), g.input("travelled", "f")
    own, energy, died = machine.drain(TRACE, params, s[i], energy, carrying, distance, now)
    s = s.replace(i, own)
    alive = machine.survives(TRACE, alive, died)
    owns = [s[k] if k == i else symbolic_receipt(g, k, _reader(str(k), k)) for k in range(n)]
    before = s[i].task
    new, energy, carrying = machine.act(
        TRACE, params, i, s, energy, carrying, alive, arrived, owns, now
    )
    s = s.replace(i, new)
    out = _store_receipt(g, "hi", i, new, "the task state machine")
    out += [
        ("E[hi]", _typed(g, energy, "f", "energy")),
        ("C[hi]", carrying),
        ("A[hi]", alive),
        ("R[hi]", False),
        ("before", _typed(g, before, "i", "task")),
        ("after", _typed(g, s[i].task, "i", "task")),
        ("target", _typed(g, target_place(TRACE, s[i]), "i", "target")),
    ]
    return program(g, out)


def _heartbeat_body(n: int, i: int) -> Program:
    g = Graph()
    own = symbolic_receipt(g, i, _reader("hi", i))
    fresh = machine.heartbeat(TRACE, own, g.input("now", "i"), g.input("distance", "f"))
    return program(g, _store_receipt(g, "hi", i, fresh, "the heartbeat"))


def _source_digest(*sources: Any) -> str:
    """Digest of the files of ``sources`` (modules or paths), in order."""
    h = hashlib.sha256()
    for src in sources:
        path = src if isinstance(src, Path) else Path(str(src.__file__))
        h.update(path.name.encode() + b"\0" + path.read_bytes())
    return h.hexdigest()


def _import_time_digests() -> tuple[str, str]:
    from mrtm.model import codegen

    # every module of model/ too: the compiled loops freeze what they read from it
    # (connectivity.linked, the task and place constants) into their machine code
    model = sorted(Path(str(codegen.__file__)).parent.glob("*.py"))
    # this file too: it binds the kernels into the loops (_intrinsics)
    code = _source_digest(llvmgen, engine, physics, Path(__file__), *model)
    return code[:16], _source_digest(statespace, Path(__file__), *model)[:12]


# Read when the modules are imported, not when a kernel is first compiled: a source
# edited while a process runs must not name the cache of the code that process loaded
# (a later process would load that stale code under the new source's name).
_CODE_DIGEST, _EXPLORER_DIGEST = _import_time_digests()


def _fingerprint() -> str:
    """Digest of the code that turns traces into machine code (a change invalidates caches)."""
    return _CODE_DIGEST


_HEADER = (
    "from numba import njit\nfrom numba.extending import intrinsic\n\n"
    "from mrtm.model.codegen import Program\nfrom mrtm.reference_impl.llvmgen import switched"
)


def generate_world(params: Params) -> str:
    """The source of the module of the rule-independent steps (turn, heartbeat) for
    ``params``: shared by every rule run with those parameters."""
    n = params.n_robots
    progs = world_programs(params)
    parts = [
        f"# mrtm kernels (generator {GENERATOR_VERSION}, {_fingerprint()}): the task state "
        f"machine and heartbeat, {n} robots. Generated from mrtm.model; do not edit.",
        _HEADER,
        _step(
            "turn",
            "I, D, E, C, A, R, hi, now, travelled",
            ("hi",),
            progs["turn"],
            ("before", "after", "target"),
        ),  # fmt: skip
        _step("heartbeat", "I, D, hi, now, distance", ("hi",), progs["heartbeat"]),
    ]
    return "\n\n".join(parts) + "\n"


def generate(profile: Profile, params: Params, world: str = "") -> str:
    """The source of the kernel module of ``profile`` for ``params`` (deterministic).

    It holds the traced programs as literals and builds numba functions from them;
    ``world`` names the module of the rule-independent steps that the engine's loop,
    compiled beside this module, calls as well.

    Raises
    ------
    UncompilableRule
        If a rule uses a construct the trace cannot follow.
    """
    n = params.n_robots
    progs = rule_programs(profile, n)
    parts = [
        # No rule name here: two rules with the same definition share one module.
        f"# mrtm kernels (generator {GENERATOR_VERSION}, {_fingerprint()}): expiry and "
        f"merge, {n} robots, with {world or 'no world module'}. Generated from mrtm.model; "
        "do not edit.",
        _HEADER,
        _step("expire", "I, D, h, now, threshold", ("h",), progs["expire"]),
        _step("merge", "I, D, A, hi, hj, now", ("hi", "hj"), progs["merge"]),
    ]
    return "\n\n".join(parts) + "\n"


Cases = list[tuple[tuple[int, ...], Program]]


class _Watched(int):
    """A robot index that notes it was looked at: any operation on it (a comparison,
    arithmetic, hashing, indexing, conversion, printing) sets ``seen[0]``.

    A rule that never looks at who merges (the authors' and printed merges begin with
    ``del i, j``) traces to the same program for every pair; tracing it once instead of
    N(N-1) times turns its trace time from N^4 into N^2 (30 robots: 315 s to under a
    second)."""

    seen: list[bool]

    def __new__(cls, value: int, seen: list[bool]) -> _Watched:
        obj = super().__new__(cls, value)
        obj.seen = seen
        return obj


def _watch(name: str) -> Callable[..., Any]:
    plain = getattr(int, name)

    def method(self: _Watched, *args: Any) -> Any:
        self.seen[0] = True
        return plain(int(self), *args)

    return method


# fmt: off
_WATCHED = (
    "__eq__", "__ne__", "__lt__", "__le__", "__gt__", "__ge__", "__hash__", "__index__",
    "__float__", "__bool__", "__add__", "__radd__", "__sub__", "__rsub__",
    "__mul__", "__rmul__", "__floordiv__", "__rfloordiv__", "__mod__", "__rmod__",
    "__truediv__", "__rtruediv__", "__neg__", "__abs__", "__and__", "__rand__", "__or__",
    "__ror__", "__xor__", "__rxor__", "__lshift__", "__rshift__", "__pow__", "__repr__",
    "__str__", "__format__", "__reduce__", "__reduce_ex__", "__round__", "__trunc__",
    "__ceil__", "__floor__", "__invert__", "__pos__", "__divmod__", "__getnewargs__",
    "to_bytes", "bit_length", "as_integer_ratio", "conjugate",
)
# fmt: on
for _name in _WATCHED:
    setattr(_Watched, _name, _watch(_name))


def _watched_int(self: _Watched) -> int:
    # not through _watch: its int(self) would call this again
    self.seen[0] = True
    return int.__int__(self)


_Watched.__int__ = _watched_int  # type: ignore[method-assign]


def _holds_watched(prog: Program) -> bool:
    """Does the program hold an index as data (a constant written without any
    operation on it)?"""
    stack: list[Any] = [prog.instructions, prog.stores]
    while stack:
        x = stack.pop()
        if isinstance(x, _Watched):
            return True
        if isinstance(x, tuple):
            stack.extend(x)
    return False


def _merge_cases(profile: Profile, n: int) -> Cases:
    """``merge`` per ordered pair ``(i, j)``: traced once for all pairs when the rule
    never looks at ``i`` or ``j`` (:class:`_Watched`), else once per pair."""
    pairs = [(i, j) for i in range(n) for j in range(n) if i != j]
    if not pairs:
        return []
    seen = [False]
    first = _merge_body(profile, n, _Watched(pairs[0][0], seen), _Watched(pairs[0][1], seen))
    if not seen[0] and not _holds_watched(first):
        return [(pair, first) for pair in pairs]
    return [(pair, _merge_body(profile, n, *pair)) for pair in pairs]


def rule_programs(profile: Profile, n: int) -> dict[str, Cases]:
    """The traced rule steps for ``n`` robots: ``expire`` per holder ``(h,)``, ``merge``
    per ordered pair ``(i, j)``; inputs and targets name the engine's arrays."""
    return {
        "expire": [((h,), _expire_body(profile, n, h)) for h in range(n)],
        "merge": _merge_cases(profile, n),
    }


def world_programs(params: Params) -> dict[str, Cases]:
    """The traced rule-independent steps: ``turn`` and ``heartbeat`` per robot ``(i,)``."""
    n = params.n_robots
    return {
        "turn": [((i,), _turn_body(params, n, i)) for i in range(n)],
        "heartbeat": [((i,), _heartbeat_body(n, i)) for i in range(n)],
    }


def traced_programs(profile: Profile, params: Params) -> dict[str, Cases]:
    """Every step of one iteration as traced programs (what the kernels compile): for
    another backend of the same definitions, such as the Promela export."""
    params = _traced_params(params)
    return {**rule_programs(profile, params.n_robots), **world_programs(params)}


# ------------------------------------------------------------ loading, caching


@dataclass(frozen=True)
class Kernels:
    """A profile's compiled steps, ready for :func:`mrtm.reference_impl.engine.run`."""

    expire: Any
    merge: Any
    turn: Any
    heartbeat: Any
    run: Any
    digest: str
    path: Path
    intrinsics: dict[str, Any]  # what a loop binds (:func:`_intrinsics`)


_LOADED: dict[str, Kernels] = {}
_LOCK = threading.Lock()


#: What a bound loop takes from the rule module rather than from its own home.
KERNEL_NAMES = frozenset({"expire", "merge", "turn", "heartbeat"})


def _intrinsics(rules: types.ModuleType, world: types.ModuleType) -> dict[str, Any]:
    """The kernels as the intrinsics their wrappers call, for a loop to bind.

    A compiled wrapper is called through numba's calling convention, every array's
    fields pushed (about 45 words for a turn), which costs as much as a short program
    itself, and each wrapper is one more function to compile; an intrinsic is
    emitted into the loop at each of its call sites."""
    return {
        "expire": rules._expire,
        "merge": rules._merge,
        "turn": world._turn,
        "heartbeat": world._heartbeat,
    }


def _bind_loop(
    module: types.ModuleType,
    path: Path,
    loop: Any = None,
    name: str = "run",
    kernels: dict[str, Any] | None = None,
) -> Any:
    """``loop`` (default :func:`engine.run`) compiled against this module's kernels,
    cached beside it.  ``kernels`` overrides the module's kernels by name.

    The loop's code object is rebound to the module's globals and its file name set
    to the generated file, so that numba keys its cache on that file (whose header
    carries the engine's fingerprint): each rule gets its own cached loop, with the
    rule's kernels inlined.
    """
    from numba import njit

    loop = engine.run if loop is None else loop
    home = sys.modules[loop.__module__].__dict__
    # a namespace of the loop's own: the rule's kernels, then the loop's helpers (two
    # loops bound to one rule module never see each other's helpers)
    namespace = dict(module.__dict__)
    namespace.update(kernels or {})
    for key in loop.__code__.co_names:
        if key not in home:
            continue
        mine = namespace.get(key, home[key])
        if mine is not home[key] and key not in KERNEL_NAMES:
            raise RuntimeError(
                f"{loop.__module__}.{loop.__name__} reads {key!r}, which {module.__name__} "
                "defines otherwise: rename the helper"
            )
        namespace.setdefault(key, home[key])
    code = loop.__code__.replace(co_filename=str(path))
    fn = types.FunctionType(code, namespace, name, loop.__defaults__)
    fn.__module__ = module.__name__
    fn.__qualname__ = name
    return njit(cache=True)(fn)


def cache_dir() -> Path:
    """Where generated kernel modules (and numba's machine code for them) are kept."""
    env = os.environ.get("MRTM_CACHE_DIR")
    if env:
        return Path(env) / "kernels"
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "mrtm" / "kernels"


def _writable_dir() -> Path:
    for d in (cache_dir(), Path(tempfile.gettempdir()) / f"mrtm-kernels-{os.getuid()}"):
        try:
            d.mkdir(parents=True, exist_ok=True)
            probe = d / f".probe-{os.getpid()}"
            probe.write_text("")
            probe.unlink()
            return d
        except OSError:
            continue
    raise OSError("no writable folder for the kernel cache; set MRTM_CACHE_DIR")


_BY_RULE: dict[tuple[Any, ...], Kernels] = {}
_CHECKED: set[tuple[Any, ...]] = set()
_WORLDS: dict[Params, types.ModuleType] = {}


def _traced_params(params: Params) -> Params:
    """``params`` less what no traced step reads (the threshold is an argument of the
    kernels, the initial energy part of the state): runs that differ only there share
    their kernels and are traced once."""
    return dataclasses.replace(params, expiration=None, initial_energy=0.0)


def _key(profile: Profile, params: Params) -> tuple[Any, ...]:
    # The functions themselves, not the names: a user's rule may reuse a name.
    return (profile.expiry.expire, profile.merge.merge, params)


#: The modification time of every file written to the kernel cache.  numba keys its
#: machine code on a source file's (mtime, size); a file's name is the hash of its
#: contents (and of the code it is compiled with, see _fingerprint), so a fixed time
#: adds no staleness, and a file rewritten (found changed) keeps the machine code
#: compiled for it instead of compiling again (10-20 s).
_STAMP = 1_000_000_000


def _write_stamped(path: Path, text: str) -> None:
    fd, name = tempfile.mkstemp(dir=path.parent, prefix=path.stem, suffix=".tmp")
    tmp = Path(name)
    try:
        with os.fdopen(fd, "w") as f:
            f.write(text)
        os.utime(tmp, (_STAMP, _STAMP))
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


_NOTICED: list[bool] = [False]


def _notice_compile(folder: Path) -> None:
    """Say once, at a terminal, that numba is about to compile: a first run with a
    rule and a robot count is silent for seconds (for tens of robots, minutes)
    otherwise.  Silent where standard error is not a terminal, like the progress bar."""
    if _NOTICED[0] or not sys.stderr.isatty():
        return
    _NOTICED[0] = True
    print(
        "mrtm: compiling the kernels of this rule for these parameters (the first run "
        f"only: they are cached in {folder}); with many robots this takes minutes",
        file=sys.stderr,
        flush=True,
    )


def _load(src: str) -> types.ModuleType:
    """The module of generated source ``src`` (written to the cache, run from memory)."""
    digest = hashlib.sha256(src.encode()).hexdigest()[:20]
    name = f"mrtm_kernels_{digest}"
    found = sys.modules.get(name)
    if found is not None:
        return found
    path = _writable_dir() / f"{name}.py"
    try:
        same = path.read_text() == src
    except OSError:
        same = False
    if not same:
        _write_stamped(path, src)
    if not same or not any((path.parent / "__pycache__").glob(f"{name}.*.nbi")):
        _notice_compile(path.parent)
    module = types.ModuleType(name)
    module.__file__ = str(path)
    exec(compile(src, str(path), "exec"), module.__dict__)  # our own generated source
    sys.modules[name] = module
    return module


#: The most instructions of distinct traced programs the engine compiles.  A
#: first compile takes about a millisecond per instruction here (sound with 15
#: robots, 200,000 instructions: 276 s under load), so this is minutes.  A rule traced
#: per pair of robots (sound) grows as N^3 and reaches it at about 21 robots; one that
#: never looks at who merges (authors, printed, lww) as N^2, at about 84.
#: docs/scale.md says what would lift it.
MAX_KERNEL_INSTRUCTIONS = 600_000


def kernel_size(profile: Profile, params: Params) -> int:
    """About how many instructions the distinct programs of ``profile``'s kernels for
    ``params`` have, from one trace of each step (the first robot, the first pair).

    Raises
    ------
    UncompilableRule
        If a rule uses a construct the trace cannot follow.
    """
    n = params.n_robots
    params = _traced_params(params)
    if n < 2:
        return len(_turn_body(params, n, 0).instructions)
    seen = [False]
    merge = _merge_body(profile, n, _Watched(0, seen), _Watched(1, seen))
    per_pair = seen[0] or _holds_watched(merge)
    size = len(merge.instructions) * (n * (n - 1) if per_pair else 1)
    size += n * len(_expire_body(profile, n, 0).instructions)
    size += n * len(_turn_body(params, n, 0).instructions)
    return size + n * len(_heartbeat_body(n, 0).instructions)


def check_size(profile: Profile, params: Params) -> None:
    """Refuse, before any work, kernels too large to compile in minutes.

    Raises
    ------
    ConfigError
        If the kernels have more than :data:`MAX_KERNEL_INSTRUCTIONS` instructions.
    """
    n = params.n_robots
    # every step reads the whole schedule: each robot's turn alone is 30 N or more, so
    # a swarm is refused without a trace (which would itself take minutes)
    size = 30 * n * n if 30 * n * n > MAX_KERNEL_INSTRUCTIONS else kernel_size(profile, params)
    if size > MAX_KERNEL_INSTRUCTIONS:
        raise ConfigError(
            f"{n} robots are too many for the compiled engine: its kernels would be "
            f"{'over' if 30 * n * n == size else 'about'} {size:,} instructions, and it "
            f"compiles at most {MAX_KERNEL_INSTRUCTIONS:,} (about 20 robots for a rule "
            "traced per pair of robots, 80 for one that never looks at who merges); run "
            "fewer robots, or --engine model (slow), see docs/scale.md"
        )


def compile_profile(profile: Profile, params: Params) -> Kernels:
    """The compiled kernels of ``profile`` for ``params`` (generated and cached once).

    Raises
    ------
    UncompilableRule
        If a rule uses a construct the trace cannot follow (the message names it).
    ConfigError
        If the kernels are too large to compile (:func:`check_size`).
    """
    raw, params = params, _traced_params(params)
    key = _key(profile, params)
    known = _BY_RULE.get(key)
    if known is not None:
        return known
    with _LOCK:
        if key not in _CHECKED:
            check_size(profile, raw)
            _CHECKED.add(key)
        world = _WORLDS.get(params)
        if world is None:
            world = _WORLDS[params] = _load(generate_world(params))
        rules = _load(generate(profile, params, world.__name__))
        found = _LOADED.get(rules.__name__)
        if found is None:
            rules.turn, rules.heartbeat = world.turn, world.heartbeat
            path = Path(str(rules.__file__))
            inline = _intrinsics(rules, world)
            found = Kernels(
                rules.expire,
                rules.merge,
                world.turn,
                world.heartbeat,
                _bind_loop(rules, path, kernels=inline),
                rules.__name__,
                path,
                inline,
            )
            _LOADED[rules.__name__] = found
        _BY_RULE[key] = found
        return found


_EXPLORERS: dict[str, Any] = {}


def compile_explorer(profile: Profile, params: Params) -> Any:
    """:func:`statespace.successors` compiled against ``profile``'s kernels (once per
    rule module, cached beside it like the engine's loop)."""
    kern = compile_profile(profile, params)
    with _LOCK:
        found = _EXPLORERS.get(kern.digest)
        if found is None:
            # numba keys the cache on a file: one per rule module and explorer source,
            # so that a change to statespace.py recompiles the explorer, not the engine
            path = kern.path.with_name(f"{kern.digest}_explore_{_EXPLORER_DIGEST}.py")
            if not path.exists():
                _write_stamped(
                    path, f"# mrtm.reference_impl.statespace.successors bound to {kern.digest}\n"
                )
            module = sys.modules[kern.digest]
            found = _EXPLORERS[kern.digest] = _bind_loop(
                module, path, statespace.successors, "successors", kern.intrinsics
            )
        return found
