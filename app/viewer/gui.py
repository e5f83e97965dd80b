"""The playground's control panel: tabs of folders of viser GUI elements bound to a Viewer.

Six tabs, each fitting one screen at 1280 x 800: *Run* (simulation, planner, ghosts,
metrics, options, sandbox), *Lesson* (prepared cases staged at their key cycle),
*Inspect* (history scrub bar, freeze and re-score, pinned candidate, explain-this-cycle,
the per-term tables), *Window* (the velocity-space figure, colouring and legend), *Plots*
(time plots) and *Params* (weights with their exact sensitivity, then the other
parameters in collapsed folders).

Every parameter control is generated from :func:`mcdwa.parameter_specs` (range,
unit, group, help) and every weight slider from the term registry and
``mcdwa.dwa.params.WEIGHT_RANGE``; the label of a control is the parameter's key.
"""

from __future__ import annotations

import contextlib
import math
import threading
import time
from collections.abc import Iterator
from typing import Any

import numpy as np

from mcdwa import PLANNER_NAMES, PRESETS, TERMS, ParameterError, parameter_specs
from mcdwa.dwa.params import WEIGHT_RANGE, WEIGHT_SLIDER_MAX
from mcdwa.dwa.robots import DEFAULT_ROBOT, robot_names
from mcdwa.experiments.sim import MAX_EPISODE_STEPS
from mcdwa.mppi.optimizer import settings_specs
from mcdwa.mppi.planner import MPPI_PRESETS
from mcdwa.nav import NAVIGATORS

from .colours import (
    CHOSEN_COLOR,
    PINNED_COLOR,
    RUNNER_UP_COLOR,
    VALUE_KINDS,
    breakdown_table,
    colorbar,
    metrics_table,
    quantities,
    sensitivity_table,
    swatch,
    vspace_caption,
)
from .frame import EXPLAIN_STAGES, Frame, explain_text
from .lessons import LESSONS
from .scene import (
    GHOST_RGBS,
    GOAL_RGB,
    LOCAL_PATH_RGB,
    OBSTACLE_RGB,
    PATH_RGB,
    ROBOT_RGB,
    START_RGB,
    drawn_candidates,
)
from .settings import CLICK_TARGETS
from .state import CAMERA_VIEWS, SERIES

TABS = ("Run", "Lesson", "Inspect", "Window", "Plots", "Params")
#: The compare-mode folder: ghosts are DWA presets (MPPI's own period and settings are not
#: shared with a DWA main robot; docs/DECISIONS.md, MPPI in the playground)
GHOSTS_LABEL = "ghosts (compare mode; DWA presets only)"
#: the Params tab's export targets: Nav2 per distribution, or move_base
EXPORT_TARGETS = ("Nav2 humble", "Nav2 jazzy", "Nav2 kilted", "Nav2 rolling", "move_base")


#: s between two updates of the time plots while the simulation plays (each redraws the
#: whole episode); paused, stepped or frozen, every change is drawn at once
PLOT_SECONDS_PLAYING = 1.0


def export_file(planner: Any, target: str) -> tuple[str, str | None]:
    """(file name, YAML text) of ``planner`` exported for ``target`` (an
    :data:`EXPORT_TARGETS` entry), or (the reason, None) when the target cannot run it."""
    from mcdwa import bridge

    if target not in EXPORT_TARGETS:
        return f"unknown target {target!r}; known: {', '.join(EXPORT_TARGETS)}", None
    if target == "move_base":
        fmt, distro, filename = "move-base", "humble", f"{planner.name}-move_base.yaml"
    else:
        distro = target.split()[1]
        fmt, filename = "nav2", f"{planner.name}-nav2-{distro}.yaml"
    try:
        return filename, bridge.export_text(planner, fmt=fmt, distro=distro)
    except bridge.BridgeError as error:
        return str(error), None
CYCLE_ACTIONS = ("Step", "Reset")
HISTORY_ACTIONS = ("live", "resume here")
EXPLAIN_ACTIONS = {"◀ back": -1, "next ▶": +1, "off": None}
PLOT_UNITS = {"v": "m/s", "yaw_rate": "rad/s", "total": "", "admissible": "candidates",
              "clearance": "m"}

NO_LESSON = "(free play)"
#: parameter groups -> GUI folder
WEIGHTS_FOLDER = "term options"
FOLDER_OF_GROUP = {"term": WEIGHTS_FOLDER, "time": "Robot limits",
                   "limits": "Robot limits", "sampling": "Sampling & constraints",
                   "constraints": "Sampling & constraints", "path": "Global path & evaluation",
                   "evaluation": "Global path & evaluation"}
OTHER_FOLDER = "Other options"  # a parameter group the viewer does not know yet


#: The MPPI settings with a slider (the critics' weights are in the weights folder).
MPPI_SLIDERS = ("temperature", "gamma", "vx_std", "wz_std", "batch_size")


def folder_of(group: str) -> str:
    return FOLDER_OF_GROUP.get(group, OTHER_FOLDER)


def slider_step(low: float, high: float, integer: bool) -> float:
    """A round step giving about 2000 positions over [low, high] (1 for integers)."""
    if integer:
        return 1
    return 10.0 ** math.floor(math.log10((high - low) / 2000.0))


class Gui:
    """Builds the tabs and keeps them in sync with the playground.

    The display controls write ``viewer.settings`` (a :class:`ViewSettings`);
    the parameter and planner controls call the playground. An error is shown at
    the top of the panel *and* right under the control that caused it.
    """

    def __init__(self, viewer: Any) -> None:  # an app.viewer.viewer.Viewer, which imports us
        self.viewer = viewer
        self.pg = viewer.playground
        self.settings = viewer.settings
        gui = viewer.gui_api
        self.gui = gui
        #: what this thread is setting programmatically (:attr:`_syncing`, :attr:`_drawing`):
        #: viser calls a control's callbacks synchronously on the thread that assigns its
        #: value, and a browser's edit on one of its executor threads, so a flag shared by
        #: every thread made a student's edit that arrived while the draw thread synced the
        #: panel count for nothing
        self._local = threading.local()
        self.param_controls: dict[str, Any] = {}
        self.weight_controls: dict[str, Any] = {}
        self.control_folders: dict[str, Any] = {}
        self.error_slots: dict[str, Any] = {}
        self.weight_folders: list[Any] = []
        self.plots: dict[str, Any] = {}
        self._plotted: tuple = ()
        self._plotted_at = -math.inf  # time.monotonic() of the last plot update
        self._followed_pg: tuple | None = None
        self.message = gui.add_markdown("", order=0)
        self.tab_group = gui.add_tab_group(order=1)
        self.tabs = {name: self.tab_group.add_tab(name) for name in TABS}

        with self.tabs["Run"]:
            if viewer.classroom is not None:
                self._build_class()
            with gui.add_folder("Simulation"):
                self.play = gui.add_button("Play", hint="run / pause the shared simulation")
                self.cycle_buttons = gui.add_button_group(
                    "episode", CYCLE_ACTIONS, hint="Step: one control cycle Δt; Reset: robots "
                                                 "back to the start")
                self.speed = gui.add_slider("speed", 0.1, 5.0, 0.1, self.settings.speed,
                                            hint="simulation speed, × real time")
                self.status = gui.add_markdown("")
                self.key_line = gui.add_html(scene_key_line())
            with gui.add_folder("Options", expand_by_default=False):
                self.click_sets = gui.add_dropdown(
                    "click sets", CLICK_TARGETS, initial_value=self.settings.click_target,
                    hint="what a click on the ground does; shift-click moves the start, "
                         "ctrl-click pins the nearest rollout")
                self.max_steps = gui.add_number("max_steps", self.pg.max_steps, min=1,
                                                max=MAX_EPISODE_STEPS, step=1,
                                                hint="episode ends after this many cycles")
                self.camera = gui.add_dropdown(
                    "camera", CAMERA_VIEWS, initial_value=self.settings.camera_view,
                    hint="robot / follow robot / top-down follow the robot and keep your zoom")
                self.robot = gui.add_dropdown(
                    "robot", robot_names(), initial_value=self.pg_robot(),
                    hint="robot profile: limits, accelerations, radius and control period "
                         "(mcdwa/robots/*.yaml); the preset's weights run on it")
                self.navigator = gui.add_dropdown(
                    "navigator", tuple(NAVIGATORS), initial_value=self.pg.navigator,
                    hint="re-planning and recoveries around the planner, as move_base / Nav2 "
                         "run one (none: the planner alone)")
                self.sensing = gui.add_dropdown(
                    "sensing", ("off", "on"), initial_value=self.pg.sensing,
                    hint="on: the robot sees the map only through its laser (BARN's: 270°, "
                         "2.5 m marking, 3 m clearing) and plans on what it saw; the true "
                         "map is drawn faint, the seen obstacles raised")
            with gui.add_folder("Planner"):
                self.planner = gui.add_dropdown("planner", (*PLANNER_NAMES, *MPPI_PRESETS),
                                                initial_value=self.pg.planner_name)
                with gui.add_folder("about this planner", expand_by_default=False):
                    self.planner_note = gui.add_markdown("")
                self.map = gui.add_dropdown("map", self.pg.map_names,
                                            initial_value=self.pg.map_name)
                with gui.add_folder(GHOSTS_LABEL, expand_by_default=False) as self.ghosts_folder:
                    self.compare = {name: gui.add_checkbox(
                        f"ghost {name}", False, hint="run this planner as a ghost robot "
                        "(DWA presets only: an MPPI ghost would run at its own 20 Hz)")
                        for name in PLANNER_NAMES}
            with gui.add_folder("Metrics", expand_by_default=False):
                self.metrics = gui.add_html("")

        with self.tabs["Lesson"]:
            self.lesson = gui.add_dropdown("lesson", (NO_LESSON, *LESSONS),
                                           initial_value=NO_LESSON)
            self.lesson_note = gui.add_markdown("Pick a prepared failure case.")

        with self.tabs["Inspect"]:
            with gui.add_folder("History, freeze and re-score"):
                self.history = gui.add_slider("cycle", 0, 1, 1, 0, disabled=True,
                                              hint="scrub back to any kept past cycle; "
                                                   "weights then re-score it")
                self.history_buttons = gui.add_button_group(
                    "history", HISTORY_ACTIONS, hint="live: show the current cycle; resume here: "
                    "continue the episode from the frozen cycle with the current weights")
                self.rescore_note = gui.add_markdown("")
            with gui.add_folder("Pin and explain"):
                self.pin_number = gui.add_number("pin #", -1, min=-1, max=20_000, step=1,
                                                 hint="candidate index to pin (-1: none); "
                                                      "or ctrl-click a rollout, or click a cell "
                                                      "of Window → show in the scene")
                self.explain_buttons = gui.add_button_group(
                    "explain", tuple(EXPLAIN_ACTIONS), hint="step through this cycle in 9 stages")
                self.explain_note = gui.add_markdown("")
                self.explain_figure = gui.add_image(
                    np.zeros((8, 8, 3), np.uint8), label="this stage in (v, ω)",
                    format="jpeg", jpeg_quality=92, visible=False)
            with gui.add_folder("Why this one"):
                self.breakdown = gui.add_html("")
        with self.tabs["Window"]:
            self.vspace = gui.add_image(np.zeros((8, 8, 3), np.uint8),
                                        label="velocity space (v, ω)", format="jpeg",
                                        jpeg_quality=92)  # 3x faster to encode than PNG
            self.vspace_zoom = gui.add_checkbox("zoom on V_d", self.settings.window_zoom,
                                                hint="axes on V_d instead of all of V_s")
            self.vspace_in_scene = gui.add_checkbox(
                "show in the scene", self.settings.window_in_scene,
                hint="lay this figure beside the robot in the 3D view: click a cell there to "
                     "pin its candidate")
            self.vspace_caption = gui.add_html("")
            with gui.add_folder("Colouring", expand_by_default=False):
                self.color_by = gui.add_dropdown("colour by", ["total"],
                                                 initial_value=self.settings.color_by,
                                                 hint="quantity the candidate rollouts show")
                self.value_kind = gui.add_dropdown("term value", VALUE_KINDS,
                                                   initial_value=self.settings.value_kind)
                self.lift = gui.add_slider("lift by score", 0.0, 3.0, 0.05,
                                           self.settings.lift_scale,
                                           hint="raise each rollout by score × this height, m")
                self.show_candidates = gui.add_checkbox("show candidates",
                                                        self.settings.show_candidates)
                self.hide_rejected = gui.add_checkbox("hide rejected",
                                                      self.settings.hide_rejected)
            with gui.add_folder("Legend"):
                self.colorbar = gui.add_image(colorbar(), label="colour scale: low → high",
                                              format="png")
                self.legend = gui.add_html("")
            with gui.add_folder("Scene key", expand_by_default=False):
                self.scene_key = gui.add_html(scene_key())


        with self.tabs["Plots"]:
            self.plot_quantity = gui.add_dropdown("plot", [q for q in SERIES if q != "time"],
                                                  initial_value="v",
                                                  hint="per robot, over the episode")
            self.plot_note = gui.add_markdown("Play or step to fill the plots.")

        with self.tabs["Params"]:
            self.reset_params = gui.add_button("Reset to paper defaults")
            # one folder for files in and out (the tab must fit a 1280 x 800 window)
            with gui.add_folder("Preset file: save / load / export", expand_by_default=False):
                self.save_params = gui.add_button(
                    "Save current parameters", hint="download the planner and every slider "
                    "as a preset YAML file (mcdwa run/bench --planner file.yaml, REST, Load)")
                self.load_params = gui.add_upload_button(
                    "Load parameters", mime_type=".yaml,.yml",
                    hint="a preset YAML file (saved here, by mcdwa tune, or written by hand)")
                self.params_note = gui.add_markdown("")
                self.export_target = gui.add_dropdown(
                    "target", EXPORT_TARGETS, initial_value=EXPORT_TARGETS[0],
                    hint="Nav2 per ROS 2 distribution (the keys differ: MPPI's motion_model), "
                    "or ROS1 move_base's base_local_planner")
                self.export_button = gui.add_button(
                    "Export parameters", hint="download the current weights and limits as "
                    "the target's parameter YAML (and show it below)")
                self.export_text = gui.add_text("file", "", multiline=True,
                                                hint="the exported YAML, to copy")
                self.export_note = gui.add_markdown("")
            specs = parameter_specs()
            titles = dict.fromkeys([*FOLDER_OF_GROUP.values(),
                                    *(folder_of(spec["group"]) for spec in specs.values())])
            self.weights_folder = gui.add_folder("Weights")
            with self.weights_folder:
                self.sensitivity = gui.add_html("", order=0.7)
                self.folders = {WEIGHTS_FOLDER: gui.add_folder(WEIGHTS_FOLDER, order=0.8,
                                                                expand_by_default=False)}
            self.more_folder = gui.add_folder("More parameters", expand_by_default=False)
            with self.more_folder:
                for title in titles:
                    if title != WEIGHTS_FOLDER:
                        self.folders[title] = gui.add_folder(title, expand_by_default=False)
            for name, spec in specs.items():
                folder = self.folders[folder_of(spec["group"])]
                with folder:
                    self.param_controls[name] = self._param_control(name, spec)
                self.control_folders[name] = folder
            self.mppi_controls: dict[str, Any] = {}
            with self.more_folder:  # inside "More parameters": the tab fits 1280 x 800
                self.mppi_folder = gui.add_folder("MPPI optimizer", expand_by_default=False)
            mppi_specs = settings_specs()
            with self.mppi_folder:  # an MPPI preset's own settings (MPPI_SLIDERS)
                for name in MPPI_SLIDERS:
                    spec = mppi_specs[name]
                    self.mppi_controls[name] = self._param_control(
                        name, {**spec, "help": f"MPPI presets: {spec['help']}"},
                        value=spec["default"])
                    self.control_folders[name] = self.mppi_folder
        self.build_weights()
        self._bind()
        self.sync()

    # ----------------------------------------------------------- building
    def _param_control(self, name: str, spec: dict[str, Any], *, value: Any = None) -> Any:
        value = self.pg.param_value(name) if value is None else value
        hint = spec["help"] + (f" [{spec['unit']}]" if spec["unit"] else "")
        if spec["kind"] == "bool":
            control = self.gui.add_checkbox(name, bool(value), hint=hint)
        elif spec["kind"] == "choice":
            control = self.gui.add_dropdown(name, spec["choices"], initial_value=value,
                                            hint=hint)
        else:
            integer = spec["kind"] == "int"
            step = slider_step(spec["min"], spec["max"], integer)
            control = self.gui.add_slider(name, spec["min"], spec["max"], step, value,
                                          hint=f"{hint}, range {spec['min']}..{spec['max']}")
        control.on_update(lambda event, key=name: self._on_param(key, event.target.value))
        return control

    def build_weights(self) -> None:
        """One slider per term weight of the selected planner, the others in a subfolder."""
        for folder in self.weight_folders:
            folder.remove()
        for key in TERMS:
            slot = self.error_slots.pop(key, None)
            if slot is not None:
                slot.remove()
        self.weight_controls = {}
        used = list(self.pg.planner.weights)
        # MPPI's bringup weights reach 14 (PathAlign): its sliders go to 20
        mppi = getattr(self.pg.planner, "family", "dwa") == "mppi"
        low, high = WEIGHT_RANGE[0], min(WEIGHT_RANGE[1], 20.0 if mppi else WEIGHT_SLIDER_MAX)
        with self.weights_folder:
            main = self.gui.add_folder(f"weights of {self.pg.planner_name}", order=0.5)
            other = self.gui.add_folder("other terms (weight 0)", order=0.6,
                                        expand_by_default=False)
        self.weight_folders = [main, other]
        for key in TERMS:
            folder = main if key in used else other
            with folder:
                control = self.gui.add_slider(
                    key, low, high, slider_step(low, high, False), self.pg.param_value(key),
                    hint=f"weight of {key}: {TERMS[key].description} ({TERMS[key].source})")
            control.on_update(lambda event, k=key: self._on_param(k, event.target.value))
            self.weight_controls[key] = control
            self.control_folders[key] = folder

    def _bind(self) -> None:
        viewer = self.viewer
        self.play.on_click(lambda _: self._guard(lambda: viewer.set_playing(not viewer.playing)))
        self.cycle_buttons.on_click(lambda e: self._guard(
            viewer.single_step if e.target.value == "Step" else self._on_reset))
        self.speed.on_update(lambda e: self._user(e, viewer.set_speed, float(e.target.value)))
        self.click_sets.on_update(lambda e: setattr(self.settings, "click_target",
                                                    e.target.value))
        self.max_steps.on_update(lambda e: self._user(e, self._on_max_steps, e.target.value))
        self.planner.on_update(lambda e: self._not_syncing(self._on_planner, e.target.value))
        self.robot.on_update(lambda e: self._not_syncing(self._on_robot, e.target.value))
        self.navigator.on_update(lambda e: self._not_syncing(self.pg.set_navigator,
                                                             e.target.value))
        self.sensing.on_update(lambda e: self._not_syncing(self.pg.set_sensing,
                                                           e.target.value))
        self.map.on_update(lambda e: self._not_syncing(self._on_map, e.target.value))
        for name, box in self.compare.items():
            box.on_update(lambda e, n=name: self._not_syncing(self._on_compare))
        self.lesson.on_update(lambda e: self._not_syncing(self._on_lesson, e.target.value))
        for control in (self.color_by, self.value_kind, self.lift, self.show_candidates,
                        self.hide_rejected):
            control.on_update(lambda e: self._user(e, self._on_colouring))
        self.camera.on_update(lambda e: self._guard(setattr, self.settings, "camera_view",
                                                    e.target.value))
        self.reset_params.on_click(lambda _: self._guard(self._on_reset_params))
        self.save_params.on_click(lambda e: self._guard(self._on_save_params, e.client))
        self.export_button.on_click(lambda e: self._guard(self._on_export, e.client))
        self.load_params.on_upload(lambda e: self._guard(self._on_load_params,
                                                         e.target.value))
        self.history.on_update(lambda e: self._user(e, viewer.freeze, int(e.target.value)))
        self.history_buttons.on_click(lambda e: self._guard(
            viewer.freeze, None) if e.target.value == HISTORY_ACTIONS[0]
            else self._guard(viewer.resume_here))
        self.pin_number.on_update(lambda e: self._user(e, viewer.pin, int(e.target.value)))
        self.explain_buttons.on_click(lambda e: self._guard(
            self._explain, EXPLAIN_ACTIONS[e.target.value]))
        self.plot_quantity.on_update(lambda e: self._guard(self._forget_plots))
        self.vspace_zoom.on_update(lambda e: self._guard(
            setattr, self.settings, "window_zoom", bool(e.target.value)))
        self.vspace_in_scene.on_update(lambda e: self._guard(
            setattr, self.settings, "window_in_scene", bool(e.target.value)))

    @property
    def _syncing(self) -> bool:
        """This thread is setting every control to the playground's state (no callbacks)."""
        return getattr(self._local, "syncing", False)

    @_syncing.setter
    def _syncing(self, value: bool) -> None:
        self._local.syncing = bool(value)

    @property
    def _drawing(self) -> set[int]:
        """ids of the controls this thread (the draw thread) is setting."""
        drawing = getattr(self._local, "drawing", None)
        if drawing is None:
            drawing = self._local.drawing = set()
        return drawing

    # ---------------------------------------------------------- callbacks
    def _not_syncing(self, function: Any, *args: Any) -> None:
        if not self._syncing:
            self._guard(function, *args)

    def _user(self, event: Any, function: Any, *args: Any) -> None:
        """A control's callback, unless the draw thread is setting this control (viser calls
        callbacks synchronously from the assignment, see :meth:`_set`)."""
        if self._syncing or id(event.target) in self._drawing:
            return
        self._guard(function, *args)

    @contextlib.contextmanager
    def _drawn(self, control: Any) -> Iterator[None]:
        """Changes to ``control`` inside this block are the draw thread's, not a user's."""
        self._drawing.add(id(control))
        try:
            yield
        finally:
            self._drawing.discard(id(control))

    def _set(self, control: Any, value: Any) -> None:
        """Set a control from the draw thread without it counting as a user's edit."""
        if control.value != value:
            with self._drawn(control):
                control.value = value

    def _guard(self, function: Any, *args: Any, near: str | None = None) -> None:
        """Run a callback; a bad input shows a message instead of raising."""
        try:
            function(*args)
        except (ParameterError, ValueError) as error:
            self.show_error(str(error), near=near)
        else:
            self.show_error("", near=near)
        self.viewer.request_redraw()

    def show_error(self, text: str, *, near: str | None = None) -> None:
        """The message at the top of the panel and, for a control's error, under that control."""
        self.message.content = f"**⚠ {text}**" if text else ""
        if near is None or near not in self.control_folders and near != "max_steps":
            return
        slot = self.error_slots.get(near)
        if slot is None and text:
            control = {**self.param_controls, **self.weight_controls,
                       "max_steps": self.max_steps}[near]
            folder = self.control_folders.get(near)
            with folder if folder is not None else self.tabs["Run"]:
                slot = self.gui.add_markdown("", order=control.order + 1e-3)
            self.error_slots[near] = slot
        if slot is not None:
            slot.content = f"<span style='color:#c00'>⚠ {text}</span>" if text else ""
            slot.visible = bool(text)

    def _on_max_steps(self, value: Any) -> None:
        try:
            self.viewer.check_drive("change the shared simulation's max_steps")
            self.pg.max_steps = value
        except ValueError as error:
            self._set(self.max_steps, self.pg.max_steps)
            self.show_error(str(error), near="max_steps")
        else:
            self.show_error("", near="max_steps")

    def _on_param(self, key: str, value: Any) -> None:
        if self._syncing:
            return
        try:
            self.viewer.check_drive(f"change {key} of the shared simulation")
        except ValueError as error:
            self.sync_params()
            self.show_error(str(error), near=key)
            return
        try:
            self.pg.set_param(key, value)
        except ParameterError as error:
            self.sync_params()  # back to the value the planner uses
            self.show_error(f"{error} — kept {key} = {self.pg.param_value(key)}", near=key)
        else:
            self.show_error("", near=key)
        self.viewer.request_redraw()

    def _on_reset(self) -> None:
        self.viewer.check_drive("reset the shared simulation")
        self.settings.frozen_step = None
        self.pg.reset()
        self.viewer.frame_robot()

    def _on_planner(self, name: str) -> None:
        try:
            self.viewer.check_drive("change the shared simulation's planner")
            self.pg.set_planner(name)
            self.build_weights()
        finally:
            self.sync()

    def pg_robot(self) -> str:
        """The name of the profile the main robot runs (Table I's when none is set)."""
        profile = self.pg.planner.robot
        return DEFAULT_ROBOT if profile is None else profile.name

    def _on_robot(self, name: str) -> None:
        try:
            self.pg.set_robot(name)
        except ParameterError as error:
            self.show_error(f"{error} — kept robot {self.pg_robot()}", near="robot")
        self.sync()

    def _on_map(self, name: str) -> None:
        try:
            self.viewer.load_map(name)
        finally:
            self.sync()

    def _on_compare(self) -> None:
        try:
            self.viewer.check_drive("change the shared simulation's ghosts")
            self.pg.set_compare([n for n, box in self.compare.items()
                                 if box.value and n != self.pg.planner_name])
        finally:
            self.sync()

    def _on_lesson(self, title: str) -> None:
        viewer, pg = self.viewer, self.pg
        try:
            viewer.check_drive("start a lesson on the shared simulation")
        except ValueError:
            self._syncing = True
            try:
                self.lesson.value = NO_LESSON
            finally:
                self._syncing = False
            raise
        if title == NO_LESSON:
            self.lesson_note.content = "Pick a prepared failure case."
            pg.set_compare(())
            self.sync()
            return
        lesson = LESSONS[title]
        viewer.set_playing(False)
        self.settings.frozen_step, self.settings.pinned = None, None
        viewer.load_map(lesson.map_name)
        pg.set_robot(None)  # the lessons are written for the paper's Table I robot
        pg.set_planner(lesson.planner)
        pg.reset_params()
        pg.set_navigator(lesson.navigator)
        pg.set_compare(lesson.compare)
        self.settings.color_by = lesson.color_by
        for _ in range(lesson.key_step):  # play to the moment that matters
            if not pg.step():
                break
        viewer.frame_lesson()
        self.settings.window_zoom = lesson.window_zoom
        self._set(self.vspace_zoom, lesson.window_zoom)
        self.lesson_note.content = (f"*Paused at cycle {pg.steps}: open the "
                                    f"**{lesson.tab}** tab.*\n\n{lesson.full_note}")
        self.build_weights()
        self.sync()

    def _on_colouring(self) -> None:
        settings = self.settings
        settings.color_by = self.color_by.value
        settings.value_kind = self.value_kind.value
        settings.lift_scale = float(self.lift.value)
        settings.show_candidates = bool(self.show_candidates.value)
        settings.hide_rejected = bool(self.hide_rejected.value)

    def _on_reset_params(self) -> None:
        self.viewer.check_drive("reset the shared simulation's parameters")
        self.pg.reset_params()
        self.sync_params()

    def _on_save_params(self, client: Any) -> None:
        filename, text = self.pg.preset_yaml()
        if client is not None:
            client.send_file_download(filename, text.encode("utf-8"))
        self.params_note.content = f"Saved `{filename}`."

    def _on_export(self, client: Any) -> None:
        """The current planner (weights, limits, every slider) as the chosen target's
        parameter file: downloaded, and shown in the text area; a planner the target has
        no plugin for is refused with the reason."""
        filename, text = export_file(self.pg.planner, self.export_target.value)
        if text is None:
            self.export_note.content = f"**Not exported:** {filename}"
            return
        self.export_text.value = text
        if client is not None:
            client.send_file_download(filename, text.encode("utf-8"))
        self.export_note.content = f"Exported `{filename}`."

    def _on_load_params(self, upload: Any) -> None:
        self.viewer.check_drive("load parameters into the shared simulation")
        try:
            name = self.pg.load_preset_yaml(upload.content.decode("utf-8"), upload.name)
        except (ValueError, UnicodeDecodeError) as error:  # PresetError is a ValueError
            self.params_note.content = f"**Not loaded:** {error}"
            return
        self.planner.options = tuple(PRESETS)
        self.params_note.content = f"Loaded `{upload.name}` as planner **{name}**."
        self.build_weights()
        self.sync()

    def _explain(self, step: int | None) -> None:
        self.viewer.set_playing(False)
        stage = self.settings.explain_stage
        self.settings.explain_stage = 0 if step is None else max(0, min(9, stage + step))

    # ---------------------------------------------------------- the class
    def _build_class(self) -> None:
        """Run → Class: sandbox, presenter token, scenarios (a classroom's views only)."""
        gui, classroom = self.gui, self.viewer.classroom
        sandbox = classroom.in_sandbox(self.viewer)
        with gui.add_folder("Class"):
            self.class_note = gui.add_markdown("")
            self.sandbox_button = gui.add_button(
                "open my own sandbox", visible=not sandbox,
                hint="a private simulation, panel and camera for you alone (the shared one "
                     "goes on for everyone else); one per student")
            self.close_sandbox_button = gui.add_button(
                "close my sandbox", visible=sandbox,
                hint="free your sandbox now and watch the shared screen")
            with gui.add_folder("Presenter", expand_by_default=False, visible=not sandbox):
                self.presenter_token = gui.add_text("presenter token", "",
                                                    hint="the token mcdwa serve printed")
                self.presenter_button = gui.add_button("unlock the shared simulation")
                self.push_button = gui.add_button(
                    "push this scenario to every sandbox", visible=False,
                    hint="everyone start from here: map, start, goal, planner, parameters")
            with gui.add_folder("Scenario: share / open", expand_by_default=False):
                self.share_button = gui.add_button(
                    "share as a code", hint="a short code others type to open this scenario")
                self.code_input = gui.add_text("scenario code", "",
                                               hint="the code someone shared, e.g. K7Q2X")
                self.code_button = gui.add_button("open the code")
                self.save_scenario = gui.add_button(
                    "save scenario file", hint="download map, start, goal, planner and "
                    "parameters as JSON (mcdwa serve --scenario FILE opens it)")
                self.load_scenario = gui.add_upload_button("load scenario file",
                                                           mime_type=".json")
                self.scenario_note = gui.add_markdown("")
        self.sandbox_button.on_click(lambda _: self._class_action(
            classroom.open_sandbox, self.viewer))
        self.close_sandbox_button.on_click(lambda _: self._class_action(
            classroom.close_sandbox, self.viewer))
        self.presenter_button.on_click(lambda _: self._guard(self._on_presenter))
        self.push_button.on_click(lambda _: self._guard(self._on_push))
        self.share_button.on_click(lambda _: self._guard(self._on_share))
        self.code_button.on_click(lambda _: self._guard(self._on_code))
        self.save_scenario.on_click(lambda e: self._guard(self._on_save_scenario, e.client))
        self.load_scenario.on_upload(lambda e: self._guard(self._on_load_scenario,
                                                           e.target.value))

    def _class_action(self, action: Any, *args: Any) -> None:
        """Open / close a sandbox: this panel is replaced on success, so it is not touched
        after; a refusal shows here."""
        try:
            action(*args)
        except (ParameterError, ValueError) as error:
            self.show_error(str(error))

    def sync_class(self) -> None:
        """The Class folder for who this browser is: watching, presenter or in a sandbox."""
        classroom = self.viewer.classroom
        if classroom is None:
            return
        sandbox = classroom.in_sandbox(self.viewer)
        presenter = classroom.is_presenter(self.viewer)
        self.sandbox_button.visible = not sandbox
        self.close_sandbox_button.visible = sandbox
        self.presenter_token.visible = self.presenter_button.visible = not (sandbox
                                                                            or presenter)
        self.push_button.visible = presenter
        self.class_note.content = (
            "**Your sandbox**: only you see and drive it." if sandbox else
            "**Presenter**: you drive the shared simulation." if presenter else
            "**Shared screen, read-only**: the presenter drives it. Open your own sandbox "
            "to drive a copy.")

    def _on_presenter(self) -> None:
        self.viewer.classroom.claim_presenter(self.viewer, self.presenter_token.value)
        self._set(self.presenter_token, "")
        self.sync_class()

    def _on_push(self) -> None:
        count = self.viewer.classroom.push_scenario(self.viewer)
        self.scenario_note.content = f"Pushed to {count} sandbox(es)."

    def _on_share(self) -> None:
        classroom = self.viewer.classroom
        code = classroom.share_code(self.viewer)
        self.scenario_note.content = (f"Scenario code **{code}**: others type it in "
                                      "*scenario code* and press *open the code*, or open "
                                      f"the link {classroom.link_of(self.viewer, code)}")

    def _on_code(self) -> None:
        classroom = self.viewer.classroom
        scenario = classroom.scenario_of_code(self.code_input.value)
        classroom.load_scenario(self.viewer, scenario)
        self.scenario_note.content = f"Opened scenario **{self.code_input.value.strip().upper()}**."

    def _on_save_scenario(self, client: Any) -> None:
        from .scenario import scenario_json, scenario_of

        text = scenario_json(scenario_of(self.pg))
        if client is not None:
            client.send_file_download("mcdwa-scenario.json", text.encode("utf-8"))
        self.scenario_note.content = "Saved `mcdwa-scenario.json`."

    def _on_load_scenario(self, upload: Any) -> None:
        from .scenario import parse_scenario

        scenario = parse_scenario(upload.content, upload.name)
        self.viewer.classroom.load_scenario(self.viewer, scenario)
        self.scenario_note.content = f"Opened `{upload.name}`."

    def _forget_plots(self) -> None:
        self._plotted = ()

    # --------------------------------------------------------------- sync
    def sync_params(self) -> None:
        """Set every parameter control to the planner's current value (no callbacks)."""
        self._syncing = True
        try:
            for name, control in {**self.param_controls, **self.weight_controls}.items():
                control.value = self.pg.param_value(name)
            mppi = getattr(self.pg.planner, "family", "dwa") == "mppi"
            for name, control in self.mppi_controls.items():  # off for a DWA planner
                control.disabled = not mppi
                if mppi:
                    control.value = self.pg.param_value(name)
        finally:
            self._syncing = False

    def sync_camera(self) -> None:
        self._set(self.camera, self.settings.camera_view)

    def sync_pin(self) -> None:
        pinned = self.settings.pinned
        self._set(self.pin_number, -1 if pinned is None else pinned)

    def sync(self) -> None:
        """Every control to the playground's state (after a planner/map/lesson change)."""
        self._syncing = True
        try:
            self.planner.value = self.pg.planner_name
            self.robot.options = robot_names()
            self.robot.value = self.pg_robot()
            self.map.options = self.pg.map_names
            self.map.value = self.pg.map_name
            for name, box in self.compare.items():
                box.value = name in self.pg.compare and name != self.pg.planner_name
                box.disabled = name == self.pg.planner_name  # the main robot runs it
            self.planner_note.content = self.pg.planner.description
            self.navigator.value = self.pg.navigator
            staged = LESSONS.get(self.lesson.value)
            if staged is not None and (self.pg.map_name, self.pg.planner_name) != (
                    staged.map_name, staged.planner):  # the user left the lesson
                self.lesson.value = NO_LESSON
        finally:
            self._syncing = False
        self.sync_params()

    def follow_playground(self) -> None:
        """Another browser (the presenter) changed the planner, a parameter or the map of
        the simulation this panel shows: the controls follow."""
        signature = (self.pg.planner_name, id(self.pg.planner), self.pg.map_name,
                     self.pg.compare, self.pg.max_steps)
        if signature == self._followed_pg:
            return
        if self._followed_pg is not None and self._followed_pg[0] != signature[0]:
            self.build_weights()
        self._followed_pg = signature
        self.sync()
        self._set(self.max_steps, self.pg.max_steps)
        self._set(self.speed, self.viewer.driver.speed)

    def update_panels(self, frame: Frame) -> None:
        """Per-frame panel contents: status, history, tables, figure, legend, plots."""
        self.follow_playground()
        decision, settings = frame.decision, self.settings
        self.status.content = frame.status
        self.play.label = "Pause" if self.viewer.playing else "Play"
        self._update_history(frame)
        if decision is not None:
            options = quantities(decision)
            if tuple(self.color_by.options) != tuple(options):
                with self._drawn(self.color_by):
                    self.color_by.options = options
            wanted = settings.color_by if settings.color_by in options else "total"
            self._set(self.color_by, wanted)
            self.breakdown.content = breakdown_table(decision, pinned=frame.pinned,
                                                     margins=frame.margins)
            if frame.pin_note:
                self.breakdown.content = (f"<div style='font-size:0.8em'>{frame.pin_note}"
                                          "</div>" + self.breakdown.content)
                self.sync_pin()
            if frame.figure is not None:  # None: playing, the last figure is recent enough
                self.vspace.image = frame.figure
                self.vspace.visible = True
                label = frame.coloring.label if frame.coloring is not None else "total"
                caption = vspace_caption(decision, frame.stage, label)
                if self.viewer.playing and not self.settings.window_in_scene:
                    seconds = self.viewer.figure_seconds()
                    every = ("about once a second" if seconds <= 1.0 else
                             f"about every {seconds:.0f} s")
                    caption += (f"<div style='font-size:0.8em'>Cycle {frame.steps}: while "
                                f"playing, this figure is redrawn {every}; pause for every "
                                "cycle.</div>")
                self.vspace_caption.content = caption
            self.explain_note.content = (explain_text(frame.stage, decision, frame.params,
                                                      frame.state, settings, frame.coloring)
                                         if frame.stage else
                                         f"Explain this cycle in {len(EXPLAIN_STAGES)} stages: "
                                         "press *next ▶*.")
            if frame.stage:  # the stage's figure here, beside its sentence (defect 5)
                self.explain_figure.image = frame.figure
            self.explain_figure.visible = bool(frame.stage)
        else:
            self.breakdown.content = ("Main robot's episode over: reset, or click a new goal "
                                      "to continue.")
            self.vspace.visible = False
            self.vspace_caption.content = "No cycle: the main robot's episode has ended."
            self.explain_note.content = ""
        self.sensitivity.content = (
            sensitivity_table(frame.sensitivity,
                              objective=getattr(frame.decision, "objective", ""))
            if frame.sensitivity is not None else
            "<div style='font-size:0.8em'>Pause to see how far each weight can move "
            "before the choice changes.</div>")
        coloring = frame.coloring
        legend = coloring.legend if coloring is not None else ""
        if decision is not None:
            steps = decision.rollouts.shape[1] - 1
            shown = len(drawn_candidates(len(decision.rollouts), steps))
            if shown < len(decision.rollouts):
                legend += (f"<div style='font-size:0.8em'>Drawing {shown} of "
                           f"{len(decision.rollouts)} rollouts (evenly spaced).</div>")
        self.legend.content = legend
        self.colorbar.visible = coloring is not None and coloring.label != "rejected_by"
        self.metrics.content = metrics_table(frame.metrics)
        self._update_plots(frame)

    def _update_history(self, frame: Frame) -> None:
        steps = frame.steps
        self.history.disabled = steps == 0
        low = min(frame.first_kept, max(steps - 1, 0))
        high = max(steps, low + 1)
        if (self.history.min, self.history.max) != (low, high):
            with self._drawn(self.history):
                self.history.min, self.history.max = low, high
        self._set(self.history, steps if frame.frozen_step is None else frame.frozen_step)
        self.rescore_note.content = frame.status + "\n\n" + (
            frame.rescore_note or ("Frozen: move a weight (Params) to re-score this cycle."
                                   if frame.frozen_step is not None else
                                   "Live. Drag *cycle* back to freeze a past cycle."))

    def _update_plots(self, frame: Frame) -> None:
        quantity = self.plot_quantity.value
        robots = [key for key in frame.robots if frame.series.get(key)]
        signature = (quantity, tuple(robots), frame.steps,
                     tuple(len(frame.series[key]) for key in robots))
        if signature == self._plotted or not robots:
            return
        now = time.monotonic()
        if self.viewer.playing and now - self._plotted_at < PLOT_SECONDS_PLAYING:
            return  # the whole episode again, O(cycles): once a second while it plays
        self._plotted, self._plotted_at = signature, now
        main_rows = frame.series.get("", [])
        steps = sorted({int(row["step"]) for key in robots for row in frame.series[key]})
        x = np.array(steps, float) * frame.params.dt
        names = {key: (key or self.pg.planner_name) for key in robots}
        columns = []
        for key in robots:
            by_step = {int(row["step"]): row.get(quantity, np.nan) for row in frame.series[key]}
            columns.append(np.array([by_step.get(s, np.nan) for s in steps], float))
        colors = [ROBOT_RGB, *GHOST_RGBS]
        series = ({"label": "t [s]"},) + tuple(
            {"label": names[key], "stroke": "rgb({},{},{})".format(*colors[i % len(colors)]),
             "width": 2} for i, key in enumerate(robots))
        unit = PLOT_UNITS.get(quantity, "")
        self._plot("robots", (x, *columns), series, f"{quantity} [{unit}]" if unit else quantity)
        term_keys = [k[5:] for k in (main_rows[0] if main_rows else {}) if k.startswith("term:")]
        if main_rows and term_keys:
            main_x = np.array([row["time"] for row in main_rows])
            # a planner switch mid-episode (DWA <-> MPPI) leaves other terms in older rows
            term_columns = tuple(np.array([row.get(f"term:{k}", np.nan) for row in main_rows])
                                 for k in term_keys)
            palette = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b",
                       "#e377c2", "#7f7f7f", "#bcbd22", "#17becf")
            term_series = ({"label": "t [s]"},) + tuple(
                {"label": k, "stroke": palette[i % len(palette)], "width": 1.5}
                for i, k in enumerate(term_keys))
            self._plot("terms", (main_x, *term_columns), term_series,
                       "chosen candidate: contribution per term (main robot)")
        self.plot_note.content = (f"{len(steps)} cycles; x = time on the obstacles' clock "
                                  "(s).")

    def _plot(self, name: str, data: tuple, series: tuple, title: str) -> None:
        handle = self.plots.get(name)
        labels = tuple(s["label"] for s in series)
        if handle is not None and getattr(handle, "_labels", None) == labels \
                and handle.title == title:
            handle.data = data
            return
        if handle is not None:
            handle.remove()
        with self.tabs["Plots"]:
            handle = self.gui.add_uplot(data, series, title=title, aspect=2.2,
                                        scales={"x": {"time": False}},  # seconds, not dates
                                        order=10 if name == "robots" else 11)
        handle._labels = labels
        self.plots[name] = handle
def scene_key_line() -> str:
    """The scene's colours in two short lines, on the first screen (Run tab)."""
    items = ((PATH_RGB, "A* path"), (LOCAL_PATH_RGB, "P_local"), (CHOSEN_COLOR, "chosen"),
             (RUNNER_UP_COLOR, "runner-up"), (PINNED_COLOR, "pinned"),
             (OBSTACLE_RGB, "moving obstacles"), (ROBOT_RGB, "robot"), (GOAL_RGB, "goal"))
    return ('<div style="font-size:0.78em;line-height:1.4">'
            + " ".join(f"<span style='white-space:nowrap'>{swatch(color)} {text}</span>"
                       for color, text in items)
            + " · red ring: collision · full key: Window tab</div>")


def scene_key() -> str:
    """HTML key of the scene layers (their colours come from app.viewer.scene)."""
    items = ((ROBOT_RGB, "robot (flat disc of its radius, white bar = heading)"),
             (PATH_RGB, "A* global path"), (LOCAL_PATH_RGB, "local path segment P_local"),
             (OBSTACLE_RGB, "moving obstacles"), (GOAL_RGB, "goal"), (START_RGB, "start"),
             (CHOSEN_COLOR, "chosen rollout (thick, black outline)"),
             (RUNNER_UP_COLOR, "runner-up rollout"), (PINNED_COLOR, "pinned rollout"))
    lines = "<br/>".join(f"{swatch(color)} {text}" for color, text in items)
    return ('<div style="font-size:0.8em;line-height:1.5">' + lines +
            "<br/>Executed trajectory coloured by speed, 0 → v_max on the same scale; "
            "ghost robots and their trajectories in their own colour. Click the ground to "
            "set the goal, shift-click to move the start, ctrl-click to pin a rollout; "
            "with Window → show in the scene, click a cell of the (v, ω) card to pin "
            "it.</div>")
