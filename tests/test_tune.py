"""`mcdwa tune`: search space, objective order, a tiny seeded study, resume, bad input."""

from __future__ import annotations

import csv
import math

import pytest

import mcdwa
from mcdwa.cli import main
from mcdwa.dwa.presets import save_preset
from mcdwa.experiments import tune
from mcdwa.maps.bundled import bundled_maps

pytest.importorskip("optuna", reason="Optuna is not installed (pip install 'mcdwa[tune]')")


@pytest.fixture
def small_preset(tmp_path):
    """dwa with a 5 x 5 window: fast trials."""
    planner = mcdwa.make_planner("dwa", v_samples=5, yaw_rate_samples=5)
    return str(save_preset(planner.to_preset(name="dwa-small"), tmp_path / "dwa-small.yaml"))


def request(tmp_path, planner, **changes):
    base = mcdwa.make_planner(planner)
    fields = dict(planner=planner, maps=[bundled_maps()["trap_00"]], seeds=(0,), trials=3,
                  objective=tune.Objective.parse("success,-TS"),
                  space=tune.default_space(base), out=tmp_path / "study", max_steps=15,
                  workers=1)
    fields.update(changes)
    return tune.TuneRequest(**fields)


# ------------------------------------------------------------------------- space
def test_default_space_is_every_weight_and_the_tunable_options():
    space = {d.key: d for d in tune.default_space(mcdwa.make_planner("dwa"))}
    assert list(space) == ["heading", "clearance", "velocity", "clearance.cap"]
    assert (space["heading"].low, space["heading"].high, space["heading"].log) == (0.01, 10.0,
                                                                                  True)
    assert (space["clearance.cap"].low, space["clearance.cap"].high) == (0.1, 50.0)
    assert space["clearance.cap"].log  # 0.1 .. 50 m spans more than two decades
    # DWB's scales lie outside [0.01, 10]: the range widens a decade around them
    dwb = {d.key: d for d in tune.default_space(mcdwa.make_planner("dwb"))}
    assert (dwb["path_distance"].low, dwb["path_distance"].high) == (0.01, 100.0)  # 32 x 10 capped
    assert (dwb["obstacle_cost"].low, dwb["obstacle_cost"].high) == (0.01, 10.0)  # 0.02 fits


def test_space_file_narrows_fixes_and_adds(tmp_path):
    path = tmp_path / "space.yaml"
    path.write_text("dimensions:\n  heading: {low: 1, high: 3}\n  clearance.cap: [0.5, 4]\n"
                    "fixed: [velocity]\n")
    space = {d.key: d for d in tune.load_space(path, mcdwa.make_planner("dwa"))}
    assert set(space) == {"heading", "clearance", "clearance.cap"}
    assert (space["heading"].low, space["heading"].high, space["heading"].log) == (1.0, 3.0,
                                                                                  False)
    path.write_text("only: true\ndimensions:\n  velocity: {low: 0.1, high: 1, log: true}\n")
    assert [d.key for d in tune.load_space(path, mcdwa.make_planner("dwa"))] == ["velocity"]


@pytest.mark.parametrize("body, message", [
    ("dimensions:\n  warp: [0, 1]\n", "warp: unknown score term 'warp'"),
    ("dimensions:\n  energy: [0, 1]\n", "planner 'dwa' does not use term 'energy'"),
    ("dimensions:\n  clearance.radius: [0, 1]\n", "term 'clearance' has no option 'radius'"),
    ("dimensions:\n  clearance.measure: [0, 1]\n", "clearance.measure is a choice option"),
    ("dimensions:\n  heading: [3, 1]\n", r"heading: empty or inverted range \[3.0, 1.0\]"),
    ("dimensions:\n  heading: [2, 2]\n", "empty or inverted range"),
    ("dimensions:\n  clearance.cap: [0.01, 1]\n", r"leaves the allowed range \[0.1, 50.0\]"),
    ("dimensions:\n  heading: {low: 0, high: 1, log: true}\n", "log range needs low > 0"),
    ("dimensions:\n  heading: [a, 1]\n", "low and high must be numbers"),
    ("speed: 1\n", "expected the keys dimensions, fixed, only"),
])
def test_bad_space_files_are_refused_naming_the_key(tmp_path, body, message):
    path = tmp_path / "space.yaml"
    path.write_text(body)
    with pytest.raises(tune.TuneError, match=message):
        tune.load_space(path, mcdwa.make_planner("dwa"))


# --------------------------------------------------------------------- objective
def test_objective_is_lexicographic_in_priority_order():
    objective = tune.Objective.parse("success,-TS")
    assert objective.directions == ["maximize", "minimize"]
    ranked = sorted([(0.8, 320.0), (0.7, 200.0), (0.8, 300.0), (0.9, 480.0)],
                    key=objective.key, reverse=True)
    assert ranked == [(0.9, 480.0), (0.8, 300.0), (0.8, 320.0), (0.7, 200.0)]
    summary = {"success_rate": 0.0, "collision_rate": 1.0, "successful": {"TS": None}}
    assert objective.values(summary, 500) == [0.0, 500.0]  # no success: TS counts as the cap
    assert tune.Objective.parse("-collision").values(summary, 500) == [1.0]
    with pytest.raises(tune.TuneError, match="unknown metric 'speed'; known: success"):
        tune.Objective.parse("success,speed")
    with pytest.raises(tune.TuneError, match="list each metric once"):
        tune.Objective.parse("TS,-TS")
    assert not math.isfinite(tune.Objective.parse("MSD").values(summary, 500)[0])


# ------------------------------------------------------------------------- study
def trials_table(path):
    with open(path, newline="") as handle:
        return list(csv.DictReader(handle))


def test_a_tiny_seeded_study_is_reproducible_and_starts_from_the_preset(tmp_path, small_preset):
    tables = []
    for run in ("a", "b"):
        req = request(tmp_path, small_preset, out=tmp_path / run)
        study = tune.run_study(req)
        tune.write_outputs(study, req)
        tables.append(trials_table(req.out / "trials.csv"))
    assert tables[0] == tables[1] and len(tables[0]) == 3
    first = tables[0][0]  # trial 0 is the untuned preset
    assert first["default"] == "True" and float(first["heading"]) == 2.0
    assert float(first["clearance.cap"]) == 2.0
    best = mcdwa.make_planner(str(tmp_path / "a" / "best.yaml"))  # loads as a planner
    assert best.name == "dwa-small-tuned" and best.params.v_samples == 5


def test_resume_continues_and_refuses_another_request(tmp_path, small_preset):
    req = request(tmp_path, small_preset, trials=2)
    tune.run_study(req)
    with pytest.raises(tune.TuneError, match="exists: add --resume"):
        tune.run_study(req)
    more = request(tmp_path, small_preset, trials=3, resume=True)
    study = tune.run_study(more)
    assert [t.number for t in study.trials] == [0, 1, 2]  # the two old ones kept, one new
    other = request(tmp_path, "dwa", trials=4, resume=True)
    with pytest.raises(tune.TuneError, match="differs from the stored study.*planner: stored"):
        tune.run_study(other)


def test_trials_must_be_at_least_one(tmp_path):
    with pytest.raises(tune.TuneError, match="--trials must be >= 1, got 0"):
        tune.run_study(request(tmp_path, "dwa", trials=0))


def test_cli_tune_writes_the_outputs_and_evaluate_runs_both(tmp_path, small_preset, capsys):
    out = tmp_path / "cli"
    argv = ["tune", "--planner", small_preset, "--maps", str(bundled_maps()["trap_00"]),
            "--trials", "2", "--max-steps", "10", "--workers", "1", "--out", str(out),
            "--quiet"]
    assert main(argv) == 0
    assert "best trial" in capsys.readouterr().out
    assert {"best.yaml", "trials.csv", "report.md", "history.png", "study.db"} <= {
        p.name for p in out.iterdir()}
    report = (out / "report.md").read_text()
    assert "episodes/s" in report and "| default | 0 |" in report
    assert main(["tune", "--evaluate", str(out / "best.yaml"), "--baseline", small_preset,
                 "--maps", str(bundled_maps()["trap_00"]), "--max-steps", "10",
                 "--workers", "1", "--quiet"]) == 0
    table = capsys.readouterr().out
    assert f"| {small_preset} |" in table and f"| {out / 'best.yaml'} |" in table
    assert main(argv[:-1] + ["--trials", "0"]) == 2
    assert "--trials must be >= 1" in capsys.readouterr().err


def test_ray_executor_gives_a_study(tmp_path, small_preset):
    ray = pytest.importorskip("ray", reason="Ray is not installed (pip install 'mcdwa[ray]')")
    try:
        study = tune.run_study(request(tmp_path, small_preset, trials=2, executor="ray",
                                       workers=2))
    finally:
        ray.shutdown()
    assert len(study.trials) == 2 and all(t.values is not None for t in study.trials)
