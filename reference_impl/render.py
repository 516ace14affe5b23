"""Pictures of a run: the arena, the paths, the links; PNG and animated GIF."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from mrtm.model import TaskType

from . import world
from .sim import RunResult

# The Okabe-Ito palette (black left out: the collection point is black), which stays
# distinguishable under the common colour-vision deficiencies.
COLORS = ["#D55E00", "#0072B2", "#E69F00", "#009E73", "#CC79A7", "#56B4E9", "#F0E442", "#999999"]
#: Font size (points) of the robots' labels in both pictures.
LABEL_SIZE = 10
#: Where a label may go, in points from its robot: rings of growing radius, eight
#: directions each, tried in order until one overlaps nothing already placed.
_RINGS = (8, 20, 34, 50, 70, 95, 125, 160, 200)
_DIRECTIONS = ((1, 1), (1, -1), (-1, 1), (-1, -1), (0, 1), (0, -1), (1, 0), (-1, 0))
SHORT = {
    TaskType.IDLE: "idle",
    TaskType.GO_TO_PICK: "pick",
    TaskType.GO_TO_COLLECTION: "carry",
    TaskType.GO_TO_RECHARGE: "to charger",
    TaskType.RECHARGING: "charging",
    TaskType.WAIT_FOR_RECHARGING: "waiting",
    TaskType.DEAD: "dead",
}

#: Dots per inch of both pictures: the PNG is 990 x 682, the GIF 1000 x 660 pixels.
DPI = 110
GIF_DPI = 100

LinksAt = Callable[[int, np.ndarray], Sequence[tuple[int, int]]]


def draw_arena(ax, layout: world.Layout, arena: world.World | None = None) -> None:
    """The arena's walls and places; ``arena`` gives the walls (default: the authors')."""
    bounds = arena if arena is not None else world.World.authors()
    ax.set_xlim(*bounds.arena_x)
    ax.set_ylim(*bounds.arena_y)
    ax.set_aspect("equal")
    ax.add_patch(_rect(bounds))
    tx, ty = zip(*layout.treasures, strict=True)
    ax.scatter(tx, ty, marker="*", s=160, color="gold", edgecolor="k", zorder=3, label="treasure")
    cx, cy = zip(*layout.chargers, strict=True)
    ax.scatter(
        cx, cy, marker="^", s=110, color="limegreen", edgecolor="k", zorder=3, label="charger"
    )
    ax.scatter(
        [layout.collection[0]],
        [layout.collection[1]],
        marker="s",
        s=100,
        color="k",
        zorder=3,
        label="collection",
    )
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")


def _rect(arena: world.World):
    from matplotlib.patches import Rectangle

    (x0, x1), (y0, y1) = arena.arena_x, arena.arena_y
    return Rectangle(
        (x0, y0),
        x1 - x0,
        y1 - y0,
        fill=False,
        lw=1.5,
        color="0.3",
    )


def _frame(ax, poses: np.ndarray, links: Sequence[tuple[int, int]], tasks: Sequence[int]) -> list:
    """The robots, their links and task labels at one moment; returns the labels."""
    for a, b in links:
        ax.plot(
            [poses[0, a], poses[0, b]], [poses[1, a], poses[1, b]], color="0.45", lw=1, zorder=2
        )
    labels = []
    for i in range(poses.shape[1]):
        c = COLORS[i % len(COLORS)]
        ax.scatter([poses[0, i]], [poses[1, i]], s=90, color=c, edgecolor="k", zorder=4)
        labels.append(robot_label(ax, i, f"{i}: {SHORT[TaskType(int(tasks[i]))]}"))
        labels[-1].xy = (poses[0, i], poses[1, i])
    return labels


def robot_label(ax, i: int, text: str = ""):
    """Robot i's label: an annotation in offset points (moved by :func:`place_labels`)
    on a white box, so that it reads over the paths, with a leader line to its robot."""
    color = COLORS[i % len(COLORS)]
    return ax.annotate(
        text, (0, 0), textcoords="offset points", xytext=(8, 8), fontsize=LABEL_SIZE, zorder=5,
        bbox={"boxstyle": "round,pad=0.2", "fc": "white", "ec": color, "alpha": 0.85},
        arrowprops={"arrowstyle": "-", "color": color, "lw": 1, "shrinkA": 0, "shrinkB": 5},
    )  # fmt: skip


def label_box(label, renderer):
    """The display box a label covers: its text and the padding of its white box."""
    from matplotlib.text import Text

    # Text's own extent: an Annotation's would include its leader line.
    pad = label.get_fontsize() * 0.3 * label.figure.dpi / 72
    return Text.get_window_extent(label, renderer).padded(pad)


def _spots():
    """The candidate (offset, ha, va) of a label, nearest first."""
    for r in _RINGS:
        for ux, uy in _DIRECTIONS:
            ha = {1: "left", -1: "right", 0: "center"}[ux]
            va = {1: "bottom", -1: "top", 0: "center"}[uy]
            yield (ux * r, uy * r), ha, va


def place_labels(ax, labels: Sequence, renderer) -> None:
    """Move each label to the first spot near its robot whose box overlaps no label
    placed before it and no other robot's dot, inside the axes if possible.

    Robots often meet (at a charger, a treasure, the collection point), so a fixed
    offset draws their labels over each other.  A spot that fits nowhere near is
    found above every label placed so far, which always exists.
    """
    from matplotlib.transforms import Bbox

    scale = ax.figure.dpi / 72
    dot = 6 * scale  # the radius of a robot's dot (s=90 points squared), and a margin
    anchors = ax.transData.transform([label.xy for label in labels])
    dots = [Bbox.from_extents(x - dot, y - dot, x + dot, y + dot) for x, y in anchors]
    frame = ax.get_window_extent(renderer)
    taken: list = []
    for i, label in enumerate(labels):
        others = taken + dots[:i] + dots[i + 1 :]
        first_free = None
        for offset, ha, va in _spots():
            _move(label, offset, ha, va)
            box = label_box(label, renderer)
            if any(box.overlaps(b) for b in others):
                continue
            first_free = first_free or (offset, ha, va)
            if frame.contains(box.x0, box.y0) and frame.contains(box.x1, box.y1):
                break
        else:
            if first_free is None:
                top = max(b.y1 for b in others)
                first_free = ((0, (top - anchors[i][1]) / scale + 4), "center", "bottom")
            _move(label, *first_free)
        taken.append(label_box(label, renderer))


def _move(label, offset: tuple[float, float], ha: str, va: str) -> None:
    label.set_position(offset)
    label.set_horizontalalignment(ha)
    label.set_verticalalignment(va)


def _title(result: RunResult, upto: int | None = None) -> str:
    c = result.config
    exp = "off" if c.expiration is None else str(c.expiration)
    # the authors' world goes unnamed: it is the one every earlier picture shows
    where = "" if c.world == "authors" else f" in world {c.resolved_world.name}"
    head = (
        f"{c.profile}{where}: N={c.n_robots}, T={c.n_treasures}, range {c.sensing_range:g}, "
        f"expiration {exp}, seed {c.seed}"
    )
    if upto is not None:
        # own_tasks[k] and poses[k] are those at the start of iteration k
        return f"{head}\nstart of iteration {upto}" if upto < c.iterations else f"{head}\nend"
    m = result.metrics
    return (
        f"{head}, {c.iterations} iterations\ndistance {m['dist']:.1f} m, treasures "
        f"{m['treasure']:.0f}, go-to-recharge {m['goto']:.0f}, wait {m['wait']:.0f}, "
        f"recharge {m['recharging']:.0f}"
    )


def render_png(result: RunResult, path: Path, links_at: LinksAt, every: int) -> None:
    """The whole run: every robot's path, its final pose and task, the final links."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    assert result.poses is not None, "record poses to render"
    layout = result.config.layout
    fig, ax = plt.subplots(figsize=(9, 6.2), dpi=DPI)
    draw_arena(ax, layout, result.config.resolved_world)
    log = result.poses
    for i in range(log.shape[2]):
        ax.plot(
            log[:, 0, i],
            log[:, 1, i],
            color=COLORS[i % len(COLORS)],
            lw=0.6,
            alpha=0.55,
            label=f"robot {i} path",
        )
    last = len(log) - 1
    it = min(last * every, result.config.iterations)
    labels = _frame(ax, log[last], links_at(it, log[last]), result.own_tasks[it])
    ax.plot([], [], color="0.45", lw=1, label="link (final)")
    ax.legend(fontsize=9, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    ax.set_title(_title(result), fontsize=10)
    fig.tight_layout()
    # placed once the layout is final: the label boxes are measured on the canvas
    place_labels(ax, labels, fig.canvas.get_renderer())
    fig.savefig(path, dpi=DPI)
    plt.close(fig)


def render_gif(result: RunResult, path: Path, links_at: LinksAt, every: int, fps: int = 12) -> None:
    """An animation, one frame per recorded pose, with a fading trail.

    The artists are made once and updated per frame (redrawing the axes each frame
    is ten times slower).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.animation import FuncAnimation, PillowWriter

    assert result.poses is not None, "record poses to render"
    log = result.poses
    n = log.shape[2]
    # 1000 x 660 pixels: large enough that 10-point labels and an 11-point title read
    fig, ax = plt.subplots(figsize=(10, 6.6), dpi=GIF_DPI)
    draw_arena(ax, result.config.layout, result.config.resolved_world)
    trails = [
        ax.plot([], [], color=COLORS[i % len(COLORS)], lw=1, alpha=0.6)[0] for i in range(n)
    ]
    link_lines = [ax.plot([], [], color="0.45", lw=1, zorder=2)[0] for _ in range(n * (n - 1) // 2)]
    dots = ax.scatter(
        log[0, 0],
        log[0, 1],
        s=90,
        c=[COLORS[i % len(COLORS)] for i in range(n)],
        edgecolor="k",
        zorder=4,
    )
    labels = [robot_label(ax, i) for i in range(n)]
    title = ax.set_title(_title(result, 0), fontsize=11)
    ax.plot([], [], color="0.45", lw=1, label="link")
    ax.legend(fontsize=10, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    fig.tight_layout()
    renderer = fig.canvas.get_renderer()

    def draw(k: int) -> list[object]:
        lo = max(0, k - 30)
        it = min(k * every, result.config.iterations)
        for i in range(n):
            trails[i].set_data(log[lo : k + 1, 0, i], log[lo : k + 1, 1, i])
            labels[i].xy = (log[k, 0, i], log[k, 1, i])
            labels[i].set_text(f"{i}: {SHORT[TaskType(int(result.own_tasks[it][i]))]}")
        place_labels(ax, labels, renderer)
        dots.set_offsets(log[k, :2].T)
        links = list(links_at(it, log[k]))
        for m, line in enumerate(link_lines):
            if m < len(links):
                a, b = links[m]
                line.set_data([log[k, 0, a], log[k, 0, b]], [log[k, 1, a], log[k, 1, b]])
            else:
                line.set_data([], [])
        title.set_text(_title(result, it))
        return [*trails, *link_lines, dots, *labels, title]

    anim = FuncAnimation(fig, draw, frames=len(log), interval=1000 // fps)
    anim.save(path, writer=PillowWriter(fps=fps), dpi=GIF_DPI)
    plt.close(fig)
