"""Ablation (`mcdwa bench --ablate`): one variant per component, built from the term list."""

from __future__ import annotations

import json

import pytest
from test_bench import bench_argv, room

from mcdwa import make_planner, save_map_yaml
from mcdwa.cli import main
from mcdwa.experiments.ablation import ablation_variants
from mcdwa.experiments.bench import build_planner
from mcdwa.experiments.output import read_rows_csv

MC_DWA_VARIANTS = {
    "mc-dwa-classic-heading": {"dual_heading": 0.0, "heading": 1.0,
                               "heading.goal_source": "path_progress"},
    "mc-dwa-gatt-straight": {"goal_source": "path_lookahead"},
    "mc-dwa-gatt-final": {"goal_source": "final"},
    "mc-dwa-no-gatt": {"goal_attraction": 0.0},
    "mc-dwa-no-path-adherence": {"path_adherence": 0.0},
    "mc-dwa-no-curvature": {"curvature_variation": 0.0},
    "mc-dwa-no-jerk": {"jerk_linear": 0.0, "jerk_angular": 0.0},
    "mc-dwa-no-lateral-limit": {"use_lateral_limit": False},
    "mc-dwa-constant-rollouts": {"rollout_model": "constant"},
}


def test_mc_dwa_has_one_variant_per_component():
    variants = ablation_variants("mc-dwa")
    assert {v.label: dict(v.changes) for v in variants} == MC_DWA_VARIANTS
    assert all(v.base == "mc-dwa" and v.description for v in variants)


def test_each_variant_differs_from_mc_dwa_in_its_change_only():
    base = make_planner("mc-dwa")
    variants = ablation_variants("mc-dwa")
    for variant in variants:
        built = build_planner(variant.label, {}, variants)
        assert built.name == variant.label
        changes = dict(variant.changes)
        weights = {**base.weights, **{k: v for k, v in changes.items() if k in base.weights
                                      or k == "heading"}}
        changes.pop("heading.goal_source", None)
        assert built.weights == weights, variant.label
        aims = changes.pop("goal_source", None)  # a term option: of every term with it
        params = {k: v for k, v in changes.items() if k not in weights}
        assert built.params == base.params.replace(**params), variant.label
        expected = {use.term: aims or use.options["goal_source"] for use in base.terms
                    if "goal_source" in use.options}
        if "heading" in built.weights:  # Fox's heading aims where the dual heading did
            expected["heading"] = "path_progress"
        assert {use.term: use.options["goal_source"] for use in built.terms
                if "goal_source" in use.options} == expected, variant.label
    heading = build_planner("mc-dwa-classic-heading", {}, variants)
    assert heading.weights["heading"] == 1.0 and heading.weights["dual_heading"] == 0.0


def test_a_preset_file_gets_the_variants_of_the_components_it_has(tmp_path):
    preset = tmp_path / "smooth.yaml"
    preset.write_text("name: smooth-dwa\nparams: {rollout_model: ramp}\nterms:\n"
                      "  - {term: heading, weight: 2.0}\n  - {term: velocity, weight: 0.2}\n"
                      "  - {term: curvature_variation, weight: 0.5}\n"
                      "  - {term: jerk_angular, weight: 0.0}\n")
    variants = ablation_variants(str(preset))
    assert {v.label: dict(v.changes) for v in variants} == {
        "smooth-dwa-no-curvature": {"curvature_variation": 0.0},
        "smooth-dwa-constant-rollouts": {"rollout_model": "constant"}}
    assert variants[0].base == str(preset)
    # components are judged on the planner as configured by --set
    assert [v.label for v in ablation_variants(str(preset), {"rollout_model": "constant"})] == [
        "smooth-dwa-no-curvature"]
    # with G_att on a straight line already, only "off" is left of the G_att chain
    literal = [v.label for v in ablation_variants("mc-dwa-literal")]
    assert "mc-dwa-literal-no-gatt" in literal
    assert not any("gatt-straight" in name or "gatt-final" in name for name in literal)


@pytest.mark.parametrize("planner", ["dwa", "e-dwa", "fuzzy-dwa"])
def test_a_planner_with_nothing_to_ablate_is_refused(planner):
    with pytest.raises(ValueError, match=f"--ablate '{planner}': the planner has nothing to "
                                         "ablate; it needs one of dual_heading"):
        ablation_variants(planner)


@pytest.fixture
def one_map(tmp_path):
    folder = tmp_path / "maps"
    folder.mkdir()
    save_map_yaml(room("room_01", wall=False, goal=(6.5, 4.0)), folder / "room_01.yaml")
    return folder


def ablate_argv(folder, out, planner="mc-dwa", *extra):
    argv = bench_argv(folder, out, "--max-steps", "4", *extra)
    at = argv.index("--planners")
    return argv[:at] + ["--ablate", planner] + argv[at + 2:]


def test_cli_ablate_writes_labelled_rows_with_their_changes(one_map, tmp_path, capsys):
    out = tmp_path / "out"
    assert main(ablate_argv(one_map, out, "mc-dwa", "--json")) == 0
    table = json.loads(capsys.readouterr().out)
    assert list(table) == ["mc-dwa", *MC_DWA_VARIANTS]
    assert all(table[name]["paired"]["reference"] == "mc-dwa" for name in MC_DWA_VARIANTS)
    rows = {r["planner"]: r for r in read_rows_csv(out / "episodes.csv")}
    assert rows["mc-dwa"]["changes"] == {}
    for name, changes in MC_DWA_VARIANTS.items():
        assert rows[name]["changes"] == changes
    assert (rows["mc-dwa-classic-heading"]["w_heading"],
            rows["mc-dwa-classic-heading"]["w_dual_heading"]) == (1.0, 0.0)
    assert rows["mc-dwa"]["w_dual_heading"] == 1.0
    assert rows["mc-dwa-no-jerk"]["w_jerk_linear"] == rows["mc-dwa-no-jerk"]["w_jerk_angular"] == 0
    text = (out / "summary.md").read_text()
    assert "### Ablation rows" in text
    assert "| mc-dwa-constant-rollouts | ramp rollouts -> constant |" in text
    assert "| mc-dwa | the planner as configured |" in text
    summary = json.loads((out / "summary.json").read_text())
    assert summary["ablation"]["mc-dwa-no-curvature"] == "curvature off"
    assert summary["settings"]["ablate"] == "mc-dwa"


@pytest.mark.parametrize("planner, extra, message", [
    ("dwa", [], "--ablate 'dwa': the planner has nothing to ablate"),
    ("warp", [], "unknown planner 'warp'"),
    ("mc-dwa", ["--planners", "dwa"], "--ablate runs one planner and its variants"),
    ("mc-dwa", ["--set", "curvature_variation=-1"], "curvature_variation"),
    ("mc-dwa", ["--reference", "dwa"], "--reference 'dwa' is not in the run"),
])
def test_cli_ablate_bad_input_exits_2(one_map, tmp_path, capsys, planner, extra, message):
    argv = ablate_argv(one_map, tmp_path / "o", planner, *extra)
    assert main(argv) == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "o").exists()
