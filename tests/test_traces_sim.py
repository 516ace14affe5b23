"""Replay in the simulator world, and the pictures."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from mrtm.cli import main
from mrtm.model import TaskType, state_digest
from mrtm.reference_impl.config import SimConfig
from mrtm.reference_impl.sim import simulate_model
from mrtm.traces import pictures
from mrtm.traces.corpus import corpus_dir
from mrtm.traces.format import load_trace
from mrtm.traces.physical import replay_sim, run_as_trace
from mrtm.traces.pictures import render_gif, render_png, timeline
from mrtm.traces.replay import replay
from mrtm.traces.shrink import shrink

DEADLOCK = corpus_dir() / "printed-no_permanent_deadlock.json"


def run(capsys: pytest.CaptureFixture[str], *argv: object) -> tuple[int, str, str]:
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


@pytest.mark.parametrize("schedule", [None, [[(0, 1)], [], [(1, 2), (0, 2)]]])
def test_observing_a_run_does_not_change_it(schedule: list | None) -> None:
    config = SimConfig(profile="authors", n_robots=3, n_treasures=2, iterations=300, seed=7)
    ref = simulate_model(config, schedule, record=True)
    steps = []
    got = simulate_model(config, schedule, record=True, observe=lambda pre, a, post: steps.append(a))
    assert np.array_equal(ref.own_tasks, got.own_tasks)
    assert ref.final_state == got.final_state and ref.metrics == got.metrics
    assert np.array_equal(ref.poses, got.poses) and ref.links == got.links
    assert sum(type(a).__name__ == "Tick" for a in steps) == 300


def test_simulator_silences_and_stops() -> None:
    config = SimConfig(profile="sound", n_robots=3, n_treasures=2, iterations=200, sensing_range=5)
    got = simulate_model(config, record=True, silences={5: (1,)}, stop=lambda it: it == 49)
    assert len(got.own_tasks) == 51 and len(got.links) == 50
    assert got.final_state.robots[1].silent
    assert all(1 not in lk for links in got.links[5:] for lk in links)
    assert (0, 1) in got.links[4]


def test_printed_deadlock_replays_in_the_simulator(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    png, out = tmp_path / "deadlock.png", tmp_path / "r.json"
    code, text, _ = run(capsys, "replay", DEADLOCK, "--world", "sim", "--render", png,
                        "--json", out)  # fmt: skip
    assert code == 0, text
    doc = json.loads(out.read_text())
    assert doc["world"] == "sim" and doc["reproduced"] is True and doc["verdict"] == "violated"
    phys = doc["physical"]
    assert phys["config"]["profile"] == "printed" and phys["config"]["n_robots"] == 2
    assert any("link set of each of the trace's 5 iteration(s)" in r for r in phys["reproduced"])
    assert any(r.startswith("arrivals: decided by geometry") for r in phys["not_reproduced"])
    assert any("n_chargers 1 in the trace, 2 in the simulator" in r for r in phys["not_reproduced"])
    it = phys["violated_at_iteration"]
    assert 50 < it < phys["iterations_run"]  # robot 0 had to drive there first
    assert "reproduced physically:" in text and "decided by the simulator:" in text
    # the moment of the violation: robot 0 carries, robot 1 idles on a stale pick claim
    rep = replay_sim(load_trace(DEADLOCK))
    s = rep.tick_states[rep.violated_iteration + 1]
    assert s.own(0).task == TaskType.GO_TO_COLLECTION and s.own(1).task == TaskType.IDLE
    assert s.robots[1].schedule[0].task == TaskType.GO_TO_PICK and not s.links
    # the picture: big enough to read, and really drawn (not blank)
    img = np.asarray(Image.open(png).convert("RGB"))
    assert img.shape[0] >= 700 and img.shape[1] >= 1400
    assert (img < 100).mean() > 0.01  # dark pixels: text, axes, robots
    assert ((img[:, :, 0] > 180) & (img[:, :, 1] < 80)).sum() > 200  # the red violation marks


def test_owner_authority_also_shows_in_the_simulator() -> None:
    rep = replay_sim(load_trace(corpus_dir() / "authors-owner_authority.json"))
    assert rep.reproduced and rep.violated_iteration == 1


def test_timeline_data_of_a_sim_replay() -> None:
    rep = replay_sim(load_trace(DEADLOCK))
    tl = timeline(rep)
    vx = tl["violation_x"]
    assert tl["unit"] == "iteration" and vx == rep.violated_iteration + 1
    assert tl["tasks"][vx].tolist() == [int(TaskType.GO_TO_COLLECTION), int(TaskType.IDLE)]
    assert tl["links"][1].tolist() == [True] and not tl["links"][2:].any()
    assert tl["wrong"][vx].tolist() == [False, True]  # robot 1 is wrong about robot 0


def test_gifs_of_both_worlds(tmp_path: Path) -> None:
    trace = load_trace(DEADLOCK)
    for rep, name in ((replay_sim(trace), "sim.gif"), (replay(trace), "model.gif")):
        path = render_gif(rep, tmp_path / name, frames=8)
        with Image.open(path) as im:
            assert im.n_frames >= 8 and im.size[0] >= 800


def test_model_world_png(tmp_path: Path) -> None:
    path = render_png(replay(load_trace(corpus_dir() / "authors-owner_authority.json")),
                      tmp_path / "m.png")  # fmt: skip
    img = np.asarray(Image.open(path).convert("RGB"))
    assert img.shape[0] >= 700 and (img < 100).mean() > 0.01


@pytest.mark.untraced
def test_a_simulated_run_cut_as_a_trace_shrinks_back(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    cut = tmp_path / "run.json"
    code, _, _ = run(capsys, "replay", DEADLOCK, "--world", "sim", "--trace-out", cut, "--quiet")
    assert code == 0
    long = load_trace(cut)
    assert long.verified and len(long.actions) > 500 and long.iterations() > 100
    assert replay(long).reproduced
    small = shrink(long)
    assert small.minimal and len(small.trace.actions) <= 40, small.summary()
    assert replay(small.trace).reproduced
    rec = run_as_trace(replay_sim(load_trace(DEADLOCK)))
    assert state_digest(rec.initial) == state_digest(long.initial)


def test_no_physical_replay_of_unreached_algebra(capsys: pytest.CaptureFixture[str]) -> None:
    code, _, err = run(capsys, "replay", corpus_dir() / "printed-merge_idempotent.json",
                       "--world", "sim")  # fmt: skip
    assert code == 2 and "no run to replay physically" in err
    assert len(err.strip().splitlines()) == 1


def _drawn(rep: object, path: Path, monkeypatch: pytest.MonkeyPatch) -> object:
    """The matplotlib figure of ``render_png(rep)``, kept when the renderer closes it."""
    import matplotlib.pyplot as plt

    kept: list = []
    close = plt.close
    monkeypatch.setattr(plt, "close", lambda fig=None: (kept.append(fig), close(fig)))
    render_png(rep, path)
    (fig,) = kept
    return fig


def test_sim_picture_explains_where_the_disagreement_and_the_run_end(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    rep = replay_sim(load_trace(DEADLOCK))
    arena, tasks, links, wrong = _drawn(rep, tmp_path / "d.png", monkeypatch).axes
    # the trace has one charger: the arena shows one (the simulator has two)
    assert rep.trace.params.n_chargers == 1
    assert [t.get_text() for t in arena.texts if t.get_text().startswith("C")] == ["C0"]
    # robot 0 picks treasure 0 again: robot 1's stale copy agrees by chance, said on the panel
    (note,) = [t.get_text() for t in wrong.texts]
    tl = timeline(rep)
    ((k, q),) = [(k, q) for k, q in pictures._agreements_by_chance(tl)]
    assert tl["ordered"][q] == (1, 0) and tl["stamps"][k][q] == 0
    assert note.startswith(f"iteration {k - 1}: robot 0 is P0 again, which robot 1's stale copy")
    # the run stops 150 iterations after the violation: the x axis says so
    assert "stops 150 iterations after the violation" in wrong.get_xlabel()
    # and numbers iterations as the text table does: sample k is the end of iteration k - 1
    assert [(t.get_position()[0], t.get_text()) for t in wrong.get_xticklabels()][:2] == [
        (1, "0"), (31, "30")
    ]


def test_model_picture_numbers_iterations_as_the_text_table(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    rep = replay(load_trace(DEADLOCK))
    top = _drawn(rep, tmp_path / "m.png", monkeypatch).axes[0]
    labels = {t.get_text(): t.get_position()[0] for t in top.texts}
    tl = timeline(rep)
    vx = tl["violation_x"]
    spans = pictures.iteration_spans(tl["ticks"], len(tl["x"]))
    (it,) = [k for k, (first, last) in enumerate(spans) if first <= vx <= last]
    # the table's "it" of the violation (the picture said "iteration 5" before)
    assert it == rep.iteration_of(rep.violated_at) == 4
    first, last = spans[it]
    assert labels[f"iteration {it}"] == (first + last) / 2  # drawn over that span
    # the Tick ending iteration 0 (sample 8 of this trace) is in iteration 0
    assert pictures.iteration_spans([8, 14], 20) == [(0, 8), (9, 14), (15, 19)]
