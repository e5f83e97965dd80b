"""The open registries: a term from outside the package, preset files, and their bad input."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

import mcdwa
from mcdwa import Option, ParameterError, Preset, PresetError, Term, TermError
from mcdwa.dwa.presets import load_preset, preset_to_yaml, save_preset
from mcdwa.dwa.registry import load_plugins, register_term, unregister_term

# The example term of the README: prefer forward motion. Raw value = the distance the
# rollout's end point lies ahead of the robot along its current heading, m.
PLUGIN_SOURCE = textwrap.dedent('''
    """An mcdwa term plugin: prefer forward motion."""
    import numpy as np

    from mcdwa import Option, Term


    def prefer_forward(rollouts, ctx):
        """Progress along the robot's current heading at the rollout end, m."""
        x0, y0, yaw0 = ctx.state[:3]
        end = rollouts[:, -1]
        ahead = (end[:, 0] - x0) * np.cos(yaw0) + (end[:, 1] - y0) * np.sin(yaw0)
        return np.minimum(ahead, ctx.options["cap"])


    TERM = Term("prefer_forward", prefer_forward, "m", source="user", default_weight=0.5,
                options=(Option("cap", 3.0, min=0.0, max=20.0, unit="m",
                                help="progress counted up to this distance"),))
''')
# A constraint from outside: no right turns. Margin = the yaw rate, rad/s.
CONSTRAINT_SOURCE = textwrap.dedent('''
    """An mcdwa constraint plugin: never turn right."""
    from mcdwa import Constraint


    def yaw_rate_margin(cycle):
        return cycle.controls[:, 1]


    CONSTRAINT = Constraint("no_right_turn", yaw_rate_margin, "rad/s",
                            "the commanded yaw rate, which must not be negative")
''')


@pytest.fixture
def plugin_dir(tmp_path, monkeypatch):
    """An installed-looking distribution on sys.path whose entry point names the term."""
    (tmp_path / "mcdwa_prefer_forward.py").write_text(PLUGIN_SOURCE)
    (tmp_path / "mcdwa_no_right_turn.py").write_text(CONSTRAINT_SOURCE)
    info = tmp_path / "mcdwa_prefer_forward-1.0.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: mcdwa-prefer-forward\n"
                                   "Version: 1.0\n")
    (info / "entry_points.txt").write_text(
        "[mcdwa.terms]\nprefer_forward = mcdwa_prefer_forward:TERM\n"
        "[mcdwa.constraints]\nno_right_turn = mcdwa_no_right_turn:CONSTRAINT\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    yield tmp_path
    unregister_term("prefer_forward")
    mcdwa.unregister_constraint("no_right_turn")
    sys.modules.pop("mcdwa_prefer_forward", None)
    sys.modules.pop("mcdwa_no_right_turn", None)


@pytest.fixture
def plugin(plugin_dir):
    assert load_plugins() == ["prefer_forward", "no_right_turn"]
    return mcdwa.TERMS["prefer_forward"]


def straight_rollouts(ends):
    """One rollout per end x, from (0, 0) facing +x, 2 steps."""
    rollouts = np.zeros((len(ends), 3, 5))
    rollouts[:, 1, 0] = np.asarray(ends) / 2
    rollouts[:, 2, 0] = ends
    return rollouts


# ------------------------------------------------------------ the example term
def test_entry_point_registers_the_term_with_its_option(plugin):
    assert plugin.key == "prefer_forward" and plugin.unit == "m"
    assert plugin.description == "Progress along the robot's current heading at the rollout end, m."
    spec = mcdwa.parameter_specs()["prefer_forward.cap"]
    assert (spec["default"], spec["min"], spec["max"], spec["unit"]) == (3.0, 0.0, 20.0, "m")


def test_example_term_values(plugin, open_grid):
    ctx = mcdwa.CycleContext(state=np.zeros(5), goal=np.zeros(2), params=mcdwa.Params(),
                             edge_clearance=np.zeros((3, 3)), local_path=np.zeros((0, 2)),
                             local_polyline=np.zeros((0, 2)), path_heading=None,
                             velocity_history=np.zeros((0, 2)), options={"cap": 3.0})
    # ends 1 m ahead, 5 m ahead (capped at 3) and 2 m behind
    assert plugin.evaluate(straight_rollouts([1.0, 5.0, -2.0]), ctx).tolist() == [1.0, 3.0, -2.0]


def test_cli_run_sets_the_external_terms_weight_and_option(plugin_dir):
    # a fresh interpreter finds the plugin through its entry point alone
    env = {**os.environ, "PYTHONPATH": str(plugin_dir)}
    command = [sys.executable, "-m", "mcdwa.cli", "run", "--map", "trap_00", "--planner", "dwa",
               "--set", "prefer_forward=1.5", "--set", "prefer_forward.cap=2", "--max-steps",
               "5", "--json"]
    done = subprocess.run(command, capture_output=True, text=True, timeout=120,
                          env=env)
    assert done.returncode == 0, done.stderr
    assert json.loads(done.stdout)["TS"] == 5
    bad = subprocess.run([*command[:-3], "--set", "prefer_forward.cap=99"], capture_output=True,
                         text=True, timeout=120, env=env)
    assert bad.returncode == 2
    assert "prefer_forward.cap = '99' m is outside [0.0, 20.0]" in bad.stderr


def test_planner_uses_the_external_term(plugin, open_grid):
    planner = mcdwa.make_planner("dwa", prefer_forward=1.5, **{"prefer_forward.cap": 2.0})
    assert planner.weights == {"heading": 2.0, "clearance": 0.2, "velocity": 0.2,
                               "prefer_forward": 1.5}
    decision = planner.step([5.0, 5.0, 0.0, 0.0, 0.0], open_grid, None, (8.0, 5.0))
    assert "prefer_forward" in decision.raw
    assert decision.weighted["prefer_forward"].max() == pytest.approx(1.5)  # normalised 1 x 1.5
    assert decision.raw["prefer_forward"].max() <= 2.0


def test_rest_lists_and_accepts_the_external_term(plugin):
    from fastapi.testclient import TestClient

    from app.api import create_app

    with TestClient(create_app()) as client:
        listing = client.get("/planners").json()
        assert listing["terms"]["prefer_forward"]["source"] == "user"
        assert listing["parameters"]["prefer_forward.cap"]["max"] == 20.0
        body = {"map_id": "trap_00", "state": [4.0, 21.28, 0.0, 0.0, 0.0], "planner": "dwa",
                "params": {"prefer_forward": 1.0, "v_samples": 5, "yaw_rate_samples": 5}}
        answer = client.post("/step", json=body)
        assert answer.status_code == 200, answer.text
        assert answer.json()["weights"]["prefer_forward"] == 1.0


def test_viewer_shows_the_external_term(plugin):
    pytest.importorskip("viser")
    from app.viewer.colours import quantities
    from app.viewer.state import Playground
    from app.viewer.viewer import Viewer
    from tests.conftest import free_port

    playground = Playground("moving_00", "dwa", overrides={"v_samples": 5, "yaw_rate_samples": 5,
                                                            "prefer_forward": 1.0})
    viewer = Viewer(playground, port=free_port(), threads=False)
    try:
        assert "prefer_forward" in viewer.gui.weight_controls
        assert "prefer_forward.cap" in viewer.gui.param_controls
        assert "prefer_forward" in quantities(playground.decision)
        viewer.gui.weight_controls["prefer_forward"].value = 2.0  # as the browser's slider
        assert playground.planner.weights["prefer_forward"] == 2.0
    finally:
        viewer.stop()


# --------------------------------------------------------------- term errors
def constant_term(key, values):
    return Term(key, lambda rollouts, ctx: values(rollouts.shape[0]), "", source="test")


@pytest.mark.parametrize("values, message", [
    (lambda k: np.zeros(k + 1), r"term broken returned shape \(801,\); expected \(800,\)"),
    (lambda k: np.full(k, np.nan), "term broken returned NaN or inf for 800 of 800"),
    (lambda k: np.r_[np.zeros(k - 1), np.inf], "term broken returned NaN or inf for 1 of 800"),
    (lambda k: "many", "term broken returned something that is not an array of numbers"),
])
def test_a_misbehaving_term_is_named(open_grid, values, message):
    register_term(constant_term("broken", values))
    try:
        planner = mcdwa.make_planner("dwa", broken=1.0)
        with pytest.raises(TermError, match=message):
            planner.step([5.0, 5.0, 0.0, 0.0, 0.0], open_grid, None, (8.0, 5.0))
    finally:
        unregister_term("broken")


@pytest.mark.parametrize("kwargs, message", [
    (dict(key="Bad-Key"), "term key 'Bad-Key' must be snake_case"),
    (dict(key="v_max"), "term key 'v_max' is already a parameter name"),
    (dict(key="heading"), "a term 'heading' is already registered"),
    (dict(key="ok_term", default_weight=-1), r"ok_term \(default_weight\) = -1 is outside"),
    (dict(key="ok_term", options=(Option("gain", 7.0, min=0.0, max=5.0),)),
     r"ok_term.gain \(default\) = 7.0 is outside \[0.0, 5.0\]"),
])
def test_register_term_refuses_bad_terms(kwargs, message):
    with pytest.raises(ParameterError, match=message):
        register_term(Term(function=lambda r, c: np.zeros(len(r)), **kwargs))
    assert "ok_term" not in mcdwa.TERMS


# ----------------------------------------------------------------- preset files
def test_shipped_presets_round_trip_through_yaml(tmp_path):
    for name, preset in mcdwa.PRESETS.items():
        path = save_preset(preset, tmp_path / f"{name}.yaml")
        again = load_preset(path)
        assert again.to_dict() == preset.to_dict(), name
        # the 1/3 weights of mc-dwa survive exactly, so a saved preset decides identically
    assert load_preset(tmp_path / "mc-dwa.yaml").weights["jerk_linear"] == 1.0 / 3.0


def test_planner_from_a_preset_file_decides_as_the_named_preset(tmp_path, open_grid):
    path = save_preset(mcdwa.PRESETS["mc-dwa"], tmp_path / "copy.yaml")
    path_following = np.array([[5.0, 5.0], [6.0, 5.5], [8.0, 6.0]])
    by_file = mcdwa.make_planner(str(path)).step([5, 5, 0, 0, 0], open_grid, path_following,
                                                (8.0, 6.0))
    by_name = mcdwa.make_planner("mc-dwa").step([5, 5, 0, 0, 0], open_grid, path_following,
                                               (8.0, 6.0))
    assert np.array_equal(by_file.total, by_name.total)
    assert np.array_equal(by_file.command, by_name.command)


def test_a_tuned_planner_saves_as_a_preset(tmp_path):
    tuned = mcdwa.make_planner("dwa", v_max=1.2, clearance=0.6, **{"clearance.cap": 1.5})
    path = save_preset(tuned.to_preset(name="dwa-tuned"), tmp_path / "t.yaml")
    text = path.read_text()
    assert "v_max: 1.2" in text and "cap: 1.5" in text
    again = mcdwa.make_planner(str(path))
    assert again.name == "dwa-tuned" and again.params.v_max == 1.2
    assert again.weights == {"heading": 2.0, "clearance": 0.6, "velocity": 0.2}
    assert again.options("clearance") == {"cap": 1.5, "measure": "free_arc"}


@pytest.mark.parametrize("body, message", [
    ("terms:\n  - {term: warp, weight: 1}\n", r"terms\[0\]: unknown score term 'warp'"),
    ("terms:\n  - {term: heading, weight: -0.5}\n",
     r"terms\[0\]: weight heading = -0.5 is outside \[0.0, 100.0\]"),
    ("terms:\n  - {term: clearance, weight: 1, options: {radius: 2}}\n",
     "terms\\[0\\]: term clearance has no option 'radius'; its options: cap, measure"),
    ("terms:\n  - {term: clearance, weight: 1, options: {cap: 80}}\n",
     r"terms\[0\]: clearance.cap = 80 m is outside \[0.1, 50.0\]"),
    ("params: {v_max: 9}\nterms:\n  - {term: heading, weight: 1}\n",
     r"params: v_max = 9 m/s is outside \[0.0, 5.0\]"),
    ("params: {speed: 1}\nterms:\n  - {term: heading, weight: 1}\n",
     "params: unknown parameter 'speed'"),
    ("colour: red\nterms:\n  - {term: heading, weight: 1}\n", "unknown key 'colour'; allowed"),
    ("terms: []\n", "terms must be a non-empty list"),
    ("weight_rule: chaos\nterms:\n  - {term: heading, weight: 1}\n",
     "weight_rule 'chaos' is not registered; known: fuzzy"),
    ("terms:\n  - {term: heading, weight: 1}\n  - {term: heading, weight: 2}\n",
     r"terms\[1\]: term 'heading' is listed twice"),
    ("terms: [\n", "not valid YAML"),
    ("- just a list\n", "a preset must be a mapping"),
])
def test_bad_preset_files_name_the_file_key_and_range(tmp_path, body, message):
    path = tmp_path / "mine.yaml"
    path.write_text(body)
    with pytest.raises(PresetError, match=message) as info:
        load_preset(path)
    assert str(path) in str(info.value)


def test_preset_name_defaults_to_the_file_stem_and_yaml_keeps_order(tmp_path):
    path = tmp_path / "slow.yaml"
    path.write_text("params: {v_max: 0.5}\nterms:\n  - {term: velocity, weight: 1}\n")
    preset = load_preset(path)
    assert preset.name == "slow" and preset.params == {"v_max": 0.5}
    assert preset_to_yaml(preset).splitlines()[0] == "name: slow"
    assert isinstance(Preset.from_dict(preset.to_dict()), Preset)


def test_unknown_planner_lists_presets_and_files():
    with pytest.raises(PresetError, match="unknown planner 'rrt'; known: dwa, e-dwa"):
        mcdwa.make_planner("rrt")
    with pytest.raises(PresetError, match="cannot read preset file"):
        mcdwa.make_planner("no/such/file.yaml")


def test_bench_rows_carry_a_weight_column_per_registered_term(plugin, tmp_path):
    from mcdwa.experiments.bench import make_tasks, run_map_task
    from mcdwa.experiments.output import read_rows_csv, write_rows_csv
    from mcdwa.maps.bundled import bundled_maps

    preset = save_preset(mcdwa.make_planner("dwa", prefer_forward=0.7).to_preset(name="fwd"),
                         tmp_path / "fwd.yaml")
    tasks = make_tasks([bundled_maps()["trap_00"]], ["dwa", str(preset)], [0], max_steps=3,
                       overrides={"v_samples": "3", "yaw_rate_samples": "3"})
    rows = run_map_task(tasks[0]).rows
    assert [row["planner"] for row in rows] == ["dwa", str(preset)]  # labelled as named
    assert [row["w_prefer_forward"] for row in rows] == [0.0, 0.7]
    assert [row["w_heading"] for row in rows] == [2.0, 2.0]
    back = read_rows_csv(write_rows_csv(rows, tmp_path / "episodes.csv"))
    assert back[1]["w_prefer_forward"] == 0.7 and back[1]["TS"] == 3


# --------------------------------------- a term and a constraint, every surface at once
def test_an_external_term_and_constraint_reach_every_surface(plugin_dir, plugin, tmp_path):
    """Registered from files outside the package (entry points), the term and the
    constraint appear in the Decision, the CLI, REST, the viewer's colouring and pin table,
    tune's space and the bench CSV, with no other edit."""
    from mcdwa.maps.bundled import bundled_maps

    grid = mcdwa.load_map(bundled_maps()["trap_00"])
    state = [4.0, 21.28, 0.0, 0.3, 0.0]
    # Decision: the term scored, the constraint's margins, rejections named
    planner = mcdwa.make_planner("dwa", prefer_forward=1.0, v_samples=5, yaw_rate_samples=5)
    decision = planner.step(state, grid, None, grid.goal)
    right = decision.controls[:, 1] < 0
    assert "prefer_forward" in decision.raw and right.any()
    assert list(decision.margins)[-1] == "no_right_turn"
    assert np.all(decision.rejected_by[right] == "no_right_turn")
    np.testing.assert_array_equal(decision.margins["no_right_turn"], decision.controls[:, 1])
    # CLI: a fresh interpreter finds both through their entry points
    env = {**os.environ, "PYTHONPATH": str(plugin_dir)}
    done = subprocess.run([sys.executable, "-m", "mcdwa.cli", "run", "--map", "trap_00",
                           "--planner", "dwa", "--set", "prefer_forward=1.5", "--max-steps",
                           "5", "--json"], capture_output=True, text=True, timeout=120, env=env)
    assert done.returncode == 0, done.stderr
    metrics = json.loads(done.stdout)
    assert metrics["rejections"]["no_right_turn"] > 0  # it rejected right turns
    # REST: listed, and its rejections counted
    from fastapi.testclient import TestClient

    from app.api import create_app

    with TestClient(create_app()) as client:
        listing = client.get("/planners").json()
        assert listing["constraints"]["no_right_turn"]["unit"] == "rad/s"
        assert "prefer_forward" in listing["terms"]
        body = {"map_id": "trap_00", "state": state, "planner": "dwa",
                "params": {"prefer_forward": 1.0, "v_samples": 5, "yaw_rate_samples": 5},
                "include_candidates": True}
        answer = client.post("/step", json=body)
        assert answer.status_code == 200, answer.text
        data = answer.json()
        assert data["rejected_counts"]["no_right_turn"] == int(right.sum())
        assert data["candidates"]["margins"]["no_right_turn"] == decision.controls[:, 1].tolist()
    # viewer: colouring by the rejecting constraint, the pin table's margins
    from app.viewer.colours import CONSTRAINT_COLORS, breakdown_table, candidate_colors
    from mcdwa.dwa.margins import constraint_margins

    coloring = candidate_colors(decision, "rejected_by", "raw")
    rejected = int(np.flatnonzero(right)[0])
    assert tuple(coloring.colors[rejected]) == CONSTRAINT_COLORS["no_right_turn"]
    assert "no_right_turn" in coloring.legend
    margins = constraint_margins(decision, rejected)
    assert margins["no_right_turn"]["margin"] < 0 and not margins["no_right_turn"]["satisfied"]
    assert "no_right_turn" in breakdown_table(decision, pinned=rejected, margins=margins)
    # tune: the term's weight and its option are in the search space
    from mcdwa.experiments.tune import default_space

    keys = {dimension.key for dimension in default_space(
        mcdwa.make_planner("dwa", prefer_forward=1.0))}
    assert "prefer_forward" in keys
    # CSV: a weight column for the term, a rejection-share column for the constraint
    from mcdwa.experiments.bench import make_tasks, run_map_task
    from mcdwa.experiments.output import read_rows_csv, write_rows_csv

    tasks = make_tasks([bundled_maps()["trap_00"]], ["dwa"], [0], max_steps=3,
                       overrides={"v_samples": "5", "yaw_rate_samples": "5",
                                  "prefer_forward": "1.0"})
    row = read_rows_csv(write_rows_csv(run_map_task(tasks[0]).rows, tmp_path / "e.csv"))[0]
    assert row["w_prefer_forward"] == 1.0
    assert 0.0 < row["rej_no_right_turn"] <= 1.0
