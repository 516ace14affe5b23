"""``mrtm sweep``: the design, validation, resumption, and the same rows bit for bit
serially, on a 2-worker LocalCluster and on a hand-started ``dask scheduler`` +
``dask worker`` (issue 11).

The trials are 5 robots x 200 iterations of ``sound`` and ``authors`` (kernels the
suite compiles anyway), milliseconds each: the cost here is Dask's, about a second
to start a cluster and a second per worker process to import mrtm and load its
kernels from the cache.
"""

from __future__ import annotations

import doctest
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
from conftest import warn_if_sigint_is_off

from mrtm.cli import main
from mrtm.model import ConfigError
from mrtm.reference_impl import sweep
from mrtm.reference_impl.sweep import Design, Store, parse_param, run_sweep

PARAMS = ["profile=sound,authors", "expiration=50,off", "iterations=200"]
DESIGN = Design(tuple(parse_param(p) for p in PARAMS), trials=3, seed=7)
CLI = ["--param", PARAMS[0], "--param", PARAMS[1], "--trials", "3", "--seed", "7",
       "--iterations", "200"]  # fmt: skip


@pytest.fixture
def untraced_workers(monkeypatch: pytest.MonkeyPatch) -> None:
    """Worker processes started meanwhile run untraced: coverage's subprocess patch
    would trace Dask's start-up in each (3x slower); the mrtm code they run is the
    serial path's, traced there."""
    for key in [k for k in os.environ if k.startswith("COVERAGE_")]:
        monkeypatch.delenv(key)


@pytest.fixture(scope="module")
def serial(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, list[dict]]:
    table = tmp_path_factory.mktemp("serial") / "s.parquet"
    return table, run_sweep(DESIGN, table)


def test_doctests() -> None:
    result = doctest.testmod(sweep, optionflags=doctest.ELLIPSIS)
    assert result.attempted > 10 and result.failed == 0


def test_params_map_onto_every_simconfig_field() -> None:
    from dataclasses import fields

    from mrtm.reference_impl.config import SimConfig

    names = {f.name for f in fields(SimConfig)} - {"seed", "rule"}
    assert set(sweep.sweepable()) == names  # read from the dataclass: new fields included
    assert parse_param("robots=5,10") == sweep.Axis("n_robots", (5, 10))
    assert parse_param("treasures=2").name == "n_treasures"
    assert parse_param("expiration=off,300").values == (None, 300)
    assert parse_param("range=0.25,1").values == (0.25, 1.0)


@pytest.mark.parametrize(
    ("text", "says"),
    [
        ("foo=1", "unknown parameter 'foo'; available=['profile', "),
        ("robots", "expected NAME=V1,V2"),
        ("robots=5,,6", "an empty value"),
        ("robots=5,5", "a value is given twice"),
        ("robots=five", "expected an integer, got 'five'"),
        ("range=nan", "expected a finite number"),
        ("expiration=soon", "expected an integer or 'off'"),
    ],
)
def test_bad_params_are_one_line(text: str, says: str) -> None:
    with pytest.raises(ConfigError, match=None) as err:
        parse_param(text)
    assert says in str(err.value) and "\n" not in str(err.value)


@pytest.mark.parametrize(
    ("args", "says"),
    [
        (["--param", "robots=5,500"], "sweep cell n_robots=500: n_robots must be"),
        (
            ["--param", "profile=sound", "--param", "robots=5,30"],
            "sweep cell profile=sound n_robots=30: 30 robots are too many for the compiled",
        ),
        (["--param", "profile=sound,nope"], "nope"),
        (["--param", "robots=5", "--param", "robots=6"], "--param n_robots is given twice"),
        (["--param", "robots=5", "--random", "3"], "a random design of 3 cells from a grid of 1"),
        (["--param", "robots=5", "--out", "x.csv"], "give a .parquet file"),
        (["--param", "robots=5", "--scheduler", "localhost"], "expected tcp://HOST:PORT"),
        ([], "give at least one --param"),
    ],
)
def test_usage_errors_exit_2_before_any_work(
    args: list[str], says: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = ["--out", str(tmp_path / "t.parquet")] if "--out" not in args else []
    where = [] if "--scheduler" in args else ["--serial"]
    assert main(["sweep", *args, *out, *where]) == 2
    err = capsys.readouterr().err
    assert says in err and err.count("\n") == 1
    assert not list(tmp_path.iterdir())  # nothing ran, nothing was written


def test_unwritable_output_is_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "file").write_text("")
    assert main(["sweep", *CLI, "--serial", "--out", str(tmp_path / "file" / "t.parquet")]) == 2
    assert "is a file, not a folder" in capsys.readouterr().err


def test_a_scheduler_that_does_not_answer(capsys: pytest.CaptureFixture[str]) -> None:
    port = _free_port()
    args = ["--connect-tries", "2", "--connect-timeout", "0.3", "--out", "/tmp/never.parquet"]
    start = time.monotonic()
    assert main(["sweep", *CLI, "--scheduler", f"tcp://127.0.0.1:{port}", *args]) == 2
    err = capsys.readouterr().err
    assert "no Dask scheduler answered (2 tries of 0.3 s" in err and err.count("\n") == 2
    assert time.monotonic() - start < 10
    assert not Path("/tmp/never.parquet").exists()


def test_serial_rows(serial: tuple[Path, list[dict]]) -> None:
    table, rows = serial
    assert [(r["cell"], r["trial"]) for r in rows] == [(c, k) for c in range(4) for k in range(3)]
    assert {r["seed"] for r in rows} == {7, 8, 9}
    assert [r["expiration"] for r in rows[:6]] == [50] * 3 + [None] * 3
    from mrtm import __version__
    from mrtm.reference_impl.sim import METRICS

    assert all(r["mrtm_version"] == __version__ and set(METRICS) <= set(r) for r in rows)
    design, back = sweep.read_table(table)
    assert back == rows and design["fingerprint"] == DESIGN.fingerprint()
    assert not Store(table).checkpoint.exists()  # gone once the table is written


def test_local_cluster_gives_the_serial_rows_bit_for_bit(
    serial: tuple[Path, list[dict]], tmp_path: Path, untraced_workers: None
) -> None:
    from mrtm.reference_impl import kernels

    table = tmp_path / "d.parquet"
    start = time.monotonic()
    with sweep.cluster(2) as client:
        up = time.monotonic() - start
        # each worker process loads its kernels from this machine's cache folder
        assert set(client.run(lambda: str(kernels.cache_dir())).values()) == {
            str(kernels.cache_dir())
        }
        rows = run_sweep(DESIGN, table, client=client, batch=2)
    took = time.monotonic() - start
    print(f"LocalCluster(2): up in {up:.2f} s, sweep and close {took:.2f} s")
    assert rows == serial[1]
    assert table.read_bytes() == serial[0].read_bytes()


def test_figures(serial: tuple[Path, list[dict]], tmp_path: Path) -> None:
    paths = sweep.plot_sweep(serial[1], DESIGN, tmp_path / "s.parquet")
    assert [p.name for p in paths] == [f"s.{m}.png" for m in sweep_metrics()]
    assert all(p.stat().st_size > 10_000 for p in paths)
    none = Design((parse_param("iterations=50"),), trials=1)
    assert sweep.plot_sweep(run_sweep(none, tmp_path / "n.parquet"), none, tmp_path / "n") == []


def sweep_metrics() -> tuple[str, ...]:
    from mrtm.reference_impl.sweep import sweep_metrics as columns

    return columns()


def test_resume_recomputes_nothing_finished(
    serial: tuple[Path, list[dict]], tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    table = tmp_path / "r.parquet"

    def stop_after(done: int, total: int) -> None:
        if done >= 4:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_sweep(DESIGN, table, batch=2, progress=stop_after)
    log = Store(table).log
    # batches of 2 within a cell of 3 trials: 2 + 1 + 2 finished when it stopped
    assert len(log.read_text().splitlines()) == 5 and not table.exists()
    with log.open("a") as f:
        f.write('{"cell": 3, "tri')  # torn by the interruption
    ran: list[tuple[int, int]] = []
    real = sweep.run_trial
    monkeypatch.setattr(sweep, "run_trial", lambda t: ran.append((t.cell, t.trial)) or real(t))
    said: list[str] = []
    rows = run_sweep(DESIGN, table, batch=2, say=said.append)
    assert said == [f"resumed 5 of 12 trials from {table}"]
    assert len(ran) == 7 and (0, 0) not in ran
    assert rows == serial[1] and table.read_bytes() == serial[0].read_bytes()
    ran.clear()
    assert run_sweep(DESIGN, table) == rows and ran == []  # a finished table: nothing to do
    other = Design(DESIGN.axes, trials=4, seed=7)
    with pytest.raises(ConfigError, match="made by another sweep design"):
        run_sweep(other, table)


def test_random_design_is_seeded() -> None:
    grid = Design((parse_param("robots=1,2,3,4,5"), parse_param("range=0.25,0.5,1")))
    a = Design(grid.axes, sample=4, sample_seed=3)
    assert a.cells() == Design(grid.axes, sample=4, sample_seed=3).cells()
    assert len(a.cells()) == 4 and set(a.cells()) < set(grid.cells())
    assert a.fingerprint() != Design(grid.axes, sample=4, sample_seed=4).fingerprint()


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def test_cli_default_local_cluster_and_a_hand_started_scheduler(
    serial: tuple[Path, list[dict]],
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    untraced_workers: None,
) -> None:
    # the default: a LocalCluster (of the CPU count's workers)
    start = time.monotonic()
    assert main(["sweep", *CLI, "--out", str(tmp_path / "local.parquet"), "--no-plot"]) == 0
    local_s = time.monotonic() - start
    assert "on a LocalCluster of" in capsys.readouterr().err
    assert (tmp_path / "local.parquet").read_bytes() == serial[0].read_bytes()
    # `dask scheduler` + `dask worker`, started by hand on localhost
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    dask = [sys.executable, "-m"]
    quiet = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL}
    start = time.monotonic()
    scheduler = subprocess.Popen(
        [*dask[:2], "distributed.cli.dask_scheduler", "--host", "127.0.0.1", "--port",
         str(port), "--no-dashboard"], **quiet,
    )  # fmt: skip
    worker = subprocess.Popen(
        [*dask[:2], "distributed.cli.dask_worker", address, "--nworkers", "1", "--nthreads", "1",
         "--no-dashboard"], **quiet,
    )  # fmt: skip
    try:
        table = str(tmp_path / "c.parquet")
        assert main(["sweep", *CLI, "--scheduler", address, "--out", table]) == 0
        assert f"on the Dask cluster at {address}" in capsys.readouterr().err
        assert (tmp_path / "c.parquet").read_bytes() == serial[0].read_bytes()
        assert len(list(tmp_path.glob("c.*.png"))) == len(sweep_metrics())
    finally:
        for p in (worker, scheduler):  # ours, by their handles
            p.terminate()
        for p in (worker, scheduler):
            try:
                p.wait(10)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
    print(
        f"CLI LocalCluster {local_s:.2f} s; hand-started cluster {time.monotonic() - start:.2f} s"
    )


def test_ctrl_c_keeps_finished_trials_and_exits_130(tmp_path: Path, untraced_workers: None) -> None:
    table = tmp_path / "i.parquet"
    big = ["--param", "profile=sound,authors", "--param", "expiration=50,100,off",
           "--trials", "2000", "--iterations", "200", "--workers", "1", "--batch", "1"]  # fmt: skip
    warn_if_sigint_is_off()
    terminal = str(Path(__file__).parent / "data" / "as_from_a_terminal.py")
    run = subprocess.Popen(
        [sys.executable, terminal, "sweep", *big, "--out", str(table), "--no-plot"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,  # its own group, as a terminal's Ctrl-C reaches
    )
    log = Store(table).log
    # Ctrl-C once trials are coming in (a worker's first kernels may compile for a
    # while on a cold cache, and one pressed while workers start can be lost)
    deadline = time.monotonic() + 300
    while time.monotonic() < deadline and run.poll() is None:
        if log.exists() and len(log.read_text().splitlines()) >= 40:
            break
        time.sleep(0.05)
    assert log.exists() and len(log.read_text().splitlines()) >= 40, run.poll()
    os.killpg(run.pid, signal.SIGINT)
    out, err = run.communicate(timeout=60)
    assert run.returncode == 130, err
    assert err.endswith("mrtm sweep: interrupted (what finished is kept)\n")
    assert "Traceback" not in err  # the workers stay quiet: Ctrl-C is the client's
    kept = len(log.read_text().splitlines())
    assert 40 <= kept < 12000 and not table.exists()
