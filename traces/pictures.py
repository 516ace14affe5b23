"""Pictures of a replay: PNG and animated GIF.

Panels, data first (:func:`timeline` is the data every picture is drawn from):

- each robot's own task over time (one coloured band per robot);
- the links over time (one row per pair: dark while the link is up);
- schedule disagreement over time (one row per ordered pair "R about S": red
  while R's schedule says something about S that S's own receipt does not);
- in the simulator world, the arena: paths, the robots and links at the moment
  of the violation, treasures, chargers, collection point.

The moment of the violation is a red vertical line across every panel (and the
arena shows that moment).  A model-world picture has small steps on its x axis
(iterations marked above); a simulator picture has iterations.
"""

from __future__ import annotations

from collections.abc import Sequence
from itertools import combinations, permutations
from pathlib import Path
from typing import Any

import numpy as np

from mrtm.model import State, TaskType
from mrtm.model.receipt import CHARGER_BASE

from .format import describe_action
from .physical import SimReplay
from .replay import Replay
from .text import differs, task_code

#: From the Okabe-Ito palette, distinct under colour-vision deficiencies; black
#: task codes read on each.
TASK_COLORS = {
    TaskType.IDLE: "#cfcfcf",
    TaskType.GO_TO_PICK: "#F0E442",
    TaskType.GO_TO_COLLECTION: "#E69F00",
    TaskType.GO_TO_RECHARGE: "#56B4E9",
    TaskType.RECHARGING: "#009E73",
    TaskType.WAIT_FOR_RECHARGING: "#CC79A7",
    TaskType.DEAD: "#252525",
}
TASK_NAMES = {
    TaskType.IDLE: "idle",
    TaskType.GO_TO_PICK: "going to pick",
    TaskType.GO_TO_COLLECTION: "carrying to collection",
    TaskType.GO_TO_RECHARGE: "going to charger",
    TaskType.RECHARGING: "recharging",
    TaskType.WAIT_FOR_RECHARGING: "waiting for charger",
    TaskType.DEAD: "dead",
}
VIOLATION = "#d62728"


# ------------------------------------------------------------------------ data


def timeline(rep: Replay) -> dict[str, Any]:
    """What the pictures show, as arrays.

    ``states`` are the sampled states (model world: every state; simulator: the
    end of every iteration); ``x`` their positions; ``tasks[k][i]`` robot i's own
    task; ``links[k][p]`` pair p up; ``wrong[k][q]`` ordered pair q disagreeing;
    ``violation_x`` the first state that violates (None: never).
    """
    if isinstance(rep, SimReplay):
        states: Sequence[State] = rep.tick_states
        unit = "iteration"
        vx = None if rep.violated_iteration is None else rep.violated_iteration + 1
        ticks: list[int] = []
        labels = None
    else:
        states = rep.states
        unit = "step"
        vx = None if rep.violated_at is None else rep.violated_at + 1
        ticks = [k + 1 for k, a in enumerate(rep.actions) if type(a).__name__ == "Tick"]
        labels = ["(initial)"] + [describe_action(a) for a in rep.actions]
    n = len(states[0].robots)
    pairs = list(combinations(range(n), 2))
    ordered = list(permutations(range(n), 2))
    tasks = np.array([[int(s.own(i).task) for i in range(n)] for s in states], dtype=int)
    links = np.array([[p in s.links for p in pairs] for s in states], dtype=bool).reshape(
        len(states), len(pairs)
    )
    wrong = np.array(
        [[differs(s.robots[r].schedule[m], s.own(m)) for r, m in ordered] for s in states],
        dtype=bool,
    ).reshape(len(states), len(ordered))
    stamps = np.array(
        [[s.robots[r].schedule[m].timestamp for r, m in ordered] for s in states], dtype=int
    ).reshape(len(states), len(ordered))
    codes = [[task_code(s.own(i)) for i in range(n)] for s in states]
    return {
        "unit": unit,
        "x": np.arange(len(states)),
        "n": n,
        "pairs": pairs,
        "ordered": ordered,
        "tasks": tasks,
        "codes": codes,
        "links": links,
        "wrong": wrong,
        "stamps": stamps,
        "ticks": ticks,
        "labels": labels,
        "violation_x": vx,
        "silent": [[s.robots[i].silent for i in range(n)] for s in states],
    }


def _runs(values: Sequence[Any]) -> list[tuple[int, int, Any]]:
    """``(start, length, value)`` of the maximal constant runs."""
    out = []
    start = 0
    for k in range(1, len(values) + 1):
        if k == len(values) or values[k] != values[start]:
            out.append((start, k - start, values[start]))
            start = k
    return out


# --------------------------------------------------------------------- panels


def _plt() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _tasks_panel(ax: Any, tl: dict[str, Any], label_runs: bool = True) -> None:
    n = tl["n"]
    for i in range(n):
        row = n - 1 - i
        for start, length, task in _runs(list(tl["tasks"][:, i])):
            ax.broken_barh(
                [(start - 0.5, length)], (row - 0.4, 0.8),
                facecolors=TASK_COLORS[TaskType(task)], edgecolor="white", linewidth=0.5,
            )  # fmt: skip
            code = tl["codes"][start][i]
            if label_runs and length >= max(2, len(tl["x"]) / 40):
                ax.text(start - 0.5 + length / 2, row, code, ha="center", va="center", fontsize=7)
        sil = [k for k, s in enumerate(tl["silent"]) if s[i]]
        if sil:
            ax.plot([sil[0] - 0.5, len(tl["x"]) - 0.5], [row - 0.45] * 2, color="k", lw=2)
            ax.text(sil[0], row - 0.45, " silent", fontsize=7, va="top")
    ax.set_yticks(range(n))
    ax.set_yticklabels([f"robot {i}" for i in reversed(range(n))], fontsize=8)
    ax.set_ylim(-0.6, n - 0.4)
    ax.set_title("own task of each robot (its own receipt)", fontsize=9, loc="left")


def _bands(ax: Any, on: Any, labels: list[str], color: str, height: float, title: str) -> None:
    """One row per column of the boolean array ``on``: a band wherever it is True."""
    rows = len(labels)
    for q in range(rows):
        row = rows - 1 - q
        for start, length, up in _runs(list(on[:, q])):
            if up:
                ax.broken_barh(
                    [(start - 0.5, length)], (row - height / 2, height), facecolors=color
                )
        ax.plot([-0.5, on.shape[0] - 0.5], [row, row], color="0.85", lw=0.6, zorder=0)
    ax.set_yticks(range(rows))
    ax.set_yticklabels(list(reversed(labels)), fontsize=8)
    ax.set_ylim(-0.6, max(rows, 1) - 0.4)
    ax.set_title(title, fontsize=9, loc="left")


def _links_panel(ax: Any, tl: dict[str, Any]) -> None:
    labels = [f"link {a}-{b}" for a, b in tl["pairs"]]
    _bands(ax, tl["links"], labels, "#3b5b92", 0.6, "links (dark: up, blank: down)")


def _wrong_panel(ax: Any, tl: dict[str, Any]) -> None:
    labels = [f"{r} about {m}" for r, m in tl["ordered"]]
    title = "schedule disagreement (red: robot R's schedule is wrong about robot S)"
    _bands(ax, tl["wrong"], labels, "#e34a33", 0.7, title)


def _agreements_by_chance(tl: dict[str, Any]) -> list[tuple[int, int]]:
    """``(k, q)``: where a disagreement of pair q ends at sample k with no news.

    R's copy of S's receipt is the same record (same timestamp) before and after:
    S has come back to what the stale copy says (a robot picks the same treasure
    again), so the bar ends though R has learnt nothing.
    """
    out = []
    wrong, stamps = tl["wrong"], tl["stamps"]
    for q in range(wrong.shape[1]):
        for start, length, on in _runs(list(wrong[:, q])):
            end = start + length
            if on and end < len(wrong) and stamps[end][q] == stamps[end - 1][q]:
                out.append((end, q))
    return out


def _explain_ends(ax: Any, tl: dict[str, Any]) -> None:
    """Say on the disagreement panel why a bar ends without the robot learning anything."""
    rows = len(tl["ordered"])
    for j, (k, q) in enumerate(_agreements_by_chance(tl)):
        r, m = tl["ordered"][q]
        code = tl["codes"][k][m]
        left = k > len(tl["x"]) / 2
        ax.annotate(
            f"{tl['unit']} {k - 1}: robot {m} is {code} again, which robot {r}'s stale copy"
            f"\n(written at clock {tl['stamps'][k][q]}) says; the bar ends, no news came",
            xy=(k - 0.5, rows - 1 - q), xytext=(0.02 if left else 0.98, 0.95 - 0.3 * j),
            textcoords="axes fraction", ha="left" if left else "right", va="top", fontsize=8.5,
            bbox={"boxstyle": "round,pad=0.3", "fc": "white", "ec": "0.5", "alpha": 0.95},
            arrowprops={"arrowstyle": "-|>", "color": "0.25", "lw": 1}, zorder=7,
        )  # fmt: skip


def _mark(axes: Sequence[Any], tl: dict[str, Any], prop: str, top: Any) -> None:
    vx = tl["violation_x"]
    total = len(tl["x"])
    for ax in axes:
        # a Tick ends its iteration (the text table's "it"): the boundary follows its state
        for t in tl["ticks"]:
            ax.axvline(t + 0.5, color="0.6", lw=0.6, ls=":", zorder=0)
        if vx is not None:
            ax.axvspan(vx - 0.5, vx + 0.5, color=VIOLATION, alpha=0.12, zorder=0)
            ax.axvline(vx, color=VIOLATION, lw=2, zorder=5)
        ax.set_xlim(-0.5, total - 0.5)
    if tl["ticks"] and len(tl["ticks"]) < 40:
        top.set_title(top.get_title(loc="left"), fontsize=9, loc="left", pad=16)
        for k, (first, last) in enumerate(iteration_spans(tl["ticks"], total)):
            top.text((first + last) / 2, 1.02, f"iteration {k}", transform=top.get_xaxis_transform(),
                     ha="center", va="bottom", fontsize=7.5, color="0.35")  # fmt: skip
    if vx is not None:
        ha = "right" if vx > 0.8 * total else ("left" if vx < 0.2 * total else "center")
        wrong = [f"{r} about {m}" for q, (r, m) in enumerate(tl["ordered"]) if tl["wrong"][vx][q]]
        # why: the disagreements at that moment are what the property's monitor saw
        why = f" (beliefs wrong then: {', '.join(wrong)})" if wrong else ""
        top.annotate(
            f"{prop} violated{why}",
            xy=(vx, 1.0), xycoords=("data", "axes fraction"),
            xytext=(0, 24), textcoords="offset points", ha=ha, fontsize=9,
            color=VIOLATION, fontweight="bold",
            arrowprops={"arrowstyle": "-|>", "color": VIOLATION},
        )  # fmt: skip


def iteration_spans(ticks: Sequence[int], total: int) -> list[tuple[int, int]]:
    """``(first, last)`` sample of each iteration: iteration k ends with its Tick's state
    (sample ``ticks[k]``), as the text table numbers it; a last unfinished iteration
    runs to the end."""
    starts = [0, *(t + 1 for t in ticks)]
    ends = [*ticks, total - 1]
    return [(a, b) for a, b in zip(starts, ends, strict=True) if a <= b]


def _task_legend(fig: Any, tl: dict[str, Any], loc: str = "lower center", ncol: int = 7) -> None:
    from matplotlib.patches import Patch

    seen = sorted({int(t) for t in np.unique(tl["tasks"])} | {0, 1, 2})
    handles = [Patch(color=TASK_COLORS[TaskType(t)], label=TASK_NAMES[TaskType(t)]) for t in seen]
    handles.append(Patch(color=VIOLATION, label="moment of the violation"))
    fig.legend(handles=handles, loc=loc, ncol=min(ncol, len(handles)), fontsize=8, frameon=False)


def _title(rep: Replay) -> str:
    t = rep.trace
    src = f"{Path(t.source).name}: " if t is not None else ""
    ok = "reproduced" if rep.reproduced else "NOT reproduced"
    where = {"model": "replayed in the model", "sim": "replayed in the simulator"}[rep.world]
    return f"{src}{rep.property} under {rep.profile}, {where}: {ok}"


def _x_axis(ax: Any, tl: dict[str, Any]) -> None:
    labels = tl["labels"]
    if labels is not None and len(labels) <= 70:
        ax.set_xticks(tl["x"])
        ax.set_xticklabels(labels, rotation=90, fontsize=6.5)
        ax.set_xlabel("state after each small step (dotted: iteration boundaries)", fontsize=8)
    else:
        ax.set_xlabel(f"{tl['unit']}", fontsize=8)


def _sim_x_axis(ax: Any, rep: SimReplay, tl: dict[str, Any]) -> None:
    """Iterations numbered as the text table numbers them (sample k is the end of
    iteration k - 1), and why the run ends where it does."""
    from matplotlib.ticker import MaxNLocator

    last = len(tl["x"]) - 2  # the last iteration run
    its = [int(t) for t in MaxNLocator(integer=True).tick_values(0, last) if 0 <= t <= last]
    ax.set_xticks([t + 1 for t in its], [str(t) for t in its])
    ax.set_xlabel(f"end of iteration{_why_it_ends(rep)}", fontsize=9)


def _why_it_ends(rep: SimReplay) -> str:
    if rep.physical is None:
        return ""
    run, at = rep.physical["iterations_run"], rep.physical["violated_at_iteration"]
    if at is None or run >= rep.physical["config"]["iterations"]:
        return f" (the run has {run} iterations)"
    return (
        f" (the run stops {run - 1 - at} iterations after the violation, after iteration "
        f"{run - 1}; the picture ends with it)"
    )


# ------------------------------------------------------------------------- PNG


def render_png(rep: Replay, path: str | Path) -> Path:
    """A PNG of the replay (arena + timelines in the simulator world, timelines otherwise)."""
    plt = _plt()
    tl = timeline(rep)
    sim = isinstance(rep, SimReplay)
    n_pairs, n_ord = len(tl["pairs"]), len(tl["ordered"])
    heights = [tl["n"] + 0.8, max(n_pairs, 1) + 0.8, max(n_ord, 1) + 0.8]
    if sim:
        fig = plt.figure(figsize=(15, 7.2))
        grid = fig.add_gridspec(3, 2, width_ratios=[1.05, 1.35], height_ratios=heights,
                                left=0.05, right=0.98, top=0.84, bottom=0.14, wspace=0.14,
                                hspace=0.55)  # fmt: skip
        arena = fig.add_subplot(grid[:, 0])
        axes = [fig.add_subplot(grid[k, 1]) for k in range(3)]
        for ax in axes[1:]:
            ax.sharex(axes[0])
        assert isinstance(rep, SimReplay)
        _arena_panel(arena, rep, tl)
    else:
        width = min(18, max(9, 0.2 * len(tl["x"]) + 4))
        fig, axes = plt.subplots(3, 1, figsize=(width, 7.5), sharex=True,
                                 gridspec_kw={"height_ratios": heights})  # fmt: skip
        fig.subplots_adjust(left=0.1, right=0.98, top=0.86, bottom=0.27, hspace=0.45)
    _tasks_panel(axes[0], tl)
    _links_panel(axes[1], tl)
    _wrong_panel(axes[2], tl)
    _mark(axes, tl, rep.property, axes[0])
    _x_axis(axes[2], tl)
    if isinstance(rep, SimReplay):
        _sim_x_axis(axes[2], rep, tl)
    _explain_ends(axes[2], tl)
    for ax in axes[:2]:
        ax.tick_params(labelbottom=False)
    fig.suptitle(_title(rep), fontsize=11, fontweight="bold")
    fig.text(0.5, 0.935, _subtitle(rep), ha="center", fontsize=8.5, color="0.25")
    _task_legend(fig, tl, loc="lower center")
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


def _subtitle(rep: Replay) -> str:
    t = rep.trace
    if isinstance(rep, SimReplay) and rep.physical is not None:
        c = rep.physical["config"]
        at = rep.violated_iteration
        return (
            f"simulator: seed {c['seed']}, {c['n_robots']} robots, {c['n_treasures']} treasure(s), "
            f"expiration {c['expiration']}, the trace's links imposed (then the last held); "
            + (f"violated in iteration {at}" if at is not None else "not violated")
            + f" of {rep.physical['iterations_run']}"
        )
    p = t.params if t is not None else None
    extra = "; ".join(rep.notes[:1])
    base = (
        f"{p.n_robots} robots, {p.n_treasures} treasure(s), expiration {p.expiration}; "
        if p is not None
        else ""
    )
    where = (
        f"violated after step {rep.violated_at} (iteration {rep.iteration_of(rep.violated_at)})"
        if rep.violated_at is not None
        else "not violated"
    )
    return base + where + (f"; {extra}" if extra else "")


def _arena_panel(ax: Any, rep: SimReplay, tl: dict[str, Any], upto: int | None = None) -> None:
    from mrtm.reference_impl import render as rrender

    assert rep.run is not None and rep.run.poses is not None
    poses = rep.run.poses
    layout = arena_layout(rep)
    rrender.draw_arena(ax, layout)
    vx = tl["violation_x"]
    k = min(
        upto if upto is not None else (vx if vx is not None else len(poses) - 1), len(poses) - 1
    )
    n = poses.shape[2]
    for i in range(n):
        color = rrender.COLORS[i % len(rrender.COLORS)]
        ax.plot(poses[: k + 1, 0, i], poses[: k + 1, 1, i], color=color, lw=1.4,
                label=f"robot {i} path")  # fmt: skip
        if upto is None:
            ax.plot(poses[k:, 0, i], poses[k:, 1, i], color=color, lw=0.8, ls="--", alpha=0.45)
    state = rep.tick_states[min(k, len(rep.tick_states) - 1)]
    for a, b in state.links:
        ax.plot([poses[k, 0, a], poses[k, 0, b]], [poses[k, 1, a], poses[k, 1, b]], color="#3b5b92",
                lw=2, zorder=2)  # fmt: skip
    ax.plot([], [], color="#3b5b92", lw=2, label="link")
    placed: list[tuple[float, float, float, float]] = []
    for i in range(n):
        color = rrender.COLORS[i % len(rrender.COLORS)]
        x, y = float(poses[k, 0, i]), float(poses[k, 1, i])
        ax.scatter([x], [y], s=130, color=color, edgecolor="k", zorder=4)
        beliefs = ", ".join(
            f"r{m}: {task_code(state.robots[i].schedule[m])}"
            + (" (wrong)" if differs(state.robots[i].schedule[m], state.own(m)) else "")
            for m in range(n)
            if m != i
        )
        text = f"robot {i}: {TASK_NAMES[TaskType(state.own(i).task)]}\nbelieves {beliefs}"
        (lx, ly), ha = _label_spot(x, y, 0.03 * max(len(line) for line in text.split("\n")), placed)
        ax.annotate(
            text, (x, y), xytext=(lx, ly), ha=ha, va="bottom", fontsize=8, zorder=6,
            bbox={"boxstyle": "round", "fc": "white", "ec": color, "alpha": 0.92},
            arrowprops={"arrowstyle": "-", "color": color, "lw": 0.8},
        )  # fmt: skip
    for t, (x, y) in enumerate(layout.treasures):
        ax.annotate(
            f"T{t}", (x, y), textcoords="offset points", xytext=(0, -14), ha="center", fontsize=8
        )
    for c, (x, y) in enumerate(layout.chargers):
        ax.annotate(
            f"C{c}", (x, y), textcoords="offset points", xytext=(0, -14), ha="center", fontsize=8
        )
    if upto is None:
        head = (
            f"end of iteration {k - 1}: the moment of the violation"
            if vx is not None
            else f"end of iteration {k - 1} (end of the run)"
        )
        ax.plot([], [], color="0.4", lw=0.8, ls="--", label="path after that moment")
    else:
        head = f"end of iteration {k - 1}" if k else "start"
    ax.set_title(head, fontsize=10, color=VIOLATION if (vx is not None and k == vx) else "k")
    ax.legend(fontsize=7, loc="lower left", framealpha=0.9)
    if upto is None:
        ax.text(0.0, -0.13, moment_summary(tl, k), transform=ax.transAxes, fontsize=8, va="top",
                wrap=True)  # fmt: skip


def arena_layout(rep: SimReplay) -> Any:
    """The run's layout with the trace's chargers only.

    The simulator always has the authors' two chargers; a trace with one shows one.
    A charger beyond the trace's that a robot of the run headed for stays, since the
    run did use it.
    """
    from dataclasses import replace

    assert rep.run is not None
    layout = rep.run.config.layout
    if rep.trace is None:
        return layout
    charging = (TaskType.GO_TO_RECHARGE, TaskType.RECHARGING, TaskType.WAIT_FOR_RECHARGING)
    used = [
        r.location - CHARGER_BASE + 1
        for s in rep.tick_states
        for r in (s.own(i) for i in range(len(s.robots)))
        if r.task in charging
    ]
    keep = max([rep.trace.params.n_chargers, *used])
    return replace(layout, chargers=tuple(layout.chargers[:keep]))


def _label_spot(
    x: float, y: float, width: float, placed: list[tuple[float, float, float, float]]
) -> tuple[tuple[float, float], str]:
    """A label position near (x, y) whose box (data units) overlaps no earlier label."""
    height = 0.2
    best = None
    for dx, dy in ((0.08, 0.08), (0.08, -0.32), (-0.08, 0.08), (-0.08, -0.32), (0.08, 0.35),
                   (-0.08, 0.35), (0.08, -0.6), (-0.08, -0.6)):  # fmt: skip
        left = x + dx if dx > 0 else x + dx - width
        box = (left, y + dy, left + width, y + dy + height)
        inside = box[0] >= -1.6 and box[2] <= 1.6 and box[1] >= -1.0 and box[3] <= 1.0
        clash = any(
            box[0] < b[2] and b[0] < box[2] and box[1] < b[3] and b[1] < box[3] for b in placed
        )
        if not clash and inside:
            best = (dx, dy, box)
            break
        if best is None and not clash:
            best = (dx, dy, box)
    if best is None:
        best = (0.08, 0.08, (x, y, x + width, y + height))
    dx, dy, box = best
    placed.append(box)
    return (x + dx, y + dy), ("left" if dx > 0 else "right")


def _since(values: Sequence[Any], k: int) -> int:
    start = k
    while start > 0 and values[start - 1] == values[k]:
        start -= 1
    return start


def moment_summary(tl: dict[str, Any], k: int) -> str:
    """Who does what since when, and which beliefs are wrong since when, at sample ``k``."""
    unit = tl["unit"]
    lines = []
    for i in range(tl["n"]):
        task = TaskType(int(tl["tasks"][k][i]))
        since = _since(list(tl["tasks"][:, i]), k)
        lines.append(f"robot {i}: {TASK_NAMES[task]} since {unit} {max(since - 1, 0)}")
    for q, (r, m) in enumerate(tl["ordered"]):
        if tl["wrong"][k][q]:
            since = _since(list(tl["wrong"][:, q]), k)
            lines.append(f"robot {r} wrong about robot {m} since {unit} {max(since - 1, 0)}")
    up = [f"{a}-{b}" for p, (a, b) in enumerate(tl["pairs"]) if tl["links"][k][p]]
    if up:
        lines.append("links up: " + " ".join(up))
    else:
        col = tl["links"][: k + 1].any(axis=1)
        last = int(np.nonzero(col)[0][-1]) if col.any() else None
        lines.append("no link up" + (f" since {unit} {last}" if last is not None else " at all"))
    return "\n".join(lines)


# ------------------------------------------------------------------------- GIF


def render_gif(rep: Replay, path: str | Path, frames: int = 60, fps: int = 6) -> Path:
    """An animation: the arena (simulator) or the belief grid (model), with a timeline cursor.

    The static parts are drawn once; each frame restores them and draws only what
    moves (blitting), so a 60-frame GIF takes a few seconds.
    """
    plt = _plt()
    from PIL import Image

    tl = timeline(rep)
    sim = isinstance(rep, SimReplay)
    total = len(tl["x"])
    picks = sorted(set(np.linspace(0, total - 1, min(frames, total)).round().astype(int)))
    if tl["violation_x"] is not None:
        picks = sorted(set(picks) | {tl["violation_x"]})
    fig = plt.figure(figsize=(12, 6.2), dpi=80)
    grid = fig.add_gridspec(2, 2, width_ratios=[1, 1.3], height_ratios=[1, 1], left=0.07,
                            right=0.98, top=0.84, bottom=0.12, wspace=0.22, hspace=0.5)  # fmt: skip
    left = fig.add_subplot(grid[:, 0])
    ax_tasks = fig.add_subplot(grid[0, 1])
    ax_wrong = fig.add_subplot(grid[1, 1], sharex=ax_tasks)
    _tasks_panel(ax_tasks, tl, label_runs=not sim)
    _wrong_panel(ax_wrong, tl)
    _mark([ax_tasks, ax_wrong], tl, rep.property, ax_tasks)
    ax_wrong.set_xlabel(tl["unit"], fontsize=8)
    if isinstance(rep, SimReplay):
        _sim_x_axis(ax_wrong, rep, tl)
    ax_tasks.tick_params(labelbottom=False)
    fig.suptitle(_title(rep), fontsize=11, fontweight="bold")
    _task_legend(fig, tl, loc="lower center")
    cursors = [ax.axvline(0, color="k", lw=1.5, animated=True) for ax in (ax_tasks, ax_wrong)]
    update = (
        _arena_frames(left, rep, tl) if isinstance(rep, SimReplay) else _grid_frames(left, rep, tl)
    )
    fig.canvas.draw()
    background = fig.canvas.copy_from_bbox(fig.bbox)
    images = []
    for k in picks:
        fig.canvas.restore_region(background)
        for artist in update(k):
            artist.axes.draw_artist(artist)
        for c in cursors:
            c.set_xdata([k, k])
            c.axes.draw_artist(c)
        buf = np.asarray(fig.canvas.buffer_rgba())
        images.append(Image.fromarray(buf[:, :, :3].copy()).quantize(colors=128))
    plt.close(fig)
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    durations = [2500 if k == tl["violation_x"] else 1000 // fps for k in picks]
    durations[-1] = 2000
    images[0].save(out, save_all=True, append_images=images[1:], duration=durations, loop=0)
    return out


def _arena_frames(ax: Any, rep: SimReplay, tl: dict[str, Any]) -> Any:
    """Static arena; per frame: trails, robots, links, labels, the iteration."""
    from mrtm.reference_impl import render as rrender

    assert rep.run is not None and rep.run.poses is not None
    poses = rep.run.poses
    n = poses.shape[2]
    rrender.draw_arena(ax, arena_layout(rep))
    colors = [rrender.COLORS[i % len(rrender.COLORS)] for i in range(n)]
    for i in range(n):
        ax.plot(poses[:, 0, i], poses[:, 1, i], color=colors[i], lw=0.6, alpha=0.25)
    ax.legend(fontsize=7, loc="lower left", framealpha=0.9)
    trails = [ax.plot([], [], color=colors[i], lw=1.6, animated=True)[0] for i in range(n)]
    pairs = tl["pairs"]
    links = [ax.plot([], [], color="#3b5b92", lw=2, animated=True)[0] for _ in pairs]
    dots = ax.scatter(poses[0, 0], poses[0, 1], s=120, c=colors, edgecolor="k", zorder=4,
                      animated=True)  # fmt: skip
    labels = [
        ax.annotate(
            "",
            (0, 0),
            xytext=(8, 8),
            textcoords="offset points",
            fontsize=8,
            zorder=6,
            animated=True,
            bbox={"boxstyle": "round", "fc": "white", "ec": colors[i]},
        )  # fmt: skip
        for i in range(n)
    ]
    head = ax.text(0.5, 1.02, "", transform=ax.transAxes, ha="center", fontsize=10, animated=True)

    def update(k: int) -> list[Any]:
        k = min(k, len(poses) - 1)
        state = rep.tick_states[min(k, len(rep.tick_states) - 1)]
        for i in range(n):
            trails[i].set_data(poses[: k + 1, 0, i], poses[: k + 1, 1, i])
            labels[i].xy = (poses[k, 0, i], poses[k, 1, i])
            labels[i].set_text(f"{i}: {TASK_NAMES[TaskType(state.own(i).task)]}")
            labels[i].set_position((8, 8 if i % 2 == 0 else -22))
        dots.set_offsets(poses[k, :2].T)
        for p, (a, b) in enumerate(pairs):
            up = (a, b) in state.links
            links[p].set_data(
                [poses[k, 0, a], poses[k, 0, b]] if up else [],
                [poses[k, 1, a], poses[k, 1, b]] if up else [],
            )
        hot = tl["violation_x"] is not None and k == tl["violation_x"]
        head.set_text(
            (f"end of iteration {k - 1}" if k else "start") + ("  <- VIOLATION" if hot else "")
        )
        head.set_color(VIOLATION if hot else "k")
        return [*trails, *links, dots, *labels, head]

    return update


def _grid_frames(ax: Any, rep: Replay, tl: dict[str, Any]) -> Any:
    """Robot R's belief about robot S as a coloured grid (wrong beliefs outlined red)."""
    from matplotlib.patches import Rectangle

    n = tl["n"]
    cells = {}
    for r in range(n):
        for m in range(n):
            rect = Rectangle((m, n - 1 - r), 0.95, 0.95, animated=True)
            ax.add_patch(rect)
            text = ax.text(m + 0.475, n - 1 - r + 0.475, "", ha="center", va="center",
                           fontsize=11, animated=True)  # fmt: skip
            cells[(r, m)] = (rect, text)
    ax.set_xlim(-0.05, n)
    ax.set_ylim(-0.05, n)
    ax.set_aspect("equal")
    ax.set_xticks([m + 0.475 for m in range(n)])
    ax.set_xticklabels([f"about robot {m}" for m in range(n)], fontsize=8)
    ax.set_yticks([n - 1 - r + 0.475 for r in range(n)])
    ax.set_yticklabels([f"robot {r}'s\nschedule" for r in range(n)], fontsize=8)
    for side in ax.spines.values():
        side.set_visible(False)
    head = ax.text(0.5, 1.03, "", transform=ax.transAxes, ha="center", fontsize=9, animated=True)

    def update(k: int) -> list[Any]:
        s = rep.states[k]
        for (r, m), (rect, text) in cells.items():
            rec = s.robots[r].schedule[m]
            wrong = r != m and differs(rec, s.own(m))
            rect.set_facecolor(TASK_COLORS[TaskType(rec.task)])
            rect.set_edgecolor(VIOLATION if wrong else "white")
            rect.set_linewidth(3.5 if wrong else 1)
            text.set_text(f"{'~' if rec.priority == 0 else ''}{task_code(rec)}\n@{rec.timestamp}")
        hot = tl["violation_x"] is not None and k == tl["violation_x"]
        label = tl["labels"][k] if tl["labels"] else ""
        step = f"after step {k - 1}: {label}" if k else "initial state"
        head.set_text(step + ("  <- VIOLATION" if hot else ""))
        head.set_color(VIOLATION if hot else "k")
        return [rect for rect, _ in cells.values()] + [t for _, t in cells.values()] + [head]

    return update
