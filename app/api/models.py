"""Request and response models (pydantic v2). Units: metres, seconds, radians.

Every float field refuses NaN and infinity (``allow_inf_nan=False``) and
positions, angles and speeds are bounded (``limits.MAX_COORDINATE`` ...); unknown
fields are refused (``extra="forbid"``), so a misspelt option is an error, not
a silently ignored one.
"""

from __future__ import annotations

import math
from typing import Annotated, Any, Literal

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    GetJsonSchemaHandler,
    StrictBool,
    ValidationError,
    WithJsonSchema,
    WrapValidator,
    field_validator,
    model_validator,
)
from pydantic_core import CoreSchema, PydanticCustomError, core_schema

from mcdwa.dwa.params import Params
from mcdwa.dwa.planners import PLANNER_NAMES
from mcdwa.dwa.presets import PRESET_KEYS
from mcdwa.dwa.robots import SHIPPED_ROBOTS

from . import limits

_DEFAULTS = Params()


def _whole(value: float) -> int:
    if not value.is_integer():
        raise ValueError("not a whole number")
    return int(value)


class _Integer:
    """pydantic metadata: a strict int, or a float with a zero fraction, in [ge, le]; one
    error (type ``integer``) naming the range otherwise."""

    def __init__(self, ge: int, le: int) -> None:
        self.ge, self.le = ge, le

    def __get_pydantic_core_schema__(self, source: Any, handler: Any) -> CoreSchema:
        return core_schema.union_schema(
            [core_schema.int_schema(strict=True, ge=self.ge, le=self.le),
             core_schema.no_info_after_validator_function(
                 _whole, core_schema.float_schema(strict=True, ge=self.ge, le=self.le))],
            custom_error_type="integer",
            custom_error_message=f"Input should be an integer in [{self.ge}, {self.le}]")


def integer(ge: int, le: int) -> Any:
    """An integer in [ge, le] as JSON Schema means one: ``3`` or ``3.0``, not ``true``,
    ``"3"`` or ``3.5`` (``{"type": "integer"}`` admits a number with a zero fraction)."""
    return Annotated[int, _Integer(ge, le),
                     WithJsonSchema({"type": "integer", "minimum": ge, "maximum": le})]


FiniteFloat = Annotated[float, Field(strict=True, allow_inf_nan=False)]
Coord = Annotated[float, Field(strict=True, ge=-limits.MAX_COORDINATE, le=limits.MAX_COORDINATE,
                               allow_inf_nan=False)]
Angle = Annotated[float, Field(strict=True, ge=-limits.MAX_ANGLE, le=limits.MAX_ANGLE,
                               allow_inf_nan=False)]
Rate = Annotated[float, Field(strict=True, ge=-limits.MAX_SPEED, le=limits.MAX_SPEED,
                              allow_inf_nan=False)]
Radius = Annotated[float, Field(strict=True, gt=0.0, le=100.0, allow_inf_nan=False)]
Point = Annotated[list[Coord], Field(min_length=2, max_length=2, description="(x, y), metres")]
State = Annotated[tuple[Coord, Coord, Angle, Rate, Rate],
                  Field(description="[x, y, yaw, v, yaw_rate] (m, m, rad, m/s, rad/s)")]
Pose = Annotated[tuple[Coord, Coord, Angle], Field(description="(x, y, yaw), m and rad")]
MapId = Annotated[str, Field(min_length=1, max_length=100, pattern=r"^[A-Za-z0-9][A-Za-z0-9_.-]*$",
                             description="a registered map id: a bundled map name such as "
                                         "`moving_00` or an id returned by `POST /maps`",
                             examples=["moving_00"])]
def _param_value(value: Any, handler: Any) -> Any:
    """One error for a bad parameter value, not one per member of the union (a NaN's
    first message was the boolean's)."""
    try:
        return handler(value)
    except ValidationError:
        if isinstance(value, float) and not math.isfinite(value):
            raise PydanticCustomError("finite_number", "Input should be a finite number: NaN "
                                      "and infinity are not JSON numbers") from None
        raise PydanticCustomError("param_value", "Input should be a boolean, a number or a "
                                  "string of at most 100 characters") from None


ParamValue = Annotated[bool | int | FiniteFloat | Annotated[str, Field(max_length=100)],
                       WrapValidator(_param_value)]
ParamOverrides = Annotated[
    dict[Annotated[str, Field(max_length=100)], ParamValue],
    Field(max_length=100, description="parameter overrides by field name (`v_max`, "
                                      "`v_samples`, ...), score-term key (sets that term's "
                                      "weight) or `<term>.<option>` (`goal_attraction.alpha`); "
                                      "see `GET /planners` for names and ranges",
          examples=[{"v_max": 1.5, "path_adherence": 2.0}])]
PresetParams = Annotated[
    dict[Annotated[str, Field(max_length=100)], ParamValue],
    Field(max_length=100, description="the preset's parameters by field name (`v_max`, "
                                      "`v_samples`, ...; `GET /planners` for names and "
                                      "ranges); term weights and options go in `terms`",
          examples=[{"v_max": 1.5, "v_samples": 11}])]
RobotName = Annotated[str, Field(description="a registered robot profile name (shipped: "
                                 + ", ".join(SHIPPED_ROBOTS) + "; `GET /planners` lists all "
                                 "under `robots`); the profile's limits, accelerations, "
                                 "radius and control period are the base the preset's "
                                 "parameters and `params` apply to; default: the preset's "
                                 "robot, else Table I. The schema enumerates the shipped "
                                 "profiles; a profile registered in the server process is "
                                 "accepted too", max_length=100,
                                 examples=["jackal-barn"],
                                 json_schema_extra={"enum": list(SHIPPED_ROBOTS)})]
PlannerName = Annotated[str, Field(description="a registered preset name (shipped: "
                                   + ", ".join(PLANNER_NAMES) + "; `GET /planners` lists all)",
                                   max_length=100, examples=["mc-dwa"])]


class TermEntry(BaseModel):
    """One term of an inline preset: a registered term key, its weight, its options."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)
    term: Annotated[str, Field(max_length=100)] = Field(
        description=(
            "a registered score-term key (`GET /planners` lists them)"))
    weight: Annotated[float, Field(strict=True, ge=0.0, le=100.0,
                                   allow_inf_nan=False)] | None = Field(
        None, description=(
            "the term's weight, dimensionless, in [0, 100]; default the term's "
            "default weight"))
    options: Annotated[dict[Annotated[str, Field(max_length=100)], ParamValue],
                       Field(max_length=100)] = Field(
        {}, description="the term's options by name, in their units (`GET /planners`)")


class PresetIn(BaseModel):
    """A whole preset in the request body, the same fields a preset YAML file holds."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)
    name: Annotated[str, Field(min_length=1, max_length=100)] = Field(
        "inline", description=(
            "the preset's label in answers"))
    description: Annotated[str, Field(max_length=2000)] = Field("", description="free text")
    params: PresetParams = {}
    terms: Annotated[list[TermEntry], Field(min_length=1, max_length=100)] = Field(
        description="the score terms, each with its weight and options")
    weight_rule: Annotated[str, Field(max_length=100)] | None = Field(
        None, description=(
            "a registered weight rule that re-weights terms per cycle; none: fixed "
            "weights"))
    robot: RobotName | None = Field(None, description="the robot profile the preset is "
                                                      "written for (a registered name)")


assert tuple(PresetIn.model_fields) == PRESET_KEYS  # one preset format everywhere
PlannerField = Annotated[PlannerName | PresetIn, Field(
    description="a preset name, or a whole preset (the fields of a preset YAML file)")]


class Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)


# ------------------------------------------------------------------ export (issue 21)
ExportFormat = Literal["nav2", "move-base"]
Distro = Literal["humble", "jazzy", "kilted", "rolling"]
ControllerName = Annotated[str, Field(
    pattern=r"^[A-Za-z_][A-Za-z0-9_]*$", max_length=100,
    description="nav2: the controller_server plugin name the block is written under")]


class MPPIPresetIn(Strict):
    """A whole MPPI preset (the fields of an `mcdwa/mppi/presets/*.yaml` file)."""

    name: Annotated[str, Field(min_length=1, max_length=100,
                               description="the preset's name")] = "inline"
    description: Annotated[str, Field(max_length=2000,
                                      description="one line on what it is")] = ""
    family: Literal["mppi"] = Field(description="`mppi`: Nav2's MPPI controller")
    params: PresetParams = {}
    mppi: Annotated[dict[Annotated[str, Field(max_length=100)], ParamValue],
                    Field(max_length=100, description="the optimizer's settings "
                                                      "(batch_size, time_steps, ...)")] = {}
    terms: Annotated[list[TermEntry], Field(min_length=1, max_length=100)] = Field(
        description="the critics (mppi_* terms), each with its weight and options")
    robot: RobotName | None = Field(None, description="the robot profile the preset is "
                                    "written for (a registered name; then `params` hold "
                                    "what differs from it); none: `params` are its robot")


class ExportRequest(Strict):
    """`POST /planners/export`: a posted preset, exported as `GET /planners/{name}/export`
    exports a registered one."""

    planner: PresetIn | MPPIPresetIn = Field(description="a whole preset (DWA-family or "
                                                         "MPPI)")
    format: ExportFormat = Field("nav2", description="nav2 or move-base")
    distro: Distro = Field("humble", description="nav2: the ROS 2 distribution whose keys "
                                                 "are written")
    robot: RobotName | None = Field(None, description="the preset on this robot profile "
                                      "(an MPPI preset's robot keys are replaced by the "
                                      "profile's, as `mcdwa export --robot` does)")
    controller: ControllerName = "FollowPath"


def _no_default(schema: dict[str, Any]) -> None:
    """A field that may be left out but not sent as null: no null default in the schema."""
    schema.pop("default", None)


def _exactly_one_of(schema: dict[str, Any], *fields: str) -> dict[str, Any]:
    schema["oneOf"] = [{"required": [name]} for name in fields]
    return schema


class MovingObstacleIn(Strict):
    """A disc patrolling between two points (ping-pong at constant speed)."""

    start: Point
    end: Point
    speed: Annotated[float, Field(strict=True, ge=0.0, le=10.0, description="m/s")] = 0.5
    radius: Annotated[float, Field(strict=True, ge=0.01, le=10.0, description="m")] = 0.3
    phase: Annotated[float, Field(strict=True, ge=0.0, lt=1.0,
                                  description="fraction of a round trip "
                                              "done at t = 0")] = 0.0


# Base64 (RFC 4648, padded, no line breaks) of bytes that begin with the 8-byte PNG
# signature: "iVBORw0KGg" and one of o-r encode it, then whole 4-character groups.
PNG_BASE64_PATTERN = (r"^iVBORw0KGg[o-r][A-Za-z0-9+/]([A-Za-z0-9+/]{4})*"
                      r"([A-Za-z0-9+/]{2}==|[A-Za-z0-9+/]{3}=)?$")


class InlineMap(Strict):
    """A map sent in the request: an occupancy array or a base64 PNG, plus its geometry."""

    occupancy: Annotated[
        list[Annotated[list[integer(-1, 100)],
                       Field(min_length=2, max_length=limits.MAX_MAP_CELLS // 2)]],
        Field(min_length=2, max_length=limits.MAX_MAP_CELLS // 2)] = Field(
        None, json_schema_extra=_no_default,
        description="rows of occupancy percent (0 free .. 100 occupied, -1 unknown; "
                          ">= 50 is an obstacle); row 0 is the LOWEST y. All rows the same "
                          f"length; at most {limits.MAX_MAP_CELLS} cells.",
        examples=[[[0, 0, 0, 0], [0, 100, 100, 0], [0, 0, 0, 0]]])
    png_base64: Annotated[str, Field(max_length=limits.MAX_BODY_BYTES,
                                     pattern=PNG_BASE64_PATTERN)] = Field(
        None, json_schema_extra=_no_default,
        description="a PNG image, base64 without line breaks (so it begins with "
                    "`iVBORw0KGg`, the PNG signature): dark = occupied, light = free (Nav2 trinary "
                          "rules, thresholds 0.65 / 0.196); the image's top row is the "
                          "highest y. Give this or `occupancy`, not both.")
    resolution: Annotated[float, Field(strict=True, ge=1e-4, le=100.0,
                                       description="cell size, m/cell",
                                       examples=[0.1])]
    origin: Annotated[list[Coord], Field(min_length=2, max_length=3)] = Field(
        default_factory=lambda: [0.0, 0.0, 0.0],
        description="world (x, y[, yaw]) of the lower-left corner of cell (0, 0); yaw is "
                    "stored, not applied")
    name: Annotated[str, Field(max_length=100)] = Field(
        "", description=(
            "a label (not part of the content id)"))
    description: Annotated[str, Field(max_length=1000)] = Field(
        "", description=(
            "free text (not part of the content id)"))
    start: Pose | None = Field(None, description="suggested start pose (x, y, yaw)")
    goal: Point | None = Field(None, description="suggested goal (x, y)")
    moving_obstacles: Annotated[list[MovingObstacleIn],
                                Field(max_length=limits.MAX_OBSTACLES)] = Field(
        [], description="discs patrolling between two points (m, m/s)")

    @classmethod
    def __get_pydantic_json_schema__(cls, core: CoreSchema,
                                     handler: GetJsonSchemaHandler) -> dict[str, Any]:
        schema = handler.resolve_ref_schema(handler(core))
        return _exactly_one_of(schema, "occupancy", "png_base64")

    @model_validator(mode="after")
    def _one_source(self) -> InlineMap:
        if (self.occupancy is None) == (self.png_base64 is None):
            raise ValueError("give exactly one of `occupancy` (2-D array) or `png_base64`")
        if self.occupancy is not None:
            width = len(self.occupancy[0])
            for row, values in enumerate(self.occupancy):  # a rule JSON Schema cannot state
                if len(values) != width:
                    raise PydanticCustomError(
                        "ragged_occupancy", "occupancy row {row} has {cells} cells, row 0 has "
                        "{width}: all rows must have the same length",
                        {"row": row, "cells": len(values), "width": width})
            cells = width * len(self.occupancy)
            if cells > limits.MAX_MAP_CELLS:
                raise PydanticCustomError("limit_exceeded", "occupancy has {cells} cells, the "
                                          "limit is {limit}",
                                          {"cells": cells, "limit": limits.MAX_MAP_CELLS})
        return self


class MapRequest(Strict):
    """Either a registered map id or an inline map (exactly one)."""

    map_id: MapId = Field(None, json_schema_extra=_no_default)
    map: InlineMap = Field(None, json_schema_extra=_no_default,
                           description="an inline map (registered as a side effect; the "
                                       "response gives its id)")

    @classmethod
    def __get_pydantic_json_schema__(cls, core: CoreSchema,
                                     handler: GetJsonSchemaHandler) -> dict[str, Any]:
        schema = handler.resolve_ref_schema(handler(core))
        return _exactly_one_of(schema, "map_id", "map")

    @model_validator(mode="after")
    def _one_map(self) -> MapRequest:
        if (self.map_id is None) == (self.map is None):
            raise ValueError("give exactly one of `map_id` or `map`")
        return self


class MapInfo(BaseModel):
    """What a map is: id, geometry, suggested start and goal, moving obstacles."""

    id: str = Field(
        description=(
            "the map id: a bundled map's name or `sha256-<16 hex>` of a posted "
            "map's content"))
    name: str = Field(description="the map's label")
    description: str = Field(description="free text")
    bundled: bool = Field(description="one of the server's bundled maps")
    shape: list[int] = Field(description="[rows, cols] in cells")
    resolution: float = Field(description="m/cell")
    origin: list[float] = Field(description="(x, y, yaw) of the lower-left corner")
    bounds: list[float] = Field(description="[x_min, y_min, x_max, y_max], m")
    start: list[float] | None = Field(
        description=(
            "suggested start pose (x, y, yaw), m and rad; null if none"))
    goal: list[float] | None = Field(description="suggested goal (x, y), m; null if none")
    moving_obstacles: list[dict[str, Any]] = Field(
        description=(
            "discs patrolling between two points: start, end (m), speed (m/s), "
            "radius (m), phase (fraction of a round trip)"))
    occupancy: list[list[int]] | None = Field(
        None, description="rows of occupancy percent, row 0 = lowest y (only with "
                          "`include_grid=true`)")


class MapList(BaseModel):
    maps: list[MapInfo] = Field(description="this page's maps")
    next_cursor: str | None = Field(description="pass as `cursor` for the next page; null on "
                                                "the last")


class PlanRequest(MapRequest):
    """A global path request."""

    start: Annotated[list[Coord], Field(min_length=2, max_length=3)] | None = Field(
        None, description="(x, y[, yaw]); default the map's start")
    goal: Point | None = Field(None, description="(x, y); default the map's goal")
    robot_radius: Annotated[float, Field(strict=True, ge=0.01, le=5.0, description="m")] = \
        _DEFAULTS.robot_radius
    safety_margin: Annotated[float, Field(strict=True, ge=0.0, le=5.0, description="m")] = \
        _DEFAULTS.safety_margin
    path_clearance: Annotated[float, Field(strict=True, ge=0.0, le=10.0, description=(
        "m; the path keeps this centre distance from obstacles where the map allows "
        "(the planners' `path_clearance`)"))] = _DEFAULTS.path_clearance
    smooth: StrictBool = Field(True, description="line-of-sight shortcutting and resampling")

    model_config = ConfigDict(json_schema_extra={"examples": [
        {"map_id": "moving_00", "start": [5.37, 7.41], "goal": [28.15, 30.45]}]})


class PlanResponse(BaseModel):
    map_id: str = Field(description="the map planned on")
    start: list[float] = Field(description="(x, y), m: the path's first point")
    goal: list[float] = Field(description="(x, y), m: the path's last point")
    clearance: float = Field(description="robot_radius + safety_margin, m (A* inflation)")
    path: list[list[float]] = Field(
        description="(M, 2) vertices of the smoothed polyline, m; first = start, last = goal "
                    "(the raw cell path with `smooth=false`). Post it to `/step`, "
                    "`/simulate` or `/sessions`: they resample it every `spacing` metres, "
                    "exactly as the simulator's own path")
    length: float = Field(description="polyline length of `path`, m")
    grid_cost: float = Field(description="octile cost of the optimal cell path, m")
    point_count: int = Field(description="M, points of `path` (at most `max_path_points`)")
    followed_point_count: int = Field(description="points of the path once resampled every "
                                                  "`spacing` metres (what a planner follows)")
    spacing: float = Field(description="resampling step, m: max(resolution, 0.05)")


class DecisionDetail(Strict):
    """What a planning step returns beyond the command (the step requests share these)."""

    include_candidates: StrictBool = Field(False, description="every candidate's control, terms, "
                                                        "admissibility and rejecting constraint")
    include_rollouts: StrictBool = Field(False, description="with include_candidates: every "
                                                      "candidate's rollout (K, N+1, 5)")
    include_sensitivity: StrictBool = Field(
        False, description="for each weight, the smallest change of it alone that changes the "
                           "chosen candidate, and to which candidate (exact: the total is "
                           "linear in each weight; MPPI: the cheapest sample, its cost "
                           "linear in weight ** cost_power)")


class StepRequest(DecisionDetail, MapRequest):
    """One planning cycle; everything it needs is here (stateless)."""

    state: State
    goal: Point | None = Field(None, description="(x, y); default the map's goal")
    path: Annotated[list[Point], Field(min_length=2, max_length=limits.MAX_PATH_POINTS)] | None \
        = Field(None, description="global path (M, 2); if absent it is planned with A* from "
                                  "the state's position to the goal, inflated by robot_radius "
                                  "+ safety_margin, as the simulator does (returned as "
                                  "`planned_path`)")
    planner: PlannerField = "mc-dwa"
    params: ParamOverrides = {}
    robot: RobotName | None = Field(None, description="a registered robot profile name "
                                                      "(`GET /planners`: `robots`); default "
                                                      "the preset's robot, else Table I")
    history: Annotated[list[tuple[Rate, Rate]], Field(max_length=limits.MAX_HISTORY)] = Field(
        [], description="previous commands [v, yaw_rate], oldest first (jerk terms)")
    obstacles: Annotated[list[tuple[Coord, Coord, Rate, Rate, Radius]],
                         Field(max_length=limits.MAX_OBSTACLES)] = Field(
        [], description="moving obstacles [x, y, vx, vy, radius] now")
    warm_start: Annotated[list[tuple[Rate, Rate]],
                          Field(max_length=limits.MAX_ROLLOUT_STEPS)] | None = Field(
        None, description="MPPI presets only: the control sequence to start from, "
                          "(time_steps, 2) [v, yaw_rate] (m/s, rad/s): send back the "
                          "`warm_start` the previous `/step` returned; default zeros (a "
                          "fresh controller). Another shape is a 422 naming the shape")

    model_config = ConfigDict(json_schema_extra={"examples": [
        {"map_id": "moving_00", "state": [5.37, 7.41, 0.545, 0.0, 0.0],
         "goal": [28.15, 30.45], "planner": "mc-dwa", "params": {"v_max": 1.5}},
        {"map_id": "moving_00", "state": [5.37, 7.41, 0.545, 0.0, 0.0],
         "goal": [28.15, 30.45], "planner": "mppi-table-i", "params": {"batch_size": 500}}]})


class Command(BaseModel):
    v: float = Field(description="m/s")
    yaw_rate: float = Field(description="rad/s")


class TermValues(BaseModel):
    raw: list[float | None] = Field(
        description=(
            "(K,) the term's raw value per candidate, in the term's unit; null "
            "where not finite"))
    normalised: list[float | None] = Field(
        description=(
            "(K,) normalised to [0, 1] over the admissible candidates, "
            "dimensionless"))
    weighted: list[float | None] = Field(description="(K,) weight times normalised, dimensionless")


class Candidates(BaseModel):
    controls: list[list[float]] = Field(description="(K, 2) [v, yaw_rate]")
    total: list[float | None] = Field(
        description=(
            "(K,) sum of the weighted terms, dimensionless; null for inadmissible "
            "candidates"))
    admissible: list[bool] = Field(description="(K,) passed every hard constraint")
    rejected_by: list[str] = Field(description='first failing constraint, "" if admissible')
    margins: dict[str, list[float | None]] = Field(
        description=(
            "constraint key -> (K,) margin in the constraint's unit (GET /planners lists "
            "them); >= 0 where satisfied, null where nothing is kept (+inf)"))
    terms: dict[str, TermValues] = Field(
        description=(
            "term key -> its raw / normalised / weighted values"))
    rollouts: list[list[list[float]]] | None = Field(
        None, description="(K, N+1, 5) [x, y, yaw, v, yaw_rate] (with include_rollouts)")
    softmax: list[float] | None = Field(
        None, description="MPPI: (K,) each sample's weight in the mean (sum 1)")
    control_cost: list[float] | None = Field(
        None, description="MPPI: (K,) each sample's control cost γ/σ² Σ u·(cv − u)")


class WeightChange(BaseModel):
    delta: float = Field(description="change of the weight at which the choice changes")
    weight: float = Field(description="the weight there, weight + delta")
    candidate: int = Field(description="index of the candidate chosen just past it")


class WeightSensitivity(BaseModel):
    weight: float = Field(description="this cycle's weight of the term")
    increase: WeightChange | None = Field(description="raising the weight alone; null when no "
                                                      "candidate takes over within [0, 100]")
    decrease: WeightChange | None = Field(description="lowering the weight alone; null when no "
                                                      "candidate takes over within [0, 100]")


class StepResponse(BaseModel):
    """A Decision (``mcdwa.Decision.to_dict``) plus the map id and any planned path."""

    map_id: str = Field(description="the map planned on")
    planner: str = Field(description="the preset's name")
    status: str = Field(description='"ok" or "no_admissible"')
    fallback: bool = Field(description="no candidate was admissible; `command` is the "
                                       "fallback (least braking deficit, else full braking)")
    command: Command = Field(description="the velocity command to send now")
    best: int = Field(description="index of the chosen candidate, -1 if none")
    runner_up: int = Field(description="index of the second-best candidate, -1 if none")
    candidate_count: int = Field(description="K, candidates evaluated")
    admissible_count: int = Field(description="candidates passing every hard constraint")
    rejected_counts: dict[str, int] = Field(
        description=(
            "constraint name -> candidates it rejected first"))
    weights: dict[str, float] = Field(description="term key -> this cycle's weight, dimensionless")
    window: dict[str, Any] = Field(
        description=(
            "the dynamic window: reachable v (m/s) and yaw_rate (rad/s) ranges"))
    best_breakdown: dict[str, dict[str, float | None]] | None = Field(
        description=(
            "term key -> raw / normalised / weight / weighted of the chosen "
            "candidate; null if none"))
    local_path: list[list[float]] = Field(
        description=(
            "(M', 2) the path points ahead of the robot used this cycle, m"))
    path_heading: float | None = Field(
        description=(
            "the path direction used for the heading term, rad; null without a path"))
    planned_path: list[list[float]] | None = Field(
        None, description="the smoothed A* polyline (vertices, m) used when the request had "
                          "none; send it back with the next step to keep the same path")
    candidates: Candidates | None = Field(
        None, description=(
            "every candidate's detail (with include_candidates)"))
    sensitivity: dict[str, WeightSensitivity] | None = Field(
        None, description="term key -> how far its weight may move before the choice changes "
                          "(with include_sensitivity; empty without a choice to change)")
    objective: str | None = Field(
        None, description='MPPI: "cost" (`total` and `weighted` are costs, lower is better; '
                          '`best` is the sample of largest softmax weight); null for DWA')
    sequence: list[list[float]] | None = Field(
        None, description="MPPI: (time_steps, 2) the new optimal control sequence; "
                          "`command` is its first control")
    warm_start: list[list[float]] | None = Field(
        None, description="MPPI: (time_steps, 2) `sequence` shifted by one step: send it as "
                          "`warm_start` with the next stateless `/step` (a session keeps it)")
    optimal_trajectory: list[list[float]] | None = Field(
        None, description="MPPI: (time_steps+1, 5) the rollout of `sequence`")


def _bounded(bound: float, unit: str) -> dict[str, Any]:
    return {"type": "number", "minimum": -bound, "maximum": bound, "description": unit}


# What SimulateRequest._start_bounds checks: 3 or 5 numbers, each within its own bound.
_START_ITEMS = [_bounded(limits.MAX_COORDINATE, "x, m"), _bounded(limits.MAX_COORDINATE, "y, m"),
                _bounded(limits.MAX_ANGLE, "yaw, rad"), _bounded(limits.MAX_SPEED, "v, m/s"),
                _bounded(limits.MAX_SPEED, "yaw_rate, rad/s")]
_START_SCHEMA = {"oneOf": [{"type": "array", "prefixItems": _START_ITEMS[:n], "minItems": n,
                            "maxItems": n} for n in (3, 5)]}


class SimulateRequest(MapRequest):
    """A whole episode."""

    start: Annotated[list[FiniteFloat], Field(min_length=3, max_length=5),
                     WithJsonSchema(_START_SCHEMA)] | None = Field(
        None, description="(x, y, yaw) or (x, y, yaw, v, yaw_rate); default the map's start")
    goal: Point | None = Field(None, description="(x, y); default the map's goal")
    planner: PlannerField = "mc-dwa"
    params: ParamOverrides = {}
    robot: RobotName | None = Field(None, description="a registered robot profile name "
                                                      "(`GET /planners`: `robots`); default "
                                                      "the preset's robot, else Table I")
    max_steps: integer(1, limits.MAX_SIM_STEPS) = Field(
        500, description="planning cycles (periods of dt) before the episode ends")
    seed: integer(0, 2 ** 32 - 1) | None = Field(
        None, description="shifts the moving obstacles' starting phases reproducibly")
    moving_obstacles: StrictBool = Field(True, description="use the map's moving obstacles")
    path: Annotated[list[Point], Field(min_length=2, max_length=limits.MAX_PATH_POINTS)] | None \
        = Field(None, description="global path; planned with A* if absent")
    include_trajectory: StrictBool = Field(True, description="add the states, commands, path "
                                                             "and obstacle positions")

    model_config = ConfigDict(json_schema_extra={"examples": [
        {"map_id": "moving_00", "planner": "mc-dwa", "max_steps": 200, "seed": 1}]})

    @field_validator("start")
    @classmethod
    def _start_bounds(cls, start: list[float] | None) -> list[float] | None:
        if start is None:
            return None
        if len(start) == 4:
            raise ValueError("start must be (x, y, yaw) or (x, y, yaw, v, yaw_rate), got 4 "
                             "numbers")
        bounds = [("x", limits.MAX_COORDINATE, "m"), ("y", limits.MAX_COORDINATE, "m"),
                  ("yaw", limits.MAX_ANGLE, "rad"), ("v", limits.MAX_SPEED, "m/s"),
                  ("yaw_rate", limits.MAX_SPEED, "rad/s")]
        for index, (value, (name, bound, unit)) in enumerate(zip(start, bounds, strict=False)):
            if abs(value) > bound:
                raise ValueError(f"start[{index}] ({name}) = {value:g} {unit} is outside "
                                 f"[{-bound:g}, {bound:g}]")
        return start


class SimulateResponse(BaseModel):
    """An Episode (``mcdwa.Episode.to_dict``) plus the map id."""

    map_id: str = Field(description="the map simulated on")
    map: str = Field(description="the map's label")
    planner: str = Field(description="the preset's name")
    seed: int | None = Field(
        description=(
            "the seed of the obstacles' phases; null: the map's own phases"))
    reason: str = Field(description='"goal", "collision", "stuck" or "max_steps"')
    metrics: dict[str, Any] = Field(
        description=(
            "success, TS (steps), PL (m), MSD (m), PC, jerk, planning_ms (ms), ..."))
    states: list[list[float]] | None = Field(
        None, description=(
            "(T+1, 5) [x, y, yaw, v, yaw_rate] (m, m, rad, m/s, rad/s)"))
    commands: list[list[float]] | None = Field(
        None, description=(
            "(T, 2) [v, yaw_rate] sent (m/s, rad/s)"))
    path: list[list[float]] | None = Field(None, description="(M, 2) the global path followed, m")
    goal: list[float] | None = Field(None, description="(x, y), m")
    obstacle_positions: list[list[list[float]]] | None = Field(
        None, description=(
            "(T+1, J, 2) moving-obstacle centres, m"))
    obstacle_radii: list[float] | None = Field(None, description="(J,) moving-obstacle radii, m")


class Health(BaseModel):
    status: str = Field(description="\"ok\"")
    version: str = Field(description="the mcdwa version")
    maps: int = Field(description="maps registered: bundled, pinned and stored")
    planners: list[str] = Field(description="the shipped preset names")
    components: dict[str, str] = Field(
        description="each part the service depends on and its state: `store` (the map "
                    "store: `ok`; when it is down the answer is a 503 naming it), `parse` "
                    "(the parse process: `ok`, or `restarting` after its child ended)")
    store: str = Field(description="the map store's kind: `memory`, `directory` or `redis`")


class ParameterSpec(BaseModel):
    kind: str = Field(description='"float", "int", "bool" or "choice"')
    default: Any = Field(description="the default value, in `unit`")
    min: float | None = Field(
        None, description=(
            "smallest allowed value, in `unit`; null for choices and booleans"))
    max: float | None = Field(
        None, description=(
            "largest allowed value, in `unit`; null for choices and booleans"))
    choices: list[str] | None = Field(None, description="allowed values of a choice")
    unit: str = Field(description="the value's unit (m, m/s, rad, s, 1, ...)")
    group: str = Field(description="the group the viewer shows it in")
    help: str = Field(description="what it does")
    term: str | None = Field(None, description="for `<term>.<option>`: the term it belongs to")
    tunable: bool | None = Field(None, description="whether the tuner may vary it")


class TermInfo(BaseModel):
    unit: str = Field(description="the raw value's unit")
    source: str = Field(description="where the term comes from (paper, equation)")
    description: str = Field(description="what the term scores")
    default_weight: float = Field(description="dimensionless weight when a preset gives none")
    options: dict[str, dict[str, Any]] = Field(description="option -> its spec (default, kind, "
                                                           "range, unit, help)")


class ConstraintInfo(BaseModel):
    unit: str = Field(description="the unit of its margin (>= 0 where satisfied)")
    description: str = Field(description="what the margin measures")
    fallback_may_break: bool = Field(description="the fallback command may break it when no "
                                                 "candidate is admissible")


class PlannerInfo(BaseModel):
    name: str = Field(description="the preset name (send it as `planner`)")
    description: str = Field(description="what the preset is")
    weights: dict[str, float] = Field(description="term key -> weight of the preset")
    terms: list[dict[str, Any]] = Field(description="the preset's term list: term, weight, "
                                                    "options")
    weight_rule: str | None = Field(description="the weight rule, null: fixed weights")
    robot: str | None = Field(None, description="the robot profile the preset names, null: "
                                                "Table I")
    defaults: dict[str, Any] = Field(description="every parameter's value in this preset")
    family: str = Field("dwa", description='"dwa", or "mppi" (Nav2\'s MPPI controller: '
                                           "sampled control sequences, critics as costs)")
    mppi: dict[str, Any] | None = Field(
        None, description="MPPI presets: the optimizer's settings (batch_size, time_steps, "
                          "model_dt, temperature, gamma, vx_std, wz_std, ...); each can be "
                          "sent in `params` (`parameters` gives their ranges); null for DWA")


class PlannerList(BaseModel):
    planners: list[PlannerInfo] = Field(description="every registered preset")
    robots: dict[str, dict[str, Any]] = Field(
        {}, description="robot profile name (send it as `robot`) -> its limits, "
                        "accelerations, control period `dt`, radius or footprint")
    parameters: dict[str, ParameterSpec] = Field(
        description=(
            "parameter name (or `<term>.<option>`) -> its spec"))
    terms: dict[str, TermInfo] = Field(
        description=(
            "term key -> its unit, source, default weight, options"))
    weight_range: list[float] = Field(description="[min, max] of any weight, dimensionless")
    constraints: dict[str, ConstraintInfo] = Field(
        description="constraint key -> its margin's unit and meaning, in the order a "
                    "rejection is attributed (terms that impose one, such as oscillation, "
                    "come after these)")



class SessionCreate(MapRequest):
    """A controller session: the map, the planner and the route, planned once."""

    start: Annotated[list[Coord], Field(min_length=2, max_length=3)] | None = Field(
        None, description="(x, y[, yaw]), m and rad, where the path starts; default the map's "
                          "start")
    goal: Point | None = Field(None, description="(x, y), m; default the map's goal")
    planner: PlannerField = "mc-dwa"
    params: ParamOverrides = {}
    robot: RobotName | None = Field(None, description="a registered robot profile name "
                                                      "(`GET /planners`: `robots`); default "
                                                      "the preset's robot, else Table I")
    corridor: Annotated[float, Field(strict=True, gt=0.0, le=100.0,
                                     allow_inf_nan=False)] | None = Field(
        None, description="m; a step whose state is farther than this from the path re-plans "
                          "from the state (default max(1 m, 2 * (robot_radius + "
                          "safety_margin)))")
    navigator: Literal["none", "move-base", "nav2"] | None = Field(
        None, description="navigator around the planner (re-planning, progress checking, "
                          "recoveries; mcdwa.nav): default the preset's own (move-base for "
                          "move-base-dwa), else none")
    scenario: dict[str, Any] | None = Field(
        None, description="a playground scenario file's JSON (`mcdwa-scenario/1`, saved from "
                          "the playground): its map, start, goal, planner, params, robot and "
                          "navigator fill the fields this body does not give (a session is one "
                          "robot: its ghosts, step limit and cycle do not apply)")
    scenario_code: Annotated[str, Field(pattern=r"^[A-Za-z0-9]{5}$")] | None = Field(
        None, description="a playground scenario code (the 5 characters Run → Class → share as "
                          "a code shows), with the API of `mcdwa serve`; the same as giving "
                          "that scenario as `scenario`")

    model_config = ConfigDict(json_schema_extra={"examples": [
        {"map_id": "moving_00", "planner": "mc-dwa", "params": {"v_max": 1.5}}]})

    @model_validator(mode="before")
    @classmethod
    def _from_scenario(cls, data: Any) -> Any:
        """A scenario's fields under the body's own (issue 23: sessions from a scenario)."""
        if not isinstance(data, dict) or not isinstance(data.get("scenario"), dict):
            return data
        import json

        from app.viewer.scenario import parse_scenario, session_fields

        try:
            fields = session_fields(parse_scenario(json.dumps(data["scenario"]), "scenario"))
        except ValueError as error:  # ScenarioError: what the file holds, not its shape
            raise PydanticCustomError("invalid_scenario", "{message}",
                                      {"message": str(error)}) from None
        if "map" in data:  # an inline map replaces the scenario's
            fields.pop("map_id")
        return {**fields, **data}

    @model_validator(mode="after")
    def _one_map(self) -> SessionCreate:  # replaces MapRequest's
        if self.scenario_code is not None and self.scenario is not None:
            raise ValueError("give at most one of `scenario` or `scenario_code`")
        if self.scenario_code is not None and self.map_id is None and self.map is None:
            return self  # the code's scenario gives the map (service.create_session)
        if (self.map_id is None) == (self.map is None):
            raise ValueError("give exactly one of `map_id` or `map`")
        return self


class SessionStepRequest(DecisionDetail):
    """One planning cycle of a session: the robot's state and what it sees now."""

    state: State
    obstacles: Annotated[list[tuple[Coord, Coord, Rate, Rate, Radius]],
                         Field(max_length=limits.MAX_OBSTACLES)] | None = Field(
        None, description="moving obstacles [x, y, vx, vy, radius] now (m, m, m/s, m/s, m); "
                          "absent: the last reported ones moved on at their velocity for one "
                          "dt")

    model_config = ConfigDict(json_schema_extra={"examples": [
        {"state": [5.37, 7.41, 0.545, 0.0, 0.0]}]})


class SessionGoal(Strict):
    """A new goal for a session: its path is re-planned from the last reported position."""

    goal: Point


class SessionMetrics(BaseModel):
    steps: int = Field(description="planning cycles run")
    replans: int = Field(description="global paths planned after the first")
    fallbacks: int = Field(description="cycles with no admissible candidate")
    distance: float = Field(description="m between the reported states")
    mean_step_ms: float | None = Field(description="ms of planning per cycle")
    age_s: float = Field(description="s since creation")
    idle_s: float = Field(description="s since the last request")


class SessionInfo(BaseModel):
    """A session's state: its path, command history, obstacle tracks and metrics."""

    id: str = Field(description="the session id (`/sessions/{id}`)")
    map_id: str = Field(description="the session's map")
    planner: str = Field(description="the preset's name")
    goal: list[float] = Field(description="(x, y), m")
    path: list[list[float]] = Field(description="(V, 2) vertices of the current path, m")
    corridor: float = Field(description="m; re-plan distance from the path")
    history: list[list[float]] = Field(description="commands [v, yaw_rate] sent, oldest first")
    obstacles: list[list[float]] = Field(description="obstacle tracks [x, y, vx, vy, radius]")
    metrics: SessionMetrics = Field(description="counts and times so far")
    navigator: str = Field("none", description="the navigator around the planner")
    navigation: dict[str, Any] | None = Field(
        None, description="the navigator's record: re-plans, recoveries (kind, trigger, "
                          "start time, s spent, outcome); null without a navigator")


class SessionStepResponse(StepResponse):
    replanned: bool = Field(description="the state had left the corridor: the path was "
                                        "re-planned from it (returned as `planned_path`)")
    recovery: str | None = Field(None, description="the recovery behaviour whose command "
                                                   "this is (spin, backup, ...), else null")
    navigation: str | None = Field(None, description="one sentence on what the navigator "
                                                     "is doing; null without a navigator")


class ProblemItem(BaseModel):
    """One problem: where, what, which kind."""

    loc: list[str | int] = Field(description='where: `["body", "params", "v_max"]`, '
                                             '`["query", "cursor"]`, `[]` for the request')
    msg: str = Field(description="what is wrong and what is allowed")
    type: str = Field(description="machine-readable kind (`parameter_error`, `not_found`, ...)")


class Problem(BaseModel):
    """RFC 9457 problem details (`application/problem+json`)."""

    type: str = Field(description="`urn:mcdwa:problem:<kind>`, the kind of the first problem")
    title: str = Field(description="the HTTP status phrase")
    status: int = Field(description="the HTTP status code")
    detail: str = Field(description="every problem as `loc: msg`, joined by `; `")
    errors: list[ProblemItem] = Field(description="every problem")
