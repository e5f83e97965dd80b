"""The project's map suites, 50 maps each, generated from fixed seeds: train and test.

Every map is 40 m x 40 m at 0.1 m/cell with a start and a goal about 30 m
apart, in one of the categories the paper describes (dense obstacle regions,
long corridors and intersections, the failure cases of its Figure 2) plus
U-shaped dead ends, narrow doors and moving obstacles. Each generated map is
checked: start and goal are free for the robot disc, an A* path exists on the
grid inflated by robot radius + safety margin (Table I: 0.4 + 0.2 m), and that
path is 24-44 m long (the paper's PL is 30-38 m; 44 m at 70 % of v_max takes
315 of the 500 steps); a map that fails is redrawn with the next sub-seed.

Two splits, same generator, different seeds: ``train`` (seed 2025, the maps
settings were chosen on) and ``test`` (seed 20261215, drawn once for judging;
no setting is chosen by looking at it). Test maps are named ``test_<category>_NN``.

``python -m mcdwa.maps.suite --out maps`` writes ``maps/train`` and ``maps/test``;
the same seeds give byte-identical files.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mcdwa.astar import NoPathError, astar
from mcdwa.geometry import path_length
from mcdwa.maps.grid import GridMap
from mcdwa.maps.obstacles import MovingObstacle

SIZE = 40.0  # m, square maps
RESOLUTION = 0.1  # m/cell
CLEARANCE = 0.6  # m, Table I robot radius 0.4 + safe margin 0.2
SUITE_SEED = 2025  # the train split
SPLIT_SEEDS = {"train": SUITE_SEED, "test": 20261215}
SPLIT_PREFIX = {"train": "", "test": "test_"}
PATH_LENGTH = (24.0, 44.0)  # m, accepted A* path lengths


class Canvas:
    """A blocked-cell raster drawn in world metres (row 0 = lowest y)."""

    def __init__(self, size: float = SIZE, resolution: float = RESOLUTION) -> None:
        cells = int(round(size / resolution))
        self.resolution = resolution
        self.blocked = np.zeros((cells, cells), dtype=bool)
        centres = (np.arange(cells) + 0.5) * resolution
        self.x, self.y = np.meshgrid(centres, centres)  # (H, W) cell centres

    def rect(self, x0: float, y0: float, x1: float, y1: float, *, value: bool = True) -> None:
        """Fill the axis-aligned rectangle [x0, x1] x [y0, y1] (metres)."""
        lo_x, hi_x = sorted((x0, x1))
        lo_y, hi_y = sorted((y0, y1))
        inside = (self.x >= lo_x) & (self.x <= hi_x) & (self.y >= lo_y) & (self.y <= hi_y)
        self.blocked[inside] = value

    def disc(self, cx: float, cy: float, radius: float) -> None:
        self.blocked[(self.x - cx) ** 2 + (self.y - cy) ** 2 <= radius**2] = True

    def clear_disc(self, cx: float, cy: float, radius: float) -> None:
        self.blocked[(self.x - cx) ** 2 + (self.y - cy) ** 2 <= radius**2] = False

    def border(self, thickness: float = 0.3) -> None:
        self.rect(0, 0, SIZE, thickness)
        self.rect(0, SIZE - thickness, SIZE, SIZE)
        self.rect(0, 0, thickness, SIZE)
        self.rect(SIZE - thickness, 0, SIZE, SIZE)


@dataclass
class Drawn:
    canvas: Canvas
    start: tuple[float, float, float]
    goal: tuple[float, float]
    description: str
    obstacles: tuple[MovingObstacle, ...] = ()


Task = tuple[tuple[float, float, float], tuple[float, float]]  # (start x, y, yaw), (goal x, y)


def _diagonal_task(rng: np.random.Generator) -> Task:
    """Start toward the lower-left, goal toward the upper-right: 28-34 m apart."""
    start = (rng.uniform(5, 8), rng.uniform(5, 9))
    goal = (rng.uniform(28, 31), rng.uniform(27, 31))
    yaw = float(np.arctan2(goal[1] - start[1], goal[0] - start[0]) + rng.uniform(-0.5, 0.5))
    return (round(start[0], 2), round(start[1], 2), round(yaw, 3)), (round(goal[0], 2),
                                                                    round(goal[1], 2))


def _straight_task(rng: np.random.Generator) -> Task:
    """Start on the left, goal on the right, about 30 m apart."""
    y = rng.uniform(15, 25)
    return (5.0, round(y, 2), 0.0), (35.0, round(float(np.clip(y + rng.uniform(-4, 4), 5, 35)), 2))


def _keep_clear(canvas: Canvas, start, goal, radius: float = 1.5) -> None:
    canvas.clear_disc(start[0], start[1], radius)
    canvas.clear_disc(goal[0], goal[1], radius)


def dense(rng: np.random.Generator) -> Drawn:
    """Dense clutter of boxes and pillars, 12-22 % of the area."""
    canvas = Canvas()
    canvas.border()
    start, goal = _diagonal_task(rng)
    target = rng.uniform(0.12, 0.22)
    while canvas.blocked.mean() < target:
        cx, cy = rng.uniform(2, 38, 2)
        if rng.random() < 0.5:
            canvas.disc(cx, cy, rng.uniform(0.3, 1.0))
        else:
            w, h = rng.uniform(0.5, 2.5, 2)
            canvas.rect(cx - w / 2, cy - h / 2, cx + w / 2, cy + h / 2)
    _keep_clear(canvas, start, goal)
    return Drawn(canvas, start, goal, f"dense clutter, {100 * target:.0f} % of the area blocked")


def corridors(rng: np.random.Generator) -> Drawn:
    """Blocks separated by long 2-3.5 m corridors crossing at intersections."""
    canvas = Canvas()
    canvas.rect(0, 0, SIZE, SIZE)
    xs = np.sort(rng.choice(np.arange(6, 35, 3.0), size=3, replace=False))
    ys = np.sort(rng.choice(np.arange(6, 35, 3.0), size=3, replace=False))
    lanes_x = [2.0 + rng.uniform(0, 2), *xs, 38.0 - rng.uniform(0, 2)]
    lanes_y = [2.0 + rng.uniform(0, 2), *ys, 38.0 - rng.uniform(0, 2)]
    for x in lanes_x:  # vertical corridors
        half = rng.uniform(1.0, 1.75)
        canvas.rect(x - half, 1.0, x + half, 39.0, value=False)
    for y in lanes_y:  # horizontal corridors
        half = rng.uniform(1.0, 1.75)
        canvas.rect(1.0, y - half, 39.0, y + half, value=False)
    for _ in range(rng.integers(3, 7)):  # dead-end stubs and partial blockages
        x, y = rng.choice(lanes_x[1:-1]), rng.choice(lanes_y[1:-1])
        if rng.random() < 0.5:
            canvas.rect(x - 2.5, y + 2.5, x + 2.5, y + 3.0)
        else:
            canvas.rect(x + 2.5, y - 2.5, x + 3.0, y + 2.5)
    # start at the lower-left intersection, goal at an intersection 26-34 m away by the lanes
    start = (round(float(lanes_x[0]), 2), round(float(lanes_y[0]), 2), 0.0)
    crossings = [(x, y) for x in lanes_x for y in lanes_y
                 if 26.0 <= (x - lanes_x[0]) + (y - lanes_y[0]) <= 34.0]
    x, y = crossings[rng.integers(len(crossings))] if crossings else (lanes_x[-1], lanes_y[2])
    goal = (round(float(x), 2), round(float(y), 2))
    return Drawn(canvas, start, goal, "long corridors and intersections with stubs")


def blocking(rng: np.random.Generator) -> Drawn:
    """Fig. 2a: one wide obstacle far ahead, across the straight line to the goal."""
    canvas = Canvas()
    canvas.border()
    start, goal = _straight_task(rng)
    x = rng.uniform(17, 24)
    mid_y = (start[1] + goal[1]) / 2
    half = rng.uniform(5, 9)
    canvas.rect(x, mid_y - half, x + rng.uniform(0.6, 1.5), mid_y + half)
    for _ in range(rng.integers(3, 8)):
        canvas.disc(rng.uniform(6, 34), rng.uniform(3, 37), rng.uniform(0.3, 0.8))
    _keep_clear(canvas, start, goal)
    return Drawn(canvas, start, goal, f"distant {2 * half:.0f} m wall across the direct line "
                 "(Fig. 2a)")


def trap(rng: np.random.Generator) -> Drawn:
    """Fig. 2b: a dense patch on the direct line that a greedy planner walks into."""
    canvas = Canvas()
    canvas.border()
    start, goal = _straight_task(rng)
    cx, cy = rng.uniform(17, 23), (start[1] + goal[1]) / 2
    for _ in range(rng.integers(40, 70)):
        canvas.disc(cx + rng.normal(0, 2.5), cy + rng.normal(0, 3.5), rng.uniform(0.3, 0.7))
    # a concave pocket opening toward the start
    canvas.rect(cx + 1.5, cy - 3.0, cx + 2.2, cy + 3.0)
    canvas.rect(cx - 2.0, cy + 2.5, cx + 2.2, cy + 3.0)
    canvas.rect(cx - 2.0, cy - 3.0, cx + 2.2, cy - 2.5)
    _keep_clear(canvas, start, goal)
    return Drawn(canvas, start, goal, "dense clutter with a pocket on the direct line (Fig. 2b)")


def ushape(rng: np.random.Generator) -> Drawn:
    """A U-shaped dead end opening toward the start, straddling the direct line."""
    canvas = Canvas()
    canvas.border()
    start, goal = _straight_task(rng)
    cx, cy = rng.uniform(17, 24), (start[1] + goal[1]) / 2
    depth, half, wall = rng.uniform(4, 7), rng.uniform(3, 5), 0.5
    canvas.rect(cx, cy - half, cx + wall, cy + half)  # back
    canvas.rect(cx - depth, cy + half - wall, cx + wall, cy + half)  # arms
    canvas.rect(cx - depth, cy - half, cx + wall, cy - half + wall)
    for _ in range(rng.integers(2, 6)):
        canvas.disc(rng.uniform(6, 34), rng.uniform(3, 37), rng.uniform(0.3, 0.8))
    _keep_clear(canvas, start, goal)
    return Drawn(canvas, start, goal, f"U-shaped dead end {depth:.1f} m deep on the direct line")


def doors(rng: np.random.Generator) -> Drawn:
    """Two or three walls across the map, each with one narrow door (1.6-2.2 m)."""
    canvas = Canvas()
    canvas.border()
    start, goal = _straight_task(rng)
    count = int(rng.integers(2, 4))
    for x in np.linspace(10, 30, count):
        width = rng.uniform(1.6, 2.2)
        door_y = rng.uniform(6, 34)
        canvas.rect(x, 0, x + 0.4, SIZE)
        canvas.rect(x - 0.1, door_y - width / 2, x + 0.5, door_y + width / 2, value=False)
    _keep_clear(canvas, start, goal)
    return Drawn(canvas, start, goal, f"{count} walls with one narrow door each")


def moving(rng: np.random.Generator) -> Drawn:
    """Sparse static clutter plus 3-6 obstacles patrolling across the route."""
    canvas = Canvas()
    canvas.border()
    start, goal = _diagonal_task(rng)
    for _ in range(rng.integers(5, 15)):
        canvas.disc(rng.uniform(6, 34), rng.uniform(6, 34), rng.uniform(0.3, 1.0))
    _keep_clear(canvas, start, goal, radius=2.5)
    obstacles = []
    for _ in range(rng.integers(3, 7)):
        t = rng.uniform(0.25, 0.75)
        cx = start[0] + t * (goal[0] - start[0])
        cy = start[1] + t * (goal[1] - start[1])
        angle = rng.uniform(0, np.pi)
        reach = rng.uniform(3, 6)
        a = (cx - reach * np.cos(angle), cy - reach * np.sin(angle))
        b = (cx + reach * np.cos(angle), cy + reach * np.sin(angle))
        obstacles.append(MovingObstacle(
            start=(round(float(np.clip(a[0], 2, 38)), 2), round(float(np.clip(a[1], 2, 38)), 2)),
            end=(round(float(np.clip(b[0], 2, 38)), 2), round(float(np.clip(b[1], 2, 38)), 2)),
            speed=round(float(rng.uniform(0.2, 0.6)), 2),
            radius=round(float(rng.uniform(0.3, 0.5)), 2),
            phase=round(float(rng.uniform(0, 1)), 3) % 1.0))
    return Drawn(canvas, start, goal, f"{len(obstacles)} moving obstacles across the route",
                 tuple(obstacles))


CATEGORIES: tuple[tuple[str, Callable[[np.random.Generator], Drawn], int], ...] = (
    ("dense", dense, 10),
    ("corridor", corridors, 8),
    ("blocking", blocking, 6),
    ("trap", trap, 6),
    ("ushape", ushape, 6),
    ("door", doors, 6),
    ("moving", moving, 8),
)


def feasible(grid: GridMap, start, goal, clearance: float = CLEARANCE) -> bool:
    """Start and goal free for the robot and an A* path on the inflated grid, of a length
    within :data:`PATH_LENGTH`."""
    try:
        path = astar(grid, start[:2], goal, clearance=clearance, smooth=False)
    except NoPathError:
        return False
    return PATH_LENGTH[0] <= path_length(path) <= PATH_LENGTH[1]


def generate_map(category: str, index: int, *, seed: int = SUITE_SEED, prefix: str = "",
                 max_attempts: int = 50) -> GridMap:
    """Draw map ``index`` of ``category`` from its fixed seed, redrawing until feasible."""
    draw = {name: fn for name, fn, _ in CATEGORIES}[category]
    name = f"{prefix}{category}_{index:02d}"
    for attempt in range(max_attempts):
        rng = np.random.default_rng([seed, sum(map(ord, category)), index, attempt])
        drawn = draw(rng)
        grid = GridMap.from_array(drawn.canvas.blocked, RESOLUTION, name=name,
                                  description=drawn.description, start=drawn.start,
                                  goal=drawn.goal, moving_obstacles=drawn.obstacles)
        if feasible(grid, drawn.start, drawn.goal):
            return grid
    raise RuntimeError(f"{name}: no feasible map in {max_attempts} attempts")


def generate_suite(*, seed: int = SUITE_SEED, prefix: str = "") -> list[GridMap]:
    """All 50 maps of one split, in category order."""
    return [generate_map(category, index, seed=seed, prefix=prefix)
            for category, _, count in CATEGORIES for index in range(count)]


def write_suite(out: Path, *, seed: int = SUITE_SEED, prefix: str = "") -> list[Path]:
    """Write every map of one split as YAML + PNG into ``out``."""
    from mcdwa.maps.formats import save_map_yaml

    out.mkdir(parents=True, exist_ok=True)
    return [save_map_yaml(grid, out / f"{grid.name}.yaml")
            for grid in generate_suite(seed=seed, prefix=prefix)]


def write_splits(out: Path) -> dict[str, list[Path]]:
    """Both splits into ``out/train`` and ``out/test``, and a README listing them."""
    written, lines = {}, []
    for split, seed in SPLIT_SEEDS.items():
        written[split] = write_suite(out / split, seed=seed, prefix=SPLIT_PREFIX[split])
        lines += [f"| {split} | `{path.stem}` | {_description(path)} |"
                  for path in written[split]]
    readme = ["# The map suites", "",
              f"Two splits of 50 maps, 40 m x 40 m at {RESOLUTION} m/cell, generated by "
              "`python -m mcdwa.maps.suite --out maps` (byte-identical on rerun): "
              f"`train/` (seed {SPLIT_SEEDS['train']}) and `test/` (seed "
              f"{SPLIT_SEEDS['test']}). Settings are chosen on train only; test is for judging.",
              "Format: ROS map_server YAML + PNG with extra keys `name`, `description`, "
              "`start` [x, y, yaw], `goal` [x, y] and `moving_obstacles`.",
              f"Every map has an A* path of {PATH_LENGTH[0]:.0f}-{PATH_LENGTH[1]:.0f} m for a "
              f"robot of radius + margin = {CLEARANCE} m.", "",
              "| split | map | description |", "| --- | --- | --- |", *lines, ""]
    (out / "README.md").write_text("\n".join(readme), encoding="utf-8")
    return written


def _description(yaml_path: Path) -> str:
    from mcdwa.maps.formats import load_map

    return load_map(yaml_path).description


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description="Generate the train and test map suites.")
    parser.add_argument("--out", type=Path, default=Path("maps"))
    args = parser.parse_args(argv)
    write_splits(args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
