"""`mrtm simulate` and `mrtm reproduce` from the outside: outputs, resumption, user errors."""

import json
import subprocess
import sys

import pytest

from mrtm.cli import main


def mrtm(*args, check=True):
    p = subprocess.run([sys.executable, "-m", "mrtm", *args], capture_output=True, text=True)
    if check:
        assert p.returncode == 0, p.stderr
    return p


@pytest.mark.parametrize(
    "args, message",
    [
        (["simulate", "--range", "-1"], "--range: must be a finite number of at least 0"),
        (["simulate", "--range", "nan"], "--range: must be a finite number"),
        (["simulate", "--robots", "0"], "--robots: must be in 1..83"),
        (["simulate", "--robots", "84"], "--robots: must be in 1..83"),
        (["simulate", "--iterations", str(10**12)], "--iterations: must be in 1..100,000,000"),
        (["simulate", "--expiration", str(10**30)], "--expiration: must be in 0.."),
        (["simulate", "--profile", "nope"], "available=['authors', 'authors_noexp', 'cbaa', 'lease', 'lww', 'printed', 'sound']"),
        (["simulate", "--treasures", "6"], "--treasures: must be in 1..5"),
        (["simulate", "--expiration", "soon"], "expected an integer or 'off'"),
        (["simulate", "--render", "x.jpg", "--iterations", "5"], "--render takes a .png or .gif"),
        (
            ["reproduce", "--experiments", "7"],
            "unknown experiment '7'; available=[1, 2, 3, 4, 5, 6]",
        ),
        (["reproduce", "--trials", "0"], "must be in 1..1,000,000"),
        (["reproduce", "--trials", str(10**12)], "must be in 1..1,000,000"),
        (["simulate", "--rule", ""], "empty rule name"),
        (["simulate", "--rule", ":"], "bad rule spec"),
        (["simulate", "--rule", "./x.py:y"], "x:y for ./x.py"),
        (["simulate", "--json", "/proc/version/x.json"], "is a file, not a folder"),
    ],
)
def test_bad_configurations_end_in_one_line(args, message, capsys):
    code = main(args)
    err = capsys.readouterr().err
    assert code == 2
    assert message in err
    assert err.count("\n") == 1 and "Traceback" not in err


def test_bad_link_schedule_file(tmp_path, capsys):
    f = tmp_path / "links.json"
    f.write_text("[[[0, 9]]]")
    assert main(["simulate", "--iterations", "5", "--links", str(f)]) == 2
    assert "bad link [0, 9] for 5 robots" in capsys.readouterr().err
    f.write_text("{not json")
    assert main(["simulate", "--iterations", "5", "--links", str(f)]) == 2
    assert main(["simulate", "--iterations", "5", "--links", str(tmp_path / "missing.json")]) == 2


@pytest.mark.untraced
def test_simulate_prints_metrics_json_and_renders(tmp_path):
    out = mrtm(
        "simulate",
        "--iterations",
        "400",
        "--seed",
        "3",
        "--json",
        str(tmp_path / "m.json"),
        "--render",
        str(tmp_path / "run.png"),
    ).stdout
    assert "treasure" in out and "energies" in out
    data = json.loads((tmp_path / "m.json").read_text())
    assert data["config"]["seed"] == 3 and set(data["metrics"]) == {
        "dist",
        "goto",
        "wait",
        "recharging",
        "treasure",
        "double",
    }
    assert (tmp_path / "run.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.untraced
def test_simulate_model_engine_agrees_with_fast(tmp_path):
    a = mrtm("simulate", "--iterations", "120", "--engine", "model").stdout
    b = mrtm("simulate", "--iterations", "120", "--engine", "fast").stdout
    assert a == b


def test_simulate_gif(tmp_path):
    mrtm("simulate", "--iterations", "100", "--frames", "4", "--render", str(tmp_path / "run.gif"))
    assert (tmp_path / "run.gif").read_bytes()[:6] == b"GIF89a"


def test_reproduce_writes_everything_and_resumes(tmp_path):
    out = tmp_path / "rep"
    args = [
        "reproduce",
        "--experiments",
        "1,5",
        "--trials",
        "2",
        "--iterations",
        "300",
        "--out",
        str(out),
    ]
    first = mrtm(*args, "--json", str(tmp_path / "r.json")).stdout
    assert "Experiment 1" in first and "Experiment 5" in first
    for name in ("trials.jsonl", "table2.csv", "table2.json", "table2.png"):
        assert (out / name).exists(), name
    assert len((out / "trials.jsonl").read_text().splitlines()) == 4
    data = json.loads((tmp_path / "r.json").read_text())
    cell = data["experiments"]["1"]["metrics"]["treasure"]
    assert {"mean", "std", "paper_mean", "paper_std", "z"} <= set(cell)
    assert cell["paper_mean"] == 97.55
    # an interrupted run (a torn last line) resumes: only the missing trials run
    log = out / "trials.jsonl"
    lines = log.read_text().splitlines()
    log.write_text("\n".join(lines[:3]) + "\n" + lines[3][:10])
    mrtm(*args[:-4], "--trials", "3", "--out", str(out), "--no-plot")
    done = [json.loads(x) for x in log.read_text().splitlines() if x.endswith("}")]
    keys = {(d["experiment"], d["trial"]) for d in done}
    assert keys == {(e, k) for e in (1, 5) for k in range(3)}
    again = mrtm(*args[:-4], "--trials", "3", "--out", str(out), "--no-plot").stdout
    assert again.splitlines()[0] == "Experiment 1 (T=5, expiration on, range 0.5), 3 trials"


# ------------------------------------------------------------------- pictures


def _kept_figures(monkeypatch):
    """The matplotlib figures the renderers close, kept so that their artists can be read."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    kept = []
    close = plt.close

    def keep(fig=None):
        kept.append(fig)
        close(fig)

    monkeypatch.setattr(plt, "close", keep)
    return kept


def _crowded_run(iterations=40, every=10):
    """A short run whose last poses put four of the five robots on one spot (as at a
    charger) and the fifth near them: the worst case for labels."""
    from mrtm.reference_impl.config import SimConfig
    from mrtm.reference_impl.fast import simulate_fast

    result = simulate_fast(SimConfig(n_robots=5, iterations=iterations, seed=3), record_every=every)
    result.poses[-1, 0, :] = [-1.25, -1.25, -1.25, -1.25, -1.2]
    result.poses[-1, 1, :] = [0.7, 0.7, 0.7, 0.7, 0.72]
    return result


def _renderer(fig):
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    return FigureCanvasAgg(fig).get_renderer()  # a closed figure has lost its canvas


def _label_boxes(fig):
    from matplotlib.text import Annotation

    from mrtm.reference_impl.render import label_box

    renderer = _renderer(fig)
    (ax,) = fig.axes
    labels = [t for t in ax.texts if isinstance(t, Annotation)]
    return labels, [label_box(t, renderer) for t in labels]


def _overlapping(boxes):
    return [(a, b) for a in range(len(boxes)) for b in range(a) if boxes[a].overlaps(boxes[b])]


def test_simulate_png_labels_never_overlap(tmp_path, monkeypatch):
    from matplotlib.text import Text

    from mrtm.reference_impl.render import render_png

    kept = _kept_figures(monkeypatch)
    result = _crowded_run()
    render_png(result, tmp_path / "run.png", lambda it, poses: [], 10)
    (fig,) = kept
    labels, boxes = _label_boxes(fig)
    assert [t.get_text().split(":")[0] for t in labels] == ["0", "1", "2", "3", "4"]
    assert _overlapping(boxes) == []
    # the bare text extents too (what a reader sees), and every label is drawn large
    renderer = _renderer(fig)
    assert _overlapping([Text.get_window_extent(t, renderer) for t in labels]) == []
    assert all(t.get_fontsize() >= 10 for t in labels)
    # the labels sit near their robots: within 200 points
    for t in labels:
        assert max(abs(v) for v in t.get_position()) <= 200


def test_simulate_gif_is_large_and_its_labels_never_overlap(tmp_path, monkeypatch):
    from PIL import Image

    from mrtm.reference_impl import render

    kept = _kept_figures(monkeypatch)
    frames = []
    place = render.place_labels

    def place_and_measure(ax, labels, renderer):  # every frame's boxes, once placed
        place(ax, labels, renderer)
        frames.append([render.label_box(t, renderer) for t in labels])

    monkeypatch.setattr(render, "place_labels", place_and_measure)
    render.render_gif(_crowded_run(), tmp_path / "run.gif", lambda it, poses: [], 10)
    assert len(frames) >= 5 and all(_overlapping(boxes) == [] for boxes in frames)
    with Image.open(tmp_path / "run.gif") as im:
        assert im.size[0] >= 1000 and im.size[1] >= 600
    (fig,) = kept
    (ax,) = fig.axes
    assert ax.title.get_fontsize() >= 11 and ax.xaxis.label.get_fontsize() >= 10
    assert ax.get_xlabel() == "x (m)" and ax.get_ylabel() == "y (m)"
