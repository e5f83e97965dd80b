"""The viser server of the playground: one shared simulation, drawn for every client.

Two background threads: the *simulation* thread steps the playground at the
chosen speed (cycles per second = speed / Δt) and never waits for a browser;
the *draw* thread redraws, at most ``display_hz`` times a second, only the
latest state. viser culls queued messages for the same scene node, so a slow
browser receives fewer frames instead of stalling anything.
"""

from __future__ import annotations

import contextlib
import io
import threading
import time
from typing import Any

import numpy as np
import viser

from mcdwa import ParameterError

from .colours import candidate_colors, quantities
from .gui import Gui
from .scene import GHOST_RGBS, LOCAL_PATH_RGB, PATH_RGB, ROBOT_RGB, SceneLayers
from .settings import ViewSettings
from .state import RUNNING, Playground, camera_pose, ground_point, outcome_of

DISPLAY_HZ = 20.0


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

    Attributes
    ----------
    settings : ViewSettings
        What is drawn and how fast the simulation runs; the Gui writes it.
    playing : bool
        The simulation thread is stepping the playground.
    """

    def __init__(self, playground: Playground, *, host: str = "127.0.0.1", port: int = 8080,
                 display_hz: float = DISPLAY_HZ, threads: bool = True) -> None:
        self.playground = playground
        with contextlib.redirect_stdout(io.StringIO()):  # viser prints its own URL table
            self.server = viser.ViserServer(host=host, port=port, label="mcdwa playground",
                                            verbose=False)
        self.server.gui.configure_theme(control_width="large", show_share_button=False)
        self.host, self.port = host, self.server.get_port()
        self.display_hz = float(display_hz)
        self.playing = False
        self.settings = ViewSettings()
        self._camera_view = self.settings.camera_view  # the view the cameras were last moved to
        self.layers = SceneLayers(self.server)
        self._drawn_version = -1
        self._drawn_map: Any = None
        self._drawn_paths: dict[str, np.ndarray] = {}
        self._drawn_goal: tuple[float, ...] = ()
        self._redraw = threading.Event()
        self._stop = threading.Event()
        self.frames_drawn = 0
        self.gui = Gui(self)
        self._register_clicks()
        self._threads = [threading.Thread(target=self._sim_loop, name="mcdwa-sim", daemon=True),
                         threading.Thread(target=self._draw_loop, name="mcdwa-draw",
                                          daemon=True)]
        self.draw()
        for thread in self._threads if threads else ():
            thread.start()

    @property
    def url(self) -> str:
        host = "localhost" if self.host in ("0.0.0.0", "127.0.0.1") else self.host
        return f"http://{host}:{self.port}"

    # ------------------------------------------------------------- control
    def set_playing(self, playing: bool) -> None:
        self.playing = bool(playing) and not self.playground.finished
        self.request_redraw()

    def single_step(self) -> None:
        self.playing = False
        self.playground.step()

    def load_map(self, name: str) -> None:
        self.playing = False
        self.playground.load_map(name)
        self._set_camera()

    def request_redraw(self) -> None:
        self._redraw.set()

    def stop(self) -> None:
        """Stop both threads and the viser server."""
        self._stop.set()
        self._redraw.set()
        for thread in self._threads:
            if thread.is_alive():
                thread.join(timeout=2.0)
        with contextlib.redirect_stdout(io.StringIO()):  # viser announces the stop
            self.server.stop()

    # ------------------------------------------------------------ threads
    def _sim_loop(self) -> None:
        while not self._stop.is_set():
            if not self.playing:
                time.sleep(0.01)
                continue
            began = time.perf_counter()
            try:
                moved = self.playground.step()
            except (ParameterError, ValueError) as error:  # keep the thread alive
                self.gui.show_error(str(error))
                moved = False
            if not moved or self.playground.finished:
                self.playing = False
            self._redraw.set()
            period = self.playground.planner.params.dt / max(self.settings.speed, 1e-3)
            time.sleep(max(0.0, period - (time.perf_counter() - began)))

    def _draw_loop(self) -> None:
        interval = 1.0 / self.display_hz
        while not self._stop.is_set():
            requested = self._redraw.wait(timeout=0.25)
            self._redraw.clear()
            if self._stop.is_set():
                break
            if not requested and self.playground.version == self._drawn_version:
                continue
            began = time.perf_counter()
            try:
                self.draw()
            except Exception as error:  # a drawing bug must not kill the viewer
                self.gui.show_error(f"drawing failed: {error!r}")
            time.sleep(max(0.0, interval - (time.perf_counter() - began)))

    # ---------------------------------------------------------------- draw
    def draw(self) -> None:
        """Redraw every layer that changed, from one consistent snapshot."""
        pg = self.playground
        with pg.lock:
            grid, goal, start = pg.grid, pg.goal.copy(), pg.start.copy()
            runs = {"": pg.main, **pg.ghosts}
            snapshot = {key: (run.history.states, run.path, run.decision(), run.planner.params,
                              outcome_of(run)) for key, run in runs.items()}
            obstacles = pg.obstacle_array()
            metrics = {(key or pg.planner_name): pg.metrics(key) for key in runs}
            colors = [ROBOT_RGB, *(GHOST_RGBS[i % len(GHOST_RGBS)] for i in range(len(runs) - 1))]
            for m, color in zip(metrics.values(), colors, strict=True):
                m["color"] = color
            status = (f"t = {pg.sim_time:.1f} s, step {pg.steps}, "
                      f"**{pg.outcome}**" + ("" if pg.outcome == RUNNING else " — episode over"))
            version = pg.version
        settings = self.settings
        decision = snapshot[""][2]
        coloring = None
        if decision is not None:
            quantity = settings.color_by if settings.color_by in quantities(decision) else "total"
            coloring = candidate_colors(decision, quantity, settings.value_kind)
        with self.server.atomic():
            if self._drawn_map is not grid:
                self.layers.draw_map(grid)
                self._drawn_map = grid
                self._set_camera()
            if self._drawn_goal != (*goal, *start):
                self.layers.draw_goal(goal, start)
                self._drawn_goal = (*goal, *start)
            for key, (trajectory, path, _, run_params, _) in snapshot.items():
                if self._drawn_paths.get(key) is not path:
                    self.layers.draw_path(path, name=f"/path/{key or 'main'}",
                                          color=PATH_RGB if not key else (120, 120, 120),
                                          thickness=0.05 if not key else 0.025)
                    self._drawn_paths[key] = path
                index = list(snapshot).index(key)
                color = GHOST_RGBS[(index - 1) % len(GHOST_RGBS)] if key else ROBOT_RGB
                self.layers.draw_robot(key, trajectory[-1], run_params.robot_radius, color=color,
                                       opacity=0.55 if key else None)
                self.layers.draw_trajectory(key, trajectory, run_params.v_max,
                                            color=color if key else None)
            self.layers.remove_robots({key or "main" for key in snapshot})
            for stale in set(self._drawn_paths) - set(snapshot):
                self.server.scene.remove_by_name(f"/path/{stale}")
                self._drawn_paths.pop(stale)
            self.layers.draw_obstacles(obstacles)
            local = decision.local_path if decision is not None else np.zeros((0, 2))
            self.layers.draw_path(local, name="/path/local", color=LOCAL_PATH_RGB, height=0.035,
                                  thickness=0.09)
            self.layers.draw_candidates(decision, coloring, lift_scale=settings.lift_scale,
                                        visible=settings.show_candidates)
            self.gui.update_panels(decision, coloring, metrics, status)
            if settings.camera_view == "follow robot":
                self._set_camera(snapshot[""][0][-1][:3])
            elif settings.camera_view != self._camera_view:
                self._set_camera()
        self._drawn_version = version
        self.frames_drawn += 1

    def _set_camera(self, robot_pose: np.ndarray | None = None) -> None:
        pg = self.playground
        start = pg.start if robot_pose is None else robot_pose
        position, look_at = camera_pose(pg.grid, start, pg.goal, self.settings.camera_view)
        self._camera_view = self.settings.camera_view
        self.server.initial_camera.position = tuple(position)
        self.server.initial_camera.look_at = tuple(look_at)
        for client in self.server.get_clients().values():
            client.camera.position = tuple(position)
            client.camera.look_at = tuple(look_at)

    # --------------------------------------------------------------- clicks
    def _register_clicks(self) -> None:
        scene = self.server.scene

        @scene.on_click()
        def _(event: viser.SceneClickEvent) -> None:
            self._on_click(event, self.settings.click_target)

        @scene.on_click(modifier="shift")
        def _(event: viser.SceneClickEvent) -> None:
            self._on_click(event, "start")

    def _on_click(self, event: Any, target: str) -> None:
        point = ground_point(event.ray_origin, event.ray_direction)
        if point is None:
            self.gui.show_error("click the ground to set the goal")
            return
        try:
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
