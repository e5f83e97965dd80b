"""A class on one port: the shared (projected) simulation, a sandbox per student, a
presenter lock and scenario codes.

Every browser that connects gets its own :class:`~app.viewer.viewer.Viewer` built on its
viser client handle (``client.scene``, ``client.gui``, ``client.camera``), so its panel,
camera, messages and refusals are its own. At first it shows the shared simulation,
read-only: only a browser that entered the presenter token (printed by ``mcdwa serve``)
may drive it. "Open my own sandbox" gives the browser a private simulation (a copy of the
shared scenario) with its own :class:`~app.viewer.viewer.Driver`, stepped in turn with
every other one by the classroom's one :class:`~app.viewer.viewer.Scheduler` thread (and
every view drawn by its one :class:`~app.viewer.viewer.Drawer` thread); at most one per browser
(its key is kept in the browser's localStorage, so a reload within
:data:`GRACE_S` gets the same sandbox back, and a second tab of the same browser gets
none). A sandbox whose browser left is freed after the grace period.

A scenario link is the page's address with ``?scenario=CODE`` (or ``#CODE``). viser never
tells the server a page's URL, so on connect the server runs a line of JavaScript in the
page (:data:`LINK_JS`, viser's RunJavascriptMessage) that copies the code and the page's
address into the browser's localStorage, where :meth:`Classroom._on_connect` reads them;
the page then drops the code from its address bar, so a reload does not open it again.
"""

from __future__ import annotations

import contextlib
import io
import secrets
import sys
import threading
import time
from collections import OrderedDict
from dataclasses import dataclass
from typing import Any

import viser
from viser import _messages

from .scenario import ScenarioError, apply_scenario, scenario_of
from .state import Playground
from .viewer import DISPLAY_HZ, Drawer, Driver, Scheduler, Viewer

GRACE_S = 30.0  # s a sandbox outlives its browser (a reload gets it back)
MAX_SANDBOXES = 40
SANDBOX_HISTORY = 40  # cycles kept whole per sandbox robot (the shared one keeps 200)
STORAGE_KEY = "mcdwa-sandbox"
LINK_KEY, PAGE_KEY = "mcdwa-link", "mcdwa-page"  # a link's scenario code, the page address
#: Run in each page on connect: the link's code and the page's address into localStorage
#: (under viser's prefix for LocalStorageHandle), then the code out of the address bar.
LINK_JS = """
const prefix = "viser-user:";
const code = new URLSearchParams(window.location.search).get("scenario")
  || window.location.hash.replace(/^#/, "");
localStorage.setItem(prefix + "$LINK", code || "");
localStorage.setItem(prefix + "$PAGE", window.location.origin + window.location.pathname);
if (code) window.history.replaceState(null, "", window.location.pathname);
""".replace("$LINK", LINK_KEY).replace("$PAGE", PAGE_KEY)
MAX_CODES = 500
CODE_ALPHABET = "ABCDEFGHJKMNPQRSTUVWXYZ23456789"  # no 0/O, 1/I/L
#: draw-thread budget: each playing view waits at least this many seconds per playing view
#: between frames, so 30 playing sandboxes share the CPU instead of starving the simulations
DRAW_SECONDS_PER_PLAYING_VIEW = 0.02
#: and the playing views' frames together take at most this share of one core: a view waits
#: the sum of their frame CPU times (Viewer.frame_cpu) divided by it (a busy machine, where
#: a frame's CPU time grows, draws less often; the simulations keep their pace)
DRAW_CPU_SHARE = 0.3
#: s a thread holding the GIL keeps it while another waits (Python's default 5 ms). The
#: simulation thread releases the GIL in every numba kernel (nogil) and then waited up to
#: 5 ms for the draw thread to give it back, several times a cycle
SWITCH_INTERVAL_S = 0.0005
#: s between two (v, ω) figures of a playing view, per playing view (at least
#: FIGURE_SECONDS_PLAYING): a figure and its JPEG are a quarter of a frame's CPU, so 30
#: playing sandboxes redraw theirs every 3 s, 10 or fewer every second
FIGURE_SECONDS_PER_PLAYING_VIEW = 0.1


def _stored(client: Any, key: str) -> str | None:
    """A value of the client's localStorage, None if absent or the page does not answer."""
    try:
        return client.local_storage.get_item(key, timeout=3.0)
    except (RuntimeError, TimeoutError):
        return None


def new_code(taken: Any) -> str:
    while True:
        code = "".join(secrets.choice(CODE_ALPHABET) for _ in range(5))
        if code not in taken:
            return code


@dataclass
class Sandbox:
    """One student's private simulation."""

    key: str  # the secret kept in the browser's localStorage
    playground: Playground
    driver: Driver
    client_id: int | None  # the browser showing it, None since ``left_at``
    left_at: float | None = None


class Classroom:
    """The viser server of ``mcdwa serve``: one view per browser, one shared simulation.

    Parameters
    ----------
    playground : Playground, the shared simulation
    host, port : bind address and port (the only one the class needs)
    presenter_token : str, optional; default a new random token (see :attr:`presenter_token`)
    grace_s : float, s a sandbox is kept after its browser left
    max_sandboxes : int
    threads : bool, start the simulation and draw threads (False: tests step and draw)
    """

    def __init__(self, playground: Playground, *, host: str = "127.0.0.1", port: int = 8080,
                 display_hz: float = DISPLAY_HZ, presenter_token: str | None = None,
                 grace_s: float = GRACE_S, max_sandboxes: int = MAX_SANDBOXES,
                 threads: bool = True) -> None:
        self.playground = playground
        self.presenter_token = presenter_token or secrets.token_hex(3)
        self.grace_s = float(grace_s)
        self.max_sandboxes = int(max_sandboxes)
        self.display_hz = float(display_hz)
        self.threads = threads
        self.lock = threading.RLock()
        sys.setswitchinterval(min(sys.getswitchinterval(), SWITCH_INTERVAL_S))
        #: one simulation thread steps the shared simulation and every sandbox in turn, one
        #: draw thread draws every browser's view in turn (not a thread pair per browser)
        self.scheduler = Scheduler(threads=threads)
        self.drawer = Drawer(threads=threads)
        self.driver = Driver(playground, threads=threads, scheduler=self.scheduler)
        self.views: dict[int, Viewer] = {}
        self.sandboxes: dict[str, Sandbox] = {}
        self.presenters: set[int] = set()
        self.codes: OrderedDict[str, dict[str, Any]] = OrderedDict()
        self._keys: dict[int, str | None] = {}  # client id -> its browser's sandbox key
        self.pages: dict[int, str] = {}  # client id -> the page address its browser shows
        self._stop = threading.Event()
        with contextlib.redirect_stdout(io.StringIO()):  # viser prints its own URL table
            self.server = viser.ViserServer(host=host, port=port, label="mcdwa playground",
                                            verbose=False)
        self.server.gui.configure_theme(control_width="large", show_share_button=False)
        self.host, self.port = host, self.server.get_port()
        self.server.on_client_connect(self._on_connect)
        self.server.on_client_disconnect(self._on_disconnect)
        self._reaper = threading.Thread(target=self._reap_loop, name="mcdwa-reaper",
                                        daemon=True)
        self._reaper.start()

    @property
    def url(self) -> str:
        host = "localhost" if self.host in ("0.0.0.0", "127.0.0.1") else self.host
        return f"http://{host}:{self.port}"

    # -------------------------------------------------------- connections
    def _on_connect(self, client: Any) -> None:
        client._websock_connection.queue_message(_messages.RunJavascriptMessage(LINK_JS))
        key, link, page = (_stored(client, name) for name in (STORAGE_KEY, LINK_KEY, PAGE_KEY))
        with self.lock:
            self.pages[client.client_id] = page or self.url + "/"
            self._keys[client.client_id] = key
            sandbox = self.sandboxes.get(key) if key else None
            if sandbox is not None and sandbox.client_id not in self.server.get_clients():
                sandbox.client_id, sandbox.left_at = client.client_id, None
                view = self._view(client, sandbox.playground, sandbox.driver)
                view.gui.message.content = ("*Your sandbox again (kept over the reload): only "
                                            "you see and drive it.*")
            else:
                view = self._view(client, self.playground, self.driver)
        if link:
            self.open_link(view, link)

    def open_link(self, view: Viewer, code: str) -> Viewer:
        """A scenario link opened: the code's scenario in the browser's own sandbox (opened
        for it if it has none); a refusal goes to its panel. Returns the view now shown."""
        try:
            scenario = self.scenario_of_code(code)
            if not self.in_sandbox(view):
                view = self.open_sandbox(view)
            self.load_scenario(view, scenario)
        except ValueError as error:  # ScenarioError, no sandbox left
            view.gui.message.content = f"*Scenario link: {error}*"
            return view
        view.gui.message.content = (f"*Scenario **{code.strip().upper()}** from its link, in "
                                    "your sandbox: only you see and drive it.*")
        return view

    def link_of(self, view: Viewer, code: str) -> str:
        """The link that opens scenario ``code``: the page address the browser uses."""
        return f"{self.pages.get(view.client.client_id, self.url + '/')}?scenario={code}"

    def _view(self, client: Any, playground: Playground, driver: Driver) -> Viewer:
        """A new view of ``playground`` for ``client``, replacing the one it had."""
        old = self.views.pop(client.client_id, None)
        if old is not None:
            old.stop()
            client.gui.reset()
            client.scene.reset()
        # one atomic block: the browser gets the panel once every control's callback is
        # bound (viser drops a click on a control that has none yet; under load a panel
        # takes seconds to build, and a fast click, or Play, was lost)
        with client.atomic():
            view = Viewer(playground, server=self.server, client=client, driver=driver,
                          classroom=self, display_hz=self.display_hz, threads=self.threads,
                          drawer=self.drawer if self.threads else None)
            self.views[client.client_id] = view
            view.gui.sync_class()
            view.frame_robot()
        return view

    def _on_disconnect(self, client: Any) -> None:
        with self.lock:
            view = self.views.pop(client.client_id, None)
            self.presenters.discard(client.client_id)
            self._keys.pop(client.client_id, None)
            self.pages.pop(client.client_id, None)
            for sandbox in self.sandboxes.values():
                if sandbox.client_id == client.client_id:
                    sandbox.client_id, sandbox.left_at = None, time.monotonic()
                    sandbox.driver.playing = False
        if view is not None:
            view.stop()

    def _reap_loop(self) -> None:
        while not self._stop.wait(0.5):
            self.reap()

    def reap(self) -> list[str]:
        """Free the sandboxes whose browser left more than :attr:`grace_s` ago; their keys."""
        now = time.monotonic()
        with self.lock:
            gone = [key for key, box in self.sandboxes.items()
                    if box.client_id is None and now - box.left_at > self.grace_s]
            boxes = [self.sandboxes.pop(key) for key in gone]
        for box in boxes:
            box.driver.stop()
        return gone

    def stop(self) -> None:
        """Stop every thread (all told first, then joined: Ctrl-C is prompt) and the server."""
        self._stop.set()
        with self.lock:
            views, boxes = list(self.views.values()), list(self.sandboxes.values())
            self.views, self.sandboxes = {}, {}
        drivers = [self.driver, *(box.driver for box in boxes)]
        for view in views:
            view._stop.set()
            view._redraw.set()
        for driver in drivers:
            driver._stop.set()
        self.scheduler.stop()
        self.drawer.stop()
        for view in views:
            view.stop()
        for driver in drivers:
            driver.stop()
        with contextlib.redirect_stdout(io.StringIO()):
            self.server.stop()

    # ------------------------------------------------------------ the lock
    def is_presenter(self, view: Viewer) -> bool:
        return view.client is not None and view.client.client_id in self.presenters

    def in_sandbox(self, view: Viewer) -> bool:
        return view.playground is not self.playground

    def check_drive(self, view: Viewer, what: str) -> None:
        if not self.in_sandbox(view) and not self.is_presenter(view):
            raise ValueError(f"read-only: only the presenter can {what}. Open your own "
                             "sandbox (Run → Class), or enter the presenter token there.")

    def claim_presenter(self, view: Viewer, token: str) -> None:
        if not secrets.compare_digest(str(token).strip(), self.presenter_token):
            raise ValueError("presenter token: wrong token (mcdwa serve printed it)")
        with self.lock:
            self.presenters.add(view.client.client_id)

    # ----------------------------------------------------------- sandboxes
    def open_sandbox(self, view: Viewer) -> Viewer:
        """Give the view's browser its own sandbox (a copy of the shared scenario).

        Raises
        ------
        ValueError
            It has one already (here or in another tab of the same browser), or
            :attr:`max_sandboxes` are open.
        """
        client = view.client
        with self.lock:
            if self.in_sandbox(view):
                raise ValueError("this is your sandbox already (Close my sandbox to go back "
                                 "to the shared screen)")
            key = self._keys.get(client.client_id)
            mine = self.sandboxes.get(key) if key else None
            if mine is not None and mine.client_id not in (None, client.client_id):
                raise ValueError("your browser has a sandbox open in another tab already "
                                 "(one per student)")
            if mine is None and len(self.sandboxes) >= self.max_sandboxes:
                raise ValueError(f"{self.max_sandboxes} sandboxes are open (the limit): "
                                 "watch the shared screen, or ask for one to be freed")
            if mine is None:
                shared = scenario_of(self.playground)
                own = Playground(self.playground.grid, shared["planner"],
                                 robot=self.playground.robot_name,
                                 history_cycles=SANDBOX_HISTORY, compact_history=True)
                own.map_files = dict(self.playground.map_files)
                own.map_name = self.playground.map_name
                apply_scenario(own, shared)
                key = secrets.token_urlsafe(12)
                mine = Sandbox(key, own, Driver(own, threads=self.threads,
                                                scheduler=self.scheduler), client.client_id)
                self.sandboxes[key] = mine
                self._keys[client.client_id] = key
                client.local_storage.set_item(STORAGE_KEY, key)
            mine.client_id, mine.left_at = client.client_id, None
            new = self._view(client, mine.playground, mine.driver)
        new.gui.message.content = "*Your sandbox: only you see and drive this simulation.*"
        return new

    def close_sandbox(self, view: Viewer) -> Viewer:
        """Free the view's sandbox now and show the shared simulation again."""
        client = view.client
        with self.lock:
            if not self.in_sandbox(view):
                raise ValueError("no sandbox to close: this is the shared screen")
            key = self._keys.get(client.client_id)
            box = self.sandboxes.pop(key, None) if key else None
            self._keys[client.client_id] = None
            client.local_storage.remove_item(STORAGE_KEY)
            new = self._view(client, self.playground, self.driver)
        if box is not None:
            box.driver.stop()
        return new

    def playing_views(self) -> int:
        return sum(1 for view in list(self.views.values()) if view.driver.playing)

    def draw_interval(self, display_hz: float) -> float:
        """s between two frames of a view: 1 / display_hz, longer when many views play
        (:data:`DRAW_SECONDS_PER_PLAYING_VIEW` each, and their frames' CPU within
        :data:`DRAW_CPU_SHARE`)."""
        playing = [view for view in list(self.views.values()) if view.driver.playing]
        return max(1.0 / display_hz, len(playing) * DRAW_SECONDS_PER_PLAYING_VIEW,
                   sum(view.frame_cpu for view in playing) / DRAW_CPU_SHARE)

    def figure_seconds(self) -> float:
        """s between two (v, ω) figures of a playing view (:data:`FIGURE_SECONDS_PER_PLAYING_VIEW`
        per playing view)."""
        return self.playing_views() * FIGURE_SECONDS_PER_PLAYING_VIEW

    # ----------------------------------------------------------- scenarios
    def share_code(self, view: Viewer) -> str:
        """A short code for the view's current scenario (typed by a student)."""
        scenario = scenario_of(view.playground)
        with self.lock:
            code = new_code(self.codes)
            self.codes[code] = scenario
            while len(self.codes) > MAX_CODES:
                self.codes.popitem(last=False)
        return code

    def scenario_of_code(self, code: str) -> dict[str, Any]:
        scenario = self.codes.get(str(code).strip().upper())
        if scenario is None:
            raise ScenarioError(f"scenario code: no scenario has the code {code!r} here")
        return scenario

    def load_scenario(self, view: Viewer, scenario: dict[str, Any]) -> None:
        """Set the view's simulation (its sandbox, or the shared one for the presenter)."""
        view.check_drive("load a scenario into the shared simulation")
        view.playing = False
        view.settings.frozen_step = view.settings.pinned = None
        apply_scenario(view.playground, scenario)
        self._refresh(view.playground)

    def push_scenario(self, view: Viewer) -> int:
        """The presenter's scenario into every sandbox ("everyone start from here");
        returns how many sandboxes got it."""
        if not self.is_presenter(view):
            raise ValueError("read-only: only the presenter can push a scenario to every "
                             "sandbox (enter the presenter token first)")
        scenario = scenario_of(self.playground)
        with self.lock:
            boxes = list(self.sandboxes.values())
        for box in boxes:
            box.driver.playing = False
            apply_scenario(box.playground, scenario)
            self._refresh(box.playground, note="*The presenter pushed a scenario: everyone "
                                               "starts from here.*")
        return len(boxes)

    def _refresh(self, playground: Playground, note: str | None = None) -> None:
        for other in list(self.views.values()):
            if other.playground is playground:
                other.settings.frozen_step = other.settings.pinned = None
                other.gui.build_weights()
                other.gui.sync()
                other.frame_robot()
                if note:
                    other.gui.message.content = note
