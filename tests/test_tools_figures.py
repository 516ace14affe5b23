"""mrtm.tools.figures: the slow tutorial figures (at a small size), the runner and its CLI.

``tests/test_tutorial.py`` draws the quick figures; the slow ones (a Hypothesis
search, long simulator runs) only run there under ``-m slow``.  Here they are drawn
with short simulator runs, and their contents are read off the matplotlib figures.
"""

from __future__ import annotations

import struct
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from mrtm.model import UnknownNameError
from mrtm.tools import figures

COMMITTED = Path(__file__).resolve().parents[1] / "docs" / "tutorial" / "figures"


def _png_size(path: Path) -> tuple[int, int]:
    head = path.read_bytes()[:24]
    assert head[:8] == b"\x89PNG\r\n\x1a\n", path
    return struct.unpack(">II", head[16:24])


@pytest.fixture
def drawn(monkeypatch: pytest.MonkeyPatch) -> list[Any]:
    """Every matplotlib figure closed while the test runs (each figure function closes
    its figure once saved), kept so that its contents can be read."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    kept: list[Any] = []
    close = plt.close

    def keep(fig: Any = None) -> None:
        kept.append(fig)
        close(fig)

    monkeypatch.setattr(plt, "close", keep)
    return kept


@pytest.fixture
def short_trials(monkeypatch: pytest.MonkeyPatch) -> list[tuple[list[int], int, list[Any]]]:
    """``figures._trials`` with 60 iterations a trial instead of 10,000; records each call
    (experiments, trials, results)."""
    calls: list[tuple[list[int], int, list[Any]]] = []
    real = figures._trials

    def short(experiments: Any, trials: int, iterations: int = 10_000) -> list[Any]:
        assert iterations == 10_000  # the figures are drawn at the paper's length
        results = real(experiments, trials, iterations=60)
        calls.append((list(experiments), trials, results))
        return results

    monkeypatch.setattr(figures, "_trials", short)
    return calls


# ------------------------------------------------------------- chapter 1


def _contrast(a: Any, b: Any) -> float:
    """WCAG 2's contrast ratio of two RGBA colours."""

    def luminance(rgba: Any) -> float:
        r, g, b = (c / 12.92 if c <= 0.04045 else ((c + 0.055) / 1.055) ** 2.4 for c in rgba[:3])
        return 0.2126 * r + 0.7152 * g + 0.0722 * b

    hi, lo = sorted((luminance(a), luminance(b)), reverse=True)
    return (hi + 0.05) / (lo + 0.05)


def test_gossip_text_reads_on_its_cell_and_the_colour_bar_counts_whole_iterations(
    tmp_path: Path, drawn: list[Any]
) -> None:
    from matplotlib.colors import to_rgba

    figures.make_figures(tmp_path, ["gossip.png"])
    (fig,) = drawn
    *panels, bar = fig.axes
    assert len(panels) == 3
    ticks = [t.get_text() for t in bar.get_yticklabels()]
    assert ticks == ["1", "2", "3", "4", "5"]
    assert bar.get_ylabel() == "age of the news (iterations)"
    for ax in panels:
        (image,) = ax.images
        for text in ax.texts:
            x, y = (round(v) for v in text.get_position())
            cell = image.cmap(image.norm(image.get_array()[y][x]))
            assert int(text.get_text()) == image.get_array()[y][x]
            # the digit contrasts with its cell at least as WCAG AA asks of text (4.5:1)
            assert _contrast(to_rgba(text.get_color()), cell) >= 4.5, (text, cell)
            assert text.get_fontsize() >= 10
    assert figures.text_color(to_rgba("#fde725")) == "black"  # viridis' yellow
    assert figures.text_color(to_rgba("#440154")) == "white"  # viridis' purple


# ------------------------------------------------------------- chapter 3


def test_the_deadlock_trace_is_printed_s_deadlock_and_replays() -> None:
    from mrtm.traces.replay import replay

    trace = figures.deadlock_trace()
    assert (trace.property, trace.target) == ("no_permanent_deadlock", "printed")
    p = trace.params
    assert (p.n_robots, p.n_treasures, p.n_chargers, p.expiration) == (2, 1, 1, 2)
    assert trace.method == "Hypothesis ci, shrunk"
    # the actions end at the violating step, one digest per action
    assert len(trace.actions) == trace.step + 1 == len(trace.digests)
    assert figures.deadlock_trace() is trace  # found once, drawn twice
    rep = replay(trace)
    assert rep.reproduced and rep.violated_at == trace.step
    # under the sound profile the same environment does not deadlock
    assert not replay(trace, profile="sound").reproduced


def test_the_deadlock_figures_show_printed_reproduced_and_sound_not(
    tmp_path: Path, drawn: list[Any]
) -> None:
    names = ["deadlock.png", "deadlock-sound.png"]
    written = figures.make_figures(tmp_path, names)
    assert written == [tmp_path / n for n in names]
    titles = [fig.get_suptitle() for fig in drawn]
    assert titles == [
        "deadlock.json: no_permanent_deadlock under printed, replayed in the model: reproduced",
        "deadlock.json: no_permanent_deadlock under sound, replayed in the model: NOT reproduced",
    ]
    assert all(len(fig.axes) == 3 for fig in drawn)  # tasks, links, wrong beliefs
    for path in written:  # the committed figures are these, pixel size and all
        assert _png_size(path) == _png_size(COMMITTED / path.name)


# ------------------------------------------------------------- chapter 4


@pytest.mark.untraced
def test_table2_plots_every_metric_of_the_six_experiments(
    tmp_path: Path, drawn: list[Any], short_trials: list[Any]
) -> None:
    from mrtm.reference_impl.experiments import METRIC_LABELS
    from mrtm.reference_impl.report import UNITS
    from mrtm.reference_impl.sim import METRICS

    (path,) = figures.make_figures(tmp_path, ["table2.png"])
    ((experiments, trials, results),) = short_trials
    assert (experiments, trials, len(results)) == ([1, 2, 3, 4, 5, 6], 20, 120)
    (fig,) = drawn
    assert fig.get_suptitle() == "mrtm (authors, 20 trials) vs the paper's Table 2"
    panels = [ax for ax in fig.axes if ax.axison]
    assert [ax.get_title() for ax in panels] == [METRIC_LABELS[m] for m in METRICS]
    for ax, metric in zip(panels, METRICS, strict=True):
        assert [t.get_text() for t in ax.get_xticklabels()] == [f"exp {e}" for e in range(1, 7)]
        # both axes are labelled, the y axis with the counter's unit
        assert ax.get_xlabel() == "experiment (Table 2 row, see the key)"
        assert ax.get_ylabel() == UNITS[metric]
    assert set(UNITS.values()) == {"metres, all robots", "robot-iterations", "treasures, all robots"}
    (key,) = [t.get_text() for ax in fig.axes if not ax.axison for t in ax.texts]
    assert key.splitlines()[0] == "exp 1: T=5, expiration on, range 0.5"
    assert _png_size(path) == _png_size(COMMITTED / "table2.png")


def test_expiration_scatters_the_same_seeds_on_against_off(
    tmp_path: Path, drawn: list[Any], short_trials: list[Any]
) -> None:
    from mrtm.reference_impl.experiments import METRIC_LABELS

    (path,) = figures.make_figures(tmp_path, ["expiration.png"])
    ((experiments, trials, results),) = short_trials
    assert (experiments, trials) == ([1, 2, 3, 4], 20)
    by = {(r.experiment, r.trial): r.metrics for r in results}
    (fig,) = drawn
    assert fig.get_suptitle().startswith("Same seed, expiration on vs off")
    assert len(fig.axes) == 2
    for ax, metric in zip(fig.axes, ("treasure", "dist"), strict=True):
        assert ax.get_xlabel() == f"expiration on: {METRIC_LABELS[metric]}"
        assert ax.get_ylabel() == f"expiration off: {METRIC_LABELS[metric]}"
        # one scatter per pair of experiments, a point per seed at (on, off)
        assert len(ax.collections) == 2 and len(ax.lines) == 1  # the diagonal
        legend = [t.get_text() for t in ax.get_legend().get_texts()]
        for scatter, text, (on, off) in zip(ax.collections, legend, ((1, 3), (2, 4)), strict=True):
            points = [tuple(xy) for xy in scatter.get_offsets()]
            pairs = [(by[(on, k)][metric], by[(off, k)][metric]) for k in range(20)]
            assert points == pairs
            same = sum(x == y for x, y in pairs)
            assert text.endswith(f"(exp {on} vs {off}): identical on {same}/20 seeds")
    assert _png_size(path) == _png_size(COMMITTED / "expiration.png")


# ------------------------------------------------------------------ running


def test_an_unknown_figure_is_refused_with_the_names(tmp_path: Path) -> None:
    with pytest.raises(UnknownNameError) as err:
        figures.make_figures(tmp_path, ["gossip.png", "nope.png"])
    assert str(err.value) == f"unknown figure 'nope.png'; available={sorted(figures.FIGURES)}"
    # the figures before the unknown one are drawn, nothing after it
    assert sorted(p.name for p in tmp_path.iterdir()) == ["gossip.png"]


def test_main_draws_the_named_figures_into_the_folder(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "new" / "figs"  # created
    assert figures.main([str(out), "--only", "gossip.png", "commutativity.png"]) == 0
    assert capsys.readouterr().out.splitlines() == [
        f"wrote {out / 'gossip.png'}",
        f"wrote {out / 'commutativity.png'}",
    ]
    for name in ("gossip.png", "commutativity.png"):
        w, h = _png_size(out / name)
        assert w > 300 and h > 200


def test_main_help_names_every_figure(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exit_:
        figures.main(["--help"])
    assert exit_.value.code == 0
    text = " ".join(capsys.readouterr().out.split())
    assert "python -m mrtm.tools.figures" in text
    assert ", ".join(sorted(figures.FIGURES)) in text


def test_python_dash_m_runs_the_figures_module(tmp_path: Path) -> None:
    proc = subprocess.run(
        [sys.executable, "-m", "mrtm.tools.figures", str(tmp_path), "--only", "gossip.png"],
        capture_output=True, text=True, timeout=120, cwd=tmp_path,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout == f"wrote {tmp_path / 'gossip.png'}\n"
    assert _png_size(tmp_path / "gossip.png") == _png_size(COMMITTED / "gossip.png")
