"""``mrtm explore``: the browser explorer, a small local web app.

The server is the standard library's (:class:`http.server.ThreadingHTTPServer`) on
127.0.0.1 only; the page (``explorer_static/``: one HTML file, one script, one style
sheet, shipped with the package) loads nothing from the internet.  It asks
``/api/view`` for the data of :mod:`mrtm.traces.views` and draws it; every view is
named by the page's URL (``#step=12``, ``#path=0.3.1``, ``&as=sound``), so a link
shows the same state to anyone running the same command.

An :class:`Explorer` is what is being explored: a replayed trace, or a checker
scenario's initial state under a rule.  Its methods answer the API with plain data
(and raise :class:`~mrtm.model.ConfigError` for a bad request, which the handler
turns into a 400 with the one-line message).
"""

from __future__ import annotations

import json
import threading
from dataclasses import dataclass, field
from http import HTTPStatus
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from importlib import resources
from typing import Any
from urllib.parse import parse_qs, urlsplit

from mrtm.model import ConfigError, MrtmError, Profile

_STATIC = {
    "/": ("index.html", "text/html; charset=utf-8"),
    "/index.html": ("index.html", "text/html; charset=utf-8"),
    "/app.js": ("app.js", "text/javascript; charset=utf-8"),
    "/app.css": ("app.css", "text/css; charset=utf-8"),
}


def static_file(name: str) -> bytes:
    return resources.files("mrtm.tools").joinpath("explorer_static", name).read_bytes()


@dataclass
class Explorer:
    """What the page explores: ``trace`` (a loaded trace and its rule) or a scenario."""

    profile: Profile
    trace: Any = None  # mrtm.traces.format.Trace
    scenario: Any = None  # mrtm.properties.iteration.Scenario
    threshold: int | None = None
    rule: str | None = None  # the --rule a user-rule trace was made with (module:attr)
    world: str = "model"  # a trace replayed in the model, or re-run in the simulator
    iterations: int = 300  # the simulated run's length (world "sim")
    _cache: dict[str, dict[str, Any]] = field(default_factory=dict)
    _lock: threading.Lock = field(default_factory=threading.Lock)

    def view(self, query: dict[str, str]) -> dict[str, Any]:
        query = {k: query[k] for k in ("as", "path") if k in query}  # junk: no new entry
        key = json.dumps(sorted(query.items()))
        with self._lock:  # views are pure: computed once, then served from memory
            found = self._cache.get(key)
            if found is None:
                found = self._cache[key] = self._view(query)
                if len(self._cache) > 256:
                    self._cache.pop(next(iter(self._cache)))
            return found

    def _view(self, query: dict[str, str]) -> dict[str, Any]:
        from mrtm.model import Model, get_profile, profile_names
        from mrtm.traces.replay import replay
        from mrtm.traces.views import first_divergence, parse_path, scenario_view, trace_view

        if self.trace is not None and self.world == "sim":
            from mrtm.traces.physical import replay_sim
            from mrtm.traces.views import sim_view

            if query.get("as"):
                raise ConfigError("'replay as' replays in the model world (without --world sim)")
            view = sim_view(replay_sim(self.trace, self.iterations))
            view["profiles"] = profile_names()
            return view
        if self.trace is not None:
            rep = replay(self.trace, self.profile, rule=self.rule)
            view = trace_view(rep, Model(self.trace.params, self.profile))
            other = query.get("as")
            if other:
                if other not in profile_names():
                    raise ConfigError(f"unknown profile {other!r}; available={profile_names()}")
                alt = replay(self.trace, get_profile(other), rule=self.rule)
                alt_view = trace_view(alt, Model(self.trace.params, get_profile(other)))
                alt_view["compared_with"] = view["profile"]
                alt_view["diverges_at"] = first_divergence(view, alt_view)
                view = alt_view
            view["profiles"] = profile_names()
            return view
        assert self.scenario is not None
        model = Model(self.scenario.params, self.profile)
        initial = model.init_states()[0]
        path = parse_path(query.get("path", ""))
        view = scenario_view(model, initial, path, self.threshold, self.scenario.name)
        view["profiles"] = profile_names()
        return view

    def find(self, query: dict[str, str]) -> dict[str, Any]:
        """From the state the page shows, the shortest continuation to a violation
        (:func:`mrtm.traces.views.find_from`; a scenario only: a trace's violation is
        already in it)."""
        from mrtm.model import Model
        from mrtm.traces.views import find_from, parse_path

        if self.scenario is None:
            raise ConfigError("find works from a scenario's state (mrtm explore --scenario)")
        model = Model(self.scenario.params, self.profile)
        props = query.get("properties")
        return find_from(
            model,
            model.init_states()[0],
            parse_path(query.get("path", "")),
            self.threshold,
            properties=props.split(",") if props else None,
        )


def make_handler(explorer: Explorer) -> type[BaseHTTPRequestHandler]:
    class Handler(BaseHTTPRequestHandler):
        server_version = "mrtm-explore"

        def log_message(self, format: str, *args: Any) -> None:  # noqa: A002
            pass  # the terminal stays quiet: the URL was printed once

        def _send(self, status: int, body: bytes, kind: str) -> None:
            self.send_response(status)
            self.send_header("Content-Type", kind)
            self.send_header("Content-Length", str(len(body)))
            self.send_header("Cache-Control", "no-store")
            self.end_headers()
            self.wfile.write(body)

        def _json(self, status: int, data: Any) -> None:
            self._send(status, json.dumps(data).encode(), "application/json")

        def do_GET(self) -> None:  # noqa: N802 (http.server's name)
            port = self.server.server_address[1]
            if self.headers.get("Host") not in (f"127.0.0.1:{port}", f"localhost:{port}"):
                # another site's page, its name re-pointed at this machine (DNS
                # rebinding), must not read the views or start searches
                self._json(HTTPStatus.FORBIDDEN, {"error": "this server answers 127.0.0.1 only"})
                return
            url = urlsplit(self.path)
            query = {k: v[-1] for k, v in parse_qs(url.query).items()}
            try:
                if url.path in _STATIC:
                    name, kind = _STATIC[url.path]
                    self._send(HTTPStatus.OK, static_file(name), kind)
                elif url.path == "/api/view":
                    self._json(HTTPStatus.OK, explorer.view(query))
                elif url.path == "/api/find":
                    self._json(HTTPStatus.OK, explorer.find(query))
                else:
                    self._json(HTTPStatus.NOT_FOUND, {"error": f"no such page: {url.path}"})
            except (MrtmError, ValueError) as exc:
                self._json(HTTPStatus.BAD_REQUEST, {"error": str(exc)})
            except (BrokenPipeError, ConnectionResetError):
                pass  # the page went away
            except Exception as exc:  # a bug: the page says so instead of hanging
                self._json(HTTPStatus.INTERNAL_SERVER_ERROR,
                           {"error": f"internal error (a bug in mrtm: please report it): {exc!r}"})  # fmt: skip

    return Handler


def serve(explorer: Explorer, port: int = 0) -> ThreadingHTTPServer:
    """A server for ``explorer`` on 127.0.0.1 (``port`` 0: a free one), not started:
    call ``serve_forever`` (the command) or run it in a thread (the tests)."""
    server = ThreadingHTTPServer(("127.0.0.1", port), make_handler(explorer))
    server.daemon_threads = True
    server.explorer = explorer  # type: ignore[attr-defined]
    return server
