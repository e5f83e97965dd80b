"""What the viewer shows and how fast it runs: one object the Gui writes and the Viewer reads."""

from __future__ import annotations

from dataclasses import dataclass

CLICK_TARGETS = ("goal", "start", "pin candidate")


@dataclass
class ViewSettings:
    """The display settings of one :class:`~app.viewer.viewer.Viewer` (shared by its clients).

    The Gui's controls write these fields and ask for a redraw; the Viewer's
    simulation and draw threads read them. Nothing here changes the simulation.

    Attributes
    ----------
    speed : float
        Simulation speed, × real time (the Gui's slider: 0.1 to 5).
    color_by : str
        What the candidate rollouts are coloured by: "total", "rejected_by" or
        a term key (a key the current planner lacks falls back to "total").
    value_kind : str
        A term's value shown: "weighted", "normalised" or "raw".
    lift_scale : float
        m; each rollout is raised by its colour-scale score (0..1) × this.
    show_candidates : bool
        Draw the candidate rollouts.
    camera_view : str
        One of :data:`app.viewer.state.CAMERA_VIEWS`; the following views move every
        camera with the robot by its displacement (zoom and orbit stay the user's).
    click_target : str
        What a plain click on the ground does, one of :data:`CLICK_TARGETS`
        (a shift-click always moves the start, a ctrl-click pins the nearest rollout).
    hide_rejected : bool
        Draw only the admissible rollouts.
    frozen_step : int or None
        A past cycle shown as it was (the history slider); None = the live cycle.
    pinned : int or None
        Candidate index whose per-term table and margins are shown, highlighted magenta.
    pinned_control : (v, ω) or None
        The command of the pinned candidate when it was pinned: a later cycle pins the
        candidate with the same (v, ω), or drops the pin when none has it.
    pinned_cycle : int or None
        An MPPI pin's cycle (``MPPIDecision.cycle_index``): MPPI draws new samples every
        cycle, so no (v, ω) is kept; the pin stays on the sample index and the panel says
        when the cycle shown is not the one pinned (None: a DWA pin).
    explain_stage : int
        0 = off, else stage 1..9 of explain-this-cycle.
    window_zoom : bool
        The (v, ω) figure's axes on the dynamic window instead of all of V_s.
    window_in_scene : bool
        Also lay the (v, ω) figure in the scene beside the robot, where a click on a
        cell pins that candidate.
    """

    speed: float = 1.0
    color_by: str = "total"
    value_kind: str = "weighted"
    lift_scale: float = 0.0
    show_candidates: bool = True
    camera_view: str = "robot"
    click_target: str = "goal"
    hide_rejected: bool = False
    frozen_step: int | None = None
    pinned: int | None = None
    pinned_control: tuple[float, float] | None = None
    pinned_cycle: int | None = None
    explain_stage: int = 0
    window_zoom: bool = False
    window_in_scene: bool = False
