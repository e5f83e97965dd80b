"""One view of a playground: its scene layers, panel and camera, drawn for one browser
(``client``, in a :class:`~app.viewer.classroom.Classroom`) or for every browser (the
server-wide view, no classroom).

Two background threads: the *simulation* thread (:class:`Driver`, one per simulation
however many views show it) steps the playground at the chosen speed (cycles per second
= speed / Δt) and never waits for a browser; each view's *draw* thread redraws, at most
``display_hz`` times a second, only the latest state. viser culls queued messages for
the same scene node, so a slow browser receives fewer frames instead of stalling anything.
In a classroom (one view per browser, a simulation per sandbox) there are two threads in
all, not a pair per browser: one :class:`Scheduler` steps every playing driver in turn,
each on its own schedule, and one :class:`Drawer` draws every view in turn.
"""

from __future__ import annotations

import contextlib
import importlib.util
import io
import sys
import threading
import time
from collections import deque
from typing import Any

import numpy as np
import viser

from mcdwa import ParameterError
from mcdwa.dwa.margins import constraint_margins
from mcdwa.dwa.sensitivity import weight_sensitivity

from .colours import candidate_colors
from .figures import cell_at, figure_axes, velocity_space_figure
from .frame import Frame, explain_colouring, rescored, status_text
from .gui import PLOT_SECONDS_PLAYING, Gui
from .scene import (
    GHOST_RGBS,
    LOCAL_PATH_RGB,
    LOCAL_PATH_Z,
    PATH_RGB,
    ROBOT_RGB,
    SceneLayers,
    nearest_candidate,
)
from .settings import ViewSettings
from .state import (
    FOLLOWING_VIEWS,
    Playground,
    WindowCard,
    camera_pose,
    ground_point,
    outcome_of,
    window_card,
)

DISPLAY_HZ = 20.0
#: m the robot may move between two frames and still be followed by displacement; a longer
#: jump (Reset, a new start, resume from a past cycle) frames it anew at the view's preset
JUMP_M = 1.5
SENT_POSES = 40  # camera poses remembered per browser (2 s of frames at 20 Hz)


#: s between two (v, ω) figures of the Window tab while the simulation plays (a figure and
#: its JPEG are a third of a frame's cost); paused, stepped, frozen, in explain mode or
#: laid in the scene as the card, every frame draws it
FIGURE_SECONDS_PLAYING = 1.0
FRAME_CPU_SMOOTHING = 0.2  # weight of the newest frame in Viewer.frame_cpu's moving average
#: m: a lesson's framing shows the moving obstacles this close to the main robot as well
LESSON_OBSTACLE_RADIUS = 6.0


def remember_missing_cv2() -> None:
    """viser encodes an image with OpenCV when it is importable, and tries ``import cv2``
    for every image it encodes; a failed import is not cached, so without OpenCV each
    figure frame searched sys.path under the import lock (0.3 ms, and every draw thread
    of a classroom queued on that lock). Without OpenCV installed, remember it is missing
    (``sys.modules["cv2"] = None`` makes the import fail at once, as it would anyway)."""
    if "cv2" not in sys.modules and importlib.util.find_spec("cv2") is None:
        sys.modules["cv2"] = None


def framing_pose(points: np.ndarray, heading: float) -> tuple[np.ndarray, np.ndarray]:
    """(position, look_at), m: a camera behind ``heading`` (rad) and 45° up that shows every
    ground point (P, 2), the points left of the screen's centre (the panel covers the right
    third of it)."""
    low, high = points.min(axis=0), points.max(axis=0)
    centre = (low + high) / 2
    extent = max(float(np.hypot(*(high - low))), 3.0)
    forward = np.array([np.cos(heading), np.sin(heading)])
    right = np.array([forward[1], -forward[0]])
    distance = 1.15 * extent
    look_at = np.array([*(centre + 0.22 * distance * right), 0.0])
    position = look_at + np.array([*(-0.75 * distance * forward), 0.75 * distance])
    return position, look_at


def follow_pin(settings: ViewSettings, decision: Any) -> str:
    """Keep the pin on the candidate with the pinned (v, ω) in ``decision`` (a later cycle
    samples another window, so the same index is another command); drop it when no
    candidate is within half a sampling step. Returns a note ("" when nothing moved)."""
    if settings.pinned is not None and getattr(decision, "objective", "") == "cost":
        return follow_mppi_pin(settings, decision)
    control = settings.pinned_control
    if settings.pinned is None or control is None:
        return ""
    controls = decision.controls
    index = settings.pinned
    if index < len(controls) and np.allclose(controls[index], control, atol=1e-9):
        return ""
    window = decision.window
    scale = np.array([max(window.v_hi - window.v_lo, 1e-9),
                      max(window.yaw_rate_hi - window.yaw_rate_lo, 1e-9)])
    distance = np.abs((controls - np.asarray(control)) / scale)
    steps = np.array([1.0 / max(len(np.unique(controls[:, axis])) - 1, 1) for axis in (0, 1)])
    nearest = int(np.argmin((distance / steps).max(axis=1)))
    if np.all(distance[nearest] <= 0.5 * steps + 1e-9):
        settings.pinned = nearest
        return (f"Pin follows (v, ω) = ({control[0]:.3f}, {control[1]:+.3f}): now "
                f"#{nearest}.")
    settings.pinned = settings.pinned_control = None
    return (f"Pin dropped: (v, ω) = ({control[0]:.3f}, {control[1]:+.3f}) is outside this "
            "cycle's window.")


def follow_mppi_pin(settings: ViewSettings, decision: Any) -> str:
    """An MPPI pin stays on its sample index: every cycle draws new samples, so no (v, ω)
    or index names the same sample in another cycle. Returns a note when the cycle shown
    is not the pinned one, or why the pin was dropped (a smaller batch)."""
    index, count = settings.pinned, len(decision.controls)
    if index >= count:
        settings.pinned = settings.pinned_control = settings.pinned_cycle = None
        return (f"Pin dropped: this cycle has {count} samples, no #{index}.")
    if settings.pinned_cycle is not None and decision.cycle_index == settings.pinned_cycle:
        return ""
    where = ("a DWA cycle" if settings.pinned_cycle is None
             else f"MPPI cycle {settings.pinned_cycle}")
    return (f"Pin on sample #{index} of MPPI cycle {decision.cycle_index}: MPPI draws new "
            f"samples every cycle, so this is not the sample pinned in {where} (freeze that "
            "cycle to see it).")


class Driver:
    """Steps one :class:`Playground` at the chosen speed and tells every view of it to
    redraw: one driver per simulation, however many browsers watch it. Alone, a driver
    steps on its own thread; with a :class:`Scheduler` (a classroom), the scheduler's one
    thread steps it in turn with every other playing driver.

    Attributes
    ----------
    playing : bool
    speed : float, × real time (cycles per second = speed / Δt)
    views : set of Viewer, the views redrawn after each cycle
    cycles : int, cycles stepped by this driver (the load benchmark reads it)
    """

    def __init__(self, playground: Playground, *, threads: bool = True,
                 scheduler: Scheduler | None = None) -> None:
        self.playground = playground
        self._playing = False
        self.speed = 1.0
        self.views: set[Viewer] = set()
        self.cycles = 0
        self.scheduler = scheduler
        self._due: float | None = None  # when the next cycle is due, perf_counter s
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, name="mcdwa-sim", daemon=True)
        if scheduler is not None:
            scheduler.add(self)
        elif threads:
            self._thread.start()

    @property
    def playing(self) -> bool:
        return self._playing

    @playing.setter
    def playing(self, value: bool) -> None:
        self._playing = bool(value)
        if self._playing and self.scheduler is not None:
            self.scheduler.wake()

    @property
    def stopped(self) -> bool:
        """Stopped: never stepped again (a closed or freed sandbox)."""
        return self._stop.is_set()

    def redraw(self) -> None:
        for view in list(self.views):
            view.request_redraw()

    def error(self, text: str) -> None:
        for view in list(self.views):
            view.gui.show_error(text)

    def stop(self) -> None:
        self._stop.set()
        if self.scheduler is not None:
            self.scheduler.remove(self)
        if self._thread.is_alive():
            self._thread.join(timeout=2.0)

    def tick(self, now: float) -> float | None:
        """Step the playground once if a cycle is due at ``now`` (perf_counter s), on a
        fixed schedule of period Δt / speed: a late cycle is caught up, not lost, unless
        more than a whole period late (then the schedule restarts from now). Returns when
        the next cycle is due, or None when not playing (nothing is due)."""
        if self._stop.is_set() or not self.playing:
            self._due = None
            return None
        period = self.playground.planner.params.dt / max(self.speed, 1e-3)
        if self._due is None or now - self._due > period:  # (re)started, or > a cycle late
            self._due = now
        if now < self._due:
            return self._due
        try:
            moved = self.playground.step()
        except (ParameterError, ValueError) as error:  # keep the thread alive
            self.error(str(error))
            moved = False
        self.cycles += bool(moved)
        if not moved or self.playground.finished:
            self.playing = False
        elif self.playing:
            self.playground.plan_next()  # here, not inside a view's frame
        self.redraw()
        self._due += period
        return self._due

    def _loop(self) -> None:
        while not self._stop.is_set():
            due = self.tick(time.perf_counter())
            if due is None:
                self._stop.wait(0.01)
            else:
                self._stop.wait(max(0.0, due - time.perf_counter()))  # Ctrl-C: no wait


class _PassThread:
    """A thread that runs :meth:`run_pass` over its members (drivers or views) again and
    again, sleeping until the earliest next due time it returns (:attr:`IDLE_WAIT_S` when
    it returns None) or until :meth:`wake`. Subclasses give ``run_pass``, ``IDLE_WAIT_S``
    and ``THREAD_NAME``.

    Parameters
    ----------
    threads : bool, start the thread (False: the caller calls :meth:`run_pass`)
    """

    IDLE_WAIT_S = 0.25
    THREAD_NAME = "mcdwa-pass"

    def __init__(self, *, threads: bool = True) -> None:
        self._members: list[Any] = []
        self._lock = threading.Lock()
        self._wake = threading.Event()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, name=self.THREAD_NAME, daemon=True)
        if threads:
            self._thread.start()

    @property
    def members(self) -> list[Any]:
        with self._lock:
            return list(self._members)

    def add(self, member: Any) -> None:
        with self._lock:
            if member not in self._members:
                self._members.append(member)
        self.wake()

    def remove(self, member: Any) -> None:
        with self._lock:
            if member in self._members:
                self._members.remove(member)

    def wake(self) -> None:
        self._wake.set()

    def run_pass(self) -> float | None:
        raise NotImplementedError

    def stop(self) -> None:
        self._stop.set()
        self._wake.set()
        if self._thread.is_alive():
            self._thread.join(timeout=2.0)

    def _loop(self) -> None:
        while not self._stop.is_set():
            self._wake.clear()
            earliest = self.run_pass()
            wait = (self.IDLE_WAIT_S if earliest is None
                    else max(0.0, earliest - time.perf_counter()))
            if wait > 0:
                self._wake.wait(wait)


class Scheduler(_PassThread):
    """One simulation thread for many drivers (a classroom's shared simulation and every
    sandbox): each pass steps every playing driver whose cycle is due, the most overdue
    first, each on its own schedule (:meth:`Driver.tick`), then sleeps until the earliest
    next due cycle. One thread instead of one per sandbox: 30 threads each handing the GIL
    over at every numpy call cost a third of a core in system time.

    Parameters
    ----------
    threads : bool, start the thread (False: the caller calls :meth:`run_pass`)
    """

    IDLE_WAIT_S = 0.25  # s between two passes when no driver plays (a Play wakes it)
    THREAD_NAME = "mcdwa-sim"

    @property
    def drivers(self) -> list[Driver]:
        return self.members

    def run_pass(self, now: float | None = None) -> float | None:
        """Step each driver whose cycle is due at ``now`` (perf_counter s; default now) once,
        the most overdue first. Returns the earliest next due time (None: none plays)."""
        drivers = self.drivers
        # just started (no schedule yet) first, then by how long overdue
        drivers.sort(key=lambda d: -np.inf if d._due is None else d._due)
        earliest: float | None = None
        for driver in drivers:
            if self._stop.is_set():
                break
            try:
                due = driver.tick(time.perf_counter() if now is None else now)
            except Exception as error:  # one sandbox's bug must not stop every other one
                driver.playing = False
                driver.error(f"simulation failed: {error!r}")
                due = None
            if due is not None and (earliest is None or due < earliest):
                earliest = due
        return earliest



class Drawer(_PassThread):
    """One draw thread for many views (a classroom's: one per browser): each pass draws, in
    turn, every view that has something new to show and whose next frame is due
    (:meth:`Viewer.draw_interval` after its last), the longest-waiting first. One thread
    instead of one per browser: a frame no longer hands the GIL around 30 threads.

    Parameters
    ----------
    threads : bool, start the thread (False: the caller calls :meth:`run_pass`)
    """

    IDLE_WAIT_S = 0.25  # s between two looks at idle views (their playground may change)
    THREAD_NAME = "mcdwa-draw"

    @property
    def views(self) -> list[Viewer]:
        return self.members

    def run_pass(self) -> float:
        """Draw each view that is due; returns when the next one is due (perf_counter s)."""
        now = time.perf_counter()
        due, earliest = [], now + self.IDLE_WAIT_S
        for view in self.views:
            if view.stopped or not view.wants_frame():
                continue
            if view.next_frame_at <= now:
                due.append(view)
            else:
                earliest = min(earliest, view.next_frame_at)
        due.sort(key=lambda view: view.next_frame_at)
        for view in due:
            if self._stop.is_set():
                break
            began = time.perf_counter()
            view.draw_frame()
            view.next_frame_at = began + view.draw_interval()
            earliest = min(earliest, view.next_frame_at)
        return earliest



class Viewer:
    """A viser server showing one :class:`Playground`.

    Parameters
    ----------
    playground : Playground
    host : str
    port : int
    display_hz : float
        Upper bound of scene redraws per second.
    threads : bool
        Start the simulation and draw threads (False: the caller steps and draws,
        as the update benchmark does).
    sandboxes : bool
        Offer "open my own sandbox" (in a classroom only).
    server : viser.ViserServer, optional
        Draw on this server (a classroom's); None: start one on ``host:port``.
    client : viser.ClientHandle, optional
        Draw for this browser only (its ``client.scene``, ``client.gui``, camera).
    driver : Driver, optional
        The simulation's driver, shared with the other views of the same playground.
    classroom : Classroom, optional
        Who may drive what (the presenter lock), sandboxes, scenario codes.
    drawer : Drawer, optional
        Draw on this shared draw thread (a classroom's) instead of a thread of its own.

    Attributes
    ----------
    settings : ViewSettings
        What is drawn and how fast the simulation runs; the Gui writes it.
    playing : bool
        The simulation thread is stepping the playground.
    """

    def __init__(self, playground: Playground, *, host: str = "127.0.0.1", port: int = 8080,
                 display_hz: float = DISPLAY_HZ, threads: bool = True,
                 sandboxes: bool = True, server: viser.ViserServer | None = None,
                 client: Any = None, driver: Driver | None = None,
                 classroom: Any = None, drawer: Drawer | None = None) -> None:
        remember_missing_cv2()
        self.playground = playground
        self.allows_sandboxes = sandboxes and classroom is not None
        self._threaded = threads
        self._own_server = server is None
        if server is None:
            with contextlib.redirect_stdout(io.StringIO()):  # viser prints its own URL table
                server = viser.ViserServer(host=host, port=port, label="mcdwa playground",
                                           verbose=False)
            server.gui.configure_theme(control_width="large", show_share_button=False)
        self.server = server
        #: the browser this view draws for (its own scene, panel and camera), or None: the
        #: server-wide view every browser sees (one simulation for all, no classroom)
        self.client = client
        self.classroom = classroom
        self.scene_api = server.scene if client is None else client.scene
        self.gui_api = server.gui if client is None else client.gui
        self._own_driver = driver is None
        self.driver = driver if driver is not None else Driver(playground, threads=threads)
        self.host, self.port = host, server.get_port()
        self.display_hz = float(display_hz)
        self.settings = ViewSettings()
        self.settings.speed = self.driver.speed
        self._camera_view = self.settings.camera_view  # the view the cameras were last moved to
        self._followed: np.ndarray | None = None  # robot (x, y) the cameras last followed
        self.layers = SceneLayers(self.scene_api, on_card_click=self._on_card_click)
        self._view = np.array([0.0, 1.0, -1.0])  # look-at - position the cameras last had
        #: (card, decision, params, figure axes) of the (v, ω) card last drawn, for its clicks
        self._card_shown: tuple[WindowCard, Any, Any, Any] | None = None
        self._shown_decision: Any = None  # the decision last drawn (what a pin refers to)
        self._drawn_collisions: tuple = ()
        self._metrics: tuple[float, dict[str, dict]] | None = None  # (when, per robot)
        self._figure_at = -np.inf  # time.monotonic() the (v, ω) figure was last drawn
        self._sent: dict[int, deque] = {}  # client id -> camera poses recently sent to it
        self._drawn_version = -1
        self._drawn_map: Any = None
        self._drawn_faint = False  # the true map drawn faint (sensing on)
        self._drawn_sensed: Any = None  # the sensed grid last drawn
        self._drawn_paths: dict[str, np.ndarray] = {}
        self._drawn_goal: tuple[float, ...] = ()
        self._redraw = threading.Event()
        self._stop = threading.Event()
        self.drawer = drawer
        self._draw_lock = threading.Lock()  # held by the shared drawer while it draws this
        #: perf_counter s the shared drawer may draw this view's next frame
        self.next_frame_at = -np.inf
        self.frames_drawn = 0
        #: s of CPU one frame of this view takes (moving average of the draw thread's own
        #: CPU time per draw): a classroom spaces the playing views' frames by it
        self.frame_cpu = 0.0
        self.gui = Gui(self)
        self._register_clicks()
        self._threads = [] if drawer is not None else [
            threading.Thread(target=self._draw_loop, name="mcdwa-draw", daemon=True)]
        self.draw()
        self.driver.views.add(self)
        for thread in self._threads if threads else ():
            thread.start()
        if drawer is not None:
            drawer.add(self)

    @property
    def playing(self) -> bool:
        """The simulation this view shows is being stepped (by its :class:`Driver`)."""
        return self.driver.playing

    @playing.setter
    def playing(self, value: bool) -> None:
        self.driver.playing = bool(value)

    def check_drive(self, what: str = "drive the simulation") -> None:
        """Raise ValueError, saying why, if this browser may not drive what it shows (a
        classroom's shared simulation, without the presenter token)."""
        if self.classroom is not None:
            self.classroom.check_drive(self, what)

    def atomic(self) -> Any:
        return self.server.atomic() if self.client is None else self.client.atomic()

    def clients(self) -> list[Any]:
        """The browsers whose cameras this view moves: its own, or every one (server view)."""
        if self.client is not None:
            return [self.client]
        return list(self.server.get_clients().values())

    @property
    def url(self) -> str:
        host = "localhost" if self.host in ("0.0.0.0", "127.0.0.1") else self.host
        return f"http://{host}:{self.port}"

    # ------------------------------------------------------------- control
    def set_playing(self, playing: bool) -> None:
        self.check_drive("play or pause the shared simulation")
        self.playing = bool(playing) and not self.playground.finished
        if self.playing:
            self.settings.frozen_step = None
            self.settings.explain_stage = 0
        self.request_redraw()

    def set_speed(self, speed: float) -> None:
        self.check_drive("change the shared simulation's speed")
        self.settings.speed = self.driver.speed = float(speed)

    def single_step(self) -> None:
        self.check_drive("step the shared simulation")
        self.playing = False
        self.settings.frozen_step = None
        self.playground.step()

    def pin(self, index: int | None) -> None:
        """Pin candidate ``index`` of the shown cycle (None: unpin); later cycles keep the
        pin on the candidate with the same (v, ω) (an MPPI sample: on the same index, see
        :func:`follow_mppi_pin`)."""
        self.settings.pinned = None if index is None or index < 0 else int(index)
        shown = self._shown_decision
        self.settings.pinned_control = (
            tuple(float(c) for c in shown.controls[self.settings.pinned])
            if self.settings.pinned is not None and shown is not None
            and self.settings.pinned < len(shown.controls) else None)
        self.settings.pinned_cycle = (
            int(shown.cycle_index) if self.settings.pinned_control is not None
            and getattr(shown, "objective", "") == "cost" else None)
        self.gui.sync_pin()
        self.request_redraw()

    def freeze(self, step: int | None) -> None:
        """Show past cycle ``step`` as it was (None or the current step: live)."""
        self.playing = False
        pg = self.playground
        self.settings.frozen_step = None if step is None or step >= pg.steps else int(step)
        self.request_redraw()

    def resume_here(self) -> None:
        """Continue the episode from the frozen cycle with the current parameters."""
        step = self.settings.frozen_step
        if step is None:
            raise ValueError("freeze a past cycle first (history slider), then resume from it")
        self.check_drive("resume the shared simulation from a past cycle")
        self.playground.resume_from(step)
        self.settings.frozen_step = None
        self.request_redraw()

    def load_map(self, name: str) -> None:
        self.check_drive("change the shared simulation's map")
        self.playing = False
        self.playground.load_map(name)
        self._set_camera()

    def frame_robot(self, *, closer: float = 1.0) -> None:
        """Every camera to the current view's preset pose around the main robot, ``closer``
        times nearer (a lesson frames its key cycle at 0.45: the fan fills the view)."""
        self._set_camera(self.playground.main.state[:3], closer=closer)
        self._followed = self.playground.main.state[:2].copy()
        self.request_redraw()

    def frame_lesson(self) -> None:
        """Every camera on what a lesson's key cycle is about: the main robot, its fan of
        rollouts, every ghost robot and the moving obstacles within
        :data:`LESSON_OBSTACLE_RADIUS`, seen from behind the robot (along its heading),
        left of the panel (issue 23, 13: the fan and the ghost were off screen)."""
        pg = self.playground
        with pg.lock:
            state = pg.main.state
            points = [state[:2], *(ghost.state[:2] for ghost in pg.ghosts.values())]
            decision = pg.decision
            if decision is not None:
                points.extend(decision.rollouts[:, -1, :2])
            obstacles = pg.obstacle_array()[:, :2]  # the moving ones close by, too
            near = np.hypot(*(obstacles - state[:2]).T) < LESSON_OBSTACLE_RADIUS
            points.extend(obstacles[near])
        position, look_at = framing_pose(np.asarray(points, float), float(state[2]))
        self.settings.camera_view = self._camera_view = "follow robot"
        self.gui.sync_camera()
        self._view = look_at - position
        for client in self.clients():
            self._move_camera(client, position, look_at)
        self._followed = state[:2].copy()
        self.request_redraw()

    def request_redraw(self) -> None:
        self._redraw.set()
        if self.drawer is not None:
            self.drawer.wake()

    @property
    def stopped(self) -> bool:
        return self._stop.is_set()

    def wants_frame(self) -> bool:
        """A redraw was asked for, or the playground moved since the last frame."""
        return self._redraw.is_set() or self.playground.version != self._drawn_version

    def draw_interval(self) -> float:
        """s from one frame's start to the next: 1 / display_hz, longer in a classroom
        where many views play (:meth:`Classroom.draw_interval`)."""
        return (1.0 / self.display_hz if self.classroom is None
                else self.classroom.draw_interval(self.display_hz))

    def figure_seconds(self) -> float:
        """s between two (v, ω) figures of the Window tab while the simulation plays:
        :data:`FIGURE_SECONDS_PLAYING`, longer in a classroom where many views play
        (:meth:`Classroom.figure_seconds`)."""
        return (FIGURE_SECONDS_PLAYING if self.classroom is None
                else max(FIGURE_SECONDS_PLAYING, self.classroom.figure_seconds()))

    def draw_frame(self) -> None:
        """One frame (the shared drawer's, or this view's draw thread's), timed: a drawing
        bug shows on the panel instead of killing the thread."""
        self._redraw.clear()
        with self._draw_lock:
            if self._stop.is_set():
                return
            cpu = time.thread_time()
            try:
                self.draw()
            except Exception as error:  # a drawing bug must not kill the viewer
                self.gui.show_error(f"drawing failed: {error!r}")
            spent = time.thread_time() - cpu  # this thread's CPU: the same on a busy machine
            self.frame_cpu += FRAME_CPU_SMOOTHING * (spent - self.frame_cpu)

    def stop(self) -> None:
        """Stop the draw thread, the simulation's driver if this view owns it and the viser
        server if this view started it."""
        self.driver.views.discard(self)
        self._stop.set()
        self._redraw.set()
        if self.drawer is not None:
            self.drawer.remove(self)
            if self._draw_lock.acquire(timeout=2.0):  # a frame under way ends first
                self._draw_lock.release()
        for thread in self._threads:
            if thread.is_alive():
                thread.join(timeout=2.0)
        if self._own_driver:
            self.driver.stop()
        if self._own_server:
            with contextlib.redirect_stdout(io.StringIO()):  # viser announces the stop
                self.server.stop()

    # ------------------------------------------------------------ threads
    def _draw_loop(self) -> None:
        """This view's own draw thread (no shared :class:`Drawer`)."""
        while not self._stop.is_set():
            interval = self.draw_interval()
            requested = self._redraw.wait(timeout=0.25)
            if self._stop.is_set():
                break
            if not requested and self.playground.version == self._drawn_version:
                continue
            began = time.perf_counter()
            self.draw_frame()
            self._stop.wait(max(0.0, interval - (time.perf_counter() - began)))

    # ---------------------------------------------------------------- draw
    def frame(self) -> Frame:
        """One consistent snapshot of what to draw: live, or the frozen cycle re-scored."""
        pg, settings = self.playground, self.settings
        with pg.lock:
            frozen = settings.frozen_step
            if frozen is not None and (frozen >= pg.steps or pg.record(frozen) is None):
                frozen = settings.frozen_step = None
            runs = {"": pg.main, **pg.ghosts}
            robots = {}
            for key, run in runs.items():
                record = pg.record(frozen, key) if frozen is not None else None
                states = run.history.states
                if record is not None and record.simulation == id(run):
                    robots[key] = (states[:record.sim_step + 1], run.path, record.decision,
                                   record.params, record.state, run.planner.footprint)
                else:
                    robots[key] = (states, run.path, None if frozen is not None
                                   else run.decision(), run.planner.params, states[-1],
                                   run.planner.footprint)
            main_record = pg.record(frozen) if frozen is not None else None
            obstacles = main_record.obstacles if main_record else pg.obstacle_array()
            decision = robots[""][2]
            note = ""
            if main_record is not None:
                decision, note = rescored(main_record.decision, pg.planner)
            metrics = self._episode_metrics(runs)
            series = {key: list(rows) for key, rows in pg.series.items()}
            frame = Frame(
                decision=decision, state=robots[""][4], params=robots[""][3], robots=robots,
                obstacles=obstacles, grid=pg.grid, goal=pg.goal.copy(), start=pg.start.copy(),
                metrics=metrics, status=status_text(pg, frozen, self.playing), series=series,
                frozen_step=frozen, steps=pg.steps, first_kept=pg.first_kept_step,
                rescore_note=note, version=pg.version,
                sensed=None if pg.main.costmap is None else pg.main.costmap.grid(),
                scan=None if pg.main.costmap is None else pg.main.costmap.last_scan)
        stage = settings.explain_stage if decision is not None else 0
        frame.stage = stage
        if decision is not None:
            quantity, kind = explain_colouring(stage, decision, settings)
            frame.coloring = candidate_colors(decision, quantity, kind)
            frame.pin_note = follow_pin(settings, decision)
            pinned = settings.pinned
            if pinned is not None and 0 <= pinned < len(decision.controls):
                frame.pinned = pinned
                frame.margins = constraint_margins(decision, pinned)
            if not self.playing:  # the sensitivity of a still cycle (not per frame)
                frame.sensitivity = weight_sensitivity(decision)
            now = time.monotonic()
            if (not self.playing or settings.window_in_scene or stage
                    or now - self._figure_at >= self.figure_seconds()):
                zoom = settings.window_zoom
                frame.figure_axes = figure_axes(decision, frame.params, frame.state, zoom=zoom)
                frame.figure = velocity_space_figure(decision, frame.params, frame.state,
                                                     pinned=frame.pinned, stage=stage or 9,
                                                     zoom=zoom, coloring=frame.coloring)
                self._figure_at = now
            # else: playing, the panel's figure keeps the one drawn less than
            # figure_seconds() ago (frame.figure None: the panel leaves it)
        return frame

    def _episode_metrics(self, runs: dict[str, Any]) -> dict[str, dict]:
        """TS, PL, MSD, PC and outcome per robot (the Metrics table). Each is a pass over
        the whole trajectory, so while the simulation plays they are recomputed once every
        :data:`~app.viewer.gui.PLOT_SECONDS_PLAYING` (with the time plots); the outcome
        (the collision ring) is always the current one. Call under the playground's lock."""
        pg, now = self.playground, time.monotonic()
        names = tuple(key or pg.planner_name for key in runs)
        cached = self._metrics
        if (self.playing and cached is not None and tuple(cached[1]) == names
                and now - cached[0] < PLOT_SECONDS_PLAYING):
            metrics = {name: dict(m) for name, m in cached[1].items()}
            for name, run in zip(names, runs.values(), strict=True):
                metrics[name]["outcome"] = outcome_of(run)
            return metrics
        metrics = {(key or pg.planner_name): pg.metrics(key) for key in runs}
        for index, m in enumerate(metrics.values()):
            m["color"] = ROBOT_RGB if index == 0 else GHOST_RGBS[(index - 1) % len(GHOST_RGBS)]
        self._metrics = (now, metrics)
        return {name: dict(m) for name, m in metrics.items()}

    def draw(self) -> None:
        """Redraw every layer that changed, from one consistent snapshot."""
        frame = self.frame()
        settings = self.settings
        decision, grid = frame.decision, frame.grid
        with self.atomic():
            faint = frame.sensed is not None
            if self._drawn_map is not grid or self._drawn_faint != faint:
                self.layers.draw_map(grid, faint=faint)  # the true map, faint with sensing on
                self._drawn_map, self._drawn_faint = grid, faint
                self._set_camera()
            if self._drawn_sensed is not frame.sensed:
                self.layers.draw_sensed(frame.sensed)  # what the laser saw, over it
                self._drawn_sensed = frame.sensed
            self.layers.draw_scan(frame.scan)
            if self._drawn_goal != (*frame.goal, *frame.start):
                self.layers.draw_goal(frame.goal, frame.start)
                self._drawn_goal = (*frame.goal, *frame.start)
            for index, (key, (trajectory, path, _, run_params, state, footprint)) in enumerate(
                    frame.robots.items()):
                if self._drawn_paths.get(key) is not path:
                    self.layers.draw_path(path, name=f"/path/{key or 'main'}",
                                          color=PATH_RGB if not key else (120, 120, 120),
                                          thickness=0.05 if not key else 0.025)
                    self._drawn_paths[key] = path
                color = GHOST_RGBS[(index - 1) % len(GHOST_RGBS)] if key else ROBOT_RGB
                self.layers.draw_robot(key, state, run_params.robot_radius, color=color,
                                       opacity=0.45 if key else None,
                                       polygon=footprint.vertices)
                self.layers.draw_trajectory(key, trajectory, run_params.v_max,
                                            color=color if key else None)
            self.layers.remove_robots({key or "main" for key in frame.robots})
            for stale in set(self._drawn_paths) - set(frame.robots):
                self.layers.remove(f"/path/{stale}")
                self._drawn_paths.pop(stale)
            self.layers.draw_obstacles(frame.obstacles)
            uses_path = decision is not None and decision.weights.get("path_adherence", 0) > 0
            local = decision.local_path if uses_path else np.zeros((0, 2))
            self.layers.draw_path(local, name="/path/local", color=LOCAL_PATH_RGB,
                                  height=LOCAL_PATH_Z, thickness=0.05)
            stage = frame.stage
            self.layers.draw_candidates(
                decision, frame.coloring, lift_scale=settings.lift_scale,
                visible=settings.show_candidates and stage not in (1, 2, 3),
                hide_rejected=settings.hide_rejected, picked=stage in (0, 9),
                pinned=frame.pinned if stage in (0, 9) else None)
            self.layers.draw_samples(decision, stage == 3)
            collisions = tuple((float(state[0]), float(state[1]), run_params.robot_radius)
                               for (_, (_, _, _, run_params, state, _)), m in zip(
                                   frame.robots.items(), frame.metrics.values(), strict=True)
                               if m["outcome"] == "collision")
            if collisions != self._drawn_collisions:
                self.layers.draw_collisions(collisions)
                self._drawn_collisions = collisions
            self._draw_window_card(frame)
            self.gui.update_panels(frame)
            self._follow_cameras(frame.state)
        self._drawn_version = frame.version
        self._shown_decision = decision
        self.frames_drawn += 1

    def _draw_window_card(self, frame: Frame) -> None:
        """The (v, ω) card beside the robot, if asked for and there is a cycle."""
        figure = frame.figure if self.settings.window_in_scene else None
        card = None
        if figure is not None:
            card = window_card(frame.state[:2], self._view, frame.params.robot_radius,
                               figure.shape[0] / figure.shape[1])
        self.layers.draw_window_card(figure, card)
        self._card_shown = (None if card is None else
                            (card, frame.decision, frame.params, frame.figure_axes))

    def _follow_cameras(self, robot_state: np.ndarray) -> None:
        """Move every camera with the robot (by its displacement, so a user's zoom and orbit
        stay), in the following views; jump to a view's preset pose when it is chosen."""
        view = self.settings.camera_view
        if view != self._camera_view:
            self._set_camera(robot_state[:3] if view in FOLLOWING_VIEWS else None)
        elif view in FOLLOWING_VIEWS and self._followed is not None:
            delta = np.array([*(robot_state[:2] - self._followed), 0.0])
            if np.hypot(delta[0], delta[1]) > JUMP_M:  # a reset, a new start, a resume:
                self._set_camera(robot_state[:3])   # the preset pose around the robot again
            elif np.any(delta != 0.0):
                for client in self.clients():
                    self._follow_camera(client, delta)
        self._followed = np.array(robot_state[:2], dtype=float)

    def _set_camera(self, robot_pose: np.ndarray | None = None, *, closer: float = 1.0) -> None:
        pg = self.playground
        start = pg.start if robot_pose is None else robot_pose
        position, look_at = camera_pose(pg.grid, start, pg.goal, self.settings.camera_view)
        if closer != 1.0:  # nearer, and looking nearer the robot, which stays mid-screen
            robot = np.array([*np.asarray(start, float).ravel()[:2], 0.0])
            offset = position - look_at
            look_at = robot + (look_at - robot) * closer
            position = look_at + offset * closer
        self._camera_view = self.settings.camera_view
        self._view = np.asarray(look_at, float) - position
        if self.client is None:
            self.server.initial_camera.position = tuple(position)
            self.server.initial_camera.look_at = tuple(look_at)
        for client in self.clients():
            self._move_camera(client, position, look_at)

    def _move_camera(self, client: Any, position: Any, look_at: Any) -> None:
        """Send a camera pose, remembering it: the browser echoes poses back late, and a
        follow step must start from the newest pose sent, not from a stale echo."""
        position, look_at = np.asarray(position, float), np.asarray(look_at, float)
        with client.atomic():
            client.camera.position = tuple(position)
            client.camera.look_at = tuple(look_at)
        sent = self._sent.setdefault(getattr(client, "client_id", id(client)),
                                     deque(maxlen=SENT_POSES))
        sent.append((position, look_at))

    def _follow_camera(self, client: Any, delta: np.ndarray) -> None:
        """Shift a browser's camera by the robot's displacement ``delta`` (3,): from the
        newest pose sent to it, unless the pose it reports is none of the recent ones sent
        (the user orbited, zoomed or panned: then from the user's pose)."""
        camera = client.camera
        reported = (np.asarray(camera.position, float), np.asarray(camera.look_at, float))
        sent = self._sent.get(getattr(client, "client_id", id(client)))
        ours = False
        if sent:  # np.allclose(reported, pose, atol=1e-4) for any pose sent, in one array op
            poses = np.array([np.concatenate(pose) for pose in sent])  # (P, 6)
            here = np.concatenate(reported)
            ours = bool(np.any(np.all(np.abs(here - poses) <= 1e-4 + 1e-5 * np.abs(poses),
                                      axis=1)))
        base = sent[-1] if ours else reported
        self._move_camera(client, base[0] + delta, base[1] + delta)

    # --------------------------------------------------------------- clicks
    def _register_clicks(self) -> None:
        scene = self.scene_api

        @scene.on_click()
        def _(event: viser.SceneClickEvent) -> None:
            self._on_click(event, self.settings.click_target)

        @scene.on_click(modifier="shift")
        def _(event: viser.SceneClickEvent) -> None:
            self._on_click(event, "start")

        @scene.on_click(modifier="cmd/ctrl")
        def _(event: viser.SceneClickEvent) -> None:
            self._on_click(event, "pin candidate")

    def _card_hit(self, event: Any) -> tuple[tuple, tuple[float, float]] | None:
        """(the card as last drawn, the figure pixel) a click ray meets, or None (no card
        shown, or the ray passes beside it). One snapshot: the draw thread may replace it."""
        shown = self._card_shown
        if shown is None:
            return None
        pixel = shown[0].figure_pixel(event.ray_origin, event.ray_direction, shown[3].size)
        return None if pixel is None else (shown, pixel)

    def _on_card_click(self, event: Any) -> None:
        """A click on the (v, ω) card pins the candidate of the cell under it."""
        hit = self._card_hit(event)
        index = None
        if hit is not None:
            (_, decision, params, axes), pixel = hit
            index = cell_at(decision, params, axes, *pixel)
        if index is None:
            self.gui.show_error("no candidate there: click a coloured cell of the (v, ω) "
                                "window to pin it")
            return
        self.gui.show_error("")
        self.pin(index)
        self.last_click = ("pin cell", pixel)

    def _on_click(self, event: Any, target: str) -> None:
        if self._card_hit(event) is not None:
            return  # on the (v, ω) card, whose own click pins a cell: not the ground
        point = ground_point(event.ray_origin, event.ray_direction)
        if point is None:
            self.gui.show_error(f"click the ground to set the {target}")
            return
        if target == "pin candidate":
            decision = self.frame().decision
            if decision is None:
                self.gui.show_error("no cycle to pin a candidate of")
            else:
                self.pin(nearest_candidate(decision, point))
            self.last_click = (target, point)
            return
        try:
            self.check_drive(f"set the shared simulation's {target}")
            if target == "start":
                self.playground.set_start(*point)
            else:
                self.playground.set_goal(*point)
        except (ValueError, ParameterError) as error:
            self.gui.show_error(str(error))
        else:
            self.gui.show_error("")
            self.last_click = (target, point)
        self.request_redraw()
