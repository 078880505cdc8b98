"""The live run's page: Drake's Meshcat page that explains itself.

:class:`LivePage` serves, on a port of its own, Drake's own Meshcat page
(``meshcat.html`` and ``meshcat.js`` of the pydrake wheel) with five changes: the
controls panel starts open; a help box lists the keys and the gamepad mapping of
:mod:`drake_flowfield.robot.live`'s controls; a status line shows the simulated
time and the achieved realtime rate; a line below it the run's last event (a
grasp, Correct, what a correction's release did: :meth:`LivePage.note`); and when
the run ends the page says so, how it ended and what was written, instead of
"No connection to server". The page polls ``/status`` (JSON) every
:data:`POLL_PERIOD`; :meth:`LivePage.update` sets what it shows.

The 3-D scene, the controls and the connection are Meshcat's own: the page
opens a WebSocket to the Meshcat server, as Drake's page does.
"""

from __future__ import annotations

import html
import json
import threading
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

from drake_flowfield.robot.live import (BUTTONS, GAMEPAD_CORRECT, GAMEPAD_GRASP,
                                        GAMEPAD_RELEASE, SLIDERS)

__all__ = ["POLL_PERIOD", "LivePage", "help_lines", "page_html"]

#: How often the page asks for the status [s].
POLL_PERIOD = 0.5

_KEY_NAMES = {"KeyS": "S", "KeyW": "W", "KeyG": "G", "KeyR": "R", "KeyC": "C",
              "ArrowLeft": "←",
              "ArrowRight": "→", "ArrowUp": "↑", "ArrowDown": "↓"}


def help_lines(step: float = 0.005, gamepad_speed: float = 0.2) -> list:
    """The page's help: one line per control, from the controls' own tables."""
    lines = []
    for name, _, down, up in SLIDERS:
        lines.append(f"{_KEY_NAMES.get(down, down)} / {_KEY_NAMES.get(up, up)}: the target's "
                     f"{name.split()[1]} - / + {step * 1000:g} mm a press (or its slider "
                     f"{name!r})")
    for key in ("grasp", "release", "correct", "stop"):
        name, code = BUTTONS[key]
        how = f"{_KEY_NAMES.get(code, code)} or " if code else ""
        lines.append(f"{how}the button {name}: " + {
            "grasp": "the hand closes on the pen tip where it is",
            "release": "the hand lets go",
            "correct": "the next grasp corrects the skill: guide the tip along a better "
                       "stretch of it, release, and the skill is refined there (a grasp "
                       "that leaves the skill's region is a pull and changes nothing)",
            "stop": "ends the run and writes its file"}[key])
    lines.append(f"Gamepad: left stick moves the target in y and z, right stick in x (up to "
                 f"{gamepad_speed:g} m/s); button {GAMEPAD_GRASP} grasps, button "
                 f"{GAMEPAD_RELEASE} releases, button {GAMEPAD_CORRECT} is Correct")
    lines.append("With no browser connected the hand lets go.")
    return lines


_INJECT = """
<div id="live-help">
  <b>drake-flowfield live</b>: you are the hand.
  <ul>%(help)s</ul>
  <div id="live-status">waiting for the simulation</div>
  <div id="live-note"></div>
</div>
<style>
  #live-help { position: fixed; left: 8px; bottom: 8px; max-width: 32em; z-index: 10;
    background: rgba(255, 255, 255, 0.88); font: 13px sans-serif; padding: 6px 10px;
    border-radius: 4px; }
  #live-help ul { margin: 4px 0; padding-left: 1.2em; }
  #live-status { font-weight: bold; }
  #live-note { color: #1a5e2a; }
  #status-message.live-ended { background: #ffe9b0; color: #222; }
</style>
<script>
  // The controls open, as a new user needs them.
  viewer.gui.open();
  (function() {
    var seen = null;
    function show(status) {
      var line = document.getElementById("live-status");
      if (status.state === "running") {
        line.textContent = "running: t = " + status.sim_time.toFixed(1) +
          " s, achieved realtime rate " + status.realtime_rate.toFixed(2);
      } else {
        line.textContent = status.message;
      }
      document.getElementById("live-note").textContent = status.note || "";
      if (status.state === "ended") {
        do_reconnect = false;
        status_dom.textContent = status.message;
        status_dom.className = "live-ended";
        status_dom.style.display = "block";
      }
    }
    function poll() {
      fetch("/status", {cache: "no-store"}).then(r => r.json()).then(status => {
        seen = status;
        show(status);
        if (status.state !== "ended") setTimeout(poll, %(poll_ms)d);
      }).catch(() => {
        if (seen === null || seen.state !== "ended") {
          show({state: "ended", message: "The live run is over: its command is no longer " +
                "running (see its terminal for how it ended and what it wrote)."});
        }
      });
    }
    poll();
  })();
</script>
"""


def page_html(meshcat_url: str, drake_page: str, help_text=None) -> str:
    """Drake's ``meshcat.html`` served beside Meshcat: its WebSocket to ``meshcat_url``,
    the controls open, the help, the status and the end-of-run message (its script,
    ``meshcat.js``, is served beside it)."""
    base = meshcat_url.rstrip("/")
    ws = base.replace("http://", "ws://").replace("https://", "wss://") + "/"
    page = drake_page
    marker = "url = location.toString();"
    if marker not in page or 'src="meshcat.js"' not in page:
        raise RuntimeError("Drake's meshcat.html is not as expected (its script or its "
                           "connection URL)")
    page = page.replace(marker, f"url = {json.dumps(ws)};", 1)
    items = "".join(f"<li>{html.escape(line)}</li>" for line in (help_text or help_lines()))
    inject = _INJECT % {"help": items, "poll_ms": int(POLL_PERIOD * 1000)}
    return page.replace("</body>", inject + "</body>", 1)


def _drake_file(name: str) -> bytes:
    """A file of Drake's Meshcat client (``meshcat.html``, ``meshcat.js``)."""
    from pydrake.common import FindResourceOrThrow

    with open(FindResourceOrThrow(f"drake/geometry/{name}"), "rb") as f:
        return f.read()


class LivePage:
    """Serve the live run's page on ``port`` (0: any free port) beside ``meshcat``.

    Parameters
    ----------
    meshcat : pydrake.geometry.Meshcat
    port : int, optional
        Default: the first free port after Meshcat's (up to 20 tried), else any.
    help_text : list of str, optional
        The help's lines (default: :func:`help_lines`).
    """

    def __init__(self, meshcat, port=None, help_text=None):
        self._html = page_html(meshcat.web_url(), _drake_file("meshcat.html").decode("utf-8"),
                               help_text).encode()
        self._script = _drake_file("meshcat.js")
        self._icon = _drake_file("meshcat.ico")
        self._status = {"state": "waiting", "message": "waiting for the simulation to start",
                        "sim_time": 0.0, "realtime_rate": 0.0, "note": ""}
        self._lock = threading.Lock()
        self._ended_read = threading.Event()
        page = self

        class Handler(BaseHTTPRequestHandler):
            def do_GET(self):
                if self.path.split("?")[0] in ("/", "/index.html"):
                    body, kind = page._html, "text/html; charset=utf-8"
                elif self.path.split("?")[0] == "/meshcat.js":
                    body, kind = page._script, "text/javascript; charset=utf-8"
                elif self.path.split("?")[0] == "/favicon.ico":
                    body, kind = page._icon, "image/x-icon"
                elif self.path.split("?")[0] == "/status":
                    with page._lock:
                        body = json.dumps(page._status).encode()
                        ended = page._status["state"] == "ended"
                    kind = "application/json"
                else:
                    self.send_error(404)
                    return
                self.send_response(200)
                self.send_header("Content-Type", kind)
                self.send_header("Cache-Control", "no-store")
                self.send_header("Content-Length", str(len(body)))
                self.end_headers()
                self.wfile.write(body)
                if self.path.split("?")[0] == "/status" and ended:
                    page._ended_read.set()

            def log_message(self, *args):      # quiet: the command prints what matters
                pass

        meshcat_port = meshcat.port()
        candidates = [port] if port is not None else \
            [p for p in range(meshcat_port + 1, meshcat_port + 21) if p <= 65535] + [0]
        last = None
        for candidate in candidates:
            try:
                self._server = ThreadingHTTPServer(("localhost", candidate), Handler)
                break
            except OSError as err:
                last = err
        else:
            raise OSError(f"the live page cannot listen: {last}")
        self._server.daemon_threads = True
        self._thread = threading.Thread(target=self._server.serve_forever, daemon=True)
        self._thread.start()

    @property
    def url(self) -> str:
        """The page's address."""
        return f"http://localhost:{self._server.server_address[1]}"

    def update(self, state: str, message: str = "", sim_time: float = 0.0,
               realtime_rate: float = 0.0):
        """What the page shows: ``state`` is ``waiting``, ``running`` or ``ended`` (the
        note stays)."""
        with self._lock:
            self._status = {"state": state, "message": message, "sim_time": float(sim_time),
                            "realtime_rate": float(realtime_rate),
                            "note": self._status["note"]}

    def note(self, text: str):
        """The run's last event, shown below the status (e.g. "corrected B over arc
        0.62-0.88, up to 17.7 mm")."""
        with self._lock:
            self._status = dict(self._status, note=str(text))

    def wait_read(self, timeout: float) -> bool:
        """Wait until a browser has read the ``ended`` status, at most ``timeout`` [s];
        whether one has (a page polls every :data:`POLL_PERIOD`, slower while a
        software renderer keeps it busy)."""
        return self._ended_read.wait(timeout)

    def close(self):
        self._server.shutdown()
        self._server.server_close()
