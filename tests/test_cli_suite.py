"""CLI (`mcdwa run`, `mcdwa maps`) and the map-suite generator."""

from __future__ import annotations

import json
import shutil
import tomllib
from importlib import resources, util
from pathlib import Path

import numpy as np
import pytest

from mcdwa import astar, load_map
from mcdwa.cli import main
from mcdwa.geometry import path_length
from mcdwa.maps.bundled import PACKAGE, bundled_maps, bundled_maps_dir, resolve_map
from mcdwa.maps.suite import CATEGORIES, CLEARANCE, generate_map, write_suite


def test_maps_lists_every_bundled_map_name_first(capsys):
    assert main(["maps"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert len(lines) == 50 == sum(count for _, _, count in CATEGORIES)
    assert [line.split("\t")[0] for line in lines] == sorted(bundled_maps())


def test_run_json_prints_the_episode_metrics(capsys):
    code = main(["run", "--map", "moving_00", "--planner", "dwa", "--max-steps", "30", "--json"])
    assert code == 0
    out = json.loads(capsys.readouterr().out)
    assert out["planner"] == "dwa" and out["map"] == "moving_00"
    assert out["TS"] == 30 and out["reason"] == "max_steps"
    assert {"success", "MSD", "PL", "PC", "jerk_linear", "planning_ms"} <= set(out)


def test_run_human_summary_and_overrides(capsys):
    assert main(["run", "--map", "dense_00", "--planner", "mc-dwa", "--max-steps", "5",
                 "--set", "v_max=1.0", "--set", "path_adherence=2"]) == 0
    assert "mc-dwa on dense_00" in capsys.readouterr().out


@pytest.mark.parametrize("argv, message", [
    (["run", "--map", "no_such_map", "--planner", "dwa"], "neither a file nor a bundled map"),
    (["run", "--map", "dense_00", "--set", "v_max=9"], "v_max"),
    (["run", "--map", "dense_00", "--set", "warp=1"], "unknown parameter 'warp'"),
    (["run", "--map", "dense_00", "--set", "novalue"], "key=value"),
    (["run", "--map", "dense_00", "--start", "1,x"], "--start"),
])
def test_run_bad_input_is_a_clear_error(argv, message, capsys):
    assert main(argv) == 2
    assert message in capsys.readouterr().err


def test_resolve_map_accepts_paths_and_names(tmp_path):
    assert resolve_map("door_01").name == "door_01.yaml"
    path = bundled_maps()["door_01"]
    assert resolve_map(str(path)) == path


def test_bundled_maps_are_the_package_data_found_by_importlib_resources():
    if util.find_spec(PACKAGE) is None:
        pytest.skip("this checkout is not the installed one (pip install -e .): ./maps is used")
    folder = Path(str(resources.files(PACKAGE)))
    assert bundled_maps_dir() == folder
    maps = bundled_maps()
    assert len(maps) == 50 and {path.parent for path in maps.values()} == {folder}
    assert "README" not in maps and "__init__" not in maps
    assert all(path.with_suffix(".png").is_file() for path in maps.values())


def test_mcdwa_maps_overrides_the_bundled_folder(tmp_path, monkeypatch):
    for suffix in (".yaml", ".png"):
        shutil.copy(bundled_maps()["door_01"].with_suffix(suffix), tmp_path)
    (tmp_path / "README.md").write_text("not a map")
    monkeypatch.setenv("MCDWA_MAPS", str(tmp_path))
    assert bundled_maps() == {"door_01": tmp_path / "door_01.yaml"}
    assert resolve_map("door_01") == tmp_path / "door_01.yaml"


def test_pyproject_ships_every_package_the_maps_and_the_landing_page():
    root = Path(__file__).resolve().parents[1]
    config = tomllib.loads((root / "pyproject.toml").read_text())["tool"]["setuptools"]
    data_dirs = {"mcdwa.bundled_maps": "maps", "app.static": "static"}
    assert config["package-dir"] == data_dirs
    on_disk = {".".join(init.parent.relative_to(root).parts)
               for top in ("mcdwa", "app") for init in (root / top).rglob("__init__.py")}
    assert sorted(config["packages"]) == sorted(on_disk | set(data_dirs))
    for package, folder in data_dirs.items():
        shipped = {path for pattern in config["package-data"][package]
                   for path in (root / folder).glob(pattern)}
        needed = {path for path in (root / folder).iterdir()
                  if path.suffix in (".yaml", ".png", ".html")}
        assert needed and shipped == needed, package


def test_generator_is_deterministic_byte_for_byte(tmp_path):
    first, second = tmp_path / "a", tmp_path / "b"
    for out in (first, second):
        # two categories are enough to check byte identity; the full suite is in maps/
        for grid in (generate_map("trap", 1), generate_map("moving", 2)):
            out.mkdir(exist_ok=True)
            from mcdwa.maps.formats import save_map_yaml
            save_map_yaml(grid, out / f"{grid.name}.yaml")
    for path in first.iterdir():
        assert path.read_bytes() == (second / path.name).read_bytes()


def test_bundled_maps_match_the_generator():
    # The committed suite is exactly what the generator writes (occupancy and task).
    for category, index in (("dense", 0), ("corridor", 3), ("door", 5), ("moving", 7)):
        generated = generate_map(category, index)
        loaded = load_map(bundled_maps()[generated.name])
        np.testing.assert_array_equal(loaded.occupancy, generated.occupancy)
        assert loaded.start == pytest.approx(generated.start)
        assert loaded.goal == pytest.approx(generated.goal)
        assert len(loaded.moving_obstacles) == len(generated.moving_obstacles)


def test_every_bundled_map_is_feasible_and_paper_scale():
    for name, path in bundled_maps().items():
        grid = load_map(path)
        points = astar(grid, grid.start[:2], grid.goal, clearance=CLEARANCE)
        length = path_length(points)
        assert 28.0 <= length <= 80.0, (name, length)


def test_write_suite_writes_a_readme(tmp_path, monkeypatch):
    import mcdwa.maps.suite as suite

    monkeypatch.setattr(suite, "generate_suite", lambda seed: [generate_map("door", 0)])
    write_suite(tmp_path)
    assert "`door_00`" in (tmp_path / "README.md").read_text()
    assert (tmp_path / "door_00.yaml").exists() and (tmp_path / "door_00.png").exists()
