"""The paper's six experiments, their reproduction, and the comparison with Table 2.

Results are data first: :func:`run_experiments` yields one :class:`TrialResult`
per (experiment, trial) as it finishes and appends it to ``trials.jsonl`` in the
output folder, so an interrupted reproduction resumes where it stopped and loses
nothing; :func:`summarize` turns the trials into the table of means, standard
deviations and differences in standard errors.
"""

from __future__ import annotations

import fcntl
import itertools
import json
import math
import multiprocessing
import multiprocessing.connection
import os
import signal
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager
from dataclasses import asdict, dataclass
from functools import cache
from importlib import resources
from pathlib import Path
from typing import Any

from mrtm.model import ConfigError, Profile

from .config import PAPER_ITERATIONS, PAPER_TRIALS, SimConfig
from .fast import simulate_fast
from .sim import METRICS

#: Authors' threshold for "expiration on"; "off" means no receipt ever expires.
AUTHORS_EXPIRATION = 300

METRIC_LABELS = {
    "dist": "Travel distance (m)",
    "goto": "Go-to-recharge time",
    "wait": "Wait-for-recharge time",
    "recharging": "Recharge time",
    "treasure": "Treasures completed",
    "double": "Double-pick robot-iterations",
    "dead": "Robots dead at the end",
}


@dataclass(frozen=True)
class Experiment:
    number: int
    n_treasures: int
    expiration: bool
    sensing_range: float

    def config(
        self, profile: str, seed: int, iterations: int, rule: Profile | None = None
    ) -> SimConfig:
        """This experiment's run; ``rule`` (a user's) is the protocol, ``profile`` its label."""
        return SimConfig(
            profile=profile,
            rule=rule,
            n_robots=5,
            n_treasures=self.n_treasures,
            sensing_range=self.sensing_range,
            expiration=AUTHORS_EXPIRATION if self.expiration else None,
            iterations=iterations,
            seed=seed,
        )

    def describe(self) -> str:
        return (
            f"T={self.n_treasures}, expiration {'on' if self.expiration else 'off'}, "
            f"range {self.sensing_range:g}"
        )


EXPERIMENTS: dict[int, Experiment] = {
    1: Experiment(1, 5, True, 0.5),
    2: Experiment(2, 5, True, 5.0),
    3: Experiment(3, 5, False, 0.5),
    4: Experiment(4, 5, False, 5.0),
    5: Experiment(5, 2, True, 0.5),
    6: Experiment(6, 2, False, 0.5),
}


@cache
def authors_data() -> dict[str, Any]:
    """The paper's Table 2 and the authors' per-trial data (carried with provenance)."""
    text = resources.files("mrtm.reference_impl").joinpath("data/authors_trials.json").read_text()
    data: dict[str, Any] = json.loads(text)
    return data


def paper_cell(experiment: int, metric: str) -> tuple[float, float]:
    cell = authors_data()["experiments"][str(experiment)]["table2"][metric]
    return float(cell["mean"]), float(cell["std"])


def authors_trials(experiment: int, metric: str) -> list[float] | None:
    trials = authors_data()["experiments"][str(experiment)].get("trials")
    return None if not trials else [float(v) for v in trials[metric]]


@dataclass(frozen=True)
class TrialResult:
    experiment: int
    trial: int
    seed: int
    profile: str
    iterations: int
    metrics: dict[str, float]

    def key(self) -> tuple[int, int, int, str, int]:
        return (self.experiment, self.trial, self.seed, self.profile, self.iterations)


def parse_experiments(text: str) -> list[int]:
    """``"1,2,5"`` or ``"all"`` → experiment numbers (validated)."""
    if text.strip() == "all":
        return sorted(EXPERIMENTS)
    out = []
    for part in text.split(","):
        part = part.strip()
        if not part.isdigit() or int(part) not in EXPERIMENTS:
            raise ConfigError(f"unknown experiment {part!r}; available={sorted(EXPERIMENTS)}")
        out.append(int(part))
    return sorted(set(out))


#: A user's rule by its label, for the trial workers (fork-started: they share it).
_RULES: dict[str, Profile] = {}


def _run_one(task: tuple[int, int, int, str, int]) -> TrialResult:
    number, trial, seed, profile, iterations = task
    config = EXPERIMENTS[number].config(profile, seed, iterations, _RULES.get(profile))
    result = simulate_fast(config)
    return TrialResult(number, trial, seed, profile, iterations, result.metrics)


def _parse_line(line: str) -> TrialResult | None:
    try:
        d = json.loads(line)
        return TrialResult(
            int(d["experiment"]),
            int(d["trial"]),
            int(d["seed"]),
            str(d["profile"]),
            int(d["iterations"]),
            {m: float(d["metrics"][m]) for m in METRICS},
        )
    except (ValueError, KeyError, TypeError, AttributeError):
        return None


def load_done(path: Path) -> dict[tuple[int, int, int, str, int], TrialResult]:
    """Trials already in ``trials.jsonl`` (a torn line from an interruption is skipped)."""
    done: dict[tuple[int, int, int, str, int], TrialResult] = {}
    if not path.exists():
        return done
    for line in path.read_text(errors="replace").splitlines():
        r = _parse_line(line)
        if r is not None:
            done[r.key()] = r
    return done


def _repair(log: Path) -> int:
    """Rewrite ``trials.jsonl`` without its torn or foreign lines; how many were dropped."""
    if not log.exists():
        return 0
    lines = log.read_text(errors="replace").splitlines()
    good = [ln for ln in lines if _parse_line(ln) is not None]
    torn = not log.read_bytes().endswith(b"\n") and bool(lines)
    if len(good) == len(lines) and not torn:
        return 0
    tmp = log.with_suffix(".jsonl.tmp")
    tmp.write_text("".join(ln + "\n" for ln in good))
    os.replace(tmp, log)
    return len(lines) - len(good)


@contextmanager
def _claim(folder: Path | None) -> Iterator[None]:
    """Hold ``folder``'s lock for the run: a second run into it stops at once."""
    if folder is None:
        yield
        return
    folder.mkdir(parents=True, exist_ok=True)
    with (folder / ".mrtm.lock").open("a+") as f:
        try:
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            raise ConfigError(
                f"{folder}: another mrtm run is writing there now; wait for it or give "
                "another --out"
            ) from None
        try:
            yield
        finally:
            fcntl.flock(f, fcntl.LOCK_UN)


def run_experiments(
    experiments: Iterable[int],
    trials: int = PAPER_TRIALS,
    iterations: int = PAPER_ITERATIONS,
    profile: str = "authors",
    seed: int = 101,
    jobs: int = 1,
    out: Path | None = None,
    progress: Callable[[int, int], None] | None = None,
    rule: Profile | None = None,
    say: Callable[[str], None] | None = None,
) -> list[TrialResult]:
    """Run (or resume) the experiments; trial ``k`` of every experiment uses seed ``seed + k``.

    ``rule``: a user's rule to run under the label ``profile`` (results are resumed by
    that label).  ``out`` is claimed for the run (a second run into it is refused), its
    ``trials.jsonl`` repaired of torn lines and appended to as trials finish; ``say``
    hears what was resumed.  Returns every trial's result, finished and resumed alike,
    in (experiment, trial) order.
    """
    if trials < 1:
        raise ConfigError(f"trials must be at least 1, got {trials}")
    if jobs < 1:
        raise ConfigError(f"jobs must be at least 1, got {jobs}")
    experiments = list(experiments)
    SimConfig(profile=profile, rule=rule, iterations=iterations, seed=seed)  # validates early
    _RULES.clear()
    if rule is not None:
        _RULES[profile] = rule
    total = len(experiments) * trials

    def tasks() -> Iterator[tuple[int, int, int, str, int]]:  # lazily: trials may be many
        for e in experiments:
            for k in range(trials):
                yield (e, k, seed + k, profile, iterations)

    log = out / "trials.jsonl" if out is not None else None
    with _claim(out):
        dropped = _repair(log) if log is not None else 0
        done = load_done(log) if log is not None else {}
        results = {t: done[t] for t in tasks() if t in done}
        if say is not None and (results or dropped):
            msg = f"resumed {len(results)} of {total} trials from {log}"
            say(msg + (f" ({dropped} torn line(s) dropped)" if dropped else ""))
        if progress is not None:
            progress(len(results), total)
        todo = (t for t in tasks() if t not in results)
        for r in _execute(todo, jobs, experiments):
            results[r.key()] = r
            if log is not None:
                with log.open("a") as f:
                    f.write(json.dumps(asdict(r)) + "\n")
            if progress is not None:
                progress(len(results), total)
    return [results[t] for t in tasks()]


def _quiet_worker() -> None:
    # Ctrl-C goes to the whole process group: the parent alone handles it
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _execute(
    todo: Iterator[tuple[int, int, int, str, int]], jobs: int, experiments: list[int]
) -> Iterator[TrialResult]:
    first = next(todo, None)
    if first is None:
        return
    rest = itertools.chain([first], todo)
    if jobs == 1:
        yield from map(_run_one, rest)
        return
    # fork shares the compiled kernels: compile (or load) each world's once, here
    for e in sorted({EXPERIMENTS[n].n_treasures: n for n in experiments}.values()):
        _run_one((e, 0, 0, first[3], 1))
    yield from fork_map(_run_one, rest, jobs)


def fork_map(fn: Callable[[Any], Any], tasks: Iterable[Any], jobs: int) -> Iterator[Any]:
    """``fn`` over ``tasks`` in ``jobs`` forked workers (which share the compiled
    kernels), results in the order they finish; a worker's exception is raised here.

    Ctrl-C, or the consumer leaving early, stops the workers at once (they are
    killed; nothing they had not sent back is kept).  No ``multiprocessing.Pool``:
    its ``terminate`` joins a feeder thread that can be blocked forever on a full
    pipe once the workers are gone, and a Ctrl-C then hung the command after it had
    said it stopped.  Here the workers take task numbers from a shared counter (the
    tasks themselves reach them through the fork, never pickled) and each sends its
    results through a pipe of its own, which the parent only reads.
    """
    todo = list(tasks)
    if not todo:
        return
    ctx = multiprocessing.get_context("fork")
    counter = ctx.Value("q", 0)  # the next task number (its own lock)
    # a pipe per worker, its write end closed here: a worker that dies, even halfway
    # through a result, is an end of file on its own pipe, never a wait on the others
    pipes = [ctx.Pipe(duplex=False) for _ in range(max(1, min(jobs, len(todo))))]
    workers = [
        ctx.Process(target=_fork_worker, args=(fn, todo, counter, w), daemon=True) for _, w in pipes
    ]
    try:
        for w in workers:
            w.start()
        for _, end in pipes:
            end.close()
        live = {r: w for (r, _), w in zip(pipes, workers, strict=True)}
        got = 0
        while got < len(todo):
            if not live:
                codes = sorted({w.exitcode for w in workers if w.exitcode})
                raise RuntimeError(
                    "a worker process ended without sending its result"
                    + (f" (exit code {codes[0]})" if codes else "")
                )
            for r in multiprocessing.connection.wait(list(live)):
                try:
                    ok, value = r.recv()
                except (EOFError, OSError):  # that worker is gone
                    live.pop(r).join(1)
                    continue
                except Exception as exc:  # noqa: BLE001 (an exception that does not unpickle)
                    raise RuntimeError(
                        f"a worker's result could not be read back: {exc!r}"
                    ) from None
                if not ok:
                    raise value
                got += 1
                yield value
    finally:
        for w in workers:
            if w.pid is not None:
                w.kill()
        for w in workers:
            if w.pid is not None:
                w.join()
        for r, end in pipes:
            r.close()
            end.close()


def _fork_worker(fn: Callable[[Any], Any], todo: list[Any], counter: Any, writer: Any) -> None:
    _quiet_worker()
    while True:
        with counter.get_lock():
            k = counter.value
            counter.value = k + 1
        if k >= len(todo):
            return
        try:
            out: tuple[bool, Any] = (True, fn(todo[k]))
        except BaseException as exc:  # noqa: BLE001 (raised again in the parent)
            if not isinstance(exc, Exception):  # exit() in a task must not end the parent
                exc = RuntimeError(f"a task raised {type(exc).__name__}: {exc}")
            out = (False, exc)
        try:
            writer.send(out)  # pickled first: a failure writes nothing
        except Exception as exc:  # noqa: BLE001 (a result that does not pickle)
            writer.send((False, RuntimeError(f"{type(exc).__name__}: {exc}")))


@dataclass(frozen=True)
class Cell:
    experiment: int
    metric: str
    n: int
    mean: float
    std: float
    paper_mean: float
    paper_std: float
    z: float


def summarize(results: Iterable[TrialResult]) -> list[Cell]:
    """Mean and population std per cell (as the paper's Table 2), and the difference
    from the paper's mean in standard errors of the difference (n=20 on the paper's side)."""
    by: dict[tuple[int, str], list[float]] = {}
    for r in results:
        for m in METRICS:
            by.setdefault((r.experiment, m), []).append(r.metrics[m])
    cells = []
    for (e, m), values in sorted(by.items(), key=lambda kv: (kv[0][0], METRICS.index(kv[0][1]))):
        n = len(values)
        mean = sum(values) / n
        std = math.sqrt(sum((v - mean) ** 2 for v in values) / n)
        pm, ps = paper_cell(e, m)
        se = math.sqrt(std**2 / n + ps**2 / PAPER_TRIALS)
        z = (mean - pm) / se if se > 0 else (0.0 if mean == pm else math.inf)
        cells.append(Cell(e, m, n, mean, std, pm, ps, z))
    return cells
