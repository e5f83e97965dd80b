"""Scene layers of the playground: one draw function per layer, viser calls only.

World frame = map frame: x east, y north, z up, metres. The ground image sits
at z = 0, candidates a few centimetres above it. All candidate rollouts of a
cycle are one ``add_line_segments`` call per layer: the rejected ones lowest, the
admissible ones above them (so 750 grey rollouts never hide 50 coloured ones), and
the chosen, runner-up and pinned rollouts thick, over a black outline, on top of
everything, including the local path and the flat, translucent robot disc.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
import viser

from mcdwa import Decision, GridMap

from .colours import (
    CHOSEN_COLOR,
    OUTLINE_COLOR,
    PINNED_COLOR,
    RUNNER_UP_COLOR,
    Coloring,
    segment_colors,
    segments,
    speed_colors,
)
from .state import WindowCard

WALL_HEIGHT = 0.4  # m, height of the raised obstacle blocks
MAX_IMAGE_PX = 2048  # longest side of the ground image after the integer upsample
FREE_RGB = (236, 236, 232)
BLOCKED_RGB = (40, 44, 52)
BLOCK_RGB = (48, 52, 62)  # raised blocks (lit, so they look lighter)
UNKNOWN_RGB = (150, 150, 160)
FAINT_BLOCKED_RGB = (196, 198, 204)  # the true map's obstacles under the sensed costmap
SENSED_RGB = (200, 90, 30)  # cells the laser marked (raised)
SCAN_RGB = (255, 60, 60)
SCAN_BEAMS_DRAWN = 180  # evenly spaced beams of a scan drawn
SCAN_Z = 0.03  # m
ROBOT_RGB = (0, 150, 255)
GOAL_RGB = (46, 204, 113)
START_RGB = (180, 180, 180)
OBSTACLE_RGB = (220, 60, 60)
COLLISION_RGB = (255, 0, 0)
COLLISION_Z = 0.6  # m: above the blocks and the obstacles, seen from every camera
PATH_RGB = (25, 25, 25)
LOCAL_PATH_RGB = (255, 140, 0)
GHOST_RGBS = ((255, 99, 132), (255, 206, 86), (153, 102, 255), (75, 192, 192), (201, 203, 207))
ROBOT_HEIGHT = 0.02  # m: flat (disc or polygon), so the rollouts from its centre show above it
#: m above the ground, bottom to top
LOCAL_PATH_Z, REJECTED_Z, ADMISSIBLE_Z, OUTLINE_Z, PICKED_Z = 0.045, 0.06, 0.08, 0.10, 0.11
CANDIDATE_NODES = ("/candidates/rejected", "/candidates/admissible", "/candidates/outline",
                   "/candidates/chosen", "/candidates/optimal")
OPTIMAL_COLOR = (255, 140, 0)  # MPPI's optimal (weighted-mean) sequence


def yaw_quaternion(yaw: float) -> tuple[float, float, float, float]:
    """wxyz of a rotation by ``yaw`` rad about +z."""
    return (math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2))


def ground_image(grid: GridMap, *, faint: bool = False) -> np.ndarray:
    """The occupancy grid as an RGB image, cells upsampled by an integer factor.

    viser's image texture is filtered linearly, so one texel per cell would be
    smeared when zoomed; repeating each cell ``f`` times (nearest neighbour)
    keeps cell edges sharp. Image row 0 = grid row 0 = lowest y (viser draws
    image row 0 at -y of the node).

    Returns
    -------
    ndarray of shape (H*f, W*f, 3), uint8
    """
    image = np.empty((*grid.shape, 3), dtype=np.uint8)
    image[:] = FREE_RGB
    image[grid.blocked] = FAINT_BLOCKED_RGB if faint else BLOCKED_RGB
    image[grid.occupancy < 0] = UNKNOWN_RGB
    factor = max(1, MAX_IMAGE_PX // max(grid.shape))
    return np.repeat(np.repeat(image, factor, axis=0), factor, axis=1)


def blocked_boxes(grid: GridMap) -> tuple[np.ndarray, np.ndarray]:
    """Blocked cells as few boxes: horizontal runs, merged with identical runs in the
    rows above (so a rectangular obstacle is one box and shows no seams).

    Returns
    -------
    centres : ndarray of shape (B, 3), box centres (m), z = WALL_HEIGHT / 2
    sizes : ndarray of shape (B, 3), box extents along x, y, z (m)
    """
    padded = np.pad(grid.blocked, ((0, 0), (1, 1)), constant_values=False).astype(np.int8)
    change = np.diff(padded, axis=1)
    rows, starts = np.nonzero(change == 1)
    _, ends = np.nonzero(change == -1)  # same order as the starts (row-major scan)
    order = np.lexsort((rows, ends, starts))  # group equal (start, end), rows ascending
    rows, starts, ends = rows[order], starts[order], ends[order]
    new_box = np.ones(len(rows), dtype=bool)
    new_box[1:] = ((starts[1:] != starts[:-1]) | (ends[1:] != ends[:-1])
                   | (rows[1:] != rows[:-1] + 1))
    first = np.flatnonzero(new_box)
    last = np.append(first[1:] - 1, len(rows) - 1)
    res = grid.resolution
    ox, oy, _ = grid.origin
    width = (ends[first] - starts[first]) * res
    depth = (rows[last] - rows[first] + 1) * res
    centres = np.stack([ox + starts[first] * res + width / 2, oy + rows[first] * res + depth / 2,
                        np.full(len(first), WALL_HEIGHT / 2)], axis=1)
    sizes = np.stack([width, depth, np.full(len(first), WALL_HEIGHT)], axis=1)
    return centres, sizes


_BOX_VERTICES = np.array([[x, y, z] for x in (-0.5, 0.5) for y in (-0.5, 0.5)
                          for z in (-0.5, 0.5)], dtype=np.float32)
_BOX_FACES = np.array([[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
                       [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]],
                      dtype=np.uint32)


MAX_CANDIDATE_SEGMENTS = 100_000  # beyond this an evenly spaced subset of rollouts is drawn


def drawn_candidates(count: int, steps: int) -> np.ndarray:
    """Indices of the rollouts drawn: all of them, or an evenly spaced subset keeping
    K_drawn * N <= MAX_CANDIDATE_SEGMENTS (a browser chokes on millions of segments).

    Returns
    -------
    ndarray of shape (K_drawn,), int
    """
    keep = max(1, MAX_CANDIDATE_SEGMENTS // max(steps, 1))
    if count <= keep:
        return np.arange(count)
    return np.unique(np.linspace(0, count - 1, keep).round().astype(int))


class SceneLayers:
    """Handles of the scene nodes; each ``draw_*`` replaces or moves one layer."""

    def __init__(self, scene: Any, *,
                 on_card_click: Callable[[Any], None] | None = None) -> None:
        """``scene``: the viser scene API drawn into (``server.scene``, or a browser's own
        ``client.scene``)."""
        self.scene = scene
        self.on_card_click = on_card_click
        self.card_handle: Any = None
        self.obstacle_handles: list[Any] = []
        self.robot_handles: dict[str, Any] = {}
        self.candidate_handles: dict[str, Any] = {}  # node name -> the handle last drawn
        #: line-segment layers kept across frames: node name -> (handle, its line style)
        self.line_handles: dict[str, tuple[Any, tuple]] = {}
        self._samples_shown: bool | None = None
        self.scene.set_up_direction("+z")

    def lines(self, name: str, points: np.ndarray, colors: Any, *, thickness: float,
              thickness_units: str = "world") -> Any:
        """A line-segment layer (points (S, 2, 3), colors (S, 2, 3) or one RGB), shown.

        The node is created once; later frames assign its ``points`` and ``colors`` (and
        ``visible``), so viser sends only what changed (an unchanged array is compared
        and not sent) and the browser rebuilds only that line's geometry. Re-adding a
        node per frame cost its creation (viser evaluates a new handle's type hints,
        ~0.3 ms) and a node teardown in every browser."""
        style = (float(thickness), thickness_units)
        known = self.line_handles.get(name)
        if known is None or known[1] != style or known[0]._impl.removed:
            handle = self.scene.add_line_segments(name, points, colors=colors,
                                                  thickness=thickness,
                                                  thickness_units=thickness_units)
            self.line_handles[name] = (handle, style)
            return handle
        handle = known[0]  # both in one message window (a frame is one atomic block)
        handle.points = np.asarray(points, dtype=np.float32)
        handle.colors = np.asarray(colors, dtype=np.uint8)
        handle.visible = True
        return handle

    def hide_lines(self, name: str) -> Any:
        """A line-segment layer hidden (its last points kept, not sent again); created
        empty and hidden if it was never drawn."""
        known = self.line_handles.get(name)
        if known is None or known[0]._impl.removed:
            handle = self.scene.add_line_segments(name, np.zeros((1, 2, 3)), colors=(0, 0, 0),
                                                  visible=False)
            self.line_handles[name] = (handle, (None, None))
            return handle
        known[0].visible = False
        return known[0]

    def remove(self, name: str) -> None:
        """Remove a node (and the layer's kept handle, if it is one)."""
        self.line_handles.pop(name, None)
        self.scene.remove_by_name(name)

    # ---------------------------------------------------------------- static
    def draw_map(self, grid: GridMap, *, raised: bool = True, faint: bool = False) -> None:
        """Ground image (crisp cells) plus, optionally, blocked cells as raised blocks.

        ``faint`` (sensing on): the true map as the robot has not seen it, light grey and
        flat, under :meth:`draw_sensed`."""
        x0, y0, x1, y1 = grid.bounds
        raised = raised and not faint
        self.scene.add_image("/map/ground", ground_image(grid, faint=faint),
                             render_width=grid.width,
                             render_height=grid.height, format="png",
                             position=((x0 + x1) / 2, (y0 + y1) / 2, 0.0),
                             cast_shadow=False, receive_shadow=False)
        centres, sizes = blocked_boxes(grid)
        if raised and len(centres):
            self.scene.add_batched_meshes_simple(
                "/map/blocks", _BOX_VERTICES, _BOX_FACES,
                batched_wxyzs=np.tile([1.0, 0.0, 0.0, 0.0], (len(centres), 1)),
                batched_positions=centres, batched_scales=sizes,
                batched_colors=np.array(BLOCK_RGB, dtype=np.uint8), lod="off",
                flat_shading=True, cast_shadow=False, receive_shadow=False)
        else:
            self.scene.remove_by_name("/map/blocks")

    def draw_sensed(self, sensed: GridMap | None) -> None:
        """The sensed costmap's marked cells as raised blocks (None: removed)."""
        centres, sizes = (np.zeros((0, 3)), np.zeros((0, 3))) if sensed is None else \
            blocked_boxes(sensed)
        if not len(centres):
            self.scene.remove_by_name("/map/sensed")
            return
        self.scene.add_batched_meshes_simple(
            "/map/sensed", _BOX_VERTICES, _BOX_FACES,
            batched_wxyzs=np.tile([1.0, 0.0, 0.0, 0.0], (len(centres), 1)),
            batched_positions=centres, batched_scales=sizes,
            batched_colors=np.array(SENSED_RGB, dtype=np.uint8), lod="off",
            flat_shading=True, cast_shadow=False, receive_shadow=False)

    def draw_scan(self, scan: tuple | None) -> None:
        """The last laser scan's beams, up to where each stopped (an evenly spaced
        subset; None: removed)."""
        if scan is None:
            if "/sensing/scan" in self.line_handles:
                self.hide_lines("/sensing/scan")
            return
        x, y, angles, ranges = scan
        keep = np.unique(np.linspace(0, len(angles) - 1, min(len(angles),
                                                           SCAN_BEAMS_DRAWN)).round().astype(int))
        reach = np.where(np.isfinite(ranges[keep]), ranges[keep], 0.0)
        ends = np.stack([x + reach * np.cos(angles[keep]), y + reach * np.sin(angles[keep]),
                         np.full(len(keep), SCAN_Z)], axis=1)
        starts = np.tile([x, y, SCAN_Z], (len(keep), 1))
        self.lines("/sensing/scan", np.stack([starts, ends], axis=1), SCAN_RGB, thickness=1.0,
                   thickness_units="screen")

    def draw_path(self, path: np.ndarray, *, name: str = "/path/global",
                  color: tuple[int, int, int] = PATH_RGB, height: float = 0.02,
                  thickness: float = 0.05) -> None:
        """A polyline (M, 2) as line segments at ``height`` m."""
        if len(path) < 2:
            path = np.repeat(np.asarray(path).reshape(-1, 2)[:1], 2, axis=0) if len(path) else \
                np.zeros((2, 2))
        xyz = np.column_stack([path, np.full(len(path), height)])
        points = np.stack([xyz[:-1], xyz[1:]], axis=1)
        self.lines(name, points, color, thickness=thickness)

    def draw_goal(self, goal: np.ndarray, start: np.ndarray) -> None:
        self.scene.add_cylinder("/goal", radius=0.5, height=0.05, color=GOAL_RGB,
                                position=(goal[0], goal[1], 0.025), cast_shadow=False)
        self.scene.add_cylinder("/goal/pole", radius=0.08, height=2.0, color=GOAL_RGB,
                                position=(0.0, 0.0, 1.0), cast_shadow=False)
        self.scene.add_cylinder("/start", radius=0.25, height=0.02, color=START_RGB,
                                opacity=0.8, position=(start[0], start[1], 0.01),
                                cast_shadow=False)

    # --------------------------------------------------------------- dynamic
    def draw_robot(self, key: str, state: np.ndarray, radius: float, *,
                   color: tuple[int, int, int] = ROBOT_RGB, opacity: float | None = None,
                   polygon: np.ndarray | None = None) -> None:
        """A disc of the robot's real radius (or its footprint ``polygon`` (P, 2), robot
        frame) with a heading bar, at pose ``state[:3]``."""
        name = f"/robots/{key or 'main'}"
        handle = self.robot_handles.get(name)
        shape = None if polygon is None else tuple(map(tuple, np.asarray(polygon).tolist()))
        if handle is None or handle[1] != (radius, color, opacity, shape):
            frame = self.scene.add_frame(name, show_axes=False)
            if polygon is None:
                self.scene.add_cylinder(f"{name}/body", radius=radius, height=ROBOT_HEIGHT,
                                        color=color, opacity=opacity if opacity else 0.6,
                                        position=(0.0, 0.0, ROBOT_HEIGHT / 2),
                                        cast_shadow=False)
            else:  # a flat convex polygon, one fan of triangles from vertex 0
                count = len(polygon)
                vertices = np.column_stack([polygon, np.full(count, ROBOT_HEIGHT)])
                faces = np.array([[0, i, i + 1] for i in range(1, count - 1)])
                self.scene.add_mesh_simple(f"{name}/body", vertices.astype(np.float32), faces,
                                           color=color, opacity=opacity if opacity else 0.6,
                                           side="double", cast_shadow=False)
            self.scene.add_box(f"{name}/heading", color=(255, 255, 255),
                               dimensions=(radius, 0.06, 0.01), opacity=opacity,
                               position=(radius / 2, 0.0, ROBOT_HEIGHT + 0.005),
                               cast_shadow=False)
            handle = (frame, (radius, color, opacity, shape))
            self.robot_handles[name] = handle
        frame = handle[0]
        frame.position = (float(state[0]), float(state[1]), 0.0)
        frame.wxyz = yaw_quaternion(float(state[2]))

    def remove_robots(self, keep: set[str]) -> None:
        for name in list(self.robot_handles):
            if name.rsplit("/", 1)[-1] not in keep:
                self.robot_handles.pop(name)[0].remove()
                self.hide_lines(f"/trajectory/{name.rsplit('/', 1)[-1]}")

    def draw_obstacles(self, obstacles: np.ndarray) -> None:
        """Moving obstacles (J, 5) [x, y, vx, vy, radius] as red discs."""
        if len(self.obstacle_handles) != len(obstacles) or any(
                abs(h[1] - o[4]) > 1e-9 for h, o in zip(self.obstacle_handles, obstacles,
                                                       strict=True)):
            for handle, _ in self.obstacle_handles:
                handle.remove()
            self.obstacle_handles = [
                (self.scene.add_cylinder(f"/obstacles/{j}", radius=float(o[4]), height=0.5,
                                         color=OBSTACLE_RGB, position=(o[0], o[1], 0.25),
                                         cast_shadow=False), float(o[4]))
                for j, o in enumerate(obstacles)]
            return
        for (handle, _), o in zip(self.obstacle_handles, obstacles, strict=True):
            handle.position = (float(o[0]), float(o[1]), 0.25)

    def draw_trajectory(self, key: str, states: np.ndarray, v_max: float,
                        color: tuple[int, int, int] | None = None) -> None:
        """Executed path coloured by speed (viridis over [0, v_max]), or in one ``color``."""
        name = f"/trajectory/{key or 'main'}"
        if len(states) < 2:
            self.hide_lines(name)
            return
        xyz = np.column_stack([states[:, :2], np.full(len(states), 0.04)])
        points = np.stack([xyz[:-1], xyz[1:]], axis=1)
        colors = speed_colors(states, v_max) if color is None else color
        self.lines(name, points, colors, thickness=0.08 if color is None else 0.05)

    def hide(self, *names: str) -> None:
        """Hidden line-segment layers (cheaper than removing and re-adding)."""
        for name in names:
            self.candidate_handles[name] = self.hide_lines(name)

    def draw_candidates(self, decision: Decision | None, coloring: Coloring | None, *,
                        lift_scale: float = 0.0, visible: bool = True,
                        hide_rejected: bool = False, picked: bool = True,
                        pinned: int | None = None) -> None:
        """The cycle's rollouts: rejected, then admissible, then the picked ones on top.

        ``lift_scale`` (m) raises each rollout by its colour-scale score × scale;
        ``picked`` draws the chosen (white) and runner-up (cyan) thick over a black
        outline, ``pinned`` adds that candidate in magenta.
        """
        if decision is None or coloring is None or not visible:
            self.hide(*CANDIDATE_NODES)
            return
        lift = coloring.score * lift_scale
        steps = decision.rollouts.shape[1] - 1
        shown = drawn_candidates(len(decision.rollouts), steps)
        admissible = decision.admissible[shown]
        for name, mask, height in (("/candidates/rejected", ~admissible, REJECTED_Z),
                                   ("/candidates/admissible", admissible, ADMISSIBLE_Z)):
            rows = shown[mask]
            if not len(rows) or (hide_rejected and name == "/candidates/rejected"):
                self.hide(name)
                continue
            colors = coloring.colors[rows]
            uniform = bool((colors == colors[0]).all())  # e.g. every rejected one grey
            self.candidate_handles[name] = self.lines(
                name, segments(decision.rollouts[rows], lift=lift[rows], height=height),
                colors[0] if uniform else segment_colors(colors, steps), thickness=1.5,
                thickness_units="screen")  # legible at any zoom; one colour: 3 bytes sent
        marked = [(i, RUNNER_UP_COLOR) for i in (decision.runner_up,) if picked and i >= 0]
        marked += [(i, CHOSEN_COLOR) for i in (decision.best,) if picked and i >= 0]
        if pinned is not None and 0 <= pinned < len(decision.rollouts):
            marked.append((pinned, PINNED_COLOR))
        self.draw_optimal(decision, visible=picked)
        if not marked:
            self.hide("/candidates/outline", "/candidates/chosen")
            return
        index = np.array([i for i, _ in marked])
        colors = np.array([c for _, c in marked], dtype=np.uint8)
        rollouts = decision.rollouts[index]
        self.candidate_handles["/candidates/outline"] = self.lines(
            "/candidates/outline", segments(rollouts, lift=lift[index], height=OUTLINE_Z),
            OUTLINE_COLOR, thickness=8.0, thickness_units="screen")
        self.candidate_handles["/candidates/chosen"] = self.lines(
            "/candidates/chosen", segments(rollouts, lift=lift[index], height=PICKED_Z),
            segment_colors(colors, steps), thickness=4.5, thickness_units="screen")

    def draw_optimal(self, decision: Decision | None, *, visible: bool = True) -> None:
        """MPPI: the optimal (weighted-mean) sequence's rollout, thick orange; DWA: hidden."""
        optimal = getattr(decision, "optimal_trajectory", None)
        if optimal is None or len(optimal) < 2 or not visible:
            self.hide("/candidates/optimal")
            return
        self.candidate_handles["/candidates/optimal"] = self.lines(
            "/candidates/optimal", segments(optimal[None], height=PICKED_Z),
            OPTIMAL_COLOR, thickness=5.0, thickness_units="screen")

    def draw_collisions(self, points: tuple[tuple[float, float, float], ...]) -> None:
        """A red ring and cross where each robot (x, y, radius) collided; none: hidden."""
        if not points:
            self.hide_lines("/collisions")
            return
        lines = []
        angles = np.linspace(0.0, 2 * np.pi, 25)
        for x, y, radius in points:
            r = 1.6 * radius + 0.15
            ring = np.column_stack([x + r * np.cos(angles), y + r * np.sin(angles),
                                    np.full(len(angles), COLLISION_Z)])
            lines.extend(np.stack([ring[:-1], ring[1:]], axis=1))
            for sign in (1.0, -1.0):
                lines.append([[x - r, y - sign * r, COLLISION_Z], [x + r, y + sign * r,
                                                                   COLLISION_Z]])
        self.lines("/collisions", np.asarray(lines, np.float32), COLLISION_RGB, thickness=6.0,
                   thickness_units="screen")

    def draw_samples(self, decision: Decision | None, visible: bool) -> None:
        """Explain mode, stage "samples": where each candidate is after one period."""
        if decision is None or not visible:
            if self._samples_shown is not False:  # sent once, not every frame
                self.scene.add_point_cloud("/explain/samples", np.zeros((1, 3)),
                                           colors=(0, 0, 0), visible=False)
                self._samples_shown = False
            return
        self._samples_shown = True
        points = np.column_stack([decision.rollouts[:, 1, :2],
                                  np.full(len(decision.rollouts), ADMISSIBLE_Z)])
        self.scene.add_point_cloud("/explain/samples", points.astype(np.float32),
                                   colors=(20, 20, 20), point_size=0.03, point_shape="circle")

    def draw_window_card(self, figure: np.ndarray | None, card: WindowCard | None) -> None:
        """The (v, ω) figure (H, W, 3) as a card in the scene, posed as ``card`` says, or
        hidden (either None). A click on it (plain or ctrl) calls ``on_card_click(event)``."""
        handle = self.card_handle
        if figure is None or card is None:
            if handle is not None and handle.visible:
                handle.visible = False
            return
        image = np.ascontiguousarray(figure[::-1])  # viser puts image row 0 at the node's -y
        rotation = np.column_stack([card.right, card.up, card.normal])
        pose = {"position": tuple(card.centre),
                "wxyz": tuple(viser.transforms.SO3.from_matrix(rotation).wxyz)}
        if handle is None or (handle.render_width, handle.render_height) != (card.width,
                                                                             card.height):
            handle = self.scene.add_image("/window_card", image, render_width=card.width,
                                          render_height=card.height, format="jpeg",
                                          jpeg_quality=92, cast_shadow=False,
                                          receive_shadow=False, **pose)
            if self.on_card_click is not None:
                handle.on_click(self.on_card_click)
                handle.on_click(modifier="cmd/ctrl")(self.on_card_click)
            self.card_handle = handle
            return
        handle.image = image
        handle.position, handle.wxyz = pose["position"], pose["wxyz"]
        handle.visible = True


def nearest_candidate(decision: Decision, point: np.ndarray) -> int:
    """The candidate whose drawn rollout passes closest to a ground point (x, y), m."""
    shown = drawn_candidates(len(decision.rollouts), decision.rollouts.shape[1] - 1)
    xy = decision.rollouts[shown, :, :2]  # (K', N+1, 2)
    distance = np.hypot(xy[..., 0] - point[0], xy[..., 1] - point[1]).min(axis=1)
    return int(shown[int(np.argmin(distance))])
