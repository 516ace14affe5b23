"""The browser explorer (issue 13): its views are the model's run, its server answers
them, and a real headless Chromium draws them.

The browser tests skip, with the reason, where no Chromium is installed (``.ci/run``
installs Debian's ``chromium`` with apt where it can).  They load a view by its URL
(``#step=K``, ``#path=...``: what the page's buttons set) and read the DOM the page
built (``chromium --headless --dump-dom``)."""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import threading
import urllib.error
import urllib.request
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from conftest import warn_if_sigint_is_off

from mrtm.cli import main
from mrtm.model import ConfigError, Model, get_profile
from mrtm.properties.check import scenarios
from mrtm.tools.explorer import Explorer, serve, static_file
from mrtm.traces.corpus import corpus_dir, load_corpus_manifest
from mrtm.traces.format import describe_action, load_trace
from mrtm.traces.replay import replay, trace_profile
from mrtm.traces.text import belief_rows, cell
from mrtm.traces.views import parse_path, scenario_view, trace_view

CHROMIUM = next(
    (p for p in (shutil.which(x) for x in ("chromium", "chromium-browser", "google-chrome")) if p),
    None,
)
needs_browser = pytest.mark.skipif(
    CHROMIUM is None, reason="no Chromium (Debian: apt-get install chromium)"
)
CORPUS = sorted(p.name for p in corpus_dir().glob("*.json") if p.name != "manifest.json")
SCENARIOS = {s.scenario.name: s for s in scenarios()}


def _trace_explorer(name: str) -> Explorer:
    trace = load_trace(corpus_dir() / name)
    return Explorer(trace_profile(trace), trace=trace)


def _scenario_explorer(name: str, profile: str = "sound") -> Explorer:
    s = SCENARIOS[name]
    return Explorer(get_profile(profile), scenario=s.scenario, threshold=s.threshold)


@pytest.fixture
def server(request: pytest.FixtureRequest) -> Iterator[Any]:
    """A running server for the explorer the test passes (indirect parametrisation)."""
    srv = serve(request.param, 0)
    thread = threading.Thread(target=srv.serve_forever, daemon=True)
    thread.start()
    try:
        yield srv
    finally:
        srv.shutdown()
        srv.server_close()


def _url(srv: Any, rest: str = "") -> str:
    return f"http://127.0.0.1:{srv.server_address[1]}/{rest}"


def _get(url: str) -> tuple[int, Any]:
    try:
        with urllib.request.urlopen(url, timeout=60) as r:
            return r.status, json.loads(r.read())
    except urllib.error.HTTPError as e:
        return e.code, json.loads(e.read())


def _dom(url: str) -> str:
    assert CHROMIUM is not None
    r = subprocess.run(
        [CHROMIUM, "--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage",
         "--virtual-time-budget=10000", "--dump-dom", url],
        capture_output=True, text=True, timeout=120, check=False,
    )  # fmt: skip
    assert r.returncode == 0, r.stderr[-2000:]
    return r.stdout


def _cells(dom: str) -> list[list[str]]:
    table = dom[dom.index('id="beliefs"') :]
    table = table[: table.index("</table>")]
    rows = re.findall(r"<tr><th>robot \d+</th>(.*?)</tr>", table)
    return [[re.sub(r"<.*?>", "", c).removesuffix(" *") for c in re.findall(r"<td.*?</td>", row)]
            for row in rows]  # fmt: skip


# ------------------------------------------------------------------- the views


@pytest.mark.parametrize("name", CORPUS)
def test_every_corpus_trace_has_a_view_that_is_its_replay(name: str) -> None:
    trace = load_trace(corpus_dir() / name)
    rep = replay(trace)
    view = trace_view(rep, Model(trace.params, trace_profile(trace)))
    assert len(view["steps"]) == len(rep.actions) + 1 == len(rep.states)
    rows = belief_rows(rep)
    assert [s["cells"] for s in view["steps"]] == [r["cells"] for r in rows]
    assert [s["wrong"] for s in view["steps"]] == [r["disagree"] for r in rows]
    marked = [k for k, s in enumerate(view["steps"]) if s["first_violation"]]
    if rep.violated_at is not None and rep.violated_at >= 0:
        assert marked == [rep.violated_at + 1]
        assert trace.property in view["steps"][rep.violated_at + 1]["violated"]
    json.dumps(view)  # plain data


def test_a_step_shows_what_it_changed_and_an_exchange_its_two_schedules() -> None:
    view = _trace_explorer("printed-no_double_pick.json").view({})
    last = view["steps"][-1]
    assert last["action"] == "Exchange(0, 1)" and last["violated"] == ["no_double_pick"]
    before = view["steps"][-2]
    changed = [
        (r, m) for r in range(2) for m in range(2) if before["cells"][r][m] != last["cells"][r][m]
    ]
    assert changed == [(r, m) for r in range(2) for m in range(2) if last["changed"][r][m]]
    ex = last["exchange"]
    assert ex["robots"] == [0, 1] and len(ex["slots"]) == 2
    slot = ex["slots"][1]
    assert [c["cell"] for c in slot["before"]] == [before["cells"][0][1], before["cells"][1][1]]
    assert [c["cell"] for c in slot["after"]] == [last["cells"][0][1], last["cells"][1][1]]


@pytest.mark.parametrize("name", sorted(SCENARIOS))
def test_a_scenario_view_follows_the_chosen_actions_in_the_model(name: str) -> None:
    s = SCENARIOS[name]
    model = Model(s.scenario.params, get_profile("sound"))
    state = model.init_states()[0]
    path = [0, 1, 0, 2, 0]  # Tick, then what the state offers
    view = scenario_view(model, state, path, s.threshold, name)
    for k, choice in enumerate(path):
        state = model.step(state, model.enabled(state)[choice])
        assert view["steps"][k + 1]["clock"] == state.clock
    assert view["enabled"] == [describe_action(a) for a in model.enabled(state)]
    assert view["steps"][-1]["cells"][0][0] == cell(state.own(0))


def test_a_bad_path_is_one_line() -> None:
    with pytest.raises(ConfigError, match="expected action indices"):
        parse_path("0.x.1")
    ex = _scenario_explorer("pair")
    with pytest.raises(
        ConfigError, match=r"path step 1: action 99 is not enabled there \(0\.\.\d+\)"
    ):
        ex.view({"path": "0.99"})


def test_replaying_as_another_rule_says_where_the_beliefs_diverge() -> None:
    view = _trace_explorer("printed-no_double_pick.json").view({"as": "sound"})
    assert view["profile"] == "sound" and view["compared_with"] == "printed"
    k = view["diverges_at"]
    own = _trace_explorer("printed-no_double_pick.json").view({})
    assert k is not None and own["steps"][k]["cells"] != view["steps"][k]["cells"]
    assert all(own["steps"][j]["cells"] == view["steps"][j]["cells"] for j in range(k))
    with pytest.raises(ConfigError, match="available="):
        _trace_explorer("printed-no_double_pick.json").view({"as": "nope"})


# ------------------------------------------------------------------ the server


@pytest.mark.parametrize("server", [_trace_explorer("printed-no_double_pick.json")], indirect=True)
def test_the_server_answers_views_and_errors_as_json(server: Any) -> None:
    status, view = _get(_url(server, "api/view"))
    assert status == 200 and view["mode"] == "trace" and view["violated_at"] == 8
    status, err = _get(_url(server, "api/view?as=nope"))
    assert status == 400 and "available=" in err["error"] and "\n" not in err["error"]
    status, err = _get(_url(server, "nothing-here"))
    assert status == 404
    with urllib.request.urlopen(_url(server), timeout=10) as r:
        assert r.headers["Content-Type"].startswith("text/html") and b"app.js" in r.read()


def test_the_page_loads_nothing_from_the_internet() -> None:
    for name in ("index.html", "app.js", "app.css"):
        text = static_file(name).decode()
        urls = re.findall(r"(?:https?:)?//[\w.-]+\.\w+", text)
        assert urls == ["http://www.w3.org"] * len(urls), (name, urls)  # the SVG namespace only


def test_cli_errors_are_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["explore", "--no-browser"]) == 2
    assert "give a TRACE to step through" in capsys.readouterr().err
    assert main(["explore", str(tmp_path / "none.json"), "--no-browser"]) == 2
    assert "none.json" in capsys.readouterr().err
    trace = str(corpus_dir() / "printed-no_double_pick.json")
    assert main(["explore", trace, "--scenario", "pair", "--no-browser"]) == 2
    assert "not both" in capsys.readouterr().err
    assert main(["explore", "--scenario", "pair", "--profile", "nope", "--no-browser"]) == 2
    assert "available=" in capsys.readouterr().err
    busy = serve(_trace_explorer("printed-no_double_pick.json"), 0)
    try:
        port = str(busy.server_address[1])
        assert main(["explore", trace, "--port", port, "--no-browser"]) == 2
        err = capsys.readouterr().err
        assert f"--port {port}" in err and len(err.strip().splitlines()) == 1
    finally:
        busy.server_close()


# ----------------------------------------------------------------- the browser

BROWSER_TRACES = [
    "printed-no_double_pick.json",
    "printed-no_permanent_deadlock.json",  # a lasso
    "authors-merge_associative.json",  # a merge law, reached by a run of three robots
]


@needs_browser
@pytest.mark.parametrize(
    "server", [_trace_explorer(n) for n in BROWSER_TRACES], indirect=True, ids=BROWSER_TRACES
)
def test_chromium_draws_the_trace_step_by_step(server: Any) -> None:
    view = server.explorer.view({})
    steps = view["steps"]
    at = view["violated_at"]
    shown = [0, len(steps) - 1] + ([at + 1] if at is not None and at >= 0 else [])
    for k in sorted(set(shown)):
        dom = _dom(_url(server, f"#step={k}"))
        assert f'data-step="{k}"' in dom
        assert _cells(dom) == steps[k]["cells"]
        changed = re.findall(r'class="[^"]*changed[^"]*" data-r="(\d)" data-s="(\d)"', dom)
        expect = [(str(r), str(m)) for r, row in enumerate(steps[k]["changed"])
                  for m, c in enumerate(row) if c]  # fmt: skip
        assert changed == expect
        if at is not None and k == at + 1:
            assert f"violated here: {view['property']}" in dom and "first violation" in dom
        else:
            assert '<p id="violation" hidden=""' in dom


@needs_browser
@pytest.mark.parametrize(
    "server", [_scenario_explorer(n) for n in sorted(SCENARIOS)], indirect=True,
    ids=sorted(SCENARIOS),
)  # fmt: skip
def test_chromium_offers_the_enabled_actions_of_a_scenario(server: Any) -> None:
    view = server.explorer.view({"path": "0.1"})
    dom = _dom(_url(server, "#path=0.1"))
    buttons = re.findall(r'<button data-index="(\d+)">(.*?)</button>', dom)
    assert [b for _, b in buttons] == view["enabled"]
    assert _cells(dom) == view["steps"][-1]["cells"]
    assert 'data-mode="scenario"' in dom


@pytest.mark.slow
@needs_browser
@pytest.mark.parametrize("name", CORPUS)
def test_chromium_draws_every_corpus_trace(name: str) -> None:
    ex = _trace_explorer(name)
    srv = serve(ex, 0)
    thread = threading.Thread(target=srv.serve_forever, daemon=True)
    thread.start()
    try:
        view = ex.view({})
        k = len(view["steps"]) - 1
        dom = _dom(_url(srv, f"#step={k}"))
        assert _cells(dom) == view["steps"][k]["cells"]
    finally:
        srv.shutdown()
        srv.server_close()


def test_the_corpus_manifest_names_the_traces_the_explorer_is_tested_on() -> None:
    names = {e["file"] for e in load_corpus_manifest()["entries"]}
    assert set(BROWSER_TRACES) <= names


def test_find_from_here_gives_the_shortest_path_to_a_violation() -> None:
    """The scenario page's button: breadth first from the state shown, a count budget.
    printed double-picks four actions from the start; from two actions in, the found
    path extends those two; sound breaks no safety property within the budget."""
    ex = _scenario_explorer("pair", "printed")
    found = ex.find({})
    assert found == {"found": True, "path": found["path"], "property": "no_double_pick"}
    view = ex.view({"path": ".".join(map(str, found["path"]))})
    assert view["steps"][-1]["violated"] == ["no_double_pick"]
    assert all("no_double_pick" not in s["violated"] for s in view["steps"][:-1])
    later = ex.find({"path": ".".join(map(str, found["path"][:2]))})
    assert later["path"][:2] == found["path"][:2] and len(later["path"]) == len(found["path"])
    sound = _scenario_explorer("pair", "sound").find({})
    assert sound == {"found": False, "states": 20_000, "exhausted": False}
    with pytest.raises(ConfigError, match="from a scenario"):
        _trace_explorer("printed-no_double_pick.json").find({})


@pytest.mark.parametrize("server", [_scenario_explorer("pair")], indirect=True)
def test_a_bad_request_to_find_is_one_line(server: Any) -> None:
    status, err = _get(_url(server, "api/find?properties=nope"))
    assert status == 400 and "available=" in err["error"] and "\n" not in err["error"]
    status, err = _get(_url(server, "api/find?path=0.99"))
    assert status == 400 and "path step 1" in err["error"]


def test_the_command_offers_every_checker_scenario() -> None:
    # written out in the parser, which must not load the checkers to build --help
    from mrtm.tools.commands import SCENARIO_NAMES

    assert sorted(SCENARIO_NAMES) == sorted(SCENARIOS)


def test_ctrl_c_stops_the_server_cleanly() -> None:
    import signal
    import sys

    trace = str(corpus_dir() / "printed-no_double_pick.json")
    from pathlib import Path

    terminal = str(Path(__file__).parent / "data" / "as_from_a_terminal.py")
    warn_if_sigint_is_off()
    p = subprocess.Popen(
        [sys.executable, terminal, "explore", trace, "--no-browser", "--port", "0"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    assert p.stdout is not None
    line = p.stdout.readline()  # printed once the port is bound
    url = re.search(r"http://127\.0\.0\.1:\d+/", line)
    assert url is not None, line
    status, view = _get(url.group(0) + "api/view")
    assert status == 200 and view["violated_at"] == 8
    p.send_signal(signal.SIGINT)
    _, err = p.communicate(timeout=60)
    assert p.returncode == 130
    assert err.strip().splitlines()[-1] == "mrtm explore: interrupted (what finished is kept)"


def test_the_simulator_world_view_is_the_physical_replay() -> None:
    from mrtm.traces.physical import replay_sim
    from mrtm.traces.views import sim_view

    trace = load_trace(corpus_dir() / "printed-no_permanent_deadlock.json")
    rep = replay_sim(trace, 150)
    view = sim_view(rep)
    assert view["world"] == "sim" and len(view["steps"]) == len(rep.tick_states)
    poses = rep.run.poses
    k = len(view["steps"]) // 2
    assert view["steps"][k]["poses"] == [
        [float(poses[k][0, r]), float(poses[k][1, r])] for r in range(2)
    ]
    # violated during iteration j: marked on the state after it (as the text replay does)
    assert [s["first_violation"] for s in view["steps"]].index(True) == rep.violated_iteration + 1
    kinds = [p["kind"] for p in view["arena"]["places"]]
    assert kinds.count("treasure") == rep.run.config.params.n_treasures
    assert kinds.count("charger") == rep.run.config.params.n_chargers


@needs_browser
def test_chromium_draws_the_arena_of_a_simulated_run() -> None:
    trace = load_trace(corpus_dir() / "printed-no_permanent_deadlock.json")
    ex = Explorer(trace_profile(trace), trace=trace, world="sim", iterations=150)
    srv = serve(ex, 0)
    threading.Thread(target=srv.serve_forever, daemon=True).start()
    try:
        view = ex.view({})
        k = view["violated_at"] + 1
        dom = _dom(_url(srv, f"#step={k}"))
        assert 'data-world="sim"' in dom and _cells(dom) == view["steps"][k]["cells"]
        assert len(re.findall(r"data-robot=", dom)) == 2
        assert "violated here: no_permanent_deadlock" in dom
    finally:
        srv.shutdown()
        srv.server_close()


def test_world_sim_refuses_what_it_cannot_rerun(capsys: pytest.CaptureFixture[str]) -> None:
    law = str(corpus_dir() / "authors-merge_idempotent.json")  # no actions: no run
    assert main(["explore", law, "--world", "sim", "--no-browser"]) == 2
    assert "a run to re-run" in capsys.readouterr().err
    assert main(["explore", "--scenario", "pair", "--world", "sim", "--no-browser"]) == 2
    assert "give one" in capsys.readouterr().err


def test_a_user_rule_trace_is_explored_with_its_rule_named(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    rule = "mrtm.properties.examples:farther_keeps"
    argv = ["check", "--rule", rule, "--properties", "no_double_pick", "--budget", "10"]
    main([*argv, "--traces", str(tmp_path)])
    (path,) = tmp_path.glob("*.json")
    capsys.readouterr()
    assert main(["explore", str(path), "--no-browser"]) == 2  # a file never imports a module
    assert f"pass --rule {rule}" in capsys.readouterr().err
    import argparse

    from mrtm.tools.commands import explorer_of

    args = argparse.Namespace(trace=str(path), rule=rule, profile=None, scenario=None,
                              world="model", iterations=300)  # fmt: skip
    view = explorer_of(args).view({})
    assert view["profile"] == "farther_keeps" and view["verdict"] == "violated"
    assert "no_double_pick" in view["steps"][view["violated_at"] + 1]["violated"]


@pytest.mark.parametrize("server", [_trace_explorer("printed-no_double_pick.json")], indirect=True)
def test_the_server_refuses_other_hosts_and_reports_its_own_bugs(server: Any, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    req = urllib.request.Request(_url(server, "api/view"), headers={"Host": "evil.example:80"})
    try:
        urllib.request.urlopen(req, timeout=10)
        raise AssertionError("a request for another host was answered")
    except urllib.error.HTTPError as e:
        assert e.code == 403

    def broken(query):  # type: ignore[no-untyped-def]
        raise KeyError("boom")

    monkeypatch.setattr(server.explorer, "view", broken)
    status, err = _get(_url(server, "api/view"))
    assert status == 500 and "internal error" in err["error"] and "boom" in err["error"]


def test_find_never_returns_a_path_the_page_cannot_show(monkeypatch) -> None:  # type: ignore[no-untyped-def]
    from mrtm.traces import views

    ex = _scenario_explorer("pair", "printed")
    needed = len(ex.find({})["path"])
    monkeypatch.setattr(views, "MAX_PATH", needed - 1)
    assert ex.find({}) == {"found": False, "states": ex.find({})["states"], "exhausted": False}
    monkeypatch.setattr(views, "MAX_PATH", needed)
    assert ex.find({})["found"]
