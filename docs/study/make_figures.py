"""The figures of docs/study.md, from the two sweep tables beside this file.

    python docs/study/make_figures.py      # writes docs/img/study_*.png

The tables were made by the `mrtm sweep` commands in docs/study.md.  The effect of
expiration is a paired difference: trial k of every cell runs with seed 101 + k, so
the same seed with and without expiration starts from the same world.
"""

from __future__ import annotations

import math
from collections import defaultdict
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pyarrow.parquet as pq  # noqa: E402

HERE = Path(__file__).resolve().parent
OUT = HERE.parent / "img"
EXPIRATIONS = (10, 50, 100, 300, None)
PROFILES = ("sound", "authors")
LABEL = {"treasure": "treasures completed", "double": "double-pick robot-iterations",
         "wait": "wait-for-recharge time", "dead": "robots dead at the end"}  # fmt: skip
# the Okabe-Ito palette, safe for colour-blind readers; markers differ as well
COLORS = ("#0072B2", "#D55E00", "#009E73", "#CC79A7")
MARKERS = ("o", "s", "^", "D")


def rows(name: str) -> list[dict]:  # type: ignore[type-arg]
    return pq.read_table(HERE / f"{name}.parquet").to_pylist()


def show(e: int | None) -> str:
    return "off" if e is None else str(e)


def half_width(values: list[float]) -> float:
    """The 95% half-width of the mean (Student t, n - 1 degrees of freedom)."""
    from statistics import stdev

    t95 = {19: 2.093}.get(len(values) - 1, 1.96)
    return t95 * stdev(values) / math.sqrt(len(values)) if len(values) > 1 else math.nan


def heatmaps(table: list[dict], metric: str, axis: str, levels: tuple, path: Path) -> None:  # type: ignore[type-arg]
    """Mean ``metric`` against expiration x ``axis``: one panel per profile and robot count."""
    by = defaultdict(list)
    for r in table:
        by[(r["profile"], r["n_robots"], r[axis], r["expiration"])].append(r[metric])
    robots = sorted({r["n_robots"] for r in table})
    fig, grid = plt.subplots(
        len(PROFILES), len(robots), figsize=(4.6 * len(robots), 6.8), layout="constrained"
    )
    for pi, prof in enumerate(PROFILES):
        for ri, n in enumerate(robots):
            ax = grid[pi, ri]
            # one colour scale per robot count: the profiles are compared at a glance
            col = [by[(p, n, v, e)] for p in PROFILES for v in levels for e in EXPIRATIONS]
            lo, hi = min(np.mean(c) for c in col), max(np.mean(c) for c in col)
            m = np.array([[np.mean(by[(prof, n, v, e)]) for e in EXPIRATIONS] for v in levels])
            im = ax.imshow(m, cmap="viridis", vmin=lo, vmax=hi, aspect="auto", origin="lower")
            for y in range(len(levels)):
                for x in range(len(EXPIRATIONS)):
                    frac = (m[y, x] - lo) / (hi - lo or 1)
                    ax.text(x, y, f"{m[y, x]:.{0 if hi - lo > 20 else 1}f}", ha="center", va="center", fontsize=8,
                            color="black" if frac > 0.55 else "white")  # fmt: skip
            ax.set_xticks(range(len(EXPIRATIONS)), [show(e) for e in EXPIRATIONS])
            ax.set_yticks(range(len(levels)), [str(v) for v in levels])
            ax.set_xlabel("expiration threshold (iterations)")
            ax.set_ylabel(axis.replace("_", " ").replace("initial energy", "initial energy"))
            ax.set_title(f"{prof}, {n} robots", fontsize=10)
            if pi == 0:
                fig.colorbar(im, ax=grid[:, ri], shrink=0.8).set_label(LABEL[metric])
    fig.suptitle(f"Mean {LABEL[metric]}, 20 trials per cell, 10,000 iterations", fontsize=12)
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)


def effect(table: list[dict], axis: str, levels: tuple, metric: str, path: Path) -> None:  # type: ignore[type-arg]
    """``metric`` with expiration minus without, paired by seed, with a 95% band:
    above 0, expiration helps (for treasures) or adds (for double picks)."""
    by = {}
    for r in table:
        by[(r["profile"], r["n_robots"], r[axis], r["expiration"], r["seed"])] = r[metric]
    robots = sorted({r["n_robots"] for r in table})
    seeds = sorted({r["seed"] for r in table})
    fig, grid = plt.subplots(1, len(robots), figsize=(4.6 * len(robots), 3.8), sharey=True)
    xs = list(range(len(EXPIRATIONS) - 1))
    for ri, n in enumerate(robots):
        ax = grid[ri]
        ax.axhline(0, color="0.4", lw=0.8)
        for vi, v in enumerate(levels):
            for pi, prof in enumerate(PROFILES):
                means, halves = [], []
                for e in EXPIRATIONS[:-1]:
                    d = [by[(prof, n, v, e, s)] - by[(prof, n, v, None, s)] for s in seeds]
                    means.append(float(np.mean(d)))
                    halves.append(half_width(d))
                mu, h = np.array(means), np.array(halves)
                x = np.array(xs) + (pi - 0.5) * 0.12
                ax.plot(x, mu, color=COLORS[vi], marker=MARKERS[vi],
                        ls="-" if prof == "sound" else "--",
                        label=f"{axis.replace('_', ' ')} {v}, {prof}")  # fmt: skip
                ax.fill_between(x, mu - h, mu + h, color=COLORS[vi], alpha=0.12, lw=0)
        ax.set_xticks(xs, [show(e) for e in EXPIRATIONS[:-1]])
        ax.set_xlabel("expiration threshold (iterations)")
        ax.set_title(f"{n} robots", fontsize=10)
        ax.grid(alpha=0.3)
    grid[0].set_ylabel(f"{LABEL[metric]}:\nwith expiration - without")
    grid[-1].legend(fontsize=7, loc="best")
    fig.suptitle(
        f"Effect of expiration on {LABEL[metric]} (paired by seed, mean and 95% band; "
        "solid: sound, dashed: authors)",
        fontsize=11,
    )
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)


def main() -> None:
    OUT.mkdir(exist_ok=True)
    density, deaths = rows("density"), rows("deaths")
    ranges, energies = (0.25, 0.5, 1.0), (10.0, 20.0, 30.0)
    for metric in ("treasure", "double", "wait"):
        heatmaps(density, metric, "sensing_range", ranges, OUT / f"study_density_{metric}.png")
    for metric in ("treasure", "double"):
        effect(density, "sensing_range", ranges, metric, OUT / f"study_effect_{metric}.png")
    effect(deaths, "initial_energy", energies, "treasure", OUT / "study_deaths_effect.png")
    heatmaps(deaths, "dead", "initial_energy", energies, OUT / "study_deaths_dead.png")
    heatmaps(deaths, "treasure", "initial_energy", energies, OUT / "study_deaths_treasure.png")
    for p in sorted(OUT.glob("study_*.png")):
        print(f"wrote {p.relative_to(HERE.parent.parent)}")


if __name__ == "__main__":
    main()
