"""The playground's control panel: folders of viser GUI elements bound to a Viewer.

Every parameter control is generated from :func:`mcdwa.parameter_specs` (range,
unit, group, help) and every weight slider from the term registry and
``mcdwa.dwa.params.WEIGHT_RANGE``; the label of a control is the parameter's key.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

from mcdwa import PLANNER_NAMES, PRESETS, TERMS, ParameterError, parameter_specs
from mcdwa.dwa.params import WEIGHT_RANGE, WEIGHT_SLIDER_MAX
from mcdwa.experiments.sim import MAX_EPISODE_STEPS

from .colours import (
    CHOSEN_COLOR,
    RUNNER_UP_COLOR,
    VALUE_KINDS,
    breakdown_table,
    colorbar,
    metrics_table,
    quantities,
    swatch,
    velocity_space_image,
    vspace_caption,
)
from .lessons import LESSONS
from .scene import (
    GOAL_RGB,
    LOCAL_PATH_RGB,
    OBSTACLE_RGB,
    PATH_RGB,
    ROBOT_RGB,
    START_RGB,
    drawn_candidates,
)
from .settings import CLICK_TARGETS
from .state import CAMERA_VIEWS

if TYPE_CHECKING:
    from .viewer import Viewer

NO_LESSON = "(free play)"
#: parameter groups -> GUI folder
FOLDER_OF_GROUP = {"term": "Weights & term options", "time": "Robot limits",
                   "limits": "Robot limits", "sampling": "Sampling & constraints",
                   "constraints": "Sampling & constraints", "path": "Global path & evaluation",
                   "evaluation": "Global path & evaluation"}
OTHER_FOLDER = "Other options"  # a parameter group the viewer does not know yet


def folder_of(group: str) -> str:
    return FOLDER_OF_GROUP.get(group, OTHER_FOLDER)


def slider_step(low: float, high: float, integer: bool) -> float:
    """A round step giving about 2000 positions over [low, high] (1 for integers)."""
    if integer:
        return 1
    return 10.0 ** math.floor(math.log10((high - low) / 2000.0))


class Gui:
    """Builds the folders and keeps them in sync with the playground.

    The display controls write ``viewer.settings`` (a :class:`ViewSettings`);
    the parameter and planner controls call the playground.
    """

    def __init__(self, viewer: Viewer) -> None:
        self.viewer = viewer
        self.pg = viewer.playground
        self.settings = viewer.settings
        gui = viewer.server.gui
        self.gui = gui
        self._syncing = False
        self._colour_sync = False
        self.param_controls: dict[str, Any] = {}
        self.weight_controls: dict[str, Any] = {}
        self.weight_folders: list[Any] = []
        self.message = gui.add_markdown("", order=0)

        with gui.add_folder("Simulation", order=1):
            self.play = gui.add_button("Play", icon=None, hint="run / pause the shared simulation")
            self.step_button = gui.add_button("Step", hint="one control cycle Δt")
            self.reset_button = gui.add_button("Reset", hint="robots back to the start")
            self.speed = gui.add_slider("speed", 0.1, 5.0, 0.1, self.settings.speed,
                                        hint="simulation speed, × real time")
            self.click_sets = gui.add_dropdown("click sets", CLICK_TARGETS,
                                               initial_value=self.settings.click_target,
                                               hint="what a click on the ground moves; "
                                                    "shift-click always moves the start")
            self.max_steps = gui.add_number("max_steps", self.pg.max_steps, min=1,
                                            max=MAX_EPISODE_STEPS, step=1,
                                            hint="episode ends after this many cycles")
            self.status = gui.add_markdown("")

        with gui.add_folder("Planner", order=2):
            self.planner = gui.add_dropdown("planner", PLANNER_NAMES,
                                            initial_value=self.pg.planner_name)
            self.planner_note = gui.add_markdown("")
            self.map = gui.add_dropdown("map", self.pg.map_names,
                                        initial_value=self.pg.map_name)
            self.compare = {name: gui.add_checkbox(f"ghost {name}", False,
                                                   hint="run this planner as a ghost robot")
                            for name in PLANNER_NAMES}

        with gui.add_folder("Lesson", order=3, expand_by_default=False):
            self.lesson = gui.add_dropdown("lesson", (NO_LESSON, *LESSONS),
                                           initial_value=NO_LESSON)
            self.lesson_note = gui.add_markdown("Pick a prepared failure case.")

        with gui.add_folder("Colouring", order=4):
            self.color_by = gui.add_dropdown("colour by", ["total"],
                                             initial_value=self.settings.color_by,
                                             hint="quantity the candidate rollouts show")
            self.value_kind = gui.add_dropdown("term value", VALUE_KINDS,
                                               initial_value=self.settings.value_kind)
            self.lift = gui.add_slider("lift by score", 0.0, 3.0, 0.05, self.settings.lift_scale,
                                       hint="raise each rollout by score × this height, m")
            self.show_candidates = gui.add_checkbox("show candidates",
                                                    self.settings.show_candidates)
            self.camera = gui.add_dropdown("camera", CAMERA_VIEWS,
                                           initial_value=self.settings.camera_view,
                                           hint="move every viewer's camera to a preset view")
            self.colorbar = gui.add_image(colorbar(), label="colour scale: low → high",
                                          format="png")
            self.legend = gui.add_html("")
            self.scene_key = gui.add_html(scene_key())

        with gui.add_folder("Why this one", order=5):
            self.breakdown = gui.add_html("")
            self.vspace = gui.add_image(np.zeros((8, 8, 3), np.uint8), label="(v, ω) window",
                                        format="png")
            self.vspace_caption = gui.add_html("")

        with gui.add_folder("Metrics", order=6):
            self.metrics = gui.add_html("")

        specs = parameter_specs()
        self.folders = {}
        titles = dict.fromkeys([*FOLDER_OF_GROUP.values(),
                                *(folder_of(spec["group"]) for spec in specs.values())])
        for index, title in enumerate(titles):
            self.folders[title] = gui.add_folder(title, order=7 + index,
                                                 expand_by_default=index == 0)
        with self.folders["Weights & term options"]:
            self.reset_params = gui.add_button("Reset to paper defaults")
        for name, spec in specs.items():
            with self.folders[folder_of(spec["group"])]:
                self.param_controls[name] = self._param_control(name, spec)
        self.build_weights()
        self._bind()
        self.sync()

    # ----------------------------------------------------------- building
    def _param_control(self, name: str, spec: dict[str, Any]) -> Any:
        value = self.pg.param_value(name)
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
        self.weight_controls = {}
        used = list(PRESETS[self.pg.planner_name].weights)
        low, high = WEIGHT_RANGE[0], min(WEIGHT_RANGE[1], WEIGHT_SLIDER_MAX)
        with self.folders["Weights & term options"]:
            main = self.gui.add_folder(f"weights of {self.pg.planner_name}", order=0.5)
            other = self.gui.add_folder("other terms (weight 0)", order=0.6,
                                        expand_by_default=False)
        self.weight_folders = [main, other]
        for key in TERMS:
            with main if key in used else other:
                control = self.gui.add_slider(
                    key, low, high, slider_step(low, high, False), self.pg.param_value(key),
                    hint=f"weight of {key}: {TERMS[key].description} ({TERMS[key].source})")
            control.on_update(lambda event, k=key: self._on_param(k, event.target.value))
            self.weight_controls[key] = control

    def _bind(self) -> None:
        viewer = self.viewer
        self.play.on_click(lambda _: viewer.set_playing(not viewer.playing))
        self.step_button.on_click(lambda _: self._guard(viewer.single_step))
        self.reset_button.on_click(lambda _: self._guard(self.pg.reset))
        self.speed.on_update(lambda e: setattr(self.settings, "speed", float(e.target.value)))
        self.click_sets.on_update(lambda e: setattr(self.settings, "click_target",
                                                    e.target.value))
        self.max_steps.on_update(lambda e: self._guard(setattr, self.pg, "max_steps",
                                                       e.target.value))
        self.planner.on_update(lambda e: self._not_syncing(self._on_planner, e.target.value))
        self.map.on_update(lambda e: self._not_syncing(self._on_map, e.target.value))
        for name, box in self.compare.items():
            box.on_update(lambda e, n=name: self._not_syncing(self._on_compare))
        self.lesson.on_update(lambda e: self._not_syncing(self._on_lesson, e.target.value))
        self.color_by.on_update(lambda e: None if self._colour_sync else self._on_colouring())
        self.value_kind.on_update(lambda e: self._not_syncing(self._on_colouring))
        self.lift.on_update(lambda e: self._not_syncing(self._on_colouring))
        self.show_candidates.on_update(lambda e: self._not_syncing(self._on_colouring))
        self.camera.on_update(lambda e: self._guard(setattr, self.settings, "camera_view",
                                                    e.target.value))
        self.reset_params.on_click(lambda _: self._guard(self._on_reset_params))

    # ---------------------------------------------------------- callbacks
    def _not_syncing(self, function: Any, *args: Any) -> None:
        if not self._syncing:
            self._guard(function, *args)

    def _guard(self, function: Any, *args: Any) -> None:
        """Run a callback; a bad input shows a message instead of raising."""
        try:
            function(*args)
        except (ParameterError, ValueError) as error:
            self.show_error(str(error))
        else:
            self.show_error("")
        self.viewer.request_redraw()

    def show_error(self, text: str) -> None:
        self.message.content = f"**⚠ {text}**" if text else ""

    def _on_param(self, key: str, value: Any) -> None:
        if self._syncing:
            return
        try:
            self.pg.set_param(key, value)
        except ParameterError as error:
            self.show_error(str(error))
            self.sync_params()  # back to the value the planner uses
        else:
            self.show_error("")
        self.viewer.request_redraw()

    def _on_planner(self, name: str) -> None:
        self.pg.set_planner(name)
        self.build_weights()
        self.sync()

    def _on_map(self, name: str) -> None:
        try:
            self.viewer.load_map(name)
        finally:
            self.sync()

    def _on_compare(self) -> None:
        self.pg.set_compare([n for n, box in self.compare.items() if box.value])

    def _on_lesson(self, title: str) -> None:
        if title == NO_LESSON:
            self.lesson_note.content = "Pick a prepared failure case."
            return
        lesson = LESSONS[title]
        self.viewer.set_playing(False)
        self.viewer.load_map(lesson.map_name)
        self.pg.set_planner(lesson.planner)
        self.pg.reset_params()
        self.pg.set_compare(lesson.compare)
        self.settings.color_by = lesson.color_by
        self.lesson_note.content = lesson.note
        self.build_weights()
        self.sync()

    def _on_colouring(self) -> None:
        settings = self.settings
        settings.color_by = self.color_by.value
        settings.value_kind = self.value_kind.value
        settings.lift_scale = float(self.lift.value)
        settings.show_candidates = bool(self.show_candidates.value)

    def _on_reset_params(self) -> None:
        self.pg.reset_params()
        self.sync_params()

    # --------------------------------------------------------------- sync
    def sync_params(self) -> None:
        """Set every parameter control to the planner's current value (no callbacks)."""
        self._syncing = True
        try:
            for name, control in {**self.param_controls, **self.weight_controls}.items():
                control.value = self.pg.param_value(name)
        finally:
            self._syncing = False

    def sync(self) -> None:
        """Every control to the playground's state (after a planner/map/lesson change)."""
        self._syncing = True
        try:
            self.planner.value = self.pg.planner_name
            self.map.options = self.pg.map_names
            self.map.value = self.pg.map_name
            for name, box in self.compare.items():
                box.value = name in self.pg.compare
            self.planner_note.content = PRESETS[self.pg.planner_name].description
        finally:
            self._syncing = False
        self.sync_params()

    def update_panels(self, decision: Any, coloring: Any, metrics: dict[str, dict],
                      status: str) -> None:
        """Per-frame panel contents: status, legend, breakdown, (v, ω) view, metrics."""
        self.status.content = status
        self.play.label = "Pause" if self.viewer.playing else "Play"
        if decision is not None:
            options = quantities(decision)
            wanted = self.settings.color_by if self.settings.color_by in options else "total"
            if tuple(self.color_by.options) != tuple(options) or self.color_by.value != wanted:
                self._colour_sync = True  # the draw thread's own flag: user edits still count
                try:
                    if tuple(self.color_by.options) != tuple(options):
                        self.color_by.options = options
                    self.color_by.value = wanted
                finally:
                    self._colour_sync = False
            self.breakdown.content = breakdown_table(decision)
            params = self.pg.planner.params
            if len(decision.controls) == params.candidates:
                self.vspace.image = velocity_space_image(
                    decision, params.v_samples, params.yaw_rate_samples,
                    cell_px=max(2, min(12, 320 // max(params.yaw_rate_samples, 1))))
                self.vspace_caption.content = vspace_caption(decision)
        else:
            self.breakdown.content = "Episode over: reset, or click a new goal to continue."
        legend = coloring.legend if coloring is not None else ""
        if decision is not None:
            steps = decision.rollouts.shape[1] - 1
            shown = len(drawn_candidates(len(decision.rollouts), steps))
            if shown < len(decision.rollouts):
                legend += (f"<div style='font-size:0.8em'>Drawing {shown} of "
                           f"{len(decision.rollouts)} rollouts (evenly spaced).</div>")
        self.legend.content = legend
        self.colorbar.visible = coloring is not None and coloring.label != "rejected_by"
        self.metrics.content = metrics_table(metrics)


def scene_key() -> str:
    """HTML key of the scene layers (their colours come from app.viewer.scene)."""
    items = ((ROBOT_RGB, "robot (disc of its radius, white bar = heading)"),
             (PATH_RGB, "A* global path"), (LOCAL_PATH_RGB, "local path segment P_local"),
             (OBSTACLE_RGB, "moving obstacles"), (GOAL_RGB, "goal"), (START_RGB, "start"),
             (CHOSEN_COLOR, "chosen rollout (thick)"), (RUNNER_UP_COLOR, "runner-up rollout"))
    lines = "<br/>".join(f"{swatch(color)} {text}" for color, text in items)
    return ('<div style="font-size:0.8em;line-height:1.5">' + lines +
            "<br/>Executed trajectory coloured by speed, 0 → v_max on the same scale; "
            "ghost robots and their trajectories in their own colour. Click the ground to "
            "set the goal, shift-click to move the start.</div>")
