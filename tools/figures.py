"""Every figure of the tutorial (``docs/tutorial/figures/``), made from real runs.

``python -m mrtm.tools.figures [OUT_DIR] [--only NAME ...]`` regenerates them
(default ``docs/tutorial/figures``).  Each figure is a function registered in
:data:`FIGURES` under its file name; ``tests/test_tutorial.py`` checks that every
image the tutorial shows is one of them, and regenerates them all.

The data come from the toolkit itself: model runs (:mod:`mrtm.model`), z3 queries
and property checks (:mod:`mrtm.properties`), trace replays (:mod:`mrtm.traces`),
simulator runs (:mod:`mrtm.reference_impl`) and the verdict manifest.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from collections.abc import Callable, Sequence
from functools import cache
from pathlib import Path
from typing import Any

from mrtm.model import MrtmError

FigureFn = Callable[[Path], None]

#: File name -> function drawing it to the given path.
FIGURES: dict[str, FigureFn] = {}
#: The figures that take more than a few seconds (long simulator runs).
SLOW: set[str] = set()


def figure(name: str, slow: bool = False) -> Callable[[FigureFn], FigureFn]:
    def register(fn: FigureFn) -> FigureFn:
        FIGURES[name] = fn
        if slow:
            SLOW.add(name)
        return fn

    return register


def _plt() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


# ------------------------------------------------------------- chapter 1


class StandStill:
    """An environment where nobody moves or arrives (an :class:`mrtm.model.Environment`)."""

    def arrives(self, state: Any, i: int) -> bool:
        return False

    def travelled(self, i: int) -> float:
        return 0.0

    def target_distance(self, i: int, place: int) -> float:
        return 0.0 if place < 0 else 1.0


def staleness(n: int, links: Sequence[tuple[int, int]], iterations: int = 8) -> list[list[int]]:
    """``age[h][k]``: how old robot h's copy of robot k's receipt is (in iterations) after
    ``iterations`` iterations of the ``sound`` protocol on a fixed link graph."""
    from mrtm.model import Model, Params, get_profile, iteration_steps

    model = Model(Params(n_robots=n, n_treasures=2), get_profile("sound"))
    s = model.init_state()
    env = StandStill()
    for _ in range(iterations):
        *_, (_tick, s) = iteration_steps(model, s, env, links)
    return [[s.clock - s.robots[h].schedule[k].timestamp for k in range(n)] for h in range(n)]


@figure("gossip.png")
def gossip(path: Path) -> None:
    plt = _plt()
    n = 5
    graphs = {
        "line 0-1-2-3-4": [(k, k + 1) for k in range(n - 1)],
        "ring 0-1-2-3-4-0": [(k, k + 1) for k in range(n - 1)] + [(0, n - 1)],
        "star around robot 2": [(min(2, k), max(2, k)) for k in range(n) if k != 2],
    }
    ages = {title: staleness(n, links) for title, links in graphs.items()}
    fig, axes = plt.subplots(1, 3, figsize=(13, 4.4))
    cmap = plt.get_cmap("viridis_r")  # perceptually uniform, readable with colour-blindness
    for ax, (title, age) in zip(axes, ages.items(), strict=True):
        im = ax.imshow(age, cmap=cmap, vmin=1, vmax=n)
        for h in range(n):
            for k in range(n):
                cell = cmap(im.norm(age[h][k]))
                ax.text(k, h, str(age[h][k]), ha="center", va="center", fontsize=11,
                        color=text_color(cell))  # fmt: skip
        ax.set_xticks(range(n))
        ax.set_yticks(range(n))
        ax.set_xlabel("about robot k (its receipt)")
        ax.set_ylabel("held by robot h")
        ax.set_title(title, fontsize=11)
    # ages are whole iterations: one tick per age, no fractions
    bar = fig.colorbar(im, ax=axes, shrink=0.8, ticks=range(1, n + 1))
    bar.set_label("age of the news (iterations)")
    fig.suptitle("How old is what h knows about k?  sound profile, links fixed, after 8 iterations")
    fig.savefig(path, dpi=100, bbox_inches="tight")
    plt.close(fig)


def text_color(rgba: Sequence[float]) -> str:
    """Black on a light background, white on a dark one, by the background's relative
    luminance (WCAG 2: the threshold where both give the same contrast ratio)."""

    def linear(c: float) -> float:
        return c / 12.92 if c <= 0.04045 else ((c + 0.055) / 1.055) ** 2.4

    r, g, b = (linear(c) for c in rgba[:3])
    return "black" if 0.2126 * r + 0.7152 * g + 0.0722 * b > 0.179 else "white"


# ------------------------------------------------------------- chapter 2


def _table(
    ax: Any, rows: list[list[str]], cols: list[str], labels: list[str], bad: set[int]
) -> None:
    ax.axis("off")
    t = ax.table(cellText=rows, colLabels=cols, rowLabels=labels, loc="center", cellLoc="center")
    t.auto_set_font_size(False)
    t.set_fontsize(10)
    t.scale(1, 1.6)
    for (r, c), cell in t.get_celld().items():
        if r >= 1 and c >= 0 and c in bad and labels[r - 1].startswith("combine"):
            cell.set_facecolor("#f4c7c3")


@figure("commutativity.png")
def commutativity(path: Path) -> None:
    from mrtm.model import PY, get_profile
    from mrtm.properties import z3checks

    plt = _plt()
    fig, axes = plt.subplots(2, 1, figsize=(10, 5.6))
    for ax, name in zip(axes, ("authors", "cbaa"), strict=True):
        merge = get_profile(name).merge
        res = z3checks.algebra(merge, "merge_commutative", 2)
        assert res.status == "counterexample", res.status
        a, b = res.operands
        ab, ba = merge.combine(PY, a, b, res.now), merge.combine(PY, b, a, res.now)
        n = len(a)
        rows = [[s[k].short() for k in range(n)] for s in (a, b, ab, ba)]
        bad = {k for k in range(n) if ab[k] != ba[k]}
        labels = ["a", "b", "combine(a, b)", "combine(b, a)"]
        _table(ax, rows, [f"receipt of robot {k}" for k in range(n)], labels, bad)
        ax.set_title(
            f"{name}: z3's counterexample to merge_commutative (n = {n}, now = {res.now})",
            fontsize=11,
        )
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


# ------------------------------------------------------------- chapter 3


@cache
def deadlock_trace() -> Any:
    """Chapter 3's trace: Hypothesis (derandomized ``ci`` settings) finds the deadlock
    of the ``printed`` profile with 2 robots, 1 treasure, threshold 2; written as a
    trace file and loaded back."""
    from mrtm.model import Model, Params, get_profile, state_digest
    from mrtm.properties.check import Counterexample
    from mrtm.properties.hyp import search
    from mrtm.traces.format import load_trace, write_trace

    printed = get_profile("printed")
    params = Params(n_robots=2, n_treasures=1, n_chargers=1, expiration=2)
    found = search(printed, params, ["no_permanent_deadlock"], "ci", monitor_args={"threshold": 2})
    hit = found.found["no_permanent_deadlock"]
    model = Model(params, printed)
    states = [hit.initial]
    for action in hit.actions[: hit.step + 1]:
        states.append(model.step(states[-1], action))
    ce = Counterexample(
        "no_permanent_deadlock",
        "printed",
        params,
        hit.initial,
        list(hit.actions[: hit.step + 1]),
        hit.step,
        [state_digest(s) for s in states[1:]],
        "Hypothesis ci, shrunk",
        threshold=2,
    )
    with tempfile.TemporaryDirectory() as tmp:
        return load_trace(write_trace(Path(tmp) / "deadlock.json", ce))


@figure("deadlock.png", slow=True)
def deadlock(path: Path) -> None:
    from mrtm.traces.pictures import render_png
    from mrtm.traces.replay import replay

    render_png(replay(deadlock_trace()), path)


@figure("deadlock-sound.png", slow=True)
def deadlock_sound(path: Path) -> None:
    from mrtm.traces.pictures import render_png
    from mrtm.traces.replay import replay

    render_png(replay(deadlock_trace(), profile="sound"), path)


# ------------------------------------------------------------- chapter 4


def _trials(experiments: Sequence[int], trials: int, iterations: int = 10_000) -> list[Any]:
    from mrtm.reference_impl.experiments import run_experiments

    return run_experiments(experiments, trials=trials, iterations=iterations)


@figure("table2.png", slow=True)
def table2(path: Path) -> None:
    from mrtm.reference_impl.experiments import summarize
    from mrtm.reference_impl.report import plot

    results = _trials(range(1, 7), 20)
    plot(summarize(results), results, path, "mrtm (authors, 20 trials) vs the paper's Table 2")


@figure("expiration.png", slow=True)
def expiration(path: Path) -> None:
    from mrtm.reference_impl.experiments import METRIC_LABELS

    plt = _plt()
    results = _trials([1, 2, 3, 4], 20)
    by = {(r.experiment, r.trial): r.metrics for r in results}
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.6))
    for ax, metric in zip(axes, ("treasure", "dist"), strict=True):
        for on, off, color, label in (
            (1, 3, "tab:blue", "range 0.5"),
            (2, 4, "tab:orange", "range 5"),
        ):
            xs = [by[(on, k)][metric] for k in range(20)]
            ys = [by[(off, k)][metric] for k in range(20)]
            same = sum(x == y for x, y in zip(xs, ys, strict=True))
            ax.scatter(xs, ys, s=22, color=color, alpha=0.7,
                       label=f"{label} (exp {on} vs {off}): identical on {same}/20 seeds")  # fmt: skip
        lims = ax.get_xlim()
        ax.plot(lims, lims, color="gray", lw=0.8, ls="--")
        ax.set_xlabel(f"expiration on: {METRIC_LABELS[metric]}")
        ax.set_ylabel(f"expiration off: {METRIC_LABELS[metric]}")
        ax.legend(fontsize=8, loc="upper left")
        ax.grid(alpha=0.3)
    fig.suptitle(
        "Same seed, expiration on vs off (authors profile, 10,000 iterations, seeds 101..120)"
    )
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


# ------------------------------------------------------------- chapter 5


@figure("verdicts.png")
def verdicts(path: Path) -> None:
    from mrtm.properties import load_manifest, property_names

    plt = _plt()
    manifest = load_manifest()
    keys = ["sound", "lease", "cbaa", "lww", "authors", "authors_noexp", "printed"]
    keys += [k for k in sorted(manifest) if k not in keys]
    names = property_names()
    code = {"holds": 0, "vacuous": 1, "unknown": 2, "violated": 3}
    colors = ["#9ad19a", "#f6e3a1", "#cfcfcf", "#e58b8b"]
    from matplotlib.colors import ListedColormap

    grid = [[code[manifest[k][p]] for p in names] for k in keys]
    fig, ax = plt.subplots(figsize=(12, 0.45 * len(keys) + 2.2))
    ax.imshow(grid, cmap=ListedColormap(colors), vmin=0, vmax=3, aspect="auto")
    for r, k in enumerate(keys):
        for c, p in enumerate(names):
            ax.text(c, r, manifest[k][p], ha="center", va="center", fontsize=7)
    ax.set_xticks(range(len(names)), names, rotation=45, ha="right", fontsize=8)
    ax.set_yticks(range(len(keys)), keys, fontsize=9)
    ax.set_title("mrtm check verdicts of every built-in profile (properties/manifest.json)")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


# ------------------------------------------------------------------ running


def make_figures(out_dir: str | Path, names: Sequence[str] | None = None) -> list[Path]:
    """Draw the figures ``names`` (default: all) into ``out_dir``; returns their paths."""
    from mrtm.model import UnknownNameError

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for name in names if names is not None else sorted(FIGURES):
        if name not in FIGURES:
            raise UnknownNameError("figure", name, FIGURES)
        FIGURES[name](out / name)
        written.append(out / name)
    return written


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m mrtm.tools.figures", description=__doc__)
    ap.add_argument("out", nargs="?", default="docs/tutorial/figures")
    ap.add_argument(
        "--only", nargs="+", metavar="NAME", help=f"some of: {', '.join(sorted(FIGURES))}"
    )
    args = ap.parse_args(argv)
    try:
        for path in make_figures(args.out, args.only):
            print(f"wrote {path}")
    except MrtmError as exc:
        print(f"{ap.prog}: error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
