"""Table 2, side by side with the paper: text, CSV, JSON and a PNG figure."""

from __future__ import annotations

import csv
from collections.abc import Sequence
from dataclasses import asdict
from pathlib import Path
from typing import Any

from .experiments import EXPERIMENTS, METRIC_LABELS, Cell, TrialResult, authors_trials
from .sim import METRICS

#: Cells further than this many standard errors from the paper's mean are flagged.
Z_LIMIT = 3.0
#: The unit of each counter on the y axis of :func:`plot`.  The times count, over the
#: five robots, the iterations a robot stayed in that task (one per robot and iteration).
UNITS = {
    "dist": "metres, all robots",
    "goto": "robot-iterations",
    "wait": "robot-iterations",
    "recharging": "robot-iterations",
    "treasure": "treasures, all robots",
}
#: Ours and the paper's, from the Okabe-Ito palette (distinct with colour-blindness);
#: the markers differ as well (circle, square).
OURS, PAPER = "#0072B2", "#D55E00"


def report_dict(
    cells: Sequence[Cell], results: Sequence[TrialResult], meta: dict[str, Any]
) -> dict[str, Any]:
    """The reproduction as data: per experiment and metric mean, std, paper values, z."""
    out: dict[str, Any] = {**meta, "z_limit": Z_LIMIT, "experiments": {}}
    for c in cells:
        exp = out["experiments"].setdefault(
            str(c.experiment), {"settings": EXPERIMENTS[c.experiment].describe(), "metrics": {}}
        )
        trials = [r.metrics[c.metric] for r in results if r.experiment == c.experiment]
        exp["metrics"][c.metric] = {
            **{k: v for k, v in asdict(c).items() if k not in ("experiment", "metric")},
            "within_z_limit": abs(c.z) <= Z_LIMIT,
            "trials": trials,
            "authors_trials": authors_trials(c.experiment, c.metric),
        }
    out["identical_experiments"] = identical_pairs(results)
    return out


def identical_pairs(results: Sequence[TrialResult]) -> list[list[int]]:
    """Pairs of experiments whose every trial gave exactly the same metrics."""
    by: dict[int, list[dict[str, float]]] = {}
    for r in sorted(results, key=lambda r: (r.experiment, r.trial)):
        by.setdefault(r.experiment, []).append(r.metrics)
    nums = sorted(by)
    return [[a, b] for i, a in enumerate(nums) for b in nums[i + 1 :] if by[a] == by[b]]


def format_table(cells: Sequence[Cell], results: Sequence[TrialResult]) -> str:
    lines = []
    for e in sorted({c.experiment for c in cells}):
        rows = [c for c in cells if c.experiment == e]
        lines.append(f"Experiment {e} ({EXPERIMENTS[e].describe()}), {rows[0].n} trials")
        lines.append(f"  {'metric':<24}{'mean':>10}{'std':>9}{'paper':>11}{'std':>9}{'z':>8}")
        for c in rows:
            flag = "" if abs(c.z) <= Z_LIMIT else "  <-- beyond 3 SE"
            lines.append(
                f"  {METRIC_LABELS[c.metric]:<24}{c.mean:>10.2f}{c.std:>9.2f}"
                f"{c.paper_mean:>11.2f}{c.paper_std:>9.2f}{c.z:>8.2f}{flag}"
            )
        lines.append("")
    outside = [c for c in cells if abs(c.z) > Z_LIMIT]
    lines.append(
        f"{len(cells) - len(outside)} of {len(cells)} cells within {Z_LIMIT:g} standard errors "
        "of the paper's mean (z: difference / SE of the difference, n=20 on the paper's side)."
    )
    for a, b in identical_pairs(results):
        lines.append(
            f"Experiments {a} and {b} gave identical metrics in every trial: at this range every "
            "pair is linked at every iteration, every receipt is refreshed each iteration, so "
            "expiration never fires and switching it off changes nothing."
        )
    return "\n".join(lines)


def write_csv(cells: Sequence[Cell], path: Path) -> None:
    with path.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["experiment", "metric", "n", "mean", "std", "paper_mean", "paper_std", "z"])
        for c in cells:
            w.writerow([c.experiment, c.metric, c.n, c.mean, c.std, c.paper_mean, c.paper_std, c.z])


def plot(cells: Sequence[Cell], results: Sequence[TrialResult], path: Path, title: str) -> None:
    """One panel per metric: our mean ± std and the paper's, with every trial as a dot."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    exps = sorted({c.experiment for c in cells})
    fig, grid = plt.subplots(2, 3, figsize=(13, 8))
    axes = list(grid.flat)
    for ax, m in zip(axes, METRICS, strict=False):
        cs = {c.experiment: c for c in cells if c.metric == m}
        for k, e in enumerate(exps):
            c = cs[e]
            ax.errorbar(
                k - 0.15,
                c.mean,
                yerr=c.std,
                fmt="o",
                color=OURS,
                capsize=4,
                label="mrtm (mean ± std)" if k == 0 else None,
            )
            ax.errorbar(
                k + 0.15,
                c.paper_mean,
                yerr=c.paper_std,
                fmt="s",
                color=PAPER,
                capsize=4,
                label="paper Table 2" if k == 0 else None,
            )
            ours = [r.metrics[m] for r in results if r.experiment == e]
            ax.scatter(
                [k - 0.3] * len(ours),
                ours,
                s=6,
                color=OURS,
                alpha=0.4,
                label="mrtm trials" if k == 0 else None,
            )
            theirs = authors_trials(e, m)
            if theirs:
                ax.scatter(
                    [k + 0.3] * len(theirs),
                    theirs,
                    s=6,
                    color=PAPER,
                    alpha=0.4,
                    label="authors' trials" if k == 0 else None,
                )
            if abs(c.z) > Z_LIMIT:
                ax.annotate(
                    f"z={c.z:.1f}",
                    (k, c.mean),
                    textcoords="offset points",
                    xytext=(0, 12),
                    ha="center",
                    fontsize=8,
                    color="darkred",
                )
        ax.set_xticks(range(len(exps)), [f"exp {e}" for e in exps])
        ax.set_xlabel("experiment (Table 2 row, see the key)")
        ax.set_ylabel(UNITS[m])
        ax.set_title(METRIC_LABELS[m])
        ax.grid(alpha=0.3)
    handles, labels = axes[0].get_legend_handles_labels()
    axes[-1].axis("off")
    axes[-1].legend(handles, labels, loc="upper center", fontsize=10, title="error bars: ± 1 std")
    key = "\n".join(f"exp {e}: {EXPERIMENTS[e].describe()}" for e in exps)
    axes[-1].text(0.5, 0.0, key, transform=axes[-1].transAxes, ha="center", va="bottom",
                  fontsize=10)  # fmt: skip
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
