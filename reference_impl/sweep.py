"""Parameter sweeps of the reference simulator, serial or on Dask distributed.

A :class:`Design` is a grid over fields of :class:`~mrtm.reference_impl.config.SimConfig`
(or a seeded random sample of its cells) and a number of trials per cell; trial ``k``
of every cell runs with seed ``seed + k`` (as ``mrtm reproduce`` does, so the cells
are compared on the same seeds).  One trial is :func:`run_trial`: one run of the
compiled engine, turned into a row of plain values (every field of the run's
configuration, the paper's metrics, the mrtm version).  The serial path and every
Dask worker call the very same :func:`run_batch`, and the rows are sorted by
(cell, trial) before they are written, so a sweep gives the same table, bit for
bit, however it was run.

Results are data first: :func:`run_sweep` returns the rows and writes them as one
Parquet table.  While it runs, each finished batch of trials is appended to a
checkpoint log next to the table (``NAME.checkpoint/trials.jsonl``; JSON keeps
every float exactly), so an interrupted sweep resumes without recomputing what
finished; the log goes once the table is written.  Nothing read back from a file
is executed: the log and the table's metadata are JSON.
"""

from __future__ import annotations

import _thread
import contextlib
import dataclasses
import hashlib
import json
import logging
import math
import os
import random
import shutil
import signal
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from mrtm import __version__, _stop
from mrtm.model import ConfigError

from .config import SimConfig

#: Names a user may give instead of a field's (the ``mrtm simulate`` flags').
ALIASES = {
    "robots": "n_robots",
    "treasures": "n_treasures",
    "range": "sensing_range",
    "energy": "initial_energy",
}
#: Fields a sweep never varies: the seed is the trial's, a rule is an object.
_NOT_SWEPT = ("seed", "rule")
#: Values that mean "no value" for a field that may be None (``expiration=off``).
_NONE_WORDS = ("off", "none")
#: Key of the design in the Parquet table's metadata.
META_KEY = b"mrtm.sweep.design"

_KINDS: dict[str, type] = {"int": int, "float": float, "str": str, "bool": bool, "None": type(None)}


def _kinds(annotation: Any) -> tuple[type, ...]:
    """The plain types a field's annotation allows (``"int | None"`` -> int, NoneType)."""
    if isinstance(annotation, type):
        return (annotation,)
    # config.py postpones its annotations: they are strings here, whatever they name
    parts = str(annotation).replace("typing.", "").replace("Optional[", "None|").split("|")
    return tuple(_KINDS[p.strip(" []")] for p in parts if p.strip(" []") in _KINDS)


def sweepable() -> dict[str, tuple[type, ...]]:
    """The fields of :class:`SimConfig` a sweep may vary, with the types each takes.

    Read from the dataclass itself, so a field added there is sweepable at once.

    Examples
    --------
    >>> s = sweepable()
    >>> s["n_robots"], s["expiration"]
    ((<class 'int'>,), (<class 'int'>, <class 'NoneType'>))
    >>> "seed" in s or "rule" in s
    False
    """
    out = {}
    for f in dataclasses.fields(SimConfig):
        kinds = _kinds(f.type)
        if f.name not in _NOT_SWEPT and any(k is not type(None) for k in kinds):
            out[f.name] = kinds
    return out


def available() -> list[str]:
    """Every name ``--param`` accepts: the fields, then the aliases."""
    return [*sweepable(), *(a for a, f in ALIASES.items() if f in sweepable())]


def _field(name: str) -> str:
    fields = sweepable()
    field = ALIASES.get(name, name)
    if field not in fields:
        raise ConfigError(f"unknown parameter {name!r}; available={available()}")
    return field


def parse_value(field: str, text: str) -> Any:
    """One value of ``field`` from its text, by the types the field takes.

    Examples
    --------
    >>> parse_value("expiration", "off"), parse_value("expiration", "50")
    (None, 50)
    >>> parse_value("sensing_range", "1")
    1.0
    >>> parse_value("n_robots", "5.5")
    Traceback (most recent call last):
    ...
    mrtm.model.errors.ConfigError: --param n_robots: expected an integer, got '5.5'
    """
    kinds = sweepable()[field]
    word = text.strip()
    if type(None) in kinds and word.lower() in _NONE_WORDS:
        return None
    if bool in kinds and word.lower() in ("true", "false"):
        return word.lower() == "true"
    if int in kinds:
        with contextlib.suppress(ValueError):
            return int(word, 10)
    if float in kinds:
        with contextlib.suppress(ValueError):
            value = float(word)
            if math.isfinite(value):
                return value
    if str in kinds and word:
        return word
    expected = " or ".join(
        {int: "an integer", float: "a finite number", str: "a name", bool: "true/false"}[k]
        for k in kinds
        if k is not type(None)
    )
    if type(None) in kinds:
        expected += " or 'off'"
    raise ConfigError(f"--param {field}: expected {expected}, got {text!r}")


@dataclass(frozen=True)
class Axis:
    """One swept field and its values, in the order given."""

    name: str
    values: tuple[Any, ...]


def parse_param(text: str) -> Axis:
    """``NAME=V1,V2,...`` -> an :class:`Axis` of a :class:`SimConfig` field (aliases
    ``robots``, ``treasures``, ``range``, ``energy``; ``off`` for no expiration).

    Examples
    --------
    >>> parse_param("robots=5,10")
    Axis(name='n_robots', values=(5, 10))
    >>> parse_param("expiration=50,off")
    Axis(name='expiration', values=(50, None))
    >>> parse_param("robots=")
    Traceback (most recent call last):
    ...
    mrtm.model.errors.ConfigError: --param robots=: an empty value (give NAME=V1,V2,...)
    """
    name, eq, rest = text.partition("=")
    if not eq or not name.strip():
        raise ConfigError(f"--param {text!r}: expected NAME=V1,V2,...")
    field = _field(name.strip())
    words = rest.split(",")
    if any(not w.strip() for w in words):
        raise ConfigError(f"--param {text}: an empty value (give NAME=V1,V2,...)")
    values = tuple(parse_value(field, w) for w in words)
    if len(set(map(repr, values))) < len(values):
        raise ConfigError(f"--param {text}: a value is given twice")
    return Axis(field, values)


@dataclass(frozen=True)
class Design:
    """A grid over ``axes`` (or ``sample`` of its cells drawn with ``sample_seed``),
    ``trials`` trials per cell, trial ``k`` with seed ``seed + k``.

    A cell is named by its index in the full grid (the first axis varies slowest),
    so the cells of a random design keep their place.

    Examples
    --------
    >>> d = Design((parse_param("robots=5,10"), parse_param("expiration=50,off")), trials=2)
    >>> d.cells()
    [0, 1, 2, 3]
    >>> d.params(3)
    {'n_robots': 10, 'expiration': None}
    >>> Design(d.axes, sample=2, sample_seed=7).cells()
    [0, 2]
    """

    axes: tuple[Axis, ...]
    trials: int = 20
    seed: int = 101
    sample: int | None = None
    sample_seed: int = 0

    def size(self) -> int:
        """Cells in the full grid."""
        return math.prod(len(a.values) for a in self.axes)

    def cells(self) -> list[int]:
        """The design's cells (grid indices), in order."""
        if self.sample is None:
            return list(range(self.size()))
        # sampled from a range: no grid is built, however many cells it has
        return sorted(random.Random(self.sample_seed).sample(range(self.size()), self.sample))

    def params(self, cell: int) -> dict[str, Any]:
        """The swept fields' values in ``cell``."""
        out = {}
        for a in reversed(self.axes):
            cell, k = divmod(cell, len(a.values))
            out[a.name] = a.values[k]
        return dict(reversed(out.items()))

    def config(self, cell: int, trial: int) -> SimConfig:
        """The run of trial ``trial`` in ``cell`` (validated: may raise ConfigError)."""
        return SimConfig(**self.params(cell), seed=self.seed + trial)

    def to_dict(self) -> dict[str, Any]:
        """The design as JSON-ready data (None stays None: JSON's null)."""
        return {
            "axes": [{"name": a.name, "values": list(a.values)} for a in self.axes],
            "trials": self.trials,
            "seed": self.seed,
            "sample": self.sample,
            "sample_seed": self.sample_seed,
        }

    def fingerprint(self) -> str:
        """A short hash of the design: a table or log made by another is refused."""
        text = json.dumps(self.to_dict(), sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()[:16]

    def describe(self, cell: int) -> str:
        return " ".join(f"{k}={_show(v)}" for k, v in self.params(cell).items())


def _show(value: Any) -> str:
    return "off" if value is None else f"{value:g}" if isinstance(value, float) else str(value)


def validate(design: Design) -> None:
    """Every cell's runs are valid configurations (first and last seed), or one
    :class:`ConfigError` naming the cell; before any work starts."""
    names = [a.name for a in design.axes]
    if len(set(names)) < len(names):
        twice = sorted({n for n in names if names.count(n) > 1})
        raise ConfigError(f"--param {twice[0]} is given twice (give its values in one list)")
    if design.trials < 1:
        raise ConfigError(f"trials must be at least 1, got {design.trials}")
    if design.sample is not None and not 1 <= design.sample <= design.size():
        raise ConfigError(
            f"a random design of {design.sample} cells from a grid of {design.size()}: "
            f"give 1..{design.size()}"
        )
    from . import kernels  # (numba: after the checks that need none)

    # the compiled engine's own limit, checked here too: met in a worker, it would stop
    # the sweep after the work of other cells
    sized: set[tuple[str, Any]] = set()
    for cell in design.cells():
        for trial in {0, design.trials - 1}:
            try:
                config = design.config(cell, trial)
                key = (config.profile, config.params)
                if key not in sized:
                    sized.add(key)
                    kernels.check_size(config.protocol, config.params)
            except ConfigError as exc:
                raise ConfigError(f"sweep cell {design.describe(cell)}: {exc}") from None


# ------------------------------------------------------------------ the trials


@dataclass(frozen=True)
class Trial:
    """One trial to run: its cell, its number, and the run's fields (seed included)."""

    cell: int
    trial: int
    params: tuple[tuple[str, Any], ...]


@dataclass(frozen=True)
class Batch:
    """Trials sent to a worker together (an object, so Dask does not look inside it
    for keys of its graph)."""

    trials: tuple[Trial, ...]


def run_trial(t: Trial) -> dict[str, Any]:
    """One trial in the compiled engine, as a row: cell, trial, every field of the
    configuration, every metric, the mrtm version.

    Examples
    --------
    >>> row = run_trial(Trial(0, 0, (("profile", "sound"), ("iterations", 50), ("seed", 3))))
    >>> row["seed"], row["n_robots"], row["mrtm_version"] == __version__
    (3, 5, True)
    """
    from .fast import simulate_fast
    from .sim import RUN_METRICS

    config = SimConfig(**dict(t.params))
    result = simulate_fast(config)
    return {
        "cell": t.cell,
        "trial": t.trial,
        **config.to_dict(),
        **{m: float(result.metrics[m]) for m in RUN_METRICS},
        "dead": float(sum(not r.alive for r in result.final_state.robots)),
        "mrtm_version": __version__,
    }


def sweep_metrics() -> tuple[str, ...]:
    """The columns of a trial's outcome: the run's metrics, then the robots dead at
    its end."""
    from .sim import RUN_METRICS

    return RUN_METRICS + ("dead",)


def run_batch(batch: Batch) -> list[dict[str, Any]]:
    """:func:`run_trial` on every trial of ``batch``: what the serial path and every
    Dask worker run."""
    return [run_trial(t) for t in batch.trials]


def batches(design: Design, done: Iterable[tuple[int, int]], size: int) -> list[Batch]:
    """The trials not in ``done``, cell by cell, in batches of at most ``size``."""
    skip = set(done)
    out = []
    for cell in design.cells():
        params = tuple(design.params(cell).items())
        todo = [
            Trial(cell, k, (*params, ("seed", design.seed + k)))
            for k in range(design.trials)
            if (cell, k) not in skip
        ]
        out += [Batch(tuple(todo[i : i + size])) for i in range(0, len(todo), size)]
    return out


# ------------------------------------------------------------ table and log


@dataclass(frozen=True)
class Store:
    """Where a sweep writes: the Parquet ``table`` and, beside it, the checkpoint
    folder of an unfinished run."""

    table: Path

    @property
    def checkpoint(self) -> Path:
        return self.table.with_name(self.table.stem + ".checkpoint")

    @property
    def log(self) -> Path:
        return self.checkpoint / "trials.jsonl"

    @property
    def design_file(self) -> Path:
        return self.checkpoint / "design.json"


def _refuse(path: Path, design: Design, found: Any) -> None:
    want = design.fingerprint()
    if found != want:
        raise ConfigError(
            f"{path} was made by another sweep design (design {found or 'unknown'}, this one "
            f"is {want}); give another --out or remove it"
        )


def read_table(path: Path) -> tuple[dict[str, Any], list[dict[str, Any]]]:
    """A table written by :func:`write_table`: its design (JSON metadata) and rows.

    Raises ConfigError for a file that is not such a table."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    try:
        table = pq.read_table(path)
    except (pa.ArrowException, OSError) as exc:
        raise ConfigError(f"{path}: not a Parquet table ({exc})") from None
    meta = (table.schema.metadata or {}).get(META_KEY)
    try:
        design = json.loads(meta) if meta is not None else None
    except ValueError:
        design = None
    if not isinstance(design, dict):
        raise ConfigError(f"{path}: not a table written by mrtm sweep (no design in it)")
    return design, table.to_pylist()


def write_table(rows: Sequence[dict[str, Any]], path: Path, design: Design) -> None:
    """``rows`` as one Parquet table, the design in its metadata; written to a
    temporary file first, so an interruption never leaves half a table."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    meta = {**design.to_dict(), "fingerprint": design.fingerprint(), "mrtm_version": __version__}
    table = pa.Table.from_pylist(list(rows)).replace_schema_metadata(
        {META_KEY: json.dumps(meta, sort_keys=True)}
    )
    tmp = path.with_name(f".{path.name}.tmp")
    pq.write_table(table, tmp)
    os.replace(tmp, path)


def _log_rows(store: Store, design: Design) -> list[dict[str, Any]]:
    if not store.design_file.exists():
        return []
    try:
        found = json.loads(store.design_file.read_text()).get("fingerprint")
    except (ValueError, AttributeError):
        found = None
    _refuse(store.checkpoint, design, found)
    if not store.log.exists():
        return []
    data = store.log.read_bytes()
    if data and not data.endswith(b"\n"):  # an interruption tore the last line: cut it
        data = data[: data.rfind(b"\n") + 1]
        store.log.write_bytes(data)
    rows = []
    for line in data.decode(errors="replace").splitlines():
        with contextlib.suppress(ValueError):
            row = json.loads(line)
            if isinstance(row, dict) and isinstance(row.get("cell"), int):
                rows.append(row)
    return rows


def load_done(store: Store, design: Design) -> dict[tuple[int, int], dict[str, Any]]:
    """The design's trials already finished: in its table, or in the checkpoint log of
    an interrupted run.  A table or log of another design is refused (ConfigError)."""
    rows = []
    if store.table.exists():
        found, table_rows = read_table(store.table)
        _refuse(store.table, design, found.get("fingerprint"))
        rows += table_rows
    rows += _log_rows(store, design)
    wanted = {(c, k) for c in design.cells() for k in range(design.trials)}
    done = {}
    for row in rows:
        key = (row.get("cell"), row.get("trial"))
        if key in wanted:
            done[key] = row
    return done


# ------------------------------------------------------------ where it runs


@contextlib.contextmanager
def cluster(workers: int = 0, scheduler: str | None = None, **connect_args: Any) -> Iterator[Any]:
    """A Dask client for the sweep: on the cluster of ``scheduler`` (``tcp://host:port``),
    on a new ``LocalCluster`` of ``workers`` processes (one thread each: the trials are
    CPU-bound and hold the GIL), or None (``workers=0``: serial, in this process)."""
    if scheduler is not None:
        client = connect(scheduler, **connect_args)
        try:
            yield client
        finally:
            client.close()
        return
    if workers == 0:
        yield None
        return
    from distributed import Client, LocalCluster

    with contextlib.ExitStack() as stack:
        # spawned worker processes inherit this environment: the same kernel cache
        # ($MRTM_CACHE_DIR), so each worker loads the kernels this machine compiled
        local = stack.enter_context(
            LocalCluster(
                n_workers=0,
                threads_per_worker=1,
                processes=True,
                dashboard_address=None,
                silence_logs=logging.CRITICAL,  # a cancelled task's log lines, at Ctrl-C
            )
        )
        client = stack.enter_context(Client(local, set_as_default=False))
        with _ctrl_c_ignored(workers):
            local.scale(workers)
        client.wait_for_workers(workers)
        yield client


@contextlib.contextmanager
def _ctrl_c_ignored(spawns: int) -> Iterator[None]:
    """Ctrl-C ignored until ``spawns`` more worker processes are started; they ignore
    it for good (a spawned process keeps an ignored signal ignored, and Python leaves
    it so).  Ctrl-C, sent to the whole process group, is then this process's alone,
    which cancels the work and closes the cluster; each worker would print a
    traceback.  Blocking SIGINT instead would lose nothing, but a spawned process
    starts with no signal blocked; so the window is kept to the spawns (milliseconds),
    not the workers' start (a second)."""
    import time

    import psutil  # (a dependency of distributed)

    me = psutil.Process()

    def spawned() -> set[int]:
        found = set()
        for child in me.children():
            with contextlib.suppress(psutil.Error):
                if "spawn_main" in " ".join(child.cmdline()):
                    found.add(child.pid)
        return found

    before = spawned()
    old = signal.signal(signal.SIGINT, signal.SIG_IGN)  # (main thread: where handlers live)
    try:
        yield
        deadline = time.monotonic() + 30
        while len(spawned() - before) < spawns and time.monotonic() < deadline:
            time.sleep(0.005)
    finally:
        signal.signal(signal.SIGINT, old)
        if _stop._PENDING[0]:
            # a Ctrl-C that mrtm._stop held back in an import came due in the window,
            # where its redelivery found the signal ignored: delivered again now
            _thread.interrupt_main()


def _worker_version() -> str:
    from mrtm import __version__ as version

    return version


def connect(address: str, tries: int = 3, timeout: float = 5.0) -> Any:
    """A client of the Dask scheduler at ``address``, which must answer within ``tries``
    attempts of ``timeout`` seconds, have a worker, and run this mrtm version on every
    worker (or the rows could differ); else one :class:`ConfigError`."""
    from distributed import Client

    error: Exception | None = None
    for _ in range(tries):
        try:
            client = Client(address, timeout=timeout, set_as_default=False)
            break
        except (OSError, TimeoutError, ValueError) as exc:
            error = exc
    else:
        raise ConfigError(
            f"--scheduler {address}: no Dask scheduler answered ({tries} tries of {timeout:g} s; "
            f"{type(error).__name__}: {str(error).splitlines()[0] if str(error) else ''})"
        )
    try:
        client.wait_for_workers(1, timeout=tries * timeout)
        versions = client.run(_worker_version)
    except (OSError, TimeoutError) as exc:
        client.close()
        raise ConfigError(
            f"--scheduler {address}: the scheduler has no workers ({type(exc).__name__})"
        ) from None
    other = {w: v for w, v in versions.items() if v != __version__}
    if other:
        client.close()
        w, v = sorted(other.items())[0]
        raise ConfigError(
            f"--scheduler {address}: worker {w} runs mrtm {v}, this is mrtm {__version__}"
        )
    return client


def execute(client: Any, work: Sequence[Batch]) -> Iterator[list[dict[str, Any]]]:
    """Each batch's rows as it finishes: in this process (``client`` None) or on the
    cluster.  A trial's exception is raised here; on Ctrl-C or an early exit the
    cluster's unfinished tasks are cancelled."""
    if client is None:
        yield from map(run_batch, work)
        return
    from distributed import as_completed

    futures = client.map(run_batch, list(work), pure=False)
    try:
        for future in as_completed(futures, loop=client.loop):
            yield future.result()
    finally:
        client.cancel(futures)


# ------------------------------------------------------------------ the sweep


def default_batch(design: Design, workers: int) -> int:
    """Trials per task: a cell's trials split so every worker gets several tasks (the
    scheduler's cost per task is about a millisecond; a trial's, tens of them)."""
    total = len(design.cells()) * design.trials
    return max(1, min(design.trials, total // max(1, 4 * workers)))


def run_sweep(
    design: Design,
    table: Path,
    workers: int = 0,
    scheduler: str | None = None,
    batch: int | None = None,
    progress: Callable[[int, int], None] | None = None,
    say: Callable[[str], None] | None = None,
    connect_args: dict[str, Any] | None = None,
    client: Any = None,
) -> list[dict[str, Any]]:
    """Run (or resume) ``design`` and write its rows, sorted by (cell, trial), to
    ``table``; returns them.

    Everything is checked before any trial runs: the design's configurations, a
    table or checkpoint of another design at ``table`` (refused), the scheduler.
    ``workers=0`` runs serially here; ``scheduler`` names an existing Dask cluster;
    ``client``, a Dask client of the caller's, is used as it is (and left open).
    Each finished batch is appended to the checkpoint log; ``say`` hears what was
    resumed.  Ctrl-C raises KeyboardInterrupt with the finished batches kept.
    """
    from .experiments import _claim

    validate(design)
    store = Store(table)
    total = len(design.cells()) * design.trials
    with _claim(store.checkpoint):
        done = load_done(store, design)
        if say is not None and done:
            say(f"resumed {len(done)} of {total} trials from {table}")
        work = batches(design, done, batch or default_batch(design, workers or 1))
        if progress is not None:
            progress(len(done), total)
        if work:
            store.design_file.write_text(
                json.dumps({"fingerprint": design.fingerprint(), **design.to_dict()}) + "\n"
            )
            where = (
                contextlib.nullcontext(client)
                if client is not None
                else cluster(workers, scheduler, **(connect_args or {}))
            )
            with where as dask, store.log.open("a") as log:
                for rows in execute(dask, work):
                    log.write("".join(json.dumps(r) + "\n" for r in rows))
                    log.flush()
                    done.update(((r["cell"], r["trial"]), r) for r in rows)
                    if progress is not None:
                        progress(len(done), total)
        rows = [done[key] for key in sorted(done)]
        write_table(rows, table, design)
        store.log.unlink(missing_ok=True)
        store.design_file.unlink(missing_ok=True)
    shutil.rmtree(store.checkpoint, ignore_errors=True)
    return rows


# ------------------------------------------------------------------ summaries

#: Student's t quantile (0.975) for 1..30 degrees of freedom; the normal's beyond.
_T975 = (12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228,
         2.201, 2.179, 2.160, 2.145, 2.131, 2.120, 2.110, 2.101, 2.093, 2.086,
         2.080, 2.074, 2.069, 2.064, 2.060, 2.056, 2.052, 2.048, 2.045, 2.042)  # fmt: skip


@dataclass(frozen=True)
class Stat:
    """Mean of ``n`` trials and the half-width of its 95% confidence interval (Student's
    t; NaN for one trial)."""

    n: int
    mean: float
    half: float


def stat(values: Sequence[float]) -> Stat:
    """The mean and 95% interval of ``values``.

    Examples
    --------
    >>> stat([1.0, 2.0, 3.0])
    Stat(n=3, mean=2.0, half=2.484...)
    """
    n = len(values)
    mean = math.fsum(values) / n
    if n < 2:
        return Stat(n, mean, math.nan)
    sd = math.sqrt(math.fsum((v - mean) ** 2 for v in values) / (n - 1))
    t = _T975[n - 2] if n - 1 <= len(_T975) else 1.96
    return Stat(n, mean, t * sd / math.sqrt(n))


def swept(design: Design) -> list[Axis]:
    """The axes with two or more values (the others are settings)."""
    return [a for a in design.axes if len(a.values) > 1]


def group(
    rows: Iterable[dict[str, Any]], design: Design, names: Sequence[str], metric: str
) -> dict[tuple[Any, ...], Stat]:
    """``metric``'s :class:`Stat` per combination of the fields ``names`` (pooled over
    the other swept fields), keyed by their values."""
    by: dict[tuple[Any, ...], list[float]] = {}
    params = {c: design.params(c) for c in design.cells()}
    for r in rows:
        p = params[r["cell"]]
        by.setdefault(tuple(p[n] for n in names), []).append(float(r[metric]))
    return {k: stat(v) for k, v in by.items()}


def summary_lines(rows: Sequence[dict[str, Any]], design: Design, limit: int = 40) -> list[str]:
    """One line per cell: its parameters and each metric's mean ± 95% half-width."""
    columns = sweep_metrics()

    cells = design.cells()
    if len(cells) > limit:
        return [f"({len(cells)} cells: see the table and the figures)"]
    names = [a.name for a in swept(design)] or [a.name for a in design.axes]
    stats = {m: group(rows, design, names, m) for m in columns}
    out = []
    for c in cells:
        key = tuple(design.params(c)[n] for n in names)
        cols = "  ".join(
            f"{m} {stats[m][key].mean:.4g}"
            + (f" ±{stats[m][key].half:.2g}" if math.isfinite(stats[m][key].half) else "")
            for m in columns
            if key in stats[m]
        )
        out.append(f"{design.describe(c):<40} n={design.trials:<4} {cols}")
    return out


# ------------------------------------------------------------------ figures


def _numeric(values: Sequence[Any]) -> bool:
    return all(isinstance(v, int | float) and not isinstance(v, bool) for v in values)


def _positions(axis: Axis) -> tuple[list[float], bool]:
    """x positions of an axis's values, and whether the axis is logarithmic
    (numeric values spanning a factor of 10 or more)."""
    if _numeric(axis.values):
        xs = [float(v) for v in axis.values]
        log = min(xs) > 0 and max(xs) / min(xs) >= 10
        return xs, log
    return [float(k) for k in range(len(axis.values))], False


def plot_sweep(rows: Sequence[dict[str, Any]], design: Design, table: Path) -> list[Path]:
    """Per metric, ``TABLE-STEM.METRIC.png``: the mean and its 95% band against each
    swept parameter, one line per value of another swept parameter (pooled over the
    rest), and a heatmap of the means when exactly two parameters are swept.
    Returns the files written (none when nothing is swept)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from mrtm.tools.figures import text_color

    from .experiments import METRIC_LABELS

    columns = sweep_metrics()

    axes = swept(design)
    if not axes:
        return []
    # the Okabe-Ito palette: lines stay distinct with colour-blindness; markers differ too
    colors = ("#0072B2", "#D55E00", "#009E73", "#CC79A7", "#E69F00", "#56B4E9", "#F0E442")
    markers = ("o", "s", "^", "D", "v", "P", "X")
    fixed = [a for a in design.axes if len(a.values) == 1]
    written = []
    for metric in columns:
        heat = len(axes) == 2
        panels = len(axes) + heat
        fig, grid = plt.subplots(1, panels, figsize=(5.2 * panels, 4.2), squeeze=False)
        for ax, x_axis in zip(grid[0], axes, strict=False):
            others = [a for a in axes if a is not x_axis]
            by = min(others, key=lambda a: len(a.values)) if others else None
            names = [x_axis.name] + ([by.name] if by else [])
            stats = group(rows, design, names, metric)
            xs, log = _positions(x_axis)
            for k, v in enumerate(by.values if by else [None]):
                pts = [
                    (x, stats[(xv, v) if by else (xv,)])
                    for x, xv in zip(xs, x_axis.values, strict=True)
                    if ((xv, v) if by else (xv,)) in stats
                ]
                mean = [s.mean for _, s in pts]
                lo = [s.mean - s.half for _, s in pts]
                hi = [s.mean + s.half for _, s in pts]
                px = [x for x, _ in pts]
                c = colors[k % len(colors)]
                label = f"{by.name}={_show(v)}" if by else "mean"
                ax.plot(px, mean, marker=markers[k % len(markers)], color=c, label=label)
                ax.fill_between(px, lo, hi, color=c, alpha=0.18, lw=0)
            if log:
                ax.set_xscale("log")
            ax.set_xticks(xs, [_show(v) for v in x_axis.values])
            ax.minorticks_off()
            ax.set_xlabel(x_axis.name)
            ax.set_ylabel(METRIC_LABELS.get(metric, metric))
            pooled = [a.name for a in others if a is not by]
            ax.set_title(
                "mean, 95% band" + (f" (pooled over {', '.join(pooled)})" if pooled else ""),
                fontsize=9,
            )
            ax.grid(alpha=0.3)
            ax.legend(fontsize=8)
        if heat:
            ax = grid[0][-1]
            a, b = axes
            stats = group(rows, design, [a.name, b.name], metric)
            values = [[stats.get((u, v), Stat(0, math.nan, math.nan)).mean for v in b.values]
                      for u in a.values]  # fmt: skip
            cmap = plt.get_cmap("viridis")  # perceptually uniform
            im = ax.imshow(values, cmap=cmap, aspect="auto", origin="lower")
            for i, line in enumerate(values):
                for j, val in enumerate(line):
                    if math.isfinite(val):
                        ax.text(j, i, f"{val:.3g}", ha="center", va="center", fontsize=8,
                                color=text_color(cmap(im.norm(val))))  # fmt: skip
            ax.set_xticks(range(len(b.values)), [_show(v) for v in b.values])
            ax.set_yticks(range(len(a.values)), [_show(v) for v in a.values])
            ax.set_xlabel(b.name)
            ax.set_ylabel(a.name)
            ax.set_title("mean per cell", fontsize=9)
            fig.colorbar(im, ax=ax).set_label(METRIC_LABELS.get(metric, metric))
        setting = ", ".join(f"{a.name}={_show(a.values[0])}" for a in fixed)
        fig.suptitle(
            f"{METRIC_LABELS.get(metric, metric)}: {design.trials} trials per cell, seeds "
            f"{design.seed}..{design.seed + design.trials - 1}"
            + (f"; {setting}" if setting else "")
        )
        fig.tight_layout()
        path = table.with_name(f"{table.stem}.{metric}.png")
        fig.savefig(path, dpi=100)
        plt.close(fig)
        written.append(path)
    return written
