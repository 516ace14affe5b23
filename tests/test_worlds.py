"""Worlds beyond the authors' layout (issue 11, part 1): presets, world files, configs, CLI.

Runs stay tiny (5 robots, a few hundred iterations): a swarm world of 5 robots has the
authors' counts (5 treasures, 2 chargers), so it runs on the kernels the suite compiles
for the authors' default anyway.
"""

from __future__ import annotations

import dataclasses
import json
import math
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from mrtm.cli import main
from mrtm.model import ConfigError
from mrtm.reference_impl import world
from mrtm.reference_impl.config import MAX_ROBOTS, SimConfig, check_sizes, read_world
from mrtm.reference_impl.fast import simulate_fast
from mrtm.reference_impl.sim import simulate_model, start_poses
from mrtm.reference_impl.world import World, closest_pair

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "docs" / "worlds" / "corridor.toml"


def _inside(w: World, xy: Any, margin: float = 0.0) -> bool:
    x, y = np.asarray(xy, dtype=float).reshape(-1, 2).T
    return bool(
        np.all(x >= w.arena_x[0] + margin - 1e-9)
        and np.all(x <= w.arena_x[1] - margin + 1e-9)
        and np.all(y >= w.arena_y[0] + margin - 1e-9)
        and np.all(y <= w.arena_y[1] - margin + 1e-9)
    )


def _places(w: World) -> list[tuple[float, float]]:
    return [*w.treasures, *w.chargers, w.collection]


# --- the authors' preset is today's world ------------------------------------------------


def test_authors_preset_is_the_authors_layout_and_generator() -> None:
    w = World.authors()
    assert (w.arena_x, w.arena_y) == (world.ARENA_X, world.ARENA_Y)
    for t in range(1, 6):
        assert w.layout(t) == world.Layout.authors(t)
    assert w.max_robots == MAX_ROBOTS == 83
    assert w.sensing_range == 0.5
    for n, seed in ((1, 0), (5, 101), (30, 7), (83, 2**32 - 1)):
        assert np.array_equal(w.initial_poses(n, seed), world.initial_poses(n, seed))


def test_default_config_is_unchanged() -> None:
    c = SimConfig()
    assert (c.world, c.n_treasures, c.sensing_range, c.params.n_chargers) == ("authors", 5, 0.5, 2)
    assert c == SimConfig(n_treasures=5, sensing_range=0.5, world="authors")
    assert c.layout == world.Layout.authors(5)
    expected = world.zero_velocity_step(world.initial_poses(5, 101))
    assert np.array_equal(start_poses(c), expected)


def test_the_authors_world_as_a_file_runs_bit_for_bit_as_the_preset(tmp_path: Path) -> None:
    f = tmp_path / "authors.toml"
    f.write_text(World.authors().to_toml())
    preset = SimConfig(iterations=300, seed=3)
    from_file = SimConfig(iterations=300, seed=3, world=str(f))
    assert from_file.resolved_world == dataclasses.replace(World.authors(), name="authors")
    a, b = simulate_fast(preset), simulate_fast(from_file)
    assert a.metrics == b.metrics and a.energies == b.energies
    assert np.array_equal(a.own_tasks, b.own_tasks)


# --- the swarm preset's invariants -------------------------------------------------------


@pytest.mark.parametrize("n", [1, 2, 3, 5, 37, 1000])
def test_swarm_world_keeps_the_authors_density_and_its_places_apart(n: int) -> None:
    w = World.swarm(n)
    area = (w.arena_x[1] - w.arena_x[0]) * (w.arena_y[1] - w.arena_y[0])
    assert math.isclose(area / n, 3.2 * 2.0 / 5)  # the authors' m^2 per robot
    assert math.isclose((w.arena_x[1] - w.arena_x[0]) / (w.arena_y[1] - w.arena_y[0]), 1.6)
    assert len(w.treasures) == min(n, 100)
    assert len(w.chargers) == min(max(1, round(2 * n / 5)), 100)
    places = _places(w)
    assert _inside(w, places, world.PLACE_MARGIN)
    assert closest_pair(places, world.PLACE_SPACING - 1e-9) is None
    assert World.swarm(n) == w  # seeded by the world: the same every time


@pytest.mark.parametrize("n", [1, 5, 83, 1000, 10_000])
def test_swarm_starts_never_overlap_and_are_seeded(n: int) -> None:
    w = World.swarm(n)
    p = w.initial_poses(n, 101)
    assert p.shape == (3, n)
    assert _inside(w, p[:2].T, world.START_SPACING)
    assert closest_pair(p[:2].T, world.START_SPACING - 1e-9) is None
    assert np.all((p[2] >= -np.pi) & (p[2] < np.pi))
    assert np.array_equal(p, w.initial_poses(n, 101))
    if n > 1:
        assert not np.array_equal(p, w.initial_poses(n, 102))


def test_swarm_places_do_not_depend_on_the_trial_seed() -> None:
    a, b = (
        SimConfig(world="swarm", n_robots=40, seed=1),
        SimConfig(world="swarm", n_robots=40, seed=2),
    )
    assert a.layout == b.layout
    assert not np.array_equal(start_poses(a), start_poses(b))


def test_a_large_swarm_world_is_built_and_placed_in_well_under_a_second() -> None:
    t = time.perf_counter()
    c = SimConfig(world="swarm", n_robots=10_000, iterations=10)
    poses = start_poses(c)
    assert time.perf_counter() - t < 5  # measured 0.02 s; generous for a loaded VM
    assert poses.shape == (3, 10_000)
    assert (c.n_treasures, c.params.n_chargers) == (100, 100)


def test_a_swarm_world_runs_in_both_engines_alike() -> None:
    c = SimConfig(world="swarm", iterations=300, seed=4, sensing_range=1.0)
    fast, model = simulate_fast(c), simulate_model(c)
    assert fast.metrics == model.metrics and fast.energies == model.energies
    assert np.array_equal(fast.own_tasks, model.own_tasks)
    assert fast.metrics["dist"] > 0


# --- configurations ----------------------------------------------------------------------


def test_robot_and_treasure_limits_are_the_worlds() -> None:
    SimConfig(world="swarm", n_robots=10_000)
    with pytest.raises(ConfigError, match="n_robots must be 1..83, got 84"):
        SimConfig(n_robots=84)
    with pytest.raises(ConfigError, match="n_robots must be 1..10,000 in the swarm world"):
        SimConfig(world="swarm", n_robots=10_001)
    with pytest.raises(ConfigError, match="has 50 treasures .* n_treasures must be 50 or left out"):
        SimConfig(world="swarm", n_robots=50, n_treasures=5)
    assert SimConfig(world="swarm", n_robots=50, n_treasures=50).n_treasures == 50
    with pytest.raises(ConfigError, match="unknown world 'moon'"):
        SimConfig(world="moon")
    with pytest.raises(ConfigError, match="world must be a preset name"):
        SimConfig(world=3)  # type: ignore[arg-type]


def test_a_file_world_limits_robots_to_its_room_and_treasures_to_its_own() -> None:
    w = World.load(EXAMPLE)
    with pytest.raises(
        ConfigError, match=f"n_robots must be 1..{w.max_robots} in world 'corridor'"
    ):
        SimConfig(world=w, n_robots=w.max_robots + 1)
    with pytest.raises(
        ConfigError, match="world 'corridor' has 5 treasures; n_treasures must be 1..5"
    ):
        SimConfig(world=w, n_treasures=6)
    assert SimConfig(world=w, n_treasures=2).layout.treasures == w.treasures[:2]
    assert check_sizes(w, 5, None) == 5


@pytest.mark.parametrize("spec", ["authors", "swarm", "file"])
def test_to_dict_round_trips_through_json(spec: str) -> None:
    c = SimConfig(world=str(EXAMPLE) if spec == "file" else spec, n_robots=7, iterations=20)
    d = json.loads(json.dumps(c.to_dict()))
    assert d["world"] == (World.load(EXAMPLE).to_data() if spec == "file" else spec)
    again = SimConfig(**d)
    assert again == c and again.resolved_world == c.resolved_world
    assert hash(again) == hash(c)


def test_world_files_and_data_round_trip(tmp_path: Path) -> None:
    for w in (World.authors(), World.swarm(20), World.load(EXAMPLE), _fixed_world()):
        f = tmp_path / "w.toml"
        f.write_text(w.to_toml())
        assert World.load(f) == w
        assert World.from_data(w.to_data()) == w
        assert read_world(w.to_data()) == w


def _fixed_world() -> World:
    poses = ((-0.5, 0.0, 0.0), (0.0, 0.0, 1.0), (0.5, 0.2, -1.0))
    return World(
        "fixed", (-1.0, 1.0), (-1.0, 1.0), ((0.5, 0.5),), ((-0.5, 0.5),), (0.0, -0.5),
        world.Start("fixed", 0.2, poses=poses),
    )  # fmt: skip


def test_fixed_starts_are_the_files_poses() -> None:
    w = _fixed_world()
    assert w.max_robots == 3
    assert np.array_equal(w.initial_poses(2, 1), np.array(w.start.poses[:2]).T)
    with pytest.raises(ConfigError, match="room for 1..3 robots"):
        w.initial_poses(4, 1)


def test_the_docs_example_is_the_example_file() -> None:
    import re
    import tomllib

    text = (ROOT / "docs" / "worlds.md").read_text()
    block = re.search(r"```toml\n(.*?)```", text, re.S)
    assert block is not None
    assert World.from_data(tomllib.loads(block.group(1))) == World.load(EXAMPLE)


def test_the_example_file_loads() -> None:
    w = World.load(EXAMPLE)
    assert w.name == "corridor" and w.start.placement == "scatter"
    # the authors' counts: its runs share the kernels of the authors' default
    assert len(w.treasures) == 5 and len(w.chargers) == 2


# --- bad world files: one line naming the field ------------------------------------------

GOOD = """\
arena = { x = [-2.0, 2.0], y = [-1.0, 1.0] }
treasures = [[0.0, 0.0], [1.0, 0.5]]
chargers = [[-1.5, 0.5]]
collection = [1.0, -0.5]
"""


@pytest.mark.parametrize(
    "text, message",
    [
        ("arena = {", "not TOML: "),
        (GOOD.replace("collection = [1.0, -0.5]\n", ""), "missing field 'collection'"),
        (GOOD + "treasure = [[0.0, 0.0]]\n", "unknown field 'treasure' (fields: name, arena, "),
        (GOOD.replace("y = [-1.0, 1.0]", "z = [-1.0, 1.0]"), "unknown field 'arena.z'"),
        (GOOD.replace(", y = [-1.0, 1.0]", ""), "missing field 'arena.y'"),
        (GOOD.replace("[1.0, 0.5]]", "[1.0, 'a']]"), "treasures[1] must be a finite number, got 'a'"),
        (GOOD.replace("[1.0, 0.5]]", "[1.0]]"), "treasures[1] must be [x, y], got [1.0]"),
        (GOOD.replace("[[-1.5, 0.5]]", "5"), "chargers must be an array of [x, y]"),
        (GOOD.replace("[1.0, 0.5]]", "[1.0, 0.5], [3.0, 0.0]]"), "treasures[2] (3, 0) is outside the arena"),
        (GOOD.replace("[1.0, -0.5]", "[1.0, 0.45]"), "collection overlaps treasures[1]: 0.05 m apart"),
        (GOOD.replace("[-2.0, 2.0]", "[2.0, -2.0]"), "arena.x must be [low, high] with low < high"),
        (GOOD.replace("chargers = [[-1.5, 0.5]]", "chargers = []"), "chargers must list 1..100 places"),
        (GOOD + "arrival = true\n", "arrival must be a finite number, got True"),
        (GOOD + "arrival = -0.1\n", "arrival must be a positive number"),
        (GOOD + "sensing_range = -1\n", "sensing_range must be a non-negative number"),
        (GOOD + "name = ''\n", "name must be a non-empty string"),
        (GOOD + "start = 3\n", "start must be a table"),
        (GOOD + "[start]\nplacement = 'grid'\n", "start.placement must be one of robotarium, scatter, fixed"),
        (GOOD + "[start]\nwidth = 2.0\n", "unknown field 'start.width' with placement 'scatter'"),
        (GOOD + "[start]\nspacing = 0\n", "start.spacing must be a positive number"),
        (GOOD + "[start]\nspacing = 5.0\n", "start.spacing 5 m leaves no room"),
        (GOOD + "[start]\nplacement = 'fixed'\n", "missing field 'start.poses'"),
        (GOOD + "[start]\nplacement = 'fixed'\nposes = [[0.0, 0.0, 0.0], [0.1, 0.0, 0.0]]\n", "start.poses[1] overlaps start.poses[0]"),
        (GOOD + "[start]\nplacement = 'fixed'\nposes = [[9.0, 0.0, 0.0]]\n", "start.poses[0] (9, 0) is outside the arena"),
        (GOOD + "[start]\nplacement = 'fixed'\nposes = [[0.0, 0.0]]\n", "start.poses[0] must be [x, y, heading]"),
        (GOOD.replace("arena = { x = [-2.0, 2.0], y = [-1.0, 1.0] }", "arena = 5"), "arena must be a table"),
        (GOOD + "[start]\nplacement = 'fixed'\nposes = 1\n", "start.poses must be an array"),
        (GOOD + "[start]\nplacement = 'fixed'\nposes = []\n", "start.poses must list at least one"),
        (GOOD + "[start]\nplacement = 'robotarium'\nwidth = 0.0\n", "start.width must be a positive number"),
        (GOOD + "[start]\nplacement = 'robotarium'\nwidth = 0.3\nheight = 0.3\n", "the robotarium grid has room for no robot"),
        (GOOD + "[start]\nplacement = 'robotarium'\nwidth = 5.0\n", "start: the robotarium grid (5 x 1.5 m) is outside the arena"),
    ],
)  # fmt: skip
def test_a_bad_world_file_is_one_line_naming_the_field(
    tmp_path: Path, text: str, message: str
) -> None:
    f = tmp_path / "my.toml"
    f.write_text(text)
    with pytest.raises(ConfigError) as exc:
        World.load(f)
    line = str(exc.value)
    assert line.startswith(f"world file {f}: ") and "\n" not in line
    assert message in line, line


def test_worlds_made_in_python_are_checked_too() -> None:
    with pytest.raises(ConfigError, match="^world 'w': start.placement must be one of"):
        dataclasses.replace(_fixed_world(), name="w", start=world.Start("grid"))
    with pytest.raises(ConfigError, match="a swarm world has 1..10000 robots, got 0"):
        World.swarm(0)
    with pytest.raises(ConfigError, match="room for 1..18 robots 0.2 m apart, got 19"):
        world.scatter_poses(19, 0, World.swarm(1).arena_x, World.swarm(1).arena_y)


def test_unreadable_and_non_utf8_world_files(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="cannot read it"):
        SimConfig(world=str(tmp_path / "missing.toml"))
    with pytest.raises(ConfigError, match="cannot read it"):
        SimConfig(world=tmp_path)  # a folder, by Path
    f = tmp_path / "latin.toml"
    f.write_bytes(b"name = '\xe9'\n")
    with pytest.raises(ConfigError, match="not UTF-8 text"):
        World.load(f)
    with pytest.raises(ConfigError, match="^world data: must be a table"):
        World.from_data([1, 2])  # type: ignore[arg-type]


# --- the command line --------------------------------------------------------------------


def test_simulate_takes_a_world(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "m.json"
    assert main(["simulate", "--world", "swarm", "--iterations", "50", "--json", str(out)]) == 0
    data = json.loads(out.read_text())
    assert data["config"]["world"] == "swarm" and data["config"]["n_treasures"] == 5
    assert SimConfig(**data["config"]).world == "swarm"
    args = ["simulate", "--world", str(EXAMPLE), "--iterations", "50", "--json", str(out)]
    assert main(args) == 0
    assert json.loads(out.read_text())["config"]["world"]["name"] == "corridor"
    capsys.readouterr()


@pytest.mark.parametrize(
    "args, message",
    [
        (["--world", "swarm", "--robots", "10001"], "--robots: must be in 1..10,000 in the swarm world"),
        (["--world", "swarm", "--treasures", "2"], "--treasures must be 5 or left out, got 2"),
        (["--world", "moon"], "unknown world 'moon': a preset (authors, swarm) or a TOML file"),
        (["--world", str(EXAMPLE), "--treasures", "9"], "world 'corridor' has 5 treasures; --treasures: must be in 1..5"),
    ],
)  # fmt: skip
def test_simulate_world_errors_are_one_line(
    args: list[str], message: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["simulate", "--iterations", "5", *args]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1 and "Traceback" not in err


def test_a_bad_world_file_exits_2_with_one_line(tmp_path: Path) -> None:
    f = tmp_path / "bad.toml"
    f.write_text(GOOD.replace("[1.0, 0.5]]", "[1.0, 0.5], [3.0, 0.0]]"))
    p = subprocess.run(
        [sys.executable, "-m", "mrtm", "simulate", "--world", str(f), "--iterations", "5"],
        capture_output=True,
        text=True,
    )
    assert p.returncode == 2 and p.stdout == ""
    assert p.stderr.count("\n") == 1 and "Traceback" not in p.stderr
    assert f"world file {f}: treasures[2] (3, 0) is outside the arena" in p.stderr


def test_render_draws_the_worlds_arena(tmp_path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from mrtm.reference_impl.render import draw_arena

    w = World.swarm(40)
    fig, ax = plt.subplots()
    draw_arena(ax, w.layout(), w)
    assert ax.get_xlim() == w.arena_x and ax.get_ylim() == w.arena_y
    plt.close(fig)
